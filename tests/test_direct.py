"""Direct time integration (`modalsuper.response.direct`) against the exact semi-discrete solution.

The oracle chain:

1. the closed form of `modalsuper.response.modal` with *all* modes of a dense
   eigen-solve is checked against the matrix exponential of the
   semi-discrete ODE (augmented with the linear force of each segment) on a
   tiny model, to 1e-10;
2. every integrator is checked against that closed form on small meshes:
   the log-log slope of the error over three steps is 2 (asymptotic regime:
   the step resolves the highest mode of the mesh, ``omega_max dt <= 0.4``
   for the implicit schemes, 1 for central difference);
3. invariants: Newmark's discrete momentum balance (trapezoid of the sampled
   force, exact for average acceleration) and its energy conservation after
   the pulse; the stability limit of central difference.
"""

from __future__ import annotations

import types

import numpy as np
import pytest
import scipy.linalg as sla

from modalsuper.response import direct as D
from modalsuper.fem.constraints import RigidInsert
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh, cells_in_box
from modalsuper.loads import Haversine, Load, PointForce, Rectangle, Tabulated, WallImpact
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import modal_response
from modalsuper.sensors import Sensor, SensorSet

MAT = Material(E=1.0e7, nu=0.3, rho=1000.0)

#: Closed form with all modes against the matrix exponential (relative to max |value|).
ORACLE_RTOL = 1e-10
#: Accepted log-log slopes of second-order schemes.
SLOPE_RANGE = (1.9, 2.1)
#: Newmark's discrete momentum balance and energy, relative.
INVARIANT_RTOL = 1e-10


# -- helpers ------------------------------------------------------------------------------
def _bar(order, n):
    body = box_mesh(1.0, 0.25, 0.25, n=n, order=order)
    return FEModel.from_body(body, MAT)


def _sensors(body):
    return SensorSet.from_body(body, [Sensor("a", point=(0.0, 0.1, 0.2)),
                                      Sensor("b", point=(0.6, 0.2, 0.05)),
                                      Sensor("c", point=(0.95, 0.125, 0.125))])


def _smooth_fields(model, scale=1e-3):
    """A smooth non-rigid u0 and a v0 with rigid and elastic parts (nodal).

    Nodal interpolants of smooth functions: on a coarse mesh they hold every
    mode, the highest ones too (used where the oracle must see all modes).
    """
    x = model.body.points
    u0 = np.zeros((x.shape[0], 3))
    u0[:, 1] = scale * (x[:, 0] - 0.5) ** 2
    v0 = np.zeros((x.shape[0], 3))
    v0[:, 0] = 0.01
    v0[:, 2] = 0.2 * scale * np.cos(np.pi * x[:, 0])
    return u0.ravel(), v0.ravel()


def _low_mode_fields(model, basis, scale=1e-3):
    """u0 and v0 made of rigid motions and the lowest elastic modes only.

    The convergence tests need initial conditions the integrators resolve:
    a field holding the mesh's highest modes accumulates a phase error
    ``(omega dt)^2 omega t / 12`` far from the asymptotic regime.
    """
    phi, w = basis.phi, basis.omega
    u0 = scale * (phi[:, 0] + 0.5 * phi[:, 3]) / np.abs(phi[:, 0]).max()
    v0 = 0.01 * basis.phi0[:, 0] / np.abs(basis.phi0[:, 0]).max() + scale * w[1] * phi[:, 1] / (
        np.abs(phi[:, 1]).max())
    return u0, v0


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _slope(dts, errs):
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


@pytest.fixture(scope="module")
def p2():
    """P2 bar, 243 DOFs, its consistent and lumped semi-discrete bases, a load, sensors."""
    model = _bar(2, (4, 1, 1))
    basis, _ = D.semi_discrete_basis(model)
    basis_l, M_l = D.semi_discrete_basis(model, mass="lumped")
    T1 = 2 * np.pi / basis.omega[0]
    load = Load.build(model.body, PointForce((1.0, 0.125, 0.25)), (1, 0, -1),
                      Haversine(0.0, T1 / 2, impulse=1.0))
    return dict(model=model, basis=basis, basis_l=basis_l, M_l=M_l, T1=T1, load=load,
                sensors=_sensors(model.body))


