"""An elastic ball hits a rigid wall: Hertz's impact and the model's own quasi-static law.

The ball (R = 0.1 m, E = 1 MPa, nu = 0.3, rho = 1000 kg/m^3, curved P2, refined
at the south pole, element size R/4 elsewhere) falls on the wall z = -R
(normal (0, 0, 1)) at the speeds that give Hertz's a/R = 0.13 and 0.05
(0.1019 and 0.00935 m/s). The contact is `solve_contact` with the step
t_c / 1000 (Hertz's t_c), the basis' 40 elastic modes plus the residual
flexibility, and the boundary nodes within 1.1 Hertz approaches of the wall
as candidates (`CANDIDATE_GAP`). The approach is the centre of mass's
displacement toward the wall since the touch (t = 0), from the closed form
(`observe` of the mass-weighted mean displacement of the contact load).

Oracles (tests/oracles/hertz.py) and tolerances:
- The pole mesh: the mean edge of the tetrahedra within Hertz's contact
  radius a of the pole is at most a / 3 (`POLE_EDGE_MAX`; gmsh's target
  there is a / 4.5), a mesh node sits at the pole, and the far side keeps
  the coarse size.
- Hertz: contact time within `TOL_TIME_HERTZ` (6 % at a/R = 0.13, 3 % at
  0.05), maximum approach within `TOL_APPROACH_HERTZ` (6 %), restitution
  (rebound speed / v) >= `MIN_RESTITUTION` (0.99), energy after / before
  within `TOL_ENERGY` (0.5 %), penetration below `TOL_PENETRATION` (1e-3) of
  the maximum approach, one episode.
- The quasi-static inertia-relief force-approach law of the same FE model
  (`force_approach`, `quasi_static_impact`): contact time and maximum
  approach within `TOL_QUASI_STATIC` (1 %). The gap to Hertz is the finite
  ball's, not the dynamic contact's: the law reproduces it, and its own gap
  to Hertz (the law is stiffer: contact time about 0.35 a/R, approach about
  0.31 a/R below Hertz) is proportional to a/R at both speeds within
  `TOL_FINITE_BALL_SCALING` (10 %).
- The oracle itself: Hertz's law through the same ODE gives Hertz's closed
  form to 1e-8; HERTZ_TIME_CONSTANT is the quadrature of its integral; the
  path of the law agrees with `solve_lcp` (inside `force_approach`).

Slow (``-m slow``, about 4 minutes with an empty cache): a finer pole
(target a / 6), 20 dynamic modes, an 80-mode basis and the solver's own
(smaller) step keep the dynamic contact within `TOL_QUASI_STATIC` of the
law, and the law's contact time relative to Hertz at a/R = 0.05 moves by
less than `TOL_MESH_CHANGE` (0.5 %) between pole targets a / 4.5 and a / 6:
the remaining gap is the finite ball's, not the mesh's.
"""

from functools import lru_cache
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import quad

from modalsuper.contact import RigidWall, solve_contact
from modalsuper.fem import FEModel, Material
from modalsuper.geometry.validate import boundary_nodes
from modalsuper.modal import get_basis
from modalsuper.response.modal import observe
from .oracles.hertz import (HERTZ_TIME_CONSTANT, contact_radius_for, force_approach,
                           hertz_impact, quasi_static_impact)

R, E, NU, RHO = 0.1, 1.0e6, 0.3, 1000.0
NORMAL = np.array([0.0, 0.0, 1.0])     # the wall below the ball, at the sphere's pole vertex
H_COARSE = R / 4
N_MODES = 40
POLE_SIZE = 1 / 4.5       # refine_h / a (gmsh's tetrahedra there come out about 1.3 x larger)
POLE_RADIUS = 1.2         # refine_radius / a
CANDIDATE_GAP = 1.1       # candidates: boundary nodes with initial gap <= this * Hertz delta_max,
LAW_END = CANDIDATE_GAP   # and the law is followed that far
STEPS_PER_CONTACT = 1000  # contact step h = Hertz t_c / this

TOL_TIME_HERTZ = {0.13: 0.06, 0.05: 0.03}
TOL_APPROACH_HERTZ = 0.06
MIN_RESTITUTION = 0.99
TOL_ENERGY = 5e-3
TOL_PENETRATION = 1e-3
TOL_QUASI_STATIC = 0.01
POLE_EDGE_MAX = 1 / 3
TOL_MESH_CHANGE = 5e-3
TOL_FINITE_BALL_SCALING = 0.1


