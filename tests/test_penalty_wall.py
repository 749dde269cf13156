"""The penalty-wall baseline (`modalsuper.response.penalty_wall`) against analytic oracles.

Oracles:

1. the Saint-Venant rod (nu = 0) end-on at speed v: contact time 2 L / c0,
   impulse 2 m v, rebound of the centre of mass at v, energy after / before
   = 1 (a rigid wall does no work);
2. convergence: the contact-time error and the penetration fall when the
   penalty factor grows tenfold; the energy error falls like about dt^2 when
   the step is refined;
3. invariants to rounding: impulse = momentum change (the trapezoidal sum of
   the force samples is the scheme's momentum balance), free flight before a
   gap closes (first contact exactly at gap / speed);
4. the numba kernel against an obviously right dense Python loop.

The HRZ-lumped P2 rod one or two elements across keeps a few per cent of
its speed in transverse vibration after the impact (the lumped semi-discrete
system, not the penalty: no refinement of alpha or dt removes it, refining
the cross-section does); its tolerances say so. The consistent mass on the
same meshes meets the issue's targets for the modal contact.
"""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from modalsuper.fem import FEModel, Material, RigidInsert
from modalsuper.geometry import box_mesh
from modalsuper.geometry.structured import cells_in_box
from modalsuper.response import estimate_omega_max, lumped_mass
from modalsuper.response import penalty_wall as P
from modalsuper.response.direct import StabilityError
from modalsuper.response.penalty_wall import PenaltyWall, integrate_penalty_wall
from modalsuper.sensors import Sensor, SensorSet

E, RHO, L, A = 1.0e6, 1000.0, 1.0, 0.01
C0 = np.sqrt(E / RHO)
T_CONTACT = 2 * L / C0  # 0.0632 s
MASS = RHO * A * L  # 10 kg
SPEED = 1.0
T_END = 1.5 * T_CONTACT

# -- tolerances --------------------------------------------------------------------------
#: Consistent mass, the issue's targets (measured on 40 x 1 x 1, alpha = 1:
#: +0.27 %, -0.21 %, 0.995, +3.4e-4).
CONTACT_TIME_RTOL = 0.02
IMPULSE_RTOL = 0.01
REBOUND_RANGE = (0.98, 1.005)
ENERGY_RTOL = 0.005
#: HRZ-lumped mass, 20 x 2 x 2 (measured: +3.2 %, -1.3 %, 0.974, +1.9e-4): the
#: lumped system's transverse ringing costs the rebound 2.6 % and lengthens the
#: contact; the energy is conserved as tightly as with the consistent mass.
LUMPED_CONTACT_TIME_RTOL = 0.05
LUMPED_IMPULSE_RTOL = 0.02
LUMPED_REBOUND_RANGE = (0.96, 1.005)
#: Impulse against the momentum change, and free flight, relative.
INVARIANT_RTOL = 1e-10
#: The numba kernel against the dense Python loop, relative to the largest value.
KERNEL_RTOL = 1e-10
#: Tenfold stiffer wall: the contact-time error must at least shrink by these
#: factors (measured 0.60 lumped and 0.15 consistent on 20 x 1 x 1), the
#: penetration by PENETRATION_RATIO (measured 0.20 and 0.15; a node meeting a
#: spring k at speed v sinks v sqrt(m / k): alpha^-1/2 = 0.32).
STIFFNESS_GAIN = {"lumped": 0.8, "consistent": 0.3}
PENETRATION_RATIO = 0.35
#: Least log-log slope of |energy after / before - 1| against dt (measured 2.4).
ENERGY_SLOPE_MIN = 1.5


def _rod(n=(20, 1, 1), nu=0.0, constraint=None, body=None):
    body = box_mesh(L, 0.1, 0.1, n=n, order=2) if body is None else body
    return FEModel.from_body(body, Material(E, nu, RHO), constraint=constraint)


