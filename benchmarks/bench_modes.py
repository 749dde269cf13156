"""Eigen-solve time of the first 100 elastic modes of the P2 horse, on one core.

Usage::

    python benchmarks/bench_modes.py                    # h = 0.5 (~18k DOFs) and 0.048 (~101k)
    python benchmarks/bench_modes.py --h 0.15 0.05 --method block arpack --csv out.csv
    python benchmarks/bench_modes.py --threads 2        # let MKL/OpenBLAS use two threads

For each mesh: the assembly time (not part of the eigen-solve), then
`ModalBasis.compute` (no cache) split into its steps, with the solver named:
``factorize`` (K - sigma M), ``solve`` (the shift-invert solves), the block
Lanczos ``orthogonalize`` (with the storage of the basis) and ``ritz``
(projected eigenproblems, Ritz vectors) or, for ARPACK, ``arpack_rest`` (its
own work besides the solves), ``finish`` (M-orthonormalisation and
Rayleigh-Ritz with K and M), ``other`` (the rest: H0, checks, the shift). The
share of each step in the total is printed, and whether any step other than
the factorisation and the solves takes more than a fifth of it. Meshing is
not timed (the mesh cache is used). All numbers come from the same run.

The thread count is set before numpy is imported (``--threads``, default 1:
the issue's target is for one core).
"""

from __future__ import annotations

import argparse
import os
import sys


def _threads_from_argv(argv) -> str:
    for i, a in enumerate(argv):
        if a == "--threads" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--threads="):
            return a.split("=", 1)[1]
    return "1"


if __name__ == "__main__":  # before numpy loads its BLAS
    _t = _threads_from_argv(sys.argv[1:])
    for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[_v] = _t

import time  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))

from _common import machine, write_csv  # noqa: E402

from modalsuper.fem.model import FEModel, Material  # noqa: E402
from modalsuper.geometry.shapes import horse  # noqa: E402
from modalsuper.modal.basis import ModalBasis  # noqa: E402

#: Steps allowed to take more than a fifth of the total (the issue's rule).
MAIN_STEPS = ("factorize", "solve")


def steps(info, total) -> dict:
    """Split ModalBasis.compute's time into named steps (seconds)."""
    t = dict(info["timings_s"])
    out = {"factorize": t.get("factorize", 0.0)}
    bl = info.get("block_lanczos")
    if bl is not None:
        out.update(bl["timings_s"])
        out["lanczos_rest"] = t["lanczos"] - sum(bl["timings_s"].values())
    elif "arpack" in info:
        out["solve"] = info["arpack"]["solve_s"]
        out["arpack_rest"] = t["lanczos"] - out["solve"]  # ARPACK's own orthogonalisation and Ritz steps
    out["finish"] = t.get("orthogonalize", 0.0)
    out["other"] = total - sum(t.values())
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, nargs="+", default=[0.5, 0.048])
    ap.add_argument("--n-modes", type=int, default=100)
    ap.add_argument("--method", nargs="+", default=["auto"], choices=["auto", "block", "arpack"])
    ap.add_argument("--threads", default="1", help="BLAS/MKL threads (set before numpy loads)")
    ap.add_argument("--csv", default=os.path.join(os.path.dirname(__file__), "bench_modes.csv"))
    args = ap.parse_args(argv)
    print(machine(), f"| threads {os.environ.get('MKL_NUM_THREADS', '?')}")
    rows = []
    for h in args.h:
        body = horse(h=h, order=2)
        t0 = time.perf_counter()
        model = FEModel.from_body(body, Material(1e6, 0.3, 1000.0))
        t_asm = time.perf_counter() - t0
        for method in args.method:
            t0 = time.perf_counter()
            basis = ModalBasis.compute(model, n_modes=args.n_modes, method=method)
            total = time.perf_counter() - t0
            st = steps(basis.info, total)
            over = [k for k, v in st.items() if k not in MAIN_STEPS and v > total / 5]
            bl = basis.info.get("block_lanczos", {})
            row = {"h": h, "n_dofs": model.n_dofs, "n_modes": args.n_modes, "method": method,
                   "solver": basis.info["solver"], "threads": os.environ.get("MKL_NUM_THREADS", ""),
                   "assemble_s": round(t_asm, 3), "total_s": round(total, 3),
                   **{k + "_s": round(v, 3) for k, v in st.items()},
                   "krylov_dim": bl.get("dim", ""), "n_blocks": bl.get("n_blocks", ""),
                   "mass_product": bl.get("mass_product", ""),
                   "over_a_fifth": " ".join(over), "f1_hz": basis.freq[0], "f_last_hz": basis.freq[-1]}
            rows.append(row)
            print(f"h={h:<6} n_dofs={model.n_dofs:>7} {method:>6}: modes {total:6.2f} s "
                  f"(assembly {t_asm:.2f} s, not counted)  [{basis.info['solver']}]")
            for k, v in st.items():
                print(f"    {k:<16} {v:7.2f} s  {100 * v / total:5.1f} %")
            print("    every step other than factorisation and solves within a fifth: "
                  + ("yes" if not over else "NO (" + ", ".join(over) + ")"))
    keys = list(dict.fromkeys(k for r in rows for k in r))
    write_csv([{k: r.get(k, "") for k in keys} for r in rows], args.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
