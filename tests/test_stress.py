"""Stress cases: extreme pulse lengths, very long times, near-zero and nearly repeated
frequencies, material contrasts, near-incompressibility, unit systems, float32 inputs and
direct integration, each against a named oracle (see ``benchmarks/STRESS.md``).

All models are small P2 boxes (135 to 189 DOFs) so that a dense ``eigh`` of the full
``(K, M)`` is an affordable oracle; each check prints nothing and asserts its tolerance.
"""


import mpmath as mp
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from modalsuper import conservation as cons
from modalsuper import tolerances as tol
from modalsuper.response.direct import integrate, semi_discrete_basis
from modalsuper.fem.model import FEModel, LockingWarning, Material
from modalsuper.geometry import Body
from modalsuper.geometry.structured import box_mesh, cells_in_box
from modalsuper.loads import HalfSine, Load, PointForce
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import modal_response, observe
from modalsuper.sensors import Sensor, SensorSet

from . import naive

# -- the tolerances of this file, in one place ------------------------------------------------
#: momentum change minus impulse, energy drift after the pulse (`conservation.balance`)
BALANCE_RTOL = 1e-12
#: modal coordinates against mpmath at very long times, over the amplitude scale
LONG_TIME_RTOL = 1e-12
#: frequencies against a dense generalised eigh of the full (K, M)
FREQ_RTOL = 1e-9
#: M-orthonormality of a nearly degenerate cluster
ORTHO_ATOL = 1e-10
#: SI against mm-kg-ms, after conversion; float32 inputs against float64 of the same values
UNITS_RTOL = 1e-10
FLOAT32_RTOL = 1e-10

MAT = Material(E=1.0e6, nu=0.3, rho=1000.0)
L, B, C = 1.0, 0.3, 0.2
POINT = (0.8, 0.22, 0.13)  # off every symmetry plane
DIRECTION = np.array([1.0, 0.6, -0.4]) / np.linalg.norm([1.0, 0.6, -0.4])
SENSOR = (0.15, 0.05, 0.18)


def _bar(b=B, c=C, n=(2, 1, 1)):
    return box_mesh(L, b, c, n=n, order=2)


def _dense_omega(model):
    """Oracle: every eigenvalue of the full (K, M) by LAPACK, the 6 rigid ones dropped."""
    w2 = sla.eigh(model.K.toarray(), model.M.toarray(), eigvals_only=True)
    return np.sqrt(np.maximum(w2[6:], 0.0))


def _sensor_rows(body, point=SENSOR):
    return SensorSet.from_body(body, [Sensor("s", point=point)])


@pytest.fixture(scope="module")
def bar():
    model = FEModel.from_body(_bar(), MAT)
    basis, _ = semi_discrete_basis(model)  # all 129 elastic modes
    return model, basis


# -- 1. pulse durations from 1e-9 s to ten periods of the highest mode ------------------------
def _point_load(model, start, duration, impulse=2.0):
    return Load.build(model.body, PointForce(POINT), DIRECTION,
                      HalfSine(start=start, duration=duration, impulse=impulse))


def test_pulse_durations_conserve(bar):
    model, basis = bar
    T_lo, T_hi = 2 * np.pi / basis.omega[0], 2 * np.pi / basis.omega[-1]
    for tau in np.geomspace(1e-9, 10 * T_hi, 7):
        load = _point_load(model, 0.0, tau)
        t = tau + np.array([0.0, 0.37, 1.1, 5.3]) * T_lo
        resp = modal_response(basis, load, t)
        bal = cons.balance(model, basis, load, resp)
        for name in ("momentum_error", "angular_momentum_error", "energy_drift", "work_error"):
            val = getattr(bal, name)
            assert np.isfinite(val) and val <= BALANCE_RTOL, (tau, name, val)
        # post-pulse momentum = impulse J * direction (the body starts at rest)
        P = cons.modal_momentum(model, resp)[:3]
        np.testing.assert_allclose(P, 2.0 * DIRECTION[:, None] * np.ones(t.size),
                                   rtol=0, atol=BALANCE_RTOL * 2.0)


