"""Oracles for an elastic ball hitting a rigid wall: Hertz, and the model's own quasi-static law.

1. Hertz's quasi-static impact (`hertz_impact`)
-----------------------------------------------
A ball of radius R, Young's modulus E, Poisson's ratio nu and density rho
meets a rigid flat at speed v. The contact of a sphere with a rigid
half-space gives ``P = k delta^(3/2)`` with ``E* = E / (1 - nu^2)`` and
``k = (4/3) E* sqrt(R)`` (Johnson, *Contact Mechanics*, CUP 1985, §4.2; the
rigid flat contributes nothing to 1/E*). The centre of mass obeys
``m delta'' = -k delta^(3/2)``; energy conservation gives the maximum approach

    delta_max = (5 m v^2 / (4 k))^(2/5) = (15 m v^2 / (16 E* sqrt(R)))^(2/5),

the contact radius there ``a = sqrt(R delta_max)``, and the duration

    t_c = 2 (delta_max / v) int_0^1 dx / sqrt(1 - x^(5/2))
        = (4/5) B(2/5, 1/2) delta_max / v = 2.94328... delta_max / v

(Johnson 1985, ch. 11: "T = 2.94 delta*/V = 2.87 (m^2 / (R E*^2 V))^(1/5)";
Argatov, Lubricants 12 (2024) 193, eq. 1: Hertz's half-duration
``tau delta_max / v`` with ``tau = int_0^1 dx / sqrt(1 - x^(5/2)) = 1.4716``).
The same number in terms of k is ``t_c = 3.2181 (m^2 / (k^2 v))^(1/5)``
(2.9433 (5/4)^(2/5)); the coefficient 2.94 belongs to ``delta_max / v``,
not to ``(m^2 / (k^2 v))^(1/5)``. `HERTZ_TIME_CONSTANT` is computed from
the Beta function, not typed in.

Hertz assumes a half-space (contact radius a << R) and a quasi-static
contact (duration >> the ball's lowest period). A finite ball is stiffer
than the half-space: the half-space's approach collects the 1/r
displacement field out to infinity, the ball's stops at its centre of mass
(inertia relief); the difference is ``~ P / (E* R)``, relative to
``delta = a^2 / R`` a fraction of order a/R. That is why the tests accept a
larger gap to Hertz at a/R ~ 0.13 than at 0.05 (measured: contact time and
approach about 0.35 a/R and 0.31 a/R below Hertz).

2. The model's quasi-static inertia-relief law (`force_approach`, `quasi_static_impact`)
-----------------------------------------------------------------------------------
The second oracle keeps Hertz's quasi-static assumption and drops the
half-space one, with the project's own FE model: a static normal load
``lam >= 0`` on the candidate nodes, balanced by the rigid-body inertia
(inertia relief: ``u = G_e B lam``, M-orthogonal to H0, so the centre of mass
does not move elastically), against the rigid plane moved by the rigid
approach delta toward the centre:

    gap = g0 - delta + G_c lam >= 0,  lam >= 0,  lam . gap = 0,
    G_c = B^T G_e B  (`modalsuper.contact.contact_flexibility`).

G_c is SPD, so lam(delta) is unique and piecewise linear in delta: constant
active set between the approaches at which a node enters (or leaves) the
contact. `force_approach` follows that path exactly (parametric principal
pivoting: each piece is ``lam_A = G_AA^-1 (delta 1 - g0_A)``, the next
breakpoint is the first inactive gap or active force to reach zero) and
checks the forces inside pieces spread over the path with the project's LCP
solver (`modalsuper.contact.solve_lcp`). ``P(delta) = sum lam`` is then exact,
continuous and piecewise linear (`ForceApproach`). `quasi_static_impact`
integrates ``m x'' = -P(x)``, ``x(0) = 0``, ``x'(0) = v`` with scipy's
`solve_ivp` (DOP853, rtol 1e-10) to the return ``x = 0``: the contact time,
the maximum approach and the rebound speed that a dynamic contact on the same
mesh should reproduce up to its dynamic effects (vibration of the ball:
relative order (T_1 / t_c)^2) and its time step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.integrate import solve_ivp
from scipy.special import beta

__all__ = ["HERTZ_TIME_CONSTANT", "HertzImpact", "hertz_impact", "ForceApproach",
           "force_approach", "QuasiStaticImpact", "quasi_static_impact",
           "contact_directions", "contact_radius_for"]

#: ``t_c v / delta_max`` of Hertz's quasi-static impact: (4/5) B(2/5, 1/2) = 2.943275...
HERTZ_TIME_CONSTANT = 0.8 * float(beta(0.4, 0.5))

#: solve_ivp tolerances of the quasi-static impact.
ODE_RTOL = 1e-10
ODE_ATOL_REL = 1e-12   # times delta_max (position) and v (velocity)

#: Pieces of the force-approach path checked against `solve_lcp`, and the agreement
#: required (largest force difference over the largest force).
N_LCP_CHECKS = 12
LCP_CHECK_RTOL = 1e-9


@dataclass(frozen=True)
class HertzImpact:
    """Hertz's quasi-static impact of a ball on a rigid flat (SI units).

    Attributes
    ----------
    R, E, nu, rho, speed : float
        Radius (m), Young's modulus (Pa), Poisson's ratio, density (kg/m^3),
        approach speed (m/s).
    mass : float
        ``4/3 pi R^3 rho`` unless given, kg.
    """

    R: float
    E: float
    nu: float
    rho: float
    speed: float
    mass: float

    @property
    def E_star(self) -> float:
        """``E / (1 - nu^2)``, Pa."""
        return self.E / (1.0 - self.nu**2)

    @property
    def k(self) -> float:
        """``(4/3) E* sqrt(R)``: P = k delta^(3/2), N/m^(3/2)."""
        return 4.0 / 3.0 * self.E_star * np.sqrt(self.R)

    @property
    def delta_max(self) -> float:
        """Maximum approach ``(5 m v^2 / (4 k))^(2/5)``, m."""
        return (1.25 * self.mass * self.speed**2 / self.k) ** 0.4

    @property
    def a(self) -> float:
        """Contact radius at the maximum approach ``sqrt(R delta_max)``, m."""
        return float(np.sqrt(self.R * self.delta_max))

    @property
    def t_c(self) -> float:
        """Contact time ``HERTZ_TIME_CONSTANT delta_max / v``, s."""
        return HERTZ_TIME_CONSTANT * self.delta_max / self.speed

    @property
    def peak_force(self) -> float:
        """``k delta_max^(3/2)``, N."""
        return self.k * self.delta_max**1.5


def hertz_impact(R, E, nu, rho, speed, mass=None) -> HertzImpact:
    """Hertz's impact of a ball (R m, E Pa, nu, rho kg/m^3) on a rigid flat at `speed` m/s.

    `mass` (kg) defaults to the exact ball's; pass the FE model's to compare
    like with like (a P2 ball's volume is exact to about h^4).

    Examples
    --------
    >>> hz = hertz_impact(0.1, 1e6, 0.3, 1000.0, 0.1)
    >>> round(hz.a / hz.R, 4), round(HERTZ_TIME_CONSTANT, 5)
    (0.129, 2.94328)
    """
    if mass is None:
        mass = 4.0 / 3.0 * np.pi * R**3 * rho
    return HertzImpact(float(R), float(E), float(nu), float(rho), float(speed), float(mass))


def contact_radius_for(a_over_R, R, E, nu, rho):
    """The approach speed (m/s) that gives Hertz's ``a / R = a_over_R``.

    From ``(a/R)^5 = (5 pi / 4) rho v^2 / E*`` (the exact ball's mass).
    """
    E_star = E / (1.0 - nu**2)
    return float(np.sqrt(a_over_R**5 * 4.0 * E_star / (5.0 * np.pi * rho)))


def contact_directions(n_dofs, nodes, normal) -> sp.csc_matrix:
    """B (n_dofs, n_c): the unit `normal` at each node's three DOFs."""
    nodes = np.asarray(nodes)
    normal = np.asarray(normal, dtype=np.float64)
    rows = (3 * nodes[:, None] + np.arange(3)).ravel()
    cols = np.repeat(np.arange(nodes.size), 3)
    return sp.csc_matrix((np.tile(normal, nodes.size), (rows, cols)),
                         shape=(n_dofs, nodes.size))


@dataclass(frozen=True)
class ForceApproach:
    """The exact piecewise-linear static law P(delta) of a body pressed on a rigid plane.

    Attributes
    ----------
    delta : ndarray, shape (n_b,)
        Breakpoints of the rigid approach, m (``delta[0] = 0``, increasing; the
        last is `delta_end`).
    force : ndarray, shape (n_b,)
        Total normal force ``sum lam`` there, N.
    n_active : ndarray of int, shape (n_b - 1,)
        Contact nodes on each piece (between breakpoints j and j + 1).
    nodes : ndarray of int, shape (n_c,)
        The candidate nodes.
    slope_end : float
        dP/d delta of the last piece (extrapolation beyond ``delta[-1]``), N/m.
    """

    delta: np.ndarray
    force: np.ndarray
    n_active: np.ndarray
    nodes: np.ndarray
    slope_end: float

    def __call__(self, x):
        """P at approaches `x` (m): 0 for x <= 0, linear between breakpoints, N."""
        x = np.asarray(x, dtype=np.float64)
        P = np.interp(x, self.delta, self.force)
        beyond = x > self.delta[-1]
        P = np.where(beyond, self.force[-1] + self.slope_end * (x - self.delta[-1]), P)
        return np.where(x > 0, P, 0.0)


def force_approach(model, nodes, normal, delta_end, *, G=None, cache=True, check_lcp=True):
    """P(delta) of `model` pressed against a rigid plane, exactly, for 0 <= delta <= delta_end.

    Parameters
    ----------
    model : FEModel
        Free body (inertia relief through `contact_flexibility`).
    nodes : array_like of int, shape (n_c,)
        Candidate nodes; the plane (normal `normal`, pointing into the body)
        touches the lowest of them at delta = 0.
    normal : array_like, shape (3,)
        Unit wall normal.
    delta_end : float
        Largest rigid approach, m.
    G : ndarray, shape (n_c, n_c), optional
        ``contact_flexibility(model, B)`` if already computed, m/N.
    cache : bool
        Passed to `contact_flexibility` (its on-disk cache, keyed by the model
        and B: the solver's entry for the same candidates is reused).
    check_lcp : bool
        Check the forces inside `N_LCP_CHECKS` pieces spread over the path
        against `solve_lcp` (to `LCP_CHECK_RTOL` of the largest).

    Returns
    -------
    ForceApproach

    Raises
    ------
    AssertionError
        A boundary node within `delta_end` of the plane is not a candidate (a
        plane moved that far could touch it), or the LCP check fails.
    """
    from modalsuper.contact import contact_flexibility, solve_lcp
    from modalsuper.geometry.validate import boundary_nodes

    nodes = np.asarray(nodes, dtype=np.int64)
    normal = np.asarray(normal, dtype=np.float64)
    if G is None:
        G = contact_flexibility(model, contact_directions(model.n_dofs, nodes, normal),
                                cache=cache)
    hgt = model.body.points[nodes] @ normal
    g0 = hgt - hgt.min()
    n = nodes.size
    active = g0 <= 0.0
    delta, ds, fs, sets = 0.0, [0.0], [0.0], []
    eps = 1e-12 * delta_end
    A = np.flatnonzero(active)
    L = sla.cholesky(G[np.ix_(A, A)], lower=True)
    for _ in range(4 * n + 10):
        I = np.flatnonzero(~active)
        s = sla.cho_solve((L, True), np.ones(A.size))   # lam_A = delta s - r on this piece
        r = sla.cho_solve((L, True), g0[A])
        sets.append(A)
        # inactive gaps w_I = c0 - delta c1: the first to close, or an active force to vanish
        GIA = G[np.ix_(I, A)]
        c0 = g0[I] - GIA @ r
        c1 = 1.0 - GIA @ s
        t_in = np.full(I.size, np.inf)
        m = c1 > 0
        t_in[m] = c0[m] / c1[m]
        t_out = np.full(A.size, np.inf)
        m = s < 0
        t_out[m] = r[m] / s[m]
        t_in[t_in <= delta + eps] = np.inf
        t_out[t_out <= delta + eps] = np.inf
        nxt = min(float(t_in.min(initial=np.inf)), float(t_out.min(initial=np.inf)))
        if nxt >= delta_end:
            break
        delta = nxt
        ds.append(delta)
        fs.append(float((delta * s - r).sum()))
        enter, leave = I[t_in <= nxt + eps], A[t_out <= nxt + eps]
        active[enter] = True
        active[leave] = False
        if leave.size:          # refactor; entering nodes only extend the factor
            A = np.flatnonzero(active)
            L = sla.cholesky(G[np.ix_(A, A)], lower=True)
        else:
            L = _extend_cholesky(L, G, A, enter)
            A = np.concatenate([A, enter])
    else:
        raise AssertionError("the force-approach path did not reach delta_end")
    ds.append(float(delta_end))
    fs.append(float((delta_end * s - r).sum()))
    ds, fs = np.array(ds), np.array(fs)
    # the candidates suffice: every boundary node that the plane, moved by delta_end, would
    # reach in the undeformed geometry is one (outside the contact the surface moves away
    # from the wall, so no other node can touch)
    nb = boundary_nodes(model.body.cells)
    reach = nb[model.body.points[nb] @ normal - hgt.min() <= delta_end]
    missing = np.setdiff1d(reach, nodes)
    assert missing.size == 0, \
        (f"candidates too few: {missing.size} boundary nodes within delta_end = "
         f"{delta_end:.4g} m of the plane are not candidates (e.g. {missing[:5].tolist()})")
    if check_lcp:   # the project's LCP solver, cold, inside pieces spread over the path
        for j in np.unique(np.linspace(0, len(sets) - 1, min(N_LCP_CHECKS, len(sets)))
                           .round().astype(int)):
            x = 0.5 * (ds[j] + ds[j + 1])
            A = sets[j]
            ref = np.zeros(n)
            ref[A] = sla.solve(G[np.ix_(A, A)], x - g0[A], assume_a="pos")
            lam, _, _ = solve_lcp(G, g0 - x)
            err = float(np.abs(lam - ref).max() / np.abs(ref).max())
            assert err <= LCP_CHECK_RTOL, \
                f"the path and solve_lcp disagree by {err:.2e} at delta = {x:.6g} m"
    return ForceApproach(ds, fs, np.array([a.size for a in sets]), nodes,
                         float(s.sum()))


def _extend_cholesky(L, G, A, new):
    """The lower Cholesky factor of ``G[A + new, A + new]`` from that of ``G[A, A]``."""
    X = sla.solve_triangular(L, G[np.ix_(A, new)], lower=True)
    Ln = sla.cholesky(G[np.ix_(new, new)] - X.T @ X, lower=True)
    k, j = L.shape[0], new.size
    out = np.zeros((k + j, k + j))
    out[:k, :k] = L
    out[k:, :k] = X.T
    out[k:, k:] = Ln
    return out


@dataclass(frozen=True)
class QuasiStaticImpact:
    """``m x'' = -P(x)`` from ``x = 0``, ``x' = v`` to the return ``x = 0``.

    Attributes
    ----------
    t_c : float
        Contact time, s.
    delta_max : float
        Maximum approach, m.
    rebound_speed : float
        ``-x'(t_c)``, m/s (equal to v for a conservative law, to the ODE tolerance).
    peak_force : float
        ``P(delta_max)``, N.
    """

    t_c: float
    delta_max: float
    rebound_speed: float
    peak_force: float


def quasi_static_impact(law, mass, speed) -> QuasiStaticImpact:
    """Integrate ``mass x'' = -law(x)`` (solve_ivp, DOP853, rtol 1e-10) through one contact.

    Parameters
    ----------
    law : callable
        P(x) in N of the approach x in m (e.g. a `ForceApproach`).
    mass : float
        kg.
    speed : float
        Approach speed, m/s.

    Examples
    --------
    A Hertz law reproduces Hertz's closed form:

    >>> hz = hertz_impact(0.1, 1e6, 0.3, 1000.0, 0.1)
    >>> qs = quasi_static_impact(lambda x: hz.k * max(x, 0.0)**1.5, hz.mass, hz.speed)
    >>> bool(abs(qs.t_c / hz.t_c - 1) < 1e-8), bool(abs(qs.delta_max / hz.delta_max - 1) < 1e-8)
    (True, True)
    """
    m, v = float(mass), float(speed)
    # a time and length scale: the linear spring through P at a guess of the approach
    t_scale = 1.0
    x_scale = v * t_scale
    for _ in range(60):   # find x where (1/2) m v^2 = P(x) x (order of the maximum)
        if float(law(x_scale)) * x_scale > 0.5 * m * v * v:
            break
        x_scale *= 2.0
    t_scale = 4.0 * x_scale / v

    def rhs(t, y):
        return [y[1], -float(law(y[0])) / m]

    def back(t, y):
        return y[0]
    back.terminal, back.direction = True, -1

    def top(t, y):
        return y[1]
    top.direction = -1

    sol = solve_ivp(rhs, (0.0, 100.0 * t_scale), [0.0, v], method="DOP853", rtol=ODE_RTOL,
                    atol=[ODE_ATOL_REL * x_scale, ODE_ATOL_REL * v], events=(back, top),
                    first_step=1e-6 * t_scale)
    assert sol.status == 1 and sol.t_events[0].size, "the quasi-static impact did not end"
    t_c = float(sol.t_events[0][0])
    x_top = float(sol.y_events[1][0][0])
    return QuasiStaticImpact(t_c, x_top, float(-sol.y_events[0][0][1]), float(law(x_top)))
