"""Fused observation path of `modalsuper.response.modal.observe`: cost per mode-sample.

Usage::

    /work/venv/bin/python benchmarks/bench_response.py                  # defaults
    /work/venv/bin/python benchmarks/bench_response.py --modes real     # real eigenmodes
    /work/venv/bin/python benchmarks/bench_response.py --blas-threads 2 --csv out.csv

The case of the issue: velocity at 6 sensors x 3 components (18 observation
rows: a `modalsuper.sensors.SensorSet` of 6 velocity sensors at random points
of the body), 200 elastic modes (+ 6 rigid), 65536 samples at 65.536 kHz,
a wall-impact load (uniform traction on the x = 0 face, half-sine pulse,
rigid initial velocity). Two P2 box meshes of different size show that the
time loop does not depend on the number of DOFs: once the observation rows
and the load are projected onto the modes (``setup``, O(nnz n_modes)), the
fused loop costs O(n_modes n_t (1 + n_obs)).

Timed, after one warm-up call outside the timed part (numba cache load, the
interpolant of the pulse, BLAS thread start-up), best of ``--repeat``:

- ``total``: one `observe` call, validation and set-up included;
- ``fused``: the chunked time loop alone (recurrence kernel + projection);
- ``ns/mode-sample`` = fused / ((n_rigid + n_modes) * n_t).

``--modes synthetic`` (default) uses random mode shapes with frequencies
spread over 20 Hz .. 5 kHz: the fused loop's cost depends only on the array
sizes, not on the values, and this skips a minute of eigen-solving on the
large mesh. ``--modes real`` computes the modes with `ModalBasis.compute`.

BLAS threads: by default ``OPENBLAS_NUM_THREADS=1`` is set before numpy is
imported (the target is one core; on a shared 2-core machine a 2-thread
OpenBLAS GEMM can be ~50x slower when the other core is busy).
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import sys
import time


def _parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", nargs="+", default=["8,2,2", "24,6,6"],
                    help="hexahedra per axis of the 1 x 0.25 x 0.25 m P2 boxes, nx,ny,nz")
    ap.add_argument("--n-modes", type=int, default=200)
    ap.add_argument("--n-t", type=int, default=65536)
    ap.add_argument("--fs", type=float, default=65536.0, help="sampling rate, Hz")
    ap.add_argument("--modes", choices=("synthetic", "real"), default="synthetic")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--blas-threads", type=int, default=1)
    ap.add_argument("--projection", nargs="+", default=["blas", "numba"],
                    choices=("blas", "numba"))
    ap.add_argument("--csv", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                  "bench_response.csv"))
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", str(args.blas_threads))
    os.environ.setdefault("OMP_NUM_THREADS", str(args.blas_threads))
    import numpy as np

    import modalsuper.response.modal as R
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.geometry.structured import box_mesh
    from modalsuper.loads import WallImpact
    from modalsuper.modal.basis import ModalBasis
    from modalsuper.sensors import Sensor, SensorSet

    mat = Material(E=2.0e9, nu=0.3, rho=1000.0)
    rng = np.random.default_rng(0)
    rows = []
    print(f"# {platform.processor() or platform.machine()}, python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    print(f"# velocity, 18 rows (6 sensors x 3), {args.n_modes} modes + 6 rigid, "
          f"n_t={args.n_t}, fs={args.fs:g} Hz, modes={args.modes}")
    for size in args.sizes:
        n = tuple(int(x) for x in size.split(","))
        body = box_mesh(1.0, 0.25, 0.25, n=n, order=2)
        body = body.with_node_sets(wall_patch=np.flatnonzero(body.points[:, 0] == 0.0))
        model = FEModel.from_body(body, mat)
        if args.modes == "real":
            t0 = time.perf_counter()
            basis = ModalBasis.compute(model, n_modes=args.n_modes)
            print(f"# {size}: {args.n_modes} modes in {time.perf_counter() - t0:.1f} s")
        else:
            from modalsuper.modal.basis import rigid_basis

            phi0, labels = rigid_basis(model)
            omega = 2 * np.pi * np.sort(rng.uniform(20.0, 5000.0, args.n_modes))
            phi = rng.standard_normal((model.n_dofs, args.n_modes)) / np.sqrt(model.n_dofs)
            basis = ModalBasis(omega=omega, phi=phi, phi0=phi0, rigid_labels=labels,
                               mode_numbers=np.arange(1, args.n_modes + 1))
        pts = rng.uniform([0.05, 0.03, 0.03], [0.95, 0.22, 0.22], (6, 3))
        C = SensorSet.from_body(body, [Sensor(f"s{k}", point=p) for k, p in enumerate(pts)]).C
        load, v0 = WallImpact(speed=1.0, duration=5e-4).build(model)
        dt = 1.0 / args.fs
        kw = dict(v0=v0, model=model)
        for proj in args.projection:
            R.observe(basis, load, C, 0.0, dt, args.n_t, "velocity", projection=proj, **kw)
            S = R._prepare(basis, load, u0=None, v0=v0, q_init=None, qd_init=None,
                           model=model, modes=None, max_error=None)
            Cm = np.ascontiguousarray(R.modal_rows(basis, S["sel"], C))
            total, fused, setup = [], [], []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                R.observe(basis, load, C, 0.0, dt, args.n_t, "velocity", projection=proj, **kw)
                total.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                S = R._prepare(basis, load, u0=None, v0=v0, q_init=None, qd_init=None,
                               model=model, modes=None, max_error=None)
                Cm = np.ascontiguousarray(R.modal_rows(basis, S["sel"], C))
                setup.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                R._observe_modal(S, Cm, 0.0, dt, args.n_t, 1, 1024, 1024, proj)
                fused.append(time.perf_counter() - t0)
            n_all = S["omega"].size
            row = dict(mesh=size, n_dofs=model.n_dofs, n_modes=n_all, n_obs=C.shape[0],
                       n_t=args.n_t, projection=proj, setup_s=min(setup), fused_s=min(fused),
                       total_s=min(total),
                       ns_per_mode_sample=1e9 * min(fused) / (n_all * args.n_t))
            rows.append(row)
    head = ("mesh", "n_dofs", "n_modes", "n_obs", "n_t", "projection", "setup_s", "fused_s",
            "total_s", "ns_per_mode_sample")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(f"{r[h]:.4f}" if isinstance(r[h], float) else str(r[h])
                                for h in head) + " |")
    with open(args.csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=head)
        w.writeheader()
        w.writerows(rows)
    print(f"# written {args.csv}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
