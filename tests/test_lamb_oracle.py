"""Self-tests of the free-sphere (Lamb 1882) frequency oracle.

The most important check (``test_surface_traction_vanishes``) does not reuse
any formula of the oracle: it builds the Cartesian displacement field of a
returned mode from its potentials, differentiates it numerically in high
precision (mpmath, nested central differences), forms the Cauchy stress and
checks that the traction on the surface ``r = R`` vanishes.
"""

import math

import mpmath as mp
import numpy as np
import pytest

try:
    from tests.oracles.lamb import expand, lamb_frequencies, xi_roots
except ImportError:  # tests/ itself on sys.path
    from oracles.lamb import expand, lamb_frequencies, xi_roots


# ---------------------------------------------------------------------------
# independent high-precision field machinery (mpmath only, no scipy)
# ---------------------------------------------------------------------------
DPS = 50
# Central-difference step.  Three nested levels: truncation ~h^2 = 1e-24,
# rounding ~10^-DPS / h^3 = 1e-14, both far below the 1e-9 acceptance.
H_FD = mp.mpf("1e-12")


def _sph_j(l, x):
    """Spherical Bessel j_l by upward recurrence from the elementary j_0, j_1."""
    j0 = mp.sin(x) / x
    if l == 0:
        return j0
    j1 = mp.sin(x) / x**2 - mp.cos(x) / x
    for n in range(1, l):
        j0, j1 = j1, (2 * n + 1) / x * j1 - j0
    return j1


# generic (no special symmetry) harmonic polynomials of degree 0, 1, 2
_HARMONIC = {
    0: lambda x, y, z: mp.mpf(1),
    1: lambda x, y, z: x + mp.mpf("0.5") * y - mp.mpf("0.2") * z,
    2: lambda x, y, z: x * y + mp.mpf("0.3") * y * z + mp.mpf("0.7") * (x * x - z * z),
}


def _scalar(l, k):
    """p -> j_l(k r) Y_l(p / r) with Y_l = P_l(p) / r^l (a real Y_l^m combination)."""

    def f(p):
        x, y, z = p
        r = mp.sqrt(x * x + y * y + z * z)
        return _sph_j(l, k * r) * _HARMONIC[l](x, y, z) / r**l

    return f


def _partial(F, p, i):
    """d F / d p_i by a central difference (F returns a list)."""
    pp, pm = list(p), list(p)
    pp[i] += H_FD
    pm[i] -= H_FD
    fp, fm = F(pp), F(pm)
    return [(a - b) / (2 * H_FD) for a, b in zip(fp, fm)]


def _grad(f):
    return lambda p: [_partial(lambda q: [f(q)], p, i)[0] for i in range(3)]


def _curl(F):
    def c(p):
        d = [_partial(F, p, i) for i in range(3)]  # d[i][j] = dF_j/dp_i
        return [d[1][2] - d[2][1], d[2][0] - d[0][2], d[0][1] - d[1][0]]

    return c


def _times_position(f):
    def a(p):
        s = f(p)
        return [p[0] * s, p[1] * s, p[2] * s]

    return a


def _field(kind, l, xi, gamma):
    """Displacement field (R = 1) of one potential at dimensionless xi."""
    if kind == "potential":  # grad(j_l(h r) Y), h = gamma xi
        return _grad(_scalar(l, gamma * xi))
    if kind == "shear":  # curl curl(r j_l(k r) Y), k = xi
        return _curl(_curl(_times_position(_scalar(l, xi))))
    if kind == "torsional":  # curl(r j_l(k r) Y)
        return _curl(_times_position(_scalar(l, xi)))
    raise AssertionError(kind)


def _traction(u, p, lam_over_mu):
    """Traction sigma . n / mu on the unit sphere at p (|p| = 1)."""
    d = [_partial(u, p, i) for i in range(3)]  # d[i][j] = du_j/dp_i
    div = d[0][0] + d[1][1] + d[2][2]
    n = p
    t = []
    for j in range(3):
        s = lam_over_mu * div * n[j]
        s += sum((d[i][j] + d[j][i]) * n[i] for i in range(3))
        t.append(s)
    return t


def _surface_points():
    pts = []
    for th, ph in [(0.4, 0.3), (1.3, 2.0), (2.5, 4.6)]:
        th, ph = mp.mpf(th), mp.mpf(ph)
        pts.append([mp.sin(th) * mp.cos(ph), mp.sin(th) * mp.sin(ph), mp.cos(th)])
    return pts


