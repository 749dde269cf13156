"""``modalsuper animate SCENE [--frames N --fps F --scale S --out DIR]``: the motion of a scene.

Runs the scene's body, modes (cached) and load, evaluates the whole field in
closed form at frame times (approach, contact, a few periods of the lowest
excited mode) and writes ``DIR/<name>_motion.png`` (snapshot strip),
``<name>_motion.mp4`` (``.gif`` without an encoder) and ``<name>_motion.pvd``
with one VTU per frame in ``<name>_motion/`` (`modalsuper.workflows.animate`).
A results file (``results.h5``) is refused with a one-line error: it does not
hold what the motion needs.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import InputError
from ._progress import add_progress_options, progress_printer


def add_parser(sub):
    p = sub.add_parser("animate", help="the motion of a scene: snapshot strip, video, ParaView "
                                       "series",
                       description="Evaluate the whole displacement and velocity field of a "
                                   "scene in closed form at frame times (approach, contact, "
                                   "three periods of the lowest excited mode) and write "
                                   "DIR/<name>_motion.png, <name>_motion.mp4 and "
                                   "<name>_motion.pvd (one VTU per frame).")
    p.add_argument("source", metavar="SCENE_OR_RESULTS",
                   help="a scene file (TOML) or a built-in scene (horse-wall, horse-wall-free, "
                        "bar-tap); a results.h5 is refused (it does not hold the mesh, basis "
                        "and load)")
    p.add_argument("--frames", type=int, default=40, metavar="N",
                   help="frames of the video and the series (>= 4; default 40)")
    p.add_argument("--fps", type=float, default=10.0, metavar="F",
                   help="frames per second of the video (default 10)")
    p.add_argument("--scale", type=float, default=None, metavar="S",
                   help="exaggeration of the elastic deformation (default: chosen so the "
                        "largest is about 6 %% of the body; rigid motion is true to scale)")
    p.add_argument("--out", type=Path, default=Path("animate-out"), metavar="DIR",
                   help="output folder (default: animate-out)")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the basis cache")
    add_progress_options(p)
    p.set_defaults(func=run)
    return p


def _check_args(args):
    if args.frames < 4:
        raise InputError(f"--frames must be an integer >= 4, got {args.frames}")
    if not (math.isfinite(args.fps) and args.fps > 0):
        raise InputError(f"--fps must be a positive number of frames per second, got {args.fps}")
    if args.scale is not None and not (math.isfinite(args.scale) and args.scale >= 0):
        raise InputError(f"--scale must be a finite number >= 0 (the elastic exaggeration), "
                         f"got {args.scale}")


def _check_out(out: Path) -> None:
    """`out` can be created and written to, or an InputError naming it (before heavy work)."""
    import tempfile

    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise InputError(f"--out {str(out)!r} is not a writable folder "
                         f"({exc.strerror or type(exc).__name__})") from None


def run(args) -> int:
    from ..workflows.animate import animate_scene, check_animate_source
    from ..workflows.scene import Scene

    _check_args(args)
    say = progress_printer(args)
    path = check_animate_source(args.source)               # errors: one line, exit 2 (main)
    scene = Scene.from_toml(path)
    _check_out(args.out)                                   # before any meshing or solving
    name = Path(str(args.source)).stem.replace(" ", "_")
    info = animate_scene(scene, args.out, name=name, n_frames=args.frames, fps=args.fps,
                         scale=args.scale, cache=not args.no_cache, progress=say)
    if not args.quiet:
        print(f"lowest excited mode {info['mode']['number']} ({info['mode']['freq_hz']:.4g} Hz);"
              f" {info['n_frames']} frames, t = {info['t_first']:.4g} .. {info['t_last']:.4g} s;"
              f" elastic deformation x {info['scale']:g}, rigid motion true to scale")
        print("timings " + "  ".join(f"{k} {v:.2f}s" for k, v in info["timings_s"].items()))
        print(f"wrote {args.out}/{info['strip']}, {info['video']}, {info['pvd']}")
    return 0
