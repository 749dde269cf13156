"""Tests of `modalsuper.spectra`: sums of sines, windows, matching, and a free P2 bar.

The bar (1 m x 0.1 m x 0.1 m, P2, 30 modes up to 246 Hz) is hit at one end
along x, 2 cm off the axis in y, while flying at -0.1 m/s: the impulse
reverses its momentum and sets it spinning, so the sensor signals carry a
rigid translation and rotation that `elastic_signals` must remove exactly.
"""

from __future__ import annotations

import doctest
import warnings

import numpy as np
import pytest
import scipy.linalg as sla

from modalsuper import spectra as S
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import HalfSine, Load, PointForce
from modalsuper.modal.basis import ModalBasis
from modalsuper.response.modal import modal_response, observe
from modalsuper.sensors import Sensor, SensorSet, Signals

RNG = np.random.default_rng(20240607)


def test_docstring_examples_run():
    res = [doctest.testmod(m, optionflags=doctest.NORMALIZE_WHITESPACE)
           for m in (S, S.signal, S.peaks, S.lines, S.identification)]
    assert sum(r.failed for r in res) == 0 and sum(r.attempted for r in res) >= 8


# -- windows ------------------------------------------------------------------------------
@pytest.mark.parametrize("window, a1, cg, enbw, loss_db, bw6, side_db", [
    # Harris (1978), Table 1: coherent gain, ENBW (bins), scalloping loss (dB),
    # 6-dB bandwidth (bins), highest side lobe (dB); a1: the cosine coefficient
    ("boxcar", 0.00, 1.00, 1.00, 3.92, 1.21, -13.3),
    ("hann", 0.50, 0.50, 1.50, 1.42, 2.00, -31.5),
    ("hamming", 0.46, 0.54, 1.36, 1.75, 1.81, -42.7),  # Harris prints 1.78 dB
])
def test_window_info_against_harris(window, a1, cg, enbw, loss_db, bw6, side_db):
    w = S.window_info(window, 1000)
    assert w.coherent_gain == pytest.approx(cg, abs=5e-3)
    assert w.enbw_bins == pytest.approx(enbw, abs=5e-3)
    assert -20 * np.log10(1 - w.scalloping_loss) == pytest.approx(loss_db, abs=0.01)
    # a0 - a1 cos: W(1/2) / W(0) = (a0 sinc(1/2) + a1 / 2 (sinc(-1/2) + sinc(3/2))) / a0
    a0 = 1.0 - a1
    half = (a0 * np.sinc(0.5) + 0.5 * a1 * (np.sinc(-0.5) + np.sinc(1.5))) / a0
    assert 1 - w.scalloping_loss == pytest.approx(half, abs=1e-5)
    assert w.resolution_bins == pytest.approx(bw6, abs=0.01)
    assert 20 * np.log10(w.sidelobe_level) == pytest.approx(side_db, abs=0.1)


def test_zero_padding_reduces_scalloping_not_resolution():
    a, b = S.window_info("hann", 1000), S.window_info("hann", 1000, nfft=4000)
    assert b.scalloping_loss < a.scalloping_loss / 10
    assert b.resolution_bins == a.resolution_bins


# -- sums of sines -------------------------------------------------------------------------
def _tones(fs, n, freqs, amps, phases):
    t = np.arange(n) / fs
    return sum(a * np.cos(2 * np.pi * f * t + p) for f, a, p in zip(freqs, amps, phases))


@pytest.mark.parametrize("window, pad", [("hann", 1), ("hann", 4), ("boxcar", 1)])
def test_sum_of_sines_frequencies_and_amplitudes(window, pad):
    fs, n = 1000.0, 2000
    df = fs / n
    # well-separated tones (>= 40 bins), off the bins by a random fraction
    freqs = np.array([41.0, 97.0, 180.0, 263.0, 377.0]) + RNG.uniform(0, 1, 5) * df
    amps = np.array([1.0, 0.3, 2.0, 0.15, 0.7])
    x = _tones(fs, n, freqs, amps, RNG.uniform(0, 2 * np.pi, 5))
    f, a = S.amplitude_spectrum(x, fs, window=window, nfft=pad * n)
    wi = S.window_info(window, n, pad * n)
    # zero padding draws the side lobes as local maxima: the prominence must exceed them
    prom = 0.05 if pad == 1 else max(0.05, 1.05 * wi.sidelobe_level)
    p = S.find_peaks_spectrum(f, a, prominence=prom)
    assert p.freq.size == 5
    bin_hz = fs / (pad * n)
    assert np.all(np.abs(p.freq - freqs) <= 0.5 * bin_hz + 1e-12)  # the nearest bin
    # leakage of the other tones (side lobes far out) and of the -f image
    leak = (2e-3 if window == "boxcar" else 2e-5) * amps.sum()
    assert np.all(p.amplitude >= amps * (1 - wi.scalloping_loss) - leak)
    assert np.all(p.amplitude <= amps + leak)


