"""The CLI contract for user errors: one line `modalsuper <command>: <what>` on stderr,
exit code 2, no traceback; ``--debug`` shows the traceback; a bug still exits 1."""

import pytest

from modalsuper.cli import main
from modalsuper.errors import InputError, ModalsuperError
from modalsuper.geometry.io import save
from modalsuper.geometry.structured import box_mesh
from tests.scenes import bar_scene

SCENE = bar_scene(E="{E}", nu="{nu}", fs="{fs}")


@pytest.fixture()
def scene_dir(tmp_path):
    save(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2), tmp_path / "bar.msh")
    return tmp_path


def _one_line(capsys, command):
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"modalsuper {command}: "), cap.err
    assert "Traceback" not in cap.err
    return lines[0]


@pytest.mark.parametrize("E, nu, fs, match", [
    ("-1.0", "0.3", "100.0", "E=-1.0 Pa is invalid"),
    ("1e6", "0.5", "100.0", "nu=0.5"),
    ("nan", "0.3", "100.0", "E=nan"),
])
def test_bad_scene_values_are_one_line_errors(scene_dir, capsys, E, nu, fs, match):
    path = scene_dir / "s.toml"
    path.write_text(SCENE.format(E=E, nu=nu, fs=fs))
    assert main(["run", str(path), "--out", str(scene_dir / "out")]) == 2
    assert match in _one_line(capsys, "run")


def _write(path, data):
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        path.write_text(data)
    return path


@pytest.mark.parametrize("make, match", [
    (lambda d: d, "Is a directory"),                                         # a folder
    (lambda d: _write(d / "b.toml", bytes(range(256))), "not a text file"),  # binary
    (lambda d: d / "missing.toml", "missing.toml"),                          # missing
    (lambda d: _write(d / "k.toml", SCENE.format(E=1e6, nu=0.3, fs=100.0).replace(
        'mesh = "bar.msh"', 'shape = "cube"')), "shape must be one of"),    # bad value
])
def test_bad_scene_files_are_one_line_errors(scene_dir, capsys, make, match):
    target = make(scene_dir)
    assert main(["run", str(target), "--out", str(scene_dir / "out")]) == 2
    assert match in _one_line(capsys, "run")


def test_modes_bad_material_and_bad_mesh(scene_dir, capsys):
    assert main(["modes", str(scene_dir / "bar.msh"), "--E", "-5", "--no-cache"]) == 2
    assert "E=-5.0 Pa is invalid" in _one_line(capsys, "modes")
    (scene_dir / "text.msh").write_text("this is not a mesh\n")
    assert main(["modes", str(scene_dir / "text.msh"), "--no-cache"]) == 2
    _one_line(capsys, "modes")


def test_debug_shows_the_traceback(scene_dir):
    with pytest.raises(ModalsuperError):
        main(["--debug", "modes", str(scene_dir / "bar.msh"), "--E", "-5", "--no-cache"])


def test_a_bug_is_not_a_user_error(monkeypatch, scene_dir):
    import modalsuper.cli.modes as cm

    def broken(args):
        raise ZeroDivisionError("a bug")
    monkeypatch.setattr(cm, "_body", broken)
    with pytest.raises(ZeroDivisionError):
        main(["modes", str(scene_dir / "bar.msh"), "--no-cache"])


def test_the_error_family_keeps_the_builtins():
    assert issubclass(InputError, ValueError) and issubclass(InputError, ModalsuperError)
    from modalsuper.errors import InputKeyError
    assert str(InputKeyError("no sensor 'x'")) == "no sensor 'x'"


def test_unwritable_out_is_refused_before_any_work(scene_dir, capsys, monkeypatch):
    def no_run(*a, **k):
        raise AssertionError("the scene ran although --out is not writable")
    monkeypatch.setattr("modalsuper.workflows.run.run_scene", no_run)
    (scene_dir / "s.toml").write_text(SCENE.format(E=1e6, nu=0.3, fs=100.0))
    blocker = scene_dir / "a_file"
    blocker.write_text("x")
    assert main(["run", str(scene_dir / "s.toml"), "--out", str(blocker / "out")]) == 2
    line = _one_line(capsys, "run")
    assert "--out" in line and "is not a writable folder" in line, line


def test_an_insert_box_on_a_bar_scene_makes_the_region(tmp_path):
    """[body.insert] with shape = "bar" (no insert= parameter) selects the cells in the box."""
    pytest.importorskip("gmsh")
    from modalsuper.workflows.run import run_scene
    from modalsuper.workflows.scene import Scene

    d = {"body": {"shape": "bar", "insert": {"box": [[0.4, -1.0, -1.0], [0.6, 1.0, 1.0]],
                                             "free": ["x"]}},
         "material": {"E": 1e6, "nu": 0.3, "rho": 1000.0}, "modes": {"n_modes": 4},
         "load": {"kind": "force", "point": [1.0, 0.05, 0.05], "direction": [-1.0, 0.0, 0.0],
                  "impulse": 1.0, "duration": 0.001},
         "time": {"t_end": 0.1, "fs": 100.0},
         "sensors": [{"name": "tip", "point": [1.0, 0.05, 0.05]}]}
    res = run_scene(Scene.from_dict(d), cache=True, cache_dir=tmp_path)
    assert res.info["n_rigid"] == 1