# -- 1. the oracle: closed form with all modes = matrix exponential ---------------------------
def _expm_solution(K, M, F, pl, u0, v0, t_out):
    """u, v of M u'' + K u = F g, exact for piecewise-linear g, by matrix exponentials.

    State ``(u, v, g, s)`` with ``g' = s`` and ``s' = 0`` on each linear
    segment; sub-intervals keep ``|H| tau`` of order one.
    """
    n = K.shape[0]
    A = np.zeros((2 * n + 2, 2 * n + 2))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n, :n] = -np.linalg.solve(M, K)
    A[n:2 * n, 2 * n] = np.linalg.solve(M, F)
    A[2 * n, 2 * n + 1] = 1.0
    w_max = float(np.sqrt(np.abs(np.linalg.eigvals(A[n:2 * n, :n])).max()))
    knots = np.unique(np.concatenate([[0.0], pl.t, t_out]))
    z = np.concatenate([u0, v0, [0.0, 0.0]])
    out = {}
    for a, b in zip(knots[:-1], knots[1:]):
        ga, gb = pl.value(a), pl.value(np.nextafter(b, -np.inf))  # linear on [a, b)
        z[2 * n], z[2 * n + 1] = ga, (gb - ga) / (b - a) if b > a else 0.0
        if a in t_out:
            out[a] = z[:2 * n].copy()
        m = max(1, int(np.ceil(w_max * (b - a))))
        E = sla.expm(A * ((b - a) / m))
        for _ in range(m):
            z = E @ z
    out[knots[-1]] = z[:2 * n].copy()
    Z = np.column_stack([out[t] for t in t_out])
    return Z[:n], Z[n:]


@pytest.mark.parametrize("which", ["compute", "semi_discrete"])
def test_all_modes_closed_form_is_the_matrix_exponential(which):
    model = _bar(2, (1, 1, 1))  # 27 nodes, 81 DOFs: dense path of ModalBasis.compute
    if which == "compute":
        basis = ModalBasis.compute(model, n_modes=model.n_dofs - 6)
    else:
        basis, _ = D.semi_discrete_basis(model)
    assert basis.n_modes == model.n_dofs - 6
    hist = Tabulated([0.0, 2e-3, 5e-3, 9e-3], [0.0, 3.0, -1.0, 0.0])
    load = Load.build(model.body, PointForce((1.0, 0.1, 0.25)), (1, -1, -2), hist)
    u0, v0 = _smooth_fields(model)
    t = np.array([0.0, 1e-3, 4.5e-3, 9e-3, 2.3e-2, 7.1e-2])
    r = modal_response(basis, load, t, u0=u0, v0=v0, model=model, derivatives=(0, 1))
    assert r.info["u0_residual"] < 1e-12 and r.info["v0_residual"] < 1e-12
    U = np.column_stack([r.displacement(i) for i in range(t.size)])
    V = np.column_stack([r.velocity(i) for i in range(t.size)])
    Ue, Ve = _expm_solution(model.K.toarray(), model.M.toarray(), load.F,
                            hist.piecewise_linear(), u0, v0, t)
    assert np.abs(U - Ue).max() <= ORACLE_RTOL * np.abs(Ue).max()
    assert np.abs(V - Ve).max() <= ORACLE_RTOL * np.abs(Ve).max()


def test_semi_discrete_basis_agrees_with_modal_basis_compute():
    model = _bar(2, (4, 1, 1))
    basis, M = D.semi_discrete_basis(model)
    assert M is model.M
    assert basis.n_modes == model.n_dofs - 6
    lanczos = ModalBasis.compute(model, n_modes=12)
    np.testing.assert_allclose(basis.omega[:12], lanczos.omega, rtol=1e-10)
    P = np.hstack([basis.phi0, basis.phi])
    np.testing.assert_allclose(P.T @ (model.M @ P), np.eye(model.n_dofs), atol=1e-11)
    KP = P.T @ (model.K @ P)
    w2 = np.concatenate([np.zeros(6), basis.omega**2])
    assert np.abs(KP - np.diag(w2)).max() <= 1e-11 * w2.max()