@pytest.fixture(scope="module")
def rod():
    return _rod()


def _errors(r):
    return (r.contact_time / T_CONTACT - 1, r.impulse / (2 * MASS * SPEED) - 1,
            r.rebound_speed / SPEED, r.energy_ratio - 1)


# -- 1. the Saint-Venant rod --------------------------------------------------------------
def test_rod_consistent_mass_meets_the_analytic_oracles():
    r = integrate_penalty_wall(_rod((40, 1, 1)), PenaltyWall(SPEED), T_END, mass="consistent")
    dtc, dimp, reb, de = _errors(r)
    assert abs(dtc) <= CONTACT_TIME_RTOL, dtc
    assert abs(dimp) <= IMPULSE_RTOL, dimp
    assert REBOUND_RANGE[0] <= reb <= REBOUND_RANGE[1], reb
    assert abs(de) <= ENERGY_RTOL, de
    assert r.first_contact == 0.0 and r.max_penetration > 0


def test_rod_lumped_mass_meets_the_analytic_oracles_within_its_lumping_error():
    r = integrate_penalty_wall(_rod((20, 2, 2)), PenaltyWall(SPEED), T_END)
    dtc, dimp, reb, de = _errors(r)
    assert abs(dtc) <= LUMPED_CONTACT_TIME_RTOL, dtc
    assert abs(dimp) <= LUMPED_IMPULSE_RTOL, dimp
    assert LUMPED_REBOUND_RANGE[0] <= reb <= LUMPED_REBOUND_RANGE[1], reb
    assert abs(de) <= ENERGY_RTOL, de
    assert r.info["solver"] == "diagonal"
    # the mean force over the contact is the bar's impedance times v
    mean = r.impulse / r.contact_time
    assert abs(mean / (RHO * C0 * A * SPEED) - 1) <= LUMPED_CONTACT_TIME_RTOL + LUMPED_IMPULSE_RTOL


# -- 2. convergence -------------------------------------------------------------------------
@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_a_stiffer_wall_shortens_the_contact_time_error_and_the_penetration(rod, mass):
    soft = integrate_penalty_wall(rod, PenaltyWall(SPEED, stiffness=0.1), T_END, mass=mass)
    stiff = integrate_penalty_wall(rod, PenaltyWall(SPEED, stiffness=1.0), T_END, mass=mass)
    e_soft, e_stiff = (abs(r.contact_time / T_CONTACT - 1) for r in (soft, stiff))
    assert e_stiff <= STIFFNESS_GAIN[mass] * e_soft, (e_soft, e_stiff)
    assert stiff.max_penetration <= PENETRATION_RATIO * soft.max_penetration
    assert stiff.contact_time > T_CONTACT * (1 - CONTACT_TIME_RTOL)
    for r in (soft, stiff):
        assert abs(r.energy_ratio - 1) <= ENERGY_RTOL


def test_the_energy_error_falls_like_dt_squared(rod):
    res = np.array([1.0, 0.5, 0.25, 0.125])
    err = np.array([abs(integrate_penalty_wall(rod, PenaltyWall(SPEED), T_END,
                                               resolution=x).energy_ratio - 1) for x in res])
    assert np.all(np.diff(err) < 0), err
    slope = np.polyfit(np.log(res), np.log(err), 1)[0]
    assert slope >= ENERGY_SLOPE_MIN, (slope, err)


# -- 3. invariants ---------------------------------------------------------------------------
@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_impulse_equals_the_momentum_change(rod, mass):
    r = integrate_penalty_wall(rod, PenaltyWall(SPEED, normal=(-1, 0, 0)), T_END, mass=mass)
    p = r.info["mass_kg"] * (r.rebound_speed + SPEED)
    assert abs(r.impulse - p) <= INVARIANT_RTOL * p
    assert r.velocity_after[0] < 0  # pushed back towards -x by a wall on the +x side
    ep = r.episodes_array
    assert ep.shape == (len(r.episodes), 4) and np.isclose(ep[:, 2].sum(), r.impulse)
    assert r.energy_before == pytest.approx(r.kinetic[0], rel=1e-12)