def test_half_bin_tone_shows_the_scalloping_loss():
    fs, n = 1000.0, 1000
    for window in ("hann", "boxcar"):
        x = _tones(fs, n, [200.5], [1.0], [0.0])
        f, a = S.amplitude_spectrum(x, fs, window=window)
        loss = S.window_info(window, n).scalloping_loss
        assert a.max() == pytest.approx(1 - loss, abs=2e-3)  # image leakage at 401 bins


def test_refined_peaks():
    fs, n = 1000.0, 1000
    for off in np.linspace(0, 0.5, 6):
        x = _tones(fs, n, [123.0 + off], [2.0], [0.4])
        p = S.find_peaks_spectrum(*S.amplitude_spectrum(x, fs), refine=True)
        assert abs(p.freq[0] - 123.0 - off) < 0.02
        assert 2.0 <= p.amplitude[0] + 1e-9 and p.amplitude[0] <= 2.0 * 1.04


@pytest.mark.parametrize("n", [1000, 1001])
def test_parseval_boxcar_no_padding(n):
    x = RNG.standard_normal(n) + 0.3
    f, a = S.amplitude_spectrum(x, 500.0, window="boxcar", detrend=False)
    inner = slice(1, -1) if n % 2 == 0 else slice(1, None)
    power = a[0] ** 2 + 0.5 * np.sum(a[inner] ** 2) + (a[-1] ** 2 if n % 2 == 0 else 0.0)
    assert power == pytest.approx(np.mean(x**2), rel=1e-12)
    assert f[1] == pytest.approx(500.0 / n) and f[-1] <= 250.0


def test_axis_and_detrend():
    fs, n = 1000.0, 1000
    t = np.arange(n) / fs
    x = np.stack([np.sin(2 * np.pi * 50 * t) + 3.0, 2 * np.sin(2 * np.pi * 50 * t) + 5 * t])
    f, a = S.amplitude_spectrum(x.T, fs, axis=0, detrend="linear")
    assert a.shape == (501, 2)
    assert a[50].tolist() == pytest.approx([1.0, 2.0], rel=1e-3)
    # the ramp is gone; what is left is the sine's own least-squares slope (-0.038 / s),
    # which the linear detrend removes with it and which leaks into the lowest bins
    assert a[:3].max() < 0.02
    _, a_const = S.amplitude_spectrum(x[1], fs)
    assert a_const[1] > 0.5  # a ramp left in leaks into the low bins
    _, a_raw = S.amplitude_spectrum(x[0], fs, detrend=False)
    assert a_raw[0] == pytest.approx(3.0, rel=1e-12)


def test_tone_above_nyquist_shows_folded():
    fs, n = 200.0, 2000
    for f_true, f_fold in ((130.0, 70.0), (260.5, 60.5), (395.0, 5.0)):
        assert S.alias_frequency(f_true, fs) == pytest.approx(f_fold)
        p = S.find_peaks_spectrum(*S.amplitude_spectrum(_tones(fs, n, [f_true], [1.0], [0.2]),
                                                        fs))
        assert p.freq.tolist() == pytest.approx([f_fold], abs=0.5 * fs / n)


