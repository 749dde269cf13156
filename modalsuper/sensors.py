"""Sensors: points of a body → observation rows; `Signals`: what the sensors record.

A `Sensor` is a named point (coordinates or a landmark of the body) that
records one quantity: displacement (m), velocity (m/s) or acceleration
(m/s²), all three components x, y, z. `SensorSet.from_body` locates the
sensors once and builds the observation matrix ``C`` (3 n_sensors × n_dofs,
CSR): row ``3 i + c`` is component ``c`` of sensor ``i``, the shape functions
of the cell containing it (`modalsuper.geometry.locate.interpolation_matrix`).
``C`` maps nodal displacements to sensor displacements; the same rows map
nodal velocities and accelerations to the sensor's. The response engine
consumes ``SensorSet.modal_rows(phi) = C @ phi``.

`Signals` holds recorded time series with time on the last axis,
``values`` of shape (n_sensors, 3, n_t), as in python-control's time
responses.

Examples
--------
>>> import numpy as np
>>> from modalsuper.geometry import box_mesh
>>> from modalsuper.sensors import Sensor, SensorSet, Signals
>>> body = box_mesh(1.0, 0.5, 0.5, n=2).with_landmarks(tip=[0.9, 0.25, 0.25])
>>> s = SensorSet.from_body(body, [Sensor("tip", landmark="tip"),
...                               Sensor("mid", point=(0.5, 0.25, 0.25))])
>>> s.C.shape, s.units
((6, 81), ('m/s', 'm/s'))
>>> t = np.linspace(0.0, 1e-3, 5)
>>> sig = Signals.from_rows(t, np.zeros((6, 5)), s)
>>> sig["tip"].shape, sig.component("mid", "z").shape
((3, 5), (5,))
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path
from types import MappingProxyType
from typing import Optional, Sequence

import numpy as np
import scipy.sparse as sp

from .geometry.body import Body
from .conventions import UNITS as _UNITS
from .geometry.locate import LOCATE_TOL, interpolation_matrix_from, locate_points

__all__ = [
    "Sensor",
    "SensorSet",
    "Signals",
    "paper_sensors",
    "QUANTITIES",
    "UNITS",
    "PAPER_SENSOR_SITES",
    "COMPONENTS",
]

#: Quantities a sensor can record, in the order of differentiation.
from .conventions import QUANTITIES  # noqa: E402  (re-exported)

#: SI unit of each quantity.
UNITS = MappingProxyType(_UNITS)

#: Component labels (axis 1 of `Signals.values`).
from .conventions import COMPONENTS  # noqa: E402  (re-exported)
from .errors import InputError, InputKeyError, InputTypeError

#: The paper's six velocity sensors, each on the horse landmark of the same name.
PAPER_SENSOR_SITES = ("left_foreleg", "left_hindleg", "nose", "left_ear", "tail", "belly")


def _check_quantity(quantity, name="quantity"):
    if quantity not in QUANTITIES:
        raise InputError(f"{name} must be one of {QUANTITIES}, got {quantity!r}")
    return quantity


def _check_name(name, what="name"):
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{what} must be a non-empty string, got {name!r}")
    return name


def _frozen(a):
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


# -- Sensor -----------------------------------------------------------------------
@dataclass(frozen=True)
class Sensor:
    """A named sensor: a point of the body and the quantity it records.

    Parameters
    ----------
    name : str
        Non-empty, unique within a `SensorSet`.
    point : array_like, shape (3,), optional
        Sensor position, m. Exactly one of `point` and `landmark`.
    landmark : str, optional
        Name of a landmark of the body (resolved by `SensorSet.from_body`).
    quantity : {"displacement", "velocity", "acceleration"}, optional
        What the sensor records, all three components (m, m/s, m/s²);
        default ``"velocity"``.

    Raises
    ------
    ValueError
        Empty name, both or neither of `point` and `landmark`, a point that
        is not 3 finite numbers, or an unknown `quantity`.

    Examples
    --------
    >>> from modalsuper.sensors import Sensor
    >>> Sensor("nose", landmark="nose").quantity
    'velocity'
    >>> Sensor("p", point=(0.1, 0.0, 0.2), quantity="acceleration").units
    'm/s^2'
    """

    name: str
    point: Optional[tuple] = None
    landmark: Optional[str] = None
    quantity: str = "velocity"

    def __post_init__(self):
        _check_name(self.name, "name")
        if (self.point is None) == (self.landmark is None):
            raise InputError(
                f"sensor {self.name!r}: give exactly one of point and landmark, got "
                f"point={self.point!r}, landmark={self.landmark!r}")
        if self.point is not None:
            try:
                p = np.asarray(self.point, dtype=np.float64)
            except (TypeError, ValueError):
                p = None
            if p is None or p.shape != (3,) or not np.all(np.isfinite(p)):
                raise InputError(f"sensor {self.name!r}: point must be 3 finite coordinates "
                                 f"in metres, got {self.point!r}")
            object.__setattr__(self, "point", tuple(float(v) for v in p))
        else:
            _check_name(self.landmark, f"sensor {self.name!r}: landmark")
        _check_quantity(self.quantity, f"sensor {self.name!r}: quantity")

    @property
    def units(self) -> str:
        """SI unit of the recorded quantity: ``"m"``, ``"m/s"`` or ``"m/s^2"``."""
        return UNITS[self.quantity]

    def position(self, body: Body) -> np.ndarray:
        """The sensor's position in `body`.

        Parameters
        ----------
        body : Body
            The body whose landmark a landmark sensor names.

        Returns
        -------
        ndarray, shape (3,)
            Position, m.

        Raises
        ------
        ValueError
            The landmark is not one of the body's (the message lists them).
        """
        if self.point is not None:
            return np.array(self.point)
        if self.landmark not in body.landmarks:
            raise InputError(
                f"sensor {self.name!r}: landmark {self.landmark!r} is not a landmark of the "
                f"body; known landmarks: {sorted(body.landmarks) or 'none'}")
        return np.array(body.landmarks[self.landmark], dtype=np.float64)


def paper_sensors(quantity: str = "velocity") -> tuple:
    """The paper's six sensors, on the horse landmarks of the same names.

    Parameters
    ----------
    quantity : {"displacement", "velocity", "acceleration"}, optional
        Default ``"velocity"`` (the paper's sensors record velocity, m/s).

    Returns
    -------
    tuple of Sensor
        ``left_foreleg, left_hindleg, nose, left_ear, tail, belly``.

    Examples
    --------
    >>> from modalsuper.sensors import paper_sensors
    >>> [s.name for s in paper_sensors()][:3]
    ['left_foreleg', 'left_hindleg', 'nose']
    """
    _check_quantity(quantity)
    return tuple(Sensor(k, landmark=k, quantity=quantity) for k in PAPER_SENSOR_SITES)


# -- SensorSet --------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SensorSet:
    """Located sensors of one body and their observation matrix.

    Build with `SensorSet.from_body`.

    Attributes
    ----------
    sensors : tuple of Sensor
    names : tuple of str
    positions : ndarray, shape (n_sensors, 3)
        Sensor positions, m (read-only).
    quantities : tuple of str
        Recorded quantity per sensor.
    units : tuple of str
        SI unit per sensor (``"m"``, ``"m/s"``, ``"m/s^2"``).
    cells : ndarray of int, shape (n_sensors,)
        Containing cell of each sensor.
    xi : ndarray, shape (n_sensors, 3)
        Reference coordinates of each sensor in its cell.
    C : scipy.sparse.csr_matrix, shape (3 n_sensors, n_dofs)
        Observation matrix: row ``3 i + c`` gives component ``c`` at sensor
        ``i`` from the nodal field (DOF ``3 node + c``). Do not modify it.
    """

    sensors: tuple
    names: tuple
    positions: np.ndarray
    quantities: tuple
    units: tuple
    cells: np.ndarray
    xi: np.ndarray
    C: sp.csr_matrix

    @classmethod
    def from_body(cls, body: Body, sensors: Sequence[Sensor], *,
                  tol: float = LOCATE_TOL) -> "SensorSet":
        """Resolve the sensors' positions in `body` and build ``C`` once.

        Parameters
        ----------
        body : Body
        sensors : sequence of Sensor
            At least one; names must be unique.
        tol : float, optional
            Inside tolerance of `modalsuper.geometry.locate.locate_points`.

        Returns
        -------
        SensorSet

        Raises
        ------
        TypeError
            An entry of `sensors` is not a `Sensor`.
        ValueError
            No sensors, duplicate names, or an unknown landmark (the message
            lists the body's landmarks).
        modalsuper.geometry.locate.OutsideBodyError
            A sensor lies outside the body (named, with its distance to the
            surface in m).

        Examples
        --------
        >>> from modalsuper.geometry import box_mesh
        >>> from modalsuper.sensors import Sensor, SensorSet
        >>> body = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
        >>> SensorSet.from_body(body, [Sensor("a", point=(0.5, 0.5, 0.5))]).C.shape
        (3, 81)
        """
        if not isinstance(body, Body):
            raise InputTypeError(f"body must be a modalsuper.geometry.Body, got {type(body).__name__}")
        if isinstance(sensors, Sensor):
            sensors = [sensors]
        sensors = tuple(sensors)
        if not sensors:
            raise InputError("sensors is empty: give at least one Sensor")
        for k, s in enumerate(sensors):
            if not isinstance(s, Sensor):
                raise InputTypeError(f"sensors[{k}] must be a Sensor, got {type(s).__name__}: {s!r}")
        names = tuple(s.name for s in sensors)
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(f"sensor names must be unique; repeated: {dup}")
        positions = np.array([s.position(body) for s in sensors])
        cells, xi = locate_points(body, positions, tol=tol, names=names)
        C = interpolation_matrix_from(body, cells, xi)
        cells = np.asarray(cells)
        cells.setflags(write=False)
        return cls(sensors=sensors, names=names, positions=_frozen(positions),
                   quantities=tuple(s.quantity for s in sensors),
                   units=tuple(s.units for s in sensors), cells=cells, xi=_frozen(xi), C=C)

    @property
    def n_sensors(self) -> int:
        """Number of sensors."""
        return len(self.sensors)

    @property
    def n_dofs(self) -> int:
        """Number of DOFs of the body (columns of ``C``)."""
        return self.C.shape[1]

    def modal_rows(self, phi) -> np.ndarray:
        """Sensor rows of mode shapes: ``C @ phi``.

        Parameters
        ----------
        phi : array_like, shape (n_dofs, n_modes)
            Mode shapes over the full DOFs (``ModalBasis.phi`` or ``phi0``).

        Returns
        -------
        ndarray, shape (3 n_sensors, n_modes)
            Row ``3 i + c``: component ``c`` of every mode at sensor ``i``
            (dense, C-contiguous). With modal coordinates ``q`` (or ``q'``,
            ``q''``) of shape (n_modes, n_t), ``modal_rows(phi) @ q`` gives
            the sensor displacements (velocities, accelerations).

        Raises
        ------
        ValueError
            `phi` is not 2-D with ``n_dofs`` rows.
        """
        phi = np.asarray(phi)
        if phi.ndim != 2 or phi.shape[0] != self.n_dofs:
            raise InputError(f"phi must have shape (n_dofs={self.n_dofs}, n_modes), "
                             f"got {phi.shape}")
        return np.ascontiguousarray(self.C @ phi)

    def index(self, name: str) -> int:
        """Position of a sensor in the set.

        Parameters
        ----------
        name : str
            Sensor name.

        Returns
        -------
        int
            Its index: rows ``3 i .. 3 i + 2`` of ``C``.

        Raises
        ------
        ValueError
            Unknown name (the message lists the sensors).
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"no sensor {name!r}; sensors: {list(self.names)}") from None

    def signals(self, t, rows) -> "Signals":
        """`Signals` of these sensors from stacked rows (`Signals.from_rows`).

        Parameters
        ----------
        t : array_like, shape (n_t,)
            Sample times, s.
        rows : array_like, shape (3 n_sensors, n_t)
            In the layout of ``C`` (an `Observation`'s ``y``).
        """
        return Signals.from_rows(t, rows, self)

    def __repr__(self) -> str:
        return f"SensorSet({list(self.names)}, quantities={list(self.quantities)})"


# -- Signals ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Signals:
    """Time series recorded by a set of sensors (time on the last axis).

    Parameters
    ----------
    t : array_like, shape (n_t,)
        Sample times, s.
    values : array_like, shape (n_sensors, 3, n_t)
        ``values[i, c, j]``: component ``c`` (x, y, z) at sensor ``i`` and
        time ``t[j]``, in `units`.
    names : sequence of str, length n_sensors
        Unique sensor names.
    positions : array_like, shape (n_sensors, 3)
        Sensor positions, m.
    quantity : {"displacement", "velocity", "acceleration"}
        What every sensor recorded.
    units : str, optional
        Unit of `values`; default the SI unit of `quantity`
        (``"m"``, ``"m/s"``, ``"m/s^2"``).

    Raises
    ------
    ValueError
        Shapes disagree, names are empty or repeated, `t` or `values` are
        not finite, or `quantity` is unknown.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.sensors import Signals
    >>> s = Signals(np.arange(4) * 1e-3, np.ones((2, 3, 4)), ("a", "b"),
    ...             np.zeros((2, 3)), "velocity")
    >>> s.units, s["b"].shape, float(s.component("a", "y")[0])
    ('m/s', (3, 4), 1.0)
    """

    t: np.ndarray
    values: np.ndarray
    names: tuple
    positions: np.ndarray
    quantity: str
    units: Optional[str] = None

    def __post_init__(self):
        t = _frozen(self.t)
        if t.ndim != 1:
            raise InputError(f"t must be 1-D (n_t,), got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            i = int(np.flatnonzero(~np.isfinite(t))[0])
            raise InputError(f"t must be finite (seconds), got t[{i}] = {float(t[i])!r}")
        names = tuple(self.names)
        for n in names:
            _check_name(n, "every name")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(f"names must be unique; repeated: {dup}")
        values = _frozen(self.values)
        want = (len(names), 3, t.size)
        if values.shape != want:
            raise InputError(f"values must have shape (n_sensors, 3, n_t) = {want}, "
                             f"got {values.shape}")
        positions = _frozen(self.positions)
        if positions.shape != (len(names), 3):
            raise InputError(f"positions must have shape (n_sensors, 3) = {(len(names), 3)}, "
                             f"got {positions.shape}")
        _check_quantity(self.quantity)
        units = UNITS[self.quantity] if self.units is None else self.units
        _check_name(units, "units")
        for key, val in (("t", t), ("values", values), ("names", names),
                         ("positions", positions), ("units", units)):
            object.__setattr__(self, key, val)

    @classmethod
    def from_rows(cls, t, rows, sensor_set: SensorSet) -> "Signals":
        """Signals from stacked sensor rows, as the response engine returns them.

        Parameters
        ----------
        t : array_like, shape (n_t,)
            Sample times, s.
        rows : array_like, shape (3 n_sensors, n_t)
            Row ``3 i + c``: component ``c`` at sensor ``i`` (the row layout
            of ``SensorSet.C``), in the sensors' SI unit.
        sensor_set : SensorSet
            The sensors; they must all record the same quantity.

        Returns
        -------
        Signals

        Raises
        ------
        ValueError
            `rows` has the wrong shape, or the sensors record different
            quantities (make one `SensorSet` per quantity).
        """
        if not isinstance(sensor_set, SensorSet):
            raise InputTypeError(f"sensor_set must be a SensorSet, got {type(sensor_set).__name__}")
        t = np.asarray(t, dtype=np.float64)
        rows = np.asarray(rows, dtype=np.float64)
        n_s = sensor_set.n_sensors
        if rows.ndim != 2 or rows.shape != (3 * n_s, t.size):
            raise InputError(f"rows must have shape (3 n_sensors, n_t) = {(3 * n_s, t.size)}, "
                             f"got {rows.shape}")
        kinds = sorted(set(sensor_set.quantities))
        if len(kinds) != 1:
            raise InputError(f"sensor_set mixes quantities {kinds}; Signals holds one quantity "
                             "(build one SensorSet per quantity)")
        return cls(t=t, values=rows.reshape(n_s, 3, t.size), names=sensor_set.names,
                   positions=sensor_set.positions, quantity=kinds[0])

    @property
    def n_sensors(self) -> int:
        """Number of sensors."""
        return len(self.names)

    @property
    def n_t(self) -> int:
        """Number of samples."""
        return self.t.size

    def samples(self, start, stop=None) -> "Signals":
        """The samples ``start:stop`` as new `Signals` (time last).

        Parameters
        ----------
        start : int
            First sample index.
        stop : int, optional
            One past the last (default: to the end).
        """
        sl = slice(int(start), None if stop is None else int(stop))
        return Signals(t=self.t[sl], values=self.values[..., sl], names=self.names,
                       positions=self.positions, quantity=self.quantity, units=self.units)

    def _index(self, name):
        try:
            return self.names.index(name)
        except ValueError:
            raise InputKeyError(f"no sensor {name!r}; sensors: {list(self.names)}") from None

    def __getitem__(self, name: str) -> np.ndarray:
        """The three components of sensor `name`, shape (3, n_t), in `units` (read-only)."""
        return self.values[self._index(name)]

    def component(self, name: str, component) -> np.ndarray:
        """One component of one sensor.

        Parameters
        ----------
        name : str
            Sensor name.
        component : {"x", "y", "z", 0, 1, 2}

        Returns
        -------
        ndarray, shape (n_t,)
            In `units` (read-only view).

        Raises
        ------
        KeyError
            Unknown sensor name (the message lists the names).
        ValueError
            Unknown component.
        """
        if isinstance(component, str) and component in COMPONENTS:
            c = COMPONENTS.index(component)
        elif (isinstance(component, Integral) and not isinstance(component, bool)
              and 0 <= component <= 2):
            c = int(component)
        else:
            raise InputError(f"component must be one of 'x', 'y', 'z', 0, 1, 2, "
                             f"got {component!r}")
        return self.values[self._index(name), c]

    def to_csv(self, directory) -> list:
        """Write one CSV file per sensor, ``<directory>/<name>.csv``.

        Each file has the header ``t,x,y,z`` and one row per sample: time (s)
        and the three components (in `units`), written with 17 significant
        digits, so ``numpy.loadtxt(path, delimiter=",", skiprows=1)`` reads
        the values back exactly.

        Parameters
        ----------
        directory : str or os.PathLike
            Created if missing.

        Returns
        -------
        list of pathlib.Path
            The files written, in sensor order.

        Raises
        ------
        ValueError
            A sensor name cannot be a file name (contains a path separator,
            or is ``"."`` or ``".."``).
        """
        seps = {os.sep, "/"} | ({os.altsep} if os.altsep else set())
        for n in self.names:
            if n in (".", "..") or any(s in n for s in seps) or "\0" in n:
                raise InputError(f"sensor name {n!r} cannot be used as a CSV file name")
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        paths = []
        for i, n in enumerate(self.names):
            path = directory / f"{n}.csv"
            data = np.column_stack([self.t, self.values[i].T])
            np.savetxt(path, data, fmt="%.17g", delimiter=",", header="t,x,y,z", comments="")
            paths.append(path)
        return paths

    def __repr__(self) -> str:
        span = (float(self.t[0]), float(self.t[-1])) if self.t.size else ()
        return (f"Signals({self.quantity} [{self.units}], sensors={list(self.names)}, "
                f"n_t={self.n_t}, t={span} s)")
