"""What a modal response leaves out: the truncation report (DESIGN.md, rule 4).

`truncation_report(model, basis, load, keep)` states, for the elastic modes
kept (`keep`, a boolean mask over the basis or None for all), measures a
reader can act on:

- ``pulse_energy_below_f_max``: the share of the force history's spectral
  energy ``int |G(f)|^2 df`` below the highest kept frequency (Parseval: of
  ``int g^2 dt``), from the Fourier transform of the history (for a
  `ForceHistories`, of the total force). Close to 1: the pulse cannot drive
  the omitted modes dynamically.
- ``static_compliance_kept``: the share of the load's static (inertia-relief)
  compliance ``F^T G_e F`` that the kept modes carry, ``sum_kept
  (phi_i^T F)^2 / omega_i^2``; the rest is what a static correction would add.
- ``effective_mass_kept``: per rigid motion x .. rz, the fraction of the
  effective mass carried by H0 and the kept modes.
- ``load_participation_omitted``: ``1 - sum_kept p_i^2 / (F^T M^-1 F)``, the
  share of the load's M^-1 norm the kept modes (with H0) do not carry. For a
  concentrated load this is a worst case that ignores the time shape of the
  force (it is dominated by modes far above anything a smooth pulse excites);
  kept for comparison, not as the headline.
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

__all__ = ["truncation_report", "effective_force", "absolute_impulse", "load_norm2",
           "pulse_energy_below", "static_compliance_kept"]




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


#: Relative residual of the conjugate-gradient solve ``M x = F`` in `load_norm2`.
LOAD_NORM_CG_RTOL = 1e-12


def load_norm2(model, F) -> float:
    """``F^T M^-1 F`` (N^2/kg): the load's size in the norm the modes split exactly.

    Solved by conjugate gradients with the diagonal of M as preconditioner (a
    consistent mass matrix is well conditioned once scaled by its diagonal:
    tens of iterations, against a sparse Cholesky factorisation that cost
    about 1 s of the demo horse's 3 s conservation stage), to the relative
    residual `LOAD_NORM_CG_RTOL`; the factorisation (`factorize_spd`) when
    CG does not converge. The error of the quadratic form is of the order of
    the squared residual.
    """
    import inspect

    import scipy.sparse.linalg as spla

    F = np.asarray(F, dtype=np.float64)
    if not np.any(F):
        return 0.0
    M = model.M
    d = M.diagonal()
    if np.all(d > 0):
        inv_d = 1.0 / d
        pre = spla.LinearOperator(M.shape, matvec=lambda r: inv_d * np.ravel(r), dtype=np.float64)
        # scipy >= 1.12 calls the relative tolerance rtol, older versions tol
        tol = "rtol" if "rtol" in inspect.signature(spla.cg).parameters else "tol"
        x, info = spla.cg(M, F, atol=0.0, M=pre, maxiter=2000, **{tol: LOAD_NORM_CG_RTOL})
        if info == 0:
            return float(F @ x)
    return float(F @ factorize_spd(M).solve(F))


def _total_history(load):
    """(t, g) of the load's (total) force history, piecewise linear, N."""
    if isinstance(load, ForceHistories):
        return np.asarray(load.t), load.f.sum(axis=0)
    h = load.history
    pl = h if not hasattr(h, "piecewise_linear") else h.piecewise_linear()
    return np.asarray(pl.t), np.asarray(pl.f)


def _fourier(t, g, w):
    """Exact ``G(w) = int g(t) e^{-i w t} dt`` of a piecewise-linear history, shape (n_w,).

    ``(i w)^2 G = sum_k (ds_k + i w dg_k) e^{-i w tau_k}`` over the breakpoints
    tau_k, with dg_k and ds_k the jumps of g and of its slope there (g is zero
    outside its support). Where ``w * span < 0.05`` that sum cancels, and the
    Taylor series ``G = sum_n (-i w)^n M_n / n!`` of the moments about the
    midpoint is used instead (8 terms, moments exact by Gauss-Legendre).
    """
    t = np.asarray(t, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    c = 0.5 * (t[0] + t[-1])
    span = float(t[-1] - t[0])
    h = np.diff(t)
    seg = h > 0
    slope = np.zeros(h.size)
    slope[seg] = (g[1:] - g[:-1])[seg] / h[seg]
    # jumps of value and slope at each breakpoint of the sequence
    dg = np.zeros(t.size)
    ds = np.zeros(t.size)
    dg[0], dg[-1] = g[0], -g[-1]
    jump = ~seg
    dg[:-1][jump] += g[1:][jump] - g[:-1][jump]
    ds[:-1] += np.where(seg, slope, 0.0)
    ds[1:] -= np.where(seg, slope, 0.0)
    w = np.asarray(w, dtype=np.float64)
    G = np.zeros(w.size, dtype=complex)
    big = np.abs(w) * span >= 0.05
    if big.any():
        wb = w[big]
        S_ds, S_dg = _phase_sums(wb, t - c, ds, dg)
        G[big] = (S_ds + 1j * wb * S_dg) / (1j * wb) ** 2
    if (~big).any():
        x, wq = np.polynomial.legendre.leggauss(6)
        a, hh = t[:-1][seg], h[seg]
        ga = g[:-1][seg]
        tq = a[:, None] + 0.5 * hh[:, None] * (x[None, :] + 1) - c
        gq = ga[:, None] + slope[seg][:, None] * (tq + c - a[:, None])
        wts = 0.5 * hh[:, None] * wq[None, :]
        moments = [float(np.sum(wts * gq * tq**n)) for n in range(8)]
        ws = w[~big]
        G[~big] = sum((-1j * ws) ** n * moments[n] / float(np.prod(np.arange(1, n + 1)))
                      for n in range(8))
    return G * np.exp(-1j * w * c)


def _phase_sums(w, tau, *xs):
    """``sum_j x_j exp(-i w tau_j)`` for each w and each x of `xs`: a tuple of (n_w,) arrays.

    On a uniform grid ``w_k = w_0 + k dw`` (as `pulse_energy_below` samples) the
    exponentials factor as ``exp(-i (w_0 + B m dw) tau) exp(-i r dw tau)`` with
    k = B m + r: about 2 sqrt(n_w) exponentials per breakpoint instead of n_w,
    each product within a few ulps of the direct one (no recurrence). The
    contact's force histories have hundreds of breakpoints and the grid
    thousands of frequencies: the direct sum took 0.15 s per call.
    """
    n = w.size
    dw = (w[-1] - w[0]) / (n - 1) if n > 1 else 0.0
    k = np.arange(n)
    B = int(np.ceil(np.sqrt(n)))
    if n < 64 or not np.allclose(w, w[0] + k * dw, rtol=0.0, atol=1e-13 * np.abs(w).max()):
        E = np.exp(-1j * w[:, None] * tau[None, :])
        return tuple(E @ x for x in xs)
    n_m = -(-n // B)
    anchor = np.exp(-1j * (w[0] + (B * dw) * np.arange(n_m))[:, None] * tau[None, :])
    step = np.exp(-1j * (dw * np.arange(B))[:, None] * tau[None, :])
    return tuple(((anchor * x) @ step.T).ravel()[:n] for x in xs)


def _simpson(y, dx):
    """Composite Simpson's rule on an odd number of equally spaced samples."""
    if y.size % 2 == 0 or y.size < 3:
        raise ValueError(f"_simpson needs an odd number >= 3 of samples, got {y.size}")
    return dx / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum() + 2.0 * y[2:-1:2].sum())


def pulse_energy_below(load, f_hz) -> float:
    """Share of the force history's spectral energy below `f_hz` (two-sided, Parseval).

    Parameters
    ----------
    load : Load or ForceHistories
    f_hz : float
        Frequency, Hz.

    Returns
    -------
    float
        ``int_{|f| < f_hz} |G(f)|^2 df / int g(t)^2 dt`` in [0, 1]: G the
        exact Fourier transform of the piecewise-linear (total) history,
        integrated with Simpson's rule on a grid fine against its
        oscillation; the denominator exact.

    Examples
    --------
    >>> from modalsuper.loads import HalfSine, Load
    >>> load = Load([1.0], HalfSine(0.0, 0.01, impulse=1.0))
    >>> round(pulse_energy_below(load, 150.0), 3), round(pulse_energy_below(load, 5.0), 3)
    (0.995, 0.081)
    """
    t, g = _total_history(load)
    h = np.diff(t)
    seg = h > 0
    a, b = g[:-1][seg], g[1:][seg]
    total = float(np.sum(h[seg] * (a * a + a * b + b * b) / 3.0))
    if total <= 0 or f_hz <= 0:
        return 1.0 if total <= 0 else 0.0
    span = float(t[-1] - t[0])
    n_f = int(max(2001, 2 * int(40 * f_hz * span) + 1))
    f = np.linspace(0.0, float(f_hz), n_f)
    G = _fourier(t, g, 2 * np.pi * f)
    below = 2.0 * float(_simpson(np.abs(G) ** 2, f[1] - f[0]))   # n_f is odd
    return float(np.clip(below / total, 0.0, 1.0))


def static_compliance_kept(model, basis, load, keep=None, *, cache=True) -> float:
    """Share of the load's inertia-relief static compliance carried by the kept modes.

    Parameters
    ----------
    model : FEModel
    basis : ModalBasis
    load : Load or ForceHistories
    keep : ndarray of bool, optional
    cache : bool, optional
        Cache the flexibility ``F^T G_e F`` (`contact_flexibility`).

    Returns
    -------
    float
        ``sum_kept (phi_i^T F)^2 / omega_i^2 / F^T G_e F`` in [0, 1].
    """
    from ..contact.flexibility import contact_flexibility

    keep = np.ones(basis.n_modes, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    F = effective_force(load)
    if not np.any(F):
        return 1.0
    total = float(contact_flexibility(model, F[:, None], cache=cache)[0, 0])
    p = (basis.phi.T @ F)[keep]
    kept = float(np.sum(p**2 / basis.omega[keep] ** 2))
    return float(np.clip(kept / total, 0.0, 1.0)) if total > 0 else 1.0


def truncation_report(model, basis, load, keep=None, *, nyquist_hz=None, cache=True) -> dict:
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
    cache : bool, optional
        Cache the static compliance's factorisation (`static_compliance_kept`).

    Returns
    -------
    dict
        ``pulse_energy_below_f_max``, ``static_compliance_kept``,
        ``effective_mass_kept`` (x .. rz), ``load_participation_omitted`` (all
        dimensionless shares), ``f_max_kept_hz`` (Hz), ``nyquist_hz`` (Hz or
        NaN). Without a load the two load measures are 1.

    Examples
    --------
    >>> import modalsuper as ms
    >>> model = ms.FEModel.from_body(ms.box_mesh(1.0, 0.2, 0.2, n=(2, 1, 1), order=2),
    ...                              ms.Material(E=1e6, nu=0.3, rho=1000.0))
    >>> basis = ms.ModalBasis.compute(model, n_modes=4)
    >>> rep = truncation_report(model, basis, None)
    >>> rep["load_participation_omitted"], round(rep["effective_mass_kept"]["x"], 12)
    (0.0, 1.0)
    >>> from modalsuper.loads import HalfSine, Load, PointForce
    >>> load = Load.build(model.body, PointForce((1.0, 0.1, 0.1)), (1, 0, 0),
    ...                   HalfSine(0.0, 0.05, impulse=1.0))
    >>> rep = truncation_report(model, basis, load, cache=False)
    >>> 0 < rep["static_compliance_kept"] <= 1, rep["pulse_energy_below_f_max"] > 0.9
    (True, True)
    """
    keep = np.ones(basis.n_modes, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    omitted, spectral, static = 0.0, 1.0, 1.0
    f_kept = float(basis.freq[keep].max()) if keep.any() else 0.0
    if load is not None:
        spectral = pulse_energy_below(load, f_kept)
        static = static_compliance_kept(model, basis, load, keep, cache=cache)
        F = effective_force(load)
        Fn2 = load_norm2(model, F)
        p = np.concatenate([basis.phi0.T @ F, (basis.phi.T @ F)[keep]])
        omitted = max(1.0 - float(p @ p) / Fn2, 0.0) if Fn2 > 0 else 0.0
    eff = effective_mass(model, np.hstack([basis.phi0, basis.phi[:, keep]])).sum(axis=0)
    return {
        "pulse_energy_below_f_max": spectral,
        "static_compliance_kept": static,
        "effective_mass_kept": dict(zip(MOTIONS, map(float, eff))),
        "load_participation_omitted": omitted,
        "f_max_kept_hz": f_kept,
        "nyquist_hz": float("nan") if nyquist_hz is None else float(nyquist_hz),
    }
