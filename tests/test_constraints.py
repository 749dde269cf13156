"""The rigid insert u = T q: rigid on the insert, identity elsewhere, the null space it leaves."""

import numpy as np
import pytest

from modalsuper.fem.constraints import MOTIONS, RigidInsert
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh, cells_in_box

MAT = Material(E=1.0e6, nu=0.3, rho=1000.0)
BLOCK = Material(E=1.0e6, nu=0.3, rho=3000.0)
L, B, C = 1.0, 0.8, 0.6


def _body(order=1, n=(4, 4, 4)):
    body = box_mesh(L, B, C, n=n, order=order)
    insert = cells_in_box(body, (0.25 * L, 0.25 * B, 0.25 * C), (0.75 * L, 0.75 * B, 0.75 * C))
    rest = np.setdiff1d(np.arange(body.n_cells), insert)
    return body.with_regions(insert=insert, flesh=rest)


BODY = _body()


def _insert_motion(model, u):
    """Least-squares (t, theta) of the insert nodes' displacement and the residual."""
    nodes = model.constraint.nodes(model.body)
    d = model.body.points[nodes] - np.asarray(model.constraint.reference)
    A = np.zeros((nodes.size, 3, 6))
    A[:, :, :3] = np.eye(3)
    for k in range(3):
        A[:, :, 3 + k] = np.cross(np.eye(3)[k], d)
    A = A.reshape(-1, 6)
    b = u.reshape(-1, 3)[nodes].ravel()
    g = np.linalg.lstsq(A, b, rcond=None)[0]
    return g, np.linalg.norm(A @ g - b) / max(np.linalg.norm(b), 1e-300)


@pytest.mark.parametrize("free", [("x",), ("x", "rz"), ("y", "rx", "z"), MOTIONS])
def test_T_maps_q_to_rigid_insert_motion(free):
    model = FEModel.from_body(BODY, MAT, constraint=RigidInsert(free=free))
    nodes = model.constraint.nodes(BODY)
    n_el = model.n_dofs - 3 * nodes.size
    assert model.T.shape == (model.n_dofs, n_el + len(free)) == (model.n_dofs, model.n_q)
    q = np.random.default_rng(1).normal(size=model.n_q)
    u = model.expand(q)
    g, res = _insert_motion(model, u)
    assert res < 1e-13
    canonical = [m for m in MOTIONS if m in free]
    np.testing.assert_allclose(g[[MOTIONS.index(m) for m in canonical]], q[n_el:], rtol=1e-12)
    held = [j for j, m in enumerate(MOTIONS) if m not in free]
    assert np.all(np.abs(g[held]) < 1e-12 * np.abs(q).max())
    # identity on the other DOFs, in their original order
    slave = np.zeros(BODY.n_points, bool)
    slave[nodes] = True
    others = (3 * np.flatnonzero(~slave)[:, None] + np.arange(3)).ravel()
    np.testing.assert_array_equal(u[others], q[:n_el])


def test_x_only_block_reduced_null_space_and_mass():
    model = FEModel.from_body(BODY, {"insert": BLOCK, "flesh": MAT}, constraint=RigidInsert())
    K_r, M_r = model.reduced()
    assert abs(K_r - K_r.T).max() == 0 and abs(M_r - M_r.T).max() == 0
    ev = np.linalg.eigvalsh(K_r.toarray())
    assert int(np.sum(ev < 1e-10 * ev.max())) == 1
    assert ev.min() > -1e-12 * ev.max()
    H = model.rigid_modes_reduced()
    assert H.shape == (model.n_q, 1)
    R, labels = model.rigid_modes_free()
    assert labels == ("x",)
    np.testing.assert_allclose(model.expand(H), R, atol=1e-15)
    ex = np.zeros(model.n_dofs)
    ex[0::3] = 1.0
    np.testing.assert_allclose(R[:, 0], ex, atol=1e-15)  # the x translation of the whole body
    normK = np.abs(K_r).sum(axis=1).max()
    assert np.linalg.norm(K_r @ H) / (normK * np.linalg.norm(H)) < 1e-12
    h = H[:, 0]
    assert h @ (M_r @ h) == pytest.approx(model.total_mass, rel=1e-13)


@pytest.mark.parametrize("free, dim", [(("rx",), 1), (("y", "rz"), 2), (MOTIONS, 6)])
def test_null_space_dimension_equals_free_motions(free, dim):
    model = FEModel.from_body(BODY, MAT, constraint=RigidInsert(free=free, reference=(0.4, 0.5, 0.3)))
    K_r, _ = model.reduced()
    ev = np.linalg.eigvalsh(K_r.toarray())
    assert int(np.sum(ev < 1e-10 * ev.max())) == dim
    H = model.rigid_modes_reduced()
    assert H.shape == (model.n_q, dim)
    normK = np.abs(K_r).sum(axis=1).max()
    assert np.all(np.linalg.norm(K_r @ H, axis=0) / (normK * np.linalg.norm(H, axis=0)) < 1e-12)
    # the expanded null space is made of rigid motions of the whole body
    R, labels = model.rigid_modes_free()
    assert labels == tuple(m for m in MOTIONS if m in free)
    assert np.all(np.linalg.norm(model.K @ R, axis=0) / np.linalg.norm(R, axis=0) < 1e-9 * normK)
    np.testing.assert_allclose(model.expand(H), R, atol=1e-14)


def test_p2_x_only_block():
    body = _body(order=2, n=(4, 2, 2))
    model = FEModel.from_body(body, MAT, constraint=RigidInsert(free="x"))
    K_r, M_r = model.reduced()
    ev = np.linalg.eigvalsh(K_r.toarray())
    assert int(np.sum(ev < 1e-10 * ev.max())) == 1
    h = model.rigid_modes_reduced()[:, 0]
    assert h @ (M_r @ h) == pytest.approx(MAT.rho * L * B * C, rel=1e-13)


