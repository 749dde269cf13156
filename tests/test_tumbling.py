"""`tumbling_motion`: contacts and floating-frame flights chained, and the general contact start.

Oracles: `solve_contact`'s default start reproduced by the general start; the
gaps of every boundary node on a fine grid of each flight (independently,
through `TumblingMotion.at`); momentum, angular momentum and energy constant on
each flight; a rigid body model of the second contact's geometry (the segment
frame maps the body exactly: no stretching).
"""

import numpy as np
import pytest

from modalsuper.contact import RigidWall, solve_contact
from modalsuper.errors import InputError, InputTypeError
from modalsuper.fem.model import FEModel, Material
from modalsuper.floating.tumbling import TumblingMotion, tumbling_motion
from modalsuper.geometry.structured import box_mesh
from modalsuper.geometry.validate import boundary_nodes
from modalsuper.modal.basis import ModalBasis

NORMAL = (1.0, 0.3, 0.0)  # a wall at an angle: the corner hits, the box spins, the far end returns


@pytest.fixture(scope="module")
def box():
    model = FEModel.from_body(box_mesh(0.2, 1.0, 0.2, n=(1, 4, 1), order=2),
                              Material(E=1e5, nu=0.3, rho=1000.0))
    return model, ModalBasis.compute(model, n_modes=12)


@pytest.fixture(scope="module")
def motion(box):
    model, basis = box
    return tumbling_motion(basis, model, RigidWall(0.1, normal=NORMAL, gap=0.01), t_end=12.0)


def test_general_start_reproduces_the_approach(box):
    model, basis = box
    wall = RigidWall(0.1, normal=NORMAL, gap=0.01)
    ref = solve_contact(basis, wall, model)
    again = solve_contact(basis, wall, model, q_init=ref.q_init, qd_init=ref.qd_init,
                          offset=ref.offset)
    assert np.array_equal(ref.nodes, again.nodes)
    assert np.allclose(again.force, ref.force, rtol=0, atol=1e-12 * ref.force.max())
    assert again.energy_after == pytest.approx(ref.energy_after, rel=1e-12)
    with pytest.raises(InputError, match="give both q_init and qd_init"):
        solve_contact(basis, wall, model, qd_init=ref.qd_init)
    with pytest.raises(InputError, match="q_init must be"):
        solve_contact(basis, wall, model, q_init=ref.q_init[:3], qd_init=ref.qd_init)


def test_the_box_comes_back_and_every_contact_is_resolved(box, motion):
    model, basis = box
    assert len(motion.segments) >= 3, motion.note
    assert all(s.contact.episodes for s in motion.segments)
    assert "returns to the wall" in motion.note
    # no boundary node inside the wall on any flight (independent evaluation of every node)
    wall = RigidWall(0.1, normal=NORMAL, gap=0.01)
    nb = boundary_nodes(model.body.cells)
    X = model.body.points[nb]
    d = wall.plane_offset(model.body, nb)
    size = float(np.ptp(model.body.points, axis=0).max())
    for seg in motion.segments:
        t = np.linspace(seg.t_floating, seg.t_end, 400, endpoint=False)[1:]
        g = ((X[:, :, None] + motion.at(X, t)) * wall.normal[None, :, None]).sum(axis=1) - d
        assert g.min() > -max(seg.handover, 1e-9 * size), (seg.t0, g.min())


def test_invariants_on_each_flight_and_energy_across_contacts(box, motion):
    e0 = motion.segments[0].contact.energy_before
    for seg in motion.segments:
        t = np.linspace(seg.t_floating, seg.t_end, 50, endpoint=False)
        p, h, e = motion.momentum(t), motion.angular_momentum(t), motion.energy(t)
        assert np.abs(p - p[0]).max() <= 1e-12 * np.abs(p).max()
        assert np.abs(h - h[0]).max() <= 1e-10 * np.abs(h).max()
        assert np.ptp(e) <= 1e-12 * e[0]
        # energy across the contacts: the wall's work and the hand-over's linearisation error
        assert abs(e[0] / e0 - 1) <= 5e-3, seg.t0
    # the wall pushes: the momentum along the normal grows at every contact
    n = np.asarray(RigidWall(0.1, normal=NORMAL).normal)
    pn = [float(motion.momentum([s.t_floating])[0] @ n) for s in motion.segments]
    assert all(b > a for a, b in zip(pn, pn[1:]))


def test_the_segment_frames_are_rigid_maps(box, motion):
    model, _ = box
    for seg in motion.segments:
        R = seg.rotation
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
    # on a flight, distances between material points are kept up to the elastic strain
    X = model.body.points[[0, -1]]
    seg = motion.segments[-1]
    t = np.linspace(seg.t_floating, seg.t_end, 20, endpoint=False)
    x = X[:, :, None] + motion.at(X, t)
    L = np.linalg.norm(x[0] - x[1], axis=0)
    assert np.abs(L / np.linalg.norm(X[0] - X[1]) - 1).max() < 1e-2


def test_velocity_is_the_time_derivative_of_displacement(box, motion):
    model, _ = box
    X = model.body.points[[3, 17]]
    seg = motion.segments[1]
    for t in (0.5 * (seg.t0 + seg.t_floating), 0.5 * (seg.t_floating + seg.t_end)):
        h = 1e-5
        u = motion.at(X, [t - h, t + h])
        v = motion.at(X, [t], "velocity")[:, :, 0]
        assert np.allclose((u[:, :, 1] - u[:, :, 0]) / (2 * h), v, rtol=1e-5, atol=1e-8)


