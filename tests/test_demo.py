"""``modalsuper demo --quick``: run once in-process, check the files and summary.json."""

import json
import math

import numpy as np
import pytest

pytestmark = pytest.mark.gmsh

SENSORS = ("left_foreleg", "left_hindleg", "nose", "left_ear", "tail", "belly")


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    pytest.importorskip("gmsh")
    from modalsuper.cli.main import main

    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--quick", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def summary(demo_out):
    return json.loads((demo_out / "summary.json").read_text())


def test_files_exist(demo_out):
    for name in ("report.md", "report.html", "summary.json", "results.h5", "body.vtu",
                 "body_free.vtu"):
        assert (demo_out / name).is_file() and (demo_out / name).stat().st_size > 0, name


def test_summary_top_level(summary):
    m = summary["mesh"]
    assert m["n_nodes"] > 0 and m["n_cells"] > 0 and m["order"] == 2
    assert m["n_dofs"] == 3 * m["n_nodes"]
    assert summary["material"] == {"E": 1e6, "nu": 0.3, "rho": 1000.0}
    assert summary["settings"]["quick"] is True
    assert set(summary["variants"]) == {"constrained", "free"}


@pytest.mark.parametrize("variant, n_rigid", [("constrained", 1), ("free", 6)])
def test_variant(summary, variant, n_rigid):
    s = summary["variants"][variant]
    assert s["n_rigid"] == n_rigid
    f = np.array(s["freq_hz"])
    assert f.size == summary["settings"]["n_modes"]
    assert np.all(f > 0) and np.all(np.diff(f) >= 0)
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
        assert se["recall"] is None or 0.0 <= se["recall"] <= 1.0
    found = [n for n, se in s["sensors"].items()
             if any(m is not None for m in se["matched_modes"]) and (se["recall"] or 0) > 0]
    assert len(found) >= 3, found
    for key in ("body", "modes", "response", "total"):
        assert s["timings_s"][key] >= 0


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
