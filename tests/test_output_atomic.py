"""Outputs outside `modalsuper run` that cannot lie either (issue 16): the mode-shape VTU is
renamed into place when complete, and an interrupted demo leaves no summary or report."""

from types import SimpleNamespace

import numpy as np
import pytest

import modalsuper.workflows.demo_output as demo_output
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.modal.basis import ModalBasis
from modalsuper.report.vtu import write_modes_vtu


@pytest.fixture(scope="module")
def bar():
    body = box_mesh(1.0, 0.1, 0.1, n=(2, 1, 1), order=2)
    model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    return body, ModalBasis.compute(model, n_modes=3)


def test_modes_vtu_killed_mid_write_leaves_the_old_file(bar, tmp_path, monkeypatch):
    import meshio
    body, basis = bar
    path = write_modes_vtu(body, basis, tmp_path / "modes.vtu")
    before = path.read_bytes()
    real = meshio.write

    def dies(target, mesh, **kw):
        real(target, mesh, **kw)
        with open(target, "r+b") as f:   # half a file, then the process "dies"
            f.truncate(100)
        raise KeyboardInterrupt

    monkeypatch.setattr(meshio, "write", dies)
    with pytest.raises(KeyboardInterrupt):
        write_modes_vtu(body, basis, path)
    assert path.read_bytes() == before                       # the complete old file
    assert [p.name for p in tmp_path.iterdir()] == ["modes.vtu"]  # no temporary left
    monkeypatch.setattr(meshio, "write", real)
    m = meshio.read(path)
    assert np.allclose(m.point_data[next(iter(m.point_data))], basis.phi[:, 0].reshape(-1, 3))


def test_an_interrupted_demo_leaves_no_summary_or_report(tmp_path, monkeypatch):
    for name in demo_output.COMPLETE_MARKERS:
        (tmp_path / name).write_text("an earlier, complete demo")
    (tmp_path / "notes.txt").write_text("the user's")

    def dies(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(demo_output, "write_modes_vtu", dies)
    run = SimpleNamespace(body=None, basis=None, summary={"timings_s": {"total": 0.0}})
    with pytest.raises(KeyboardInterrupt):
        demo_output.write_demo({"constrained": run, "free": run}, tmp_path)
    # (the hidden .run.pending.json remembers the earlier files for the next run's clean-up)
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == \
        ["notes.txt"]


def _slow_variant(variant, config, **kwargs):
    import time

    if variant == "free":                     # the main process's variant fails at once
        raise KeyboardInterrupt
    time.sleep(60)
    raise RuntimeError("never reached: the worker is stopped first")


def test_a_failing_variant_stops_the_worker_of_the_other(tmp_path, monkeypatch):
    """run_and_write_demo computes the constrained horse in a forked worker while it
    computes the free one; when that fails, the worker is stopped (not left writing into a
    folder that is removed), and nothing of the run is left."""
    from modalsuper.workflows._forked import ForkedCall

    calls = []

    class Recorded(ForkedCall):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.proc = self._proc                   # cancel() lets go of it
            calls.append(self)

    monkeypatch.setattr(demo_output, "ForkedCall", Recorded)
    monkeypatch.setattr(demo_output, "run_variant", _slow_variant)
    with pytest.raises(KeyboardInterrupt):
        demo_output.run_and_write_demo(out_dir=tmp_path / "out")
    assert len(calls) == 1 and calls[0].forked
    proc = calls[0].proc
    assert not proc.is_alive() and proc.exitcode < 0                # terminated
    assert [p.name for p in (tmp_path / "out").iterdir() if not p.name.startswith(".")] == []
    assert not any(p.name.startswith(".modalsuper-staging") for p in (tmp_path / "out").iterdir())


def _slow_figure():
    import time

    time.sleep(60)
    raise RuntimeError("never reached: the worker is stopped first")


def _failing_constrained(variant, config, **kwargs):
    if variant == "constrained":                 # in the worker process
        raise ValueError("the constrained horse failed")
    return SimpleNamespace(summary={"timings_s": {"total": 0.0, "export": 0.0}})


def test_a_failing_worker_variant_stops_the_figure_worker_of_the_other(tmp_path, monkeypatch):
    """When the worker's variant raises, its exception comes out of run_and_write_demo and
    the figure worker drawing the main process's variant is stopped (not left drawing into a
    folder that is removed)."""
    from modalsuper.report.figure_pool import start_figures

    procs = []

    def fake_start(runs, fig_dir, workers=None):
        job = start_figures([("slow.png", _slow_figure, (), {}), ("b.png", _slow_figure, (), {})],
                            fig_dir, workers=1)
        procs.extend(p for p, _ in job._procs)
        return job, None

    monkeypatch.setattr(demo_output, "_start_figures", fake_start)
    monkeypatch.setattr(demo_output, "run_variant", _failing_constrained)
    monkeypatch.setattr(demo_output, "_write_variant", lambda *a, **k: {})
    with pytest.raises(ValueError, match="the constrained horse failed") as info:
        demo_output.run_and_write_demo(out_dir=tmp_path / "out")
    assert any("raised in the worker process" in n for n in info.value.__notes__)
    assert len(procs) == 1 and not procs[0].is_alive() and procs[0].exitcode < 0  # terminated
    assert [p.name for p in (tmp_path / "out").iterdir() if not p.name.startswith(".")] == []
    assert not any(p.name.startswith(".modalsuper-staging") for p in (tmp_path / "out").iterdir())


@pytest.mark.parametrize("workers", [0, 1])
def test_without_matplotlib_the_figures_are_one_note_in_the_worker_too(tmp_path, monkeypatch,
                                                                       workers):
    """_start_figures says once that matplotlib is missing, also with workers=0 (the variant
    worker draws its figures itself), instead of a failure per figure."""
    import sys

    monkeypatch.setitem(sys.modules, "matplotlib", None)        # import matplotlib fails
    job, note = demo_output._start_figures({}, tmp_path / "figures", workers=workers)
    assert job is None and "modalsuper.report.plot is not available" in note
    assert "ImportError" in note or "ModuleNotFoundError" in note
