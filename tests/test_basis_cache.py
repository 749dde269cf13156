"""The HDF5 modal-basis cache: hits, misses, keys, and damaged files.

Every stored array and every stored attribute is damaged once (the file must be refused and the
basis recomputed), and every ingredient of the key is varied once (the key must change): a key
that ignored one of them would hand one model's basis to another.
"""

import json

import h5py
import numpy as np
import pytest

from modalsuper.cache import cache_dir, content_hash
from modalsuper.fem.constraints import RigidInsert
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh, cells_in_box
from modalsuper.modal import cache as basis_cache
from modalsuper.modal.cache import CacheWarning, basis_key, get_basis

MAT = Material(1e6, 0.3, 1000.0)
SOFT = Material(5e5, 0.3, 1000.0)


def _body(origin=(0.0, 0.0, 0.0)):
    """A P2 bar of four hexahedra, regions: the halves ``a``/``b``, and two candidate inserts
    with one centre of mass, (0.5, 0.15, 0.1): the middle hexahedra and the end ones."""
    body = box_mesh(1.0, 0.3, 0.2, n=(4, 1, 1), order=2, origin=origin)
    o = np.asarray(origin)
    return body.with_regions(
        a=cells_in_box(body, o + (0, 0, 0), o + (0.5, 0.3, 0.2)),
        b=cells_in_box(body, o + (0.5, 0, 0), o + (1.0, 0.3, 0.2)),
        middle=cells_in_box(body, o + (0.25, 0, 0), o + (0.75, 0.3, 0.2)),
        ends=np.setdiff1d(np.arange(body.n_cells),
                          cells_in_box(body, o + (0.25, 0, 0), o + (0.75, 0.3, 0.2))))


BODY = _body()
REF = (0.5, 0.15, 0.1)


@pytest.fixture(scope="module")
def model():
    """A P1 bar of 60 DOFs: the dense eigen-solver path, so each recompute is quick."""
    return FEModel.from_body(box_mesh(1.0, 0.3, 0.2, n=(4, 1, 1), order=1), MAT)


def _files(d):
    return sorted((d / "bases").glob("*.h5"))


def test_second_call_reads_the_same_basis(tmp_path, model):
    a = get_basis(model, n_modes=6, cache_dir=tmp_path)
    b = get_basis(model, n_modes=6, cache_dir=tmp_path)
    assert not a.info["cache_hit"] and b.info["cache_hit"]
    np.testing.assert_array_equal(a.omega, b.omega)
    np.testing.assert_array_equal(a.phi, b.phi)
    np.testing.assert_array_equal(a.phi0, b.phi0)
    np.testing.assert_array_equal(a.mode_numbers, b.mode_numbers)
    assert a.rigid_labels == b.rigid_labels
    assert len(_files(tmp_path)) == 1
    assert not list((tmp_path / "bases").glob("*.tmp"))  # atomic write leaves no temporary


def test_free_and_constrained_model_of_one_mesh_share_a_cache_dir(tmp_path):
    free = FEModel.from_body(BODY, MAT)
    held = FEModel.from_body(BODY, MAT, constraint=RigidInsert("middle", free=("x",)))
    for _ in range(2):  # the second round reads both from the one directory
        bf = get_basis(free, n_modes=6, cache_dir=tmp_path)
        bc = get_basis(held, n_modes=6, cache_dir=tmp_path)
        assert (bf.n_rigid, bc.n_rigid) == (6, 1)
        assert bf.rigid_labels == ("x", "y", "z", "rx", "ry", "rz") and bc.rigid_labels == ("x",)
        assert bf.info["cache_hit"] == bc.info["cache_hit"]
    assert bf.info["cache_hit"] and len(_files(tmp_path)) == 2
    assert bc.omega[0] > bf.omega[0] * 1.01  # a different spectrum, not the free one relabelled


