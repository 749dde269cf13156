"""Plant plausible bugs one at a time in a copy of modalsuper and check that the tests catch them.

Run by hand before a release (it is not part of the default test run)::

    python benchmarks/mutation_check.py                 # every mutant, the committed code (HEAD)
    python benchmarks/mutation_check.py --worktree      # the working tree instead of HEAD
    python benchmarks/mutation_check.py --only swap_precision_recall cache_checksum_omega_only
    python benchmarks/mutation_check.py --list          # the mutants and their tests
    python benchmarks/mutation_check.py --markdown      # the table for benchmarks/README.md

How it works: the package, the tests, the notebooks and ``pyproject.toml`` are copied (from a git
revision, HEAD by default, or the working tree) to ``<tmp>/modalsuper-mutation/tree``. Each
selection of tests is first run on the unchanged copy (the baseline must pass, or the mutant
results mean nothing); then each mutant replaces one exact piece of text in one file (the text
must occur exactly once, otherwise the mutant is reported as not applied: the code changed, update
`MUTANTS`), runs its tests with ``pytest -x`` and restores the file. A mutant is *caught* when
pytest reports failed tests (exit code 1); a collection or usage error (exit codes 2-4) is
reported as an error, not as a catch. ``PYTHONPATH`` points at the copy, which shadows the
editable install; every run gets an empty basis and contact cache (a cached basis would mask a
mutant in the assembly) and a copy of the gmsh mesh cache (meshing is not what is tested).
Numba's cache lives next to the copy (``NUMBA_CACHE_DIR``), so only mutated numba files
recompile. The exit code is 0 when every mutant was caught.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
COPIED = ("modalsuper", "tests", "notebooks", "pyproject.toml")


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str       # file, relative to the repository
    old: str        # exact text, must occur once
    new: str
    tests: tuple    # pytest arguments (relative to the repository)
    what: str       # the bug, in words


MUTANTS = [
    # -- identification ------------------------------------------------------------------
    Mutant("swap_precision_recall", "modalsuper/spectra/peaks.py",
           '    precision = float(explained.mean()) if d.size else float("nan")\n'
           '    recall = float(hit.mean()) if n_groups else float("nan")\n',
           '    precision = float(hit.mean()) if n_groups else float("nan")\n'
           '    recall = float(explained.mean()) if d.size else float("nan")\n',
           ("tests/test_spectra.py", "-k", "precision or chain"),
           "precision and recall swapped (with their NaN cases)"),
    Mutant("strict_match_tolerance", "modalsuper/spectra/peaks.py",
           "close = np.abs(d[:, None] - q[None, :]) <= resolution_hz",
           "close = np.abs(d[:, None] - q[None, :]) < resolution_hz",
           ("tests/test_spectra.py", "-k", "precision"),
           "a peak exactly one resolution away no longer matches"),
    Mutant("no_line_groups", "modalsuper/spectra/peaks.py",
           "np.cumsum(np.diff(q[order]) >= resolution_hz)",
           "np.cumsum(np.diff(q[order]) >= 0.0)",
           ("tests/test_spectra.py", "-k", "precision"),
           "recall counts lines closer than the resolution separately"),
    Mutant("sampling_rate_off_by_one", "modalsuper/spectra/identification.py",
           "    return 1.0 / float(d.mean())\n",
           "    return t.size / float(t[-1] - t[0])\n",
           ("tests/test_spectra.py", "-k", "chain"),
           "identify reads fs as n / (t[-1] - t[0]) instead of (n - 1) / (t[-1] - t[0])"),
    # -- time stamps ---------------------------------------------------------------------
    Mutant("time_stamps_one_sample_late", "modalsuper/response/modal.py",
           "return self.t0 + self.dt * np.arange(self.n_t)",
           "return self.t0 + self.dt * np.arange(1, self.n_t + 1)",
           ("tests/test_response.py", "tests/test_sensors.py", "-k",
            "time_stamps or stamped"),
           "Observation.t labels sample j with t0 + (j + 1) dt"),
    Mutant("samples_one_step_late", "modalsuper/response/_kernels.py",
           "p, e = two_prod(float(j), dt)",
           "p, e = two_prod(float(j + 1), dt)",
           ("tests/test_response.py", "-k", "time_stamps"),
           "the uniform-grid kernel evaluates sample j at t0 + (j + 1) dt"),
    # -- the basis cache -----------------------------------------------------------------
    Mutant("cache_checksum_omega_only", "modalsuper/modal/cache.py",
           "return content_hash(*arrays, *(str(attrs[name]) for name in _ATTRS))",
           "return content_hash(arrays[0])",
           ("tests/test_basis_cache.py", "-k", "damaged or checksum"),
           "the checksum covers omega alone"),
    Mutant("cache_checksum_arrays_only", "modalsuper/modal/cache.py",
           "return content_hash(*arrays, *(str(attrs[name]) for name in _ATTRS))",
           "return content_hash(*arrays)",
           ("tests/test_basis_cache.py", "-k", "damaged or checksum"),
           "the checksum covers the arrays, not the attributes (rigid labels, info)"),
    Mutant("cache_key_ignores_constraint", "modalsuper/modal/cache.py",
           "cons = None if c is None else {",
           "cons = None if True else {",
           ("tests/test_basis_cache.py", "-k", "key"),
           "the key ignores the rigid insert"),
    Mutant("cache_key_ignores_insert_cells", "modalsuper/modal/cache.py",
           '                                   "cells": np.asarray(c.cells(model.body)),\n',
           "",
           ("tests/test_basis_cache.py", "-k", "key or insert_cells"),
           "the key ignores which cells the insert holds"),
    Mutant("cache_key_ignores_shift", "modalsuper/modal/cache.py",
           '"shift_hz": None if shift_hz is None else float(shift_hz)}',
           '"shift_hz": None}',
           ("tests/test_basis_cache.py", "-k", "key"),
           "the key ignores shift_hz"),
    Mutant("hash_nested_array_by_repr", "modalsuper/cache.py",
           "default=_json_part", "default=repr",
           ("tests/test_basis_cache.py", "-k", "large_mesh"),
           "an array inside a list is hashed by its (abbreviated) repr"),
    # -- shape functions, interpolation ----------------------------------------------------
    Mutant("edge_order_swapped", "modalsuper/geometry/shape_functions.py",
           "_EDGES = tuple(tuple(e) for e in TET10_EDGES.tolist())",
           "_EDGES = tuple(tuple(e) for e in TET10_EDGES[[0, 2, 1, 3, 4, 5]].tolist())",
           ("tests/test_shape_functions.py",),
           "edges (1 2) and (0 2) of the 10-node tetrahedron swapped"),
    Mutant("vertex_gradient_slip", "modalsuper/geometry/shape_functions.py",
           "d[i] = (4.0 * L[i] - 1.0) * _DL[i]",
           "d[i] = (2.0 * L[i] - 1.0) * _DL[i]",
           ("tests/test_shape_functions.py",),
           "gradient of L (2 L - 1) taken as (2 L - 1) grad L"),
    Mutant("edge_gradient_slip", "modalsuper/geometry/shape_functions.py",
           "d[4 + e] = 4.0 * (L[i] * _DL[j] + L[j] * _DL[i])",
           "d[4 + e] = 4.0 * (L[i] * _DL[i] + L[j] * _DL[j])",
           ("tests/test_shape_functions.py",),
           "gradient of 4 Li Lj with the indices crossed"),
    Mutant("interpolation_layout_flip", "modalsuper/geometry/locate.py",
           "cols = (3 * nodes + comp).reshape(-1)",
           "cols = (nodes + comp * body.n_points).reshape(-1)",
           ("tests/test_sensors.py", "tests/test_locate.py", "-k",
            "positions_matrix or barycentrics"),
           "interpolation columns in the (3, n) layout instead of 3 node + c"),
    # -- command line, mesh files, the closed form ------------------------------------------
    Mutant("progress_when_not_a_terminal", "modalsuper/cli/_progress.py",
           "(args.progress or sys.stderr.isatty())",
           "(args.progress or not sys.stderr.isatty())",
           ("tests/test_cli.py", "-k", "progress"),
           "progress lines printed when stderr is not a terminal"),
    Mutant("msh22_spurious_region", "modalsuper/geometry/io.py",
           "phys = tags if body.regions else np.zeros_like(tags)",
           "phys = tags",
           ("tests/test_properties.py", "-k", "round_trip"),
           "a body without regions saved as msh 2.2 reads back with one"),
    Mutant("jump_as_zero_length_segment", "modalsuper/response/_kernels.py",
           "if dh != 0.0 or dl != 0.0:",
           "if True:",
           ("tests/test_properties.py", "-k", "closed_form"),
           "a jump (two equal breakpoint times) integrated as a segment of length 0"),
    # -- notebooks and the demo ------------------------------------------------------------
    Mutant("shear_modulus_slip", "modalsuper/fem/model.py",
           "return self.E / (2.0 * (1.0 + self.nu))",
           "return self.E / (2.0 * (1.0 - self.nu))",
           ("tests/test_notebooks.py", "tests/test_demo.py", "-k",
            "02_horse or against_the_stored_reference"),
           "mu = E / (2 (1 - nu)): every frequency shifts (notebook 02, demo reference)"),
    Mutant("approach_speed_slip", "modalsuper/contact/wall.py",
           "v[k::3] = -self.speed * self.normal[k]",
           "v[k::3] = -0.9 * self.speed * self.normal[k]",
           ("tests/test_notebooks.py", "-k", "02_horse"),
           "the contact starts at 0.9 of the wall speed (notebook 02's rebound velocity)"),
]


# -- the copy ------------------------------------------------------------------------------
def _copy_tree(dest: Path, rev) -> None:
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    if rev is None:
        ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", ".ipynb_checkpoints")
        for name in COPIED:
            src = REPO / name
            if src.is_dir():
                shutil.copytree(src, dest / name, ignore=ignore)
            else:
                shutil.copy2(src, dest / name)
    else:
        archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, *COPIED],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)


def _env(work: Path, tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    env["NUMBA_CACHE_DIR"] = str(work / "numba-cache")
    cache = work / "cache"
    if cache.exists():
        shutil.rmtree(cache)
    cache.mkdir()
    user = Path(os.environ.get("MODALSUPER_CACHE_DIR") or Path.home() / ".cache" / "modalsuper")
    if (user / "meshes").is_dir():
        shutil.copytree(user / "meshes", cache / "meshes")
    env["MODALSUPER_CACHE_DIR"] = str(cache)
    env["MPLBACKEND"] = "Agg"
    return env


def _run_tests(work: Path, tree: Path, args, timeout: float):
    """pytest exit code and seconds for `args`, run in the copy."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *args]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, cwd=tree, env=_env(work, tree), capture_output=True,
                           text=True, timeout=timeout)
        code, out = r.returncode, r.stdout + r.stderr
    except subprocess.TimeoutExpired:
        code, out = -1, "timeout"
    return code, time.perf_counter() - t0, out