# -- 2. convergence at second order --------------------------------------------------------------
def _convergence(case, method, mass=None, factors=(1, 2, 4), w_dt=0.4, **kw):
    model, load, ss = case["model"], case["load"], case["sensors"]
    lumped = (mass or ("lumped" if method == "central-difference" else "consistent")) == "lumped"
    basis = case["basis_l"] if lumped else case["basis"]
    mass_of = types.SimpleNamespace(M=case["M_l"]) if lumped else model
    u0, v0 = _low_mode_fields(model, basis)
    window = case["T1"]
    n0 = int(np.ceil(window * basis.omega[-1] / w_dt))
    dts, errs = [], []
    for f in factors:
        n = n0 * f
        r = D.integrate(model, load, window / n, n, method=method, mass=mass, C=ss,
                        output_every=f, u0=u0, v0=v0, **kw)
        ref = modal_response(basis, load, r.t, u0=u0, v0=v0, model=mass_of,
                             derivatives=(1,)).project(ss, "velocity")
        dts.append(r.dt)
        errs.append(_rel(r.y, ref))
    return dts, errs


@pytest.mark.parametrize("method, kw", [("newmark", {}), ("hht", {"rho_inf": 0.6}),
                                        ("generalized-alpha", {"rho_inf": 0.5}),
                                        ("generalized-alpha", {"rho_inf": 0.0})])
def test_implicit_schemes_converge_at_second_order(p2, method, kw):
    dts, errs = _convergence(p2, method, **kw)
    s = _slope(dts, errs)
    assert SLOPE_RANGE[0] < s < SLOPE_RANGE[1], (s, errs)
    assert errs[-1] < 1e-4


def test_central_difference_converges_to_the_lumped_system(p2):
    dts, errs = _convergence(p2, "central-difference", w_dt=1.0)
    s = _slope(dts, errs)
    assert SLOPE_RANGE[0] < s < SLOPE_RANGE[1], (s, errs)
    assert errs[-1] < 1e-3


def test_central_difference_with_consistent_mass(p2):
    dts, errs = _convergence(p2, "central-difference", mass="consistent", w_dt=1.0)
    s = _slope(dts, errs)
    assert SLOPE_RANGE[0] < s < SLOPE_RANGE[1], (s, errs)


def test_newmark_with_lumped_mass(p2):
    dts, errs = _convergence(p2, "newmark", mass="lumped", factors=(1, 2, 4))
    s = _slope(dts, errs)
    assert SLOPE_RANGE[0] < s < SLOPE_RANGE[1], (s, errs)


def test_p1_row_sum_central_difference_and_newmark():
    model = _bar(1, (8, 2, 2))
    basis, _ = D.semi_discrete_basis(model)
    basis_l, M_l = D.semi_discrete_basis(model, mass="lumped")
    T1 = 2 * np.pi / basis.omega[0]
    load = Load.build(model.body, PointForce((1.0, 0.125, 0.25)), (1, 0, -1),
                      Haversine(0.0, T1 / 2, impulse=1.0))
    case = dict(model=model, basis=basis, basis_l=basis_l, M_l=M_l, T1=T1, load=load,
                sensors=_sensors(model.body))
    for method, w_dt in (("newmark", 0.4), ("central-difference", 1.0)):
        dts, errs = _convergence(case, method, w_dt=w_dt)
        s = _slope(dts, errs)
        assert SLOPE_RANGE[0] < s < SLOPE_RANGE[1], (method, s, errs)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["newmark", "hht", "generalized-alpha",
                                    "central-difference"])
def test_convergence_on_a_finer_p2_bar(method):
    model = _bar(2, (6, 2, 2))  # 975 DOFs
    basis, _ = D.semi_discrete_basis(model)
    basis_l, M_l = D.semi_discrete_basis(model, mass="lumped")
    T1 = 2 * np.pi / basis.omega[0]
    load = Load.build(model.body, PointForce((1.0, 0.125, 0.25)), (1, 0, -1),
                      Haversine(0.0, T1 / 2, impulse=1.0))
    case = dict(model=model, basis=basis, basis_l=basis_l, M_l=M_l, T1=T1, load=load,
                sensors=_sensors(model.body))
    w_dt = 1.0 if method == "central-difference" else 0.4
    dts, errs = _convergence(case, method, w_dt=w_dt)
    s = _slope(dts, errs)
    assert SLOPE_RANGE[0] < s < SLOPE_RANGE[1], (s, errs)


