"""Scene sweeps: the Cartesian product of parameter values, each point a scene run, on Dask.

``modalsuper sweep SCENE --set load.speed=0.05,0.1,0.2 --set material.E=1e6,2e6 --out DIR``
(`run_sweep`) runs every combination of the values as its own scene:

- each point is the scene with the values set (a dotted ``table.key`` of the TOML, e.g.
  ``load.speed``, ``material.E``, ``body.h``, ``time.t_end``), written to
  ``DIR/point-NNNN/scene.toml`` and run exactly as ``modalsuper run
  DIR/point-NNNN/scene.toml --out DIR/point-NNNN`` would (`run_scene`, `write_results`):
  ``results.h5``, the sensor CSVs and ``run.json`` per point;
- the points run on ``dask.distributed``: a `LocalCluster` by default, or the scheduler at
  `scheduler` (``tcp://host:8786``) for a cluster;
- the modal basis is computed once per distinct body, material and ``[modes]`` on the
  client and shipped to the workers (each stores it in its basis cache under the key a run
  looks up, `modalsuper.modal.cache.basis_key`; no worker solves an eigenproblem);
- a uniform change of the material's E and rho (same body, nu and modes) reuses the basis
  exactly (`scaled_basis`): K scales with E and M with rho, so omega scales with
  ``sqrt(E / rho)`` and the M-normalised shapes with ``rho**-0.5``, with no new eigen-solve
  (with ``[modes] f_max`` only where the scaled basis still covers f_max);
- ``DIR/sweep.csv`` has one row per point (`SWEEP_COLUMNS`, then per sensor its peak value
  and matched modes); a point that fails is a row with its error, the others go on;
  `progress` hears of every point as it ends.

Requires the ``distributed`` extra (``pip install "modalsuper[distributed]"``).
"""

from __future__ import annotations

import copy
import csv
import itertools
import json
import logging
import math
import sys
import time
import traceback
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ..errors import InputError, ModalsuperError

__all__ = ["run_sweep", "parse_assignment", "sweep_points", "point_scene_data", "scaled_basis",
           "dump_toml", "SweepResult", "DaskUnavailableError", "SWEEP_CSV", "SWEEP_COLUMNS"]

log = logging.getLogger(__name__)

#: The table of a sweep, in its output folder.
SWEEP_CSV = "sweep.csv"

#: The columns of every row (the swept parameters come after ``status``; the per-sensor
#: columns last: ``<sensor>.peak``, the largest |value| over time in the sensor's units, and
#: ``<sensor>.modes``, the elastic modes its spectrum's peaks match, space-separated).
#: ``basis``: how the point's basis was obtained ("computed", "cache", "shared" with an
#: earlier point, or "scaled (E x a, rho x b)"); ``worker_eigensolve``: whether the worker
#: had to solve (False when the shipped basis was used).
SWEEP_COLUMNS = ("point", "status", "error", "folder", "run_s", "basis", "worker_eigensolve",
                 "n_modes_used", "n_episodes", "contact_impulse_Ns", "energy_before_J",
                 "energy_after_J")


class DaskUnavailableError(ModalsuperError, ImportError):
    """A sweep is asked for and ``dask.distributed`` cannot be imported."""


# -- the points --------------------------------------------------------------------------
def parse_assignment(text):
    """``"table.key=V1,V2,..."`` as ``("table.key", [V1, V2, ...])``.

    Each value is read as a TOML value (``0.1``, ``2``, ``true``, ``"hann"``); a bare word
    that is not one is taken as a string.

    Parameters
    ----------
    text : str

    Returns
    -------
    key : str
    values : list

    Raises
    ------
    InputError
        No ``=``, an empty key or value, or a key that is not ``table.key``.

    Examples
    --------
    >>> from modalsuper.workflows.sweep import parse_assignment
    >>> parse_assignment("load.speed=0.05,0.1")
    ('load.speed', [0.05, 0.1])
    >>> parse_assignment("body.shape=bar,sphere")
    ('body.shape', ['bar', 'sphere'])
    """
    if not isinstance(text, str) or "=" not in text:
        raise InputError(f"--set must be KEY=V1,V2,... (e.g. load.speed=0.1,0.2), got {text!r}")
    key, _, rhs = text.partition("=")
    key = key.strip()
    parts = key.split(".")
    if len(parts) < 2 or not all(p.strip() for p in parts):
        raise InputError(f"--set key must be table.key (e.g. load.speed, material.E), "
                         f"got {key!r}")
    raw = [v.strip() for v in rhs.split(",")]
    if not raw or any(v == "" for v in raw):
        raise InputError(f"--set {key}= needs comma-separated values without empty ones, "
                         f"got {rhs!r}")
    values = []
    for v in raw:
        try:
            values.append(tomllib.loads(f"v = {v}")["v"])
        except tomllib.TOMLDecodeError:
            values.append(v)
    return key, values


