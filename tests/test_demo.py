"""``modalsuper demo --quick``: run once in-process, check the files and summary.json.

The frequencies, matched modes and impact numbers of the coarse run are compared with the
stored reference `REFERENCE` (``tests/demo_quick_reference.json``). When the model changes on
purpose (mesh, material, solver, identification), regenerate it deliberately, with the reason::

    python tests/test_demo.py --regenerate "why the numbers change"

which runs ``modalsuper demo --quick`` once and rewrites the file (the reason, the date and the
versions are stored with it); review the diff before committing it.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gmsh

SENSORS = ("left_foreleg", "left_hindleg", "nose", "left_ear", "tail", "belly")
REFERENCE = Path(__file__).resolve().parent / "demo_quick_reference.json"
#: Relative tolerance of the stored frequencies: the eigen-solver converges to ~1e-12; a change
#: of the model (rho by 0.1 %, one node moved) is well above it.
FREQ_RTOL = 1e-6


def reference_from_summary(summary) -> dict:
    """The values of a --quick summary that the reference file keeps."""
    out = {}
    for name, s in summary["variants"].items():
        imp = s["impact"]
        out[name] = dict(
            n_rigid=s["n_rigid"], rigid_labels=s["rigid_labels"], n_dofs=s["n_dofs"],
            freq_hz=[float(f"{f:.10g}") for f in s["freq_hz"]],
            matched_modes={k: se["matched_modes"] for k, se in s["sensors"].items()},
            precision={k: se["precision"] for k, se in s["sensors"].items()},
            recall={k: se["recall"] for k, se in s["sensors"].items()},
            energy_before_J=imp["energy_before_J"], energy_after_J=imp["energy_after_J"],
            rebound_velocity=imp["rebound_velocity"],
            angular_velocity=imp["episodes"][-1]["angular_velocity"],
            n_episodes=len(imp["episodes"]))
    return out


_QUICK_RUN = {}


def quick_demo(tmp_path_factory):
    """``modalsuper demo --quick`` once per test session: (output folder, runs).

    The CLI runs in-process; its `run_and_write_demo` runs (the `VariantRun` of each
    variant, with the objects behind the files) is kept for the tests that need
    it (tests/test_demo_tumbling.py imports this function).
    """
    if not _QUICK_RUN:
        from modalsuper.cli.main import main
        from modalsuper.workflows import demo_output

        real = demo_output.run_and_write_demo
        kept = {}

        def spy(*args, **kwargs):
            kept["runs"], summary = real(*args, **kwargs)
            return kept["runs"], summary

        out = tmp_path_factory.mktemp("demo")
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(demo_output, "run_and_write_demo", spy)
            assert main(["demo", "--quick", "--out", str(out), "--quiet"]) == 0
        _QUICK_RUN.update(out=out, runs=kept["runs"])
    return _QUICK_RUN["out"], _QUICK_RUN["runs"]


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    pytest.importorskip("gmsh")
    return quick_demo(tmp_path_factory)[0]


@pytest.fixture(scope="module")
def summary(demo_out):
    return json.loads((demo_out / "summary.json").read_text())


def test_files_exist(demo_out):
    for name in ("report.md", "report.html", "summary.json", "results.h5", "body.vtu",
                 "body_free.vtu"):
        assert (demo_out / name).is_file() and (demo_out / name).stat().st_size > 0, name


def test_the_demo_writes_a_manifest_of_every_file_last(demo_out):
    from modalsuper.report.output import MANIFEST, read_manifest, verify_run

    man = read_manifest(demo_out)
    assert man is not None and man["info"]["command"] == "modalsuper demo"
    assert '"quick": true' in man["scene"]
    on_disk = sorted(p.relative_to(demo_out).as_posix() for p in demo_out.rglob("*")
                     if p.is_file() and p.name != MANIFEST)
    assert on_disk == sorted(man["files"])               # nothing unlisted, nothing hidden left
    assert "figures/constrained_nose_signal.png" in man["files"]
    assert any(n.startswith("free_motion/") for n in man["files"])
    assert set(verify_run(demo_out).values()) == {"ok"}
    newest = max((demo_out / n).stat().st_mtime_ns for n in man["files"])
    assert newest <= (demo_out / MANIFEST).stat().st_mtime_ns


def test_summary_top_level(summary):
    m = summary["mesh"]
    assert m["n_nodes"] > 0 and m["n_cells"] > 0 and m["order"] == 2
    assert m["n_dofs"] == 3 * m["n_nodes"]
    assert summary["material"] == {"E": 1e6, "nu": 0.3, "rho": 1000.0}
    assert summary["settings"]["quick"] is True
    assert set(summary["variants"]) == {"constrained", "free"}


@pytest.fixture(scope="module")
def reference():
    return json.loads(REFERENCE.read_text())


REGENERATE = ("if the model changed on purpose, regenerate with python tests/test_demo.py "
              "--regenerate 'reason' and review the diff")


@pytest.mark.parametrize("variant", ["constrained", "free"])
def test_against_the_stored_reference(summary, reference, variant):
    want = reference["variants"][variant]
    got = reference_from_summary(summary)[variant]
    assert (got["n_rigid"], got["rigid_labels"], got["n_dofs"]) == (
        want["n_rigid"], want["rigid_labels"], want["n_dofs"]), REGENERATE
    np.testing.assert_allclose(got["freq_hz"], want["freq_hz"], rtol=FREQ_RTOL, atol=0,
                               err_msg=REGENERATE)
    assert got["matched_modes"] == want["matched_modes"], REGENERATE
    for k in SENSORS:
        for what in ("precision", "recall"):
            assert got[what][k] == pytest.approx(want[what][k], rel=1e-12), (k, what)
    assert got["n_episodes"] == want["n_episodes"]
    for key in ("energy_before_J", "energy_after_J"):
        assert got[key] == pytest.approx(want[key], rel=1e-5), key
    np.testing.assert_allclose(got["rebound_velocity"], want["rebound_velocity"], rtol=1e-4,
                               atol=1e-8)
    np.testing.assert_allclose(got["angular_velocity"], want["angular_velocity"], rtol=1e-4,
                               atol=1e-8)


def test_reference_headline_numbers(reference):
    """The numbers the README and the brief quote, read from the reference itself."""
    c, f = reference["variants"]["constrained"], reference["variants"]["free"]
    assert (c["n_rigid"], f["n_rigid"]) == (1, 6)
    assert round(c["energy_before_J"], 5) == 1.97120 and round(c["energy_after_J"], 5) == 1.97121
    assert 0.087 < c["rebound_velocity"][0] < 0.089
    assert 0.155 < f["angular_velocity"][1] < 0.165
    assert len(c["freq_hz"]) == len(f["freq_hz"]) == 30
    for v in (c, f):
        assert set(v["matched_modes"]) == set(SENSORS)
        assert all(m is None or 1 <= m <= 30 for ms in v["matched_modes"].values() for m in ms)


@pytest.mark.parametrize("variant, n_rigid", [("constrained", 1), ("free", 6)])
def test_variant(summary, variant, n_rigid):
    s = summary["variants"][variant]
    assert s["n_rigid"] == n_rigid
    f = np.array(s["freq_hz"])
    assert f.size == summary["settings"]["n_modes"]
    imp = s["impact"]
    assert imp["speed"] == 0.1 and imp["duration"] > 0 and imp["model"] == "contact"
    # a rigid wall does no work: the horse leaves with the approach energy (1 %, issue 12)
    E0 = 0.5 * imp["mass"] * imp["speed"] ** 2
    assert imp["energy_before_J"] == pytest.approx(E0, rel=1e-6)
    assert abs(imp["energy_after_J"] / E0 - 1) <= 1e-2 and abs(imp["work_J"]) <= 1e-2 * E0
    assert imp["rigid_energy_J"] + imp["elastic_energy_J"] == pytest.approx(
        imp["energy_after_J"], rel=1e-6)
    assert imp["max_penetration_m"] <= 1e-3 * imp["speed"] * imp["duration"]
    # the impulse is between the plastic (m v) and the elastic (2 m v) bounds; the
    # constrained horse can only translate, so its rebound is along +x below the speed
    assert imp["mass"] * imp["speed"] * 0.5 < imp["impulse"] <= 2 * imp["mass"] * imp["speed"]
    if variant == "constrained":
        assert 0 < imp["rebound_velocity"][0] < imp["speed"]
        assert math.isclose(imp["rebound_velocity"][0] * imp["mass"],
                            imp["impulse"] - imp["mass"] * imp["speed"], rel_tol=1e-6)
    c = s["conservation"]
    assert c["energy_rel_drift"] < 1e-10 and c["momentum_rel_error"] < 1e-10
    r = s["record"]
    assert r["fs"] >= 2.5 * f.max() and r["aliased"] == []
    assert set(s["sensors"]) == set(SENSORS)
    for name, se in s["sensors"].items():
        assert len(se["position"]) == 3 and all(math.isfinite(x) for x in se["position"])
        assert isinstance(se["peaks_hz"], list) and isinstance(se["matched_modes"], list)
        assert len(se["peaks_hz"]) == len(se["matched_modes"])
        # every matched peak is within the resolution of its mode's frequency
        for p, m in zip(se["peaks_hz"], se["matched_modes"]):
            if m is not None:
                assert abs(p - f[m - 1]) <= r["resolution_hz"], (name, m, p)
    found = [n for n, se in s["sensors"].items()
             if any(m is not None for m in se["matched_modes"]) and (se["recall"] or 0) > 0]
    assert len(found) >= 3, found
    for key in ("body", "modes", "response", "total"):
        assert s["timings_s"][key] >= 0


def test_total_time_counts_each_stage_once(summary):
    t = summary["timings_s"]
    stages = sum(val for v in summary["variants"].values()
                 for k, val in v["timings_s"].items() if k != "total")
    # the variants' stages (their VTU export included) and the writing outside that export
    assert t["total"] == pytest.approx(stages + t["write"] - t["write_vtu"], rel=1e-9, abs=1e-9)


def test_figure_span_covers_the_longest_figure_process(summary):
    """``write_figures_span`` is the wall time during which a figure job was drawing (the
    union of the two variants' jobs): within the run, and at least the longer of the two jobs
    (``write_figures`` sums them), so at least half their sum."""
    t = summary["timings_s"]
    if not summary["figures"]:
        pytest.skip("no figures in this run")
    assert 0 < t["write_figures_span"] <= t["run"]
    assert t["write_figures_span"] >= 0.5 * t["write_figures"] - 1e-3


def test_results_h5(demo_out, summary):
    h5py = pytest.importorskip("h5py")
    with h5py.File(demo_out / "results.h5", "r") as f:
        for v in ("constrained", "free"):
            n_t = summary["variants"][v]["record"]["n_t"]
            assert f[f"{v}/time"].shape == (n_t,)
            for name in SENSORS:
                assert f[f"{v}/velocity/{name}"].shape == (3, n_t)
                assert f[f"{v}/velocity_elastic/{name}"].shape == (3, n_t)
                assert f[f"{v}/spectrum/{name}"].shape == f[f"{v}/spectrum/freq"].shape
        # after the contact the constrained horse drifts along +x at the rebound velocity
        # the contact found (the rigid part: full minus elastic signal)
        imp = summary["variants"]["constrained"]["impact"]
        t_sep = imp["episodes"][-1]["t_end"]
        i0 = int(np.searchsorted(f["constrained/time"][:], t_sep + 1e-9))
        d = f["constrained/velocity/belly"][0, i0:] - f["constrained/velocity_elastic/belly"][0, i0:]
        assert np.allclose(d, imp["rebound_velocity"][0], rtol=1e-9)
        assert 0.5 * 0.1 < imp["rebound_velocity"][0] < 0.1


def test_report(demo_out):
    md = (demo_out / "report.md").read_text()
    assert "constrained" in md.lower() and "free" in md.lower()
    assert "Sampling rule" in md and "2.5" in md
    html = (demo_out / "report.html").read_text()
    assert "<table>" in html and "Sampling rule" in html


def _dump(obj, depth=0) -> str:
    """JSON with one key per line and every list on one line (a readable diff)."""
    if not isinstance(obj, dict) or not obj:
        return json.dumps(obj)
    pad = " " * (depth + 1)
    items = [f"{pad}{json.dumps(k)}: {_dump(v, depth + 1)}" for k, v in obj.items()]
    return "{\n" + ",\n".join(items) + "\n" + " " * depth + "}"


def _regenerate(reason: str) -> None:
    """Run ``modalsuper demo --quick`` and rewrite `REFERENCE` (see the module docstring)."""
    import datetime
    import tempfile

    import numpy
    import scipy

    from modalsuper.cli.main import main

    try:
        import gmsh
        gmsh_version = gmsh.__version__
    except ImportError:
        raise SystemExit("the demo needs gmsh (the 'shapes' extra)") from None
    with tempfile.TemporaryDirectory() as out:
        if main(["demo", "--quick", "--out", out, "--quiet"]) != 0:
            raise SystemExit("modalsuper demo --quick failed")
        summary = json.loads((Path(out) / "summary.json").read_text())
    data = {
        "about": "modalsuper demo --quick: the values tests/test_demo.py compares with",
        "regenerate": "python tests/test_demo.py --regenerate 'reason'",
        "reason": reason,
        "generated": datetime.date.today().isoformat(),
        "versions": {"gmsh": gmsh_version, "numpy": numpy.__version__,
                     "scipy": scipy.__version__},
        "settings": summary["settings"],
        "variants": reference_from_summary(summary),
    }
    REFERENCE.write_text(_dump(data) + "\n")
    print(f"wrote {REFERENCE}")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=_regenerate.__doc__)
    ap.add_argument("--regenerate", metavar="REASON", required=True,
                    help="why the reference changes (stored in the file)")
    _regenerate(ap.parse_args().regenerate)


def test_figure_span_is_the_union_of_the_jobs_spans():
    """`_collect_figures`' span: disjoint jobs add, overlapping ones count once."""
    from modalsuper.workflows.demo_output import _collect_figures

    class Job:
        notes, workers = [], 1

        def __init__(self, span):
            self.span, self.seconds = span, span[1] - span[0]

        def wait(self):
            return [], []

    def span(*spans):
        return _collect_figures([(Job(s), None) for s in spans] + [(None, "off")])[4]

    assert span((0.0, 2.0), (5.0, 7.0)) == pytest.approx(4.0)
    assert span((1.0, 3.0), (0.0, 2.0)) == pytest.approx(3.0)
    assert span((0.0, 4.0), (1.0, 3.0)) == pytest.approx(4.0)
