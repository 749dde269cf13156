"""The truncation report: measures of what the kept modes leave out, against oracles.

- `pulse_energy_below`: the half-sine's analytic Fourier transform integrated with
  scipy's quad (Parseval), to 2e-3 absolute.
- `static_compliance_kept`: the dense generalised eigen-decomposition (all modes:
  share 1 to 1e-8; N modes: the spectral partial sum over the total, to 1e-8).
"""

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad

from modalsuper.fem import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import ForceHistories, HalfSine, Load, Rectangle
from modalsuper.modal import ModalBasis
from modalsuper.response.truncation import (load_norm2, pulse_energy_below,
                                            static_compliance_kept, truncation_report)


def _half_sine_share(T, f_cut):
    def G2(f):  # |G(f)|^2 of sin(pi t / T) on [0, T]
        w = 2 * np.pi * f
        if abs(w * T - np.pi) < 1e-9:
            return (T / 2) ** 2
        return (np.pi * T * 2 * np.cos(w * T / 2) / (np.pi**2 - (w * T) ** 2)) ** 2
    below = 2 * quad(G2, 0, f_cut, limit=400)[0]
    return below / (T / 2)


@pytest.mark.parametrize("f_cut", [20.0, 80.0, 150.0, 400.0])
def test_pulse_energy_of_a_half_sine(f_cut):
    T = 0.01
    load = Load([1.0], HalfSine(0.0, T, peak=1.0))
    assert pulse_energy_below(load, f_cut) == pytest.approx(_half_sine_share(T, f_cut), abs=2e-3)


def test_pulse_energy_of_force_histories_is_that_of_the_total():
    T = 0.01
    load = Load([1.0, 0.0], Rectangle(0.0, T, peak=2.0))
    fh = ForceHistories(np.eye(2), [0.0, 0.0, T, T], [[0.0, 1.5, 1.5, 0.0], [0.0, 0.5, 0.5, 0.0]])
    for f in (30.0, 300.0):
        assert pulse_energy_below(fh, f) == pytest.approx(pulse_energy_below(load, f), abs=1e-9)
    # a rectangle's energy within its main lobe |f| < 1/T: int_{-1}^{1} sinc^2(pi u) du
    main_lobe = quad(lambda u: np.sinc(u) ** 2, -1.0, 1.0)[0]
    assert pulse_energy_below(load, 1 / T) == pytest.approx(main_lobe, abs=2e-3)


def test_fourier_of_a_long_history_is_the_direct_sum():
    """`_fourier` on a uniform grid (factored exponentials) against the direct breakpoint sum
    (one exponential per frequency and breakpoint, evaluated as written in its docstring)."""
    from modalsuper.response.truncation import _fourier

    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([rng.uniform(0.0, 0.05, 700), [0.02, 0.02]]))   # a jump too
    g = np.abs(rng.normal(size=t.size))
    g[[0, -1]] = 0.0
    w = 2 * np.pi * np.linspace(0.0, 3000.0, 2001)
    c = 0.5 * (t[0] + t[-1])
    h = np.diff(t)
    slope = np.where(h > 0, np.diff(g) / np.where(h > 0, h, 1.0), 0.0)
    dg = np.zeros(t.size)
    dg[0], dg[-1] = g[0], -g[-1]
    dg[:-1] += np.where(h > 0, 0.0, np.diff(g))
    ds = np.zeros(t.size)
    ds[:-1] += slope
    ds[1:] -= slope
    wb = w[1:, None]
    E = np.exp(-1j * wb * (t - c))
    ref = (E @ ds + 1j * wb[:, 0] * (E @ dg)) / (1j * wb[:, 0]) ** 2 * np.exp(-1j * w[1:] * c)
    big = np.abs(w[1:]) * (t[-1] - t[0]) >= 0.05
    got = _fourier(t, g, w)[1:]
    # both carry the rounding of the phases w tau (up to |w| span ~ 1e3 rad) on terms of size
    # (sum |ds| + w sum |dg|) / w^2, which the random slopes make far larger than |G|
    bound = (np.abs(ds).sum() + wb[:, 0] * np.abs(dg).sum()) / wb[:, 0] ** 2
    tol_w = 64 * np.finfo(float).eps * np.abs(w).max() * (t[-1] - t[0]) * bound
    err = np.abs(got - ref)
    assert np.all(err[big] <= tol_w[big]), float((err / tol_w)[big].max())
    # the same grid shuffled is not uniform: the direct sum itself
    perm = rng.permutation(w.size)
    err = np.abs(_fourier(t, g, w[perm]) - _fourier(t, g, w)[perm])
    keep = perm != 0                                   # w = 0 is the moments' series
    assert np.all(err[keep] <= np.concatenate([[0.0], tol_w])[perm][keep])


