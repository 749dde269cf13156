"""Figures of the collision and the rigid motion: the contact force and energies, the
centre-of-mass velocity and angular momentum (the paper's Figs. 4-5, for a tumbling body with its
contacts shaded), and the rotation angle.

matplotlib is imported only inside the functions; re-exported by `modalsuper.report.plot`.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ._figures import _array, _components, _figure, _new_axes, _time, _title

__all__ = ["plot_contact", "plot_rigid_motion", "plot_rotation_angle"]


def _gappy(x, name, shape, what):
    """`x` as float64 of `shape`: finite or NaN (a gap, e.g. a contact), never infinite."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of numbers ({what}), got {x!r}") from None
    if a.shape != shape:
        raise InputError(f"{name} must have shape {what}, got shape {a.shape}")
    if np.isinf(a).any():
        raise InputError(f"{name} must be finite or NaN (a gap) ({what})")
    return a


def _contacts(ax, contacts):
    """Shade each (t0, t1) contact interval (gid ``"contact"``)."""
    for k, (c0, c1) in enumerate(contacts):
        ax.axvspan(c0, c1, color="0.8", zorder=0, gid="contact",
                   label="contact" if k == 0 else None)


def _check_contacts(contacts):
    try:
        pairs = [(float(a), float(b)) for a, b in contacts]
    except (TypeError, ValueError):
        raise InputError(f"contacts must be pairs (t0, t1) in s, got {contacts!r}") from None
    if not all(np.isfinite(a) and np.isfinite(b) and a <= b for a, b in pairs):
        raise InputError(f"contacts must be finite pairs with t0 <= t1 (s), got {contacts!r}")
    return pairs


def plot_rigid_motion(t, com_velocity, angular_momentum, *, contacts=(), title=None):
    """Centre-of-mass velocity and angular momentum about it against time (paper Figs. 4-5).

    For a free body bouncing off a wall both are constant on each flight and
    jump at each contact (shaded).

    Parameters
    ----------
    t : array_like, shape (n_t,)
        Times, s.
    com_velocity : array_like, shape (3, n_t)
        Centre-of-mass velocity, m/s (x, y, z green, red, blue); NaN leaves a gap.
    angular_momentum : array_like, shape (3, n_t)
        Angular momentum about the centre of mass, kg m^2/s; NaN leaves a gap
        (e.g. during the contacts, where it is not constant).
    contacts : sequence of (float, float), optional
        Contact intervals, s, shaded in both panels (gid ``"contact"``).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Two panels sharing the time axis.

    Raises
    ------
    ValueError
        Shapes disagree with `t`, infinite values, or a contact that is not an
        ordered pair of finite times.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.report.plot import plot_rigid_motion
    >>> t = np.linspace(0.0, 2.0, 21)
    >>> v = np.where(t < 1.0, -0.1, 0.08) * np.array([[1.0], [0.0], [0.0]])
    >>> fig = plot_rigid_motion(t, v, np.zeros((3, 21)), contacts=[(0.9, 1.1)])
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['com velocity (m/s)', 'angular momentum (kg m²/s)']
    """
    t = _time(t)
    shape, what = (3, t.size), f"(3, n_t) = (3, {t.size})"
    v = _gappy(com_velocity, "com_velocity", shape, what)
    h = _gappy(angular_momentum, "angular_momentum", shape, what)
    contacts = _check_contacts(contacts)
    fig, (a1, a2) = _figure((7.0, 5.0), 2, "plot_rigid_motion")
    a2.sharex(a1)
    for ax, y, label in ((a1, v, "com velocity (m/s)"), (a2, h, "angular momentum (kg m²/s)")):
        _components(ax, t, y)
        _contacts(ax, contacts)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    a1.legend(loc="best", ncols=4, fontsize=8)
    a2.set_xlabel("time (s)")
    if title:
        _title(a1, title)
    return fig


def plot_rotation_angle(t, angle_deg, *, contacts=(), title=None):
    """The rotation angle of the body (from its reference orientation) against time.

    Parameters
    ----------
    t : array_like, shape (n_t,)
        Times, s.
    angle_deg : array_like, shape (n_t,)
        Angle of the rotation R(t), degrees (``arccos((tr R - 1) / 2)``, 0 to 180).
    contacts : sequence of (float, float), optional
        Contact intervals, s, shaded (gid ``"contact"``).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        `angle_deg` not of the shape of `t` or not finite, a bad contact interval.

    Examples
    --------
    >>> import numpy as np
    >>> from modalsuper.report.plot import plot_rotation_angle
    >>> t = np.linspace(0.0, 10.0, 101)
    >>> fig = plot_rotation_angle(t, np.degrees(np.arccos(np.cos(0.5 * t))))
    >>> fig.axes[0].get_ylabel()
    'rotation angle (deg)'
    """
    t = _time(t)
    a = _array(angle_deg, "angle_deg", (1,), f"(n_t,) = ({t.size},) in degrees")
    if a.shape != t.shape:
        raise InputError(f"angle_deg must have shape (n_t,) = ({t.size},), got {a.shape}")
    contacts = _check_contacts(contacts)
    fig, ax = _new_axes(None, (7.0, 3.2))
    ax.plot(t, a, color="black", linewidth=1.0)
    _contacts(ax, contacts)
    ax.set_ylim(0.0, 180.0)
    ax.set_yticks([0, 45, 90, 135, 180])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("rotation angle (deg)")
    ax.grid(True, alpha=0.3)
    if title:
        _title(ax, title)
    return fig


def plot_contact(t, force, t_energy, energies, *, title=None):
    """The contact force and the energy split over the contact, in two panels.

    Parameters
    ----------
    t : array_like, shape (K,)
        Contact grid times, s.
    force : array_like, shape (K,)
        Total normal force, N.
    t_energy : array_like, shape (n,)
        Times of the energies, s.
    energies : mapping of str to array_like, shape (n,)
        Named energies, J (e.g. rigid translation, rigid rotation, elastic);
        their sum is drawn too.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> fig = plot_contact(t, np.sin(np.pi * t), t, {"rigid": 1 - t, "elastic": t})
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['force (N)', 'energy (J)']
    """
    t, force, te = (np.asarray(a, dtype=np.float64) for a in (t, force, t_energy))
    if t.shape != force.shape or t.ndim != 1:
        raise InputError(f"t and force must be 1-D of one shape, got {t.shape} and {force.shape}")
    fig, (a1, a2) = _figure((7.0, 4.6), 2)
    a1.sharex(a2)
    a1.plot(t, force, color="black", lw=1.0)
    a1.set_ylabel("force (N)")
    total = np.zeros_like(te)
    for name, e in energies.items():
        e = np.asarray(e, dtype=np.float64)
        if e.shape != te.shape:
            raise InputError(f"energy {name!r} has shape {e.shape}, t_energy {te.shape}")
        a2.plot(te, e, lw=1.0, label=name.replace("_", " "))
        total = total + e
    a2.plot(te, total, color="black", lw=1.2, ls="--", label="total")
    a2.set_ylabel("energy (J)")
    a2.set_xlabel("t (s)")
    a2.legend(loc="best", fontsize="small")
    if title:
        _title(a1, title)
    return fig
