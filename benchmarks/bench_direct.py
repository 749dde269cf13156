"""Run time against error: the closed form with N modes against direct time integration.

Usage::

    /work/venv/bin/python benchmarks/bench_direct.py                 # defaults
    /work/venv/bin/python benchmarks/bench_direct.py --n 8,2,2 --csv out.csv

The case: a P2 bar (1 x 0.2 x 0.2 m, ``--n`` hexahedra per axis) hits a wall
end-on (`WallImpact`, speed 1 m/s, half-sine contact of the bar-wave duration
``2 L / c``, restitution 1, uniform traction on the x = 0 face). Six velocity
sensors (18 observation rows) are recorded on a uniform grid of
``--samples-per-pulse`` samples per contact duration over ``--pulses``
contact durations (the contact and the free vibration after it).

Reference: the closed form (`modalsuper.response.modal.modal_response`) with
*all* modes of a dense eigen-solve (`modalsuper.response.direct.semi_discrete_basis`):
the exact solution of the semi-discrete system, so the mesh must be small
(dense LAPACK on n_dofs^2). Error = relative L2 norm of the sensor
velocities over the output grid, ``|y - y_ref|_2 / |y_ref|_2`` (the rigid
velocity, -1 m/s then +1 m/s, is part of the signal and is exact for every
method).

Runs, each timed once after a warm-up outside the timed part:

- ``closed form`` with N elastic modes (``--n-modes``): ``setup`` =
  `ModalBasis.compute` (shift-invert Lanczos, the part a basis cache skips),
  ``run`` = `modalsuper.response.modal.observe` on the output grid;
- ``newmark``, ``hht`` (rho_inf 0.9), ``generalized-alpha`` (rho_inf 0.8) with
  ``--decimations`` steps per output sample (two decades by default):
  ``setup`` = factorisation, ``run`` = the time loop;
- ``central-difference`` (HRZ-lumped mass): the largest step is
  ``--cd-fraction`` of the stability limit (rounded down to a divisor of the
  output step), then the same two decades below it. Central difference
  integrates the *lumped* semi-discrete system, so its error against the
  consistent reference levels off at the lumping error; ``err_own`` is its
  error against the lumped system's own all-modes closed form.

Ratios, measured in the same run: ``x_cf_total`` is a direct run's total
time over that of the cheapest closed-form run (basis included) whose error
is at most the direct run's error; ``x_cf_run`` the same against the
closed-form response time alone (a cached basis). Blank when no closed-form
run is that accurate.

BLAS threads: ``OPENBLAS_NUM_THREADS=1`` by default (shared 2-core machine).
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import sys
import time


def _parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", default="10,2,2", help="hexahedra per axis nx,ny,nz (P2 bar)")
    ap.add_argument("--E", type=float, default=2.0e9, help="Young's modulus, Pa")
    ap.add_argument("--pulses", type=float, default=4.0,
                    help="record length in contact durations")
    ap.add_argument("--samples-per-pulse", type=int, default=20)
    ap.add_argument("--n-modes", type=int, nargs="+", default=[10, 20, 40, 80, 160, 320, 640])
    ap.add_argument("--decimations", type=int, nargs="+", default=[1, 3, 10, 32, 100],
                    help="steps per output sample of the implicit schemes")
    ap.add_argument("--cd-fraction", type=float, default=0.9)
    ap.add_argument("--methods", nargs="+",
                    default=["newmark", "hht", "generalized-alpha", "central-difference"])
    ap.add_argument("--backend", default=None, help="factorize_spd backend (default: its choice)")
    ap.add_argument("--blas-threads", type=int, default=1)
    ap.add_argument("--csv", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                  "bench_direct.csv"))
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", str(args.blas_threads))
    os.environ.setdefault("OMP_NUM_THREADS", str(args.blas_threads))
    os.environ.setdefault("MKL_NUM_THREADS", str(args.blas_threads))  # PARDISO reads it at its first call
    import types

    import numpy as np

    from modalsuper.response import direct as D
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.geometry.structured import box_mesh
    from modalsuper.loads import WallImpact
    from modalsuper.modal.basis import ModalBasis
    from modalsuper.response.modal import modal_response, observe
    from modalsuper.sensors import Sensor, SensorSet

    n = tuple(int(x) for x in args.n.split(","))
    body = box_mesh(1.0, 0.2, 0.2, n=n, order=2)
    body = body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0.0))
    model = FEModel.from_body(body, Material(E=args.E, nu=0.3, rho=1000.0))
    pts = [(0.1, 0.1, 0.2), (0.25, 0.0, 0.1), (0.5, 0.2, 0.1), (0.75, 0.05, 0.0),
           (0.9, 0.2, 0.2), (1.0, 0.1, 0.1)]
    ss = SensorSet.from_body(body, [Sensor(f"s{k}", point=p) for k, p in enumerate(pts)])
    load, v0 = WallImpact(speed=1.0).build(model)
    pulse = load.history.duration
    dt_out = pulse / args.samples_per_pulse
    n_out = int(round(args.pulses * args.samples_per_pulse))
    t_out = dt_out * np.arange(n_out + 1)

    print(f"# {platform.processor() or platform.machine()}, python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    t0 = time.perf_counter()
    ref_basis, _ = D.semi_discrete_basis(model)
    t_ref = time.perf_counter() - t0
    t0 = time.perf_counter()
    y_ref = modal_response(ref_basis, load, t_out, v0=v0, model=model,
                           derivatives=(1,)).project(ss, "velocity")
    t_ref_run = time.perf_counter() - t0
    lumped_basis, M_l = D.semi_discrete_basis(model, mass="lumped")
    y_ref_l = modal_response(lumped_basis, load, t_out, v0=v0, model=types.SimpleNamespace(M=M_l),
                             derivatives=(1,)).project(ss, "velocity")
    w_max = float(ref_basis.omega[-1])
    print(f"# P2 bar 1 x 0.2 x 0.2 m, n={n}, {model.n_dofs} DOFs, E={args.E:g} Pa; wall impact "
          f"1 m/s, half-sine {pulse * 1e3:.4g} ms; {ss.C.shape[0]} rows; {n_out + 1} samples "
          f"every {dt_out * 1e6:.4g} us; reference: dense eigh, all {ref_basis.n_modes} modes "
          f"({t_ref:.2f} s), f_max {w_max / (2 * np.pi):.5g} Hz")
    rows = [dict(method="closed form", param=f"all {ref_basis.n_modes} (dense eigh)", n_steps="",
                 dt_s="", omega_max_dt="", setup_s=t_ref, run_s=t_ref_run,
                 total_s=t_ref + t_ref_run, error=0.0,
                 err_own="", backend="reference")]
    print("# Tc = contact duration; lumped vs consistent semi-discrete system (all modes): "
          f"rel. L2 {np.linalg.norm(y_ref_l - y_ref) / np.linalg.norm(y_ref):.3e}")

    def err(y, ref=y_ref):
        return float(np.linalg.norm(y - ref) / np.linalg.norm(ref))

    # warm-up outside the timed parts: numba caches, interpolant, factorisation libraries
    b = ModalBasis.compute(model, n_modes=min(args.n_modes))
    observe(b, load, ss, 0.0, dt_out, n_out + 1, "velocity", v0=v0, model=model)
    D.integrate(model, load, dt_out, 3, C=ss, v0=v0, backend=args.backend)
    D.integrate(model, load, 0.5 * dt_out / 100, 3, C=ss, v0=v0, method="cd",
                check_stability=False)

    max_modes = model.n_dofs - 7
    for N in args.n_modes:
        if N > max_modes:
            continue
        t0 = time.perf_counter()
        basis = ModalBasis.compute(model, n_modes=N)
        t_setup = time.perf_counter() - t0
        t0 = time.perf_counter()
        obs = observe(basis, load, ss, 0.0, dt_out, n_out + 1, "velocity", v0=v0, model=model)
        t_run = time.perf_counter() - t0
        rows.append(dict(method="closed form", param=f"N={N}", n_steps="", dt_s="",
                         omega_max_dt="", setup_s=t_setup, run_s=t_run,
                         total_s=t_setup + t_run, error=err(obs.y), err_own="",
                         backend=basis.info["solver"]))
    cf = [r for r in rows if r["method"] == "closed form" and r["backend"] != "reference"]

    t_end = t_out[-1]
    for method in args.methods:
        if method == "central-difference":
            w_l = D.estimate_omega_max(model)
            m0 = int(np.ceil(dt_out / (args.cd_fraction * 2.0 / w_l)))
            decs = sorted({int(round(m0 * d / min(args.decimations)))
                           for d in args.decimations})
        else:
            decs = sorted(args.decimations)
        rho = {"hht": 0.9, "generalized-alpha": 0.8}.get(method)
        for m in decs:
            dt = dt_out / m
            n_steps = n_out * m
            r = D.integrate(model, load, dt, n_steps, method=method, rho_inf=rho, C=ss, v0=v0,
                            output_every=m, backend=args.backend)
            assert abs(r.t[-1] - t_end) <= 1e-9 * t_end
            e_own = err(r.y, y_ref_l) if method == "central-difference" else ""
            rows.append(dict(method=method if rho is None else f"{method} ({rho})",
                             param=f"dt=Tc/{m * args.samples_per_pulse}", n_steps=n_steps,
                             dt_s=dt, omega_max_dt=w_max * dt, setup_s=r.info["factorize_s"],
                             run_s=r.info["step_s"],
                             total_s=r.info["factorize_s"] + r.info["step_s"],
                             error=err(r.y), err_own=e_own, backend=r.info["backend"]))

    for r in rows:
        r["x_cf_total"] = r["x_cf_run"] = ""
        if r["method"] == "closed form":
            continue
        ok = [c for c in cf if c["error"] <= r["error"]]
        if ok:
            r["x_cf_total"] = r["total_s"] / min(c["total_s"] for c in ok)
            r["x_cf_run"] = r["total_s"] / min(c["run_s"] for c in ok)

    head = ("method", "param", "n_steps", "omega_max_dt", "setup_s", "run_s", "total_s",
            "error", "err_own", "x_cf_total", "x_cf_run", "backend")

    def fmt(v, h):
        if isinstance(v, float):
            if h in ("error", "err_own"):
                return f"{v:.2e}"
            if h.startswith("x_"):
                return f"{v:.3g}"
            return f"{v:.4g}"
        return str(v)

    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(fmt(r[h], h) for h in head) + " |")
    fields = ("n_dofs", "method", "param", "n_steps", "dt_s", "omega_max_dt", "setup_s",
              "run_s", "total_s", "error", "err_own", "x_cf_total", "x_cf_run", "backend")
    with open(args.csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({**r, "n_dofs": model.n_dofs})
    print(f"# written {args.csv}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
