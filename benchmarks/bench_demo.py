"""The demo as a new user runs it: cold, second run and ``--quick``, stage by stage.

Each run is ``python -m modalsuper demo [--quick] --out TMP --quiet`` in a subprocess; the
wall time of the process (interpreter start and imports included) is recorded with the stage
timings of its ``summary.json`` (``timings_s``: the writes at the top level, and each variant's
``body``, ``assemble``, ``modes``, ``contact``, ``response``, ``tumbling``, ``spectra``, ``conservation``,
``export``, summed over the two variants), and the load average of the machine before the run.

Sequence: with ``--cold`` first one run with empty caches (a fresh ``MODALSUPER_CACHE_DIR`` and
``NUMBA_CACHE_DIR``: meshing, eigen-solves and numba compilation included), else one untimed
warm-up run; then ``--runs`` second runs of the full demo on those caches; then one ``--quick``
warm-up (its 30-mode bases are other cache entries) and ``--runs`` quick runs.

    python benchmarks/bench_demo.py [--runs 3] [--cold] [--figures]

``--figures`` also times the figure stage alone in this process (the demo's figure list drawn
with and without reusing one figure per kind, `modalsuper.report.plot.save_figures`), on one
``--quick`` run, repeated ``--runs`` times.

Prints a table and writes ``RESULTS_demo.md`` and ``bench_demo.csv`` beside this file; the
``## Notes`` section of an existing ``RESULTS_demo.md`` is kept.

Targets (issue 15): second run <= 15 s, ``--quick`` <= 8 s, cold <= 60 s, figures <= 4 s, on
2 cores. Times on a shared machine carry the load of the other jobs: compare runs made together
and read the load column.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

from _common import machine

HERE = Path(__file__).resolve().parent
#: Targets of issue 15, s: (run kind, quantity) -> limit.
TARGETS = {("cold", "wall"): 60.0, ("second", "wall"): 15.0, ("quick", "wall"): 8.0,
           ("second", "write_figures"): 4.0, ("quick", "write_figures"): 4.0}
#: Stage columns, in pipeline order (each variant's, summed), then the writes.
STAGES = ("body", "assemble", "modes", "contact", "response", "tumbling", "spectra",
          "conservation", "export")
WRITES = ("write_vtu", "write_h5", "write_motion", "write_figures", "write_figures_span",
          "write_figures_wait",
          "variant_worker_wait", "run", "write")


def run_demo(kind, quick, env, out_root):
    """One demo run in a subprocess: a row of timings (s)."""
    out = Path(tempfile.mkdtemp(dir=out_root, prefix=f"{kind}-"))
    cmd = [sys.executable, "-m", "modalsuper", "demo", "--out", str(out), "--quiet"]
    if quick:
        cmd.insert(4, "--quick")
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    # cwd outside the repository: `python -m` puts the cwd first on sys.path, ahead of PYTHONPATH
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=out_root)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    s = json.loads((out / "summary.json").read_text())
    row = dict(kind=kind, wall=wall, total=s["timings_s"]["total"])
    for st in STAGES:
        row[st] = sum(v["timings_s"].get(st, 0.0) for v in s["variants"].values())
    for k, v in s["timings_s"].items():      # the writes, and any stage added later
        if k != "total" and isinstance(v, (int, float)):
            row[k] = v
    # interpreter, imports, argument checks, the manifest: the process's wall time less that
    # of run_and_write_demo (`run`; the variants run side by side, so `total` sums more)
    row["startup"] = wall - s["timings_s"].get("run", row["total"])
    row["cache_hit"] = all(v.get("basis_cache_hit") for v in s["variants"].values())
    row["load1"] = load
    return row


def figure_rows(runs, cache_dir):
    """The figure stage alone: the demo's figures with and without figure reuse."""
    os.environ["MODALSUPER_CACHE_DIR"] = str(cache_dir)
    from modalsuper.report import plot
    from modalsuper.report.figure_pool import start_figures
    from modalsuper.workflows import demo, demo_output

    res = demo.run_demo(demo.QUICK)
    tasks = demo_output._figure_tasks(res, plot)       # the demo's own figure list
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        plot.save_figures(tasks[:1], tmp)       # imports and fonts outside the timed part
        for i in range(runs):
            for reuse in (True, False):
                load = os.getloadavg()[0]
                w0, c0 = time.perf_counter(), time.process_time()
                written, _ = plot.save_figures(tasks, tmp, reuse=reuse)
                rows.append(dict(kind=f"figures reuse={reuse}", n=len(written),
                                 wall=time.perf_counter() - w0, cpu=time.process_time() - c0,
                                 load1=load))
            # the demo's way: forked workers (`figure_pool`), each reusing its figures
            load = os.getloadavg()[0]
            w0 = time.perf_counter()
            written, _ = start_figures(tasks, tmp, workers=2).wait()
            rows.append(dict(kind="figures 2 workers", n=len(written),
                             wall=time.perf_counter() - w0, load1=load))
    return rows


def write_rows(rows, path):
    """CSV of rows with differing keys (the union of the keys, blanks where missing)."""
    import csv

    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, restval="")
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


def _fmt(x):
    return f"{x:.2f}" if isinstance(x, float) else str(x)


def table(rows, cols):
    """A Markdown table of `rows` over `cols`."""
    out = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    out += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in rows]
    return out


