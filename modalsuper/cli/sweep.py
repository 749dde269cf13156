"""``modalsuper sweep SCENE --set KEY=V1,V2 ... --out DIR``: a scene over a grid of values, on Dask."""

from __future__ import annotations

from pathlib import Path

from ._progress import add_progress_options, progress_printer

#: Exit code of a sweep that ran to the end with at least one failed point (see sweep.csv).
EXIT_POINTS_FAILED = 3


def add_parser(sub):
    p = sub.add_parser(
        "sweep", help="run a scene over the Cartesian product of parameter values (Dask)",
        description="Run a scene once per combination of the --set values, on a Dask "
                    "LocalCluster (or the scheduler at --scheduler): DIR/point-NNNN/ holds "
                    "each point's scene.toml, results.h5, CSVs and run.json, as 'modalsuper "
                    "run' writes them; DIR/sweep.csv one row per point. The modal basis is "
                    "computed once per distinct body and material (a uniform change of E and "
                    "rho only rescales it); a failed point is a row with its error, and the exit "
                    "code is then 3. Needs the 'distributed' extra.")
    p.add_argument("scene", metavar="SCENE",
                   help="a scene file (TOML) or a built-in scene: horse-wall, horse-wall-free, "
                        "bar-tap")
    p.add_argument("--set", dest="assignments", action="append", required=True,
                   metavar="KEY=V1,V2,...",
                   help="a scene key (table.key, e.g. load.speed, material.E) and its values; "
                        "repeat for more keys (the grid is their Cartesian product)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a Dask scheduler address (tcp://host:8786); default a LocalCluster")
    p.add_argument("--workers", type=int, default=2,
                   help="workers of the LocalCluster (default 2, one thread each)")
    add_progress_options(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..workflows.sweep import run_sweep

    say = progress_printer(args)
    result = run_sweep(args.scene, args.assignments, args.out, scheduler=args.scheduler,
                       n_workers=args.workers, progress=say)
    if not args.quiet:
        print(f"{len(result.rows)} point(s), {result.n_failed} failed; wrote {result.csv}")
    # 1 is a bug's exit code and 2 a user error's (docs/errors.md): a sweep that ran but has
    # failed points says so with its own code
    return 0 if result.n_failed == 0 else EXIT_POINTS_FAILED