def _vec(u, t_fun, pts):
    return [c for p in pts for c in t_fun(u, p)]


def _relative_residual(kind, l, xi, nu):
    """Dimensionless traction residual of the mode (kind, l) at frequency xi.

    Torsional / breathing: max |t| / (mu xi max |u|) on the surface points.
    Spheroidal l >= 1: |sin| of the angle between the stacked surface
    traction vectors of the potential and the shear fields (zero iff some
    combination of the two is traction-free at every point).
    """
    with mp.workdps(DPS):
        xi = mp.mpf(xi)
        nu = mp.mpf(nu)
        gamma = mp.sqrt((1 - 2 * nu) / (2 * (1 - nu)))  # c_s / c_p
        lam = 2 * nu / (1 - 2 * nu)  # lambda / mu
        pts = _surface_points()

        def trac(u, p):
            return _traction(u, p, lam)

        if kind in ("torsional", "breathing"):
            u = _field("torsional" if kind == "torsional" else "potential", l, xi, gamma)
            t = _vec(u, trac, pts)
            umax = max(mp.norm(u(p)) for p in pts)
            return float(max(abs(c) for c in t) / (xi * umax))
        a = mp.matrix(_vec(_field("potential", l, xi, gamma), trac, pts))
        b = mp.matrix(_vec(_field("shear", l, xi, gamma), trac, pts))
        a, b = a / mp.norm(a), b / mp.norm(b)
        cos = sum(a[i] * b[i] for i in range(a.rows))
        return float(mp.sqrt(max(1 - cos * cos, 0)))


def _first(freqs, family, l):
    return min(f for f, fam, ll, _ in freqs if fam == family and ll == l)


R, E, NU, RHO = 1.7, 7.0e10, 0.3, 2700.0


def _c_s(E, nu, rho):
    return math.sqrt(E / (2 * (1 + nu)) / rho)


@pytest.fixture(scope="module")
def freqs_al():
    return lamb_frequencies(R, E, NU, RHO, n=60)


# ---------------------------------------------------------------------------
# 1. traction-free surface, checked independently
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "family, l, kind",
    [
        ("torsional", 2, "torsional"),
        ("spheroidal", 2, "spheroidal"),
        ("spheroidal", 0, "breathing"),
        ("spheroidal", 1, "spheroidal"),
        ("torsional", 1, "torsional"),
    ],
)
def test_surface_traction_vanishes(freqs_al, family, l, kind):
    f = _first(freqs_al, family, l)
    xi = 2 * math.pi * f * R / _c_s(E, NU, RHO)  # back to omega R / c_s, own c_s
    at_root = _relative_residual(kind, l, xi, NU)
    off_root = _relative_residual(kind, l, 1.03 * xi, NU)
    assert at_root < 1e-6 * off_root, (at_root, off_root)
    assert at_root < 1e-9
    assert off_root > 1e-3


def test_traction_check_detects_wrong_equation():
    """The traction check must reject a root of a plausible but wrong equation.

    ``xi j_2'(xi) + j_2(xi) = 0`` (sign error) and the first zero of j_2
    itself are not torsional l = 2 frequencies.
    """
    j2 = lambda x: _sph_j(2, x)  # noqa: E731
    with mp.workdps(30):
        wrong = mp.findroot(lambda x: x * mp.diff(j2, x) + j2(x), 3.3)
        zero_j2 = mp.findroot(j2, 5.76)
    for xi in (wrong, zero_j2):
        assert _relative_residual("torsional", 2, float(xi), NU) > 1e-3


# ---------------------------------------------------------------------------
# 2. literature / closed-form values
# ---------------------------------------------------------------------------
def test_torsional_l2_closed_form_and_literature():
    with mp.workdps(30):
        # j_2 in elementary functions; condition xi j_2' - j_2 = 0
        j2 = lambda x: ((3 - x * x) * mp.sin(x) - 3 * x * mp.cos(x)) / x**3  # noqa: E731
        ref = float(mp.findroot(lambda x: x * mp.diff(j2, x) - j2(x), 2.5))
    got = xi_roots("torsional", 2, 0.25, 3.0)
    assert got.size == 1
    assert got[0] == pytest.approx(ref, rel=1e-13)
    assert got[0] == pytest.approx(2.5011, abs=1e-4)  # Lamb 1882: ka/pi = 0.7961
    # torsional roots do not depend on nu
    assert xi_roots("torsional", 2, -0.4, 3.0)[0] == pytest.approx(ref, rel=1e-13)