@lru_cache(maxsize=None)
def _ball(a_over_R, pole_size=POLE_SIZE):
    """The FE ball refined for Hertz's contact radius at a/R, and the approach speed."""
    pytest.importorskip("gmsh", reason="the refined ball needs the optional gmsh extra")
    from modalsuper.geometry.shapes import sphere

    speed = contact_radius_for(a_over_R, R, E, NU, RHO)
    a = hertz_impact(R, E, NU, RHO, speed).a
    body = sphere(R, h=H_COARSE, refine_at=-R * NORMAL, refine_h=pole_size * a,
                  refine_radius=POLE_RADIUS * a)
    return FEModel.from_body(body, Material(E, NU, RHO)), speed


@lru_cache(maxsize=None)
def _impact(a_over_R, *, pole_size=POLE_SIZE, n_modes=N_MODES, n_modes_contact=None,
            solver_step=False):
    """Dynamic contact, Hertz and the quasi-static law of one ball and speed.

    The contact step is Hertz's t_c / `STEPS_PER_CONTACT`, or the solver's own
    choice (``solver_step=True``: the bar-wave estimate / 400, about t_c / 1500
    at a/R = 0.13 and t_c / 2500 at 0.05).
    """
    model, speed = _ball(a_over_R, pole_size)
    basis = get_basis(model, n_modes=n_modes)
    m = model.total_mass
    hz = hertz_impact(R, E, NU, RHO, speed, mass=m)
    body = model.body
    nb = boundary_nodes(body.cells)
    g0 = body.points[nb] @ NORMAL + R
    nodes = nb[g0 <= CANDIDATE_GAP * hz.delta_max]
    wall = RigidWall(speed, normal=NORMAL, candidates=nodes,
                     dt=None if solver_step else hz.t_c / STEPS_PER_CONTACT,
                     n_modes_contact=n_modes_contact)
    res = solve_contact(basis, wall, model)
    # centre-of-mass displacement along the normal, closed form, from the touch (t = 0)
    t_n = np.tile(NORMAL, body.n_points)
    C = (model.M @ t_n)[None, :] / m
    n_t = int(1.05 * res.t_last_separation / res.dt) + 2
    com = observe(basis, res.load, C, 0.0, res.dt, n_t, "displacement", v0=res.v0,
                  model=model).y[0]
    law = force_approach(model, nodes, NORMAL, LAW_END * hz.delta_max)
    qs = quasi_static_impact(law, m, speed)
    return SimpleNamespace(model=model, basis=basis, hz=hz, res=res, approach=-com.min(),
                           law=law, qs=qs, speed=speed, a_over_R=a_over_R)


CASES = sorted(TOL_TIME_HERTZ, reverse=True)


@pytest.fixture(scope="module", params=CASES, ids=lambda x: f"a/R={x}")
def impact(request):
    return _impact(request.param)


def _report(c):
    ep = c.res.episodes[0]
    return (f"a/R={c.a_over_R}: t_c {ep.duration:.6g} s (Hertz {c.hz.t_c:.6g}, law "
            f"{c.qs.t_c:.6g}), approach {c.approach:.6g} m (Hertz {c.hz.delta_max:.6g}, law "
            f"{c.qs.delta_max:.6g}), e {ep.com_velocity @ NORMAL / c.speed:.6f}, "
            f"E after/before {c.res.energy_after / c.res.energy_before:.8f}")


# -- the mesh -------------------------------------------------------------------------------
@pytest.mark.parametrize("a_over_R", CASES, ids=lambda x: f"a/R={x}")
def test_pole_mesh_resolves_the_hertz_contact(a_over_R):
    model, speed = _ball(a_over_R)
    body, a = model.body, hertz_impact(R, E, NU, RHO, speed, mass=model.total_mass).a
    pole = -R * NORMAL
    assert np.linalg.norm(body.points - pole, axis=1).min() <= 1e-12 * R
    x = body.points[body.cells[:, :4]]                       # (n_cells, 4, 3) vertices
    edge = np.mean([np.linalg.norm(x[:, i] - x[:, j], axis=1)
                    for i, j in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))], axis=0)
    d = np.linalg.norm(x.mean(axis=1) - pole, axis=1)
    near = d <= a
    assert near.sum() >= 100
    assert edge[near].mean() <= POLE_EDGE_MAX * a, edge[near].mean() / a
    assert edge[d >= R].mean() >= 0.5 * H_COARSE          # the far side stays coarse


# -- against Hertz --------------------------------------------------------------------------
def test_contact_time_and_approach_against_hertz(impact):
    c = impact
    ep = c.res.episodes[0]
    assert ep.duration == pytest.approx(c.hz.t_c, rel=TOL_TIME_HERTZ[c.a_over_R]), _report(c)
    assert c.approach == pytest.approx(c.hz.delta_max, rel=TOL_APPROACH_HERTZ), _report(c)


