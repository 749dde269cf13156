"""The free horse of ``modalsuper demo --quick`` tumbles (issue 14, item 6).

The demo runs once per test session (`tests.test_demo.quick_demo`, shared with
tests/test_demo.py). Checked here: the free variant's sensor velocities are the
`TumblingMotion`'s (evaluated again, one time at a time, and against a central
difference of its displacement); no boundary node is inside the wall on a flight;
the energy of each flight is constant and that of the approach; the spectra's
shares; the summary keys and the report's re-contacts and figures. The two new
figure builders are checked on small inputs without the demo.
"""

import json

import numpy as np
import pytest

from tests.test_demo import quick_demo


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    pytest.importorskip("gmsh")
    return quick_demo(tmp_path_factory)


@pytest.fixture(scope="module")
def free(demo):
    return demo[1]["free"]


@pytest.fixture(scope="module")
def summary(demo):
    return json.loads((demo[0] / "summary.json").read_text())


def _flight_times(motion, n=6):
    """A few times inside each flight (not at its ends), s."""
    out = []
    for seg in motion.segments:
        if seg.t_end > seg.t_floating:
            out.append(np.linspace(seg.t_floating, seg.t_end, n + 2)[1:-1])
    return out


@pytest.mark.gmsh
def test_the_free_horse_comes_back_to_the_wall(free):
    m = free.motion
    assert m is not None and len(m.segments) >= 2, m.note   # the hind end swings back
    assert free.summary["tumbling"]["n_contacts"] == len(m.segments)
    assert free.summary["tumbling"]["contact_times"] == [list(c) for c in m.contact_intervals]