def test_rho_inf_one_is_newmark(p2):
    model, load, ss = p2["model"], p2["load"], p2["sensors"]
    u0, v0 = _smooth_fields(model)
    ref = D.integrate(model, load, 2e-4, 100, C=ss, u0=u0, v0=v0)
    for method in ("hht", "generalized-alpha"):
        r = D.integrate(model, load, 2e-4, 100, method=method, rho_inf=1.0, C=ss, u0=u0, v0=v0)
        assert np.abs(r.y - ref.y).max() <= 1e-12 * np.abs(ref.y).max()


def test_exact_history_differs_by_the_interpolation_error(p2):
    model, load, ss = p2["model"], p2["load"], p2["sensors"]
    a = D.integrate(model, load, 2e-4, 100, C=ss)
    b = D.integrate(model, load, 2e-4, 100, C=ss, exact_history=True)
    d = _rel(a.y, b.y)
    assert 0 < d < 1e-5


# -- 3. invariants --------------------------------------------------------------------------------
def test_newmark_momentum_balance_and_energy_of_a_free_body(p2):
    model, basis = p2["model"], p2["basis"]
    R = model.rigid_modes()  # translations and rotations about the centre of mass
    rows = (model.M @ R).T  # momentum rows: y = R^T M v, 3 linear + 3 angular
    g = Haversine(0.001, 0.004, impulse=2.0)
    load = Load.build(model.body, PointForce((0.7, 0.05, 0.15)), (0.3, -0.5, 0.8), g)
    u0, v0 = _smooth_fields(model)
    dt, n = 1.3e-4, 200
    r = D.integrate(model, load, dt, n, C=rows, u0=u0, v0=v0,
                    save_steps=[60, 100, 150, -1])
    gk = load.history.piecewise_linear().value(r.t)
    trap = np.concatenate([[0.0], np.cumsum(0.5 * dt * (gk[1:] + gk[:-1]))])
    J = (R.T @ load.F)[:, None] * trap[None, :]
    P = r.y - r.y[:, :1]
    scale = np.abs(r.y).max()
    assert np.abs(P - J).max() <= INVARIANT_RTOL * scale
    # after the pulse the momenta are constant, the energy too
    after = r.t >= 0.005
    assert np.ptp(r.y[:, after], axis=1).max() <= INVARIANT_RTOL * scale
    assert np.all(r.steps * dt >= 0.005)
    Ue = r.u - basis.phi0 @ (basis.phi0.T @ (model.M @ r.u))  # rigid part out of K
    E = 0.5 * np.einsum("it,it->t", r.v, model.M @ r.v) + 0.5 * np.einsum(
        "it,it->t", Ue, model.K @ Ue)
    assert np.ptp(E) <= INVARIANT_RTOL * E.max()


def test_central_difference_stability_limit(p2):
    model, basis_l = p2["model"], p2["basis_l"]
    w_true = basis_l.omega[-1]
    w_est = D.estimate_omega_max(model)
    assert 0.99 * w_true <= w_est <= w_true * (1 + 1e-12)
    w_c = D.estimate_omega_max(model, mass="consistent")
    assert 0.99 * p2["basis"].omega[-1] <= w_c <= p2["basis"].omega[-1] * (1 + 1e-12)
    limit = 2.0 / w_true
    u0, _ = _smooth_fields(model)
    u0 = u0 + 1e-6 * (basis_l.phi[:, -1] / np.abs(basis_l.phi[:, -1]).max())  # seed the top mode
    with pytest.raises(D.StabilityError, match="stability limit"):
        D.integrate(model, None, 1.05 * limit, 10, method="central-difference", u0=u0)
    # the limit is real: just above it the top mode grows, just below it stays bounded
    ok = D.integrate(model, None, 0.97 * limit, 3000, method="central-difference", u0=u0,
                     save_steps=[-1])
    assert ok.info["dt_limit"] >= limit
    assert np.abs(ok.u).max() < 10 * np.abs(u0).max()
    bad = D.integrate(model, None, 1.03 * limit, 300, method="central-difference", u0=u0,
                      save_steps=[-1], check_stability=False)
    assert np.abs(bad.u).max() > 1e6 * np.abs(u0).max()  # |amplification| ~ 1.7 per step


