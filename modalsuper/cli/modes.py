"""``modalsuper modes TARGET``: mesh or load a body, compute its modes, print the table."""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from ..conventions import BODY_SHAPES as SHAPES

from ..errors import InputError, InputFileError
from ._progress import add_progress_options, progress_printer


def add_parser(sub):
    p = sub.add_parser(
        "modes", help="compute the modal basis of a mesh file or a built-in shape",
        description="Compute rigid and elastic modes and print a frequency table like the "
                    "paper's Table 2 (effective modal mass fractions and their sums).")
    p.add_argument("target", metavar="TARGET",
                   help=f"a mesh file (.msh, .vtu, .inp, .xdmf) or a built-in shape: {', '.join(SHAPES)}")
    p.add_argument("--E", type=float, default=1.0e6, help="Young's modulus, Pa (default 1e6)")
    p.add_argument("--nu", type=float, default=0.3, help="Poisson's ratio (default 0.3)")
    p.add_argument("--rho", type=float, default=1000.0, help="density, kg/m^3 (default 1000)")
    p.add_argument("--order", type=int, choices=(1, 2), default=2, help="element order of a built-in shape")
    p.add_argument("--h", type=float, default=None, help="mesh size of a built-in shape, m")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--n-modes", type=int, default=None, help="number of elastic modes (default 100)")
    g.add_argument("--f-max", type=float, default=None, help="all elastic modes up to this frequency, Hz")
    p.add_argument("--insert-box", type=float, nargs=6, metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
                   help="rigid insert: a box (m); built-in shapes fragment it into the mesh, "
                        "mesh files take the cells whose centroid lies inside")
    p.add_argument("--insert-free", nargs="+", default=None, metavar="MOTION",
                   help="free motions of the insert among x y z rx ry rz (default: x)")
    p.add_argument("--json", type=Path, default=None, metavar="OUT", help="write a JSON summary")
    p.add_argument("--vtu", type=Path, default=None, metavar="OUT", help="write the mode shapes (VTU)")
    p.add_argument("--merge-nodes", action="store_true",
                   help="merge coincident nodes of a mesh file (an unmerged export) instead of "
                        "refusing the mesh; the count is reported")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the basis cache")
    p.add_argument("--solver", choices=("serial", "slepc"), default="serial",
                   help="eigen-solver: this process (default), or SLEPc/PETSc with MUMPS, "
                        "in parallel under mpiexec -n N (a free body here; README, 'Distributed')")
    add_progress_options(p)
    p.set_defaults(func=run)
    return p


def _body(args):
    from ..geometry import io, shapes

    box = None if args.insert_box is None else (tuple(args.insert_box[:3]), tuple(args.insert_box[3:]))
    if args.target in SHAPES:
        kw = {"order": args.order}
        if args.h is not None:
            kw["h"] = args.h
        if args.target in ("horse", "camel") and box is not None:
            kw["insert"] = box
        body = getattr(shapes, args.target)(**kw)
        if args.target in ("sphere", "bar") and box is not None:
            body = _box_region(body, box)
        return body
    path = Path(args.target)
    if not path.exists():
        raise InputFileError(f"TARGET {args.target!r} is neither a mesh file nor one of {SHAPES}")
    body = io.load_mesh(path, merge=args.merge_nodes)
    return body if box is None else _box_region(body, box)


def check_output_file(flag: str, path: Path, suffix: str | None = None) -> None:
    """Refuse an output file that cannot be written, before any heavy work.

    Parameters
    ----------
    flag : str
        The option that named the file (``"--json"``), for the message.
    path : Path
        The file to be written. Folders missing on the way are created at
        write time; the nearest existing one must be a writable folder.
    suffix : str, optional
        The suffix the file must have (``".vtu"``).

    Raises
    ------
    InputError
        `path` is a folder, has the wrong suffix, lies under a file, or its
        folder (or the existing file) is not writable.
    """
    name = str(path)
    if suffix is not None and path.suffix.lower() != suffix:
        raise InputError(f"{flag} {name!r} must end in {suffix}")
    if path.is_dir():
        raise InputError(f"{flag} {name!r} is a folder; give a file name "
                         f"(e.g. {str(path / ('modes' + (suffix or '.json')))!r})")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(f"{flag} {name!r} cannot be written: {str(folder)!r} is a file, "
                         "not a folder")
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise InputError(f"{flag} {name!r} cannot be written: the folder {str(folder)!r} is "
                         f"not writable ({exc.strerror or type(exc).__name__})") from None
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{flag} {name!r} cannot be written: the file is read-only")


def _box_region(body, box):
    lo, hi = np.asarray(box[0]), np.asarray(box[1])
    c = body.points[body.vertex_cells].mean(axis=1)
    inside = np.flatnonzero(np.all((c >= lo) & (c <= hi), axis=1))
    if inside.size == 0:
        raise InputError(f"--insert-box {box} contains no cell centroid")
    return body.with_regions(insert=inside)