def test_shortest_pulse_tends_to_impulsive_limit(bar):
    """Oracle: v0 = M^-1 F J at t = 0 (error O(omega tau), the pulse's centroid tau/2) and the
    same initial-velocity problem started at the centroid (error O((omega tau)^2), the pulse's
    variance)."""
    model, basis = bar
    J = 2.0
    F = _point_load(model, 0.0, 1.0).F
    v0 = spla.spsolve(model.M.tocsc(), F * J)
    T_lo = 2 * np.pi / basis.omega[0]
    t = np.array([1.0, 1.7, 3.1]) * T_lo
    taus = np.array([1e-9, 1e-8, 1e-7, 1e-6])
    p = np.concatenate([basis.phi0.T @ F, basis.phi.T @ F])
    w = np.concatenate([np.zeros(basis.n_rigid), basis.omega])
    var = 0.25 - 2 / np.pi**2  # variance of the half-sine density on [0, 1]
    e1, e2 = [], []
    for tau in taus:
        qd = modal_response(basis, _point_load(model, 0.0, tau), t, derivatives=(1,)).qd
        imp = modal_response(basis, None, t, v0=v0, model=model, derivatives=(1,))
        assert imp.info["v0_residual"] < 1e-13
        shifted = modal_response(basis, None, t - tau / 2, v0=v0, model=model,
                                 derivatives=(1,)).qd
        d1, d2 = np.abs(qd - imp.qd), np.abs(qd - shifted)
        # leading terms: |p| J omega tau / 2 and |p| J omega^2 var tau^2 / 2, per mode
        b1 = np.abs(p) * J * w * tau / 2
        b2 = np.abs(p) * J * w**2 * var * tau**2 / 2 + 1e-13 * np.abs(p) * J
        assert np.all(np.isfinite(qd))
        assert np.all(d1 <= 1.001 * b1[:, None] + 1e-13 * np.abs(p * J)[:, None])
        assert np.all(d2 <= 1.01 * b2[:, None])
        e1.append(d1.max())
        e2.append(d2[:, :].max())
    s1 = np.polyfit(np.log(taus), np.log(e1), 1)[0]
    s2 = np.polyfit(np.log(taus[1:]), np.log(e2[1:]), 1)[0]  # 1e-9: near rounding
    assert 0.98 < s1 < 1.02, s1
    assert 1.9 < s2 < 2.1, (s2, e2)


# -- 2. times up to 1e7 periods of the lowest mode --------------------------------------------
def test_long_times_against_mpmath(bar):
    model, basis = bar
    rng = np.random.default_rng(7)
    n = basis.n_rigid + basis.n_modes
    q0 = rng.standard_normal(n) * 1e-3
    v0 = rng.standard_normal(n) * 1e-3
    q0[:6] = v0[:6] = 0.0  # elastic free vibration (rigid drift would grow linearly)
    T_lo = 2 * np.pi / basis.omega[0]
    t = np.array([0.0, 1.0, 1e3 + 1 / 3, 1e5 + 2 / 7, 1e7 - 1 / 11, 1e7 + np.sqrt(2)]) * T_lo
    resp = modal_response(basis, None, t, q_init=q0, qd_init=v0)
    worst = 0.0
    modes = sorted(set(range(6, n, 4)) | {6, n - 1})
    for i in modes:
        w = float(resp.omega_all[i])
        amp = abs(q0[i]) + abs(v0[i]) / w
        for k, tk in enumerate(t):
            qe, ve, _ = naive.duhamel_mp(w, q0[i], v0[i], 0.0, [], [], tk, dps=40)
            assert np.isfinite(resp.q[i, k]) and np.isfinite(resp.qd[i, k])
            err = max(abs(resp.q[i, k] - qe) / amp, abs(resp.qd[i, k] - ve) / (amp * w))
            worst = max(worst, err)
    assert worst <= LONG_TIME_RTOL, worst
    # no growth: modal energy constant to rounding at every time
    E = 0.5 * (resp.qd**2 + (resp.omega_all[:, None] * resp.q) ** 2).sum(axis=0)
    assert np.abs(E / E[0] - 1).max() <= LONG_TIME_RTOL


