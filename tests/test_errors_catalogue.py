"""docs/errors.md is the published catalogue of user errors (issue 16, item 7); keep it honest.

Every catalogue entry is a table row ``| `Class` | `message` | `module.function` | `fragment` | test |``
under ``## Catalogue``. These tests check, without running the package, that

- the fragment of each entry (a literal piece of its message) is in the source of the named module,
  so a reworded message makes its entry fail here until the catalogue follows;
- the named test exists (the file defines that test function; ``none`` marks an entry no test covers,
  ``unreachable: <why>`` one that no input can reach);
- every error and warning class of the package appears in the family table at the top of the page.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "errors.md"
PKG = ROOT / "modalsuper"

#: The stages of the pipeline the catalogue is grouped by (its ``###`` headings, in this order).
GROUPS = ["Geometry and meshes", "FE model", "Modal basis and cache", "Loads", "Contact",
          "Floating frame", "Response", "Sensors", "Spectra", "Conservation",
          "Scenes, run and output", "Command line"]

#: Issue 16 asks for at least 40 bad inputs across the CLI, scenes, meshes, cache and outputs.
MIN_ENTRIES_COVERED = 40
#: The test column of an entry no input can reach (dead code, an internal invariant): this
#: prefix, then why.
UNREACHABLE = "unreachable:"
#: Built-in classes a catalogue entry may name: warnings the package issues outside its family,
#: and the OS and decoding errors the command line prints as one line (`modalsuper.cli.main`).
BUILTINS = {"UserWarning", "RuntimeWarning", "OSError", "UnicodeDecodeError"}


def _cells(row: str) -> list[str]:
    """The cells of a markdown table row (``\\|`` is a literal bar inside a cell)."""
    body = row.strip()
    assert body.startswith("|") and body.endswith("|"), row
    return [c.replace("\\|", "|").strip() for c in re.split(r"(?<!\\)\|", body[1:-1])]


def _code(cell: str) -> str:
    assert cell.startswith("`") and cell.endswith("`"), cell
    return cell[1:-1]


def catalogue(text: str | None = None) -> list[dict]:
    """The entries of the catalogue: group, cls, message, where, fragment, test (or None)."""
    text = DOC.read_text() if text is None else text
    part = text.split("\n## Catalogue", 1)
    assert len(part) == 2, "docs/errors.md has no '## Catalogue' section"
    entries, group = [], None
    for line in part[1].splitlines():
        if line.startswith("## "):
            break
        if line.startswith("### "):
            group = line[4:].strip()
        elif line.startswith("| `"):
            cls, message, where, fragment, test = _cells(line)
            why = test[len(UNREACHABLE):].strip() if test.startswith(UNREACHABLE) else None
            entries.append(dict(group=group, cls=_code(cls), message=_code(message),
                                where=_code(where), fragment=_code(fragment),
                                test=None if test == "none" or why is not None else _code(test),
                                unreachable=why, line=line))
    return entries


def family_table(text: str | None = None) -> set[str]:
    """The class names in the first column of the family table (the first table of the page)."""
    text = DOC.read_text() if text is None else text
    names, seen = set(), False
    for line in text.splitlines():
        if line.startswith("| class |"):
            seen = True
        elif seen and line.startswith("|"):
            m = re.match(r"\|\s*`(\w+)`", line)
            if m:
                names.add(m.group(1))
        elif seen:
            break
    return names


def module_file(where: str) -> Path:
    """The source file of the longest module prefix of the dotted name `where`."""
    parts = where.split(".")
    assert parts[0] == "modalsuper", where
    for k in range(len(parts), 0, -1):
        base = PKG.joinpath(*parts[1:k])
        for cand in (base.with_suffix(".py"), base / "__init__.py"):
            if cand.is_file():
                return cand
    raise AssertionError(f"{where}: no module of modalsuper")


def defined_tests(path: Path) -> set[str]:
    """Names of the test functions a test file defines (at any depth, e.g. in a class)."""
    tree = ast.parse(path.read_text())
    return {n.name for n in ast.walk(tree)
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.name.startswith("test")}


def package_error_classes() -> set[str]:
    """Every class in the package that derives (by name, through the package) from
    `ModalsuperError` or `ModalsuperWarning`."""
    bases = {}
    for p in PKG.rglob("*.py"):
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, ast.ClassDef):
                bases[n.name] = [b.id if isinstance(b, ast.Name) else getattr(b, "attr", "")
                                 for b in n.bases]
    roots = {"ModalsuperError", "ModalsuperWarning"}

    def derives(name, seen=()):
        if name in roots:
            return True
        return any(b in bases and b not in seen and derives(b, seen + (name,))
                   for b in bases.get(name, []))

    return {name for name in bases if derives(name)}


ENTRIES = catalogue()


def test_the_catalogue_is_grouped_by_stage_and_large_enough():
    groups = [e["group"] for e in ENTRIES]
    assert [g for g in GROUPS if g in groups] == list(dict.fromkeys(groups)), \
        f"groups out of order or unknown: {list(dict.fromkeys(groups))}"
    assert set(GROUPS) == set(groups), f"groups without an entry: {set(GROUPS) - set(groups)}"
    covered = [e for e in ENTRIES if e["test"]]
    assert len(covered) >= MIN_ENTRIES_COVERED, len(covered)


def test_each_fragment_is_in_the_source_of_its_module():
    bad = []
    for e in ENTRIES:
        frag = e["fragment"]
        if len(frag) < 6:
            bad.append(f"too short a fragment {frag!r}: {e['line']}")
            continue
        if frag not in " ".join(e["message"].split()) and frag not in e["message"]:
            bad.append(f"fragment {frag!r} is not part of the message: {e['line']}")
        if frag not in module_file(e["where"]).read_text():
            bad.append(f"{frag!r} is not in {module_file(e['where']).relative_to(ROOT)}: "
                       f"{e['line']}")
    assert not bad, "\n".join(bad)


def test_each_named_test_exists():
    bad, cache = [], {}
    for e in ENTRIES:
        if e["test"] is None:
            continue
        m = re.fullmatch(r"(tests/test_\w+\.py)::(test\w*)", e["test"])
        if m is None:
            bad.append(f"not a tests/test_x.py::test_name: {e['line']}")
            continue
        path = ROOT / m.group(1)
        if not path.is_file():
            bad.append(f"no file {m.group(1)}: {e['line']}")
            continue
        if path not in cache:
            cache[path] = defined_tests(path)
        if m.group(2) not in cache[path]:
            bad.append(f"{m.group(1)} defines no {m.group(2)}: {e['line']}")
    assert not bad, "\n".join(bad)


def test_every_error_and_warning_class_is_in_the_family_table():
    table = family_table()
    classes = package_error_classes()
    assert {"ModalsuperError", "InputError", "MeshError", "CacheWarning"} <= classes  # the scan works
    assert not classes - table, f"missing from the family table: {sorted(classes - table)}"
    unknown = {e["cls"] for e in ENTRIES} - table - BUILTINS
    assert not unknown, f"catalogue entries of classes not in the family table: {sorted(unknown)}"


def test_the_parser_sees_a_broken_entry():
    """A reworded message or a renamed test is caught (the checks above are not vacuous)."""
    row = ("| `InputError` | `x must be > 0, got {x!r}` | `modalsuper.errors` | "
           "`a message nobody wrote` | `tests/test_errors_catalogue.py::test_not_there` |")
    text = "| class | also a |\n|---|---|\n| `InputError` | `ValueError` |\n\n" \
           "## Catalogue\n\n### Loads\n\n" + row + "\n"
    (e,) = catalogue(text)
    assert e["where"] == "modalsuper.errors" and e["test"].endswith("test_not_there")
    assert e["fragment"] not in module_file(e["where"]).read_text()
    assert "test_not_there" not in defined_tests(Path(__file__))
    assert family_table(text) == {"InputError"}
    assert _cells(r"| `a \| b` | c |") == ["`a | b`", "c"]
    (u,) = catalogue(text.replace("`tests/test_errors_catalogue.py::test_not_there`",
                                  "unreachable: checked before, by the caller"))
    assert u["test"] is None and u["unreachable"] == "checked before, by the caller"
    assert e["unreachable"] is None


def test_each_unreachable_entry_says_why():
    for e in ENTRIES:
        if e["unreachable"] is not None:
            assert len(e["unreachable"]) >= 20, f"say why no input reaches it: {e['line']}"


@pytest.mark.parametrize("where, name", [
    ("modalsuper.geometry.io.load_mesh", "geometry/io.py"),
    ("modalsuper.sensors.SensorSet.__post_init__", "sensors.py"),
    ("modalsuper.cache._warn_once", "cache.py"),
])
def test_module_file_resolves_the_longest_module_prefix(where, name):
    assert module_file(where) == PKG / name


def test_every_warning_the_package_issues_is_in_the_family():
    # each warnings.warn(...) call names a category of the ModalsuperWarning family (a call
    # without one would issue a plain UserWarning, outside the family)
    import ast
    import modalsuper.errors as errors
    family = {name for name, obj in vars(errors).items()
              if isinstance(obj, type) and issubclass(obj, errors.ModalsuperWarning)}
    family |= {"LockingWarning", "AliasWarning", "OutputWarning", "CacheWarning"}
    root = Path(__file__).resolve().parents[1] / "modalsuper"
    bad = []
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "warn" and getattr(node.func.value, "id", "") == "warnings"):
                cat = node.args[1] if len(node.args) > 1 else next(
                    (k.value for k in node.keywords if k.arg == "category"), None)
                name = getattr(cat, "id", getattr(cat, "attr", None))
                if name not in family:
                    bad.append(f"{path.relative_to(root)}:{node.lineno} ({name})")
    assert not bad, f"warnings outside the ModalsuperWarning family: {bad}"
