"""Scenes: what a run needs, declared in a TOML file (or a dict), validated up front.

A scene names a body, a material, the modes, a load, a time window and the
sensors. `Scene.from_toml(path)` reads and validates it (an unknown key, a
wrong type or a missing required key is a `SceneError` naming the key and its
table); `modalsuper.workflows.run.run_scene` asks each stage for exactly what the
outputs need.

Format (every table and key; ``*`` marks required ones)::

    [body]                   * shape = "horse" | "camel" | "sphere" | "bar", or mesh = "file"
                               (relative to the scene file); other keys go to the
                               shape function (h, order, scale, leg_length, ...);
                               with mesh: merge_nodes = true merges coincident nodes
                               (`modalsuper.geometry.io.load_mesh`, ``merge=True``)
    [body.insert]              box* = [[x0, y0, z0], [x1, y1, z1]], free = ["x", ...]
    [material]               * E* (Pa), nu*, rho* (kg/m^3)
    [modes]                  * n_modes = int | f_max = Hz (one of them*);
                               f_cut = Hz (skip modes above), skip_rtol (see run);
                               solver = "serial" | "slepc" (SLEPc under MPI:
                               `modalsuper.modal.slepc`)
    [load]                   * kind* = "wall" | "pulse" | "force"
                               wall:  the rigid wall as a contact (`modalsuper.contact`):
                                      speed*, normal = [nx, ny, nz] (from the wall into the
                                      body), gap (m), candidates = "auto" | node-set name,
                                      dt (s), n_modes_contact
                               pulse: the prescribed wall pulse (`WallImpact`, a teaching
                                      tool: it does work a rigid wall never does): speed*,
                                      restitution, duration, shape, patch
                               force: point = [x, y, z] | landmark = name | node_set = name,
                                      direction*, shape, duration, start, impulse | peak,
                                      or history = [[t, f], ...] (N)
    [time]                   * t_end* (s) and fs* (Hz), or times* = [...] (s)
    [[sensors]]              * name*, point = [x, y, z] | landmark = name,
                               quantity = "displacement" | "velocity" | "acceleration"
    [motion]                   frame = "floating" | "floating-coupled" | "linear": the model
                               of the body's motion after the load (default "floating" for a
                               free body, "linear" for a body with [body.insert]); see
                               `modalsuper.workflows.motion`
    [outputs]                  signals = true
"""

from __future__ import annotations

import inspect
import json
import math
import sys
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Scene", "SceneError", "SHAPES", "MOTION_FRAMES", "builtin_scenes", "resolve_scene",
           "EXAMPLE"]

from ..conventions import BODY_SHAPES as SHAPES, MOTIONS  # noqa: E402  (re-exported)
from ..contact import RigidWall
from ..errors import ModalsuperError
from ..fem.constraints import RigidInsert
from ..fem.model import LockingWarning, Material
from ..geometry import shapes
from ..modal.basis import SOLVERS
from ..loads import Tabulated, WallImpact, history as pulse_history
from ..report.output import check_file_names
_NUM = (int, float)

#: The values of ``[motion] frame``: the floating frame (the decoupled closed form, switched to
#: the coupled FFRF model when its estimate says so), the coupled model always, or the linear
#: theory throughout (rigid rotations as infinitesimal, the behaviour before ``[motion]``).
MOTION_FRAMES = ("floating", "floating-coupled", "linear")


class SceneError(ModalsuperError, ValueError):
    """A scene that cannot be run, with the table and key at fault."""


def _check_table(d, table, allowed, required=()):
    if not isinstance(d, dict):
        raise SceneError(f"[{table}] must be a table, got {type(d).__name__}")
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise SceneError(f"unknown key(s) {unknown} in [{table}]; allowed: {sorted(allowed)}")
    for key in required:
        if key not in d:
            raise SceneError(f"missing required key {key!r} in [{table}]")
    for key, types in allowed.items():
        if key in d and types is not None and not _is(d[key], types):
            raise SceneError(
                f"[{table}] {key} must be {_type_name(types)}, got {type(d[key]).__name__} "
                f"{d[key]!r}")


def _is(value, types):
    if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        return False
    return isinstance(value, types)


