"""`tumbling_motion(frame=...)`: a tumbling body whose flights use the coupled FFRF model.

Oracles:

- a stiffer body (coupling estimate below the switch's 1e-3): the coupled tumbling
  equals the decoupled one to the order of the estimate (return time, orientation,
  angular and centre-of-mass velocity), and the two do differ;
- invariants on every coupled flight: momentum (rounding), total angular momentum
  and energy (the integrator's tolerance); across the contacts the energy to the
  contact solver's accuracy and the normal momentum growing, as for the decoupled
  flights; no boundary node inside the wall (every node evaluated through ``at``);
- a soft body (estimate 5e-3): the first flight and the return time against
  Exudyn's ObjectFFRFreducedOrder (an independent code, tests/oracles/exudyn_ffrf.py)
  from the same state; the decoupled flight is off by about its own estimate;
- the coupled return search against a root of the gap evaluated through ``at``;
- bad ``frame``, ``omega_rtol`` and ``rtol`` give one-line errors before any work.
"""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from modalsuper.contact import RigidWall, solve_contact
from modalsuper.errors import InputError, InputTypeError
from modalsuper.fem.model import FEModel, Material
from modalsuper.floating import floating_response
from modalsuper.floating.coupled import CoupledResponse, spin_ratio
from modalsuper.floating.recontact import wall_return
from modalsuper.floating.tumbling import tumbling_motion
from modalsuper.geometry.structured import box_mesh
from modalsuper.geometry.validate import boundary_nodes
from modalsuper.modal.basis import ModalBasis

NORMAL = (1.0, 0.3, 0.0)  # a wall at an angle: the corner hits, the box spins, the far end returns


def _wall():
    return RigidWall(0.1, normal=NORMAL, gap=0.01)


def _box(E, n_modes):
    model = FEModel.from_body(box_mesh(0.2, 1.0, 0.2, n=(1, 4, 1), order=2),
                              Material(E=E, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=n_modes)
    return model, basis, solve_contact(basis, _wall(), model)


@pytest.fixture(scope="module")
def soft():
    return _box(1e5, 6)


@pytest.fixture(scope="module")
def soft_coupled(soft):
    model, basis, contact = soft
    return tumbling_motion(basis, model, _wall(), contact, t_end=2.2, frame="floating-coupled")


@pytest.fixture(scope="module")
def stiff():
    model, basis, contact = _box(1e7, 4)
    kw = dict(t_end=2.5, max_contacts=2)
    return (model, tumbling_motion(basis, model, _wall(), contact, frame="floating-decoupled", **kw),
            tumbling_motion(basis, model, _wall(), contact, frame="floating-coupled", **kw))


def _angle(Ra, Rb):
    """Angle of Ra^T Rb, rad (atan2 of the skew part and the cosine: accurate near 0)."""
    D = np.einsum("tji,tjk->tik", Ra, Rb)
    s = 0.5 * np.linalg.norm(np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0],
                                       D[:, 1, 0] - D[:, 0, 1]], axis=1), axis=1)
    return np.arctan2(s, (np.trace(D, axis1=1, axis2=2) - 1.0) / 2.0)


# -- (a) a stiffer body: coupled = decoupled to the estimate's order -----------------------
def test_stiff_body_coupled_equals_decoupled_to_the_estimate(stiff):
    model, dec, cpl = stiff
    assert cpl.frames == ("floating-coupled",) * 2 and dec.frames == ("floating-decoupled",) * 2
    fr = cpl.segments[0].floating
    est = fr.coupling["angular_velocity_error"]
    assert 1e-5 < est < 1e-3, est                     # below the switch's default tolerance
    sd, sc = dec.segments[0], cpl.segments[0]
    flight = sd.t_end - sd.t_floating
    # the return time (the second contact's start) and the end of the record
    assert abs(sc.t_end - sd.t_end) <= est * flight
    assert abs(cpl.t_end - dec.t_end) <= 10 * est * (dec.t_end - sd.t_floating)
    t = np.linspace(sd.t_floating, min(sd.t_end, sc.t_end), 30, endpoint=False)
    Rd, Wd = dec.orientation(t)
    Rc, Wc = cpl.orientation(t)
    dW = np.linalg.norm(Wc - Wd, axis=1) / np.linalg.norm(Wd, axis=1)
    assert 0.01 * est < dW.max() <= 2 * est           # distinct models, close to the estimate
    turned = np.abs(_angle(Rd[:1], Rd)).max()         # the rotation over the flight, rad
    assert _angle(Rc, Rd).max() <= 2 * est * max(turned, 1.0)
    m = model.total_mass
    vd, vc = dec.momentum(t[:1])[0] / m, cpl.momentum(t[:1])[0] / m
    assert np.linalg.norm(vc - vd) <= 1e-12 * np.linalg.norm(vd)  # the same hand-over state
    # after the second contact (from states that differ by the estimate's order; on the
    # scales of the approach speed and of the first flight's spin)
    s2d, s2c = dec.segments[1], cpl.segments[1]
    t2 = np.array([max(s2d.t_floating, s2c.t_floating)])
    v2d, v2c = dec.momentum(t2)[0] / m, cpl.momentum(t2)[0] / m
    assert np.linalg.norm(v2c - v2d) <= 10 * est * _wall().speed
    W2d, W2c = dec.orientation(t2)[1][0], cpl.orientation(t2)[1][0]
    assert np.linalg.norm(W2c - W2d) <= 10 * est * np.linalg.norm(Wd, axis=1).max()


