"""Run time against error on the default horse scene: closed form with N modes against Newmark.

Usage::

    python benchmarks/bench_direct_horse.py [--t-end 1.0] [--fs 100] [--csv benchmarks/bench_direct_horse.csv]

The case is the built-in ``horse-wall`` scene (P2 horse, h = 0.15, 34 530 DOFs, rigid block free
along x, wall impact at 0.1 m/s, six velocity sensors), recorded at `fs` from t = 0 over `t_end`
(the 0.15 s pulse and the ringing after it).

Reference: no all-modes solution exists at this size, so the reference is Newmark with steps
``1 / (fs k)`` for k = 64 and 32, Richardson-extrapolated, ``(4 y(dt) - y(2 dt)) / 3`` (Newmark's
error is O(dt^2)); the difference between the extrapolated and the k = 64 run is reported as the
reference's own error bound. Error = relative L2 of the 18 sensor velocity channels.

Closed form: one basis of `--n-max` modes is computed and timed; the runs with fewer modes use its
truncation (their basis time is the time measured for a fresh basis of that size, `--time-bases`).
Newmark: k = 1, 4, 16 steps per output sample. One BLAS thread.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _v in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):  # one core, PARDISO included
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from _common import machine, write_csv  # noqa: E402

from modalsuper.fem.constraints import RigidInsert  # noqa: E402
from modalsuper.response.direct import integrate  # noqa: E402
from modalsuper.fem.model import FEModel, Material  # noqa: E402
from modalsuper.geometry.shapes import DEFAULT_INSERT_BOX, horse  # noqa: E402
from modalsuper.loads import WallImpact  # noqa: E402
from modalsuper.modal.basis import ModalBasis  # noqa: E402
from modalsuper.response.modal import observe  # noqa: E402
from modalsuper.sensors import SensorSet, paper_sensors  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--fs", type=float, default=100.0)
    ap.add_argument("--n-modes", type=int, nargs="+", default=[20, 50, 100, 200, 300])
    ap.add_argument("--time-bases", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--steps", type=int, nargs="+", default=[1, 4, 16])
    ap.add_argument("--ref-steps", type=int, default=64)
    ap.add_argument("--csv", default=os.path.join(os.path.dirname(__file__), "bench_direct_horse.csv"))
    args = ap.parse_args(argv)
    print(machine(), flush=True)
    body = horse(h=0.15, order=2, insert=DEFAULT_INSERT_BOX)
    model = FEModel.from_body(body, Material(1e6, 0.3, 1000.0),
                              constraint=RigidInsert("insert", free=("x",)))
    load, v0 = WallImpact(speed=0.1).build(model)
    C = SensorSet.from_body(body, paper_sensors()).C
    dt_out = 1.0 / args.fs
    n_out = int(round(args.t_end * args.fs)) + 1

    def newmark(k):
        t0 = time.perf_counter()
        r = integrate(model, load, dt_out / k, (n_out - 1) * k, C=C, v0=v0, output_every=k)
        return r.y, time.perf_counter() - t0

    y64, t64 = newmark(args.ref_steps)
    y32, _ = newmark(args.ref_steps // 2)
    y_ref = (4 * y64 - y32) / 3
    norm = np.linalg.norm(y_ref)
    ref_err = np.linalg.norm(y64 - y_ref) / norm
    print(f"reference: Newmark k={args.ref_steps} ({t64:.1f} s), Richardson with k={args.ref_steps // 2}; "
          f"k={args.ref_steps} differs from it by {ref_err:.2e}", flush=True)
    rows = [{"method": "reference", "param": f"Richardson k={args.ref_steps},{args.ref_steps // 2}",
             "n_dofs": model.n_dofs, "setup_s": "", "run_s": t64, "total_s": t64, "error": ref_err}]
    t0 = time.perf_counter()
    big = ModalBasis.compute(model, n_modes=max(args.n_modes))
    t_big = time.perf_counter() - t0
    basis_time = {max(args.n_modes): t_big}
    for n in args.time_bases:
        t0 = time.perf_counter()
        ModalBasis.compute(model, n_modes=n)
        basis_time[n] = time.perf_counter() - t0
    for n in args.n_modes:
        b = big.truncated(n)
        observe(b, load, C, 0.0, dt_out, n_out, "velocity", v0=v0, model=model)  # warm-up
        t0 = time.perf_counter()
        y = observe(b, load, C, 0.0, dt_out, n_out, "velocity", v0=v0, model=model).y
        t_run = time.perf_counter() - t0
        setup = basis_time.get(n, np.nan)
        err = np.linalg.norm(y - y_ref) / norm
        rows.append({"method": "closed form", "param": f"N={n}", "n_dofs": model.n_dofs,
                     "setup_s": setup, "run_s": t_run, "total_s": setup + t_run, "error": err})
        print(f"closed form N={n:>4}: basis {setup:6.1f} s, response {t_run:.4f} s, error {err:.2e}",
              flush=True)
    for k in args.steps:
        y, t_run = newmark(k)
        err = np.linalg.norm(y - y_ref) / norm
        rows.append({"method": "newmark", "param": f"dt=1/({args.fs:g}*{k})", "n_dofs": model.n_dofs,
                     "setup_s": "", "run_s": t_run, "total_s": t_run, "error": err})
        print(f"newmark k={k:>3}: {t_run:6.1f} s, error {err:.2e}", flush=True)
    write_csv(rows, args.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