def _check_import(work: Path, tree: Path) -> None:
    r = subprocess.run([sys.executable, "-c", "import modalsuper; print(modalsuper.__file__)"],
                       cwd=tree, env=_env(work, tree), capture_output=True, text=True, check=True)
    if not Path(r.stdout.strip()).is_relative_to(tree):
        raise SystemExit(f"the copy does not shadow the installed package: {r.stdout.strip()}")


# -- the check -------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--rev", default="HEAD", help="git revision to copy (default HEAD)")
    src.add_argument("--worktree", action="store_true", help="copy the working tree instead")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="run these mutants only")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--markdown", action="store_true", help="print the result as a table")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per pytest run")
    ap.add_argument("--verbose", action="store_true", help="print pytest's output tail")
    a = ap.parse_args(argv)

    mutants = MUTANTS
    if a.only:
        unknown = set(a.only) - {m.name for m in MUTANTS}
        if unknown:
            raise SystemExit(f"unknown mutant(s) {sorted(unknown)}; see --list")
        mutants = [m for m in MUTANTS if m.name in a.only]
    if a.list:
        for m in mutants:
            print(f"{m.name:32s} {m.path}: {m.what}\n{'':32s} pytest {' '.join(m.tests)}")
        return 0

    work = Path(tempfile.gettempdir()) / "modalsuper-mutation"
    tree = work / "tree"
    rev = None if a.worktree else a.rev
    _copy_tree(tree, rev)
    _check_import(work, tree)
    print(f"copy of {'the working tree' if rev is None else rev} in {tree}", flush=True)

    for sel in dict.fromkeys(m.tests for m in mutants):  # baselines, each selection once
        code, sec, out = _run_tests(work, tree, sel, a.timeout)
        print(f"baseline  pytest {' '.join(sel)}: exit {code} ({sec:.0f} s)", flush=True)
        if code != 0:
            print(out[-3000:])
            raise SystemExit("the baseline fails: fix the tests or the code before mutating")

    rows, all_caught = [], True
    for m in mutants:
        f = tree / m.path
        text = f.read_text()
        stat = f.stat()
        if text.count(m.old) != 1:
            result, sec = f"NOT APPLIED (the text occurs {text.count(m.old)} times)", 0.0
        else:
            f.write_text(text.replace(m.old, m.new))
            try:
                code, sec, out = _run_tests(work, tree, m.tests, a.timeout)
            finally:
                f.write_text(text)
                os.utime(f, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # numba's cache stamp
            result = {0: "MISSED", 1: "caught"}.get(code, f"error (pytest exit {code})")
            if a.verbose or code not in (0, 1):
                print(out[-2000:])
        all_caught &= result == "caught"
        rows.append((m, result, sec))
        print(f"{result:8s} {m.name} ({sec:.0f} s)", flush=True)

    if a.markdown:
        print("\n| mutant | file | the bug | tests run | result | s |\n|---|---|---|---|---|---:|")
        for m, result, sec in rows:
            print(f"| `{m.name}` | `{m.path.removeprefix('modalsuper/')}` | {m.what} | "
                  f"`{' '.join(m.tests)}` | {result} | {sec:.0f} |")
    print(f"\n{sum(r == 'caught' for _, r, _ in rows)} of {len(rows)} mutants caught")
    return 0 if all_caught else 1


if __name__ == "__main__":
    sys.exit(main())
