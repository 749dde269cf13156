"""The HDF5 modal-basis cache: hits, misses, keys, and damaged files."""

import h5py
import numpy as np
import pytest

from modalsuper.modal.cache import CacheWarning, basis_key, get_basis
from modalsuper.cache import cache_dir, content_hash
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh


@pytest.fixture(scope="module")
def model():
    return FEModel.from_body(box_mesh(1.0, 0.3, 0.2, n=(4, 1, 1), order=2), Material(1e6, 0.3, 1000.0))


def _files(d):
    return sorted((d / "bases").glob("*.h5"))


def test_second_call_reads_the_same_basis(tmp_path, model):
    a = get_basis(model, n_modes=6, cache_dir_path=tmp_path)
    b = get_basis(model, n_modes=6, cache_dir_path=tmp_path)
    assert not a.info["cache_hit"] and b.info["cache_hit"]
    np.testing.assert_array_equal(a.omega, b.omega)
    np.testing.assert_array_equal(a.phi, b.phi)
    np.testing.assert_array_equal(a.phi0, b.phi0)
    assert a.rigid_labels == b.rigid_labels
    assert len(_files(tmp_path)) == 1
    assert not list((tmp_path / "bases").glob("*.tmp"))  # atomic write leaves no temporary


def test_key_depends_on_everything_that_determines_the_basis(model):
    k = basis_key(model, n_modes=6)
    assert k == basis_key(model, n_modes=6)
    assert k != basis_key(model, n_modes=7)
    assert k != basis_key(model, f_max=10.0)
    assert k != basis_key(model, n_modes=6, tol_eig=1e-8)
    other = FEModel.from_body(model.body, Material(1.1e6, 0.3, 1000.0))
    assert k != basis_key(other, n_modes=6)
    moved = FEModel.from_body(box_mesh(1.0, 0.3, 0.2, n=(4, 1, 1), order=2, origin=(1e-9, 0, 0)),
                              Material(1e6, 0.3, 1000.0))
    assert k != basis_key(moved, n_modes=6)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "flip_value", "wrong_key"])
def test_damaged_file_warns_and_recomputes(tmp_path, model, damage):
    good = get_basis(model, n_modes=6, cache_dir_path=tmp_path)
    (path,) = _files(tmp_path)
    if damage == "truncate":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x00not hdf5" * 100)
    elif damage == "flip_value":
        with h5py.File(path, "r+") as f:
            f["omega"][0] = f["omega"][0] * 1.5
    else:
        with h5py.File(path, "r+") as f:
            f.attrs["key"] = "0" * 32
    with pytest.warns(CacheWarning, match="unusable"):
        again = get_basis(model, n_modes=6, cache_dir_path=tmp_path)
    assert not again.info["cache_hit"]
    np.testing.assert_allclose(again.omega, good.omega, rtol=1e-12)
    # the recomputed basis replaced the damaged file
    assert get_basis(model, n_modes=6, cache_dir_path=tmp_path).info["cache_hit"]


def test_cache_location_argument_env_default(tmp_path, monkeypatch):
    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path / "env"))
    assert cache_dir() == tmp_path / "env"
    assert cache_dir(tmp_path / "arg") == tmp_path / "arg"
    monkeypatch.delenv("MODALSUPER_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir(sub="bases") == tmp_path / "xdg" / "modalsuper" / "bases"


def test_content_hash_sees_dtype_shape_and_values():
    a = np.arange(6.0)
    assert content_hash(a) == content_hash(a.copy())
    assert content_hash(a) != content_hash(a.reshape(2, 3))
    assert content_hash(a) != content_hash(a.astype(np.float32))
    b = a.copy()
    b[3] = np.nextafter(b[3], 10)
    assert content_hash(a) != content_hash(b)