def _type_name(types):
    types = types if isinstance(types, tuple) else (types,)
    names = {int: "a number", float: "a number", str: "a string", list: "an array",
             bool: "true or false", dict: "a table"}
    return " or ".join(sorted({names.get(t, t.__name__) for t in types}))


def _vec3(v, where):
    if not (isinstance(v, list) and len(v) == 3 and all(_is(x, _NUM) for x in v)):
        raise SceneError(f"{where} must be an array of 3 numbers, got {v!r}")
    return tuple(float(x) for x in v)


def _one_of(d, keys, table):
    given = [k for k in keys if k in d]
    if len(given) != 1:
        raise SceneError(f"[{table}] needs exactly one of {list(keys)}, got {given or 'none'}")
    return given[0]


@dataclass(frozen=True)
class Scene:
    """A validated scene. Build with `Scene.from_toml` or `Scene.from_dict`.

    Attributes mirror the TOML tables (see the module docstring); paths are
    absolute. `source` is the scene's text (for the run manifest).
    """

    body: dict
    material: dict
    modes: dict
    load: dict
    time: dict
    sensors: tuple
    outputs: dict = field(default_factory=lambda: {"signals": True})
    motion: dict = field(default_factory=dict)
    base_dir: Path = Path(".")
    source: str = ""

    @classmethod
    def from_toml(cls, path) -> "Scene":
        """Read and validate a scene file; relative paths are taken from its folder."""
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"scene file not found: {str(path)!r}")
        text = path.read_text()
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"{path}: not valid TOML: {exc}") from None
        return cls.from_dict(data, base_dir=path.resolve().parent, source=text)

    @classmethod
    def from_dict(cls, data, *, base_dir=".", source=None) -> "Scene":
        """Validate a scene given as nested dicts (the parsed TOML).

        Everything that can be checked without the mesh is checked here:
        keys, types, finite numbers, the material, the insert's motions, the
        load (its history sorted, its direction non-zero), sensor names usable
        as file and HDF5 names, and, for a built-in shape, every landmark and
        node set the scene names (`references`).

        Parameters
        ----------
        data : dict
        base_dir : path-like, optional
            Folder of relative paths (the scene file's).
        source : str, optional
            The scene's text (kept in `source`; default a JSON dump of `data`).
        """
        base_dir = Path(base_dir)
        if source is None:
            try:
                source = json.dumps(data, sort_keys=True, indent=1, default=repr)
            except (TypeError, ValueError):
                source = repr(data)
        _check_table(data, "scene", {k: dict for k in ("body", "material", "modes", "load", "time",
                                                       "outputs", "motion")}
                     | {"sensors": list},
                     required=("body", "material", "modes", "load", "time", "sensors"))
        _check_finite(data)
        body = _body(data["body"], base_dir)
        _check_table(data["material"], "material", {"E": _NUM, "nu": _NUM, "rho": _NUM},
                     required=("E", "nu", "rho"))
        material = {k: float(v) for k, v in data["material"].items()}
        with warnings.catch_warnings():  # the model build warns about locking, once
            warnings.simplefilter("ignore", LockingWarning)
            _valid("material", lambda: Material(**material))
        modes = _modes(data["modes"])
        load = _load(data["load"])
        time = _time(data["time"])
        if not data["sensors"]:
            raise SceneError("[[sensors]] is empty: a scene needs at least one sensor")
        sensors = tuple(_sensor(s, i) for i, s in enumerate(data["sensors"]))
        names = [s["name"] for s in sensors]
        if len(set(names)) != len(names):
            raise SceneError(f"[[sensors]] names must be unique, got {names}")
        _valid("[[sensors]]", lambda: check_file_names(names, "sensor name"))
        outputs = dict(data.get("outputs", {}))
        _check_table(outputs, "outputs", {"signals": bool})
        outputs.setdefault("signals", True)
        motion = _motion(data.get("motion", {}), body, load)
        scene = cls(body=body, material=material, modes=modes, load=load, time=time,
                    sensors=sensors, outputs=outputs, motion=motion, base_dir=base_dir,
                    source=source)
        if "shape" in body:
            scene.check_names(landmarks=shapes.SHAPE_LANDMARKS[body["shape"]],
                              node_sets=shapes.SHAPE_NODE_SETS[body["shape"]],
                              what=f"shape {body['shape']!r}")
        return scene

    def with_merge_nodes(self) -> "Scene":
        """This scene with ``[body] merge_nodes = true`` (``modalsuper run --merge-nodes``).

        Raises
        ------
        SceneError
            The body is a built-in shape, not a mesh file.
        """
        if "mesh" not in self.body:
            raise SceneError("--merge-nodes applies to a scene whose [body] is a mesh file "
                             f"(mesh = ...), not shape = {self.body['shape']!r}")
        return replace(self, body={**self.body, "merge_nodes": True})

    def references(self) -> tuple:
        """The landmarks and node sets the scene names, as ``(where, kind, name)``.

        `kind` is ``"landmark"`` or ``"node set"``; `where` the table and key
        (``"[sensors[0]] landmark"``).
        """
        refs = [(f"[sensors[{i}]] landmark", "landmark", s["landmark"])
                for i, s in enumerate(self.sensors) if "landmark" in s]
        ld = self.load
        if ld["kind"] == "force":
            if "landmark" in ld:
                refs.append(("[load] landmark", "landmark", ld["landmark"]))
            if "node_set" in ld:
                refs.append(("[load] node_set", "node set", ld["node_set"]))
        elif ld["kind"] == "pulse":
            refs.append(("[load] patch", "node set", ld.get("patch", "wall_patch")))
        elif ld.get("candidates", "auto") != "auto":
            refs.append(("[load] candidates", "node set", ld["candidates"]))
        return tuple(refs)

    def check_names(self, *, landmarks, node_sets, what="the body") -> None:
        """Every landmark and node set of `references` is among the given names.

        Parameters
        ----------
        landmarks, node_sets : iterable of str
            The names the body has (or, for a built-in shape, will have).
        what : str, optional
            The body, for the message.

        Raises
        ------
        SceneError
            Naming the table and key, the unknown name and the known ones.
        """
        known = {"landmark": sorted(landmarks), "node set": sorted(node_sets)}
        for where, kind, name in self.references():
            if name not in known[kind]:
                raise SceneError(f"{where} {name!r} is not a {kind} of {what}; known: "
                                 f"{known[kind] or 'none'}")