# -- (b) invariants on the coupled flights, and across contacts ----------------------------
def test_invariants_on_coupled_flights_and_energy_across_contacts(soft, soft_coupled):
    model, _, contact = soft
    motion = soft_coupled
    assert len(motion.segments) >= 3, motion.note
    assert all(isinstance(s.floating, CoupledResponse) for s in motion.segments)
    assert all(s.decoupled is s.floating.decoupled for s in motion.segments)
    e0 = contact.energy_before
    for seg in motion.segments:
        t = np.linspace(seg.t_floating, seg.t_end, 50, endpoint=False)
        p, h, e = motion.momentum(t), motion.angular_momentum(t), motion.energy(t)
        assert np.abs(p - p[0]).max() <= 1e-12 * np.abs(p).max()
        assert np.abs(h - h[0]).max() <= 1e-9 * np.abs(h).max()     # DOP853 at rtol 1e-10
        assert np.ptp(e) <= 1e-8 * e[0]
        # across the contacts: the wall's work and the hand-over's linearisation error
        assert abs(e[0] / e0 - 1) <= 5e-3, seg.t0
    n = np.asarray(_wall().normal)
    pn = [float(motion.momentum([s.t_floating])[0] @ n) for s in motion.segments]
    assert all(b > a for a, b in zip(pn, pn[1:]))


def test_no_boundary_node_passes_the_wall_on_a_coupled_flight(soft, soft_coupled):
    model, _, contact = soft
    motion = soft_coupled
    nb = boundary_nodes(model.body.cells)
    X = model.body.points[nb]
    d = contact.offset
    size = float(np.ptp(model.body.points, axis=0).max())
    for seg in motion.segments:
        t = np.linspace(seg.t_floating, seg.t_end, 300, endpoint=False)[1:]
        g = ((X[:, :, None] + motion.at(X, t)) * _wall().normal[None, :, None]).sum(axis=1) - d
        assert g.min() > -max(seg.handover, 1e-9 * size), (seg.t0, g.min())
        if seg.wall_return.time is not None:   # and at the return a node is at the wall
            x = X + motion.at(X, [seg.t_end])[:, :, 0]
            assert abs((x @ _wall().normal - d).min()) <= 3 * seg.wall_return.tolerance


def test_fields_and_derivatives_on_a_coupled_flight(soft, soft_coupled):
    model, _, _ = soft
    motion = soft_coupled
    seg = motion.segments[1]
    nodes = [0, 7, 40, model.body.points.shape[0] - 1]
    X = model.body.points[nodes]
    t = np.array([seg.t_floating + 0.01, 0.5 * (seg.t_floating + seg.t_end)])
    u, v, el = motion.fields(t)
    scale = np.abs(motion.at(X, t)).max()
    assert np.allclose(u[nodes], motion.at(X, t), rtol=0, atol=1e-9 * scale)
    assert np.allclose(v[nodes], motion.at(X, t, "velocity"), rtol=0, atol=1e-9 * np.abs(v).max())
    h = 1e-5
    for tk in t:
        du = motion.at(X, [tk - h, tk + h])
        vk = motion.at(X, [tk], "velocity")[:, :, 0]
        assert np.allclose((du[:, :, 1] - du[:, :, 0]) / (2 * h), vk, rtol=1e-5, atol=1e-8)
    # the rigid state is the coupled solution's
    c, R, W = motion.rigid(t)
    R2, W2 = motion.orientation(t)
    assert np.allclose(R, R2, atol=1e-14) and np.allclose(W, W2, atol=1e-14)
    # the state carried into each new contact (R, c and the elastic q, q' of the coupled
    # solution at the return): positions continuous to rounding; each node's velocity up to
    # the linear theory's missing Omega x u (u its elastic displacement)
    eps = 1e-9
    for s2 in motion.segments[1:]:
        u2, v2, _ = motion.fields([s2.t0 - eps, s2.t0 + eps])
        assert np.abs(u2[:, :, 1] - u2[:, :, 0]).max() < 1e-9
        _, _, el = motion.fields([s2.t0 - eps])
        _, W0 = motion.orientation([s2.t0 - eps])
        jump = np.linalg.norm(v2[:, :, 1] - v2[:, :, 0], axis=1)
        assert np.all(jump <= np.linalg.norm(W0) * np.linalg.norm(el[:, :, 0], axis=1) * 1.01
                      + 1e-9)


