"""The modal contact against the penalty wall on the full FE system: run time against error.

One P2 rod (1 x 0.1 x 0.1 m, nu = 0, E = 1 MPa, rho = 1000 kg/m^3) hits a rigid
wall end-on at 0.1 m/s. Two independent solutions of the same FE model:

- ``modal``: `solve_contact` with N elastic modes plus the residual flexibility,
  contact step h (the eigen-solve is timed apart: it is paid once per body);
- ``penalty``: `integrate_penalty_wall`, explicit central difference on all
  DOFs with nodal penalty springs k = alpha m_i omega_K^2, lumped (HRZ) or
  consistent mass.

Errors are measured against the Saint-Venant values (contact time 2 L / c0,
impulse 2 m v, rebound v, energy ratio 1) and, for the sensor, against the
reference run (penalty, consistent mass, the stiffest wall and finest step of
the grid): the RMS over t in [1.2, 2] * 2 L / c0 (after the contact) of the
difference of the far end's x velocity, relative to v.

    python benchmarks/bench_contact_vs_penalty.py [--cells 20 2 2] [--quick]

Writes ``bench_contact_vs_penalty.csv`` and ``contact_vs_penalty.png`` beside this file.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from _common import machine, write_csv
from bench_penalty_wall import run_penalty

import modalsuper as ms
from modalsuper.contact import RigidWall, solve_contact
from modalsuper.response.penalty_wall import PenaltyWall

E, NU, RHO, L, V = 1.0e6, 0.0, 1000.0, 1.0, 0.1
HERE = Path(__file__).resolve().parent


def _far_end_row(model):
    far = int(np.argmin(np.linalg.norm(model.body.points - [L, 0.05, 0.05], axis=1)))
    C = np.zeros((1, model.n_dofs))
    C[0, 3 * far] = 1.0
    return C


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cells", type=int, nargs=3, default=(20, 2, 2))
    p.add_argument("--quick", action="store_true", help="a smaller grid")
    args = p.parse_args(argv)
    print(machine(), "| load average", os.getloadavg())
    body = ms.box_mesh(L, 0.1, 0.1, n=tuple(args.cells), order=2)
    model = ms.FEModel.from_body(body, ms.Material(E=E, nu=NU, rho=RHO))
    m, c0 = model.total_mass, np.sqrt(E / RHO)
    tc = 2 * L / c0
    C = _far_end_row(model)
    Ns = (10, 40) if args.quick else (10, 20, 40, 80)
    divs = (200, 800) if args.quick else (200, 400, 800)
    alphas = (0.1, 1.0) if args.quick else (0.1, 1.0, 10.0)
    res_grid = (0.4,) if args.quick else (0.4, 0.2)

    # the reference: penalty, consistent mass, stiffest wall, finest step
    ref, ref_s = run_penalty(model, PenaltyWall(V, stiffness=max(alphas)), 2.0 * tc,
                             mass="consistent", resolution=min(res_grid) / 2, observe=C)
    win = (ref.t >= 1.2 * tc) & (ref.t <= 2.0 * tc)
    t_win, v_ref = ref.t[win], ref.velocity[0, win]
    print(f"reference run {ref_s:.1f} s: far-end RMS velocity {np.sqrt(np.mean(v_ref**2)):.6g} "
          f"m/s over [{t_win[0]:.4g}, {t_win[-1]:.4g}] s")

    def errors(duration, impulse, rebound, energy_ratio, v_sensor):
        return dict(err_time=duration / tc - 1, err_impulse=impulse / (2 * m * V) - 1,
                    err_rebound=rebound / V - 1, err_energy=energy_ratio - 1,
                    err_sensor=float(np.sqrt(np.mean((v_sensor - v_ref) ** 2)) / V))

    rows = []
    t0 = time.perf_counter()
    basis = ms.ModalBasis.compute(model, n_modes=max(Ns))
    t_basis = time.perf_counter() - t0
    for N in Ns:
        b = basis.truncated(N)
        for div in divs:
            t0 = time.perf_counter()
            hit = solve_contact(b, RigidWall(V, dt=tc / div), model, cache=False)
            v_s = ms.modal_response(b, hit.load, t_win, v0=hit.v0, model=model,
                                    derivatives=(1,)).project(C, "velocity")[0]
            secs = time.perf_counter() - t0
            ep = hit.episodes[0]
            rows.append(dict(method="modal", variant=f"N={N}", setting=f"h=tc/{div}",
                             seconds=round(secs, 4), basis_s=round(t_basis, 3),
                             n_episodes=len(hit.episodes),
                             **errors(hit.episodes[-1].t_end - ep.t_start, hit.impulse,
                                      hit.rebound_velocity[0],
                                      hit.energy_after / hit.energy_before, v_s)))
            print(rows[-1])
    for mass in ("consistent", "lumped"):
        for a in alphas:
            for res in res_grid:
                r, secs = run_penalty(model, PenaltyWall(V, stiffness=a), 2.0 * tc, mass=mass,
                                      resolution=res, observe=C)
                rows.append(dict(method="penalty", variant=f"{mass}", setting=f"alpha={a:g}, "
                                 f"omega_p dt={res:g}", seconds=round(secs, 4), basis_s=0.0,
                                 n_episodes=len(r.episodes),
                                 **errors(r.contact_time, r.impulse, r.rebound_speed,
                                          r.energy_ratio, np.interp(t_win, r.t, r.velocity[0]))))
                print(rows[-1])
    write_csv(rows, HERE / "bench_contact_vs_penalty.csv")
    _figure(rows, HERE / "contact_vs_penalty.png", model.n_dofs)
    return 0


def _figure(rows, path, n_dofs):
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        print("matplotlib not installed: no figure")
        return
    fig = Figure(figsize=(10, 4), layout="constrained")
    FigureCanvasAgg(fig)
    for ax, key, label in zip(fig.subplots(1, 2), ("err_rebound", "err_sensor"),
                              ("|rebound / v - 1|", "RMS far-end velocity error / v")):
        for method, marker in (("modal", "o"), ("penalty", "s")):
            for variant in sorted({r["variant"] for r in rows if r["method"] == method}):
                sel = [r for r in rows if r["method"] == method and r["variant"] == variant]
                ax.loglog([r["seconds"] for r in sel],
                          [max(abs(r[key]), 1e-8) for r in sel], marker, ls="",
                          label=f"{method} {variant}")
        ax.set_xlabel("run time (s), one core of 2, shared")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    fig.axes[0].legend(fontsize="x-small", ncol=2)
    fig.suptitle(f"rod end-on at 0.1 m/s, P2, {n_dofs} DOFs: modal contact against penalty wall")
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")


if __name__ == "__main__":
    raise SystemExit(main())
