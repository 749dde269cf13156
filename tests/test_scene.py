"""Scenes: validation with named keys, the run, the results layout, and the skip rule."""

import copy
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import h5py
import numpy as np
import pytest

from modalsuper.cli import main
from modalsuper.geometry.io import save
from modalsuper.geometry.structured import box_mesh
from modalsuper.workflows.scene import EXAMPLE, Scene, SceneError
from modalsuper.workflows.run import run_scene, write_results


def _scene_dict(tmp_path):
    """The example scene on a gmsh-free box mesh file."""
    mesh = save(box_mesh(1.0, 0.1, 0.1, n=(10, 1, 1), order=2), tmp_path / "bar.vtu")
    d = tomllib.loads(EXAMPLE)
    d["body"] = {"mesh": mesh.name}
    d["modes"] = {"n_modes": 30}
    d["time"] = {"t_end": 0.5, "fs": 1000.0}
    d["sensors"] = [{"name": "tip", "point": [0.0, 0.05, 0.05]},
                    {"name": "mid", "point": [0.5, 0.05, 0.05], "quantity": "displacement"}]
    return d


def test_run_writes_results_h5_and_csv(tmp_path):
    scene = Scene.from_dict(_scene_dict(tmp_path), base_dir=tmp_path)
    res = run_scene(scene, cache=False)
    path = write_results(res, tmp_path / "out")
    with h5py.File(path) as f:
        t = f["time"][:]
        assert t.shape == (501,) and t[1] == pytest.approx(1e-3)
        tip = f["signals/tip"]
        assert tip.shape == (3, 501) and tip.attrs["quantity"] == "velocity"
        assert tip.attrs["units"] == "m/s" and f["signals/mid"].attrs["units"] == "m"
        np.testing.assert_allclose(tip.attrs["position"], [0.0, 0.05, 0.05])
        csv = np.loadtxt(tmp_path / "out" / "tip.csv", delimiter=",", skiprows=1)
        np.testing.assert_allclose(csv[:, 1:].T, tip[:], rtol=1e-15)
        np.testing.assert_allclose(csv[:, 0], t, rtol=1e-15)
        assert f.attrs["n_skipped_negligible"] + f["modes/used"].size + f.attrs["n_skipped_cutoff"] == 30


def test_signals_match_an_independent_modal_response(tmp_path):
    from modalsuper.modal.cache import get_basis
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.geometry.io import load_mesh
    from modalsuper.loads import HalfSine, Load, PointForce
    from modalsuper.response.modal import modal_response
    from modalsuper.sensors import Sensor, SensorSet

    d = _scene_dict(tmp_path)
    d["modes"]["skip_rtol"] = 0.0
    res = run_scene(Scene.from_dict(d, base_dir=tmp_path), cache=False)
    body = load_mesh(tmp_path / "bar.vtu")
    model = FEModel.from_body(body, Material(1e6, 0.3, 1000.0))
    basis = get_basis(model, n_modes=30, cache=False)
    load = Load.build(body, PointForce([1.0, 0.05, 0.05]), [-1.0, 0, 0],
                      HalfSine(0.0, 1e-3, impulse=0.01))
    t = np.array([0.002, 0.1, 0.25, 0.5])
    r = modal_response(basis, load, t)
    C = SensorSet.from_body(body, [Sensor("tip", point=[0.0, 0.05, 0.05])]).C
    expect = np.asarray(C @ np.hstack([basis.phi0, basis.phi])) @ r.qd
    got = \
        res.signals["velocity"]["tip"][:, np.rint(t * 1000).astype(int)]
    scale = np.abs(res.signals["velocity"]["tip"]).max()
    np.testing.assert_allclose(got, expect, atol=1e-12 * scale)


def test_times_list_and_uniform_grid_agree(tmp_path):
    d = _scene_dict(tmp_path)
    a = run_scene(Scene.from_dict(d, base_dir=tmp_path), cache=False)
    d2 = copy.deepcopy(d)
    d2["time"] = {"times": [0.25, 0.003, 0.5]}
    b = run_scene(Scene.from_dict(d2, base_dir=tmp_path), cache=False)
    ta, ya = a.signals["velocity"].t, a.signals["velocity"]["tip"]
    idx = [250, 3, 500]
    np.testing.assert_allclose(ta[idx], [0.25, 0.003, 0.5], rtol=1e-15)
    scale = np.abs(ya).max()
    np.testing.assert_allclose(b.signals["velocity"]["tip"], ya[:, idx], atol=1e-12 * scale)