# -- the key: each ingredient varied once ---------------------------------------------------
def _variant(change):
    """(model, keyword arguments) of the reference case with one ingredient changed."""
    body, mats, cons, kw = BODY, MAT, None, dict(n_modes=6)
    if change == "points":
        body = _body(origin=(1e-9, 0.0, 0.0))
    elif change == "cells":  # the same points, one cell's vertices listed in another order
        cells = BODY.cells.copy()
        cells[0] = cells[0, [1, 2, 0, 3, 5, 6, 4, 8, 9, 7]]  # an even permutation: orientation kept
        body = type(BODY)(BODY.points, cells, BODY.regions)
    elif change == "mesh":
        body = box_mesh(1.0, 0.3, 0.2, n=(5, 1, 1), order=2)
    elif change == "E":
        mats = Material(1.1e6, 0.3, 1000.0)
    elif change == "nu":
        mats = Material(1e6, 0.31, 1000.0)
    elif change == "rho":
        mats = Material(1e6, 0.3, 1001.0)
    elif change == "per region":
        mats = {"a": MAT, "b": SOFT}
    elif change == "per region swapped":
        mats = {"a": SOFT, "b": MAT}
    elif change == "insert":
        cons = RigidInsert("middle", free=("x",), reference=REF)
    elif change == "insert cells":  # another cell set under the same name, same centre of mass
        body = BODY.with_regions(middle=BODY.regions["ends"])
        cons = RigidInsert("middle", free=("x",), reference=REF)
    elif change == "insert region":
        cons = RigidInsert("ends", free=("x",), reference=REF)
    elif change == "insert free":
        cons = RigidInsert("middle", free=("x", "y"), reference=REF)
    elif change == "insert reference":
        cons = RigidInsert("middle", free=("x",), reference=(0.5, 0.15, 0.0))
    elif change == "assembler":
        return FEModel.from_body(body, mats, assembler="skfem"), kw
    elif change == "n_modes":
        kw = dict(n_modes=7)
    elif change == "f_max":
        kw = dict(f_max=10.0)
    elif change == "f_max value":
        kw = dict(f_max=10.5)
    elif change == "tol_eig":
        kw = dict(n_modes=6, tol_eig=1e-8)
    elif change == "shift_hz":
        kw = dict(n_modes=6, shift_hz=1.0)
    elif change == "shift_hz value":
        kw = dict(n_modes=6, shift_hz=2.0)
    elif change != "nothing":
        raise AssertionError(change)
    return FEModel.from_body(body, mats, constraint=cons), kw


#: Changes that must give another key, each against the reference case or the one named.
DIFFERENT = [("points", "nothing"), ("cells", "nothing"), ("mesh", "nothing"), ("E", "nothing"),
             ("nu", "nothing"), ("rho", "nothing"), ("per region", "nothing"),
             ("per region swapped", "per region"), ("insert", "nothing"),
             ("insert cells", "insert"), ("insert region", "insert"),
             ("insert free", "insert"), ("insert reference", "insert"),
             ("assembler", "nothing"), ("n_modes", "nothing"), ("f_max", "nothing"),
             ("f_max value", "f_max"), ("tol_eig", "nothing"), ("shift_hz", "nothing"),
             ("shift_hz value", "shift_hz")]


@pytest.fixture(scope="module")
def keys():
    names = {n for pair in DIFFERENT for n in pair}
    out = {}
    for name in sorted(names):
        model, kw = _variant(name)
        out[name] = basis_key(model, **kw)
    return out


@pytest.mark.parametrize("change, against", DIFFERENT, ids=[c for c, _ in DIFFERENT])
def test_key_changes_with_every_ingredient(keys, change, against):
    assert keys[change] != keys[against]


def test_key_is_a_function_of_the_values_only(keys):
    assert basis_key(_variant("nothing")[0], n_modes=6) == keys["nothing"]  # another object
    assert basis_key(FEModel.from_body(_body(), MAT), n_modes=6) == keys["nothing"]
    # and the varied cases are all different from each other, not only from their reference
    assert len({keys[c] for c, _ in DIFFERENT} | {keys["nothing"]}) == len(DIFFERENT) + 1


def test_key_sees_one_cell_material_in_the_middle_of_a_large_mesh():
    """Beyond 1000 cells numpy's repr abbreviates an array: the key must hash its bytes."""
    body = box_mesh(1.0, 0.5, 0.4, n=(10, 5, 4), order=1)  # 1200 cells
    models = []
    for split in (600, 601):
        b = body.with_regions(r1=np.arange(split), r2=np.arange(split, body.n_cells))
        models.append(FEModel.from_body(b, {"r1": MAT, "r2": SOFT}))
    assert np.flatnonzero(models[0].material_index != models[1].material_index).tolist() == [600]
    assert basis_key(models[0], n_modes=6) != basis_key(models[1], n_modes=6)
    assert content_hash([np.zeros(5000)]) != content_hash([np.eye(1, 5000, 2500)[0]])


