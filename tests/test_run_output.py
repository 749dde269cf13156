"""Issue 16, "output that cannot lie": every file of a run is staged and renamed into place,
run.json (files, sizes, SHA-256, scene, version, times) comes last, stale files of an earlier
run go (only those its manifest lists, unchanged), and an interrupted run looks interrupted."""

import hashlib
import json
import os

import numpy as np
import pytest

import modalsuper
from modalsuper.cli import main
from modalsuper.errors import InputError
from modalsuper.geometry.io import save
from modalsuper.geometry.structured import box_mesh
from modalsuper.report.output import (MANIFEST, OutputWarning, RunOutput, check_run_output,
                                      read_manifest, verify_run)
from modalsuper.workflows.run import run_scene, write_results
from modalsuper.workflows.scene import Scene
from tests.scenes import bar_scene

SCENE = bar_scene(mesh="bar.vtu", t_end=0.5, fs=200.0, sensors=())


def _sensors(*names):
    return "".join(f'[[sensors]]\nname = "{n}"\npoint = [{0.25 * i}, 0.05, 0.05]\n'
                   for i, n in enumerate(names))


@pytest.fixture()
def folder(tmp_path):
    save(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2), tmp_path / "bar.vtu")
    return tmp_path


def _run(folder, *names, out="out"):
    path = folder / f"scene_{'_'.join(names)}.toml"
    path.write_text(SCENE + _sensors(*names))
    scene = Scene.from_toml(path)
    return write_results(run_scene(scene, cache=False), folder / out), path.read_text()


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _listing(out):
    return sorted(p.name for p in out.iterdir())


def test_a_run_writes_its_manifest_last_and_truthfully(folder):
    h5, text = _run(folder, "tip", "mid")
    out = h5.parent
    assert _listing(out) == ["mid.csv", "results.h5", MANIFEST, "tip.csv"]  # nothing hidden left
    man = json.loads((out / MANIFEST).read_text())
    assert set(man["files"]) == {"results.h5", "tip.csv", "mid.csv"}
    for name, entry in man["files"].items():  # oracle: hashlib and stat on the files themselves
        assert entry["size"] == (out / name).stat().st_size
        assert entry["sha256"] == _sha(out / name)
    assert man["scene"] == text and man["version"] == modalsuper.__version__
    assert man["format"] == "modalsuper-run/1" and man["started"] <= man["ended"]
    assert man["removed"] == [] and man["info"]["modes_used"] >= 1
    assert verify_run(out) == {"results.h5": "ok", "tip.csv": "ok", "mid.csv": "ok"}
    # the manifest is the last file written: no data file is younger
    assert all((out / n).stat().st_mtime_ns <= (out / MANIFEST).stat().st_mtime_ns
               for n in man["files"])
    # the CSV still reads back exactly (17 digits through the staging folder)
    csv = np.loadtxt(out / "tip.csv", delimiter=",", skiprows=1)
    assert csv.shape == (101, 4)


def test_verify_run_sees_a_changed_and_a_missing_file(folder):
    out = _run(folder, "tip", "mid")[0].parent
    with open(out / "tip.csv", "a") as f:
        f.write("1,2,3,4\n")
    (out / "mid.csv").unlink()
    assert verify_run(out) == {"results.h5": "ok", "tip.csv": "changed", "mid.csv": "missing"}


def test_a_rerun_removes_only_the_earlier_runs_own_files(folder):
    out = _run(folder, "tip", "mid")[0].parent
    (out / "notes.txt").write_text("mine")          # a user file
    (out / "other.csv").write_text("t,x,y,z\n")     # a user file that looks like an output
    _run(folder, "nose")
    assert _listing(out) == ["nose.csv", "notes.txt", "other.csv", "results.h5", MANIFEST]
    man = read_manifest(out)
    assert man["removed"] == ["mid.csv", "tip.csv"]
    assert (out / "notes.txt").read_text() == "mine"


def test_an_earlier_file_changed_by_the_user_is_kept_with_a_warning(folder):
    out = _run(folder, "tip", "mid")[0].parent
    (out / "mid.csv").write_text("edited by hand\n")
    with pytest.warns(OutputWarning, match=r"mid.csv was written by an earlier run but has "
                                           r"changed since; kept"):
        _run(folder, "nose")
    assert (out / "mid.csv").read_text() == "edited by hand\n"
    assert not (out / "tip.csv").exists()
    assert read_manifest(out)["removed"] == ["tip.csv"]