def test_default_reference_is_region_centre_of_mass():
    body = BODY.with_regions(half=cells_in_box(BODY, (0, 0, 0), (L / 2, B, C)),
                             other=cells_in_box(BODY, (L / 2, 0, 0), (L, B, C)))
    # a block in the lower half of x, one density
    ins = RigidInsert(region="half", free=("x",))
    model = FEModel.from_body(body, MAT, constraint=ins)
    np.testing.assert_allclose(model.constraint.reference, [L / 4, B / 2, C / 2], rtol=1e-13)
    assert ins.reference is None  # the given value is untouched
    given = RigidInsert(region="half", reference=(0.1, 0.2, 0.3))
    assert FEModel.from_body(body, MAT, constraint=given).constraint.reference == (0.1, 0.2, 0.3)


def test_validation_errors():
    with pytest.raises(ValueError, match=r"unknown motion\(s\) \['w'\]"):
        RigidInsert(free=("x", "w"))
    with pytest.raises(ValueError, match="at least one motion"):
        RigidInsert(free=())
    with pytest.raises(ValueError, match="names a motion twice"):
        RigidInsert(free=("x", "x"))
    with pytest.raises(ValueError, match="reference must be 3 finite"):
        RigidInsert(reference=(0.0, np.nan, 0.0))
    with pytest.raises(TypeError, match="region must be a non-empty string"):
        RigidInsert(region="")
    with pytest.raises(KeyError, match="'block' is not a region of the body; known regions"):
        FEModel.from_body(BODY, MAT, constraint=RigidInsert(region="block"))
    empty = BODY.with_regions(nothing=np.array([], dtype=int))
    with pytest.raises(ValueError, match="'nothing' has no cells"):
        FEModel.from_body(empty, MAT, constraint=RigidInsert(region="nothing"))
    everything = BODY.with_regions(all=np.arange(BODY.n_cells))
    with pytest.raises(ValueError, match="holds every node"):
        FEModel.from_body(everything, MAT, constraint=RigidInsert(region="all"))
    with pytest.raises(TypeError, match="constraint must be a RigidInsert"):
        FEModel.from_body(BODY, MAT, constraint="insert")


def test_a_model_with_an_insert_survives_pickling_frozen_as_built():
    """FEModel.__reduce__ and Body.__reduce__ (the demo sends a variant's run between
    processes): the same matrices, maps and insert; every array and map read-only again;
    the cache of derived matrices not carried over."""
    import pickle
    from types import MappingProxyType

    body = BODY.with_landmarks(nose=(0.1, 0.2, 0.3)).with_node_sets(patch=[0, 3, 5])
    model = FEModel.from_body(body, {"insert": BLOCK, "flesh": MAT},
                              constraint=RigidInsert("insert", free=("x", "rz")))
    model.reduced()                                   # fills model._cache
    model._cache["model_cache_hit"] = True            # as modalsuper.fem.cache sets it
    copy = pickle.loads(pickle.dumps(model))
    for name in ("K", "M", "T"):
        a, b = getattr(model, name), getattr(copy, name)
        assert (a != b).nnz == 0 and a.shape == b.shape, name
        assert not any(x.flags.writeable for x in (b.data, b.indices, b.indptr)), name
    assert copy.constraint == model.constraint and copy.assembler == model.assembler
    assert isinstance(copy.materials, MappingProxyType) and dict(copy.materials) == dict(
        model.materials)
    np.testing.assert_array_equal(copy.material_index, model.material_index)
    assert not copy.material_index.flags.writeable and not copy.curved.flags.writeable
    assert copy._cache == {"model_cache_hit": True}   # the derived matrices left behind
    b = copy.body
    np.testing.assert_array_equal(b.points, body.points)
    np.testing.assert_array_equal(b.cells, body.cells)
    assert not b.points.flags.writeable and not b.cells.flags.writeable
    for name in ("regions", "landmarks", "node_sets"):
        got, want = getattr(b, name), getattr(body, name)
        assert isinstance(got, MappingProxyType) and set(got) == set(want), name
        for k in want:
            np.testing.assert_array_equal(got[k], want[k])
            assert not got[k].flags.writeable, (name, k)


def test_a_basis_survives_pickling_read_only():
    """ModalBasis.__setstate__: the arrays of an unpickled basis are read-only again, and the
    derived `all_modes` ([phi0, phi], formed once, read-only) is not pickled."""
    import pickle

    from modalsuper.modal.basis import ModalBasis

    basis = ModalBasis.compute(FEModel.from_body(box_mesh(1.0, 0.3, 0.2, n=(2, 1, 1), order=2),
                                                 MAT), n_modes=4)
    small = len(pickle.dumps(basis))
    assert basis.all_modes is basis.all_modes                 # formed once
    np.testing.assert_array_equal(basis.all_modes, np.hstack([basis.phi0, basis.phi]))
    assert not basis.all_modes.flags.writeable
    assert len(pickle.dumps(basis)) == small                  # derived: not pickled
    copy = pickle.loads(pickle.dumps(basis))
    for name in ("omega", "phi", "phi0", "mode_numbers"):
        np.testing.assert_array_equal(getattr(copy, name), getattr(basis, name))
        assert not getattr(copy, name).flags.writeable, name
    assert copy.rigid_labels == basis.rigid_labels and copy.info == basis.info
    np.testing.assert_array_equal(copy.all_modes, basis.all_modes)