def test_long_time_uniform_window(bar):
    """The re-anchored recurrence of `observe` at 1e7 periods against the general kernel."""
    model, basis = bar
    sensors = _sensor_rows(model.body)
    rng = np.random.default_rng(8)
    n = basis.n_rigid + basis.n_modes
    q0, v0 = rng.standard_normal(n) * 1e-3, rng.standard_normal(n) * 1e-3
    q0[:6] = v0[:6] = 0.0
    T_lo = 2 * np.pi / basis.omega[0]
    dt = 2 * np.pi / basis.omega[-1] / 7.3
    t0 = 1e7 * T_lo
    n_t = 3000
    obs = observe(basis, None, sensors, t0, dt, n_t, "velocity", q_init=q0, qd_init=v0)
    y = np.asarray(obs.y)
    assert np.all(np.isfinite(y))
    # oracle: mpmath at the exact sample times t0 + j dt (a float64 t0 + j * dt would be off
    # by an ulp of 1.6e6 s, a phase error of 5e-7 rad in the fastest mode)
    rows = modal_response(basis, None, [0.0], q_init=q0, qd_init=v0).modal_rows(sensors)
    w = np.concatenate([np.zeros(6), basis.omega])
    worst = 0.0
    for j in (0, 1, 1023, 1024, 1025, 2047, 2048, 2999):
        with mp.workdps(40):
            tj = mp.mpf(float(t0)) + j * mp.mpf(float(dt))
            qd = np.array([float(-q0[i] * w[i] * mp.sin(w[i] * tj) + v0[i] * mp.cos(w[i] * tj))
                           for i in range(6, w.size)])
        yj = rows[:, 6:] @ qd
        worst = max(worst, np.abs(y[:, j] - yj).max())
    assert worst <= tol.FAST_PATH_RTOL * np.abs(y).max(), worst / np.abs(y).max()


# -- 3a. near-zero elastic frequencies: two blocks joined by a very soft region ---------------
def _two_blocks(contrast):
    body = box_mesh(3.0, 1.0, 1.0, n=(3, 1, 1), order=2)
    soft = cells_in_box(body, (1.0, 0.0, 0.0), (2.0, 1.0, 1.0))
    hard = np.setdiff1d(np.arange(body.n_cells), soft)
    body = body.with_regions(soft=soft, hard=hard)
    return FEModel.from_body(body, {"hard": MAT, "soft": Material(MAT.E * contrast, 0.3,
                                                                   MAT.rho)})


def _check_soft_mechanism(model, basis):
    w_dense = _dense_omega(model)
    assert basis.n_rigid == 6
    # dense eigh is backward stable: its eigenvalues carry an absolute error ~ eps * |M^-1 K|,
    # which for omega^2 ~ 1e-3 (rad/s)^2 exceeds 1e-9 relative; the tolerance is the larger
    # of FREQ_RTOL and 100 eps lam_scale (in omega^2)
    lam_scale = float((model.K.diagonal() / model.M.diagonal()).max())
    n = basis.n_modes
    err_w2 = np.abs(basis.omega**2 - w_dense[:n] ** 2)
    assert np.all(err_w2 <= 2 * FREQ_RTOL * w_dense[:n] ** 2 + 100 * 2.2e-16 * lam_scale), err_w2
    # Theorem-1-like limit of mode 1 for omega t << 1 after the pulse: q = p J (t - t_c),
    # with t_c the centroid of g; the next term is -omega^2 p J <(t - s)^3> / 6
    F = Load.build(model.body, PointForce((2.9, 0.8, 0.3)), DIRECTION,
                   HalfSine(0.0, 1e-3, impulse=1.0)).F
    load = Load(F, HalfSine(start=1e-3, duration=1e-2, impulse=1.0))
    w1 = basis.omega[0]
    t = np.array([0.011, 0.02, 0.1, 1.0, 10.0])  # s, after the pulse; omega_1 t <= 0.25
    resp = modal_response(basis, load, t, modes=[1])
    p = float(basis.phi[:, 0] @ F)
    tc = 1e-3 + 0.5e-2
    limit = p * 1.0 * (t - tc)
    err = np.abs(resp.q[6] - limit)
    bound = (w1**2) * np.abs(p) * (t - 1e-3) ** 3 / 6 * 1.01 + 1e-13 * np.abs(limit)
    assert np.all(np.isfinite(resp.q)) and np.all(err <= bound), (err, bound)
    # and the exact value (mpmath) to the kernel accuracy
    pl = load.history.piecewise_linear()
    for k, tk in enumerate(t):
        qe, _, _ = naive.duhamel_mp(w1, 0.0, 0.0, p, pl.t, pl.f, tk, dps=40)
        sc = naive.amplitude_scale(w1, 0.0, 0.0, p, pl.t, pl.f, tk)[0]
        assert abs(resp.q[6, k] - qe) <= tol.KERNEL_RTOL * sc
    return w_dense