def test_lumped_mass_hrz_and_row_sum():
    for order in (1, 2):
        model = _bar(order, (3, 2, 1))
        m = D.lumped_mass(model)
        assert m.min() > 0
        np.testing.assert_allclose(m.reshape(-1, 3), m[0::3, None] * np.ones(3), rtol=0)
        assert np.isclose(m[0::3].sum(), model.total_mass, rtol=1e-13)
        c = (m[0::3] @ model.body.points) / m[0::3].sum()
        np.testing.assert_allclose(c, model.center_of_mass, atol=1e-13)
        d = model.M.diagonal()
        if order == 1:
            np.testing.assert_allclose(m, np.asarray(model.M.sum(axis=1)).ravel(), rtol=1e-13)
            continue
        # straight P2 cells: HRZ is the diagonal scaled by one reference factor
        np.testing.assert_allclose(m, d * (3 * model.total_mass / d.sum()), rtol=1e-12)
        rows = np.asarray(model.M.sum(axis=1)).ravel()
        assert rows.min() < 0  # why P2 is not row-summed


def test_lumped_mass_on_curved_p2_cells():
    body = box_mesh(1.0, 0.5, 0.5, n=(2, 2, 2), order=2)
    pts = body.points.copy()
    inner = np.flatnonzero(np.all((pts > 1e-9) & (pts < [1 - 1e-9, 0.5 - 1e-9, 0.5 - 1e-9]),
                                  axis=1))
    mids = inner[inner >= (3 * 3 * 3)]  # interior edge nodes
    pts[mids] += 0.01 * np.sin(7.0 * pts[mids])
    from modalsuper.geometry.body import Body

    model = FEModel.from_body(Body(pts, body.cells), MAT)
    assert model.curved.any()
    m = D.lumped_mass(model)
    assert m.min() > 0
    assert np.isclose(m[0::3].sum(), model.total_mass, rtol=1e-12)
    c = (m[0::3] @ model.body.points) / m[0::3].sum()
    # HRZ keeps each cell's mass; the centre of mass moves by at most a cell size
    assert np.abs(c - model.center_of_mass).max() < 1e-2


# -- constrained model ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def blocked():
    body = box_mesh(1.0, 0.25, 0.25, n=(8, 2, 2), order=1)
    insert = cells_in_box(body, (0.375, 0.0, 0.0), (0.625, 0.25, 0.25))
    rest = np.setdiff1d(np.arange(body.n_cells), insert)
    body = body.with_regions(insert=insert, flesh=rest)
    body = body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0.0))
    block = Material(E=1e7, nu=0.3, rho=3000.0)
    return FEModel.from_body(body, {"insert": block, "flesh": MAT},
                             constraint=RigidInsert(free=("x",)))


def test_constrained_newmark_matches_the_constrained_closed_form(blocked):
    model = blocked
    assert model.T is not None and model.n_q < model.n_dofs
    basis, _ = D.semi_discrete_basis(model)
    assert basis.n_rigid == 1 and basis.n_modes == model.n_q - 1
    lanczos = ModalBasis.compute(model, n_modes=8)
    np.testing.assert_allclose(basis.omega[:8], lanczos.omega, rtol=1e-10)
    load, v0 = WallImpact(speed=0.5, shape="haversine").build(model)
    ss = _sensors(model.body)
    T_end = 3 * load.history.duration
    n0 = int(np.ceil(T_end * basis.omega[-1] / 0.4))
    dts, errs = [], []
    for f in (1, 2, 4):
        r = D.integrate(model, load, T_end / (n0 * f), n0 * f, C=ss, v0=v0, output_every=f,
                        save_steps=[-1])
        ref = modal_response(basis, load, r.t, v0=v0, model=model, derivatives=(1,))
        dts.append(r.dt)
        errs.append(_rel(r.y, ref.project(ss, "velocity")))
    s = _slope(dts, errs)
    assert SLOPE_RANGE[0] < s < SLOPE_RANGE[1], (s, errs)
    # the saved field is nodal, rigid on the insert, and bounces back at +speed
    assert r.v.shape == (model.n_dofs, 1)
    nodes = model.constraint.nodes(model.body)
    vx = r.v[3 * nodes, 0]
    assert np.ptp(vx) <= 1e-12 * np.abs(vx).max()
    assert np.abs(r.v[3 * nodes + 1]).max() == 0.0
    p = (model.M @ r.v[:, 0])[0::3].sum() / model.total_mass
    assert np.isclose(p, 0.5, rtol=1e-9)  # restitution 1, trapezoid of a haversine


