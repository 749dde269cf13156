"""The README's Python example runs as written (examples are tests)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def _python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_the_two_setup_commands():
    text = README.read_text()
    bash = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    assert any('pip install -e ".[all]"' in b and "modalsuper demo" in b for b in bash)
    assert any(b.strip() == "python -m pytest" for b in bash)


def test_ci_installs_as_the_readme_says():
    """.ci/run runs command 1's install steps (everything before ``modalsuper demo``)."""
    bash = re.findall(r"```bash\n(.*?)```", README.read_text(), flags=re.S)
    command = next(b for b in bash if "modalsuper demo" in b).strip()
    steps = [s.strip() for s in command.split("&&") if "modalsuper demo" not in s]
    assert any("pip install -e" in s for s in steps) and any("compileall" in s for s in steps)
    ci = (README.parent / ".ci" / "run").read_text().splitlines()
    for step in steps:
        assert step in (line.strip() for line in ci), step


@pytest.mark.gmsh
def test_readme_python_example_runs(capsys, tmp_path, monkeypatch):
    pytest.importorskip("gmsh")
    monkeypatch.chdir(tmp_path)
    blocks = _python_blocks()
    assert blocks, "README has no python example"
    for code in blocks:
        exec(compile(code, str(README), "exec"), {})
    out = capsys.readouterr().out
    first, second = out.strip().splitlines()[-2:]
    assert first.endswith(" 1"), out  # the constrained horse has one rigid mode
    assert abs(float(second.split()[0]) - 1.0) <= 1e-2, out  # the wall does no work
