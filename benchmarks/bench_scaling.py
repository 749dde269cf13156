"""Response-time scaling: the fused sensor path against n_modes, n_samples and n_sensors.

Usage::

    python benchmarks/bench_scaling.py [--csv benchmarks/bench_scaling.csv]

A synthetic basis (random M-orthonormal-free shapes: the cost depends only on
array sizes) on a fixed number of DOFs; one factor varies at a time around
(n_modes, n_t, n_obs) = (200, 65536, 18). Each time is the best of 3 after a
warm-up; the slope of log(time) against log(size) is fitted per factor (1 means
linear). One BLAS thread, the numba projection (deterministic on a shared machine).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from _common import machine, write_csv  # noqa: E402

from modalsuper.loads import HalfSine, Load  # noqa: E402
from modalsuper.modal.basis import ModalBasis  # noqa: E402
from modalsuper.response.modal import observe  # noqa: E402

N_DOFS = 3000
BASE = {"n_modes": 200, "n_t": 65536, "n_obs": 18}
GRID = {"n_modes": [50, 100, 200, 400], "n_t": [16384, 65536, 262144], "n_obs": [3, 18, 72]}


def _case(n_modes, n_t, n_obs, rng):
    omega = np.sort(rng.uniform(10.0, 2000.0, n_modes))
    basis = ModalBasis(omega=omega, phi=rng.standard_normal((N_DOFS, n_modes)),
                       phi0=rng.standard_normal((N_DOFS, 6)), rigid_labels=tuple("xyzabc"),
                       mode_numbers=np.arange(1, n_modes + 1))
    load = Load(rng.standard_normal(N_DOFS), HalfSine(0.0, 1e-3, impulse=1.0))
    C = rng.standard_normal((n_obs, N_DOFS))
    return basis, load, C


def _time(basis, load, C, n_t, repeat=3):
    observe(basis, load, C, 0.0, 1e-4, 1024, "velocity", projection="numba")  # warm-up
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        observe(basis, load, C, 0.0, 1e-4, n_t, "velocity", projection="numba")
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", default=os.path.join(os.path.dirname(__file__), "bench_scaling.csv"))
    args = ap.parse_args(argv)
    print(machine())
    rng = np.random.default_rng(0)
    rows = []
    for factor, values in GRID.items():
        sizes, times = [], []
        for v in values:
            p = {**BASE, factor: v}
            basis, load, C = _case(p["n_modes"], p["n_t"], p["n_obs"], rng)
            t = _time(basis, load, C, p["n_t"])
            ns = t / (p["n_modes"] * p["n_t"]) * 1e9
            rows.append({"factor": factor, **p, "time_s": t, "ns_per_mode_sample": ns})
            sizes.append(v)
            times.append(t)
            print(f"{factor:>8} = {v:>7}: {t:8.4f} s  ({ns:.2f} ns per mode-sample)")
        slope = np.polyfit(np.log(sizes), np.log(times), 1)[0]
        rows.append({"factor": factor + " (slope)", **BASE, "time_s": slope, "ns_per_mode_sample": ""})
        print(f"{factor:>8}: slope {slope:.2f}")
    write_csv(rows, args.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
