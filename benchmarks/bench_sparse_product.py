"""Products of the horse's mass matrix with blocks of vectors: MKL against scipy.

Usage::

    python benchmarks/bench_sparse_product.py                 # h = 0.05 (~92k DOFs), blocks of 8
    python benchmarks/bench_sparse_product.py --h 0.15 0.05 --block 1 8 16

For each mesh and block width: `modalsuper.modal._sparse_product.SparseProduct`
with the MKL backend and with the scipy backend (``A @ X`` on scipy's CSR
kernel), Fortran-ordered blocks in and out as the block Lanczos uses them,
timed alternately in the same run (best of `--repeat` rounds of `--calls`
products each) on one thread (set before numpy loads). The ratio is what
counts: these machines are shared and noisy. The results agree to rounding
(the largest relative difference is printed).
"""

from __future__ import annotations

import os
import sys

if __name__ == "__main__":  # before numpy loads its BLAS
    for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[_v] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))

from _common import machine, write_csv  # noqa: E402

from modalsuper.fem.model import FEModel, Material  # noqa: E402
from modalsuper.geometry.shapes import horse  # noqa: E402
from modalsuper.modal._sparse_product import SparseProduct  # noqa: E402


def best_time(f, X, calls, repeat) -> float:
    """Best over `repeat` rounds of the mean time of `calls` calls, seconds."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            f(X)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, nargs="+", default=[0.05])
    ap.add_argument("--block", type=int, nargs="+", default=[8])
    ap.add_argument("--calls", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--csv", default=os.path.join(os.path.dirname(__file__), "bench_sparse_product.csv"))
    args = ap.parse_args(argv)
    print(machine(), "| threads 1")
    rows = []
    for h in args.h:
        M = FEModel.from_body(horse(h=h, order=2), Material(1e6, 0.3, 1000.0)).M
        products = {b: SparseProduct(M, backend=b) for b in ("mkl", "scipy")}
        for k in args.block:
            X = np.asfortranarray(np.random.default_rng(0).standard_normal((M.shape[0], k)))
            diff = np.abs(products["mkl"](X) - products["scipy"](X)).max() / np.abs(M @ X).max()
            t = {name: [] for name in products}
            for _ in range(2):  # alternate, so that drifts in the machine's speed hit both
                for name, P in products.items():
                    t[name].append(best_time(P, X, args.calls, args.repeat))
            t = {name: min(v) for name, v in t.items()}
            row = {"h": h, "n_dofs": M.shape[0], "nnz": M.nnz, "block": k,
                   "mkl_ms": round(1e3 * t["mkl"], 2), "scipy_ms": round(1e3 * t["scipy"], 2),
                   "scipy_over_mkl": round(t["scipy"] / t["mkl"], 2), "max_rel_diff": f"{diff:.1e}"}
            rows.append(row)
            print(f"h={h:<5} n_dofs={M.shape[0]:>7} nnz={M.nnz:>9} block={k:>3}: "
                  f"MKL {row['mkl_ms']:7.2f} ms, scipy {row['scipy_ms']:7.2f} ms, "
                  f"ratio {row['scipy_over_mkl']:.2f}, max relative difference {diff:.1e}")
    write_csv(rows, args.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