@pytest.mark.gmsh
def test_velocity_signals_are_the_motion_at_those_times(free):
    from modalsuper.sensors import SensorSet, paper_sensors

    m, t, v = free.motion, free.t, free.velocity.values
    sset = SensorSet.from_body(free.body, paper_sensors("velocity"))
    starts = [s.t0 for s in m.segments[1:]]
    picks = {0, 1, t.size // 3, t.size - 1}
    picks |= {int(np.searchsorted(t, s)) + 1 for s in starts[:2]}      # in re-contacts
    picks |= {int(np.searchsorted(t, m.segments[-1].t_floating)) + 3}   # last flight
    scale = np.abs(v).max()
    for i in sorted(picks):
        got = m.at(sset, [t[i]], "velocity").values[:, :, 0]
        np.testing.assert_allclose(v[:, :, i], got, rtol=0, atol=1e-12 * scale,
                                   err_msg=f"t = {t[i]}")
    d = free.velocity_detail
    j = d.n_t // 2
    np.testing.assert_allclose(d.values[:, :, j], m.at(sset, [d.t[j]], "velocity").values[:, :, 0],
                               rtol=0, atol=1e-12 * scale)
    # the velocity is the time derivative of the displacement (central difference, h = 1e-4 s)
    h = 1e-4
    for tf in _flight_times(m, 2)[:3] + [_flight_times(m, 2)[-1]]:
        for tt in tf:
            x = m.at(sset, [tt - h, tt + h], "displacement").values
            fd = (x[:, :, 1] - x[:, :, 0]) / (2 * h)
            np.testing.assert_allclose(fd, m.at(sset, [tt], "velocity").values[:, :, 0],
                                       rtol=0, atol=1e-5 * scale, err_msg=f"t = {tt}")


@pytest.mark.gmsh
def test_the_elastic_velocity_is_the_body_frame_vibration(free):
    """velocity_elastic = v - (c' + Omega x (x - c)), which on a flight is R u_e': its
    length per sensor is that of the body-frame modal velocity C phi q_e'(t) (oracle:
    the last flight's elastic state, evolved by hand)."""
    from modalsuper.sensors import SensorSet, paper_sensors

    seg = free.motion.segments[-1]
    fr, basis = seg.floating, free.basis
    sset = SensorSet.from_body(free.body, paper_sensors("velocity"))
    rows = np.asarray(sset.C @ basis.phi).reshape(len(sset.names), 3, -1)
    t = free.t
    idx = np.searchsorted(t, seg.t_floating) + np.array([1, 7, 500, t.size // 2])
    for i in idx:
        dt = t[i] - seg.t0 - fr.t_start
        qd = fr.qd_start * np.cos(fr.omega * dt) - fr.q_start * fr.omega * np.sin(fr.omega * dt)
        want = np.linalg.norm(rows @ qd, axis=1)
        got = np.linalg.norm(free.velocity_elastic.values[:, :, i], axis=1)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12, err_msg=f"t = {t[i]}")
    assert free.velocity_elastic.values[:, :, idx].any()


@pytest.mark.gmsh
def test_no_boundary_node_inside_the_wall_during_flights(free):
    """Sampled on every flight: no boundary node deeper in the wall than the hand-over of
    that flight (the floating frame starts from the contact's linear theory, off by up to
    `TumblingSegment.handover`, the allowance `wall_return` grants), nor than the contact
    solver's own penetration bound (tests/test_demo.py: 1e-3 speed duration)."""
    from modalsuper.geometry.validate import boundary_nodes

    m, c = free.motion, free.contact
    n = np.asarray(c.wall.normal, dtype=float)
    d = float(c.wall.plane_offset(free.body))
    nb = boundary_nodes(free.body.cells)
    X = np.asarray(free.body.points)[nb]
    imp = free.summary["impact"]
    bound = 1e-3 * imp["speed"] * imp["duration"]
    worst = []
    for seg, tf in zip(m.segments, _flight_times(m, 8)):
        tf = np.concatenate([[seg.t_floating + 1e-9], tf])     # the start of the flight too
        u, _, _ = m.fields(tf)
        gap = np.einsum("j,pjt->pt", n, X[:, :, None] + u[nb]) - d
        worst.append((float(gap.min()), float(tf[np.argmin(gap.min(axis=0))]), seg.handover))
    for g, tt, handover in worst:
        assert g >= -max(handover, bound), (g, tt, handover, worst)
    assert min(g for g, _, _ in worst) < 0.05     # the horse does come close (the re-contacts)


@pytest.mark.gmsh
def test_energy_of_each_flight_is_constant_and_the_approach(free):
    m = free.motion
    mass = free.model.total_mass
    e_approach = 0.5 * mass * free.summary["impact"]["speed"] ** 2
    flights = _flight_times(m, 12)
    assert len(flights) == len(m.segments)
    for tf in flights:
        e = m.energy(tf)
        assert np.ptp(e) / e[0] <= 1e-9, np.ptp(e) / e[0]
        assert abs(e[0] / e_approach - 1) <= 1e-2, e[0] / e_approach
    # momentum and angular momentum are constant on a flight and jump at the contact
    p0, p1 = (m.momentum(tf) for tf in flights[:2])
    assert np.ptp(p0, axis=0).max() <= 1e-12 * np.abs(p0).max()
    assert np.abs(p1[0] - p0[0]).max() > 1e-3 * mass * free.summary["impact"]["speed"]
    tu = free.summary["tumbling"]
    assert tu["energy_first_flight_J"] == pytest.approx(m.energy(flights[0][:1])[0], rel=1e-6)


@pytest.mark.gmsh
def test_spectra_shares_sum_to_one(summary):
    sp = summary["variants"]["free"]["spectra_shares"]
    assert sp["spectrum"] == "rotating_line_spectrum"
    sensors = summary["variants"]["free"]["sensors"]
    for name, sh in list(sp["sensors"].items()) + [("total", sp["total"])]:
        assert sh["n_peaks"] > 0, name
        for what in ("count", "energy"):
            assert sum(sh[what].values()) == pytest.approx(1.0, abs=1e-12), (name, what)
    for name, sh in sp["sensors"].items():
        assert sh["n_peaks"] == len(sensors[name]["peaks_hz"])
        for x in sh["rotation_only"]:
            assert x["kind"] in ("rotation", "sideband")
    assert sp["total"]["n_peaks"] == sum(sh["n_peaks"] for sh in sp["sensors"].values())


@pytest.mark.gmsh
def test_summary_keys_of_the_free_variant(summary, free):
    s = summary["variants"]["free"]
    tu, ro = s["tumbling"], s["rotation"]
    assert tu["frame"] == "floating-decoupled" and "Omega/omega_1" in tu["frame_note"]
    assert 0 <= tu["handover_max_m"] < 0.05 and len(tu["flights"]) == tu["n_contacts"]
    assert ro["regime"] and 0.0 <= ro["angle_end_deg"] <= 180.0
    assert s["record"]["t_spectrum_start"] >= free.motion.segments[-1].t_floating
    mo = summary["motion"]["free"]
    assert mo["t_last"] >= free.motion.contact_intervals[-1][1]   # the video shows the tumble
    assert {"free_rigid_motion.png", "free_rotation.png"} <= set(summary["figures"])
    assert "tumbling" not in summary["variants"]["constrained"]


@pytest.mark.gmsh
def test_report_lists_the_recontacts(demo, summary):
    md = (demo[0] / "report.md").read_text()
    tu = summary["variants"]["free"]["tumbling"]
    assert "re-contacts at" in md and "floating-decoupled" in md
    for a, _ in tu["contact_times"][1:]:
        assert f"{a:.4g} s" in md
    assert "figures/free_rigid_motion.png" in md and "figures/free_rotation.png" in md
    assert "only the rotation explains" in md
    ro = summary["variants"]["free"]["rotation"]
    assert "the slowest rotation line is at" in md
    assert ro["sidebands_resolved"] == (ro["f_rot_min_hz"] > ro["resolution_hz"])
    assert "linear theory: rigid rotation linearised" not in md


# -- the figure builders, without the demo --------------------------------------------
def test_plot_rigid_motion_gaps_and_contacts():
    pytest.importorskip("matplotlib")
    from modalsuper.report.plot import plot_rigid_motion

    t = np.linspace(0.0, 2.0, 41)
    v = np.vstack([np.where(t < 1.0, -0.1, 0.08), 0 * t, 0 * t])
    h = np.where((t > 0.9) & (t < 1.1), np.nan, 1.0) * np.ones((3, 1))
    fig = plot_rigid_motion(t, v, h, contacts=[(0.0, 0.1), (0.9, 1.1)], title="x")
    a1, a2 = fig.axes
    assert [p.get_gid() for p in a1.patches].count("contact") == 2
    assert np.isnan(a2.get_lines()[0].get_ydata()).sum() == np.isnan(h[0]).sum()
    with pytest.raises(ValueError, match=r"angular_momentum must have shape \(3, n_t\)"):
        plot_rigid_motion(t, v, h[:, :5])
    with pytest.raises(ValueError, match="com_velocity must be finite or NaN"):
        plot_rigid_motion(t, np.full((3, 41), np.inf), h)
    with pytest.raises(ValueError, match="contacts must be finite pairs with t0 <= t1"):
        plot_rigid_motion(t, v, h, contacts=[(1.0, 0.5)])


def test_plot_rotation_angle():
    pytest.importorskip("matplotlib")
    from modalsuper.report.plot import plot_rotation_angle

    t = np.linspace(0.0, 10.0, 101)
    fig = plot_rotation_angle(t, np.degrees(np.arccos(np.cos(t))), contacts=[(1.0, 2.0)])
    ax = fig.axes[0]
    assert ax.get_ylim() == (0.0, 180.0) and ax.patches[0].get_gid() == "contact"
    with pytest.raises(ValueError, match=r"angle_deg must have shape \(n_t,\) = \(101,\)"):
        plot_rotation_angle(t, t[:5])


@pytest.mark.gmsh
def test_results_h5_has_the_free_horses_rigid_motion(demo, free):
    h5py = pytest.importorskip("h5py")
    m = free.motion
    with h5py.File(demo[0] / "results.h5", "r") as f:
        assert "rigid" not in f["constrained"]
        g = f["free/rigid"]
        com, R, W = g["com"][:], g["rotation"][:], g["omega"][:]
        assert com.shape == (3, free.t.size) and R.shape == (3, 3, free.t.size)
        picks = np.array([free.t.size // 2, free.t.size - 1])
        c_ref, R_ref, W_ref = m.rigid(free.t[picks])
        np.testing.assert_allclose(com[:, picks].T, c_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.moveaxis(R[:, :, picks], -1, 0), R_ref, atol=1e-12)
        np.testing.assert_allclose(W[:, picks].T, W_ref, rtol=1e-12, atol=1e-15)
        RtR = np.einsum("jit,jkt->tik", R, R)
        assert np.abs(RtR - np.eye(3)).max() < 1e-10            # rotations, not stretches
        seg = m.segments[-1]
        h = seg.floating.angular_momentum([seg.floating.t_start])[0] @ seg.rotation.T
        np.testing.assert_allclose(g.attrs["angular_momentum"], h, rtol=1e-12)
        assert "coupling" in g.attrs and g.attrs["frame"].startswith("floating")


@pytest.mark.gmsh
def test_the_free_horses_strip_shows_the_returns(summary, free):
    times = summary["motion"]["free"]["strip_times"]
    iv = free.motion.contact_intervals
    assert iv[0][0] in times and iv[0][1] in times       # the first touch and separation
    assert iv[1][0] in times and iv[-1][1] in times      # the first return and the last contact
    assert times == sorted(times) and len(times) == 7
    assert len(summary["motion"]["constrained"]["strip_times"]) == 6   # one contact: default


def test_the_demo_frame_is_checked_before_any_work():
    from dataclasses import replace

    from modalsuper.workflows import demo as demo_module

    with pytest.raises(ValueError, match=r"DemoConfig.frame must be one of \['floating-decoupled'"):
        demo_module.run_variant("free", replace(demo_module.QUICK, frame="rigid"))


def test_the_frame_note_says_which_model_and_why():
    from types import SimpleNamespace

    from modalsuper.workflows.demo_tumbling import _frame_note

    worst = dict(omega_ratio=0.05, omega_ratio_squared=0.0025, vibration_angular_momentum=0.12)
    dec = _frame_note(SimpleNamespace(frames=("floating-decoupled",) * 3), "floating-decoupled",
                      worst)
    assert dec.startswith("decoupled closed form on every flight") and "12 % of |L|" in dec
    assert "--frame floating" in dec
    mixed = _frame_note(SimpleNamespace(frames=("floating-coupled", "floating-decoupled",
                                                "floating-coupled")), "floating", worst)
    assert mixed.startswith("coupled floating-frame model (DOP853) on 2 of 3 flights")
    assert "estimated angular-velocity error" in mixed


@pytest.mark.slow
@pytest.mark.gmsh
def test_the_quick_demo_with_coupled_flights(tmp_path):
    """`modalsuper demo --quick --frame floating` (about a minute more than the default): the
    report names the coupled model, every flight's model is listed, energy kept to 1e-2."""
    from modalsuper.cli.main import main

    assert main(["demo", "--quick", "--frame", "floating", "--out", str(tmp_path),
                 "--quiet", "--no-figures"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    tu = s["variants"]["free"]["tumbling"]
    assert tu["frame_asked"] == "floating" and "floating-coupled" in tu["frames"]
    assert tu["frame_note"].startswith("coupled floating-frame model")
    assert abs(tu["energy_last_flight_J"] / tu["energy_approach_J"] - 1) < 1e-2
    assert "coupled floating-frame model" in (tmp_path / "report.md").read_text()