def _valid(table, make):
    """``make()``, with a user error of the value objects re-raised as a SceneError of `table`."""
    try:
        return make()
    except ModalsuperError as exc:
        where = table if table.startswith("[") else f"[{table}]"
        raise SceneError(f"{where} {exc}") from None


def _check_finite(x, path=()):
    """No NaN or infinity anywhere in the scene (TOML allows nan and inf)."""
    if isinstance(x, float) and not math.isfinite(x):
        raise SceneError(f"{_where(path)}={x!r}: must be a finite number (TOML nan and inf are not)")
    items = x.items() if isinstance(x, dict) else enumerate(x) if isinstance(x, list) else ()
    for k, v in items:
        _check_finite(v, path + (k,))


def _where(path) -> str:
    """``("body", "insert", "box", 0, 1)`` -> ``"[body.insert] box[0][1]"``."""
    def join(parts):
        out = ""
        for p in parts:
            out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
        return out
    last = max((i for i, p in enumerate(path) if isinstance(p, str)), default=0)
    if last == 0:
        return f"[{join(path)}]"
    return f"[{join(path[:last])}] {join(path[last:])}"


def _body(d, base_dir):
    if not isinstance(d, dict):
        raise SceneError(f"[body] must be a table, got {type(d).__name__}")
    kind = _one_of(d, ("shape", "mesh"), "body")
    out = {"insert": None}
    rest = {k: v for k, v in d.items() if k not in ("shape", "mesh", "insert")}
    merge = rest.pop("merge_nodes", False)
    if not isinstance(merge, bool):
        raise SceneError(f"[body] merge_nodes must be true or false, got {merge!r}")
    if kind == "mesh":
        if not isinstance(d["mesh"], str):
            raise SceneError(f"[body] mesh must be a string path, got {d['mesh']!r}")
        out["merge_nodes"] = merge
        if rest:
            raise SceneError(f"unknown key(s) {sorted(rest)} in [body] with mesh = ...; "
                             "shape parameters only apply to built-in shapes")
        out["mesh"] = (base_dir / d["mesh"]).resolve()
    else:
        if merge:
            raise SceneError("[body] merge_nodes = true applies to a mesh file (mesh = ...); "
                             "the built-in shapes have no coincident nodes")
        if d["shape"] not in SHAPES:
            raise SceneError(f"[body] shape must be one of {list(SHAPES)}, got {d['shape']!r}")

        fn = getattr(shapes, d["shape"])
        params = set(inspect.signature(fn).parameters) - {"cache", "insert"}
        unknown = sorted(set(rest) - params)
        if unknown:
            raise SceneError(f"unknown key(s) {unknown} in [body] for shape "
                             f"{d['shape']!r}; allowed: {sorted(params)}")
        for k, v in rest.items():
            if not _is(v, _NUM):
                raise SceneError(f"[body] {k} must be a number, got {v!r}")
        out["shape"], out["params"] = d["shape"], dict(rest)
    if "insert" in d:
        ins = d["insert"]
        _check_table(ins, "body.insert", {"box": list, "free": list}, required=("box",))
        box = ins["box"]
        if not (isinstance(box, list) and len(box) == 2):
            raise SceneError(f"[body.insert] box must be [[x0, y0, z0], [x1, y1, z1]], got {box!r}")
        lo, hi = _vec3(box[0], "[body.insert] box[0]"), _vec3(box[1], "[body.insert] box[1]")
        if not all(a < b for a, b in zip(lo, hi)):
            raise SceneError(f"[body.insert] box must have box[0] < box[1] in x, y and z, "
                             f"got {box!r}")
        free = ins.get("free", ["x"])
        if not all(isinstance(m, str) for m in free):
            raise SceneError(f"[body.insert] free must be an array of motion names from "
                             f"{list(MOTIONS)}, got {free!r}")
        free = _valid("body.insert", lambda: RigidInsert("insert", free=tuple(free))).free
        out["insert"] = {"box": (lo, hi), "free": tuple(free)}
    return out


