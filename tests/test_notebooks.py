"""The teaching notebooks: each executes (coarse settings) and is committed without outputs.

The kernel is the "python3" kernelspec; jupyter_client replaces its ``python`` command by the
interpreter running the tests, so the notebooks run in this environment (the venv of ``.ci/run``).

Each notebook ends by collecting its headline numbers in a dict ``headline`` (and asserting
them, for a reader running it by hand). The test appends a cell that writes that dict to a file
and checks the named values against `HEADLINES` here, so a notebook whose asserts were weakened
or dropped still fails.
"""

import json
from pathlib import Path

import numpy as np
import pytest

nbformat = pytest.importorskip("nbformat")

NOTEBOOKS_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = [
    "01_theorems_1_2_three_mass_chain.ipynb",
    pytest.param("02_horse_hits_the_wall.ipynb", marks=pytest.mark.gmsh),
    "03_conservation_laws.ipynb",
    "04_sampling_leakage_aliasing.ipynb",
    "05_the_wall_as_a_contact.ipynb",
    "06_tumbling.ipynb",
]


#: Per notebook: (what is checked, the check on its ``headline`` dict), coarse settings.
HEADLINES = {
    "01_theorems_1_2_three_mass_chain.ipynb": [
        ("closed form against DOP853 within 1e-8", lambda h: h["max_rel"] < 1e-8),
        ("Theorem 1: the rigid coordinate is the ramp p0 J (t - t_c) after the pulse",
         lambda h: h["theorem1_rel_err"] < 1e-9),
        ("the centre of mass leaves at J / m = 1 N s / 4.5 kg",
         lambda h: abs(h["com_speed_theory"] - 1 / 4.5) < 1e-15
         and abs(h["com_speed"] / h["com_speed_theory"] - 1) < 1e-9),
    ],
    "02_horse_hits_the_wall.ipynb": [
        ("dim H0 = 1 (the block slides along x)", lambda h: h["n_rigid"] == 1),
        ("the coarse mesh's four lowest frequencies",
         lambda h: np.allclose(h["freq_hz_first4"], [0.70752, 0.71335, 0.71526, 0.71709],
                               rtol=2e-5)),
        ("the wall does no work: energy after / before within 1 %",
         lambda h: abs(h["energy_ratio"] - 1) < 1e-2),
        ("the rigid velocity after the wall: +0.0882 m/s along x (demo --quick: 0.088)",
         lambda h: abs(h["rebound_velocity"] - 0.0882) < 1e-3),
        ("the same from the contact's centre of mass and from the momentum balance",
         lambda h: abs(h["rebound_velocity_contact"] / h["rebound_velocity"] - 1) < 1e-9
         and abs(h["rebound_velocity_momentum"] / h["rebound_velocity"] - 1) < 1e-9),
        ("best sensor recall >= 0.9, worst >= 0.5",
         lambda h: h["best_recall"] >= 0.9 and h["worst_recall"] >= 0.5),
    ],
    "03_conservation_laws.ipynb": [
        ("free box: energy, momentum and angular momentum to 1e-10",
         lambda h: max(h["free_energy_drift"], h["free_momentum_error"],
                       h["free_angular_momentum_error"]) < 1e-10),
        ("constrained box: energy and free momentum to 1e-10, dim H0 = 1",
         lambda h: max(h["constrained_energy_drift"], h["constrained_momentum_error"]) < 1e-10
         and h["constrained_n_rigid"] == 1),
        ("the held motions take a reaction impulse", lambda h: h["reaction_over_applied"] > 1e-3),
    ],
    "04_sampling_leakage_aliasing.ipynb": [
        ("the folded mode's peak within one bin of alias_frequency",
         lambda h: h["alias_peak_error_hz"] <= h["bin_hz"]),
        ("modes 1 and 2: one peak in the short record, two in the long one",
         lambda h: (h["low_peaks_short"], h["low_peaks_long"]) == (1, 2)),
        ("Hann leaks at least 10 times less than the rectangular window",
         lambda h: h["leakage_boxcar_over_hann"] > 10),
    ],
    "05_the_wall_as_a_contact.ipynb": [
        ("the rod's contact time and impulse: Saint-Venant's 2 L / c0 and 2 m v",
         lambda h: abs(h["contact_time_ratio"] - 1) < 0.02 and abs(h["impulse_ratio"] - 1) < 0.01),
        ("the wall does no work: energy after / before within 0.5 %",
         lambda h: abs(h["energy_ratio"] - 1) < 5e-3),
        ("the residual flexibility makes the contact step stable",
         lambda h: h["stability_with_R"] < 0.3 < 1.0 < h["stability_without_R"]),
    ],
    "06_tumbling.ipynb": [
        ("tennis racket: the period grows by 4 ln(10) / sigma per decade of the perturbation, "
         "the spin axis flipped at T/2", lambda h: h["period_step_rel"] < 1e-4
         and h["flip_axis_y"] < -0.999),
        ("Euler-Poinsot against DOP853 (rtol 1e-10) over two periods: 1e-6 rad; energy and |L| "
         "to 1e-13", lambda h: max(h["orientation_err_rad"], h["omega_err"]) < 1e-6
         and max(h["energy_drift"], h["L_drift"]) < 1e-13),
        ("decoupled vs coupled bar: orientation gap within a factor 3 of err |Omega| t",
         lambda h: h["angular_velocity_error"] < 1e-3
         and 0.3 < h["orientation_over_estimate"] < 3.0),
        ("sidebands f_1 +- f_rot found within a bin and labelled; no peak unexplained, and "
         "without the rotation every sideband peak is (9 on the coarse bar)",
         lambda h: h["n_sidebands_tip"] >= 2 and h["sideband_err_bins"] <= 1.0
         and h["n_unexplained"] == 0
         and h["sidebands_unexplained_without_rotation"] == h["n_sidebands"] >= 4),
        ("tilted wall: >= 3 contacts, each flight's energy constant, momentum jumps by the "
         "wall's impulse, energy within 1e-3 of the approach",
         lambda h: h["n_contacts"] >= 3 and h["flight_energy_drift"] < 1e-10
         and h["momentum_jump_err"] < 1e-6 and h["energy_ratio_max_dev"] < 1e-3),
    ],
}

DUMP = ("import json as _json\n"
        "with open('headline.json', 'w') as _f:\n"
        "    _json.dump(headline, _f)\n")


def test_the_notebooks_are_all_listed():
    names = {p if isinstance(p, str) else p.values[0] for p in NOTEBOOKS}
    assert names == {p.name for p in NOTEBOOKS_DIR.glob("*.ipynb")} == set(HEADLINES)


@pytest.mark.parametrize("path", sorted(NOTEBOOKS_DIR.glob("*.ipynb")), ids=lambda p: p.name)
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for k, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, \
                f"{path.name}: cell {k} has outputs; clear them before committing"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_executes(name, tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    if name.startswith("02_"):
        pytest.importorskip("gmsh")
    monkeypatch.setenv("MODALSUPER_NOTEBOOK_COARSE", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOKS_DIR / name, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(DUMP))
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError, with the failing cell, on a failed assert
    headline = json.loads((tmp_path / "headline.json").read_text())
    failed = [what for what, check in HEADLINES[name] if not check(headline)]
    assert not failed, f"{name}: {failed}; headline = {headline}"