def test_soft_mechanism_found_contrast_1e6():
    """E contrast 1e-6: omega_1 / omega_7 ~ 1e-3, the six soft modes are elastic, found."""
    model = _two_blocks(1e-6)
    basis = ModalBasis.compute(model, n_modes=10)
    w = _check_soft_mechanism(model, basis)
    first_stiff = w[np.argmax(w[1:] / w[:-1]) + 1]  # above the spectral gap of the soft modes
    assert basis.omega[0] / first_stiff < 2e-3, basis.omega[0] / first_stiff


# Regression: with ZERO_EIG_RTOL = 1e-10 these genuine soft modes (omega^2 = 5.6e-6 (rad/s)^2,
# 7.7e-11 of max(diag K / diag M)) were refused as mechanisms; the threshold is now 1e-12.
def test_soft_mechanism_found_contrast_1e8():
    model = _two_blocks(1e-8)
    basis = ModalBasis.compute(model, n_modes=10)
    w = _check_soft_mechanism(model, basis)
    first_stiff = w[np.argmax(w[1:] / w[:-1]) + 1]
    assert basis.omega[0] / first_stiff < 2e-4


# -- 3b. nearly repeated frequencies: b = c (1 + 1e-9) ----------------------------------------
def _c4_bar(half_b, half_c, length=L, nx=4):
    """P2 bar whose mesh is invariant under a quarter turn about x when half_b = half_c.

    The square section is cut by its diagonals into four triangles (centre, corner k,
    corner k+1); each extruded prism is split into three tetrahedra by the same local rule,
    so the mesh has C4 symmetry and the bending modes come in exactly degenerate pairs.
    (`box_mesh`'s Kuhn tetrahedra have only a reflection y <-> z, which pairs nothing.)
    """
    sec = np.array([[0.0, 0.0], [1, 1], [-1, 1], [-1, -1], [1, -1]]) * [half_b, half_c]
    xs = np.linspace(0.0, length, nx + 1)
    pts = np.array([[x, y, z] for x in xs for (y, z) in sec])
    tets = []
    for l in range(nx):
        for k in range(4):
            a, b, c = 0, 1 + k, 1 + (k + 1) % 4
            a0, b0, c0, a1, b1, c1 = (5 * l + a, 5 * l + b, 5 * l + c,
                                      5 * (l + 1) + a, 5 * (l + 1) + b, 5 * (l + 1) + c)
            tets += [[a0, b0, c0, c1], [a0, b0, b1, c1], [a0, a1, b1, c1]]
    tets = np.array(tets)
    v = pts[tets]
    vol = np.einsum("ij,ij->i", v[:, 1] - v[:, 0], np.cross(v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]))
    tets[vol < 0] = tets[vol < 0][:, [0, 2, 1, 3]]
    from modalsuper.geometry.body import TET10_EDGES
    pairs = np.sort(tets[:, TET10_EDGES].reshape(-1, 2), axis=1)
    uniq, inv = np.unique(pairs, axis=0, return_inverse=True)
    cells = np.hstack([tets, len(pts) + inv.reshape(-1, 6)])
    pts = np.vstack([pts, 0.5 * (pts[uniq[:, 0]] + pts[uniq[:, 1]])])
    return Body(pts + [0.0, half_b, half_c], cells)


