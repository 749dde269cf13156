"""``modalsuper demo [--out DIR] [--quick] [--wall contact|pulse] [--quiet]``: the paper's
horse-wall experiment."""

from __future__ import annotations

import time
from pathlib import Path

from ._progress import add_progress_options, progress_printer


def add_parser(sub):
    p = sub.add_parser("demo", help="the paper's experiment: the horse hits a wall (two variants)",
                       description="The elastic horse hits a rigid wall at 0.1 m/s, with the "
                                   "rigid block free along x (constrained) and without it "
                                   "(free); six velocity sensors, spectra matched to the modes, "
                                   "conservation. Writes DIR/report.md, report.html, "
                                   "summary.json, results.h5, body.vtu, body_free.vtu and "
                                   "figures/ (when matplotlib and modalsuper.report.plot work).")
    p.add_argument("--out", type=Path, default=Path("demo-out"), metavar="DIR",
                   help="output folder (default: demo-out)")
    p.add_argument("--quick", action="store_true",
                   help="30 modes and a record of at most 120 s (default: 100 modes, 600 s)")
    p.add_argument("--wall", choices=("contact", "pulse"), default="contact",
                   help="contact: the rigid wall as a unilateral contact, force found by the "
                        "solver (default); pulse: the prescribed pulse (1 + e) m v, for "
                        "comparison (it does work a rigid wall never does)")
    p.add_argument("--frame", choices=("floating-decoupled", "floating", "floating-coupled"),
                   default="floating-decoupled",
                   help="the free horse's flights: the decoupled closed form (default), the "
                        "coupled model where each flight's estimate asks for it (floating), or "
                        "on every flight (floating-coupled); the coupled model is slower")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the basis cache")
    p.add_argument("--no-figures", action="store_true", help="do not draw figures")
    add_progress_options(p)
    p.set_defaults(func=run)
    return p


def _print_table(name, s, table):
    print(f"\n{name}: dim H0 = {s['n_rigid']} ({', '.join(s['rigid_labels'])}), "
          f"{len(s['freq_hz'])} elastic modes")
    print(f"{'mode':>6} {'freq_hz':>12} {'eff_x':>8} {'eff_y':>8} {'eff_z':>8}")
    for lab in s["rigid_labels"]:
        print(f"{'H0-' + lab:>6} {0.0:12.6g}")
    for r in table[:100]:
        print(f"{int(r['mode']):6d} {r['freq_hz']:12.6g} {r['x']:8.3g} {r['y']:8.3g} "
              f"{r['z']:8.3g}")


def run(args) -> int:
    from dataclasses import replace

    from ..report.output import check_run_output
    from ..workflows.demo import DEFAULT, QUICK, VARIANTS
    from ..workflows.demo_output import run_and_write_demo

    check_run_output(args.out)  # a folder that cannot take the output: before any heavy work
    say = progress_printer(args)
    config = replace(QUICK if args.quick else DEFAULT, wall=args.wall, frame=args.frame)
    t0 = time.perf_counter()
    runs, summary = run_and_write_demo(config, args.out, cache=not args.no_cache,
                                       figures=not args.no_figures, progress=say)
    wall = time.perf_counter() - t0
    if not args.quiet:
        for v in VARIANTS:
            s = summary["variants"][v]
            _print_table(v, s, runs[v].table)
        for v in VARIANTS:
            s = summary["variants"][v]
            r, c = s["record"], s["conservation"]
            print(f"\n{v}: fs {r['fs']:g} Hz, T {r['t_spectrum']:.4g} s after the pulse, "
                  f"resolution {r['resolution_hz']:.3g} Hz; energy drift "
                  f"{c['energy_rel_drift']:.2e}, momentum error {c['momentum_rel_error']:.2e}")
            for name, se in s["sensors"].items():
                matched = sorted({m for m in se["matched_modes"] if m is not None})
                rec = "n/a" if se["recall"] is None else f"{se['recall']:.2f}"
                pre = "n/a" if se["precision"] is None else f"{se['precision']:.2f}"
                print(f"  {name:13s} {len(se['peaks_hz']):3d} peaks; modes {matched}; "
                      f"precision {pre} recall {rec}")
        if summary.get("figures_note"):
            print(f"\nfigures: {summary['figures_note']}")
        print(f"\nwrote {args.out}/ (report.md, report.html, summary.json, results.h5, "
              f"body.vtu, body_free.vtu, run.json) in {wall:.1f} s")
    return 0
