"""The tumbling horse's re-contacts (issue 14): their cost and their work, before and after.

The demo's free horse (``--quick`` sizes: h = 0.15 P2, 30 modes, 0.1 m/s) is
built as `modalsuper.workflows.demo` builds it, its first contact solved, and
`tumbling_motion` run over the quick record; every re-contact is a
`solve_contact` from a general start. The same script runs, one after the
other in one session, on two trees of the package:

- ``before``: this tree with ``modalsuper/contact/`` taken from git revision
  ``--rev`` (default 62ee056: issue 14's energy fix, before its cost work), so
  the contacts are the same and only their cost differs;
- ``after``: this tree.

Each tree runs twice with its own empty contact-flexibility cache: ``cold``
(every flexibility computed) and ``warm`` (read back; the demo's second run).
The modal basis comes from the shared cache (warm). Rows: the tumbling stage
(s), the sum of its `solve_contact` times (s), the number of contacts, the
largest work per contact (relative to the energy), the candidates; then the
ratios before / after, and whether the contacts agree (largest difference of
the contact times, s, and of the impulses, relative).

    python benchmarks/bench_contact_tumbling.py [--rev 62ee056] [--skip-before]

Writes ``bench_contact_tumbling.csv`` beside this file.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def worker(out):
    import numpy as np

    import modalsuper as ms
    from modalsuper.contact import RigidWall, solve_contact
    from modalsuper.fem import FEModel, Material
    from modalsuper.floating.tumbling import tumbling_motion
    from modalsuper.modal import get_basis
    from modalsuper.workflows.demo import QUICK as cfg, sampling_plan

    body = ms.horse(h=cfg.h, order=cfg.order, insert=None)
    model = FEModel.from_body(body, Material(E=cfg.E, nu=cfg.nu, rho=cfg.rho))
    basis = get_basis(model, n_modes=cfg.n_modes)
    contact = solve_contact(basis, RigidWall(cfg.speed), model, t_end=cfg.t_max)
    plan = sampling_plan(basis.freq, fs_factor=cfg.fs_factor, n_resolve=cfg.n_resolve,
                         t_max=cfg.t_max, window=cfg.window, pulse=float(contact.load.t[-1]))
    t0 = time.perf_counter()
    motion = tumbling_motion(basis, model, RigidWall(cfg.speed), contact, t_end=plan["t_end"],
                             max_contacts=cfg.max_contacts)
    tumbling = time.perf_counter() - t0
    segs = motion.segments[1:]
    res = dict(
        package=ms.__file__, tumbling_s=tumbling,
        contacts_s=sum(s.contact.info["timings_s"]["total"] for s in segs),
        t0=[s.t0 for s in segs], impulse=[s.contact.impulse for s in segs],
        work=[s.contact.work / s.contact.energy_before for s in segs],
        n_candidates=[int(s.contact.nodes.size) for s in segs],
        first_work=contact.work / contact.energy_before)
    Path(out).write_text(json.dumps(res))
    return 0


def _tree_before(rev, root):
    """A copy of this tree's package with modalsuper/contact/ from `rev`."""
    dst = root / "before"
    shutil.copytree(REPO / "modalsuper", dst / "modalsuper",
                    ignore=shutil.ignore_patterns("__pycache__"))
    names = subprocess.run(["git", "-C", str(REPO), "ls-tree", "--name-only", rev,
                            "modalsuper/contact/"], check=True, capture_output=True,
                           text=True).stdout.split()
    shutil.rmtree(dst / "modalsuper" / "contact")
    (dst / "modalsuper" / "contact").mkdir()
    for name in names:
        text = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:{name}"], check=True,
                              capture_output=True, text=True).stdout
        (dst / name).write_text(text)
    return dst


def _run(tree, contact_cache, out):
    env = dict(os.environ, PYTHONPATH=str(tree))
    # the contact cache apart (cold, then warm), the meshes and the basis from the shared one
    env["MODALSUPER_CACHE_DIR"] = str(contact_cache)
    shared = Path(os.environ.get("MODALSUPER_CACHE_DIR", ""))
    contact_cache.mkdir(parents=True, exist_ok=True)
    for sub in ("bases", "meshes", "models"):
        if (shared / sub).is_dir() and not (contact_cache / sub).exists():
            (contact_cache / sub).symlink_to(shared / sub)
    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(out)],
                   check=True, env=env, cwd=tempfile.gettempdir())
    return json.loads(Path(out).read_text())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rev", default="62ee056")
    p.add_argument("--skip-before", action="store_true")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        return worker(args.worker)
    import numpy as np
    from _common import machine, write_csv

    print(machine(), "| load average", os.getloadavg())
    rows, runs = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trees = {"after": REPO}
        if not args.skip_before:
            trees = {"before": _tree_before(args.rev, tmp), "after": REPO}
        for phase in ("cold", "warm"):
            for name, tree in trees.items():
                r = _run(tree, tmp / f"cache-{name}", tmp / f"{name}-{phase}.json")
                runs[name, phase] = r
                rows.append(dict(tree=name, rev=args.rev if name == "before" else "HEAD",
                                 flexibility=phase, tumbling_s=round(r["tumbling_s"], 3),
                                 contacts_s=round(r["contacts_s"], 3),
                                 n_contacts=len(r["t0"]),
                                 max_work=max(abs(w) for w in r["work"]),
                                 max_candidates=max(r["n_candidates"]),
                                 load_1min=round(os.getloadavg()[0], 2)))
                print(rows[-1], "|", r["package"])
    write_csv(rows, HERE / "bench_contact_tumbling.csv")
    if "before" in trees:
        for phase in ("cold", "warm"):
            b, a = runs["before", phase], runs["after", phase]
            same = len(a["t0"]) == len(b["t0"])
            dt = float(np.abs(np.subtract(a["t0"], b["t0"])).max()) if same else np.inf
            dj = float(np.abs(np.divide(a["impulse"], b["impulse"]) - 1).max()) if same else np.inf
            print(f"{phase}: tumbling {b['tumbling_s']:.2f} -> {a['tumbling_s']:.2f} s "
                  f"(x{b['tumbling_s'] / a['tumbling_s']:.1f}), its contacts "
                  f"{b['contacts_s']:.2f} -> {a['contacts_s']:.2f} s "
                  f"(x{b['contacts_s'] / a['contacts_s']:.1f}); same contacts: {same}, "
                  f"max |dt0| {dt:.2g} s, max |dJ/J| {dj:.2g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