def test_orientation_and_com_on_flights(box, motion):
    seg = motion.segments[-1]
    t = np.linspace(seg.t_floating, seg.t_end, 5, endpoint=False)
    R, W = motion.orientation(t)
    c = motion.com(t)
    assert R.shape == (5, 3, 3) and W.shape == (5, 3) and c.shape == (5, 3)
    assert np.allclose(np.diff(c, axis=0) / np.diff(t)[:, None],
                       motion.momentum(t[:1]) / box[0].total_mass)
    with pytest.raises(InputError, match="flights only"):
        motion.energy([motion.segments[1].t0 + 1e-6])


def test_a_limit_on_contacts_ends_the_record(box):
    model, basis = box
    m = tumbling_motion(basis, model, RigidWall(0.1, normal=NORMAL, gap=0.01), t_end=12.0,
                        max_contacts=1)
    assert len(m.segments) == 1 and m.t_end < 12.0 and "max_contacts" in m.note
    with pytest.raises(InputError, match="t must lie in the record"):
        m.at(model.body.points[:1], [m.t_end + 1.0])


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(wall="wall"), InputTypeError, "wall must be a RigidWall"),
    (dict(contact=3), InputTypeError, "contact must be a ContactResult"),
    (dict(t_end=-1.0), InputError, "t_end"),
    (dict(max_contacts=0), InputError, "max_contacts"),
])
def test_bad_inputs(box, kwargs, error, match):
    model, basis = box
    args = dict(wall=RigidWall(0.1, normal=NORMAL, gap=0.01), t_end=1.0)
    args.update(kwargs)
    with pytest.raises(error, match=match):
        tumbling_motion(basis, model, args.pop("wall"), **args)


def test_motion_type(motion):
    assert isinstance(motion, TumblingMotion)
    assert motion.contact_intervals[0][0] == pytest.approx(0.1, rel=1e-2)  # 0.01 m at 0.1 m/s


def test_rigid_state_at_any_time_matches_the_flights_and_is_continuous(box, motion):
    seg = motion.segments[1]
    t_fly = np.linspace(seg.t_floating, seg.t_end, 7, endpoint=False)
    c, R, W = motion.rigid(t_fly)
    R2, W2 = motion.orientation(t_fly)
    assert np.allclose(c, motion.com(t_fly), rtol=0, atol=1e-14)
    assert np.allclose(R, R2, atol=1e-14) and np.allclose(W, W2, atol=1e-14)
    # across the hand-over from the contact's linear theory to the flight: continuous to
    # the linearisation error (theta^2)
    eps = 1e-9
    c, R, W = motion.rigid([seg.t_floating - eps, seg.t_floating + eps])
    theta = float(np.linalg.norm(seg.floating.theta_start))
    assert np.abs(R[1] - R[0]).max() <= theta**2 + 1e-6
    assert np.linalg.norm(c[1] - c[0]) <= theta**2 * 1.0 + 1e-6
    # at the start of a contact (the frame change) the state is continuous too
    c, R, W = motion.rigid([seg.t0 - eps, seg.t0 + eps])
    assert np.abs(R[1] - R[0]).max() < 1e-6 and np.linalg.norm(c[1] - c[0]) < 1e-6
    assert np.linalg.norm(W[1] - W[0]) < 1e-6


def test_fields_of_every_node_match_the_located_evaluation(box, motion):
    model, _ = box
    nodes = [0, 7, 40, model.body.points.shape[0] - 1]
    X = model.body.points[nodes]
    seg = motion.segments[1]
    t = np.array([0.5 * (seg.t0 + seg.t_floating), seg.t_floating + 0.3, motion.t_end])
    u, v, el = motion.fields(t)
    assert u.shape == (model.body.points.shape[0], 3, 3)
    scale = np.abs(motion.at(X, t)).max()
    assert np.allclose(u[nodes], motion.at(X, t), rtol=0, atol=1e-9 * scale)
    assert np.allclose(v[nodes], motion.at(X, t, "velocity"), rtol=0,
                       atol=1e-9 * np.abs(v).max())
    assert np.abs(el).max() < 0.1 * np.abs(u).max()  # the elastic part is small


def test_the_wall_work_of_a_contact_is_reported(box, monkeypatch):
    # every contact does some work through the solver's rounding and stepping: with a zero
    # threshold each one is reported; with the default none of the box's is
    import modalsuper.floating.tumbling as tmod
    model, basis = box
    monkeypatch.setattr(tmod, "CONTACT_WORK_RTOL", 0.0)
    m = tmod.tumbling_motion(basis, model, RigidWall(0.1, normal=NORMAL, gap=0.01), t_end=12.0)
    works = [n for n in m.notes if "in work: the rigid wall does none" in n]
    assert len(works) == len(m.segments)


def test_no_work_note_at_the_default_threshold(motion):
    assert not any("in work" in n for n in motion.notes)


def test_bad_points_and_quantities(box, motion):
    model, _ = box
    with pytest.raises(InputError, match="finite reference positions of shape"):
        motion.at([[0.0, 0.0]], [0.1])
    with pytest.raises(InputError, match="quantity must be one of"):
        motion.at(model.body.points[:1], [0.1], "jerk")
