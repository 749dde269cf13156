"""The teaching notebooks: each executes (coarse settings) and is committed without outputs.

The kernel is the "python3" kernelspec; jupyter_client replaces its ``python`` command by the
interpreter running the tests, so the notebooks run in this environment (the venv of ``.ci/run``).
"""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

NOTEBOOKS_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = [
    "01_theorems_1_2_three_mass_chain.ipynb",
    pytest.param("02_horse_hits_the_wall.ipynb", marks=pytest.mark.gmsh),
    "03_conservation_laws.ipynb",
    "04_sampling_leakage_aliasing.ipynb",
    "05_the_wall_as_a_contact.ipynb",
]


def test_the_notebooks_are_all_listed():
    names = {p if isinstance(p, str) else p.values[0] for p in NOTEBOOKS}
    assert names == {p.name for p in NOTEBOOKS_DIR.glob("*.ipynb")}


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
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError, with the failing cell, on a failed assert
    last = [c for c in nb.cells if c.cell_type == "code"][-1]
    assert "assert" in last.source