def test_an_interrupted_csv_write_leaves_nothing_that_looks_valid(folder, monkeypatch):
    out = _run(folder, "tip", "mid")[0].parent
    before = {n: _sha(out / n) for n in ("results.h5", "tip.csv", "mid.csv")}
    (out / "notes.txt").write_text("mine")

    real_savetxt = np.savetxt
    calls = []

    def dying_savetxt(fname, X, *a, **k):  # the second CSV stops after ten rows
        calls.append(fname)
        if len(calls) == 2:
            real_savetxt(fname, X[:10], *a, **k)
            raise KeyboardInterrupt("killed while writing a CSV")
        return real_savetxt(fname, X, *a, **k)

    monkeypatch.setattr(np, "savetxt", dying_savetxt)
    path = folder / "scene_b.toml"
    path.write_text(SCENE + _sensors("tip", "nose"))
    res = run_scene(Scene.from_toml(path), cache=False)
    with pytest.raises(KeyboardInterrupt):
        write_results(res, out)
    assert len(calls) == 2
    # no manifest, no new file under a final name, no staging folder left
    assert _listing(out) == [".run.pending.json", "mid.csv", "notes.txt", "results.h5", "tip.csv"]
    assert not (out / "nose.csv").exists() and not (out / MANIFEST).exists()
    assert {n: _sha(out / n) for n in before} == before  # the old files, whole, untouched
    assert not [p for p in out.iterdir() if p.name.startswith(".modalsuper-staging-")]
    # the next complete run still knows the first run's files and removes them
    monkeypatch.setattr(np, "savetxt", real_savetxt)
    _run(folder, "ear")
    assert _listing(out) == ["ear.csv", "notes.txt", "results.h5", MANIFEST]
    assert read_manifest(out)["removed"] == ["mid.csv", "tip.csv"]


def test_an_interrupted_commit_is_cleaned_up_by_the_next_run(folder, monkeypatch):
    """Killed between two renames: no manifest; the next run removes both runs' leftovers."""
    out = _run(folder, "tip")[0].parent
    real_replace = os.replace

    def dying_replace(src, dst):  # results.h5 and ear.csv are in place, then it dies
        if os.path.basename(dst) == "nose.csv" and ".modalsuper-staging" not in str(dst):
            raise KeyboardInterrupt("killed during the renames")
        return real_replace(src, dst)

    path = folder / "scene_c.toml"
    path.write_text(SCENE + _sensors("nose", "ear"))
    res = run_scene(Scene.from_toml(path), cache=False)
    monkeypatch.setattr(os, "replace", dying_replace)
    with pytest.raises(KeyboardInterrupt):
        write_results(res, out)
    monkeypatch.setattr(os, "replace", real_replace)
    assert not (out / MANIFEST).exists() and (out / "ear.csv").exists()
    assert not (out / "nose.csv").exists()
    _run(folder, "belly")
    assert _listing(out) == ["belly.csv", "results.h5", MANIFEST]


def test_a_foreign_run_json_is_refused_before_work(folder):
    out = folder / "out"
    out.mkdir()
    (out / MANIFEST).write_text('{"my": "own file"}')
    with pytest.raises(InputError, match=r"holds a run.json that is not a modalsuper run "
                                         r"manifest"):
        check_run_output(out)
    assert (out / MANIFEST).read_text() == '{"my": "own file"}'


def test_a_tampered_manifest_never_reaches_outside_the_folder(folder):
    outside = folder / "precious.txt"
    outside.write_text("keep")
    out = folder / "out"
    with RunOutput(out) as o:
        with o.file("a.txt") as tmp:
            tmp.write_text("a")
    man = json.loads((out / MANIFEST).read_text())
    man["files"]["../precious.txt"] = {"size": 4, "sha256": _sha(outside)}
    (out / MANIFEST).write_text(json.dumps(man))
    with RunOutput(out) as o:
        with o.file("b.txt") as tmp:
            tmp.write_text("b")
    assert outside.read_text() == "keep" and o.removed == ("a.txt",)


