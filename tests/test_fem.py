"""Material, FEModel assembly: exactness, invariants, and the two assemblers agreeing."""

import math

import numpy as np
import pytest

from modalsuper.fem import _assembly as asm
from modalsuper.fem.model import FEModel, LockingWarning, Material, curved_cells
from modalsuper.geometry.body import Body
from modalsuper.geometry.structured import box_mesh, cells_in_box

MAT = Material(E=2.0e6, nu=0.3, rho=1100.0)
SOFT = Material(E=5.0e5, nu=0.25, rho=700.0)
L, B, C = 1.0, 0.6, 0.4


def _curved(body, amp=0.08, interior_only=False, seed=0):
    """Move the edge nodes of a P2 box off their midpoints (curved cells)."""
    rng = np.random.default_rng(seed)
    pts = body.points.copy()
    edge_nodes = np.unique(body.cells[:, 4:])
    lo, hi = body.bounds
    on_boundary = np.any(np.isclose(pts[edge_nodes], lo) | np.isclose(pts[edge_nodes], hi), axis=1)
    move = edge_nodes[~on_boundary] if interior_only else edge_nodes
    h = np.min((hi - lo) / 2.0 / np.array([4, 3, 2]))  # half the smallest cell size
    pts[move] += amp * h * rng.uniform(-1.0, 1.0, size=(move.size, 3))
    return Body(pts, body.cells, regions=body.regions)


def _two_materials(body):
    left = cells_in_box(body, (-1, -1, -1), (L / 2, 2, 2))
    right = np.setdiff1d(np.arange(body.n_cells), left)
    return body.with_regions(left=left, right=right), {"left": MAT, "right": SOFT}


def _bodies():
    b1 = box_mesh(L, B, C, n=(4, 3, 2), order=1)
    b2 = box_mesh(L, B, C, n=(4, 2, 2), order=2)
    return {"P1": b1, "P2": b2, "P2-curved": _curved(b2)}


BODIES = _bodies()


# -- quadrature ---------------------------------------------------------------------
@pytest.mark.parametrize("degree", [1, 2, 4, 7])
def test_tet_rule_exact(degree):
    xi, w = asm.tet_rule(degree)
    assert np.all(w > 0) and w.sum() == pytest.approx(1 / 6, rel=1e-15)
    for d in range(degree + 1):
        for a in range(d + 1):
            for b in range(d + 1 - a):
                c = d - a - b
                exact = math.factorial(a) * math.factorial(b) * math.factorial(c) / math.factorial(d + 3)
                got = np.sum(w * xi[:, 0] ** a * xi[:, 1] ** b * xi[:, 2] ** c)
                assert got == pytest.approx(exact, rel=1e-13)


# -- Material -------------------------------------------------------------------
def test_material_properties():
    m = Material(E=210e9, nu=0.3, rho=7850.0)
    assert m.lam == pytest.approx(210e9 * 0.3 / (1.3 * 0.4))
    assert m.mu == pytest.approx(210e9 / 2.6)
    assert m.c_p == pytest.approx(math.sqrt((m.lam + 2 * m.mu) / 7850.0))
    assert m.c_s == pytest.approx(math.sqrt(m.mu / 7850.0))
    assert m.c_bar == pytest.approx(math.sqrt(210e9 / 7850.0))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(E=0.0, nu=0.3, rho=1.0), r"E=0.0 Pa is invalid: need finite E > 0"),
        (dict(E=-1.0, nu=0.3, rho=1.0), r"E=-1.0"),
        (dict(E=np.inf, nu=0.3, rho=1.0), r"E=inf"),
        (dict(E=1.0, nu=0.5, rho=1.0), r"nu=0.5 is invalid: need finite -1 < nu < 0.5"),
        (dict(E=1.0, nu=-1.0, rho=1.0), r"nu=-1.0"),
        (dict(E=1.0, nu=float("nan"), rho=1.0), r"nu=nan"),
        (dict(E=1.0, nu=0.3, rho=0.0), r"rho=0.0 kg/m\^3 is invalid: need finite rho > 0"),
    ],
)
def test_material_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        Material(**kw)


def test_material_type_and_locking_warning():
    with pytest.raises(TypeError, match="E must be a real number"):
        Material(E="1e6", nu=0.3, rho=1.0)
    with pytest.warns(LockingWarning, match="volumetric locking"):  # at assembly: P1 or P2
        FEModel.from_body(BODIES["P1"], Material(E=1e6, nu=0.46, rho=1000.0))