def test_constrained_initial_field_must_follow_the_insert(blocked):
    model = blocked
    u0 = np.zeros(model.n_dofs)
    nodes = model.constraint.nodes(model.body)
    u0[3 * nodes[0] + 1] = 1e-3  # a y motion of one insert node: not allowed
    with pytest.raises(ValueError, match="u0 is not a motion the rigid insert allows"):
        D.integrate(model, None, 1e-4, 2, u0=u0)
    q0 = np.zeros(model.n_q)
    q0[-1] = 1e-3  # reduced coordinates: the insert's x translation
    r = D.integrate(model, None, 1e-4, 2, u0=q0, save_steps=[0])
    assert np.allclose(r.u[3 * nodes, 0], 1e-3, rtol=0, atol=1e-18)


@pytest.mark.parametrize("free", [("x",), ("x", "rz")])
def test_constrained_central_difference(blocked, free):
    model = blocked
    if free != ("x",):
        model = FEModel.from_body(model.body, dict(model.materials),
                                  constraint=RigidInsert(free=free))
    basis_l, M_l = D.semi_discrete_basis(model, mass="lumped")
    load, v0 = WallImpact(speed=0.5, shape="haversine").build(model)
    ss = _sensors(model.body)
    n0 = int(np.ceil(2 * load.history.duration * basis_l.omega[-1]))
    errs = []
    for f in (1, 2):
        r = D.integrate(model, load, 2 * load.history.duration / (n0 * f), n0 * f,
                        method="cd", C=ss, v0=v0, output_every=f)
        ref = modal_response(basis_l, load, r.t, v0=v0, model=types.SimpleNamespace(M=M_l),
                             derivatives=(1,)).project(ss, "velocity")
        errs.append(_rel(r.y, ref))
    # T^T M_L T is diagonal for an x-only insert (its x coordinate carries the
    # insert's mass); a free rotation couples the insert's motions: factorised
    assert r.info["mass"] == "lumped"
    assert (r.info["backend"] == "diagonal") == (free == ("x",))
    assert 3.6 < errs[0] / errs[1] < 4.4 and errs[1] < 1e-3, errs


# -- interface ------------------------------------------------------------------------------------
def test_outputs_progress_and_saved_fields(p2):
    model, load, ss = p2["model"], p2["load"], p2["sensors"]
    calls = []
    r = D.integrate(model, load, 1e-4, 50, C=ss, quantity="displacement", output_every=7,
                    save_steps=[0, 14, -1], progress=calls.append, progress_every=10)
    assert [c.split("step ")[1].split(" ")[0] for c in calls] == [
        "10/50", "20/50", "30/50", "40/50", "50/50"]
    assert calls[-1].endswith("done") and not calls[-2].endswith("done")
    np.testing.assert_array_equal(r.t, 1e-4 * np.arange(0, 51, 7))
    assert r.y.shape == (9, 8) and r.n_t == 8
    np.testing.assert_array_equal(r.steps, [0, 14, 50])
    np.testing.assert_allclose(ss.C @ r.u[:, 1], r.y[:, 2], rtol=1e-13, atol=0)
    assert r.info["method"] == "newmark" and r.info["factorize_s"] >= 0
    with pytest.raises(ValueError):
        r.y[0, 0] = 1.0
    # accelerations satisfy the equation of motion (Newmark) at a saved step
    g = load.history.piecewise_linear().value(14e-4)
    res = model.M @ r.a[:, 1] + model.K @ r.u[:, 1] - load.F * g
    assert np.abs(res).max() <= 1e-9 * np.abs(load.F).max()