# -- (c) a soft body: the first flight and its return against Exudyn ---------------------
def test_first_flight_and_return_against_exudyn(soft, soft_coupled):
    pytest.importorskip("exudyn")
    from tests.oracles.exudyn_ffrf import exudyn_floating

    model, basis, contact = soft
    seg = soft_coupled.segments[0]
    cr = seg.floating
    fr = cr.decoupled
    est = cr.coupling["angular_velocity_error"]
    assert est > 1e-3                                  # the coupling matters here
    wall = RigidWall(0.1, normal=NORMAL, gap=0.0)
    nb = boundary_nodes(model.body.cells)
    # the decoupled flight's return, searched as tumbling_motion does
    back_d = wall_return(fr, wall, t_end=2.2, boundary=nb, offset=contact.offset,
                         allowance=seg.handover)
    t_c, t_d = seg.t_end, back_d.time
    h = 2e-3
    t = np.concatenate([cr.t_start + np.linspace(0.0, t_c - cr.t_start - h, 8),
                        t_c + np.linspace(-h, h, 81)[1:]])
    ex = exudyn_floating(basis, model, fr, t, rtol=1e-10, atol=1e-12)
    Rc, Oc = cr.orientation(t)
    Rd, Od = fr.orientation(t)
    assert _angle(Rc, ex["R"]).max() < 1e-9
    rel = lambda O: np.max(np.linalg.norm(O - ex["omega"], axis=1)  # noqa: E731
                           / np.linalg.norm(ex["omega"], axis=1))
    assert rel(Oc) < 1e-8
    assert est / 3 < rel(Od) < 3 * est                 # the decoupled one: off by its estimate
    # Exudyn's return: the first zero of the smallest boundary-node gap, from its R and q
    r = model.body.points[nb] - fr.reference_com
    Phi = np.stack([basis.phi[3 * nb + c] for c in range(3)], axis=1)
    y = r[None] + np.einsum("bcn,tn->tbc", Phi, ex["q"])
    x = fr.com(t)[:, None, :] + np.einsum("tij,tbj->tbi", ex["R"], y)
    g = (x @ wall.normal - contact.offset).min(axis=1)
    assert g[:7].min() > 0                             # no earlier touch on the coarse grid
    fine = slice(8, None)
    i = int(np.flatnonzero(g[fine] <= 0)[0])
    t_ex = brentq(CubicSpline(t[fine], g[fine]), t[fine][i - 1], t[fine][i])
    # coupled: the touch tolerance (1e-9 m) over the normal speed; decoupled: far off
    assert abs(t_c - t_ex) < 1e-7
    assert abs(t_d - t_ex) > 100 * abs(t_c - t_ex) and abs(t_d - t_ex) > 1e-6


# -- the coupled return search, alone -----------------------------------------------------
def test_coupled_return_against_the_gap_through_at():
    model = FEModel.from_body(box_mesh(0.2, 1.0, 0.2, n=(1, 4, 1), order=2),
                              Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=4)
    # receding at 0.05 m/s, spinning at 1 rad/s about z and a little about y: the long side
    # swings round (the rigid answer would be 0.2303 s, as in floating.recontact's docstring)
    v0 = model.rigid_modes() @ [0.05, 0.0, 0.0, 0.0, 0.2, 1.0]
    cr = floating_response(basis, model, v0=v0, frame="floating-coupled")
    wall = RigidWall(0.1, gap=0.1)
    back = wall_return(cr, wall, t_end=10.0)
    nb = boundary_nodes(model.body.cells)
    X = model.body.points[nb]
    d = wall.plane_offset(model.body, nb)

    def gap(t):
        return float(((X + cr.at(X, [t])[:, :, 0]) @ wall.normal).min() - d)

    t_grid = np.linspace(0.0, back.time, 200)
    g = np.array([gap(t) for t in t_grid[1:-1]])
    assert g.min() > 0                                  # nothing earlier
    t_ref = brentq(lambda t: gap(t) - back.tolerance, 0.5 * back.time, back.time + 0.01)
    assert back.time == pytest.approx(t_ref, abs=1e-8)
    assert 0.2 < back.time < 0.26
    assert spin_ratio(cr) > 0.5