def test_rebound_energy_and_penetration(impact):
    c = impact
    res = c.res
    assert len(res.episodes) == 1
    ep = res.episodes[0]
    assert ep.com_velocity @ NORMAL >= MIN_RESTITUTION * c.speed, _report(c)
    assert abs(res.energy_after / res.energy_before - 1) <= TOL_ENERGY, _report(c)
    assert max(res.max_penetration, res.max_penetration_mid) <= TOL_PENETRATION * c.approach
    assert ep.impulse == pytest.approx(c.model.total_mass * c.speed
                                       * (1 + ep.com_velocity @ NORMAL / c.speed), rel=1e-6)


# -- against the model's quasi-static law ---------------------------------------------------
def test_dynamic_contact_reproduces_the_quasi_static_law(impact):
    c = impact
    ep = c.res.episodes[0]
    assert ep.duration == pytest.approx(c.qs.t_c, rel=TOL_QUASI_STATIC), _report(c)
    assert c.approach == pytest.approx(c.qs.delta_max, rel=TOL_QUASI_STATIC), _report(c)
    # the law explains the gap to Hertz: what is left is far smaller than that gap
    gap_hertz = abs(ep.duration / c.hz.t_c - 1)
    assert abs(ep.duration / c.qs.t_c - 1) <= 0.25 * gap_hertz, _report(c)
    # and the law is conservative: the ODE rebounds at v (to its accuracy across the
    # law's few hundred kinks)
    assert c.qs.rebound_speed == pytest.approx(c.speed, rel=1e-6)
    assert c.qs.delta_max < c.law.delta[-1]      # the law was followed, not extrapolated


def test_the_gap_to_hertz_is_the_finite_ball_effect():
    # the law is stiffer than Hertz's half-space by a fraction proportional to a/R (the
    # pole mesh is scaled with a, so its own error would not scale so)
    cases = [_impact(x) for x in CASES]
    for quantity in ("t_c", "delta_max"):
        k = [(getattr(c.qs, quantity) / getattr(c.hz, quantity) - 1) / c.a_over_R
             for c in cases]
        assert max(k) < 0, (quantity, k)
        assert k[0] == pytest.approx(k[1], rel=TOL_FINITE_BALL_SCALING), (quantity, k)


def test_the_quasi_static_oracle_reproduces_hertz_for_hertz_law():
    hz = hertz_impact(R, E, NU, RHO, 0.1)
    qs = quasi_static_impact(lambda x: hz.k * max(float(x), 0.0) ** 1.5, hz.mass, hz.speed)
    assert qs.t_c == pytest.approx(hz.t_c, rel=1e-8)
    assert qs.delta_max == pytest.approx(hz.delta_max, rel=1e-8)
    assert qs.peak_force == pytest.approx(hz.peak_force, rel=1e-8)
    integral = quad(lambda x: 1.0 / np.sqrt(1.0 - x**2.5), 0.0, 1.0, limit=200)[0]
    assert HERTZ_TIME_CONSTANT == pytest.approx(2.0 * integral, rel=1e-10)
    assert HERTZ_TIME_CONSTANT == pytest.approx(2.9432, abs=1e-4)
    # in terms of (m^2 / (k^2 v))^(1/5) the constant is 3.218, not 2.94; Johnson's 2.87
    # goes with (m^2 / (R E*^2 v))^(1/5)
    tc_k = hz.t_c / (hz.mass**2 / (hz.k**2 * hz.speed)) ** 0.2
    assert tc_k == pytest.approx(3.2181, abs=1e-4)
    tc_E = hz.t_c / (hz.mass**2 / (hz.R * hz.E_star**2 * hz.speed)) ** 0.2
    assert tc_E == pytest.approx(2.87, abs=5e-3)


# -- convergence (slow) -----------------------------------------------------------------------
@pytest.mark.slow
def test_finer_pole_and_other_mode_counts_keep_the_quasi_static_agreement():
    base = _impact(0.05)
    fine = _impact(0.05, pole_size=1 / 6)
    for c in (fine, _impact(0.05, n_modes_contact=20), _impact(0.05, n_modes=80),
              _impact(0.13, solver_step=True)):
        ep = c.res.episodes[0]
        assert ep.duration == pytest.approx(c.qs.t_c, rel=TOL_QUASI_STATIC), _report(c)
        assert c.approach == pytest.approx(c.qs.delta_max, rel=TOL_QUASI_STATIC), _report(c)
    change = abs(fine.qs.t_c / fine.hz.t_c - base.qs.t_c / base.hz.t_c)
    assert change <= TOL_MESH_CHANGE, (_report(base), _report(fine))
