"""Assembly time of K and M for P2 boxes: scikit-fem against the numba kernels.

Usage::

    /work/venv/bin/python benchmarks/bench_assembly.py                # default sizes
    /work/venv/bin/python benchmarks/bench_assembly.py --sizes 5 9 16 --csv out.csv
    /work/venv/bin/python benchmarks/bench_assembly.py --skfem-default  # also skfem's own defaults

Each size is a unit cube split into ``n**3`` hexahedra and ``6 n**3`` P2
tetrahedra (``3 (2n+1)**3`` DOFs). Timed, after a warm-up outside the timed
part (numba compilation, first skfem call):

- ``numba``: `modalsuper.fem.model._assemble_numba`, K and M together, from the
  Body to both CSR matrices (pattern included); best of ``--repeat``;
- ``skfem K`` / ``skfem M``: `modalsuper.fem._assembly.assemble_skfem` for one
  matrix, on the same quadrature rules (degree 2 for K: 4 points; exact
  degree-4 mass: 27 points), including the DOF permutation; one run;
- ``skfem K default`` (with ``--skfem-default``): scikit-fem as a user would
  write it, ``asm(linear_elasticity(lam, mu), Basis(MeshTet2, ElementVector(
  ElementTetP2())))`` with its default ``intorder=4`` (11 points), without
  the permutation; one run.

Ratios are from the same run. Results are printed and written as CSV.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import machine, write_csv  # noqa: E402

from modalsuper.fem import _assembly as asm
from modalsuper.fem import model as fem
from modalsuper.geometry.structured import box_mesh

MAT = fem.Material(E=1.0e6, nu=0.3, rho=1000.0)


def _arrays(body):
    n = body.n_cells
    return (np.full(n, MAT.lam), np.full(n, MAT.mu), np.full(n, MAT.rho), np.zeros(n, dtype=bool))


def _timed(fn, repeat=1):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _skfem_default_K(body):
    from skfem import Basis, ElementTetP2, ElementVector, asm as skasm
    from skfem.models.elasticity import linear_elasticity

    mesh, _ = asm.skfem_mesh(body)
    basis = Basis(mesh, ElementVector(ElementTetP2()))
    return skasm(linear_elasticity(MAT.lam, MAT.mu), basis)


def run(sizes, repeat=3, skfem_default=False):
    """Time every size; return a list of dict rows."""
    warm = box_mesh(1.0, 1.0, 1.0, n=2, order=2)
    fem._assemble_numba(warm, *_arrays(warm))
    asm.assemble_skfem(warm, *_arrays(warm))
    if skfem_default:
        _skfem_default_K(warm)
    rows = []
    for n in sizes:
        body = box_mesh(1.0, 1.0, 1.0, n=n, order=2)
        arrs = _arrays(body)
        t_nb, (K, M) = _timed(lambda: fem._assemble_numba(body, *arrs), repeat)
        cells = np.ascontiguousarray(body.cells)
        t_pat, _ = _timed(lambda: asm.dof_patterns(*asm.node_graph(cells, body.n_points)), repeat)
        t_K, (K2, _) = _timed(lambda: asm.assemble_skfem(body, *arrs, parts=("K",)))
        t_M, (_, M2) = _timed(lambda: asm.assemble_skfem(body, *arrs, parts=("M",)))
        err = max(abs(K - K2).max() / abs(K).max(), abs(M - M2).max() / abs(M).max())
        row = dict(n_dofs=3 * body.n_points, n_cells=body.n_cells, nnz_K=K.nnz,
                   numba_pattern_s=t_pat, numba_KM_s=t_nb, skfem_K_s=t_K, skfem_M_s=t_M,
                   ratio_K=t_K / t_nb, ratio_KM=(t_K + t_M) / t_nb, max_rel_diff=err)
        if skfem_default:
            row["skfem_K_default_s"], _ = _timed(lambda: _skfem_default_K(body))
            row["ratio_K_default"] = row["skfem_K_default_s"] / t_nb
        rows.append(row)
        print(_fmt(row), flush=True)
    return rows


_COLS = [("n_dofs", "{:>8d}"), ("n_cells", "{:>8d}"), ("numba_pattern_s", "{:>9.3f}"),
         ("numba_KM_s", "{:>9.3f}"), ("skfem_K_s", "{:>9.2f}"), ("skfem_M_s", "{:>9.2f}"),
         ("ratio_K", "{:>8.1f}"), ("ratio_KM", "{:>8.1f}"), ("max_rel_diff", "{:>9.1e}"),
         ("skfem_K_default_s", "{:>9.2f}"), ("ratio_K_default", "{:>8.1f}")]


def _fmt(row):
    return " ".join(f.format(row[k]) for k, f in _COLS if k in row)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[5, 7, 9, 12, 16],
                   help="hexahedra per edge of the unit cube (default: 5 7 9 12 16)")
    p.add_argument("--repeat", type=int, default=3, help="numba repetitions (best kept)")
    p.add_argument("--skfem-default", action="store_true",
                   help="also time scikit-fem K with its default quadrature")
    p.add_argument("--csv", default="benchmarks/bench_assembly.csv", help="output CSV path")
    args = p.parse_args(argv)
    print(machine())
    print("P2 unit cube, K and M; times in s (numba: K and M together)")
    print("columns: " + ", ".join(k for k, _ in _COLS if args.skfem_default or "default" not in k))
    rows = run(args.sizes, args.repeat, args.skfem_default)
    write_csv(rows, args.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
