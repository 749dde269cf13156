"""The contact stage of the demo's horse: its cost, with the flexibility cold and cached.

For each variant (the x-only block and the free horse, ``h = 0.15`` P2,
``--n-modes`` elastic modes, the demo's approach at 0.1 m/s), the basis is
read from the cache first (warm-up, outside the timed part), then
`solve_contact` runs ``--repeat`` times with an empty contact cache (the
inertia-relief factorisation included) and ``--repeat`` times with the
flexibility cached. The rows give each stage's time (the solver's own
``timings_s``) and the physics (energy ratio, episodes, candidates), so a
speed change that costs accuracy shows in the same row.

    python benchmarks/bench_contact.py [--n-modes 100] [--repeat 3] [--t-end 600]

Writes ``bench_contact.csv`` beside this file.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import machine, write_csv

import modalsuper as ms
from modalsuper.contact import RigidWall, solve_contact


def _model(variant, h):
    if variant == "constrained":
        body = ms.horse(h=h, order=2, insert=ms.DEFAULT_INSERT_BOX)
        return ms.FEModel.from_body(body, ms.Material(E=1e6, nu=0.3, rho=1000.0),
                                    constraint=ms.RigidInsert("insert", free=("x",)))
    return ms.FEModel.from_body(ms.horse(h=h, order=2), ms.Material(E=1e6, nu=0.3, rho=1000.0))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, default=0.15)
    p.add_argument("--n-modes", type=int, default=100)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--t-end", type=float, default=600.0)
    args = p.parse_args(argv)
    print(machine(), "| load average", os.getloadavg())
    rows = []
    for variant in ("constrained", "free"):
        model = _model(variant, args.h)
        basis = ms.get_basis(model, n_modes=args.n_modes)
        solve_contact(basis, RigidWall(0.1), model, t_end=args.t_end, cache=False)  # warm-up
        for cached in (False, True):
            with tempfile.TemporaryDirectory() as tmp:
                if cached:
                    solve_contact(basis, RigidWall(0.1), model, t_end=args.t_end, cache_dir=tmp)
                for k in range(args.repeat):
                    t0 = time.perf_counter()
                    res = solve_contact(basis, RigidWall(0.1), model, t_end=args.t_end,
                                        cache=cached, cache_dir=tmp)
                    wall = time.perf_counter() - t0
                    tm = res.info["timings_s"]
                    rows.append(dict(
                        variant=variant, n_dofs=model.n_dofs, n_modes=basis.n_modes,
                        flexibility="cached" if cached else "computed", run=k,
                        total_s=round(wall, 4),
                        flexibility_s=round(tm.get("residual_flexibility", 0.0), 4),
                        contact_setup_s=round(tm.get("contact_setup", 0.0), 4),
                        stepping_s=round(tm.get("stepping", 0.0), 4),
                        n_steps=res.info["n_steps"], n_candidates=int(res.nodes.size),
                        n_episodes=len(res.episodes),
                        energy_ratio=res.energy_after / res.energy_before,
                        stability=res.stability, load_1min=round(os.getloadavg()[0], 2)))
                    print(rows[-1])
    write_csv(rows, Path(__file__).with_name("bench_contact.csv"))
    for variant in ("constrained", "free"):
        for mode in ("computed", "cached"):
            t = [r["total_s"] for r in rows if r["variant"] == variant and r["flexibility"] == mode]
            print(f"{variant:12s} flexibility {mode:8s}: {min(t):.2f}-{max(t):.2f} s "
                  f"over {len(t)} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
