"""The command line, in-process (meshio's habit): ``main(argv) -> int``."""

import json
import subprocess
import sys

import meshio
import numpy as np
import pytest

from modalsuper.cli import main
from modalsuper.geometry.io import save
from modalsuper.geometry.structured import box_mesh


@pytest.fixture()
def mesh_file(tmp_path):
    return save(box_mesh(1.0, 0.3, 0.2, n=(4, 2, 2), order=2), tmp_path / "bar.vtu")


def test_modes_on_a_mesh_file_prints_table_and_writes_json_and_vtu(tmp_path, mesh_file, capsys):
    out_json, out_vtu = tmp_path / "m.json", tmp_path / "m.vtu"
    rc = main(["modes", str(mesh_file), "--n-modes", "8", "--json", str(out_json),
               "--vtu", str(out_vtu), "--no-cache"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "rigid modes (H0): 6" in text and "freq_hz" in text
    summary = json.loads(out_json.read_text())
    assert summary["n_rigid"] == 6 and len(summary["freq_hz"]) == 8
    assert summary["freq_hz"] == sorted(summary["freq_hz"]) and summary["freq_hz"][0] > 0
    assert summary["n_dofs"] == 3 * meshio.read(mesh_file).points.shape[0]
    assert set(summary["effective_mass"]) == {"x", "y", "z", "rx", "ry", "rz"}
    assert isinstance(summary["solver"], str) and summary["timings_s"]["modes"] > 0
    vtu = meshio.read(out_vtu)
    names = sorted(k for k in vtu.point_data if k.startswith("mode_"))
    assert len(names) == 8 and names[0].startswith("mode_001_") and names[0].endswith("Hz")
    f1 = float(names[0][len("mode_001_"):-2])
    assert f1 == pytest.approx(summary["freq_hz"][0], rel=1e-5)
    assert vtu.point_data[names[7]].shape == (vtu.points.shape[0], 3)


def test_modes_with_insert_box_on_a_mesh_file(tmp_path, mesh_file):
    out = tmp_path / "c.json"
    rc = main(["modes", str(mesh_file), "--n-modes", "5", "--insert-box", "0.3", "-1", "-1", "0.7", "1", "1",
               "--insert-free", "x", "--json", str(out), "--no-cache", "--quiet"])
    assert rc == 0
    s = json.loads(out.read_text())
    assert s["n_rigid"] == 1 and s["rigid_labels"] == ["x"]
    np.testing.assert_allclose(s["effective_mass"]["x"], 0.0, atol=1e-12)


def test_modes_errors(tmp_path, mesh_file, capsys):
    assert main(["modes", str(tmp_path / "nothing.msh"), "--no-cache"]) == 2
    assert "neither a mesh file nor one of" in capsys.readouterr().err
    assert main(["modes", str(mesh_file), "--insert-box", "5", "5", "5", "6", "6", "6",
                 "--no-cache"]) == 2
    assert "contains no cell centroid" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: --n-modes and --f-max exclude each other
        main(["modes", str(mesh_file), "--n-modes", "3", "--f-max", "9"])


def test_python_dash_m_and_version():
    r = subprocess.run([sys.executable, "-m", "modalsuper", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("modalsuper ")


def test_entry_exits_with_the_code_after_the_exit_handlers(tmp_path):
    """The console script's quick exit (`modalsuper.cli.entry`) keeps main's exit code, runs
    the atexit handlers and flushes what was printed, also for a user error (code 2)."""
    code = ("import atexit, sys\n"
            "atexit.register(lambda: print('handler ran'))\n"
            "print('buffered', end='')\n"
            "sys.argv = ['modalsuper'] + sys.argv[1:]\n"
            "from modalsuper.cli import entry\n"
            "entry()\n"
            "print('not reached')\n")
    ok = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.startswith("buffered") and "usage: modalsuper" in ok.stdout
    assert ok.stdout.rstrip().endswith("handler ran") and "not reached" not in ok.stdout
    bad = subprocess.run([sys.executable, "-c", code, "modes", str(tmp_path / "none.msh")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "modalsuper modes:" in bad.stderr
    assert bad.stdout.endswith("handler ran\n")


def test_progress_only_on_a_terminal_or_when_asked(mesh_file, capsys):
    args = ["modes", str(mesh_file), "--n-modes", "3", "--no-cache"]
    assert main(args) == 0  # pytest's stderr is not a terminal: no progress lines
    err = capsys.readouterr().err  # read once: a second read returns only what came since
    assert err == "", err
    assert main(args + ["--progress"]) == 0
    err = capsys.readouterr().err
    assert "body:" in err and "s]" in err
    assert main(args + ["--progress", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