def test_skip_rule_and_cutoff_are_counted_and_harmless(tmp_path):
    d = _scene_dict(tmp_path)
    # axial load and sensors on the axis: bending and torsion do not show
    d["load"]["point"] = [1.0, 0.05, 0.05]
    d["sensors"] = [{"name": "tip", "point": [0.0, 0.05, 0.05]}]
    full = copy.deepcopy(d)
    full["modes"]["skip_rtol"] = 0.0
    a = run_scene(Scene.from_dict(full, base_dir=tmp_path), cache=False)
    b = run_scene(Scene.from_dict(d, base_dir=tmp_path), cache=False)
    assert a.n_skipped_negligible == 0 and b.n_skipped_negligible > 0
    assert b.modes_used.size + b.n_skipped_negligible == 30
    ya, yb = a.signals["velocity"]["tip"], b.signals["velocity"]["tip"]
    np.testing.assert_allclose(yb, ya, atol=1e-9 * np.abs(ya).max())
    cut = copy.deepcopy(d)
    cut["modes"]["f_cut"] = 20.0
    c = run_scene(Scene.from_dict(cut, base_dir=tmp_path), cache=False)
    assert c.n_skipped_cutoff > 0 and c.truncation["f_max_kept_hz"] <= 20.0
    assert 0.0 <= c.truncation["load_participation_omitted"] <= 1.0
    assert b.truncation["effective_mass_kept"]["x"] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("edit,match", [
    (lambda d: d["load"].update(speedy=1.0), r"unknown key\(s\) \['speedy'\] in \[load\]"),
    (lambda d: d["material"].pop("rho"), r"missing required key 'rho' in \[material\]"),
    (lambda d: d["material"].update(E="soft"), r"\[material\] E must be a number, got str 'soft'"),
    (lambda d: d["time"].pop("fs"), r"missing required key 'fs' in \[time\]"),
    (lambda d: d["sensors"][0].update(quantity="jerk"), r"\[sensors\[0\]\] quantity must be"),
    (lambda d: d["sensors"][1].update(name="tip"), "names must be unique"),
    (lambda d: d["modes"].update(f_max=10.0), r"\[modes\] needs exactly one of"),
    (lambda d: d["load"].update(kind="magnet"), r"\[load\] kind must be"),
    (lambda d: d.update(extra={}), r"unknown key\(s\) \['extra'\] in \[scene\]"),
    (lambda d: d.update(body={"shape": "horse", "tail_wag": 2.0}),
     r"unknown key\(s\) \['tail_wag'\] in \[body\] for shape 'horse'"),
    (lambda d: d.update(body={"shape": "unicorn"}), r"\[body\] shape must be one of"),
    (lambda d: d["load"].update(direction=[1, 0]), r"\[load\] direction must be an array of 3"),
])
def test_scene_errors_name_key_and_table(tmp_path, edit, match):
    d = _scene_dict(tmp_path)
    edit(d)
    with pytest.raises(SceneError, match=match):
        Scene.from_dict(d, base_dir=tmp_path)


def test_cli_run_and_its_errors(tmp_path, capsys):
    rc = main(["run", "bar-tap", "--out", str(tmp_path / "o"), "--no-cache"])
    assert rc == 0 and (tmp_path / "o" / "results.h5").exists() and (tmp_path / "o" / "tip.csv").exists()
    assert "modes used" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text(EXAMPLE.replace("rho = 1000.0", "rho = 1000.0\ncolour = 'red'"))
    assert main(["run", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert "unknown key(s) ['colour'] in [material]" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "none.toml"), "--out", str(tmp_path / "c")]) == 2
    assert "neither a file nor a built-in scene" in capsys.readouterr().err


def test_builtin_scenes_validate():
    from modalsuper.workflows.scene import builtin_scenes

    scenes = builtin_scenes()
    assert set(scenes) == {"horse-wall", "horse-wall-free", "bar-tap"}
    for path in scenes.values():
        s = Scene.from_toml(path)
        assert s.sensors
    assert Scene.from_toml(scenes["horse-wall"]).body["insert"]["free"] == ("x",)
    assert Scene.from_toml(scenes["horse-wall-free"]).body["insert"] is None


@pytest.mark.gmsh
def test_horse_wall_scene_runs_and_bounces(tmp_path):
    """The paper's set-up end to end: after the pulse the rigid part moves at +speed."""
    pytest.importorskip("gmsh")
    from modalsuper.workflows.scene import builtin_scenes

    d = tomllib.loads(builtin_scenes()["horse-wall"].read_text())
    d["modes"]["n_modes"] = 20
    d["time"] = {"t_end": 5.0, "fs": 50.0}
    res = run_scene(Scene.from_dict(d), cache=True, cache_dir=tmp_path)
    sig = res.signals["velocity"]
    assert sig.names == ("left_foreleg", "left_hindleg", "nose", "left_ear", "tail", "belly")
    assert res.info["n_rigid"] == 1
    # before the impact every sensor moves at -0.1 m/s along x
    np.testing.assert_allclose(sig.values[:, 0, 0], -0.1, rtol=1e-12)
    assert res.truncation["effective_mass_kept"]["x"] == pytest.approx(1.0, rel=1e-12)
    # the wall is a contact: it does no work, and the horse leaves it along +x
    c = res.contact
    assert abs(c.energy_after / c.energy_before - 1) <= 1e-2
    assert 0 < c.rebound_velocity[0] <= 0.1
    path = write_results(res, tmp_path / "out")
    with h5py.File(path) as f:
        assert f["contact/episodes"].shape == (len(c.episodes), 3)
        assert f["contact"].attrs["energy_after"] == pytest.approx(c.energy_after)
        np.testing.assert_allclose(f["contact/force"][:], c.total_force)
    # the prescribed pulse stays available under its own name
    d["load"] = {"kind": "pulse", "speed": 0.1, "restitution": 1.0}
    res = run_scene(Scene.from_dict(d), cache=True, cache_dir=tmp_path)
    assert res.contact is None
    with pytest.raises(SceneError, match=r"unknown key\(s\) \['restitution'\] in \[load\]"):
        Scene.from_dict({**d, "load": {"kind": "wall", "speed": 0.1, "restitution": 1.0}})