def test_free_flight_until_the_gap_closes(rod):
    gap = 0.013
    with pytest.warns(UserWarning, match="still in contact"):
        r = integrate_penalty_wall(rod, PenaltyWall(SPEED, gap=gap), 0.02, save_every=7)
    assert abs(r.first_contact - gap / SPEED) <= INVARIANT_RTOL * gap / SPEED
    before = r.t < gap / SPEED
    assert np.all(r.force[before] == 0) and np.allclose(r.min_gap[before],
                                                         gap - SPEED * r.t[before])
    assert r.t[-1] <= 0.02 and r.t.size == r.n_steps // 7 + 1


def test_oblique_wall_and_observed_rows():
    model = _rod((6, 1, 1))
    body = model.body
    ss = SensorSet.from_body(body, [Sensor("far", point=(1.0, 0.05, 0.05))])
    C = np.zeros((2, model.n_dofs))
    C[0, 0], C[1, 3 * body.n_points - 1] = 1.0, 1.0
    nrm = np.array([1.0, 0.3, 0.2]) / np.linalg.norm([1.0, 0.3, 0.2])
    for obs in (C, ss):
        r = integrate_penalty_wall(model, PenaltyWall(SPEED, normal=nrm), 0.09, observe=obs)
        rows = np.asarray(getattr(obs, "C", obs) @ np.tile(-SPEED * nrm, body.n_points))
        assert np.allclose(r.velocity[:, 0], rows) and np.all(r.displacement[:, 0] == 0)
        Cd = getattr(obs, "C", obs)
        assert np.allclose(r.velocity[:, -1], Cd @ r.v_end, rtol=1e-12, atol=1e-12)
        assert np.allclose(r.displacement[:, -1], Cd @ r.u_end, rtol=1e-12, atol=1e-15)
    assert r.rebound_speed > 0.5 and abs(r.energy_ratio - 1) <= ENERGY_RTOL


@pytest.mark.parametrize("free", [("x",), ("x", "y", "rz")])
def test_rigid_insert_in_reduced_coordinates(free):
    body = box_mesh(L, 0.1, 0.1, n=(20, 1, 1), order=2)
    body = body.with_regions(insert=cells_in_box(body, (0.6, 0, 0), (0.8, 0.1, 0.1)))
    model = _rod(constraint=RigidInsert("insert", free=free), body=body)
    r = integrate_penalty_wall(model, PenaltyWall(SPEED), T_END)
    assert r.info["n_q"] == model.n_q < model.n_dofs
    assert ("block" in r.info["solver"]) == (len(free) > 1)
    p = r.info["mass_kg"] * (r.rebound_speed + SPEED)
    assert abs(r.impulse - p) <= INVARIANT_RTOL * p
    assert abs(r.energy_ratio - 1) <= ENERGY_RTOL
    assert 0.8 < r.rebound_speed < 1.005  # the block keeps part of the energy in vibration
    assert r.u_end.shape == (model.n_dofs,)
    with pytest.raises(ValueError, match=r"normal=.*rigid insert"):
        integrate_penalty_wall(model, PenaltyWall(SPEED, normal=(0, 0, 1)), T_END)


def test_still_in_contact_warns_and_leaves_the_separation_open(rod):
    with pytest.warns(UserWarning, match="still in contact"):
        r = integrate_penalty_wall(rod, PenaltyWall(SPEED), 0.5 * T_CONTACT)
    assert np.isnan(r.last_separation) and r.penalty[-1] > 0