def test_torsional_l1_overtones_are_zeros_of_j2():
    with mp.workdps(30):
        ref = [float(mp.besseljzero(2.5, k)) for k in (1, 2, 3)]
    got = xi_roots("torsional", 1, 0.3, 14.0)
    np.testing.assert_allclose(got, ref, rtol=1e-13)


def test_breathing_mode_closed_form():
    nu = 0.25  # lambda = mu: (lambda + 2 mu) / (4 mu) = 3/4
    with mp.workdps(30):
        xp = mp.findroot(lambda x: x * mp.cot(x) - 1 + mp.mpf(3) / 4 * x**2, 2.5)
        ref = float(xp * mp.sqrt(3))  # xi = xi_p c_p / c_s, c_p / c_s = sqrt(3)
    got = xi_roots("spheroidal", 0, nu, 5.0)
    assert got.size == 1
    assert got[0] == pytest.approx(ref, rel=1e-13)
    assert float(xp) / math.pi == pytest.approx(0.8160, abs=1e-4)  # Lamb 1882
    # general nu: x cot x = 1 - x^2 (lambda + 2 mu) / (4 mu)
    for nu in (-0.5, 0.0, 0.3, 0.45):
        g2 = (1 - 2 * nu) / (2 * (1 - nu))  # (c_s / c_p)^2
        a = 1 / (4 * g2)  # (lambda + 2 mu) / (4 mu)
        with mp.workdps(30):
            x0 = xi_roots("spheroidal", 0, nu, 40.0)[0] * math.sqrt(g2)
            x = mp.findroot(lambda x: x * mp.cot(x) - 1 + a * x**2, x0)
        assert x0 == pytest.approx(float(x), rel=1e-12)


def test_spheroidal_l2_literature():
    got = xi_roots("spheroidal", 2, 0.25, 3.0)
    assert got.size == 1
    # classical 0S2 of a Poisson solid (Lamb 1882: ka/pi ~ 0.840), 2.6399
    assert got[0] == pytest.approx(2.6399, abs=2e-4)
    # and it is the gravest non-rigid mode of the sphere
    low = lamb_frequencies(1.0, 2.5, 0.25, 1.0, n=1)
    assert low[0][1:] == ("torsional", 2, 5)  # 0T2 (2.501) < 0S2 (2.640)
    assert lamb_frequencies(1.0, 2.5, 0.25, 1.0, n=6)[1][1:] == ("spheroidal", 2, 5)


# ---------------------------------------------------------------------------
# 3. structure of the output and input validation
# ---------------------------------------------------------------------------
def test_structure_multiplicities_sorted_no_rigid(freqs_al):
    f = np.array([t[0] for t in freqs_al])
    assert np.all(np.diff(f) >= 0)
    assert np.all(f > 0)
    for freq, fam, l, m in freqs_al:
        assert m == 2 * l + 1
        assert fam in ("spheroidal", "torsional")
        assert l >= (0 if fam == "spheroidal" else 1)
    c_s = _c_s(E, NU, RHO)
    xis = f * 2 * math.pi * R / c_s
    assert xis.min() > 2.0  # no (near-)zero rigid roots; gravest is 0T2
    # the l = 1 families are present only through their nonzero roots
    s1 = [x for x, t in zip(xis, freqs_al) if t[1:3] == ("spheroidal", 1)]
    t1 = [x for x, t in zip(xis, freqs_al) if t[1:3] == ("torsional", 1)]
    assert s1 and t1 and min(s1) > 3.0 and min(t1) == pytest.approx(5.76345919689455, rel=1e-12)
    e = expand(freqs_al)
    assert e.size == sum(t[3] for t in freqs_al)
    assert np.all(np.diff(e) >= 0)


@pytest.mark.parametrize("n", [1, 5, 6, 7, 40])
def test_n_gives_complete_multiplets(n):
    got = lamb_frequencies(R, E, NU, RHO, n=n)
    counts = [t[3] for t in got]
    assert sum(counts) >= n
    assert sum(counts) - counts[-1] < n  # no superfluous multiplet
    full = lamb_frequencies(R, E, NU, RHO, f_max=got[-1][0] * (1 + 1e-12))
    assert got == full[: len(got)]


