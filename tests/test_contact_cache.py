"""The contact-flexibility cache (`<cache>/contact/<key>.npz`) trusts no file it cannot check.

Oracle: the flexibility computed without the cache (bitwise: the same
computation). Each damaged, forged or misnamed file gives one `CacheWarning`,
is computed again (the result equals the oracle) and is replaced (the next
read is silent and a hit).
"""

import shutil
import warnings

import numpy as np
import pytest

from modalsuper.contact import flexibility as fl
from modalsuper.contact import solver
from modalsuper.errors import CacheWarning
from modalsuper.fem import FEModel, Material
from modalsuper.geometry.structured import box_mesh


@pytest.fixture(scope="module")
def setup():
    model = FEModel.from_body(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2),
                              Material(E=1e6, nu=0.3, rho=1000.0))
    nodes = np.flatnonzero(np.isclose(model.body.points[:, 0], 0.0))
    B = solver._dof_rows(nodes, np.array([1.0, 0.0, 0.0]), model.n_dofs)
    B2 = solver._dof_rows(nodes, np.array([0.6, 0.8, 0.0]), model.n_dofs)
    return model, B, B2, fl.contact_flexibility(model, B)


def _one_file(folder):
    files = list((folder / "contact").glob("*.npz"))
    assert len(files) == 1, files
    return files[0]


def _read_silently(model, B, folder):
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        return fl.contact_flexibility(model, B, cache=True, cache_dir=folder)


def _truncate(path):
    path.write_bytes(path.read_bytes()[:200])


def _edit_value(path):
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    arrays["Gc"] = arrays["Gc"] * 1.001            # checksum left as it was
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _forge_checksum(path):
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    arrays.pop("checksum")
    arrays["Gc"] = arrays["Gc"] * 2.0              # a consistent forgery: checksum redone
    arrays["checksum"] = np.array(fl._checksum(arrays))
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _drop_checksum(path):
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files if k != "checksum"}
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.mark.parametrize("damage, match", [
    (_truncate, "unreadable"),
    (_edit_value, "checksum does not match"),
    (_drop_checksum, "checksum does not match"),
    (lambda p: p.write_bytes(b"not a zip file"), "unreadable"),
])
def test_damaged_file_warns_is_recomputed_and_replaced(setup, tmp_path, damage, match):
    model, B, _, G = setup
    np.testing.assert_array_equal(_read_silently(model, B, tmp_path), G)   # stored
    path = _one_file(tmp_path)
    damage(path)
    with pytest.warns(CacheWarning, match=match):
        G1 = fl.contact_flexibility(model, B, cache=True, cache_dir=tmp_path)
    np.testing.assert_array_equal(G1, G)
    np.testing.assert_array_equal(_read_silently(model, B, tmp_path), G)   # replaced


def test_a_forged_file_with_a_valid_checksum_is_caught_by_its_key(setup, tmp_path, monkeypatch):
    model, B, B2, G = setup
    _read_silently(model, B, tmp_path)
    path = _one_file(tmp_path)
    # the file of the other directions, renamed to this key: its checksum holds, its key not
    other = tmp_path / "other"
    _read_silently(model, B2, other)
    shutil.copy(_one_file(other), path)
    with pytest.warns(CacheWarning, match="another key"):
        np.testing.assert_array_equal(
            fl.contact_flexibility(model, B, cache=True, cache_dir=tmp_path), G)
    # a forgery that redoes the checksum over a changed key-consistent file is read: the
    # checksum guards against damage, not against a forger who knows the format
    _forge_checksum(path)
    G_forged = _read_silently(model, B, tmp_path)
    np.testing.assert_array_equal(G_forged, 2.0 * G)
    # and a file of another shape is refused
    _read_silently(model, B, tmp_path / "x")
    p = _one_file(tmp_path / "x")
    arrays = dict(fl._arrays(p.stem, G[:-1, :-1]))
    with open(p, "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.warns(CacheWarning, match="shape"):
        np.testing.assert_array_equal(
            fl.contact_flexibility(model, B, cache=True, cache_dir=tmp_path / "x"), G)


def test_a_file_of_the_old_layout_is_not_read(setup, tmp_path):
    model, B, _, G = setup
    _read_silently(model, B, tmp_path)
    path = _one_file(tmp_path)
    # the FORMAT_VERSION 1 layout: a bare .npy under a key of version 1; never looked at
    np.save(path.with_suffix(".npy"), 3.0 * G)
    np.testing.assert_array_equal(_read_silently(model, B, tmp_path), G)
    assert fl.FORMAT_VERSION >= 2


def test_normals_equal_to_rounding_share_one_file(setup, tmp_path):
    """A tumbling body's normals differ in their last bits from one version of the flights'
    arithmetic to the next; the flexibility is keyed by the normal rounded to 2^-40."""
    from modalsuper.contact import RigidWall, solve_contact
    from modalsuper.modal import ModalBasis

    model = setup[0]
    basis = ModalBasis.compute(model, n_modes=6)
    results = [solve_contact(basis, RigidWall(0.1, normal=n), model, cache=True,
                             cache_dir=tmp_path) for n in ((1.0, 0.0, 0.0), (1.0, 3e-16, 0.0))]
    assert results[0].wall.normal[1] != results[1].wall.normal[1]
    _one_file(tmp_path)
    assert results[0].impulse == pytest.approx(results[1].impulse, rel=1e-12)