# -- 4. the kernel against a dense loop ---------------------------------------------------
def _naive(model, wall, dt, n_steps):
    """Central difference with penalty springs, dense, node by node."""
    T = np.eye(model.n_dofs) if model.T is None else model.T.toarray()
    mL = lumped_mass(model)
    M = T.T @ np.diag(mL) @ T
    K = T.T @ model.K.toarray() @ T
    omega = estimate_omega_max(model, mass="lumped")
    k = wall.stiffness * mL[0::3] * omega ** 2
    n = np.array(wall.normal)
    X = model.body.points
    d = min(X @ n) - wall.gap
    v = np.linalg.lstsq(T, np.tile(-wall.speed * n, len(X)), rcond=None)[0]
    q = np.zeros_like(v)

    def acc(q):
        u = T @ q
        f = np.zeros(model.n_dofs)
        tot = 0.0
        for i, x in enumerate(X):
            g = n @ (x + u[3 * i:3 * i + 3]) - d
            if g < 0:
                f[3 * i:3 * i + 3] += -k[i] * g * n
                tot += -k[i] * g
        return np.linalg.solve(M, T.T @ f - K @ q), tot

    a, f0 = acc(q)
    F = [f0]
    for _ in range(n_steps):
        q = q + dt * v + 0.5 * dt * dt * a
        a1, f = acc(q)
        v = v + 0.5 * dt * (a + a1)
        a = a1
        F.append(f)
    return np.array(F), T @ v


@pytest.mark.filterwarnings("ignore:the body is still in contact")
@pytest.mark.parametrize("free", [None, ("x", "y", "rz")])
def test_kernel_matches_a_dense_python_loop(free):
    body = box_mesh(0.4, 0.1, 0.1, n=(3, 1, 1), order=2)
    cons = None
    if free is not None:
        body = body.with_regions(insert=cells_in_box(body, (0.2, 0, 0), (0.3, 0.1, 0.1)))
        cons = RigidInsert("insert", free=free)
    model = _rod(body=body, constraint=cons)
    wall = PenaltyWall(SPEED, normal=(1, 0.2, 0.1) if free is None else (1, 0, 0),
                       stiffness=3.0)
    r = integrate_penalty_wall(model, wall, 0.01)
    F, v = _naive(model, wall, r.dt, r.n_steps)
    assert F.max() > 0
    assert np.abs(r.force - F).max() <= KERNEL_RTOL * np.abs(F).max()
    assert np.abs(r.v_end - v).max() <= KERNEL_RTOL * SPEED


