"""The one HDF5 results writer: signals, contact, JSON attributes, atomic files.

`write_h5(path, fill)` writes a file atomically (`modalsuper.cache.atomic_path`):
``fill(h5file)`` puts the content in; the file appears complete or not at
all. `write_signals` and `write_contact` are the layouts every writer shares
(`modalsuper.workflows.run.write_results`, the demo's ``results.h5``);
`jsonable` turns a summary into plain JSON values (NaN and inf become None).

Layouts::

    <group>/<key>/<sensor>   (3, n_t); attrs quantity, units, position (3,)
    <group>/contact/time     (K,) s
    <group>/contact/force    (K,) N, total normal force
    <group>/contact/episodes (n_episodes, 3): t_start (s), t_end (s), impulse (N s)
    <group>/contact attrs: energy_before, energy_after, work (J), max_penetration (m),
                           rebound_velocity (3,) m/s, stability, dt (s), n_modes_contact
    <group>/rigid/com        (3, n_t) m, centre of mass
    <group>/rigid/rotation   (3, 3, n_t): R maps reference vectors relative to the centre
                             of mass to current ones (``rotation[:, :, j]`` at time j)
    <group>/rigid/omega      (3, n_t) rad/s, angular velocity in the inertial frame
    <group>/rigid attrs: angular_momentum (3,) N m s about the centre of mass after the
                         last load or contact, coupling (JSON: the floating frame's
                         estimates), frame (the model used), note (the motion's note)
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..cache import atomic_path

__all__ = ["write_h5", "write_signals", "write_contact", "write_rigid", "jsonable"]


def jsonable(x):
    """`x` with numpy values turned into JSON values (non-finite floats into None).

    >>> import numpy as np
    >>> jsonable({"a": np.arange(2), "b": np.float64("nan"), 3: (np.int64(1), True)})
    {'a': [0, 1], 'b': None, '3': [1, True]}
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if hasattr(x, "to_dict"):
        return jsonable(x.to_dict())
    return x


def write_h5(path, fill):
    """Write the HDF5 file `path` atomically; ``fill(f)`` writes the content.

    Parameters
    ----------
    path : path-like
    fill : callable
        Called with the open ``h5py.File``.

    Returns
    -------
    Path
    """
    import h5py

    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            fill(f)
    return path


def write_signals(group, signals, key="signals") -> None:
    """Write the sensors of `signals` under ``group[key]`` (module docstring).

    Parameters
    ----------
    group : h5py.Group or h5py.File
    signals : Signals
    key : str, optional
    """
    for i, name in enumerate(signals.names):
        d = group.create_dataset(f"{key}/{name}", data=signals.values[i])
        d.attrs["quantity"] = signals.quantity
        d.attrs["units"] = signals.units
        d.attrs["position"] = np.asarray(signals.positions[i])


def write_contact(group, contact) -> None:
    """Write a `ContactResult` under ``group["contact"]`` (module docstring).

    Parameters
    ----------
    group : h5py.Group or h5py.File
    contact : ContactResult
    """
    g = group.create_group("contact")
    g.create_dataset("time", data=contact.t)
    g.create_dataset("force", data=contact.total_force)
    g.create_dataset("episodes", data=np.array(
        [[e.t_start, e.t_end, e.impulse] for e in contact.episodes]).reshape(-1, 3))
    g.attrs["energy_before"] = contact.energy_before
    g.attrs["energy_after"] = contact.energy_after
    g.attrs["work"] = contact.work
    g.attrs["max_penetration"] = max(contact.max_penetration, contact.max_penetration_mid)
    g.attrs["rebound_velocity"] = np.asarray(contact.rebound_velocity)
    g.attrs["stability"] = contact.stability
    g.attrs["dt"] = contact.dt
    g.attrs["n_modes_contact"] = contact.n_modes_contact


def write_rigid(group, rigid) -> None:
    """Write a rigid-motion record under ``group["rigid"]`` (module docstring).

    Parameters
    ----------
    group : h5py.Group or h5py.File
    rigid : dict
        ``com`` (3, n_t), ``rotation`` (3, 3, n_t), ``omega`` (3, n_t),
        ``angular_momentum`` (3,), ``coupling`` (dict), ``frame`` (str),
        ``note`` (str), as `modalsuper.workflows.motion.rigid_record` makes it.
    """
    g = group.create_group("rigid")
    for key in ("com", "rotation", "omega"):
        g.create_dataset(key, data=np.asarray(rigid[key], dtype=np.float64))
    g.attrs["angular_momentum"] = np.asarray(rigid["angular_momentum"], dtype=np.float64)
    g.attrs["coupling"] = json.dumps(jsonable(rigid["coupling"]))
    g.attrs["frame"] = str(rigid["frame"])
    g.attrs["note"] = str(rigid["note"])