def test_f_max_is_complete_and_bounded(freqs_al):
    f_max = freqs_al[8][0] * 1.0001
    got = lamb_frequencies(R, E, NU, RHO, f_max=f_max)
    assert all(t[0] <= f_max for t in got)
    assert got == freqs_al[:9]


def test_degree_cutoff_misses_nothing():
    """f_max output equals the union of the per-degree roots over l = 0..25."""
    nu, xi_max = 0.3, 11.0
    c_s = _c_s(1e6, nu, 1000.0)
    to_hz = c_s / (2 * math.pi)
    ref = []
    for l in range(0, 26):
        for fam in ("spheroidal", "torsional"):
            if fam == "spheroidal" or l >= 1:
                ref += [(x * to_hz, fam, l, 2 * l + 1) for x in xi_roots(fam, l, nu, xi_max)]
    ref.sort()
    got = lamb_frequencies(1.0, 1e6, nu, 1000.0, f_max=xi_max * to_hz)
    assert [t[1:] for t in got] == [t[1:] for t in ref]
    np.testing.assert_allclose([t[0] for t in got], [t[0] for t in ref], rtol=1e-14)
    assert max(t[2] for t in got) >= 8  # the cutoff really reaches high l


def test_finer_scan_finds_no_more_roots():
    for nu in (-0.7, 0.49):
        for l in range(0, 4):
            for fam in ("spheroidal", "torsional"):
                if fam == "torsional" and l == 0:
                    continue
                a = xi_roots(fam, l, nu, 12.0)
                b = xi_roots(fam, l, nu, 12.0, step=0.003)
                assert a.size == b.size
                np.testing.assert_allclose(a, b, rtol=1e-12)


def test_lowest_root_increases_with_l():
    """Spot-check the assumption behind the oracle's stopping rule in l."""
    for nu in (-0.9, 0.49):
        for fam in ("spheroidal", "torsional"):
            low = [xi_roots(fam, l, nu, 1.1 * l + 3.0)[0] for l in range(2, 12)]
            assert np.all(np.diff(low) > 0)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(R=0.0), "^R must"),
        (dict(R=-1.0), "^R must"),
        (dict(R=float("nan")), "^R must"),
        (dict(E=0.0), "^E must"),
        (dict(rho=-5.0), "^rho must"),
        (dict(nu=-1.0), "^nu must"),
        (dict(nu=0.5), "^nu must"),
        (dict(nu=0.7), "^nu must"),
        (dict(n=None), "exactly one of f_max and n"),
        (dict(f_max=100.0), "exactly one of f_max and n"),
        (dict(n=0), "^n must"),
        (dict(n=2.5), "^n must"),
        (dict(n=None, f_max=-1.0), "^f_max must"),
    ],
)
def test_bad_inputs_raise(kwargs, word):
    args = dict(R=1.0, E=1e6, nu=0.3, rho=1000.0, f_max=None, n=10)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        lamb_frequencies(**args)


# ---------------------------------------------------------------------------
# 4. scaling
# ---------------------------------------------------------------------------
def test_scaling_with_radius_and_wave_speed():
    base = lamb_frequencies(1.0, 1e6, 0.3, 1000.0, n=40)
    f0 = np.array([t[0] for t in base])
    labels = [t[1:] for t in base]
    big = lamb_frequencies(2.5, 1e6, 0.3, 1000.0, n=40)
    stiff = lamb_frequencies(1.0, 4e6, 0.3, 1000.0, n=40)
    dense = lamb_frequencies(1.0, 1e6, 0.3, 9000.0, n=40)
    for other, factor in ((big, 1 / 2.5), (stiff, 2.0), (dense, 1 / 3.0)):
        assert [t[1:] for t in other] == labels
        np.testing.assert_allclose([t[0] for t in other], f0 * factor, rtol=1e-12)
    # absolute value: 0T2 of R = 1, E = 1e6, nu = 0.3, rho = 1000
    c_s = _c_s(1e6, 0.3, 1000.0)
    assert f0[0] == pytest.approx(2.50113262040940 * c_s / (2 * math.pi), rel=1e-9)