def test_nearly_repeated_cluster():
    body = _c4_bar(0.5 * C * (1 + 1e-9), 0.5 * C)
    model = FEModel.from_body(body, MAT)
    w_dense = _dense_omega(model)
    # keep a number of modes that does not split a cluster
    gaps = np.diff(w_dense) / w_dense[1:]
    n = next(k for k in range(20, 40) if gaps[k - 1] > 1e-3)
    basis = ModalBasis.compute(model, n_modes=n)
    np.testing.assert_allclose(basis.omega, w_dense[:n], rtol=FREQ_RTOL)
    rel = np.diff(basis.omega) / basis.omega[1:]
    pairs = np.flatnonzero(rel < 1e-6)
    assert pairs.size >= 2, rel  # y/z bending pairs, at least two of them
    M, K = model.M, model.K
    for i in pairs:
        P = basis.phi[:, [i, i + 1]]
        assert np.abs(P.T @ (M @ P) - np.eye(2)).max() <= ORTHO_ATOL
        G = P.T @ (M @ basis.phi)
        G[:, [i, i + 1]] -= np.eye(2)
        assert np.abs(G).max() <= ORTHO_ATOL
        Kc = P.T @ (K @ P)
        assert np.abs(Kc - np.diag(basis.omega[[i, i + 1]] ** 2)).max() <= (
            ORTHO_ATOL * basis.omega[i + 1] ** 2)
    # response: Lanczos basis, the dense basis (another rotation in each cluster), and the
    # Lanczos basis with every cluster rotated by 0.7 rad (omegas kept)
    load = Load.build(body, PointForce((0.8, 0.13, 0.07)), DIRECTION,
                      HalfSine(1e-3, 5e-3, impulse=1.0))
    sensors = _sensor_rows(body)
    t = np.linspace(0.0, 0.5, 201)
    y = modal_response(basis, load, t, derivatives=(1,)).project(sensors, "velocity")
    dense = semi_discrete_basis(model)[0].truncated(n)
    yd = modal_response(dense, load, t, derivatives=(1,)).project(sensors, "velocity")
    phi = np.array(basis.phi)
    c, s = np.cos(0.7), np.sin(0.7)
    for i in pairs:
        a, b = phi[:, i].copy(), phi[:, i + 1].copy()
        phi[:, i], phi[:, i + 1] = c * a + s * b, -s * a + c * b
    rot = ModalBasis(omega=basis.omega, phi=phi, phi0=basis.phi0,
                     rigid_labels=basis.rigid_labels, mode_numbers=basis.mode_numbers)
    yr = modal_response(rot, load, t, derivatives=(1,)).project(sensors, "velocity")
    peak = np.abs(y).max()
    assert np.all(np.isfinite(y)) and np.abs(yd - y).max() <= 1e-10 * peak
    dw = max(basis.omega[i + 1] - basis.omega[i] for i in pairs)
    assert np.abs(yr - y).max() <= (4 * dw * t[-1] + 1e-10) * peak


# -- 4. density contrast 1e6 -------------------------------------------------------------------
def _contrast_model(ratio=1e6):
    body = _bar()
    heavy = cells_in_box(body, (0.0, 0.0, 0.0), (0.5, B, C))
    light = np.setdiff1d(np.arange(body.n_cells), heavy)
    body = body.with_regions(heavy=heavy, light=light)
    mats = {"heavy": Material(1e6, 0.3, 1000.0 * ratio), "light": Material(1e6, 0.3, 1000.0)}
    return FEModel.from_body(body, mats), mats


@pytest.fixture(scope="module")
def contrast():
    model, mats = _contrast_model()
    return model, mats, ModalBasis.compute(model, n_modes=30)


