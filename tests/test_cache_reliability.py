"""Cache reliability (issue 16): orphan temporaries, unusable locations, forged files.

- A killed writer's ``*.tmp`` older than a day is removed when a cache folder is opened;
  nothing else is (younger temporaries, other files, folders, links).
- ``MODALSUPER_CACHE_DIR`` set to a regular file, to a path below a file, or to a folder that
  cannot be written gives one `CacheWarning` per location, and the result is computed without
  the cache, equal to an uncached computation.
- A basis file whose key attribute, a metadata attribute or one byte of an array was rewritten
  is detected (the checksum covers every dataset and attribute), recomputed with a
  `CacheWarning` and replaced; a file of an older format version is recomputed quietly.
"""

import json
import os
import shutil
import time
import warnings

import h5py
import numpy as np
import pytest

from modalsuper import cache as ms_cache
from modalsuper import tolerances as tol
from modalsuper.errors import CacheWarning, ModalsuperWarning
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.shapes import _cache as mesh_cache
from modalsuper.geometry.structured import box_mesh
from modalsuper.modal import cache as basis_cache
from modalsuper.modal.cache import basis_key, get_basis

MAT = Material(1e6, 0.3, 1000.0)
DAY = tol.CACHE_TMP_MAX_AGE_S


@pytest.fixture(scope="module")
def model():
    """A P1 bar of 60 DOFs: the dense eigen-solver path, so each recompute is quick."""
    return FEModel.from_body(box_mesh(1.0, 0.3, 0.2, n=(4, 1, 1), order=1), MAT)


@pytest.fixture(scope="module")
def other():
    """Another model of the same size (stiffer): its file is a plausible forgery source."""
    return FEModel.from_body(box_mesh(1.0, 0.3, 0.2, n=(4, 1, 1), order=1),
                             Material(2e6, 0.3, 1000.0))


def _age(path, seconds):
    past = time.time() - seconds
    os.utime(path, (past, past))


def _cache_warnings(record):
    return [w for w in record if issubclass(w.category, CacheWarning)]


def test_cache_warning_is_one_class():
    assert basis_cache.CacheWarning is CacheWarning is ms_cache.CacheWarning
    assert issubclass(CacheWarning, ModalsuperWarning)


# -- orphan temporaries -----------------------------------------------------------------------
def test_old_orphan_tmp_is_removed_on_open_and_nothing_else(tmp_path, model):
    bases = tmp_path / "bases"
    bases.mkdir()
    old_tmp = bases / "abc.h5.x1y2.tmp"
    young_tmp = bases / "def.h5.z3w4.tmp"
    old_other = bases / "notes.txt"
    old_dir = bases / "folder.tmp"
    for p in (old_tmp, young_tmp, old_other):
        p.write_bytes(b"partial")
    old_dir.mkdir()
    link = bases / "link.tmp"
    link.symlink_to(old_other)
    for p in (old_tmp, old_other, old_dir):
        _age(p, 2 * DAY)
    _age(young_tmp, 0.5 * DAY)
    os.utime(link, (time.time() - 2 * DAY,) * 2, follow_symlinks=False)
    get_basis(model, n_modes=6, cache_dir=tmp_path)
    assert not old_tmp.exists()
    assert young_tmp.exists() and old_other.exists() and old_dir.is_dir() and link.is_symlink()
    assert len(list(bases.glob("*.h5"))) == 1  # and the basis was stored


def test_purge_stale_tmp_reports_what_it_removed(tmp_path):
    a, b = tmp_path / "a.tmp", tmp_path / "b.tmp"
    a.write_text("x")
    b.write_text("x")
    _age(a, 10.0)
    assert ms_cache.purge_stale_tmp(tmp_path, max_age_s=5.0) == [a]
    assert b.exists() and not a.exists()
    assert ms_cache.purge_stale_tmp(tmp_path / "missing") == []


def test_mesh_cache_folder_is_purged_too(tmp_path, monkeypatch):
    monkeypatch.setenv(ms_cache.ENV_VAR, str(tmp_path))
    (tmp_path / "meshes").mkdir()
    orphan = tmp_path / "meshes" / "bar-0123.npz.k9.tmp"
    orphan.write_bytes(b"half")
    _age(orphan, 2 * DAY)
    body = box_mesh(1.0, 0.3, 0.2, n=(2, 1, 1), order=1)
    got = mesh_cache.cached_body("bar", {"n": 2}, lambda: body, cache=True,
                                 gmsh_version=lambda: "test")
    assert got is body and not orphan.exists()
    assert len(list((tmp_path / "meshes").glob("bar-*.npz"))) == 1


# -- unusable locations -----------------------------------------------------------------------
def _unusable(tmp_path, case):
    if case == "a regular file":
        p = tmp_path / "cache-file"
        p.write_text("I am a file")
        return p
    if case == "below a file":
        f = tmp_path / "plain"
        f.write_text("I am a file")
        return f / "cache"
    raise AssertionError(case)


@pytest.mark.parametrize("case", ["a regular file", "below a file"])
def test_unusable_location_warns_once_and_computes(tmp_path, monkeypatch, model, case):
    where = _unusable(tmp_path, case)
    monkeypatch.setenv(ms_cache.ENV_VAR, str(where))
    reference = get_basis(model, n_modes=6, cache=False)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        first = get_basis(model, n_modes=6)
        second = get_basis(model, n_modes=6)
        body = box_mesh(1.0, 0.3, 0.2, n=(2, 1, 1), order=1)
        mesh = mesh_cache.cached_body("bar", {"n": 2}, lambda: body, cache=True,
                                      gmsh_version=lambda: "test")
    found = _cache_warnings(rec)
    assert len(found) == 1, [str(w.message) for w in rec]
    assert str(where) in str(found[0].message) and "without the cache" in str(found[0].message)
    for b in (first, second):
        assert not b.info["cache_hit"]
        np.testing.assert_allclose(b.omega, reference.omega, rtol=1e-12)
    assert mesh is body
    assert where.is_file() or not where.exists()  # nothing was created in its place