# -- frame="floating": the switch per flight, with its reason ------------------------------
def test_floating_decides_per_flight_and_says_why(soft):
    model, basis, contact = soft
    kw = dict(t_end=2.2, max_contacts=1)
    auto = tumbling_motion(basis, model, _wall(), contact, frame="floating", **kw)
    assert auto.frames == ("floating-coupled",)
    assert "switched from the decoupled form" in auto.segments[0].frame_reason
    assert any(n.startswith("flight 1: coupled FFRF model") for n in auto.notes)
    loose = tumbling_motion(basis, model, _wall(), contact, frame="floating", omega_rtol=1.0, **kw)
    assert loose.frames == ("floating-decoupled",)
    assert "<= omega_rtol = 1" in loose.segments[0].frame_reason
    # a flight that does not rotate keeps the decoupled form whatever the estimate says (the
    # spin rule, exercised here by raising its threshold above this flight's spin ratio 0.82)
    import modalsuper.floating.tumbling as tmod
    assert 0.5 < spin_ratio(auto.segments[0].floating) < 1.0
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(tmod, "FLOATING_SPIN_RTOL", 1.0)
        still = tumbling_motion(basis, model, _wall(), contact, frame="floating", **kw)
    assert still.frames == ("floating-decoupled",)
    assert "the body does not rotate" in still.segments[0].frame_reason
    plain = tumbling_motion(basis, model, _wall(), contact, **kw)
    assert plain.frames == ("floating-decoupled",) and plain.segments[0].frame_reason == ""
    assert plain.segments[0].decoupled is plain.segments[0].floating
    assert plain.segments[0].t_end == loose.segments[0].t_end


# -- (d) bad inputs -----------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, match", [
    (dict(frame="coupled"), r"frame must be one of \['floating-decoupled', 'floating', "
                            r"'floating-coupled'\], got 'coupled'"),
    (dict(frame=None), r"frame must be one of .*, got None"),
    (dict(frame="floating", omega_rtol=-1e-3), r"omega_rtol must be a positive relative "
                                               r"tolerance \(e.g. 1e-3\) or None, got -0.001"),
    (dict(omega_rtol=float("nan")), r"omega_rtol must be .* got nan"),
    (dict(omega_rtol="1e-3"), r"omega_rtol must be .* got '1e-3'"),
    (dict(rtol=0.1), r"rtol must lie in \[1e-13, 0.001\] \(DOP853's useful range\), got rtol = 0.1"),
])
def test_bad_frame_and_tolerances(kwargs, match):
    model = FEModel.from_body(box_mesh(0.2, 1.0, 0.2, n=(1, 2, 1), order=1),
                              Material(E=1e5, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=2)
    with pytest.raises(InputError, match=match) as err:
        tumbling_motion(basis, model, _wall(), t_end=1.0, **kwargs)
    assert "\n" not in str(err.value)


def test_bad_envelope_interval_and_spin_ratio_input(soft_coupled):
    cr = soft_coupled.segments[0].floating
    with pytest.raises(InputError, match=r"interval must satisfy 0 <= tau_a <= tau_b, got "
                                         r"\[1.0, 0.5\] s"):
        cr.rotation.envelope(1.0, 0.5)
    # the sampled envelope is the maximum on a fine grid to 1e-3 (recontact's bounds take
    # 1.5 times it)
    env = cr.rotation.envelope(0.0, 0.5)
    _, Om, q, qd = cr.rotation.kinematics(np.linspace(0.0, 0.5, 2001))
    assert np.linalg.norm(Om, axis=1).max() == pytest.approx(env["omega"], rel=1e-3)
    assert np.all(np.abs(q).max(axis=0) <= env["amplitude"] * (1 + 1e-3))
    assert np.all(np.abs(qd / cr.omega).max(axis=0) <= env["amplitude"] * (1 + 1e-3))
    with pytest.raises(InputTypeError, match="fr must be a FloatingResponse, got str"):
        spin_ratio("fr")