def sweep_points(assignments):
    """The Cartesian product of the assignments, first key slowest.

    Parameters
    ----------
    assignments : sequence of (str, list)
        As `parse_assignment` returns them; keys must differ.

    Returns
    -------
    list of dict
        One ``{key: value}`` per point.

    Examples
    --------
    >>> from modalsuper.workflows.sweep import sweep_points
    >>> sweep_points([("a.x", [1, 2]), ("b.y", ["p", "q"])])
    [{'a.x': 1, 'b.y': 'p'}, {'a.x': 1, 'b.y': 'q'}, {'a.x': 2, 'b.y': 'p'}, {'a.x': 2, 'b.y': 'q'}]
    """
    keys = [k for k, _ in assignments]
    if len(set(keys)) != len(keys):
        raise InputError(f"--set names a key more than once: {keys}")
    if not keys:
        raise InputError("a sweep needs at least one --set KEY=V1,V2,...")
    return [dict(zip(keys, combo)) for combo in itertools.product(*(v for _, v in assignments))]


def point_scene_data(data, point, *, base_dir="."):
    """The scene's TOML data with the point's values set (a deep copy).

    A relative ``[body] mesh`` is made absolute (from `base_dir`, the scene file's folder),
    so the point's scene file can live in another folder.

    Parameters
    ----------
    data : dict
        The parsed scene (``tomllib.load``).
    point : dict
        ``{"table.key": value}`` (`sweep_points`).
    base_dir : path-like, optional

    Returns
    -------
    dict

    Raises
    ------
    InputError
        A key's table is not in the scene or is not a table.
    """
    out = copy.deepcopy(data)
    for key, value in point.items():
        *tables, leaf = key.split(".")
        d = out
        for i, t in enumerate(tables):
            if t not in d:
                d[t] = {}
            d = d[t]
            if not isinstance(d, dict):
                raise InputError(f"--set {key}: [{'.'.join(tables[:i + 1])}] is not a table "
                                 "of the scene")
        d[leaf] = value
    body = out.get("body")
    if isinstance(body, dict) and isinstance(body.get("mesh"), str):
        mesh = Path(body["mesh"])
        body["mesh"] = str(mesh if mesh.is_absolute() else (Path(base_dir) / mesh).resolve())
    return out


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise InputError(f"cannot write {v!r} ({type(v).__name__}) as a TOML value")


