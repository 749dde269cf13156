"""``modalsuper run`` in the floating frame (issue 14, item 5): ``[motion] frame``, inertial
sensor signals, and ``/rigid`` in results.h5.

Oracles: hand values of a box's rigid motion (momentum = impulse / mass, the moment of the
impulse about the centre of mass, J of a box), finite differences of the written R(t), the
floating-frame objects (`floating_response`, `tumbling_motion`) and `modal_response` built
here, independently of the run, from the same mesh and load.
"""

import json
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from modalsuper.cli import main
from modalsuper.contact import RigidWall
from modalsuper.fem.model import FEModel, Material
from modalsuper.floating.response import floating_response
from modalsuper.floating.tumbling import tumbling_motion
from modalsuper.geometry.io import load_mesh, save
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import HalfSine, Load, PointForce
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import modal_response
from modalsuper.sensors import Sensor, SensorSet
from modalsuper.workflows.run import resolve_frame, run_scene, write_results
from modalsuper.workflows.scene import Scene, SceneError

MASS = 1000.0 * 1.0 * 0.1 * 0.1          # kg, the 1 x 0.1 x 0.1 m bar
CORNER = [1.0, 0.1, 0.1]                 # the pulse's point, m
L_HAND = np.array([0.05, 0.0, -0.5])     # (CORNER - centre) x (0, -1 N s, 0), N m s
J_HAND = MASS / 12 * np.array([0.1**2 + 0.1**2, 1.0 + 0.1**2, 1.0 + 0.1**2])  # kg m^2
SENSORS = [{"name": "tip", "point": [0.0, 0.05, 0.05]},
           {"name": "corner", "point": [0.0, 0.1, 0.0], "quantity": "displacement"}]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("floating")
    save(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2), d / "bar.vtu")
    save(box_mesh(0.2, 1.0, 0.2, n=(1, 4, 1), order=2), d / "box.vtu")
    return d


def _bar_scene(E=1e6, **motion):
    d = {"body": {"mesh": "bar.vtu"}, "material": {"E": E, "nu": 0.3, "rho": 1000.0},
         "modes": {"n_modes": 6, "skip_rtol": 0.0},
         "load": {"kind": "force", "point": CORNER, "direction": [0.0, -1.0, 0.0],
                  "impulse": 1.0, "duration": 0.01},
         "time": {"t_end": 0.5, "fs": 1000.0}, "sensors": [dict(s) for s in SENSORS]}
    if motion:
        d["motion"] = motion
    return d


def _read(path):
    with h5py.File(path) as f:
        g = f["rigid"]
        out = {k: g[k][:] for k in ("com", "rotation", "omega")}
        out.update({k: g.attrs[k] for k in ("angular_momentum", "frame", "note")})
        out["coupling"] = json.loads(g.attrs["coupling"])
        out["t"] = f["time"][:]
        out["tip"], out["corner"] = f["signals/tip"][:], f["signals/corner"][:]
        out["file_frame"] = f.attrs["frame"]
    return out


def _independent(folder, E, name="bar.vtu", n_modes=6):
    body = load_mesh(folder / name)
    model = FEModel.from_body(body, Material(E, 0.3, 1000.0))
    return body, model, ModalBasis.compute(model, n_modes=n_modes)


# -- the key ------------------------------------------------------------------------------
@pytest.mark.parametrize("motion, match", [
    ({"frame": "rotating"}, r"\[motion\] frame must be one of \['floating', 'floating-coupled', "
                            r"'linear'\], got 'rotating'"),
    ({"frame": 1}, r"\[motion\] frame must be a string, got int 1"),
    ({"spin": True}, r"unknown key\(s\) \['spin'\] in \[motion\]; allowed: \['frame'\]"),
])
def test_bad_frame_values_are_refused_naming_key_value_and_choices(motion, match):
    with pytest.raises(SceneError, match=match):
        Scene.from_dict({**_bar_scene(), "motion": motion})