def _modes(d):
    _check_table(d, "modes", {"n_modes": int, "f_max": _NUM, "f_cut": _NUM, "skip_rtol": _NUM,
                              "solver": str})
    if d.get("solver", "serial") not in SOLVERS:
        raise SceneError(f"[modes] solver must be one of {list(SOLVERS)}, got {d['solver']!r}")
    key = _one_of(d, ("n_modes", "f_max"), "modes")
    if d[key] <= 0:
        raise SceneError(f"[modes] {key} must be positive, got {d[key]!r}")
    for k in ("f_cut", "skip_rtol"):
        if k in d and d[k] < 0:
            raise SceneError(f"[modes] {k} must be >= 0, got {d[k]!r}")
    return dict(d)


_WALL = {"kind": str, "speed": _NUM, "normal": list, "gap": _NUM, "candidates": str,
         "dt": _NUM, "n_modes_contact": int}
_PULSE = {"kind": str, "speed": _NUM, "restitution": _NUM, "duration": _NUM, "shape": str,
          "patch": str}
_FORCE = {"kind": str, "point": list, "landmark": str, "node_set": str, "direction": list,
          "shape": str, "duration": _NUM, "start": _NUM, "impulse": _NUM, "peak": _NUM,
          "history": list}


def _load(d):
    if not isinstance(d, dict) or "kind" not in d:
        raise SceneError("missing required key 'kind' in [load] (\"wall\", \"pulse\" or "
                         "\"force\")")
    if d["kind"] == "wall":
        _check_table(d, "load", _WALL, required=("speed",))
        if "normal" in d:
            _vec3(d["normal"], "[load] normal")
        _valid("load", lambda: RigidWall(**{k: v for k, v in d.items() if k != "kind"}))
    elif d["kind"] == "pulse":
        _check_table(d, "load", _PULSE, required=("speed",))
        _valid("load", lambda: WallImpact(**{k: v for k, v in d.items() if k != "kind"}))
    elif d["kind"] == "force":
        _check_table(d, "load", _FORCE, required=("direction",))
        _one_of(d, ("point", "landmark", "node_set"), "load")
        direction = _vec3(d["direction"], "[load] direction")
        if not any(direction):
            raise SceneError(f"[load] direction must be a non-zero vector, got {d['direction']!r}")
        if "point" in d:
            _vec3(d["point"], "[load] point")
        if "history" in d:
            if any(k in d for k in ("shape", "duration", "impulse", "peak")):
                raise SceneError("[load] history = [[t, f], ...] excludes shape, duration, "
                                 "impulse and peak")
            h = d["history"]
            if not all(isinstance(r, list) and len(r) == 2 and all(_is(x, _NUM) for x in r)
                       for r in h):
                raise SceneError(f"[load] history must be an array of [t, f] pairs, got {h!r}")
            if not h:
                raise SceneError("[load] history must hold at least two [t, f] pairs, got []")
            _valid("[load] history:", lambda: Tabulated([r[0] for r in h], [r[1] for r in h]))
        else:
            for k in ("duration",):
                if k not in d:
                    raise SceneError(f"missing required key {k!r} in [load] (kind = \"force\")")
            _one_of(d, ("impulse", "peak"), "load")
            _valid("load", lambda: pulse_history(d.get("shape", "half-sine"), d.get("start", 0.0),
                                                 d["duration"], impulse=d.get("impulse"),
                                                 peak=d.get("peak")))
    else:
        raise SceneError(f"[load] kind must be \"wall\", \"pulse\" or \"force\", "
                         f"got {d['kind']!r}")
    return dict(d)


