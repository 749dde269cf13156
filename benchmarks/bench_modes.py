"""Eigen-solve time of the first 100 elastic modes of the P2 horse.

Usage::

    python benchmarks/bench_modes.py                   # h = 0.15 and a finer horse
    python benchmarks/bench_modes.py --h 0.15 0.05 --n-modes 100 --csv out.csv

For each mesh: the assembly time, then `ModalBasis.compute` (no cache) split
into its stages (factorisation of K - sigma M, Lanczos iterations,
M-orthogonalisation and Rayleigh-Ritz), with the solver named. Meshing is not
timed (the mesh cache is used). All numbers come from the same run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))

from _common import machine, write_csv  # noqa: E402

from modalsuper.fem import FEModel, Material  # noqa: E402
from modalsuper.geometry.shapes import horse  # noqa: E402
from modalsuper.modes import ModalBasis  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, nargs="+", default=[0.15, 0.05])
    ap.add_argument("--n-modes", type=int, default=100)
    ap.add_argument("--csv", default=os.path.join(os.path.dirname(__file__), "bench_modes.csv"))
    args = ap.parse_args(argv)
    print(machine())
    rows = []
    for h in args.h:
        body = horse(h=h, order=2)
        t0 = time.perf_counter()
        model = FEModel.from_body(body, Material(1e6, 0.3, 1000.0))
        t_asm = time.perf_counter() - t0
        t0 = time.perf_counter()
        basis = ModalBasis.compute(model, n_modes=args.n_modes)
        total = time.perf_counter() - t0
        st = basis.info["timings_s"]
        row = {"h": h, "n_dofs": model.n_dofs, "n_modes": args.n_modes, "solver": basis.info["solver"],
               "assemble_s": t_asm, "total_s": total, **{k + "_s": v for k, v in st.items()},
               "f1_hz": basis.freq[0], "f_last_hz": basis.freq[-1]}
        rows.append(row)
        print(f"h={h:<5} n_dofs={model.n_dofs:>7} assemble {t_asm:6.2f}s  modes {total:6.2f}s  "
              + "  ".join(f"{k} {v:.2f}s" for k, v in st.items()) + f"  [{basis.info['solver']}]")
    write_csv(rows, args.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
