"""The penalty-wall baseline: run time and errors over a grid of penalty factors and steps.

Usage::

    python benchmarks/bench_penalty_wall.py                       # the rods
    python benchmarks/bench_penalty_wall.py --horse               # and the coarse horse
    python benchmarks/bench_penalty_wall.py --rods 40,1,1 --stiffness 1 10 --csv out.csv

Cases
-----
- Saint-Venant rods: P2 boxes 1 x 0.1 x 0.1 m (``--rods``, hexahedra per axis),
  E = 1 MPa, nu = 0, rho = 1000 kg/m^3, end-on at 1 m/s, recorded over 1.5
  contact times. Errors against the analytic values: contact time 2 L / c0
  (63.2 ms), impulse 2 m v (20 N s), rebound v, energy after / before 1.
- ``--horse``: `horse(h=0.15, order=2)` free, E = 1 MPa, nu = 0.3, nose first
  (normal (1, 0, 0): the nose points to -x) at 0.1 m/s, HRZ-lumped only. No
  analytic values: the contact time, impulse / (m v), rebound / v and the
  energy ratio are reported as they are.

Grid: penalty factor alpha (``--stiffness``, ``k_i = alpha m_i omega_K^2``) times
step (``--resolutions``, the default step's ``omega_p dt``), for the lumped
(explicit, numba kernel) and the consistent mass (one factorisation, one solve
per step). Every run is timed once after a warm-up outside the timed part
(numba compilation, the factorisation library's first call); ``setup_s`` is
the stability estimate and assembly of the gap operator, ``run_s`` the time
loop.

Output: the CSV (default ``benchmarks/bench_penalty_wall.csv``), its first
line ``# machine: ...`` (read it with ``pandas.read_csv(path, comment="#")``).
One BLAS thread.

`run_penalty(model, wall, t_end, ...)` is the entry point a comparison with the
modal contact calls (it takes a `modalsuper.contact.RigidWall` as well).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
import warnings

for _v in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import machine  # noqa: E402

from modalsuper.fem import FEModel, Material  # noqa: E402
from modalsuper.geometry import box_mesh, horse  # noqa: E402
from modalsuper.response.penalty_wall import (DEFAULT_RESOLUTION, PenaltyWall,  # noqa: E402
                                              integrate_penalty_wall)

E, RHO = 1.0e6, 1000.0


def run_penalty(model, wall, t_end, *, stiffness=None, resolution=DEFAULT_RESOLUTION,
                mass="lumped", observe=None, save_every=1, dt=None):
    """One penalty-wall run, timed: the baseline a modal-contact comparison calls.

    Parameters
    ----------
    model : FEModel
    wall : PenaltyWall or RigidWall
        Anything with ``speed``, ``normal`` and ``gap`` (a
        `modalsuper.contact.RigidWall` is turned into a `PenaltyWall` with
        `stiffness`); a `PenaltyWall` is used as is unless `stiffness` is given.
    t_end : float
        Record length, s.
    stiffness : float, optional
        Penalty factor alpha (default: the wall's, or `DEFAULT_STIFFNESS`).
    resolution, mass, observe, save_every, dt
        As in `integrate_penalty_wall`.

    Returns
    -------
    result : PenaltyWallResult
    seconds : float
        Wall-clock time of the call (setup and time loop), s.
    """
    if not isinstance(wall, PenaltyWall) or stiffness is not None:
        base = wall.stiffness if isinstance(wall, PenaltyWall) and stiffness is None else stiffness
        wall = PenaltyWall(wall.speed, normal=tuple(np.asarray(wall.normal, float)),
                           gap=wall.gap, stiffness=base)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "still in contact": reported in the row
        r = integrate_penalty_wall(model, wall, t_end, dt=dt, resolution=resolution, mass=mass,
                                   observe=observe, save_every=save_every)
    return r, time.perf_counter() - t0


def _row(case, model, r, seconds, *, speed, t_ref=None, impulse_ref=None):
    mass_kg = r.info["mass_kg"]
    row = dict(case=case, n_dofs=model.n_dofs, mass=r.info["mass"],
               stiffness=r.wall.stiffness, omega_p_dt=round(r.info["omega_p_dt"], 4),
               dt_s=r.dt, n_steps=r.n_steps, setup_s=r.info["setup_s"], run_s=r.info["step_s"],
               total_s=seconds, contact_time_s=r.contact_time,
               contact_time_err="" if t_ref is None else r.contact_time / t_ref - 1,
               impulse_Ns=r.impulse,
               impulse_err="" if impulse_ref is None else r.impulse / impulse_ref - 1,
               impulse_over_mv=r.impulse / (mass_kg * speed),
               rebound_over_v=r.rebound_speed / speed, energy_ratio_m1=r.energy_ratio - 1,
               max_penetration_m=r.max_penetration, n_episodes=len(r.episodes),
               still_in_contact=bool(r.episodes and np.isnan(r.episodes[-1].t_end)))
    return row


def _print(row):
    f = lambda x: "" if x == "" else f"{x:+.2e}"  # noqa: E731
    print(f"{row['case']:>10} {row['mass']:>10} alpha={row['stiffness']:<6g} "
          f"wp*dt={row['omega_p_dt']:<6g} steps={row['n_steps']:>7} {row['total_s']:7.2f} s  "
          f"T {row['contact_time_s'] * 1e3:7.2f} ms ({f(row['contact_time_err'])})  "
          f"I/mv {row['impulse_over_mv']:.4f} ({f(row['impulse_err'])})  "
          f"reb {row['rebound_over_v']:.4f}  E-1 {row['energy_ratio_m1']:+.1e}  "
          f"pen {row['max_penetration_m']:.1e}  ep {row['n_episodes']}", flush=True)


def _write(rows, path, line):
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        fh.write(f"# machine: {line}\n")
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rods", nargs="*", default=["40,1,1", "20,2,2"],
                    help="hexahedra per axis of each P2 rod")
    ap.add_argument("--stiffness", type=float, nargs="+", default=[0.1, 1.0, 10.0, 100.0])
    ap.add_argument("--resolutions", type=float, nargs="+", default=[0.8, 0.4, 0.2])
    ap.add_argument("--masses", nargs="+", default=["lumped", "consistent"])
    ap.add_argument("--horse", action="store_true", help="also the coarse free horse")
    ap.add_argument("--horse-stiffness", type=float, nargs="+", default=[0.1, 1.0])
    ap.add_argument("--horse-t-end", type=float, default=0.6,
                    help="s (the first episode of the nose ends near 0.5 s)")
    ap.add_argument("--csv", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                  "bench_penalty_wall.csv"))
    args = ap.parse_args(argv)
    line = machine() + " | threads 1"
    print(line, flush=True)
    rows = []
    speed = 1.0
    c0 = np.sqrt(E / RHO)
    t_ref = 2.0 / c0
    for spec in args.rods:
        n = tuple(int(x) for x in spec.split(","))
        model = FEModel.from_body(box_mesh(1.0, 0.1, 0.1, n=n, order=2), Material(E, 0.0, RHO))
        case = "rod " + "x".join(map(str, n))
        for mass in args.masses:
            run_penalty(model, PenaltyWall(speed), 0.002, mass=mass)  # warm-up
            for alpha in args.stiffness:
                for res in args.resolutions:
                    r, s = run_penalty(model, PenaltyWall(speed, stiffness=alpha), 1.5 * t_ref,
                                       resolution=res, mass=mass)
                    rows.append(_row(case, model, r, s, speed=speed, t_ref=t_ref,
                                     impulse_ref=2 * model.total_mass * speed))
                    _print(rows[-1])
        _write(rows, args.csv, line)
    if args.horse:
        model = FEModel.from_body(horse(h=0.15, order=2), Material(E, 0.3, RHO))
        v = 0.1
        for alpha in args.horse_stiffness:
            r, s = run_penalty(model, PenaltyWall(v, stiffness=alpha), args.horse_t_end,
                               save_every=100)
            rows.append(_row("horse", model, r, s, speed=v))
            _print(rows[-1])
            _write(rows, args.csv, line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