# -- mass ---------------------------------------------------------------------
@pytest.mark.parametrize("name", ["P1", "P2"])
def test_mass_is_rho_volume(name):
    body = BODIES[name]
    model = FEModel.from_body(body, MAT)
    V = L * B * C
    for k in range(3):  # every component block carries the whole mass
        assert model.M[k::3, k::3].sum() == pytest.approx(MAT.rho * V, rel=1e-13)
    assert model.total_mass == pytest.approx(MAT.rho * V, rel=1e-13)
    np.testing.assert_allclose(model.center_of_mass, [L / 2, B / 2, C / 2], rtol=1e-13)
    assert model.M[0::3, 1::3].count_nonzero() == 0  # components are not coupled


def test_mass_multi_material():
    body, mats = _two_materials(BODIES["P2"])
    model = FEModel.from_body(body, mats)
    V = L * B * C
    assert model.total_mass == pytest.approx((MAT.rho + SOFT.rho) * V / 2, rel=1e-13)
    xc = (MAT.rho * L / 4 + SOFT.rho * 3 * L / 4) / (MAT.rho + SOFT.rho)
    np.testing.assert_allclose(model.center_of_mass, [xc, B / 2, C / 2], rtol=1e-13)


def test_mass_exact_on_curved_cells(monkeypatch):
    # interior edge nodes moved: the curved cells still tile the box exactly
    body = _curved(BODIES["P2"], amp=0.15, interior_only=True)
    assert curved_cells(body).sum() > 0
    model = FEModel.from_body(body, MAT)
    assert model.total_mass == pytest.approx(MAT.rho * L * B * C, rel=1e-13)
    np.testing.assert_allclose(model.center_of_mass, [L / 2, B / 2, C / 2], rtol=1e-13)
    mass, moment = asm.cell_mass_moments(body.points, body.cells, np.full(body.n_cells, MAT.rho),
                                         model.curved)
    assert mass.sum() == pytest.approx(model.total_mass, rel=1e-13)
    # a higher-degree rule changes nothing: the degree-7 mass is exact
    monkeypatch.setitem(asm.RULE_DEGREES[2], "curved", 9)
    M9 = FEModel.from_body(body, MAT).M
    assert abs(M9 - model.M).max() <= 1e-13 * abs(model.M).max()


# -- stiffness ------------------------------------------------------------------
@pytest.mark.parametrize("name", list(BODIES))
def test_rigid_motions_in_null_space_and_symmetry(name):
    model = FEModel.from_body(BODIES[name], MAT)
    K = model.K
    assert K.shape == (model.n_dofs, model.n_dofs) and K.dtype == np.float64
    assert abs(K - K.T).max() == 0.0  # exactly symmetric (upper part mirrored)
    assert abs(model.M - model.M.T).max() == 0.0
    R = model.rigid_modes()
    assert R.shape == (model.n_dofs, 6)
    normK = np.abs(K).sum(axis=1).max()
    rel = np.linalg.norm(K @ R, axis=0) / (normK * np.linalg.norm(R, axis=0))
    assert np.all(rel < 1e-12), rel


@pytest.mark.parametrize("order, n", [(1, (2, 2, 2)), (2, (2, 1, 1))])
def test_psd_with_six_dimensional_null_space(order, n):
    model = FEModel.from_body(box_mesh(L, B, C, n=n, order=order), MAT)
    ev = np.linalg.eigvalsh(model.K.toarray())
    assert ev.min() > -1e-12 * ev.max()
    assert int(np.sum(ev < 1e-10 * ev.max())) == 6


@pytest.mark.parametrize("name", list(BODIES))
def test_patch_test_constant_strain_energy(name):
    body = BODIES[name]
    model = FEModel.from_body(body, MAT)
    A = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.2, 0.6, 0.8]]) * 1e-3
    u = (body.points @ A.T).ravel()  # u(x) = A x, interleaved
    eps = 0.5 * (A + A.T)
    volume = model.total_mass / MAT.rho  # curved boundary: not the box volume
    energy = 0.5 * (MAT.lam * np.trace(eps) ** 2 + 2 * MAT.mu * np.sum(eps * eps)) * volume
    assert 0.5 * u @ (model.K @ u) == pytest.approx(energy, rel=1e-12)


@pytest.mark.parametrize("name", list(BODIES) + ["P2-curved-multi"])
def test_numba_and_skfem_agree(name):
    if name == "P2-curved-multi":
        body, mat = _two_materials(BODIES["P2-curved"])
    else:
        body, mat = BODIES[name], MAT
    a = FEModel.from_body(body, mat, assembler="numba")
    b = FEModel.from_body(body, mat, assembler="skfem")
    for A, Bm in ((a.K, b.K), (a.M, b.M)):
        assert abs(A - Bm).max() <= 1e-12 * abs(A).max()