def test_unwritable_folder_warns_once_and_computes(tmp_path, model):
    folder = tmp_path / "ro"
    (folder / "bases").mkdir(parents=True)
    os.chmod(folder / "bases", 0o500)
    try:
        probe = folder / "bases" / "probe"
        try:
            probe.write_text("x")
            probe.unlink()
            pytest.skip("the folder stays writable after chmod 0o500 (running as root)")
        except OSError:
            pass
        assert ms_cache.usable_cache_dir(folder, sub="bases", write=False) == folder / "bases"
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            a = get_basis(model, n_modes=6, cache_dir=folder)
            b = get_basis(model, n_modes=6, cache_dir=folder)
        found = _cache_warnings(rec)
        assert len(found) == 1 and "not writable" in str(found[0].message)
        np.testing.assert_array_equal(a.omega, b.omega)
        assert not list((folder / "bases").iterdir())
    finally:
        os.chmod(folder / "bases", 0o700)


def test_a_read_only_cache_with_the_file_is_still_read(tmp_path, model):
    """Reading needs no write access: a pre-filled shared read-only cache still hits."""
    get_basis(model, n_modes=6, cache_dir=tmp_path)
    os.chmod(tmp_path / "bases", 0o500)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", CacheWarning)
            hit = get_basis(model, n_modes=6, cache_dir=tmp_path)
        assert hit.info["cache_hit"]
    finally:
        os.chmod(tmp_path / "bases", 0o700)


# -- forged and damaged files -----------------------------------------------------------------
def _only_file(d):
    (path,) = sorted((d / "bases").glob("*.h5"))
    return path


def _expect_recompute(model, tmp_path, good):
    with pytest.warns(CacheWarning, match="unusable"):
        again = get_basis(model, n_modes=6, cache_dir=tmp_path)
    assert not again.info["cache_hit"]
    np.testing.assert_allclose(again.omega, good.omega, rtol=1e-12)
    hit = get_basis(model, n_modes=6, cache_dir=tmp_path)  # the file was replaced
    assert hit.info["cache_hit"]
    np.testing.assert_array_equal(hit.omega, again.omega)


def test_another_models_file_with_a_forged_key_is_refused(tmp_path, model, other):
    """The forgery the key check alone misses: another model's file, its key attribute set to
    ours, under our name."""
    good = get_basis(model, n_modes=6, cache=False)
    src = get_basis(other, n_modes=6, cache_dir=tmp_path / "src")
    assert np.abs(src.omega / good.omega - 1).min() > 0.1  # a different spectrum
    key = basis_key(model, n_modes=6)
    target = tmp_path / "bases" / f"{key}.h5"
    target.parent.mkdir()
    shutil.copy(_only_file(tmp_path / "src"), target)
    with h5py.File(target, "r+") as f:
        f.attrs["key"] = key
    with pytest.raises(ValueError, match="checksum mismatch"):
        basis_cache.load_basis(target, key)
    _expect_recompute(model, tmp_path, good)


def _forge_info(f):
    info = json.loads(f.attrs["info"])
    info["n_dofs"] = int(info["n_dofs"]) + 1
    f.attrs["info"] = json.dumps(info)


def _add_attr(f):
    f.attrs["note"] = "trust me"


def _dataset_attr(f):
    f["omega"].attrs["unit"] = "Hz"


def _flip_byte(f):
    a = np.array(f["phi"])
    raw = a.view(np.uint8).reshape(-1)
    raw[raw.size // 2 + 3] ^= 0x01
    f["phi"][...] = a


def _extra_dataset(f):
    f.create_dataset("extra", data=np.zeros(3))


FORGERIES = {"metadata attribute": _forge_info, "added attribute": _add_attr,
             "dataset attribute": _dataset_attr, "array byte": _flip_byte,
             "added dataset": _extra_dataset}


@pytest.mark.parametrize("forgery", list(FORGERIES))
def test_forged_file_is_detected_recomputed_and_replaced(tmp_path, model, forgery):
    good = get_basis(model, n_modes=6, cache_dir=tmp_path)
    path = _only_file(tmp_path)
    with h5py.File(path, "r+") as f:
        FORGERIES[forgery](f)
    with pytest.raises(ValueError, match="checksum mismatch"):
        basis_cache.load_basis(path, path.stem)
    _expect_recompute(model, tmp_path, good)


def test_older_format_version_is_a_quiet_recompute(tmp_path, model):
    good = get_basis(model, n_modes=6, cache_dir=tmp_path)
    path = _only_file(tmp_path)
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = basis_cache.FORMAT_VERSION - 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        again = get_basis(model, n_modes=6, cache_dir=tmp_path)
    assert not again.info["cache_hit"]
    np.testing.assert_allclose(again.omega, good.omega, rtol=1e-12)
    with h5py.File(path, "r") as f:
        assert int(f.attrs["format_version"]) == basis_cache.FORMAT_VERSION
    assert get_basis(model, n_modes=6, cache_dir=tmp_path).info["cache_hit"]