def test_density_contrast(contrast):
    model, mats, basis = contrast
    V = 0.5 * L * B * C
    m = mats["heavy"].rho * V + mats["light"].rho * V
    assert model.total_mass == pytest.approx(m, rel=1e-13)
    c_exp = (mats["heavy"].rho * 0.25 + mats["light"].rho * 0.75) * V / m
    assert model.center_of_mass[0] == pytest.approx(c_exp, rel=1e-13)
    np.testing.assert_allclose(basis.omega, _dense_omega(model)[:30], rtol=FREQ_RTOL)
    load = Load.build(model.body, PointForce(POINT), DIRECTION, HalfSine(1e-3, 2e-2, 50.0))
    t = np.concatenate([[0.0, 0.01], np.linspace(0.021, 3.0, 12)])
    bal = cons.balance(model, basis, load, modal_response(basis, load, t))
    for name in ("momentum_error", "angular_momentum_error", "energy_drift", "work_error",
                 "route_error"):
        assert getattr(bal, name) <= BALANCE_RTOL, (name, getattr(bal, name))


# -- 5. nu = 0.49 on P2 -----------------------------------------------------------------------
def test_nearly_incompressible_p2():
    """P2 is far less prone to volumetric locking than P1 but still stiffens as nu -> 1/2;
    that is the discretisation's physics, not an error: the oracle is the dense eigh of the
    same (K, M), and conservation."""
    with pytest.warns(LockingWarning):
        model = FEModel.from_body(_bar(), Material(1e6, 0.49, 1000.0))
    basis = ModalBasis.compute(model, n_modes=30)
    np.testing.assert_allclose(basis.omega, _dense_omega(model)[:30], rtol=FREQ_RTOL)
    load = Load.build(model.body, PointForce(POINT), DIRECTION, HalfSine(1e-3, 2e-3, 1.0))
    t = np.concatenate([[0.0], np.linspace(3e-3, 2.0, 15)])
    bal = cons.balance(model, basis, load, modal_response(basis, load, t))
    for name in ("momentum_error", "angular_momentum_error", "energy_drift", "work_error"):
        assert getattr(bal, name) <= BALANCE_RTOL, (name, getattr(bal, name))


# -- 6. SI against mm-kg-ms ---------------------------------------------------------------------
def test_units_si_vs_mm_kg_ms():
    """Units mm, kg, ms: force kg mm/ms^2 = 1e3 N, stress 1e3 N / 1e-6 m^2 = 1e9 Pa, so
    E_mm = E_Pa * 1e-9 and rho_mm = rho_SI * 1e-9 (kg/mm^3); omega_mm = omega_SI * 1e-3
    (rad/ms); impulse kN ms = N s and velocity mm/ms = m/s are unchanged in number."""
    E, nu, rho = 2.1e11, 0.3, 7850.0
    si = FEModel.from_body(_bar(), Material(E, nu, rho))
    mm = FEModel.from_body(box_mesh(1e3 * L, 1e3 * B, 1e3 * C, n=(2, 1, 1), order=2),
                           Material(E * 1e-9, nu, rho * 1e-9))
    b_si = ModalBasis.compute(si, n_modes=30)
    b_mm = ModalBasis.compute(mm, n_modes=30)
    np.testing.assert_allclose(b_mm.omega * 1e3, b_si.omega, rtol=UNITS_RTOL)
    T = 2 * np.pi / b_si.omega[0]
    l_si = Load.build(si.body, PointForce(POINT), DIRECTION, HalfSine(0.1 * T, 0.3 * T, 2.0))
    l_mm = Load.build(mm.body, PointForce(tuple(1e3 * np.array(POINT))), DIRECTION,
                      HalfSine(1e3 * 0.1 * T, 1e3 * 0.3 * T, 2.0))
    t = np.linspace(0.0, 20 * T, 301)
    y_si = modal_response(b_si, l_si, t, derivatives=(1,)).project(
        _sensor_rows(si.body), "velocity")
    y_mm = modal_response(b_mm, l_mm, 1e3 * t, derivatives=(1,)).project(
        _sensor_rows(mm.body, tuple(1e3 * np.array(SENSOR))), "velocity")
    assert np.all(np.isfinite(y_mm))
    assert np.abs(y_mm - y_si).max() <= UNITS_RTOL * np.abs(y_si).max()