# -- layout, validation, frozen ---------------------------------------------------------
def test_dof_layout_and_rigid_modes_columns():
    body = BODIES["P1"]
    model = FEModel.from_body(body, MAT)
    R = model.rigid_modes().reshape(body.n_points, 3, 6)
    d = body.points - model.center_of_mass
    np.testing.assert_array_equal(R[:, :, 0], np.tile([1.0, 0, 0], (body.n_points, 1)))
    np.testing.assert_allclose(R[:, :, 5], np.column_stack([-d[:, 1], d[:, 0], 0 * d[:, 0]]))
    np.testing.assert_allclose(R[:, :, 3], np.cross([1.0, 0, 0], d))
    assert model.n_q == model.n_dofs and model.T is None
    K_r, M_r = model.reduced()
    assert K_r is model.K and M_r is model.M
    q = np.arange(model.n_dofs, dtype=float)
    np.testing.assert_array_equal(model.expand(q), q)
    with pytest.raises(ValueError, match="q must have shape"):
        model.expand(np.zeros(3))


def test_model_is_read_only():
    model = FEModel.from_body(BODIES["P1"], MAT)
    with pytest.raises(ValueError):
        model.K.data[0] = 1.0
    with pytest.raises(AttributeError):
        model.K = None
    # ordinary algebra still works on the read-only matrices
    A = (model.K - (-1.0) * model.M).tocsc()
    assert A.shape == model.K.shape


def test_material_map_errors():
    body = BODIES["P1"]
    left = cells_in_box(body, (-1, -1, -1), (L / 2, 2, 2))
    b = body.with_regions(left=left, all=np.arange(body.n_cells))
    with pytest.raises(ValueError, match=r"0 cell\(s\) uncovered, %d covered more than once" % left.size):
        FEModel.from_body(b, {"left": MAT, "all": SOFT})
    with pytest.raises(ValueError, match=r"%d cell\(s\) uncovered, 0 covered" % (body.n_cells - left.size)):
        FEModel.from_body(b, {"left": MAT})
    with pytest.raises(KeyError, match="region 'nope'"):
        FEModel.from_body(b, {"nope": MAT})
    with pytest.raises(TypeError, match="must be a Material"):
        FEModel.from_body(b, {"all": 3.0})
    with pytest.raises(ValueError, match="assembler must be one of"):
        FEModel.from_body(body, MAT, assembler="fortran")


def test_geometry_errors():
    body = box_mesh(1.0, 1.0, 1.0, n=1)
    pts = np.vstack([body.points, [[5.0, 5.0, 5.0]]])
    with pytest.raises(ValueError, match="1 orphan node"):
        FEModel.from_body(Body(pts, body.cells), MAT)
    flipped = body.cells.copy()
    flipped[0, [1, 2]] = flipped[0, [2, 1]]
    with pytest.raises(ValueError, match="1 cell\\(s\\) are inverted"):
        FEModel.from_body(Body(body.points, flipped), MAT)


def test_jacobian_dets_match_lapack():
    """`jacobian_dets` (one product, cofactor expansion) against np.linalg.det per point."""
    from modalsuper.geometry.shape_functions import dshape

    body = _curved(BODIES["P2"], amp=0.3)
    xi, _ = asm.tet_rule(asm.RULE_DEGREES[2]["curved"])
    dN = np.stack([dshape(2, x) for x in xi])
    X = body.points[body.cells]
    ref = np.linalg.det(np.einsum("mai,qak->mqik", X, dN))
    got = asm.jacobian_dets(X, dN)
    assert got.shape == (body.n_cells, xi.shape[0])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_inverted_curved_cell_is_an_error():
    """A straight-sided cell whose edge node is pushed past a vertex folds: caught per point."""
    body = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    assert Body(body.points, body.cells).signed_volumes().min() > 0
    pts = body.points.copy()
    a, b, m = body.cells[0, 0], body.cells[0, 1], body.cells[0, 4]   # edge 0-1, its mid node
    pts[m] = pts[b] + 0.6 * (pts[b] - pts[a])                          # beyond vertex 1
    folded = Body(pts, body.cells)
    assert curved_cells(folded)[0]
    with pytest.raises(ValueError, match="cell\\(s\\) are inverted"):
        FEModel.from_body(folded, MAT)


def test_node_numbering_does_not_matter():
    """Shuffled node numbers (vertices and edge nodes interleaved, as gmsh writes them)."""
    body = _curved(BODIES["P2"])
    rng = np.random.default_rng(3)
    new_of_old = rng.permutation(body.n_points)
    pts = np.empty_like(body.points)
    pts[new_of_old] = body.points
    shuffled = Body(pts, new_of_old[body.cells])
    ref = FEModel.from_body(body, MAT)
    dof = (3 * new_of_old[:, None] + np.arange(3)).ravel()  # new dof of old dof
    for assembler in ("numba", "skfem"):
        m = FEModel.from_body(shuffled, MAT, assembler=assembler)
        for A, A0 in ((m.K, ref.K), (m.M, ref.M)):
            back = A[dof][:, dof]
            assert abs(back - A0).max() <= 1e-12 * abs(A0).max()