# -- 5. bad inputs ---------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, match", [
    (dict(speed=0.0), r"speed must be finite and > 0.*got 0\.0"),
    (dict(speed=-1.0), r"speed.*got -1\.0"),
    (dict(speed=np.nan), r"speed.*got nan"),
    (dict(speed=1.0, normal=(0, 0, 0)), r"normal must be 3 finite.*\(0, 0, 0\)"),
    (dict(speed=1.0, normal=(1, 0)), r"normal.*\(1, 0\)"),
    (dict(speed=1.0, normal=(1, np.inf, 0)), r"normal.*inf"),
    (dict(speed=1.0, gap=-0.1), r"gap must be finite and >= 0.*-0\.1"),
    (dict(speed=1.0, stiffness=0.0), r"stiffness must be finite and > 0.*0\.0"),
    (dict(speed=1.0, stiffness=np.inf), r"stiffness.*inf"),
])
def test_bad_wall(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PenaltyWall(**kwargs)


@pytest.mark.parametrize("value", ["1", True, None])
def test_wall_speed_must_be_a_number(value):
    with pytest.raises(TypeError, match=r"speed must be a real number"):
        PenaltyWall(value)


@pytest.mark.parametrize("kwargs, match", [
    (dict(t_end=0.0), r"t_end must be finite and > 0.*got 0\.0"),
    (dict(t_end=-1.0), r"t_end.*-1\.0"),
    (dict(dt=-1e-4), r"dt must be finite and > 0.*-0\.0001"),
    (dict(safety=0.0), r"safety must be finite and > 0.*0\.0"),
    (dict(safety=1.5), r"safety must be in \(0, 1\], got 1\.5"),
    (dict(resolution=0.0), r"resolution must be finite and > 0.*0\.0"),
    (dict(save_every=0), r"save_every must be an integer >= 1, got 0"),
    (dict(save_every=2.5), r"save_every.*2\.5"),
    (dict(mass="diagonal"), r"mass must be 'lumped' or 'consistent', got 'diagonal'"),
    (dict(observe=np.ones((2, 5))), r"observe must be finite rows of shape \(n_obs, \d+\).*\(2, 5\)"),
    (dict(observe="C"), r"observe must be a matrix.*'C'"),
    (dict(power_iterations=0), r"power_iterations must be an integer >= 1, got 0"),
    (dict(max_steps=10), r"max_steps=10"),
])
def test_bad_integrator_arguments(rod, kwargs, match):
    args = dict(t_end=T_END)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        integrate_penalty_wall(rod, PenaltyWall(SPEED), **args)


def test_a_step_beyond_the_stability_limit_is_refused(rod):
    with pytest.raises(StabilityError, match=r"dt=0\.01 s exceeds the stability limit"):
        integrate_penalty_wall(rod, PenaltyWall(SPEED), T_END, dt=0.01)
    with pytest.warns(UserWarning, match="still in contact"):
        r = integrate_penalty_wall(rod, PenaltyWall(SPEED), 0.005, dt=1e-4)
    assert r.n_steps == 50 and r.dt == pytest.approx(1e-4)


def test_wrong_types_and_unknown_keywords(rod):
    with pytest.raises(TypeError, match="model must be an FEModel"):
        integrate_penalty_wall("rod", PenaltyWall(SPEED), T_END)
    with pytest.raises(TypeError, match="wall must be a PenaltyWall"):
        integrate_penalty_wall(rod, 1.0, T_END)
    with pytest.raises(TypeError, match="unexpected keyword"):
        integrate_penalty_wall(rod, PenaltyWall(SPEED), T_END, stiffness=2.0)


def test_docstring_examples_run():
    res = doctest.testmod(P, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted >= 4


# -- slow: sweeps ------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_sweep_of_stiffness_and_step(mass):
    """Every (alpha, omega_p dt) of the grid conserves energy; penetration falls with alpha."""
    model = _rod((40, 1, 1))
    pen = []
    for alpha in (0.1, 1.0, 10.0):
        for res in (0.4, 0.2) if mass == "lumped" else (0.4,):
            r = integrate_penalty_wall(model, PenaltyWall(SPEED, stiffness=alpha), T_END,
                                       resolution=res, mass=mass)
            assert abs(r.energy_ratio - 1) <= ENERGY_RTOL
            p = r.info["mass_kg"] * (r.rebound_speed + SPEED)
            assert abs(r.impulse - p) <= INVARIANT_RTOL * p
        pen.append(r.max_penetration)
    assert np.all(np.diff(pen) < 0), pen


@pytest.mark.slow
def test_lumped_rebound_deficit_shrinks_with_the_cross_section():
    """The lumped rod's lost rebound is the cross-section's, not the penalty's."""
    loss = [1 - integrate_penalty_wall(_rod(n), PenaltyWall(SPEED), T_END).rebound_speed
            for n in ((20, 1, 1), (20, 2, 2), (20, 3, 3))]
    assert loss[0] > loss[1] > loss[2] > 0, loss


@pytest.mark.slow
def test_rod_nu_03_contact_time():
    """nu = 0.3: the bar velocity c0 still sets the contact time (within 5 %)."""
    r = integrate_penalty_wall(_rod((40, 1, 1), nu=0.3), PenaltyWall(SPEED), T_END,
                               mass="consistent")
    assert abs(r.contact_time / T_CONTACT - 1) <= 0.05
    assert abs(r.energy_ratio - 1) <= ENERGY_RTOL