def ranges(rows):
    """Per run kind and quantity: (min, median, max) over the runs."""
    out = {}
    for kind in dict.fromkeys(r["kind"] for r in rows):
        sel = [r for r in rows if r["kind"] == kind]
        for q in ("wall", "total", *STAGES, *WRITES, "startup"):
            vals = [r[q] for r in sel if q in r]
            if vals:
                out[kind, q] = (min(vals), statistics.median(vals), max(vals))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=3, help="second runs and quick runs (default 3)")
    p.add_argument("--cold", action="store_true", help="start with empty caches (one cold run)")
    p.add_argument("--figures", action="store_true", help="also time the figure stage alone")
    args = p.parse_args(argv)
    import modalsuper

    head = (f"{machine()} | modalsuper from {Path(modalsuper.__file__).parent} | load average "
            f"at start {tuple(round(x, 2) for x in os.getloadavg())}")
    print(head)
    work = Path(tempfile.mkdtemp(prefix="bench_demo-"))
    env = dict(os.environ)
    if args.cold:
        env["MODALSUPER_CACHE_DIR"] = str(work / "cache")
        env["NUMBA_CACHE_DIR"] = str(work / "numba")
    else:
        env.setdefault("MODALSUPER_CACHE_DIR", str(work / "cache"))
    plan = [("cold" if args.cold else "warm-up", False)] + [("second", False)] * args.runs
    plan += [("quick warm-up", True)] + [("quick", True)] * args.runs
    rows, failure = [], None
    for kind, quick in plan:
        try:
            rows.append(run_demo(kind, quick, env, work))
        except SystemExit as exc:             # keep what was measured, say what failed
            failure = str(exc)
            print(failure, file=sys.stderr)
            break
        r = rows[-1]
        print(f"{kind:14s} wall {r['wall']:6.1f} s  total {r['total']:6.1f} s  figures "
              f"{r.get('write_figures', float('nan')):5.1f} s (span "
              f"{r.get('write_figures_span', float('nan')):4.1f} s)  load {r['load1']:.1f}",
              flush=True)
    fig_rows = (figure_rows(args.runs, env["MODALSUPER_CACHE_DIR"])
                if args.figures and failure is None else [])

    cols = ["kind", "wall", "total", "startup", *STAGES, *[w for w in WRITES if w != "write"],
            *sorted({k for r in rows for k in r} - {"kind", "wall", "total", "startup",
                                                     "cache_hit", "load1", *STAGES, *WRITES}),
            "load1"]
    lines = table(rows, cols)
    rng = ranges([r for r in rows if "warm-up" not in r["kind"]])
    summary = ["| run | quantity | min | median | max | target | met |", "|---|---|---|---|---|---|---|"]
    for (kind, q), (lo, med, hi) in rng.items():
        lim = TARGETS.get((kind, q))
        if lim is not None or q in ("wall", "write_figures", "write_figures_span"):
            summary.append(f"| {kind} | {q} | {lo:.2f} | {med:.2f} | {hi:.2f} | "
                           f"{'' if lim is None else f'<= {lim:g}'} | "
                           f"{'' if lim is None else ('yes' if med <= lim else 'no')} |")
    shares = []
    for kind in ("second", "quick"):
        if (kind, "total") in rng:
            tot = rng[kind, "total"][1]
            work = (*STAGES, "write_vtu", "write_h5", "write_motion", "write_figures")
            parts = {q: rng[kind, q][1] for q in work if (kind, q) in rng}
            top = sorted(parts.items(), key=lambda kv: -kv[1])[:5]
            shares.append(f"- {kind} (median total {tot:.1f} s): " + ", ".join(
                f"{q} {v:.2f} s ({100 * v / tot:.0f} %)" for q, v in top))
    print("\n".join(lines + [""] + summary + [""] + shares))
    if fig_rows:
        print("\n".join(table(fig_rows, ["kind", "n", "wall", "cpu", "load1"])))

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE,
                            capture_output=True, text=True).stdout.strip()
    res = HERE / "RESULTS_demo.md"
    notes = ""
    if res.exists() and "\n## Notes" in res.read_text():
        notes = res.read_text()[res.read_text().index("\n## Notes"):]
    cmd = "python benchmarks/bench_demo.py " + " ".join(argv if argv is not None else sys.argv[1:])
    md = ["# `modalsuper demo`: run times by stage", "",
          f"Measured {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC at commit {commit} with "
          f"`{cmd.strip()}`.", "", head, "",
          "Seconds. `wall`: the whole process (start-up and imports included); `run`: the wall "
          "time of `run_and_write_demo` (`startup` is `wall - run`); `total`: the sum of the "
          "stages in summary.json, both processes (the two variants run side by side, so it is "
          "more than `run`); stages summed over the two variants; `write_figures`: the figures' "
          "drawing time summed over the processes that draw them, `write_figures_span`: the "
          "wall time during which figures were being drawn (each variant's figure job from "
          "its first figure begun to its last written, and the union of the two; they are "
          "drawn beside the rest of the run), `write_figures_wait`: what the main process "
          "waited for them "
          "at the end; `load1`: the machine's "
          "1-minute load average before the run (2 cores; above 2 the run shared them).",
          "", *lines, "", *([f"Stopped early: {failure.splitlines()[0]}", ""] if failure else []),
          "## Ranges and targets (warm-ups left out)", "", *summary, "",
          "Largest stages (medians):", "", *shares, ""]
    if fig_rows:
        md += ["## The figure stage alone (in-process, the demo's --quick figures)", "",
               *table(fig_rows, ["kind", "n", "wall", "cpu", "load1"]), ""]
    res.write_text("\n".join(md) + notes.rstrip("\n") + "\n")
    write_rows(rows + fig_rows, HERE / "bench_demo.csv")
    print(f"wrote {res}")


if __name__ == "__main__":
    main()
