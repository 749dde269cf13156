"""Run time against error from ``bench_direct.csv``: one log-log Pareto line per method.

Usage::

    python benchmarks/plot_pareto.py [--csv benchmarks/bench_direct.csv] [--out benchmarks/pareto_bar.png]

The closed form is drawn twice: with the eigen-solve in the run time ("total")
and with the modal basis from the cache ("response only").
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

from modalsuper.report.plot import save_figure


def _pareto(points):
    """The points no other point beats in both time and error, sorted by time."""
    pts = sorted(points)
    front, best = [], float("inf")
    for t, e in pts:
        if e < best:
            front.append((t, e))
            best = e
    return front


def main(argv=None) -> int:
    here = os.path.dirname(__file__)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", default=os.path.join(here, "bench_direct.csv"))
    ap.add_argument("--out", default=os.path.join(here, "pareto_bar.png"))
    ap.add_argument("--title", default="P2 bar")
    args = ap.parse_args(argv)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [r for r in csv.DictReader(open(args.csv)) if r["error"] and float(r["error"]) > 0
            and r["method"] != "reference"]
    series = {}
    for r in rows:
        m = r["method"]
        if m == "closed form":
            if r["total_s"] not in ("", "nan"):
                series.setdefault("closed form (total)", []).append((float(r["total_s"]), float(r["error"])))
            series.setdefault("closed form (response only)", []).append((float(r["run_s"]), float(r["error"])))
        else:
            series.setdefault(m.split(" (")[0], []).append((float(r["total_s"]), float(r["error"])))
    fig = Figure(figsize=(6, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for name, pts in series.items():
        front = _pareto(pts)
        ax.loglog([p[0] for p in front], [p[1] for p in front], "o-", label=name, ms=4)
    ax.set_xlabel("run time (s)")
    ax.set_ylabel("relative L2 error of sensor velocities")
    ax.set_title(f"{args.title}, {rows[0]['n_dofs']} DOFs: run time against error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    print(save_figure(fig, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