def test_key_changes_with_the_format_version(model, monkeypatch):
    k = basis_key(model, n_modes=6)
    monkeypatch.setattr(basis_cache, "FORMAT_VERSION", basis_cache.FORMAT_VERSION + 1)
    assert basis_key(model, n_modes=6) != k


def test_insert_cells_change_the_basis_the_key_guards(tmp_path):
    """The bug the key must prevent: two inserts with one name and one reference, other cells."""
    m1, kw = _variant("insert")
    m2, _ = _variant("insert cells")
    b1 = get_basis(m1, cache_dir=tmp_path, **kw)
    b2 = get_basis(m2, cache_dir=tmp_path, **kw)
    assert not b2.info["cache_hit"]
    assert np.abs(b2.omega / b1.omega - 1).max() > 1e-3


# -- damaged files: every array and every attribute, one at a time ---------------------------
def _damage_array(name):
    def damage(f):
        a = np.array(f[name])
        flat = a.reshape(-1)
        k = flat.size // 2
        flat[k] = flat[k] + 1 if a.dtype.kind in "iu" else np.nextafter(flat[k], np.inf)
        f[name][...] = a
    return damage


def _set_attr(name, value):
    def damage(f):
        f.attrs[name] = value(f.attrs[name]) if callable(value) else value
    return damage


def _edit_info(f):
    info = json.loads(f.attrs["info"])
    info["solver"] = str(info.get("solver")) + " (edited)"
    f.attrs["info"] = json.dumps(info)


DAMAGE = {
    "omega": _damage_array("omega"),
    "phi": _damage_array("phi"),
    "phi0": _damage_array("phi0"),
    "mode_numbers": _damage_array("mode_numbers"),
    "phi shape": lambda f: (f.__delitem__("phi"), f.create_dataset("phi", data=np.zeros((3, 6)))),
    "missing phi0": lambda f: f.__delitem__("phi0"),
    "format_version": _set_attr("format_version", lambda v: int(v) + 1),
    "key": _set_attr("key", "0" * 32),
    "rigid_labels": _set_attr("rigid_labels", json.dumps(["y", "x", "z", "rx", "ry", "rz"])),
    "rigid_labels short": _set_attr("rigid_labels", json.dumps(["x"])),
    "info": _edit_info,
    "checksum": _set_attr("checksum", "0" * 32),
    "missing checksum": lambda f: f.attrs.__delitem__("checksum"),
    "missing rigid_labels": lambda f: f.attrs.__delitem__("rigid_labels"),
}


@pytest.mark.parametrize("damage", ["truncate", "garbage", *DAMAGE])
def test_damaged_file_warns_and_recomputes(tmp_path, model, damage):
    good = get_basis(model, n_modes=6, cache_dir=tmp_path)
    (path,) = _files(tmp_path)
    if damage == "truncate":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x00not hdf5" * 100)
    else:
        with h5py.File(path, "r+") as f:
            DAMAGE[damage](f)
    with pytest.warns(CacheWarning, match="unusable"):
        again = get_basis(model, n_modes=6, cache_dir=tmp_path)
    assert not again.info["cache_hit"]
    np.testing.assert_allclose(again.omega, good.omega, rtol=1e-12)
    assert again.rigid_labels == good.rigid_labels
    # the recomputed basis replaced the damaged file
    hit = get_basis(model, n_modes=6, cache_dir=tmp_path)
    assert hit.info["cache_hit"] and hit.rigid_labels == good.rigid_labels


def test_the_checksum_covers_the_metadata(tmp_path, model):
    """Rewriting a stored attribute with the checksum left alone is detected (not only arrays)."""
    get_basis(model, n_modes=6, cache_dir=tmp_path)
    (path,) = _files(tmp_path)
    key = path.stem
    basis_cache.load_basis(path, key)  # the intact file reads
    with h5py.File(path, "r+") as f:
        f.attrs["rigid_labels"] = json.dumps(["rz", "ry", "rx", "z", "y", "x"])
    with pytest.raises(ValueError, match="checksum mismatch"):
        basis_cache.load_basis(path, key)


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