def test_rectangle_jump_on_a_step_and_free_vibration(p2):
    model, ss = p2["model"], p2["sensors"]
    load = Load.build(model.body, PointForce((1.0, 0.125, 0.25)), (1, 0, 0),
                      Rectangle(0.0, 1e-3, impulse=1e-3))
    r = D.integrate(model, load, 1e-4, 30, C=ss, save_steps=[-1])
    assert np.all(np.isfinite(r.y))
    free = D.integrate(model, None, 1e-4, 3, C=ss)
    assert np.all(free.y == 0.0)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(dt=0.0), ValueError, "dt must be finite and > 0"),
    (dict(dt=float("nan")), ValueError, "dt must be finite and > 0"),
    (dict(dt="1"), TypeError, "dt must be a real number"),
    (dict(n_steps=0), ValueError, "n_steps must be an integer >= 1"),
    (dict(n_steps=2.5), ValueError, "n_steps must be an integer >= 1"),
    (dict(n_steps=True), ValueError, "n_steps must be an integer >= 1"),
    (dict(method="rk4"), ValueError, "method must be one of"),
    (dict(method="generalized-alpha", rho_inf=1.2), ValueError, r"rho_inf must be in \[0.0, 1\]"),
    (dict(method="hht", rho_inf=0.3), ValueError, r"rho_inf must be in \[0.5, 1\]"),
    (dict(method="newmark", rho_inf=0.5), TypeError, "rho_inf applies to"),
    (dict(quantity="strain"), ValueError, "quantity must be one of"),
    (dict(mass="diagonal"), ValueError, "mass must be 'lumped' or 'consistent'"),
    (dict(output_every=0), ValueError, "output_every must be an integer >= 1"),
    (dict(save_steps=[11]), ValueError, "save_steps must be in"),
    (dict(save_steps=[1.5]), TypeError, "save_steps must be a sequence of step indices"),
    (dict(u0=np.zeros(5)), ValueError, "u0 must be a finite 1-D field"),
    (dict(v0=np.full(243, np.nan)), ValueError, "v0 must be a finite 1-D field"),
    (dict(C=np.zeros((2, 5))), ValueError, "C must be finite rows of shape"),
    (dict(safety=0.0), ValueError, "safety must be in"),
    (dict(progress=3), TypeError, "progress must be callable"),
    (dict(load=Load(np.ones(6), Rectangle(0.0, 1.0, peak=1.0))), ValueError, "load.F has 6"),
    (dict(load=Load(np.ones(243), Rectangle(-1.0, 2.0, peak=1.0))), ValueError,
     "the load starts at"),
    (dict(load="force"), TypeError, "load must be a Load"),
    (dict(model="bar"), TypeError, "model must be an FEModel"),
    (dict(unknown=1), TypeError, "unexpected keyword"),
])
def test_validation_names_the_parameter(p2, kwargs, exc, match):
    args = dict(model=p2["model"], load=None, dt=1e-4, n_steps=10)
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        D.integrate(args.pop("model"), args.pop("load"), args.pop("dt"), args.pop("n_steps"),
                    **args)


def test_docstring_examples_run_and_document_every_parameter():
    import doctest
    import inspect

    from modalsuper.fem import mass

    res = [doctest.testmod(m, optionflags=doctest.NORMALIZE_WHITESPACE) for m in (D, mass)]
    assert sum(r.failed for r in res) == 0 and sum(r.attempted for r in res) >= 15
    for fun in (D.integrate, D.lumped_mass, D.estimate_omega_max, D.semi_discrete_basis,
                D.method_parameters):
        doc = inspect.getdoc(fun)
        section = doc[doc.index("Parameters\n"):doc.index("Returns\n")]
        for name in inspect.signature(fun).parameters:
            assert f"\n{name} :" in section or f"\n{name}," in section or f", {name}" in \
                section, (fun.__name__, name)


def test_terminal_progress_draws_only_on_a_terminal():
    import io

    from modalsuper.response.direct import terminal_progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Tty(), io.StringIO()
    for stream in (tty, pipe):
        show = terminal_progress(stream)
        show("direct integration: step 5/10 ( 50.0 %)")
        show("direct integration: step 10/10 (100.0 %), done")
    assert "step 10/10" in tty.getvalue() and tty.getvalue().endswith("\n")
    assert pipe.getvalue() == ""
