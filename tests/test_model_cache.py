"""The cache of assembled K and M (`modalsuper.fem.cache.cached_model`).

Oracle: `FEModel.from_body` of the same inputs, array for array (the cached model must be the
assembled one exactly, its constraint and checks included).
"""

import shutil
import warnings

import numpy as np
import pytest

from modalsuper.errors import CacheWarning
from modalsuper.fem.cache import cached_model, model_cache_hit
from modalsuper.fem.constraints import RigidInsert
from modalsuper.fem.model import FEModel, LockingWarning, Material
from modalsuper.geometry.structured import box_mesh, cells_in_box

MAT = Material(E=1e6, nu=0.3, rho=1000.0)


@pytest.fixture(scope="module")
def body():
    return box_mesh(0.6, 0.3, 0.3, n=(3, 2, 2), order=2)


def _same(a, b):
    for A, B in ((a.K, b.K), (a.M, b.M)):
        assert A.shape == B.shape and (A != B).nnz == 0
        assert np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)
    assert (a.T is None) == (b.T is None)
    if a.T is not None:
        assert (a.T != b.T).nnz == 0
        assert a.constraint.free == b.constraint.free
        np.testing.assert_array_equal(a.constraint.reference, b.constraint.reference)
    np.testing.assert_array_equal(a.curved, b.curved)
    assert a.materials == b.materials


def _files(d):
    return sorted((d / "models").glob("*.npz"))


def test_a_second_call_reads_the_matrices_the_first_assembled(body, tmp_path):
    ref = FEModel.from_body(body, MAT)
    first = cached_model(body, MAT, cache_dir=tmp_path)
    second = cached_model(body, MAT, cache_dir=tmp_path)
    assert not model_cache_hit(first) and model_cache_hit(second)
    assert len(_files(tmp_path)) == 1
    _same(ref, first)
    _same(ref, second)
    assert not second.K.data.flags.writeable          # frozen like every model


def test_a_rigid_insert_is_resolved_as_from_body_does(body, tmp_path):
    held = body.with_regions(middle=cells_in_box(body, (0.2, 0.0, 0.0), (0.4, 0.3, 0.3)))
    cons = RigidInsert("middle", free=("x",))
    ref = FEModel.from_body(held, MAT, constraint=cons)
    assert ref.T is not None
    cached_model(held, MAT, constraint=cons, cache_dir=tmp_path)
    again = cached_model(held, MAT, constraint=cons, cache_dir=tmp_path)
    assert model_cache_hit(again)
    _same(ref, again)
    # stored without the insert, asked with it: the insert's moments computed then
    cached_model(held, Material(E=3e6, nu=0.3, rho=1000.0), cache_dir=tmp_path)
    late = cached_model(held, Material(E=3e6, nu=0.3, rho=1000.0), constraint=cons,
                        cache_dir=tmp_path)
    assert model_cache_hit(late)
    _same(FEModel.from_body(held, Material(E=3e6, nu=0.3, rho=1000.0), constraint=cons), late)


def test_another_material_or_assembler_is_another_file(body, tmp_path):
    cached_model(body, MAT, cache_dir=tmp_path)
    other = cached_model(body, Material(E=2e6, nu=0.3, rho=1000.0), cache_dir=tmp_path)
    assert not model_cache_hit(other)
    np.testing.assert_allclose(other.K.data, 2 * FEModel.from_body(body, MAT).K.data,
                               rtol=1e-14)
    sk = cached_model(body, MAT, assembler="skfem", cache_dir=tmp_path)
    assert not model_cache_hit(sk) and len(_files(tmp_path)) == 3


def _forge(path, **changes):
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    for k, v in changes.items():
        arrays[k] = v(arrays[k]) if callable(v) else v
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.mark.parametrize("damage", ["data", "indices", "key", "version", "truncated", "garbage"])
def test_a_damaged_or_forged_file_is_reassembled_with_a_warning(body, tmp_path, damage):
    cached_model(body, MAT, cache_dir=tmp_path)
    (path,) = _files(tmp_path)
    if damage == "data":
        _forge(path, K_data=lambda a: a * (1 + 1e-9))
    elif damage == "indices":
        _forge(path, M_indices=lambda a: a[::-1].copy())
    elif damage == "key":
        _forge(path, key=np.array("0" * 32))
    elif damage == "version":
        _forge(path, format_version=np.array(0))
    elif damage == "truncated":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    else:
        path.write_text("not a cache file")
    with pytest.warns(CacheWarning, match="model cache file .* is not usable"):
        m = cached_model(body, MAT, cache_dir=tmp_path)
    assert not model_cache_hit(m)
    _same(FEModel.from_body(body, MAT), m)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        assert model_cache_hit(cached_model(body, MAT, cache_dir=tmp_path))  # file replaced


def test_a_file_under_another_bodys_name_is_not_trusted(body, tmp_path):
    cached_model(body, MAT, cache_dir=tmp_path)
    (path,) = _files(tmp_path)
    other = box_mesh(0.6, 0.3, 0.3, n=(2, 2, 2), order=2)
    cached_model(other, MAT, cache_dir=tmp_path)
    (p_other,) = [p for p in _files(tmp_path) if p != path]
    shutil.copyfile(path, p_other)                      # a valid file, but another key's
    with pytest.warns(CacheWarning, match="another key or version"):
        m = cached_model(other, MAT, cache_dir=tmp_path)
    _same(FEModel.from_body(other, MAT), m)


def test_checks_still_run_on_a_hit_and_no_cache_means_no_file(body, tmp_path):
    soft = Material(E=1e6, nu=0.49, rho=1000.0)
    with pytest.warns(LockingWarning):
        cached_model(body, soft, cache_dir=tmp_path)
    with pytest.warns(LockingWarning):
        assert model_cache_hit(cached_model(body, soft, cache_dir=tmp_path))
    with pytest.raises(TypeError, match="body must be a Body"):
        cached_model("a mesh", MAT, cache_dir=tmp_path)
    m = cached_model(body, MAT, cache=False, cache_dir=tmp_path / "none")
    assert not model_cache_hit(m) and not (tmp_path / "none").exists()


def test_an_unusable_cache_location_warns_and_assembles(body, tmp_path):
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")
    with pytest.warns(CacheWarning, match="unusable"):
        m = cached_model(body, MAT, cache_dir=blocker)
    assert not model_cache_hit(m)
    _same(FEModel.from_body(body, MAT), m)
