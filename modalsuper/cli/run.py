"""``modalsuper run SCENE.toml --out DIR``: run a scene, write results.h5 and CSVs."""

from __future__ import annotations

from pathlib import Path

from ._progress import add_progress_options, progress_printer


def add_parser(sub):
    p = sub.add_parser("run", help="run a scene file (TOML) and write its results",
                       description="Run a scene: body, material, modes, load, time window and "
                                   "sensors from a TOML file; write DIR/results.h5, one CSV "
                                   "per sensor (t,x,y,z) and DIR/run.json (the manifest, "
                                   "written last).")
    p.add_argument("scene", metavar="SCENE",
                   help="a scene file (TOML) or a built-in scene: horse-wall, horse-wall-free, bar-tap")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the basis cache")
    p.add_argument("--merge-nodes", action="store_true",
                   help="merge coincident nodes of the scene's mesh file (an unmerged export) "
                        "instead of refusing it; the same as [body] merge_nodes = true")
    add_progress_options(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..workflows.run import check_run, run_scene, write_results
    from ..workflows.scene import Scene, resolve_scene

    say = progress_printer(args)
    scene = Scene.from_toml(resolve_scene(args.scene))     # errors: one line, exit 2 (main)
    if args.merge_nodes:
        scene = scene.with_merge_nodes()
    check_run(scene, args.out)                             # --out, sizes: before any meshing
    result = run_scene(scene, cache=not args.no_cache, progress=say)
    if result is None:                                     # an MPI rank other than 0: done
        return 0
    path = write_results(result, args.out)
    if not args.quiet:
        tr = result.truncation
        print(f"modes used {result.modes_used.size} (skipped: {result.n_skipped_negligible} "
              f"negligible, {result.n_skipped_cutoff} above f_cut); highest kept "
              f"{tr['f_max_kept_hz']:.4g} Hz; load participation omitted "
              f"{tr['load_participation_omitted']:.3g}")
        print("timings " + "  ".join(f"{k} {v:.2f}s" for k, v in result.timings_s.items()))
        print(f"wrote {path}, {sum(len(s.names) for s in result.signals.values())} CSV file(s) "
              f"and {path.parent / 'run.json'}")
    return 0