def test_alias_warning_names_the_folded_frequency():
    fs, n = 200.0, 2000
    line = S.LineSpectrum(freq=[30.0, 130.0, 410.0], amplitude=[[1.0, 0.4, 1e-5]] * 3,
                          mode_numbers=[1, 2, 3], quantity="velocity", sensors=("a",))
    with pytest.warns(S.AliasWarning, match=r"mode 2 \(130 Hz -> 70 Hz"):
        out = S.check_aliasing(line, fs)
    assert out == [S.AliasedMode(2, 130.0, 70.0, 0.4)]  # mode 3 is below the threshold
    # identify: the folded peak is explained by mode 2
    x = _tones(fs, n, [30.0, 130.0], [1.0, 0.4], [0.0, 1.0])
    sigs = Signals(np.arange(n) / fs, np.stack([x, 0 * x, 0 * x])[None], ("a",),
                   np.zeros((1, 3)), "velocity")
    basis = type("B", (), {"mode_numbers": np.array([1, 2, 3])})()
    with pytest.warns(S.AliasWarning):
        r = S.identify(sigs, basis, line)["a"]
    assert r["matched_modes"] == [1, 2] and r["peaks_hz"] == pytest.approx([30, 70], abs=1e-3)
    assert r["precision"] == 1.0 and r["recall"] == 1.0
    assert any("mode 2 (130 Hz) aliased" in s for s in r["notes"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert S.check_aliasing(line, 1000.0) == []


# -- resolution and matching -------------------------------------------------------------------
@pytest.mark.parametrize("sep_bins, n_peaks", [(1.5, 1), (3.0, 2)])
def test_two_tones_resolved_beyond_the_6db_width(sep_bins, n_peaks):
    fs, n = 1000.0, 1000
    f1 = 200.25
    f2 = f1 + sep_bins * fs / n
    f, a = S.amplitude_spectrum(_tones(fs, n, [f1, f2], [1.0, 1.0], [0.0, 0.0]), fs,
                                nfft=8 * n)
    p = S.find_peaks_spectrum(f, a)
    assert p.freq.size == n_peaks
    res = S.window_info("hann", n).resolution_hz(fs)
    m = S.match_peaks(p.freq, [f1, f2], [4, 5], res, duration=n / fs)
    if n_peaks == 1:
        assert set(m.candidates[0]) == {4, 5} and not m.resolved[0]
        assert m.clusters == ((4, 5),)
        need = 2.0 / (f2 - f1)  # T >= k / df, k = 2 bins for Hann
        assert f"{need:.4g} s" in m.notes[0] and "too short" in m.notes[0]
    else:
        assert m.modes.tolist() == [4, 5] and m.resolved.all() and m.clusters == ()


def test_match_peaks_tight_cluster():
    # six lowest modes within 3 %, as a test horse has them
    f = 20.0 * (1 + np.array([0.0, 0.004, 0.011, 0.017, 0.024, 0.029]))
    numbers = np.arange(1, 7)
    m = S.match_peaks([20.1, 20.45, 26.0], f, numbers, 0.5, duration=4.0)
    assert m.modes.tolist() == [2, 5, 0] and np.isnan(m.modal_hz[2])
    assert m.clusters == ((1, 2, 3, 4, 5, 6),)
    assert len(m.candidates[0]) > 1 and m.candidates[2] == ()
    need = 4.0 * 0.5 / np.min(np.diff(f))
    assert f"{need:.4g} s" in m.notes[0]
    # the same cluster with a record long enough: every mode alone
    m = S.match_peaks(f, f, numbers, 0.05)
    assert m.modes.tolist() == numbers.tolist() and m.resolved.all() and m.notes == ()


def test_precision_recall_counts_unresolvable_groups_once():
    pr = S.precision_recall([10.0, 20.1, 55.0], [10.0, 10.1, 20.0, 40.0], 0.5)
    assert pr.precision == pytest.approx(2 / 3) and pr.recall == pytest.approx(2 / 3)
    assert pr.explained.tolist() == [True, True, False]
    assert pr.found.tolist() == [True, True, True, False]


@pytest.mark.parametrize("detected, predicted, precision, recall, explained, found", [
    # two peaks on one line, one stray: 2 of 3 peaks explained, 1 of 4 lines found
    ([10.0, 10.1, 55.0], [10.05, 20.0, 30.0, 40.0], 2 / 3, 1 / 4, [1, 1, 0], [1, 0, 0, 0]),
    # every line found, most peaks unexplained
    ([10.0, 20.0, 30.0, 40.0], [20.0], 1 / 4, 1.0, [0, 1, 0, 0], [1]),
    # every peak explained, most lines missed
    ([20.0], [10.0, 20.0, 30.0], 1.0, 1 / 3, [1], [0, 1, 0]),
    # a group of two lines closer than the resolution is one line, found once
    ([10.0, 99.0], [10.0, 10.4, 30.0], 1 / 2, 1 / 2, [1, 0], [1, 1, 0]),
    # the tolerance is inclusive: 0.5 Hz off with a 0.5 Hz resolution still matches
    ([10.5, 31.0], [10.0, 30.0], 1 / 2, 1 / 2, [1, 0], [1, 0]),
])
def test_precision_and_recall_differ(detected, predicted, precision, recall, explained, found):
    pr = S.precision_recall(detected, predicted, 0.5)
    assert pr.precision == pytest.approx(precision, rel=1e-15)
    assert pr.recall == pytest.approx(recall, rel=1e-15)
    assert pr.explained.tolist() == [bool(v) for v in explained]
    assert pr.found.tolist() == [bool(v) for v in found]


def test_precision_recall_with_nothing_to_divide_by():
    none_found = S.precision_recall([], [1.0, 5.0], 0.5)  # lines predicted, no peak
    assert np.isnan(none_found.precision) and none_found.recall == 0.0
    nothing_predicted = S.precision_recall([1.0, 5.0], [], 0.5)  # peaks, no line
    assert nothing_predicted.precision == 0.0 and np.isnan(nothing_predicted.recall)
    both = S.precision_recall([], [], 0.5)
    assert np.isnan(both.precision) and np.isnan(both.recall)


# -- a free spring-mass chain: the discrete bar with its line spectrum in closed form -------------
# n equal masses m joined by n - 1 springs s, free at both ends: omega_k = 2 sqrt(s / m)
# sin(k pi / (2 n)), phi_k(j) = sqrt(2 / (m n)) cos(k pi (j - 1/2) / n), k = 1 .. n - 1,
# j = 1 .. n. An impulse J on mass 1 at t = 0 gives qd_k(0) = J phi_k(1): mass j moves at
# v_j(t) = sum_k J phi_k(1) phi_k(j) cos(omega_k t) (elastic part), so its velocity line of
# mode k is |J phi_k(1) phi_k(j)|. With n = 9: the centre mass (j = 5) is a node of every odd
# mode; mass 2 is a node of mode 3 (cos(3 pi 1.5 / 9) = 0); at mass 1 the line of mode 8 is
# cos^2(8 pi / 18) / cos^2(pi / 18) = 3 % of the largest, below the 5 % prominence.
CHAIN_N, CHAIN_M = 9, 1.0
CHAIN_S = (np.pi * 10.0 / np.sin(np.pi / 18)) ** 2 * CHAIN_M  # f_1 = 10 Hz
CHAIN_SENSORS = {"end": 1, "second": 2, "centre": 5}          # sensor -> mass (from 1)
CHAIN_MATCHED = {"end": [1, 2, 3, 4, 5, 6, 7], "second": [1, 2, 4, 5, 6, 7, 8],
                 "centre": [2, 4, 6, 8]}
CHAIN_FS, CHAIN_N_T, CHAIN_T0 = 200.0, 800, 0.37  # 4 s from t0: bins of 0.25 Hz


@pytest.fixture(scope="module")
def chain():
    n, m, s = CHAIN_N, CHAIN_M, CHAIN_S
    k = np.arange(1, n)
    j = np.arange(1, n + 1)
    omega = 2.0 * np.sqrt(s / m) * np.sin(k * np.pi / (2 * n))
    phi = np.sqrt(2.0 / (m * n)) * np.cos(np.outer(j - 0.5, k) * np.pi / n)
    phi0 = np.full((n, 1), 1.0 / np.sqrt(m * n))
    # the closed form is the chain's: K phi = omega^2 M phi, phi^T M phi = I, against eigh
    K = np.zeros((n, n))
    for i in range(n - 1):
        K[i:i + 2, i:i + 2] += s * np.array([[1.0, -1.0], [-1.0, 1.0]])
    w2 = sla.eigh(K, m * np.eye(n), eigvals_only=True)
    assert np.allclose(np.sqrt(w2[1:]), omega, rtol=1e-12, atol=0)
    assert np.abs(K @ phi - m * phi * omega**2).max() <= 1e-12 * s
    assert np.abs(m * phi.T @ phi - np.eye(n - 1)).max() <= 1e-14
    basis = ModalBasis(omega=omega, phi=phi, phi0=phi0, rigid_labels=("x",), mode_numbers=k)
    J = 0.2  # N s on mass 1
    qd = J * np.concatenate([phi0[0], phi[0]])
    names = tuple(CHAIN_SENSORS)
    C = np.zeros((3 * len(names), n))  # x rows on the masses; y, z rows stay zero
    for i, name in enumerate(names):
        C[3 * i, CHAIN_SENSORS[name] - 1] = 1.0
    dt = 1.0 / CHAIN_FS
    obs = observe(basis, None, C, CHAIN_T0, dt, CHAIN_N_T, "velocity", q_init=np.zeros(n),
                  qd_init=qd, rigid=False)
    # the closed-form line, by hand, and the one line_spectrum computes from (q, qd) at t = 0
    hand = np.abs(C @ phi) * (J * np.abs(phi[0]))
    line = S.line_spectrum(basis, (np.zeros(n - 1), qd[1:]), C)
    assert np.abs(line.amplitude - hand).max() <= 1e-15 * hand.max()
    line = S.LineSpectrum(basis.freq, hand, k, "velocity", sensors=names)
    return dict(basis=basis, C=C, qd=qd, J=J, obs=obs, line=line, names=names, phi=phi,
                omega=omega, dt=dt)


def _chain_signals(ch, y):
    return Signals(ch["obs"].t, y.reshape(len(ch["names"]), 3, -1), ch["names"],
                   np.zeros((len(ch["names"]), 3)), "velocity")


def test_chain_samples_are_the_closed_form_at_t0_plus_j_dt(chain):
    obs, dt = chain["obs"], chain["dt"]
    t = CHAIN_T0 + dt * np.arange(CHAIN_N_T)
    np.testing.assert_array_equal(obs.t, t)
    sig = _chain_signals(chain, obs.y)
    np.testing.assert_array_equal(sig.t, t)
    # v_j(t) = sum_k phi_k(j) qd_k cos(omega_k t), written out in numpy at the same times
    want = (chain["C"] @ chain["phi"]) @ (chain["qd"][1:, None] * np.cos(np.outer(chain["omega"], t)))
    scale = np.abs(want).max()
    assert np.abs(obs.y[:, 0] - want[:, 0]).max() <= 1e-13 * scale  # the first sample
    assert np.abs(obs.y - want).max() <= 1e-12 * scale
    # by hand, the first sample of the end mass: J sum_k phi_k(1)^2 cos(omega_k t0)
    v_end = chain["J"] * np.sum(chain["phi"][0] ** 2 * np.cos(chain["omega"] * CHAIN_T0))
    assert obs.y[0, 0] == pytest.approx(v_end, rel=1e-13)


def test_chain_matched_modes_are_exactly_the_nonzero_lines(chain):
    sig = _chain_signals(chain, chain["obs"].y)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing folds, nothing is unresolved
        res = S.identify(sig, chain["basis"], chain["line"])
    f = chain["basis"].freq
    for name, want in CHAIN_MATCHED.items():
        r = res[name]
        assert r["matched_modes"] == want and r["predicted_modes"] == want, name
        assert r["missed_modes"] == [] and r["notes"] == []
        assert r["precision"] == 1.0 and r["recall"] == 1.0
        # refined Hann peaks: within 0.01 Hz of the exact frequencies (bins of 0.25 Hz)
        assert np.abs(r["peaks_hz"] - f[np.array(want) - 1]).max() <= 0.01, name
        assert r["resolution_hz"] == pytest.approx(2.0 * CHAIN_FS / CHAIN_N_T, rel=1e-3)


def test_chain_stray_tone_lowers_precision_and_a_silent_mode_lowers_recall(chain):
    y = chain["obs"].y.copy()
    t = chain["obs"].t
    # "end": a stray tone at 33 Hz (between modes 3 and 4), as strong as mode 4's line
    y[0] += chain["line"].amplitude[0, 3] * np.cos(2 * np.pi * 33.0 * t + 0.3)
    # "second": mode 5 taken out of the signal, still predicted by the line
    mode5 = chain["C"][3] @ chain["phi"][:, 4] * chain["qd"][5] * np.cos(chain["omega"][4] * t)
    y[3] -= mode5
    res = S.identify(_chain_signals(chain, y), chain["basis"], chain["line"])
    end, second = res["end"], res["second"]
    assert end["precision"] == pytest.approx(7 / 8) and end["recall"] == 1.0
    assert end["matched_modes"] == [1, 2, 3, None, 4, 5, 6, 7]
    assert end["peaks_hz"][3] == pytest.approx(33.0, abs=0.01)
    assert any(n.startswith("peaks not explained by a predicted line: 33") for n in end["notes"])
    assert second["precision"] == 1.0 and second["recall"] == pytest.approx(6 / 7)
    assert second["matched_modes"] == [1, 2, 4, 6, 7, 8] and second["missed_modes"] == [5]
    assert res["centre"]["precision"] == res["centre"]["recall"] == 1.0


def test_chain_sampling_rate_is_read_from_the_time_stamps(chain):
    """A record labelled with another step shows every line scaled by the ratio of the steps."""
    obs = chain["obs"]
    stretched = Signals(CHAIN_T0 + 1.01 * chain["dt"] * np.arange(CHAIN_N_T),
                        obs.y.reshape(3, 3, -1), chain["names"], np.zeros((3, 3)), "velocity")
    line = S.LineSpectrum(chain["basis"].freq / 1.01, chain["line"].amplitude,
                          chain["line"].mode_numbers, "velocity", sensors=chain["names"])
    r = S.identify(stretched, chain["basis"], line)["centre"]
    assert r["matched_modes"] == CHAIN_MATCHED["centre"]
    want = chain["basis"].freq[np.array(CHAIN_MATCHED["centre"]) - 1] / 1.01
    assert np.abs(r["peaks_hz"] - want).max() <= 0.01


def test_validation_messages():
    with pytest.raises(ValueError, match="nfft must be an integer >= the number of samples"):
        S.amplitude_spectrum(np.zeros(8), 1.0, nfft=4)
    with pytest.raises(ValueError, match="fs must be a positive"):
        S.amplitude_spectrum(np.zeros(8), -1.0)
    with pytest.raises(ValueError, match='detrend must be "constant", "linear" or False'):
        S.amplitude_spectrum(np.zeros(8), 1.0, detrend="quadratic")
    with pytest.raises(TypeError, match="x must be real"):
        S.amplitude_spectrum(np.zeros(8, complex), 1.0)
    with pytest.raises(ValueError, match="window must be a scipy.signal window name"):
        S.amplitude_spectrum(np.zeros(8), 1.0, window=np.ones(7))
    with pytest.raises(ValueError, match="resolution_hz must be > 0"):
        S.match_peaks([1.0], [1.0], [1], 0.0)
    with pytest.raises(ValueError, match="prominence must be a fraction"):
        S.find_peaks_spectrum(np.arange(5.0), np.ones(5), prominence=2.0)
    with pytest.raises(ValueError, match="1 sensors need 3 rows each"):
        S.LineSpectrum([1.0], [[1.0]], [1], "velocity", sensors=("a",))


# -- a free P2 bar hit at one end ---------------------------------------------------------------
FS = 1000.0        # Hz; the highest kept mode is 246 Hz
T_RECORD = 2.0     # s
T_START = 0.01     # s, after the 2 ms pulse
SPEED = 0.1        # m/s toward -x


@pytest.fixture(scope="module")
def bar():
    body = box_mesh(1.0, 0.1, 0.1, n=(12, 1, 1), order=2)
    model = FEModel.from_body(body, Material(E=1e7, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=30)
    impulse = 2.0 * model.total_mass * SPEED  # reverses the momentum
    load = Load.build(model, PointForce((0.0, 0.07, 0.05)), (1, 0, 0),
                      HalfSine(0.0, 2e-3, impulse=impulse))
    v0 = np.zeros(model.n_dofs)
    v0[0::3] = -SPEED
    sensors = [Sensor("far", point=(1.0, 0.05, 0.05)), Sensor("mid", point=(0.5, 0.1, 0.05)),
               Sensor("near", point=(0.1, 0.0, 0.1))]
    sset = {q: SensorSet.from_body(body, [Sensor(s.name, point=s.point, quantity=q)
                                          for s in sensors])
            for q in ("velocity", "displacement")}
    r = modal_response(basis, load, [0.005], v0=v0, model=model, derivatives=(0, 1))
    return dict(body=body, model=model, basis=basis, load=load, v0=v0, sset=sset, r=r)


def _mode_kinds(body, basis):
    """'axial', 'bending' or 'torsion' from the cross-section centroid motion of each mode."""
    pts = body.points
    planes = [np.isclose(pts[:, 0], x) for x in np.unique(np.round(pts[:, 0], 9))]
    kinds = []
    for i in range(basis.n_modes):
        ph = basis.phi[:, i].reshape(-1, 3)
        w = np.array([ph[p].mean(axis=0) for p in planes])
        frac = (w**2).sum() / len(planes) / ((ph**2).sum() / len(pts))
        comp = (w**2).sum(axis=0)
        kinds.append("torsion" if frac < 0.1 else "axial" if comp[0] > comp[1:].sum()
                     else "bending")
    return np.array(kinds)


def _signals(bar, quantity, fs=FS, T=T_RECORD):
    return S.elastic_signals(bar["basis"], bar["load"], bar["sset"][quantity], T_START,
                             1.0 / fs, int(round(T * fs)), v0=bar["v0"], model=bar["model"])


def _mean_bound(line_amp, omega, dt, n):
    """Bound of |mean| of n samples of ``sum_i A_i cos(omega_i t + theta_i)``.

    ``|sum_j cos(omega (t0 + j dt) + theta)| <= 1 / |sin(omega dt / 2)|``, so the
    mean is at most ``sum_i A_i / (n |sin(omega_i dt / 2)|)`` (~ 2 A / (omega T)).
    """
    return line_amp @ (1.0 / (n * np.abs(np.sin(0.5 * omega * dt))))


def test_rigid_false_removes_exactly_the_h0_part(bar):
    b, sset = bar["basis"], bar["sset"]["velocity"]
    n, dt = 500, 1.0 / FS
    kw = dict(v0=bar["v0"], model=bar["model"])
    full = observe(b, bar["load"], sset, 0.0, dt, n, "velocity", **kw).y
    el = observe(b, bar["load"], sset, 0.0, dt, n, "velocity", rigid=False, **kw).y
    r = modal_response(b, bar["load"], dt * np.arange(n), derivatives=(1,), **kw)
    rigid_part = (sset.C @ b.phi0) @ r.qd[:b.n_rigid]
    scale = np.abs(full).max()
    assert np.abs(full - el - rigid_part).max() <= 1e-12 * scale
    assert np.abs(r.project(sset, "velocity", rigid=False) - el).max() <= 1e-12 * scale
    # after the pulse the rigid velocity is constant: the bounce +SPEED plus a spin
    after = rigid_part[:, 10:]
    assert np.ptp(after, axis=1).max() <= 1e-12 * scale
    assert np.abs(after[0::3]).max() > 0.5 * SPEED


def test_elastic_signals_time_stamps_and_first_sample(bar):
    sig = _signals(bar, "velocity")
    np.testing.assert_array_equal(sig.t, T_START + (1.0 / FS) * np.arange(sig.n_t))
    # the first sample is the elastic motion at T_START, from the general (any-time) path
    r = modal_response(bar["basis"], bar["load"], [T_START, T_START + 1.0 / FS],
                       v0=bar["v0"], model=bar["model"], derivatives=(1,))
    want = r.project(bar["sset"]["velocity"], "velocity", rigid=False)
    got = sig.values.reshape(-1, sig.n_t)[:, :2]
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()


def test_elastic_velocity_has_zero_mean(bar):
    sig = _signals(bar, "velocity")
    y = sig.values.reshape(-1, sig.n_t)
    line = S.line_spectrum(bar["basis"], bar["r"], bar["sset"]["velocity"])
    bound = _mean_bound(line.amplitude, bar["basis"].omega, 1.0 / FS, sig.n_t)
    amp = np.abs(y).max(axis=1)
    mean = np.abs(y.mean(axis=1))
    assert np.all(mean <= bound + 1e-12 * amp)
    # the bound is the finite-record term ~ 1 / (omega_min T), not a rigid leftover
    omega_T = bar["basis"].omega[0] * T_RECORD
    assert np.max(mean / amp) < 1.0 / omega_T < 0.01
    full = observe(bar["basis"], bar["load"], bar["sset"]["velocity"], T_START, 1.0 / FS,
                   sig.n_t, "velocity", v0=bar["v0"], model=bar["model"]).y
    assert np.abs(full.mean(axis=1)[0::3]).min() > 100 * mean.max()


def test_elastic_displacement_does_not_drift(bar):
    sig = _signals(bar, "displacement")
    y = sig.values.reshape(-1, sig.n_t)
    h = sig.n_t // 2
    line = S.line_spectrum(bar["basis"], bar["r"], bar["sset"]["displacement"],
                           quantity="displacement")
    bound = 2 * _mean_bound(line.amplitude, bar["basis"].omega, 1.0 / FS, h)
    drift = np.abs(y[:, h:2 * h].mean(axis=1) - y[:, :h].mean(axis=1))
    amp = np.abs(y).max(axis=1)
    assert np.all(drift <= bound + 1e-12 * amp)
    full = observe(bar["basis"], bar["load"], bar["sset"]["displacement"], T_START, 1.0 / FS,
                   sig.n_t, "displacement", v0=bar["v0"], model=bar["model"]).y
    full_drift = np.abs(full[:, h:2 * h].mean(axis=1) - full[:, :h].mean(axis=1))
    assert full_drift[0::3].min() > 0.05 * SPEED * T_RECORD > 1e3 * drift.max()


def test_line_spectrum_matches_the_fft_peaks(bar):
    sig = _signals(bar, "velocity", T=8.0)
    line = S.line_spectrum(bar["basis"], bar["r"], bar["sset"]["velocity"])
    # the same line from coordinates at a later time: constant after the pulse
    r2 = modal_response(bar["basis"], bar["load"], [1.234], v0=bar["v0"], model=bar["model"],
                        derivatives=(0, 1))
    line2 = S.line_spectrum(bar["basis"], (r2.q[:, 0], r2.qd[:, 0]), bar["sset"]["velocity"])
    assert np.abs(line2.amplitude - line.amplitude).max() <= 1e-12 * line.amplitude.max()
    with pytest.raises(ValueError, match="before the end of the load"):
        S.line_spectrum(bar["basis"], bar["r"], bar["sset"]["velocity"], t_after=1e-3)
    with pytest.raises(ValueError, match="q and qd must have shape"):
        S.line_spectrum(bar["basis"], (np.zeros(3), np.zeros(3)), bar["sset"]["velocity"])
    f, a = S.amplitude_spectrum(sig.values, FS, nfft=4 * sig.n_t)
    A = np.sqrt((a**2).sum(axis=1))
    loss = S.window_info("hann", sig.n_t, 4 * sig.n_t).scalloping_loss
    for mode in (8, 13, 19):  # the axial modes, isolated by > 3 Hz
        i = mode - 1
        k = np.argmin(np.abs(f - bar["basis"].freq[i]))
        peak = A[:, k - 2:k + 3].max(axis=1)
        want = line.per_sensor()[:, i]
        strong = want > 0.05 * line.per_sensor().max(axis=1)
        assert np.all(peak[strong] >= want[strong] * (1 - loss) * 0.98)
        assert np.all(peak[strong] <= want[strong] * 1.02)


def test_identify_bar_modes(bar):
    basis = bar["basis"]
    kinds = _mode_kinds(bar["body"], basis)
    assert list(kinds[:8]) == ["bending"] * 4 + ["torsion"] + ["bending"] * 2 + ["axial"]
    sig = _signals(bar, "velocity")
    line = S.line_spectrum(basis, bar["r"], bar["sset"]["velocity"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", S.AliasWarning)  # fs = 1 kHz: nothing folds
        res = S.identify(sig, basis, line)
    torsion = set(basis.mode_numbers[kinds == "torsion"].tolist())
    for name, r in res.items():
        # every predicted line is found; the peaks a predicted line does not explain are the
        # ones the notes list (a peak on a mode below the line threshold: mid, mode 4)
        assert r["recall"] == 1.0 and r["missed_modes"] == [], (name, r)
        stray = [n for n in r["notes"] if n.startswith("peaks not explained")]
        n_stray = 0 if not stray else stray[0].count(",") + 1
        assert r["precision"] == pytest.approx(1 - n_stray / len(r["peaks_hz"]), rel=1e-12)
        assert r["precision"] >= 0.9
        # a peak of one candidate mode lies within 0.025 Hz of it (bins of 0.5 Hz)
        for p, m, c in zip(r["peaks_hz"], r["matched_modes"], r["candidates"]):
            if len(c) == 1:
                assert abs(p - basis.freq[m - 1]) <= 0.025, (name, m, p)
        matched = {m for m in r["matched_modes"] if m is not None}
        assert not matched & torsion and not set(r["predicted_modes"]) & torsion
        assert {1, 13} <= matched  # first bending pair, second axial mode
        # the degenerate first bending pair (0.01 Hz apart) is reported, with the record it needs
        assert any(n.startswith("modes 1, 2 (") and "needed T >=" in n for n in r["notes"])
    assert 8 in {m for m in res["far"]["matched_modes"]}  # first axial mode at the free end
    assert res["mid"]["precision"] < 1.0 and res["far"]["precision"] == 1.0
    print({k: (round(v["precision"], 3), round(v["recall"], 3), len(v["peaks_hz"]))
           for k, v in res.items()})


def test_longer_record_separates_modes_10_and_11(bar):
    basis = bar["basis"]
    # modes 10 and 11 are 0.98 Hz apart; Hann needs T >= 2 / df = 2.04 s
    line = S.line_spectrum(basis, bar["r"], bar["sset"]["velocity"])
    for T, separated in ((1.5, False), (6.0, True)):
        res = S.identify(_signals(bar, "velocity", T=T), basis, line)["far"]
        hits = [m for m in res["matched_modes"] if m in (10, 11)]
        assert (sorted(hits) == [10, 11]) is separated, (T, res["peaks_hz"])
        noted = any(n.startswith("modes 10, 11 (") for n in res["notes"])
        assert noted is not separated
    # the 6 s record (bins of 1/6 Hz): every peak of one candidate within 0.0125 Hz
    resolved = [(p, m) for p, m, c in zip(res["peaks_hz"], res["matched_modes"],
                                          res["candidates"]) if len(c) == 1]
    assert len(resolved) >= 15
    assert max(abs(p - basis.freq[m - 1]) for p, m in resolved) <= 0.0125


def test_undersampled_bar_warns_with_folded_frequencies(bar):
    basis = bar["basis"]
    fs = 200.0  # Nyquist 100 Hz: modes 14 .. 30 fold
    sig = _signals(bar, "velocity", fs=fs, T=4.0)
    line = S.line_spectrum(basis, bar["r"], bar["sset"]["velocity"])
    with pytest.warns(S.AliasWarning) as rec:
        res = S.identify(sig, basis, line)
    msg = str(rec[0].message)
    f19 = basis.freq[18]  # axial mode 3 at 149 Hz folds to 51 Hz, next to axial mode 1
    assert f"mode 19 ({f19:.4g} Hz -> {fs - f19:.4g} Hz" in msg
    far = res["far"]
    i = np.argmin(np.abs(far["peaks_hz"] - (fs - f19)))
    assert abs(far["peaks_hz"][i] - (fs - f19)) <= 0.01  # bins of 0.25 Hz
    assert far["matched_modes"][i] == 19
    assert any("mode 19" in n and "aliased" in n for n in far["notes"])
    assert far["precision"] >= 0.8 and far["recall"] >= 0.8


# -- scipy.signal's rules without importing it (spectra/_peak_finding.py, signal._hann) ------
def _random_arrays(rng, n_cases):
    """Noise, noise with flat runs and ties (integers), spectra-like positive arrays."""
    for k in range(n_cases):
        n = int(rng.integers(3, 400))
        kind = k % 3
        if kind == 0:
            yield rng.standard_normal(n)
        elif kind == 1:
            yield rng.integers(0, 4, n).astype(float)      # plateaus, equal peaks, flat ends
        else:
            f = np.linspace(0.0, 1.0, n)
            yield np.abs(np.sin(40 * f) * np.exp(-f)) + 1e-3 * rng.random(n)


@pytest.mark.parametrize("with_height, with_distance", [(False, False), (True, False),
                                                       (False, True), (True, True)])
def test_find_peaks_is_scipy_signal_find_peaks(with_height, with_distance):
    """The peaks and prominences of scipy.signal.find_peaks (the oracle, exact equality) for
    prominence, height and distance as find_peaks_spectrum passes them."""
    import scipy.signal as sig

    from modalsuper.spectra._peak_finding import find_peaks

    rng = np.random.default_rng(1 + 2 * with_height + with_distance)
    for x in _random_arrays(rng, 300):
        span = float(np.ptp(x)) or 1.0
        kw = dict(prominence=float(rng.choice([0.0, 0.05, 0.3, 1.0])) * span)
        if with_height:
            kw["height"] = float(x.min() + rng.random() * span)
        if with_distance:
            kw["distance"] = float(rng.choice([1.0, 1.5, 3.0, 7.2, 40.0]))
        want, props = sig.find_peaks(x, **kw)
        got, prom = find_peaks(x, **kw)
        np.testing.assert_array_equal(got, want, err_msg=f"{kw} {x.tolist()}")
        np.testing.assert_array_equal(prom, props["prominences"])


def test_find_peaks_edges_and_plateaus():
    from modalsuper.spectra._peak_finding import find_peaks

    # ends are never peaks; a flat top's middle sample (the lower middle of an even one); a
    # plateau that runs into the end is no peak
    x = [3.0, 1.0, 2.0, 2.0, 2.0, 2.0, 0.0, 5.0, 5.0, 5.0, 1.0, 4.0, 4.0]
    peaks, prom = find_peaks(x, prominence=0.0)
    assert peaks.tolist() == [3, 8] and prom.tolist() == [1.0, 4.0]
    assert find_peaks([1.0, 1.0, 1.0], prominence=0.0)[0].size == 0


def test_periodic_hann_is_scipy_get_window_bit_for_bit():
    import scipy.signal as sig

    from modalsuper.spectra.signal import _hann, _window

    for n in (1, 2, 3, 4, 7, 64, 1000, 4097, 2**20):
        np.testing.assert_array_equal(_hann(n), sig.get_window("hann", n, fftbins=True))
        np.testing.assert_array_equal(_window("hann", n), _hann(n))
    np.testing.assert_array_equal(_window("hamming", 16), sig.get_window("hamming", 16))


def test_import_of_the_package_and_the_demo_does_not_import_scipy_signal():
    """scipy.signal takes 0.6 s to import (a quarter of the demo's start-up): it is imported
    only for a window other than "hann" or a linear detrend."""
    import subprocess
    import sys

    code = ("import sys, modalsuper, modalsuper.cli.main, modalsuper.workflows.demo_output; "
            "print(sorted(m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"