@pytest.mark.parametrize("frame", ["floating", "floating-coupled"])
def test_a_floating_frame_on_a_constrained_body_is_refused_before_meshing(frame, folder, capsys):
    d = _bar_scene(frame=frame)
    d["body"]["insert"] = {"box": [[0.4, -1, -1], [0.6, 1, 1]], "free": ["x"]}
    with pytest.raises(SceneError, match=rf"\[motion\] frame = '{frame}' needs a free body, but "
                                         r"\[body.insert\] constrains it \(free = \['x'\]\)"):
        Scene.from_dict(d, base_dir=folder)
    # the CLI: exit 2, one line, no output folder made (nothing was meshed or written)
    path = folder / f"constrained_{frame}.toml"
    path.write_text(f'[body]\nmesh = "bar.vtu"\n[body.insert]\nbox = [[0.4, -1, -1], [0.6, 1, 1]]\n'
                    f'[material]\nE = 1e6\nnu = 0.3\nrho = 1000.0\n[modes]\nn_modes = 4\n'
                    f'[load]\nkind = "pulse"\nspeed = 0.1\n[time]\nt_end = 0.1\nfs = 100.0\n'
                    f'[motion]\nframe = "{frame}"\n[[sensors]]\nname = "tip"\n'
                    f'point = [0.0, 0.05, 0.05]\n')
    assert main(["run", str(path), "--out", str(folder / f"out_{frame}")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs a free body" in err[0]
    assert not (folder / f"out_{frame}").exists()


def test_coupled_with_a_wall_is_a_valid_scene():
    d = _bar_scene(frame="floating-coupled")
    d["load"] = {"kind": "wall", "speed": 0.1}
    assert Scene.from_dict(d).motion == {"frame": "floating-coupled"}  # the tumbling body
    assert Scene.from_dict({**d, "motion": {"frame": "floating"}}).motion["frame"] == "floating"


def test_default_frame_per_body(folder):
    free = Scene.from_dict(_bar_scene(), base_dir=folder)
    assert free.motion == {}
    body = SimpleNamespace(n_rigid=6), SimpleNamespace(constraint=None)
    held = SimpleNamespace(n_rigid=1), SimpleNamespace(constraint=object())
    assert resolve_frame(free, *body) == "floating"
    assert resolve_frame(free, *held) == "linear"
    asked = Scene.from_dict(_bar_scene(frame="floating-coupled"), base_dir=folder)
    assert resolve_frame(asked, *body) == "floating-coupled"
    with pytest.raises(SceneError, match=r"frame = 'floating-coupled' needs a free body .* "
                                         r"n_rigid = 1 and a constraint"):
        resolve_frame(asked, *held)
    # end to end: a constrained bar runs linear and writes no /rigid
    d = _bar_scene()
    d["body"]["insert"] = {"box": [[0.4, -1, -1], [0.6, 1, 1]], "free": ["x"]}
    d["modes"] = {"n_modes": 4}
    d["time"] = {"t_end": 0.05, "fs": 200.0}
    res = run_scene(Scene.from_dict(d, base_dir=folder), cache=False)
    assert res.frame == "linear" and res.motion is None and res.rigid is None
    with h5py.File(write_results(res, folder / "held")) as f:
        assert "rigid" not in f and f.attrs["frame"] == "linear"


# -- a corner pulse: the bar tumbles ------------------------------------------------------
@pytest.fixture(scope="module", params=[(1e6, "floating-coupled"), (1e9, "floating-decoupled")],
                ids=["soft-coupled", "stiff-decoupled"])
def tumble(request, folder):
    """The default frame on a free bar kicked at a corner; the soft bar spins at 0.15 of its
    first frequency (the switch picks the coupled model), the stiff one at 0.005 (decoupled)."""
    E, used = request.param
    res = run_scene(Scene.from_dict(_bar_scene(E), base_dir=folder), cache=False)
    data = _read(write_results(res, folder / f"tumble_{E:g}"))
    return E, used, res, data


def test_the_default_frame_of_a_free_bar_is_floating(tumble):
    _, used, res, data = tumble
    assert res.frame == "floating" and data["file_frame"] == "floating"
    assert data["frame"] == used, data["note"]
    assert ("coupled FFRF" in data["note"]) == (used == "floating-coupled")
    assert {"omega_ratio", "omega_ratio_squared", "vibration_angular_momentum",
            "angular_velocity_error"} <= set(data["coupling"])


def test_rotation_is_orthonormal_and_omega_is_its_derivative(tumble):
    _, _, _, data = tumble
    R, W, t = data["rotation"], data["omega"], data["t"]
    assert R.shape == (3, 3, t.size) and W.shape == (3, t.size)
    Rt = np.moveaxis(R, -1, 0)
    assert np.abs(np.einsum("tji,tjk->tik", Rt, Rt) - np.eye(3)).max() < 1e-12
    assert np.abs(np.linalg.det(Rt) - 1).max() < 1e-12
    # [Omega]x = R' R^T (inertial angular velocity), R' by central differences
    dt = t[1] - t[0]
    S = np.einsum("tij,tkj->tik", (Rt[2:] - Rt[:-2]) / (2 * dt), Rt[1:-1])
    W_fd = np.stack([S[:, 2, 1] - S[:, 1, 2], S[:, 0, 2] - S[:, 2, 0], S[:, 1, 0] - S[:, 0, 1]]) / 2
    after = t[1:-1] > 0.011  # the load ends at 0.01 s (one sample either side of it differs)
    scale = np.abs(W).max()
    assert scale > 1.0  # it really spins (3 rad/s about the bar's axis, hand value)
    # central differences: error ~ dt^2 |Omega|^3 / 6 = 4.5e-6 rad/s here
    assert np.abs(W_fd[:, after] - W[:, 1:-1][:, after]).max() < 2e-5 * scale


def test_the_centre_of_mass_moves_uniformly_at_impulse_over_mass(tumble):
    _, _, _, data = tumble
    t, c = data["t"], data["com"]
    after = t >= 0.01
    v = np.diff(c[:, after], axis=1) / np.diff(t[after])
    np.testing.assert_allclose(v, np.array([[0.0], [-1.0 / MASS], [0.0]]) * np.ones_like(v),
                               rtol=0, atol=1e-9 / MASS)
    np.testing.assert_allclose(c[:, 0], [0.5, 0.05, 0.05], atol=1e-12)  # at rest before the load


def test_angular_momentum_is_the_moment_of_the_impulse(tumble):
    _, used, _, data = tumble
    h = data["angular_momentum"]
    # the linear theory's is exactly L_HAND; the floating frame's is second order off it: the
    # rotation during the load (theta_start, 0.015 rad here) and, for the coupled model's
    # total, the vibration's share, both reported
    c = data["coupling"]
    share = c["vibration_angular_momentum"] if used == "floating-coupled" else 0.0
    dev = np.linalg.norm(h - L_HAND) / np.linalg.norm(L_HAND)
    assert 0.1 * c["theta_start"] < dev <= c["theta_start"] + share


def test_sensors_record_the_floating_frame_evaluated_independently(tumble, folder):
    E, used, res, data = tumble
    body, model, basis = _independent(folder, E)
    load = Load.build(body, PointForce(CORNER), [0.0, -1.0, 0.0], HalfSine(0.0, 0.01, impulse=1.0))
    fr = floating_response(basis, model, load, frame=used)
    t = data["t"]
    sset = SensorSet.from_body(body, [Sensor("tip", point=SENSORS[0]["point"])])
    cset = SensorSet.from_body(body, [Sensor("corner", point=SENSORS[1]["point"],
                                             quantity="displacement")])
    after, before = t >= fr.t_start, t < fr.t_start
    rtol = 1e-12 if used == "floating-decoupled" else 1e-7  # two DOP853 runs of the same ODE
    for key, s in (("tip", sset), ("corner", cset)):
        got = data[key]
        expect = fr.at(s, t[after]).values[0]
        np.testing.assert_allclose(got[:, after], expect, rtol=0,
                                   atol=rtol * np.abs(expect).max())
        lin = modal_response(basis, load, t[before], derivatives=(0, 1))
        Phi = np.asarray(s.C @ np.hstack([basis.phi0, basis.phi]))
        q = lin.qd if s.quantities[0] == "velocity" else lin.q
        np.testing.assert_allclose(got[:, before], Phi @ q, rtol=0,
                                   atol=1e-12 * np.abs(got).max())
    # and it is not the linear theory: the bar has turned by ~0.3 rad about z at the end
    lin = modal_response(basis, load, t[-1:], derivatives=(1,))
    v_lin = np.asarray(sset.C @ np.hstack([basis.phi0, basis.phi])) @ lin.qd
    assert np.linalg.norm(data["tip"][:, -1] - v_lin[:, 0]) > 0.1 * np.linalg.norm(v_lin)


def test_linear_is_unchanged(folder):
    res = run_scene(Scene.from_dict(_bar_scene(frame="linear"), base_dir=folder), cache=False)
    assert res.frame == "linear" and res.motion is None
    body, model, basis = _independent(folder, 1e6)
    load = Load.build(body, PointForce(CORNER), [0.0, -1.0, 0.0], HalfSine(0.0, 0.01, impulse=1.0))
    t = res.signals["velocity"].t
    r = modal_response(basis, load, t, derivatives=(1,))
    C = SensorSet.from_body(body, [Sensor("tip", point=SENSORS[0]["point"])]).C
    expect = np.asarray(C @ np.hstack([basis.phi0, basis.phi])) @ r.qd
    got = res.signals["velocity"]["tip"]
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12 * np.abs(got).max())
    data = _read(write_results(res, folder / "linear"))
    assert data["frame"] == "linear" and data["coupling"] == {}
    # the linear H0 state: Omega = J^-1 (moment of the impulse) after the load, hand values
    after = data["t"] >= 0.01
    np.testing.assert_allclose(data["omega"][:, after], (L_HAND / J_HAND)[:, None]
                               * np.ones((1, int(after.sum()))), rtol=0, atol=1e-9)
    np.testing.assert_allclose(data["angular_momentum"], L_HAND, rtol=0, atol=1e-9)


# -- the tumbling box comes back to a tilted wall -----------------------------------------
@pytest.mark.parametrize("frame", [None, "floating-coupled"], ids=["default", "coupled"])
def test_a_wall_scene_resolves_every_return_and_says_so(folder, frame):
    """The box's flights have coupling estimates of 3e-3 to 0.5: the default "floating"
    switches every one of them to the coupled model, as "floating-coupled" asks."""
    wall = {"kind": "wall", "speed": 0.1, "normal": [1.0, 0.3, 0.0], "gap": 0.01}
    d = {"body": {"mesh": "box.vtu"}, "material": {"E": 1e5, "nu": 0.3, "rho": 1000.0},
         "modes": {"n_modes": 12}, "load": wall, "time": {"t_end": 5.0, "fs": 25.0},
         "sensors": [{"name": "end", "point": [0.1, 1.0, 0.1]}]}
    if frame is not None:
        d["motion"] = {"frame": frame}
    res = run_scene(Scene.from_dict(d, base_dir=folder), cache=False)
    assert res.frame == (frame or "floating") and res.modes_used.size == 12
    data = _read_wall(write_results(res, folder / f"wall_{frame}"))
    # independently: the same tumbling motion from the mesh
    body, model, basis = _independent(folder, 1e5, "box.vtu", 12)
    motion = tumbling_motion(basis, model, RigidWall(0.1, normal=(1.0, 0.3, 0.0), gap=0.01),
                             t_end=5.0, frame=frame or "floating")
    n_returns = len(motion.segments) - 1
    assert n_returns >= 2
    assert motion.frames == ("floating-coupled",) * len(motion.segments)
    assert data["note"].count("returns to the wall") == n_returns, data["note"]
    assert data["note"].count("coupled FFRF model, switched from the decoupled form") == \
        (len(motion.segments) if frame is None else 0), data["note"]
    assert "coupled FFRF" in data["note"]
    assert {"omega_ratio", "vibration_angular_momentum", "angular_velocity_error"} <= \
        set(data["coupling"])
    assert data["frame"] == "floating-coupled" and data["episodes"] == \
        len(motion.segments[0].contact.episodes)
    sset = SensorSet.from_body(body, [Sensor("end", point=[0.1, 1.0, 0.1])])
    expect = motion.at(sset, data["t"]).values[0]
    np.testing.assert_allclose(data["end"], expect, rtol=0, atol=1e-9 * np.abs(expect).max())
    c, R, W = motion.rigid(data["t"])
    np.testing.assert_allclose(data["com"], c.T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["rotation"], np.moveaxis(R, 0, -1), rtol=0, atol=1e-10)
    seg = motion.segments[-1]
    h = motion.angular_momentum([seg.t_floating])[0]
    np.testing.assert_allclose(data["angular_momentum"], h, rtol=1e-9)
    # the wall turned it: the last flight leaves at more than 5 degrees from the reference
    Rl = np.moveaxis(data["rotation"], -1, 0)[-1]
    assert np.degrees(np.arccos((np.trace(Rl) - 1) / 2)) > 5.0


def _read_wall(path):
    with h5py.File(path) as f:
        g = f["rigid"]
        out = {k: g[k][:] for k in ("com", "rotation", "omega")}
        out.update({k: g.attrs[k] for k in ("angular_momentum", "frame", "note")})
        out["coupling"] = json.loads(g.attrs["coupling"])
        out["t"], out["end"] = f["time"][:], f["signals/end"][:]
        out["episodes"] = f["contact/episodes"].shape[0]
    return out


def test_a_body_that_does_not_rotate_keeps_the_decoupled_form(folder):
    """An axial kick through the centre of mass: the spin is rounding; the switch's estimate
    (relative to a vanishing |L|) would pick the coupled model, 2e-7 off the linear theory."""
    d = _bar_scene()
    d["load"].update(point=[1.0, 0.05, 0.05], direction=[-1.0, 0.0, 0.0])
    res = run_scene(Scene.from_dict(d, base_dir=folder), cache=False)
    assert res.rigid["frame"] == "floating-decoupled" and "does not rotate" in res.rigid["note"]
    body, model, basis = _independent(folder, 1e6)
    load = Load.build(body, PointForce([1.0, 0.05, 0.05]), [-1.0, 0.0, 0.0],
                      HalfSine(0.0, 0.01, impulse=1.0))
    t = res.signals["velocity"].t
    C = SensorSet.from_body(body, [Sensor("tip", point=SENSORS[0]["point"])]).C
    expect = np.asarray(C @ np.hstack([basis.phi0, basis.phi])) @ modal_response(
        basis, load, t, derivatives=(1,)).qd
    got = res.signals["velocity"]["tip"]
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12 * np.abs(got).max())
