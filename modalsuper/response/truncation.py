"""What a modal response leaves out: the truncation report (DESIGN.md, rule 4).

`truncation_report(model, basis, load, keep)` states, for the elastic modes
kept (`keep`, a boolean mask over the basis or None for all):

- ``load_participation_omitted``: ``1 - sum_kept p_i^2 / (F^T M^-1 F)``, the
  share of the load's M^-1 norm the kept modes (with H0) do not carry. For a
  concentrated load this is a worst case that ignores the time shape of the
  force (it is dominated by modes far above anything a smooth pulse excites).
- ``effective_mass_kept``: per rigid motion x .. rz, the fraction of the
  effective mass carried by H0 and the kept modes.
- ``f_max_kept_hz`` and, when given, ``nyquist_hz`` of the output.

A `ForceHistories` (several distributions with their own histories, e.g. a
contact force) enters through its nodal impulse divided by its absolute
impulse (`effective_force`).
"""

from __future__ import annotations

import numpy as np

from ..conventions import MOTIONS
from ..linalg import factorize_spd
from ..loads import ForceHistories
from ..modal.basis import effective_mass

__all__ = ["truncation_report", "effective_force", "absolute_impulse", "load_norm2"]


def absolute_impulse(load) -> float:
    """``int |g| dt`` of the load's history, N s (for a ForceHistories, of ``sum |f_c|``)."""
    if load is None:
        return 0.0
    if isinstance(load, ForceHistories):
        t, f = load.t, np.abs(load.f).sum(axis=0)
    else:
        h = load.history
        pl = h if not hasattr(h, "piecewise_linear") else h.piecewise_linear()
        t, f = np.asarray(pl.t), np.abs(np.asarray(pl.f))
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


def effective_force(load) -> np.ndarray:
    """One nodal vector standing for the load's spatial distribution, (n_dofs,) N per N.

    ``load.F`` for a `Load`; for a `ForceHistories` its nodal impulse divided
    by `absolute_impulse`, so that ``phi^T F_eff * absolute_impulse`` is the
    modal kick of each mode.
    """
    if isinstance(load, ForceHistories):
        J = absolute_impulse(load)
        return load.impulse() / J if J > 0 else np.zeros(load.n_dofs)
    return np.asarray(load.F)


def load_norm2(model, F) -> float:
    """``F^T M^-1 F`` (N^2/kg): the load's size in the norm the modes split exactly."""
    F = np.asarray(F, dtype=np.float64)
    if not np.any(F):
        return 0.0
    return float(F @ factorize_spd(model.M).solve(F))


def truncation_report(model, basis, load, keep=None, *, nyquist_hz=None) -> dict:
    """The truncation report of a response (module docstring).

    Parameters
    ----------
    model : FEModel
    basis : ModalBasis
    load : Load, ForceHistories or None
    keep : ndarray of bool, shape (basis.n_modes,), optional
        Elastic modes that entered the response (default: all).
    nyquist_hz : float, optional
        Nyquist frequency of the output, Hz.

    Returns
    -------
    dict
        ``load_participation_omitted`` (-), ``effective_mass_kept`` (x .. rz),
        ``f_max_kept_hz`` (Hz), ``nyquist_hz`` (Hz or NaN).

    Examples
    --------
    >>> import modalsuper as ms
    >>> model = ms.FEModel.from_body(ms.box_mesh(1.0, 0.2, 0.2, n=(2, 1, 1), order=2),
    ...                              ms.Material(E=1e6, nu=0.3, rho=1000.0))
    >>> basis = ms.ModalBasis.compute(model, n_modes=4)
    >>> rep = truncation_report(model, basis, None)
    >>> rep["load_participation_omitted"], round(rep["effective_mass_kept"]["x"], 12)
    (0.0, 1.0)
    """
    keep = np.ones(basis.n_modes, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    omitted = 0.0
    if load is not None:
        F = effective_force(load)
        Fn2 = load_norm2(model, F)
        p = np.concatenate([basis.phi0.T @ F, (basis.phi.T @ F)[keep]])
        omitted = max(1.0 - float(p @ p) / Fn2, 0.0) if Fn2 > 0 else 0.0
    eff = effective_mass(model, np.hstack([basis.phi0, basis.phi[:, keep]])).sum(axis=0)
    return {
        "load_participation_omitted": omitted,
        "effective_mass_kept": dict(zip(MOTIONS, map(float, eff))),
        "f_max_kept_hz": float(basis.freq[keep].max()) if keep.any() else 0.0,
        "nyquist_hz": float("nan") if nyquist_hz is None else float(nyquist_hz),
    }