def dump_toml(data) -> str:
    """A scene's data as TOML text (tables, sub-tables, arrays of tables, plain values).

    Parameters
    ----------
    data : dict

    Returns
    -------
    str
        ``tomllib.loads(dump_toml(d)) == d`` for the data a scene holds.

    Examples
    --------
    >>> import tomllib
    >>> from modalsuper.workflows.sweep import dump_toml
    >>> d = {"load": {"kind": "wall", "speed": 0.1}, "sensors": [{"name": "a", "point": [0, 0.5, 1]}]}
    >>> tomllib.loads(dump_toml(d)) == d
    True
    """
    lines = []

    def table(d, path):
        plain = {k: v for k, v in d.items() if not isinstance(v, dict)
                 and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        subs = {k: v for k, v in d.items() if k not in plain}
        if path and (plain or not subs):
            lines.append(f"[{'.'.join(path)}]")
        for k, v in plain.items():
            lines.append(f"{json.dumps(k) if not k.replace('_', '').isalnum() else k} = "
                         f"{_toml_value(v)}")
        for k, v in subs.items():
            if isinstance(v, dict):
                table(v, path + [k])
            else:
                for item in v:
                    lines.append(f"[[{'.'.join(path + [k])}]]")
                    for kk, vv in item.items():
                        lines.append(f"{kk} = {_toml_value(vv)}")
        lines.append("")

    table(data, [])
    return "\n".join(lines)


# -- the shared basis ---------------------------------------------------------------------
def scaled_basis(basis, *, E_factor, rho_factor, f_max=None):
    """The basis of the same body with E times `E_factor` and rho times `rho_factor`.

    K scales with E and M with rho (every region by the same factors, nu unchanged), so the
    eigenvectors are the same and ``omega' = sqrt(E_factor / rho_factor) omega``; the
    M'-orthonormal shapes (elastic and H0) are ``phi / sqrt(rho_factor)``. Exact, no
    eigen-solve.

    Parameters
    ----------
    basis : ModalBasis
    E_factor, rho_factor : float
        Positive factors.
    f_max : float, optional
        Keep only the modes up to `f_max` Hz after scaling (a ``[modes] f_max`` scene).

    Returns
    -------
    ModalBasis
        ``info["scaled"]`` records the factors; ``info["sigma"]`` is the scaled shift.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.modal.basis import ModalBasis
    >>> from modalsuper.workflows.sweep import scaled_basis
    >>> b = ModalBasis(omega=np.array([1.0, 2.0]), phi=np.eye(3, 2), phi0=np.eye(3, 1)[:, ::-1],
    ...                rigid_labels=("x",), mode_numbers=np.array([1, 2]))
    >>> s = scaled_basis(b, E_factor=4.0, rho_factor=4.0)
    >>> s.omega.tolist(), float(s.phi[0, 0])
    ([1.0, 2.0], 0.5)
    """
    for name, v in (("E_factor", E_factor), ("rho_factor", rho_factor)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")
    s, c = math.sqrt(E_factor / rho_factor), 1.0 / math.sqrt(rho_factor)
    info = {**basis.info, "scaled": {"E_factor": float(E_factor), "rho_factor": float(rho_factor),
                                     "from_solver": basis.info.get("solver")}}
    if "sigma" in info:
        info["sigma"] = float(info["sigma"]) * E_factor / rho_factor
    info.pop("cache", None)
    info.pop("cache_hit", None)
    out = replace(basis, omega=basis.omega * s, phi=basis.phi * c, phi0=basis.phi0 * c,
                  info=info)
    if f_max is not None:
        keep = out.freq <= f_max
        out = replace(out, omega=out.omega[keep], phi=out.phi[:, keep],
                      mode_numbers=out.mode_numbers[keep])
    return out


def _family(scene):
    """What a basis depends on besides E and rho: body, nu, [modes] (JSON text)."""
    modes = {k: scene.modes.get(k) for k in ("n_modes", "f_max", "solver")}
    return json.dumps([scene.body, scene.material["nu"], modes], sort_keys=True, default=str)


def _bases(scenes, *, cache_dir, say):
    """One basis per distinct (body, material, [modes]): computed once, or scaled.

    Returns ``{index: (entry, how)}`` with `entry` = (key, basis) for each scene index
    that could be planned, and ``{index: error}`` for those that could not.
    """
    from ..modal.cache import basis_key, get_basis
    from .run import build_body, build_model

    done, failed, refs, bodies = {}, {}, {}, {}
    for i, scene in scenes.items():
        try:
            fam = _family(scene)
            E, rho = scene.material["E"], scene.material["rho"]
            n_modes, f_max = scene.modes.get("n_modes"), scene.modes.get("f_max")
            solver = scene.modes.get("solver", "serial")
            if fam not in bodies:
                say(f"building the body of point {i}")
                bodies[fam] = build_body(scene.body)
            body = bodies[fam]
            model = build_model(scene, body)
            key = basis_key(model, n_modes=n_modes, f_max=f_max, solver=solver)
            ref = refs.get(fam)
            same = next((e for e in done.values() if e[0][0] == key), None)
            if same is not None:
                done[i] = (same[0], "shared")
                continue
            if ref is not None:
                (E0, rho0), basis0 = ref
                a, b = E / E0, rho / rho0
                if f_max is None or math.sqrt(a / b) >= 1.0:
                    basis = scaled_basis(basis0, E_factor=a, rho_factor=b, f_max=f_max)
                    done[i] = ((key, basis), f"scaled (E x {a:.6g}, rho x {b:.6g})")
                    continue
            say(f"modal basis for point {i} (E = {E:g} Pa, rho = {rho:g} kg/m^3)")
            basis = get_basis(model, n_modes=n_modes, f_max=f_max, cache_dir=cache_dir,
                              progress=say, solver=solver)
            refs.setdefault(fam, ((E, rho), basis))
            done[i] = ((key, basis), "cache" if basis.info.get("cache_hit") else "computed")
        except Exception as exc:  # a point that cannot be planned is a row, not a crash
            failed[i] = _error_text(exc)
    return done, failed


def _store_basis(entry, cache_dir):
    """Put a shipped basis in this process's basis cache (unless its file is there)."""
    from ..cache import usable_cache_dir
    from ..modal.cache import save_basis

    if entry is None:
        return
    key, basis = entry
    folder = usable_cache_dir(cache_dir, sub="bases", write=True)
    if folder is not None and not (folder / f"{key}.h5").exists():
        save_basis(basis, folder / f"{key}.h5", key)


def _error_text(exc) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


# -- one point, on a worker -------------------------------------------------------------------
def _run_point(index, folder, entry, cache_dir):
    """Run the scene file of one point into its folder; its row (never raises)."""
    t0 = time.perf_counter()
    row = {"point": index, "folder": str(folder)}
    try:
        from .run import check_run, run_scene, write_results
        from .scene import Scene

        _store_basis(entry, cache_dir)
        scene = Scene.from_toml(Path(folder) / "scene.toml")
        check_run(scene, folder)
        result = run_scene(scene, cache=True, cache_dir=cache_dir)
        path = write_results(result, folder)
        row.update(_summary(path, scene, entry[1] if entry else None))
        row["status"] = "ok"
    except Exception as exc:
        row["status"], row["error"] = "failed", _error_text(exc)
        log.debug("point %s failed:\n%s", index, traceback.format_exc())
    row["run_s"] = round(time.perf_counter() - t0, 3)
    return row


def _summary(path, scene, basis):
    """The table's entries of one point, read back from its results.h5."""
    import h5py

    from ..spectra import amplitude_spectrum, find_peaks_spectrum, match_peaks, window_info

    out = {}
    with h5py.File(path, "r") as f:
        info = json.loads(f.attrs["info"])
        out["n_modes_used"] = int(f["modes/used"].shape[0])
        out["worker_eigensolve"] = not info.get("cache_hit")
        if "contact" in f:
            g = f["contact"]
            ep = np.asarray(g["episodes"])
            out["n_episodes"] = int(ep.shape[0])
            out["contact_impulse_Ns"] = float(ep[:, 2].sum()) if ep.size else 0.0
            out["energy_before_J"] = float(g.attrs["energy_before"])
            out["energy_after_J"] = float(g.attrs["energy_after"])
        t = np.asarray(f["time"])
        used = np.asarray(f["modes/used"])
        for name in f["signals"]:
            x = np.asarray(f["signals"][name])
            out[f"{name}.peak"] = float(np.abs(x).max())
            if "fs" not in scene.time or basis is None or t.size < 16:
                continue
            fs = scene.time["fs"]
            comp = int(np.argmax(np.std(x, axis=1)))
            freq, amp = amplitude_spectrum(x[comp], fs)
            peaks = find_peaks_spectrum(freq, amp, f_min=freq[1] if freq.size > 1 else None)
            res = window_info("hann", t.size).resolution_bins * fs / t.size
            sel = np.isin(basis.mode_numbers, used)
            m = match_peaks(peaks.freq, basis.freq[sel], basis.mode_numbers[sel], res)
            out[f"{name}.modes"] = " ".join(str(int(k)) for k in m.modes if k > 0)
    return out


# -- the sweep ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    rows : tuple of dict
        One per point, in point order (`SWEEP_COLUMNS`, the parameters, per-sensor columns).
    csv : Path
        ``sweep.csv``.
    n_failed : int
        Points whose status is ``"failed"``.
    """

    rows: tuple
    csv: Path
    n_failed: int


def _import_dask():
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise DaskUnavailableError(
            f'a sweep needs dask.distributed ({exc}): pip install "modalsuper[distributed]"'
        ) from None
    return Client, LocalCluster, as_completed


def run_sweep(scene_path, assignments, out_dir, *, scheduler=None, n_workers=2,
              cache_dir=None, progress=None) -> SweepResult:
    """Run every point of a sweep on Dask and write one folder per point and ``sweep.csv``.

    Parameters
    ----------
    scene_path : path-like
        The scene file (TOML) or a built-in scene's name (`resolve_scene`).
    assignments : sequence of (str, list) or of str
        ``("table.key", [values])`` pairs, or ``"table.key=V1,V2"`` strings
        (`parse_assignment`).
    out_dir : path-like
        Output folder: ``point-NNNN/`` per point (its ``scene.toml``, ``results.h5``, CSVs,
        ``run.json``) and ``sweep.csv``.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:8786``); default a `LocalCluster`.
    n_workers : int, optional
        Workers of the `LocalCluster` (one thread each).
    cache_dir : path-like, optional
        The basis cache of the client and of the workers (a LocalCluster's share the
        client's by default; remote workers use their own and receive the bases).
    progress : callable, optional
        Called with one line per point as it ends (and at the stages before).

    Returns
    -------
    SweepResult

    Raises
    ------
    DaskUnavailableError
        dask.distributed is not installed.
    InputError
        A bad assignment, `n_workers`, or an output folder that is a file.
    SceneError
        The scene file itself is not valid (a point whose values make it invalid is a
        failed row instead).
    """
    from .scene import Scene, resolve_scene

    say = progress or (lambda msg: None)
    Client, LocalCluster, as_completed = _import_dask()
    if int(n_workers) != n_workers or n_workers < 1:
        raise InputError(f"n_workers must be a positive integer, got {n_workers!r}")
    pairs = [parse_assignment(a) if isinstance(a, str) else tuple(a) for a in assignments]
    points = sweep_points(pairs)
    path = resolve_scene(scene_path)
    Scene.from_toml(path)                                   # the base scene must be valid
    data = tomllib.loads(Path(path).read_text())
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)

    width = max(4, len(str(len(points) - 1)))
    folders, scenes, failed = {}, {}, {}
    for i, point in enumerate(points):
        folder = out / f"point-{i:0{width}d}"
        folders[i] = folder
        try:
            text = dump_toml(point_scene_data(data, point, base_dir=Path(path).parent))
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "scene.toml").write_text(text)
            scenes[i] = Scene.from_toml(folder / "scene.toml")
        except Exception as exc:
            failed[i] = _error_text(exc)
    planned, bad = _bases(scenes, cache_dir=cache_dir, say=say)
    failed.update(bad)

    rows = {}
    for i, err in failed.items():
        rows[i] = {"point": i, "status": "failed", "error": err, "folder": str(folders[i])}
        say(f"point {i + 1}/{len(points)} {points[i]}: failed: {err}")
    todo = [i for i in range(len(points)) if i not in failed]
    if todo:
        cluster = None
        if scheduler is None:
            cluster = LocalCluster(n_workers=int(n_workers), threads_per_worker=1,
                                   processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler)
        try:
            entries = {}
            for i in todo:
                (key, basis), _how = planned[i]
                if key not in entries:
                    entries[key] = client.scatter((key, basis), broadcast=True)
            futures = {client.submit(_run_point, i, str(folders[i]), entries[planned[i][0][0]],
                                     None if cache_dir is None else str(cache_dir),
                                     key=f"sweep-point-{i}-{time.time_ns()}", pure=False): i
                       for i in todo}
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    row = fut.result()
                except Exception as exc:            # a worker died: the point fails alone
                    row = {"point": i, "status": "failed", "error": _error_text(exc),
                           "folder": str(folders[i])}
                row["basis"] = planned[i][1]
                rows[i] = row
                say(f"point {i + 1}/{len(points)} {points[i]}: {row['status']}"
                    + (f" ({row['error']})" if row.get("error") else
                       f" in {row.get('run_s', 0):.1f} s"))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    ordered = []
    for i, point in enumerate(points):
        row = dict(rows[i])
        row.update(point)
        ordered.append(row)
    csv_path = _write_csv(out / SWEEP_CSV, ordered, [k for k, _ in pairs])
    n_failed = sum(r["status"] != "ok" for r in ordered)
    return SweepResult(rows=tuple(ordered), csv=csv_path, n_failed=n_failed)


def _write_csv(path, rows, keys):
    extra = []
    for r in rows:
        for k in r:
            if k not in SWEEP_COLUMNS and k not in keys and k not in extra:
                extra.append(k)
    cols = list(SWEEP_COLUMNS[:2]) + keys + list(SWEEP_COLUMNS[2:]) + sorted(extra)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    tmp.replace(path)
    return path
