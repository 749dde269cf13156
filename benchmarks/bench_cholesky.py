"""Factorise-and-solve times of K - sigma M for the sparse SPD backends.

Usage::

    OPENBLAS_NUM_THREADS=1 /work/venv/bin/python benchmarks/bench_cholesky.py
    /work/venv/bin/python benchmarks/bench_cholesky.py --sizes 14 24 --rhs 20 --csv out.csv

The matrix is ``A = K - sigma M`` of a P2 box 1 m x 0.5 m x 0.5 m split into
``n x n/2 x n/2`` hexahedra (E = 1 MPa, nu = 0.3, rho = 1000 kg/m³) with
``sigma = -(2 pi * 1 Hz)^2``: K is positive semi-definite and M positive
definite, so A is SPD for any sigma < 0. Sizes 14 and 24 give 19 575 and
91 875 DOFs.

Timed per backend, through `modalsuper.linalg.factorize_spd` (the symmetry
check and the conversion of the scipy matrix included):

- ``factor``: the factorisation (symbolic + numeric);
- ``solve1``: one right-hand side (median of 5);
- ``solveK``: a block of ``--rhs`` right-hand sides in one call;
- ``resid``: ``||A X - B|| / ||B||`` for that block.

Plus, for reference, scipy's ``splu`` with its default ``COLAMD`` ordering
and partial pivoting (``superlu-colamd``), which is what a plain
``splu(A)`` does.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time

import numpy as np
import scipy.sparse.linalg as spla

from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.linalg import available_backends, factorize_spd

sys.path.insert(0, os.path.dirname(__file__))
from _common import machine, write_csv  # noqa: E402

MAT = Material(E=1.0e6, nu=0.3, rho=1000.0)
SIGMA = -(2.0 * np.pi * 1.0) ** 2


def shifted_matrix(n):
    """``K - sigma M`` (CSC) of the P2 box with ``n x n/2 x n/2`` hexahedra."""
    body = box_mesh(1.0, 0.5, 0.5, n=(n, n // 2, n // 2), order=2)
    model = FEModel.from_body(body, MAT)
    return (model.K - SIGMA * model.M).tocsc()


class _ColamdLU:
    backend = "superlu-colamd"

    def __init__(self, A):
        self._lu = spla.splu(A)

    def solve(self, b):
        return self._lu.solve(b)


def bench_one(A, backend, n_rhs, rng):
    t0 = time.perf_counter()
    f = _ColamdLU(A) if backend == "superlu-colamd" else factorize_spd(A, backend=backend)
    t_fact = time.perf_counter() - t0
    b = rng.normal(size=A.shape[0])
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        f.solve(b)
        times.append(time.perf_counter() - t0)
    B = rng.normal(size=(A.shape[0], n_rhs))
    t0 = time.perf_counter()
    X = f.solve(B)
    t_blk = time.perf_counter() - t0
    resid = np.linalg.norm(A @ X - B) / np.linalg.norm(B)
    return dict(backend=f.backend, factor_s=t_fact, solve1_s=float(np.median(times)),
                solveK_s=t_blk, n_rhs=n_rhs, resid=resid)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[14, 24])
    p.add_argument("--rhs", type=int, default=20, help="right-hand sides in the block solve")
    p.add_argument("--backends", nargs="+",
                   default=list(available_backends()) + ["superlu-colamd"])
    p.add_argument("--csv", default="benchmarks/bench_cholesky.csv")
    args = p.parse_args(argv)
    print(machine())
    print("threads: OPENBLAS_NUM_THREADS=%s OMP_NUM_THREADS=%s" % (
        os.environ.get("OPENBLAS_NUM_THREADS", "unset"), os.environ.get("OMP_NUM_THREADS", "unset")))
    # warm-up (imports, first calls) outside the timed part
    A0 = shifted_matrix(4)
    for k in args.backends:
        bench_one(A0, k, 2, np.random.default_rng(0))
    rows = []
    for n in args.sizes:
        A = shifted_matrix(n)
        print(f"\nn = {n}: {A.shape[0]} DOFs, nnz(A) = {A.nnz}")
        print(f"{'backend':>20} {'factor s':>9} {'solve1 s':>9} {'solve%d s' % args.rhs:>9} {'resid':>9}")
        for k in args.backends:
            row = dict(n_dofs=A.shape[0], nnz=A.nnz,
                       **bench_one(A, k, args.rhs, np.random.default_rng(1)))
            rows.append(row)
            print(f"{row['backend']:>20} {row['factor_s']:9.3f} {row['solve1_s']:9.4f} "
                  f"{row['solveK_s']:9.3f} {row['resid']:9.1e}", flush=True)
            gc.collect()
    write_csv(rows, args.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
