"""Every public name has a docstring, documented parameters match the signature (python-control's
habit), and the examples of every module run."""

import doctest
import importlib
import inspect
import pkgutil

import pytest

import modalsuper

MODULES = sorted(m.name for m in pkgutil.walk_packages(modalsuper.__path__, "modalsuper.")
                 if not m.name.split(".")[-1].startswith("_") and ".cli" not in m.name)

#: Every module whose docstrings may hold examples: the package, its private modules too
#: (their examples are tests as well), not ``__main__`` (importing it runs the CLI).
ALL_MODULES = ["modalsuper"] + sorted(m.name for m in pkgutil.walk_packages(modalsuper.__path__,
                                                                             "modalsuper.")
                                      if m.name != "modalsuper.__main__")

#: Optional packages the examples of a module need (they skip without them).
EXAMPLES_NEED = {"modalsuper.report.plot": "matplotlib",
                 "modalsuper.geometry.shapes.primitives": "gmsh"}


def _public(mod):
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n, v in vars(mod).items() if not n.startswith("_")
                 and getattr(v, "__module__", None) == mod.__name__
                 and (inspect.isfunction(v) or inspect.isclass(v))]
    return [(n, getattr(mod, n)) for n in names]


@pytest.mark.parametrize("modname", MODULES)
def test_public_names_are_documented(modname):
    mod = importlib.import_module(modname)
    assert mod.__doc__ and mod.__doc__.strip(), f"{modname} has no module docstring"
    missing = [n for n, v in _public(mod) if (inspect.isfunction(v) or inspect.isclass(v))
               and not (v.__doc__ and v.__doc__.strip())]
    assert not missing, f"{modname}: no docstring for {missing}"


def _documented_params(doc):
    """Names in the numpydoc Parameters section: lines at the header's indentation."""
    lines = doc.splitlines()
    for i, line in enumerate(lines[:-1]):
        if line.strip() == "Parameters" and set(lines[i + 1].strip()) == {"-"}:
            indent = len(line) - len(line.lstrip())
            break
    else:
        return None
    names, prev = set(), None
    for line in lines[i + 2:]:
        if not line.strip():
            continue
        ind = len(line) - len(line.lstrip())
        if ind < indent:
            break
        if ind == indent:
            if set(line.strip()) == {"-"}:  # the next section's underline
                names.discard(prev)
                break
            prev = line.strip()
            head = line.split(":")[0] if ":" in line else line
            names.update(x.strip() for x in head.split(","))
    return names


@pytest.mark.parametrize("modname", MODULES)
def test_documented_parameters_exist(modname):
    mod = importlib.import_module(modname)
    wrong = []
    for name, fn in _public(mod):
        if not inspect.isfunction(fn):
            continue
        doc = fn.__doc__ or ""
        documented = _documented_params(doc)
        if not documented:
            continue
        params = set(inspect.signature(fn).parameters) - {"self", "cls", "args", "kwargs"}
        extra = {d for d in documented if d not in params and not d.startswith("*")}
        if extra:
            wrong.append(f"{name}: documents {sorted(extra)} not in the signature")
    assert not wrong, f"{modname}: " + "; ".join(wrong)


def test_the_parameter_parser_sees_a_wrong_name():
    def f(a, b):
        """Example.

        Parameters
        ----------
        a, b : int
            Description: with a colon.
        c : float

        Returns
        -------
        int
        """

    assert _documented_params(f.__doc__) == {"a", "b", "c"}


@pytest.mark.parametrize("modname", ALL_MODULES)
def test_examples_run(modname):
    """The Examples sections (and module-level examples) of every module: doctests in the default
    run, with the whitespace normalised as numpydoc wraps long outputs."""
    if modname in EXAMPLES_NEED:
        pytest.importorskip(EXAMPLES_NEED[modname],
                            reason=f"the examples of {modname} need {EXAMPLES_NEED[modname]}")
    mod = importlib.import_module(modname)
    res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0, f"{modname}: {res.failed} of {res.attempted} examples failed (above)"