def format_table(table, n_rigid, labels) -> str:
    """The frequency table as fixed-width text."""
    lines = [f"rigid modes (H0): {n_rigid}  [{' '.join(labels)}]",
             f"{'mode':>5} {'freq_hz':>12} " + " ".join(f"{d:>7}" for d in ("x", "y", "z", "rx", "ry", "rz"))
             + "   cumulative x y z"]
    for row in table:
        lines.append(f"{row['mode']:>5d} {row['freq_hz']:>12.6g} "
                     + " ".join(f"{row[d]:>7.4f}" for d in ("x", "y", "z", "rx", "ry", "rz"))
                     + f"   {row['cum_x']:.4f} {row['cum_y']:.4f} {row['cum_z']:.4f}")
    return "\n".join(lines)


def run(args) -> int:
    from ..modal.cache import get_basis
    from ..fem.constraints import RigidInsert
    from ..report.vtu import write_modes_vtu
    from ..fem.model import FEModel, Material

    say = progress_printer(args)
    # every check that needs no mesh first: the outputs, then the material
    if args.json is not None:
        check_output_file("--json", args.json)
    if args.vtu is not None:
        check_output_file("--vtu", args.vtu, ".vtu")
    if args.json is not None and args.vtu is not None and args.json.resolve() == args.vtu.resolve():
        raise InputError(f"--json and --vtu name the same file {str(args.json)!r}")
    if args.solver == "slepc":
        from ..modal.slepc import import_slepc

        if args.insert_box is not None or args.insert_free is not None:
            raise InputError("--solver slepc takes a free body here (no --insert-box or "
                             "--insert-free); a rigid insert with SLEPc runs from a scene "
                             "([modes] solver = \"slepc\") or ModalBasis.compute")
        import_slepc()                                 # missing packages: one line, exit 2
    timings = {}
    t0 = time.perf_counter()
    material = Material(args.E, args.nu, args.rho)
    say(f"building the body {args.target!r} (meshing takes seconds unless cached)")
    body = _body(args)
    timings["mesh"] = time.perf_counter() - t0
    say(f"body: {body!r}")
    constraint = None
    if args.insert_box is not None or args.insert_free is not None:
        if "insert" not in body.regions:
            raise InputError("--insert-free needs an insert (--insert-box)")
        constraint = RigidInsert("insert", free=tuple(args.insert_free or ("x",)))
    n_modes = args.n_modes if args.f_max is None else None
    if n_modes is None and args.f_max is None:
        n_modes = 100
    if args.solver == "slepc":
        from ..modal.slepc import ModelSpec

        # every rank: the mesh, its share of the matrices, the collective solve
        t0 = time.perf_counter()
        basis = get_basis(ModelSpec.from_body(body, material), n_modes=n_modes,
                          f_max=args.f_max, cache=not args.no_cache, progress=say,
                          solver="slepc")
        timings["modes"] = time.perf_counter() - t0
        if basis is None:                              # MPI ranks other than 0: done
            return 0
        model = None                   # the table from the solve's effective masses
    else:
        t0 = time.perf_counter()
        model = FEModel.from_body(body, material, constraint=constraint)
        timings["assemble"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        basis = get_basis(model, n_modes=n_modes, f_max=args.f_max, cache=not args.no_cache,
                          progress=say)
        timings["modes"] = time.perf_counter() - t0
    table = basis.table(model)
    if not args.quiet:
        print(format_table(table, basis.n_rigid, basis.rigid_labels))
        print(f"n_dofs {basis.info['n_dofs']}  solver {basis.info['solver']}  "
              f"cache {'hit' if basis.info.get('cache_hit') else 'miss'}  "
              + "  ".join(f"{k} {v:.2f}s" for k, v in timings.items()))
    if args.vtu is not None:
        write_modes_vtu(body, basis, args.vtu)
    if args.json is not None:
        cols = ("x", "y", "z", "rx", "ry", "rz")
        summary = {
            "n_rigid": int(basis.n_rigid),
            "rigid_labels": list(basis.rigid_labels),
            "freq_hz": [float(f) for f in basis.freq],
            "mode_numbers": [int(k) for k in basis.mode_numbers],
            "effective_mass": {d: [float(v) for v in table[d]] for d in cols},
            "n_dofs": int(basis.info["n_dofs"]),
            "solver": basis.info["solver"],
            "cache_hit": bool(basis.info.get("cache_hit")),
            "timings_s": {**timings, **{"solve_" + k: v for k, v in basis.info["timings_s"].items()}},
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_name(f".{args.json.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(summary, indent=1))
        os.replace(tmp, args.json)                    # never a half-written summary
    return 0