# -- 7. float32 inputs --------------------------------------------------------------------------
def _pipeline(points, mat_vals, point, direction, hist_vals, t):
    body0 = _bar()
    body = Body(points, body0.cells)
    model = FEModel.from_body(body, Material(*mat_vals))
    basis = ModalBasis.compute(model, n_modes=20)
    load = Load.build(body, PointForce(point), direction, HalfSine(*hist_vals))
    y = modal_response(basis, load, t, derivatives=(1,)).project(
        _sensor_rows(body), "velocity")
    return basis.omega, y


def test_float32_inputs_equal_float64_of_rounded_values():
    f32 = np.float32
    pts = _bar().points.astype(f32) * f32(1.1)
    mat = (f32(1.3e6), f32(0.31), f32(1234.5))
    point, direction = np.array(POINT, f32), DIRECTION.astype(f32)
    hist = (f32(1e-3), f32(4e-3), f32(2.5))
    t = np.linspace(0, 0.3, 101, dtype=f32)
    w32, y32 = _pipeline(pts, mat, point, direction, hist, t)
    up = lambda a: np.asarray(a, dtype=np.float64)  # exact widening of the rounded inputs
    w64, y64 = _pipeline(up(pts), tuple(float(v) for v in mat), up(point), up(direction),
                         tuple(float(v) for v in hist), up(t))
    assert np.all(np.isfinite(y32)) and y32.dtype == np.float64
    np.testing.assert_allclose(w32, w64, rtol=FLOAT32_RTOL)
    assert np.abs(y32 - y64).max() <= FLOAT32_RTOL * np.abs(y64).max()


# -- 8. direct integration of the density-contrast case -----------------------------------------
def _newmark_vs_closed_form(model, dt, t_end, basis, tau=0.05):
    load = Load.build(model.body, PointForce(POINT), DIRECTION, HalfSine(0.0, tau, 50.0))
    sensors = _sensor_rows(model.body)
    n_steps = int(round(t_end / dt))
    res = integrate(model, load, dt, n_steps, method="newmark", C=sensors, quantity="velocity")
    resp = modal_response(basis, load, res.t, derivatives=(0, 1))
    y = resp.project(sensors, "velocity")
    # per-mode bound: average acceleration keeps the amplitude and lags the phase by
    # omega t (omega dt)^2 / 12; the amplitude of each mode is sqrt(qd^2 + omega^2 q^2)
    w = resp.omega_all
    A = np.sqrt(resp.qd**2 + (w[:, None] * resp.q) ** 2).max(axis=1)
    rows = np.abs(resp.modal_rows(sensors))
    # plus the trapezoidal sampling of g (the rigid velocity too): ~ (pi dt / tau)^2
    eps = np.minimum(2.0, w * t_end * (w * dt) ** 2 / 12 + (w * dt) ** 2
                     + (np.pi * dt / tau) ** 2)
    bound = (rows * (A * eps)[None]).sum(axis=1)
    return np.abs(res.y - y).max(axis=1), bound, np.abs(y).max()


def test_newmark_against_closed_form_density_contrast():
    """The light half's modes (omega up to 2e3 rad/s against 0.12 rad/s for the first mode)
    are excited by the load in the light half: dt must resolve them, so the run is short
    (two pulse lengths) and dt = 0.1 / omega_max, 0.05 / omega_max."""
    model, _ = _contrast_model()
    basis, _ = semi_discrete_basis(model)
    w_max = basis.omega[-1]
    t_end = 0.1
    errs = []
    for dt in (t_end / round(t_end * w_max / 0.1), t_end / round(t_end * w_max / 0.05)):
        err, bound, peak = _newmark_vs_closed_form(model, dt, t_end, basis)
        assert np.all(np.isfinite(err)) and np.all(err <= bound), (err, bound)
        errs.append(err.max() / peak)
    assert 3.6 < errs[0] / errs[1] < 4.4, errs