def test_run_output_refuses_reserved_and_repeated_names(tmp_path):
    with pytest.raises(InputError, match="'run.json' is reserved"):
        with RunOutput(tmp_path) as o:
            with o.file(MANIFEST):
                pass
    assert not (tmp_path / MANIFEST).exists()
    with pytest.raises(InputError, match="'x.txt' is written twice"):
        with RunOutput(tmp_path) as o:
            for _ in range(2):
                with o.file("x.txt") as tmp:
                    tmp.write_text("x")
    with pytest.raises(InputError, match="'y.txt' was not written"):
        with RunOutput(tmp_path) as o:
            with o.file("y.txt"):
                pass
    assert _listing(tmp_path) in ([], [".run.pending.json"])


def test_cli_run_writes_the_manifest(folder, capsys):
    (folder / "s.toml").write_text(SCENE + _sensors("tip"))
    assert main(["run", str(folder / "s.toml"), "--out", str(folder / "o"), "--no-cache"]) == 0
    assert "run.json" in capsys.readouterr().out
    assert set(verify_run(folder / "o").values()) == {"ok"}


def _tree_run(out, files):
    """A run that writes `files` (relative path -> text) through `RunOutput.tree`."""
    with RunOutput(out) as ro:
        with ro.tree() as stage:
            for name, text in files.items():
                (stage / name).parent.mkdir(parents=True, exist_ok=True)
                (stage / name).write_text(text)
    return ro


def test_a_tree_of_files_is_staged_listed_and_its_stale_files_removed(tmp_path):
    out = tmp_path / "out"
    first = _tree_run(out, {"summary.json": "{}", "figures/a.png": "A", "series/f_0.vtu": "0",
                            "series/f_1.vtu": "1"})
    assert sorted(first.files) == ["figures/a.png", "series/f_0.vtu", "series/f_1.vtu",
                                   "summary.json"]
    assert set(verify_run(out).values()) == {"ok"}
    (out / "figures" / "mine.txt").write_text("the user's")
    second = _tree_run(out, {"summary.json": "{ }", "figures/b.png": "B"})
    assert second.removed == ("figures/a.png", "series/f_0.vtu", "series/f_1.vtu")
    assert not (out / "series").exists()                   # emptied by the clean-up: gone
    assert (out / "figures" / "mine.txt").read_text() == "the user's"
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == \
        ["figures", "figures/b.png", "figures/mine.txt", MANIFEST, "summary.json"]


def test_an_interrupted_tree_run_leaves_the_earlier_files_and_no_manifest(tmp_path):
    out = tmp_path / "out"
    _tree_run(out, {"figures/a.png": "A"})
    with pytest.raises(KeyboardInterrupt):
        with RunOutput(out) as ro:
            with ro.tree() as stage:
                (stage / "figures").mkdir()
                (stage / "figures" / "a.png").write_text("half")
                raise KeyboardInterrupt
    assert (out / "figures" / "a.png").read_text() == "A" and not (out / MANIFEST).exists()
    third = _tree_run(out, {"b.txt": "b"})                # the next run still cleans up
    assert third.removed == ("figures/a.png",) and not (out / "figures").exists()


@pytest.mark.parametrize("name", ["../escape.txt", "a//b.txt", "a/./b.txt", "/abs.txt",
                                  "a/CON.txt"])
def test_a_staged_path_that_could_leave_the_folder_is_refused(tmp_path, name):
    with pytest.raises(InputError, match="cannot be a file or HDF5 name"):
        with RunOutput(tmp_path / "out") as ro:
            with ro.file(name) as tmp:
                tmp.write_text("x")


def test_a_linked_folder_is_neither_written_through_nor_cleaned(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    elsewhere.mkdir()
    _tree_run(out, {"figures/a.png": "A"})
    (out / "figures" / "a.png").unlink()
    (out / "figures").rmdir()
    (out / "figures").symlink_to(elsewhere)
    (elsewhere / "a.png").write_text("A")                  # same content as the listed file
    with pytest.raises(InputError, match="is a link or a file"):
        _tree_run(out, {"figures/b.png": "B"})
    ro = _tree_run(out, {"c.txt": "c"})
    assert ro.removed == () and (elsewhere / "a.png").read_text() == "A"
