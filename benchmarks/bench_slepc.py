"""SLEPc/PETSc under MPI against the serial eigen-solve: time and peak memory per rank vs DOFs.

P2 boxes 1 x 0.37 x 0.23 m (no degenerate modes), n_modes elastic modes, 1 and 2 MPI ranks
(``solver="slepc"``, `modalsuper.modal.slepc`) and the serial path (`ModalBasis.compute`), each
in its own process, one BLAS/OpenMP thread per process. Per run: wall time of the solve and its
stages (the slowest rank's), peak resident memory per rank (ru_maxrss) and the same after the
imports (the baseline of an interpreter with numpy, numba, PETSc), and the largest relative
frequency difference against the serial run.

Run (from the repository, in the venv of README "Distributed"; about 5 minutes on 2 cores)::

    nice python benchmarks/bench_slepc.py            # writes benchmarks/bench_slepc.csv

Results and the cluster recipe: ``benchmarks/RESULTS_slepc.md``.
"""

from __future__ import annotations

import csv
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SIZES = [(12, 4, 3), (16, 6, 4), (22, 8, 5)]      # 4 725, 11 583, 25 245 DOFs (P2)
N_MODES = 20
RANKS = (1, 2)


def _rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker(mode, n, k, out):
    """One solve in this process (or this MPI rank); rank 0 writes a JSON summary."""
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.geometry.structured import box_mesh
    from modalsuper.modal.basis import ModalBasis

    body = box_mesh(1.0, 0.37, 0.23, n=n, order=2)
    mat = Material(1e6, 0.3, 1000.0)
    if mode == "serial":
        base = _rss_mb()
        t0 = time.perf_counter()
        model = FEModel.from_body(body, mat)
        t_asm = time.perf_counter() - t0
        b = ModalBasis.compute(model, n_modes=k)
        wall = time.perf_counter() - t0
        rec = {"n_dofs": model.n_dofs, "wall_s": wall, "stages": {"assemble": t_asm,
               **b.info["timings_s"]}, "ranks": [{"peak_rss_mb": _rss_mb(), "base_rss_mb": base,
                                                  "n_dofs": model.n_dofs}],
               "solver": b.info["solver"], "freq": b.freq.tolist()}
    else:
        from modalsuper.modal.slepc import ModelSpec, import_slepc

        PETSc, _ = import_slepc()
        mpi = PETSc.COMM_WORLD.tompi4py()
        base = mpi.gather(_rss_mb(), root=0)
        mpi.Barrier()
        t0 = time.perf_counter()
        b = ModalBasis.compute(ModelSpec.from_body(body, mat), n_modes=k, solver="slepc")
        wall = time.perf_counter() - t0
        if b is None:
            return
        ranks = [{**r, "base_rss_mb": base[r["rank"]]} for r in b.info["ranks"]]
        rec = {"n_dofs": b.info["n_dofs"], "wall_s": wall, "stages": b.info["timings_s"],
               "ranks": ranks, "solver": b.info["solver"], "freq": b.freq.tolist(),
               "slepc": b.info["slepc"]}
    Path(out).write_text(json.dumps(rec))


def _run(mode, n_ranks, n, k, tmp):
    out = Path(tmp) / f"{mode}-{n_ranks}-{'x'.join(map(str, n))}.json"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1", "OMPI_ALLOW_RUN_AS_ROOT": "1",
           "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}
    cmd = [sys.executable, __file__, "--worker", mode, ",".join(map(str, n)), str(k), str(out)]
    if mode == "slepc":
        cmd = [shutil.which("mpiexec"), "-n", str(n_ranks)] + cmd
    subprocess.run(cmd, check=True, env=env)
    return json.loads(out.read_text())


def main():
    rows = []
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        for n in SIZES:
            ref = _run("serial", 1, n, N_MODES, tmp)
            runs = [("serial", 1, ref)] + [("slepc", r, _run("slepc", r, n, N_MODES, tmp))
                                           for r in RANKS]
            f0 = np.array(ref["freq"])
            for solver, r, rec in runs:
                rel = float(np.max(np.abs(np.array(rec["freq"]) - f0) / f0))
                row = {"solver": solver, "ranks": r, "n_dofs": rec["n_dofs"],
                       "n_modes": N_MODES, "wall_s": round(rec["wall_s"], 3),
                       "max_rel_freq_diff": f"{rel:.2e}",
                       "peak_rss_mb_per_rank": " ".join(f"{q['peak_rss_mb']:.0f}"
                                                        for q in rec["ranks"]),
                       "base_rss_mb_per_rank": " ".join(f"{q['base_rss_mb']:.0f}"
                                                        for q in rec["ranks"]),
                       "dofs_per_rank": " ".join(str(q["n_dofs"]) for q in rec["ranks"]),
                       "stages_s": " ".join(f"{s}={v:.2f}" for s, v in rec["stages"].items()),
                       "load_1min": round(load, 1)}
                rows.append(row)
                print(row, flush=True)
    path = HERE / "bench_slepc.csv"
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2], tuple(int(x) for x in sys.argv[3].split(",")), int(sys.argv[4]),
               sys.argv[5])
    else:
        main()
