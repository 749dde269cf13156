"""``modalsuper animate``: the motion of a scene, and its one-line errors (exit 2)."""

import xml.etree.ElementTree as ET

import h5py
import pytest

from modalsuper.cli import main
from modalsuper.geometry.io import save
from modalsuper.geometry.structured import box_mesh
from tests.scenes import bar_scene

pytest.importorskip("matplotlib")

SCENE = bar_scene(duration=0.01)


@pytest.fixture()
def scene(tmp_path):
    save(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2), tmp_path / "bar.msh")
    path = tmp_path / "tap.toml"
    path.write_text(SCENE)
    return path


def _one_line(capsys):
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("modalsuper animate: "), cap.err
    assert "Traceback" not in cap.err
    return lines[0]


def test_animate_a_scene(scene, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["animate", str(scene), "--frames", "8", "--fps", "4", "--scale", "500",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "elastic deformation x 500" in printed
    assert (out / "tap_motion.png").stat().st_size > 0
    video = [p for p in (out / "tap_motion.mp4", out / "tap_motion.gif") if p.is_file()]
    assert len(video) == 1 and video[0].stat().st_size > 0
    sets = ET.parse(out / "tap_motion.pvd").getroot().find("Collection").findall("DataSet")
    assert len(sets) == 8
    assert all((out / d.get("file")).is_file() for d in sets)
    times = [float(d.get("timestep")) for d in sets]
    assert times[0] == 0.0 and times == sorted(times)


def test_a_results_file_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "results.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("time", data=[0.0, 1.0])
    assert main(["animate", str(path), "--out", str(tmp_path / "o")]) == 2
    line = _one_line(capsys)
    assert "is a results file" in line and "animate the scene file" in line


@pytest.mark.parametrize("extra, match", [
    (["--frames", "3"], "--frames must be an integer >= 4, got 3"),
    (["--fps", "0"], "--fps must be a positive number of frames per second, got 0.0"),
    (["--fps", "nan"], "--fps must be a positive number"),
    (["--scale", "-2"], "--scale must be a finite number >= 0"),
])
def test_bad_arguments_are_one_line_errors(scene, tmp_path, capsys, extra, match):
    assert main(["animate", str(scene), "--out", str(tmp_path / "o")] + extra) == 2
    assert match in _one_line(capsys)


def test_missing_scene_and_unwritable_out(scene, tmp_path, capsys):
    assert main(["animate", str(tmp_path / "nothere.toml")]) == 2
    assert "neither a file nor a built-in scene" in _one_line(capsys)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["animate", str(scene), "--out", str(blocker / "sub")]) == 2
    assert "is not a writable folder" in _one_line(capsys)