def _motion(d, body, load):
    """``[motion]``: the frame, checked against the choices and a constrained body (any load:
    a wall scene is a tumbling body, its flights in the frame asked for)."""
    _check_table(d, "motion", {"frame": str})
    out = dict(d)
    if "frame" in out:
        if out["frame"] not in MOTION_FRAMES:
            raise SceneError(f"[motion] frame must be one of {list(MOTION_FRAMES)}, "
                             f"got {out['frame']!r}")
        if out["frame"] != "linear" and body["insert"] is not None:
            free = list(body["insert"]["free"])
            raise SceneError(f"[motion] frame = {out['frame']!r} needs a free body, but "
                             f"[body.insert] constrains it (free = {free}); "
                             "use frame = \"linear\" or remove [body.insert]")
    return out


def _time(d):
    _check_table(d, "time", {"t_end": _NUM, "fs": _NUM, "times": list})
    if "times" in d:
        if "t_end" in d or "fs" in d:
            raise SceneError("[time] times = [...] excludes t_end and fs")
        if not d["times"] or not all(_is(x, _NUM) for x in d["times"]):
            raise SceneError(f"[time] times must be a non-empty array of numbers, got {d['times']!r}")
        return {"times": [float(x) for x in d["times"]]}
    for k in ("t_end", "fs"):
        if k not in d:
            raise SceneError(f"missing required key {k!r} in [time] (or give times = [...])")
        if not d[k] > 0:
            raise SceneError(f"[time] {k} must be positive, got {d[k]!r}")
    return {"t_end": float(d["t_end"]), "fs": float(d["fs"])}


def _sensor(d, i):
    table = f"sensors[{i}]"
    _check_table(d, table, {"name": str, "point": list, "landmark": str, "quantity": str},
                 required=("name",))
    _one_of(d, ("point", "landmark"), table)
    out = dict(d)
    if "point" in d:
        out["point"] = _vec3(d["point"], f"[{table}] point")
    out.setdefault("quantity", "velocity")
    if out["quantity"] not in ("displacement", "velocity", "acceleration"):
        raise SceneError(f"[{table}] quantity must be displacement, velocity or acceleration, "
                         f"got {out['quantity']!r}")
    return out


def builtin_scenes() -> dict:
    """Built-in scene names -> their TOML files (package data in ``modalsuper/workflows/scenes``).

    ``horse-wall``: the paper's experiment (rigid block free along x);
    ``horse-wall-free``: the same horse without the block; ``bar-tap``: a
    bar tapped at one end.
    """
    folder = Path(__file__).resolve().parent / "scenes"
    return {p.stem.replace("_", "-"): p for p in sorted(folder.glob("*.toml"))}


def resolve_scene(name_or_path) -> Path:
    """A scene file path, or the file of a built-in scene name."""
    scenes = builtin_scenes()
    if str(name_or_path) in scenes:
        return scenes[str(name_or_path)]
    path = Path(name_or_path)
    if not path.exists():
        raise FileNotFoundError(f"scene {str(name_or_path)!r} is neither a file nor a built-in "
                                f"scene ({', '.join(scenes)})")
    return path


#: The text of the built-in ``bar-tap`` scene (used in tests and docs).
EXAMPLE = (Path(__file__).resolve().parent / "scenes" / "bar_tap.toml").read_text()