@pytest.fixture(scope="module")
def box():
    model = FEModel.from_body(box_mesh(0.6, 0.2, 0.2, n=(3, 1, 1), order=2),
                              Material(E=1e6, nu=0.3, rho=1000.0))
    K, M = model.K.toarray(), model.M.toarray()
    lam, X = sla.eigh(K, M)
    return model, np.sqrt(np.maximum(lam[6:], 0)), X[:, 6:]


def test_static_compliance_share_against_the_dense_spectral_sum(box):
    model, omega, X = box
    F = np.zeros(model.n_dofs)
    F[3 * np.argmax(model.body.points[:, 0]) + 1] = 1.0
    load = Load(F, HalfSine(0.0, 0.01, impulse=1.0))
    c = (X.T @ F) ** 2 / omega**2
    full = ModalBasis.compute(model, n_modes=X.shape[1] - 1)
    assert static_compliance_kept(model, full, load, cache=False) == pytest.approx(
        c[:-1].sum() / c.sum(), rel=1e-8)
    five = ModalBasis.compute(model, n_modes=5)
    assert static_compliance_kept(model, five, load, cache=False) == pytest.approx(
        c[:5].sum() / c.sum(), rel=1e-8)
    rep = truncation_report(model, five, load, cache=False)
    assert set(rep) == {"pulse_energy_below_f_max", "static_compliance_kept",
                        "effective_mass_kept", "load_participation_omitted", "f_max_kept_hz",
                        "nyquist_hz"}
    assert rep["f_max_kept_hz"] == pytest.approx(five.freq.max())
    assert 0 < rep["static_compliance_kept"] < 1 and 0 < rep["pulse_energy_below_f_max"] <= 1


def _dense_load_norm2(model, F):
    return float(F @ np.linalg.solve(model.M.toarray(), F))


@pytest.mark.parametrize("where", ["corner", "spread"])
def test_load_norm2_against_the_dense_solve(box, where):
    """`load_norm2` (conjugate gradients) against numpy's dense solve of M x = F, to 1e-10."""
    model = box[0]
    F = np.zeros(model.n_dofs)
    if where == "corner":
        F[3 * np.argmax(model.body.points.sum(axis=1))] = 2.0
    else:
        F[:] = np.random.default_rng(5).normal(size=model.n_dofs)
    assert load_norm2(model, F) == pytest.approx(_dense_load_norm2(model, F), rel=1e-10)
    assert load_norm2(model, np.zeros(model.n_dofs)) == 0.0


def test_load_norm2_falls_back_to_the_factorisation_when_cg_fails(box, monkeypatch):
    import scipy.sparse.linalg as spla

    model = box[0]
    F = np.zeros(model.n_dofs)
    F[7] = 1.0
    calls = []

    def no_convergence(A, b, **kw):
        calls.append(kw)
        return np.zeros_like(b), 5          # info > 0: not converged

    monkeypatch.setattr(spla, "cg", no_convergence)
    assert load_norm2(model, F) == pytest.approx(_dense_load_norm2(model, F), rel=1e-10)
    assert len(calls) == 1


def test_simpson_is_scipys_on_odd_uniform_grids():
    from scipy.integrate import simpson

    from modalsuper.response.truncation import _simpson

    y = np.random.default_rng(5).normal(size=2001)
    assert _simpson(y, 0.25) == pytest.approx(simpson(y, dx=0.25), rel=1e-13)
    with pytest.raises(ValueError, match="odd number"):
        _simpson(y[:-1], 0.25)
