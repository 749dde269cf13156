"""The mesh cache of the built-in shapes (`modalsuper.geometry.shapes._cache`): its checksum.

A cache file stores the mesh, its key, its metadata and a checksum over all of them; a forged or
damaged file (arrays changed, key changed, metadata changed, truncated) is not trusted: it gives a
`CacheWarning`, the mesh is rebuilt and the file replaced. The meshes here are small structured
boxes (`box_mesh`), so no test needs gmsh.
"""

import json
import warnings

import numpy as np
import pytest

from modalsuper.errors import CacheWarning, InputError
from modalsuper.geometry.shapes import _cache as mesh_cache
from modalsuper.geometry.structured import box_mesh

PARAMS = {"n": 2, "L": 1.0}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path))
    return tmp_path / "meshes"


def _body():
    b = box_mesh(1.0, 0.3, 0.2, n=(2, 1, 1), order=1)
    return type(b)(b.points, b.cells, landmarks={"tip": [1.0, 0.15, 0.1]},
                   node_sets={"end": np.flatnonzero(b.points[:, 0] == 0.0)})


class Builder:
    """`build` for `cached_body` that counts its calls."""

    def __init__(self):
        self.calls = 0

    def __call__(self):
        self.calls += 1
        return _body()


def _get(build):
    return mesh_cache.cached_body("bar", PARAMS, build, cache=True, gmsh_version=lambda: "test")


def _same(a, b):
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.cells, b.cells)
    assert set(a.landmarks) == set(b.landmarks) and set(a.node_sets) == set(b.node_sets)
    for k in a.node_sets:
        np.testing.assert_array_equal(a.node_sets[k], b.node_sets[k])


def _rewrite(path, **changes):
    """Rewrite the `.npz` cache file with some arrays replaced (the checksum left as it is)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {name: z[name] for name in z.files}
    for name, value in changes.items():
        arrays[name.replace("__", "/")] = value(arrays) if callable(value) else value
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def test_a_hit_reads_the_file_and_does_not_build(cache):
    build = Builder()
    first = _get(build)
    (path,) = cache.glob("bar-*.npz")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        second = _get(build)
    assert build.calls == 1
    _same(first, second)
    with np.load(path) as z:
        assert str(z["key"]) == path.stem.split("-", 1)[1]
        assert int(z["format_version"]) == mesh_cache.FORMAT_VERSION
        assert json.loads(str(z["meta"])) == {"kind": "bar", "params": PARAMS}


def _moved_point(a):
    p = a["points"].copy()
    p[3, 0] += 1e-3
    return p


@pytest.mark.parametrize("changes, why", [
    (dict(points=_moved_point), "checksum mismatch"),
    (dict(node_set__end=lambda a: a["node_set/end"][:-1]), "checksum mismatch"),
    (dict(landmark__extra=np.zeros(3)), "checksum mismatch"),
    (dict(meta=np.array(json.dumps({"kind": "bar", "params": {"n": 3, "L": 1.0}}))),
     "checksum mismatch"),
    (dict(key=np.array("0" * 64)), r"the file holds the mesh for key '0{64}'"),
    (dict(format_version=np.array(2)), r"format version 2 != 3"),
])
def test_a_forged_file_warns_and_is_rebuilt(cache, changes, why):
    build = Builder()
    fresh = _get(build)
    (path,) = cache.glob("bar-*.npz")
    _rewrite(path, **changes)
    with pytest.warns(CacheWarning, match=r"cached mesh .* is unreadable or corrupted "
                                          r"\(InputError: " + why):
        again = _get(build)
    assert build.calls == 2
    _same(fresh, again)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the replaced file is read without complaint
        _same(fresh, _get(build))
    assert build.calls == 2


def test_a_forged_key_with_a_matching_checksum_is_refused(cache):
    """A file of another key copied under this name, its checksum recomputed: the key decides."""
    build = Builder()
    _get(build)
    (path,) = cache.glob("bar-*.npz")
    key = path.stem.split("-", 1)[1]
    mesh_cache.save_body(path, _body(), json.dumps({"kind": "bar", "params": PARAMS},
                                                   sort_keys=True), key="f" * 64)
    with pytest.raises(InputError, match=rf"holds the mesh for key 'f{{64}}', not '{key}'"):
        mesh_cache.load_body(path, json.dumps({"kind": "bar", "params": PARAMS},
                                              sort_keys=True), key)
    with pytest.warns(CacheWarning, match="holds the mesh for key"):
        _get(build)
    assert build.calls == 2


def test_other_parameters_under_the_right_key_are_refused(tmp_path):
    path = tmp_path / "m.npz"
    mesh_cache.save_body(path, _body(), meta='{"kind": "bar"}', key="k")
    mesh_cache.load_body(path, meta='{"kind": "bar"}', key="k")  # as written: fine
    with pytest.raises(InputError, match=r"the stored parameters do not match the file name: "
                                         r"'\{\"kind\": \"bar\"\}', expected '\{\}'"):
        mesh_cache.load_body(path, meta="{}", key="k")


@pytest.mark.parametrize("cut", [0.5, 0.9, 0.99])
def test_a_truncated_file_warns_and_is_rebuilt(cache, cut):
    build = Builder()
    fresh = _get(build)
    (path,) = cache.glob("bar-*.npz")
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    with pytest.warns(CacheWarning, match=r"is unreadable or corrupted"):
        again = _get(build)
    assert build.calls == 2
    _same(fresh, again)
    assert path.read_bytes() == data  # replaced by the same, complete file


def test_the_format_version_is_part_of_the_key(monkeypatch):
    """Files of an older layout have other names: never read, the mesh is rebuilt."""
    key = mesh_cache.cache_key("bar", PARAMS, "test")
    monkeypatch.setattr(mesh_cache, "FORMAT_VERSION", mesh_cache.FORMAT_VERSION - 1)
    assert mesh_cache.cache_key("bar", PARAMS, "test") != key


def test_a_file_that_cannot_be_written_warns_and_returns_the_mesh(cache, monkeypatch):
    def full_disk(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mesh_cache, "save_body", full_disk)
    build = Builder()
    with pytest.warns(CacheWarning, match=r"could not write the mesh cache file .*bar-.*\.npz: "
                                          r"\[Errno 28\] No space left on device"):
        body = _get(build)
    assert build.calls == 1 and body.n_cells == _body().n_cells
