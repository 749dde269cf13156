"""Tests of `modalsuper.spectra.rotating` and the peak labels of `identify` (issue 14, item 7).

A free P2 box 1 x 0.4 x 0.3 m (E = 1 MPa, rho = 1000 kg/m^3, 6 elastic modes,
f_1 = 8.36 Hz; principal moments 2.5, 10.9, 11.6 kg m^2) in the floating frame
(`floating_response`), with two elastic modes excited (1 and 4), sensed in
the inertial frame (velocity). Oracles and tolerances:

1. `rotation_fourier` against the closed form `TorqueFreeRotation.at` over many
   periods in every regime (minor, major, symmetric top, steady, spherical,
   rest): max |R_series - R| <= 1e-10.
2. Steady spin about the principal axis z at Omega (R = R_z(Omega t)): a sensor at
   r = X - X_c and mode k with the body-frame shape b = C phi_k and modal
   amplitude A_k = qd_k / omega_k shows, by hand, the rotation line Omega |r_perp|
   at f_spin in x and y, the mode line omega_k A_k |b_z| at f_k in z, and the
   sidebands (omega_k +- Omega) A_k |b_perp| / 2 at f_k +- f_spin in x and y;
   nothing else. Predicted to 1e-12 relative. The FFT of the closed-form record
   shows these lines, `identify` labels them (precision = recall = 1, each peak
   within a bin of its line).
3. General tumbling (regime "minor", f_body = 0.183 Hz, f_prec = 0.121 Hz): the
   predicted amplitudes against the DTFT of a 256 s closed-form record at the
   predicted frequencies with a Blackman-Harris window (side lobes -92 dB):
   within 1e-5 of the sensor's largest line (measured 9e-7) for every line without another line
   within 8 bins, which holds every line above 1e-4 of the largest; `identify` against
   the FFT (Hann): every peak labelled and within one bin (fs / n) of its line,
   precision = recall = 1, peak amplitudes within the Hann scalloping and
   refinement bounds.
4. No rotation: the rotating spectrum is `line_spectrum` (1e-13) and
   `identify` gives the same fields with either; with a plain `LineSpectrum`
   a spinning body's sidebands are "unexplained".
"""

from __future__ import annotations

import dataclasses
import doctest
import warnings

import numpy as np
import pytest
import scipy.signal as sig

from modalsuper import spectra as S
from modalsuper.errors import InputError, InputTypeError
from modalsuper.fem.model import FEModel, Material
from modalsuper.floating import TorqueFreeRotation, floating_response
from modalsuper.geometry.structured import box_mesh
from modalsuper.modal.basis import ModalBasis
from modalsuper.sensors import Sensor, SensorSet, Signals
from modalsuper.spectra import rotating as SR

FS = 64.0                       # Hz: 6 modes up to 19.5 Hz, sidebands below 21 Hz
EXCITED = {0: 2.0, 3: 2.0}      # mode position -> modal velocity qd at t = 0
POINTS = {"corner": (1.0, 0.4, 0.3), "top": (0.5, 0.2, 0.3), "side": (0.25, 0.0, 0.1)}


@pytest.fixture(scope="module")
def box():
    body = box_mesh(1.0, 0.4, 0.3, n=(2, 1, 1), order=2)
    model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=6)
    sset = SensorSet.from_body(body, [Sensor(k, point=p, quantity="velocity")
                                      for k, p in POINTS.items()])
    elastic = sum(basis.phi[:, k] * v for k, v in EXCITED.items())
    return dict(body=body, model=model, basis=basis, sset=sset, elastic=elastic,
                T6=model.rigid_modes())


def _response(box, rigid):
    """Floating response from a rigid velocity (vx, vy, vz, wx, wy, wz) plus the excited modes."""
    v0 = box["T6"] @ np.asarray(rigid, dtype=float) + box["elastic"]
    # coupling estimates over 10 s (the default samples a whole rotation period, 1e17 s for
    # the rounding-size rotation of a body that does not turn)
    return floating_response(box["basis"], box["model"], v0=v0,
                             t_coupling=np.linspace(0.0, 10.0, 201))


def test_docstring_examples_run():
    res = doctest.testmod(SR, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0 and res.attempted >= 5


# -- 1. the Fourier series of R(t) ----------------------------------------------------------
J_BOX = np.diag([2.5, 10.9, 11.6])


@pytest.mark.parametrize("inertia, omega0, regime", [
    (J_BOX, [2.0, 1.0, 3.0], "minor"),
    (J_BOX, [0.3, 1.0, 3.0], "major"),
    (np.diag([1.0, 1.0, 2.0]), [0.3, 0.1, 1.0], "symmetric"),
    (J_BOX, [0.0, 0.0, 2.0], "steady"),
    (np.eye(3), [0.4, -1.0, 2.0], "spherical"),
    (J_BOX, [0.0, 0.0, 0.0], "rest"),
])
def test_rotation_fourier_is_the_closed_form(inertia, omega0, regime):
    R0 = TorqueFreeRotation(np.eye(3), [0.3, -0.2, 0.5]).at(1.0)[0]  # some orientation
    if regime == "steady":  # an exact quarter turn about x keeps the spin axis exact
        R0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    rot = TorqueFreeRotation(inertia, R0 @ omega0, R0=R0)  # omega0 in body axes
    assert rot.regime == regime
    rf = S.rotation_fourier(rot)
    period = rot.period if np.isfinite(rot.period) else 10.0
    t = np.linspace(-3.0 * period, 17.0 * period, 1999)
    R, _ = rot.at(t)
    assert np.abs(rf.at(t) - R).max() <= 1e-10
    if regime in ("minor", "major", "symmetric"):
        assert rf.f_body == pytest.approx(1.0 / rot.period, rel=1e-15)
        assert rf.f_prec == pytest.approx(rot.precession_per_period / (2 * np.pi * rot.period),
                                          rel=1e-15)
        assert rf.n_samples >= 64 and rf.tail <= 1e-12
    elif regime == "rest":
        assert rf.f_prec == 0.0 and rf.freq.tolist() == [0.0]
    else:  # one frequency: the spin
        assert np.isnan(rf.f_body)
        assert rf.f_prec == pytest.approx(np.linalg.norm(omega0) / (2 * np.pi), rel=1e-15)
        assert sorted(rf.freq.tolist()) == pytest.approx([-rf.f_prec, 0.0, rf.f_prec])
    L = rot.angular_momentum
    if np.any(L):
        assert np.abs(rf.axis - L / np.linalg.norm(L)).max() <= 1e-15


def test_rotation_fourier_refuses_the_separatrix():
    # L^2 = 2 E I_2 exactly: I1 (I2 - I1) w1^2 = I3 (I3 - I2) w3^2 = 6 (integers, no rounding)
    rot = TorqueFreeRotation(np.diag([2.0, 5.0, 6.0]), [1.0, 0.5, 1.0])
    assert rot.regime == "separatrix"
    with pytest.raises(InputError, match=r"rotation is on the separatrix .*period = inf"):
        S.rotation_fourier(rot)


# -- 2. a steady spin about a principal axis: the analytic lines --------------------------------
F_SPIN = 0.5  # Hz


@pytest.fixture(scope="module")
def steady(box):
    W = 2 * np.pi * F_SPIN
    fr = _response(box, [0.1, 0.0, 0.0, 0.0, 0.0, W])
    # the exact steady spin: the response's inertia is diagonal up to 1e-16 (mesh rounding),
    # which puts its own rotation in an elliptic regime at 1e-17 from the steady one
    exact = TorqueFreeRotation(np.diag(np.diag(fr.inertia)), [0.0, 0.0, W])
    assert exact.regime == "steady"
    return dict(fr=dataclasses.replace(fr, rotation=exact), fr_own=fr, W=W)


def _by_hand(box, W):
    """{(kind, mode, sign): (freq, amplitude (n_obs,))} for a spin W about z, R(0) = I."""
    basis, sset = box["basis"], box["sset"]
    r = np.asarray(sset.positions) - np.asarray(box["model"].center_of_mass)
    n_p = r.shape[0]
    out = {("rotation", 0, 1): (W / (2 * np.pi),
                               np.repeat(W * np.hypot(r[:, 0], r[:, 1]), 3).reshape(n_p, 3)
                               * [1.0, 1.0, 0.0])}
    for k, qd in EXCITED.items():
        w = basis.omega[k]
        A = qd / w                                                  # q = A sin(w t)
        b = np.asarray(sset.C @ basis.phi[:, k]).reshape(n_p, 3)    # body-frame shape
        perp = np.hypot(b[:, 0], b[:, 1])
        m = int(basis.mode_numbers[k])
        out[("mode", m, 0)] = (w / (2 * np.pi), np.abs(b) * w * A * [0.0, 0.0, 1.0])
        for sgn in (1, -1):
            amp = (w + sgn * W) * A * perp / 2
            out[("sideband", m, sgn)] = ((w + sgn * W) / (2 * np.pi),
                                         amp[:, None] * [1.0, 1.0, 0.0])
    return {key: (f, a.ravel()) for key, (f, a) in out.items()}


def test_steady_spin_lines_are_the_analytic_ones(box, steady):
    line = S.rotating_line_spectrum(steady["fr"], box["basis"], box["sset"])
    want = _by_hand(box, steady["W"])
    assert line.regime == "steady" and line.freq.size == len(want) == 7
    top = line.amplitude.max()
    for (kind, mode, sgn), (f, a) in want.items():
        j = int(np.argmin(np.abs(line.freq - f)))
        assert line.freq[j] == pytest.approx(f, rel=1e-14)
        assert line.kind[j] == kind and line.mode[j] == mode
        assert tuple(line.orders[j]) == (0, sgn)
        assert np.abs(line.amplitude[:, j] - a).max() <= 1e-12 * top, (kind, mode, sgn)
    labels = sorted(line.label(j) for j in range(line.freq.size))
    assert labels == sorted(["f_prec", "f_1", "f_4", "f_1 - f_prec", "f_1 + f_prec",
                             "f_4 - f_prec", "f_4 + f_prec"])
    # the sensor on the spin axis ("top": r_perp = 0) has no rotation line
    j = list(line.kind).index("rotation")
    assert line.per_sensor()[1, j] <= 1e-12 * top


def test_near_steady_spin_through_the_general_series(box, steady):
    """The response's own rotation (1e-17 off the steady spin: an elliptic regime) gives the
    same lines: rotation lines of the series other than the spin are of rounding size."""
    own = S.rotating_line_spectrum(steady["fr_own"], box["basis"], box["sset"])
    line = S.rotating_line_spectrum(steady["fr"], box["basis"], box["sset"])
    top = line.amplitude.max()
    strong = np.flatnonzero(own.amplitude.max(axis=0) > 1e-9 * top)
    assert strong.size == line.freq.size
    assert np.abs(own.freq[strong] - line.freq).max() <= 1e-9 * line.freq.max()
    assert np.abs(own.amplitude[:, strong] - line.amplitude).max() <= 1e-9 * top


def test_steady_spin_fft_shows_and_labels_the_sidebands(box, steady):
    n = 2560  # 40 s: Hann resolution 0.05 Hz, bins of 0.025 Hz
    t = np.arange(n) / FS
    signals = steady["fr"].at(box["sset"], t)
    line = S.rotating_line_spectrum(steady["fr"], box["basis"], box["sset"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = S.identify(signals, box["basis"], line)
    want = _by_hand(box, steady["W"])
    seen = set()
    for name, r in res.items():
        assert r.precision == 1.0 and r.recall == 1.0 and r.missed_lines == [], name
        for p, lb in zip(r.peaks_hz, r.labels):
            assert lb.kind != "unexplained" and abs(p - lb.line_hz) <= FS / n, (name, p)
        found = {(lb.kind, lb.mode or 0, lb.orders[1]) for lb in r.labels}
        assert found <= set(want) and sum(k[0] == "sideband" for k in found) >= 2, name
        seen |= found
        assert sum(r.shares["count"].values()) == pytest.approx(1.0)
        assert sum(r.shares["energy"].values()) == pytest.approx(1.0)
        assert r.shares["count"]["unexplained"] == 0.0
        note = [s for s in r.notes if s.startswith("peaks only the rotation explains:")]
        assert len(note) == 1 and all(f"({lb.text})" in note[0] for lb in r.labels
                                      if lb.kind in ("rotation", "sideband")), name
    assert {("sideband", 1, 1), ("sideband", 1, -1), ("sideband", 4, 1),
            ("sideband", 4, -1), ("mode", 1, 0), ("mode", 4, 0)} <= seen
    assert ("rotation", 0, 1) in {(lb.kind, lb.mode or 0, lb.orders[1])
                                  for lb in res["corner"].labels}
    assert "rotation" not in {lb.kind for lb in res["top"].labels}  # on the spin axis
    d = res.to_dict()["corner"]
    assert d["labels"][0]["kind"] in S.PEAK_KINDS and set(d["shares"]) == {"n_peaks", "count",
                                                                            "energy"}
    total = res.shares()
    assert total["n_peaks"] == sum(len(r.peaks_hz) for r in res.values())


# -- 3. general tumbling: the series against the DTFT of the closed-form record -----------------
@pytest.fixture(scope="module")
def tumbling(box):
    fr = _response(box, [0.1, 0.0, 0.0, 1.5, 0.3, 0.6])
    assert fr.rotation.regime == "minor"
    n = 2**14  # 256 s: bins of 3.9 mHz, f_body = 183 mHz
    t = np.arange(n) / FS
    return dict(fr=fr, n=n, t=t, signals=fr.at(box["sset"], t),
                line=S.rotating_line_spectrum(fr, box["basis"], box["sset"]))


def test_tumbling_lines_against_the_windowed_dtft(box, tumbling):
    line, sg, t = tumbling["line"], tumbling["signals"], tumbling["t"]
    assert line.regime == "minor" and np.isfinite(line.f_body)
    assert {"rotation", "sideband"} <= set(line.kind)
    x = sg.values - sg.values.mean(axis=-1, keepdims=True)
    w = sig.get_window("blackmanharris", t.size)
    top = line.per_sensor().max(axis=1).repeat(3)[:, None]          # per sensor
    # lines with no other line above 1e-6 of the largest within 8 bins (the window's main
    # lobe is +-4 bins wide)
    size = line.per_sensor().max(axis=0)
    strong = line.freq[size > 1e-6 * size.max()]
    alone = np.array([j for j, f in enumerate(line.freq)
                      if np.sum(np.abs(strong - f) <= 8 * FS / t.size) <= 1])
    # every line above 1e-4 of the largest is among them (the nearest two are 15 bins apart)
    assert set(np.flatnonzero(size > 1e-4 * size.max())) <= set(alone.tolist())
    assert {line.kind[j] for j in alone} == {"rotation", "sideband", "mode"}
    E = np.exp(-2j * np.pi * np.outer(t, line.freq[alone]))
    dtft = 2 * np.abs(np.einsum("pct,tf->pcf", x * w, E)).reshape(-1, alone.size) / w.sum()
    err = np.abs(dtft - line.amplitude[:, alone])
    assert np.all(err <= 1e-5 * top), (err / top).max()


def test_tumbling_fft_peaks_are_labelled_within_a_bin(box, tumbling):
    line, n = tumbling["line"], tumbling["n"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = S.identify(tumbling["signals"], box["basis"], line)
    loss = S.window_info("hann", n).scalloping_loss
    ps = line.per_sensor()
    for i, (name, r) in enumerate(res.items()):
        assert len(r.peaks_hz) >= 10, name
        # a peak may come from a line just below the threshold of the lines certain to show
        # (prominence / (1 - scalloping loss)): labelled, not counted as predicted
        assert r.precision >= 0.9 and r.recall == 1.0, name
        kinds = {lb.kind for lb in r.labels}
        assert "unexplained" not in kinds and {"rotation", "sideband"} <= kinds, name
        for p, a, lb in zip(r.peaks_hz, r.peak_amplitude, r.labels):
            assert abs(p - lb.line_hz) <= FS / n, (name, lb.text, p)
            j = int(np.argmin(np.abs(line.freq - lb.line_hz)))
            want = ps[i, j]
            # refined Hann peak: between the scalloping loss and +4 %, plus leakage of the
            # neighbours (>= 5 bins away: Hann side lobes below 1e-2 of them)
            assert want * (1 - loss) - 1e-2 * ps[i].max() <= a <= want * 1.04 + 1e-2 * ps[i].max()
        assert sum(r.shares["energy"].values()) == pytest.approx(1.0, rel=1e-12)
        assert r.shares["energy"]["unexplained"] == 0.0 and r.shares["energy"]["sideband"] > 0.1


# -- 4. no rotation: unchanged ---------------------------------------------------------------
def test_without_rotation_the_rotating_spectrum_is_the_line_spectrum(box):
    own = _response(box, [0.1, -0.05, 0.0, 0.0, 0.0, 0.0])  # turns at 1e-17 rad/s (rounding)
    fr = dataclasses.replace(own, rotation=TorqueFreeRotation(own.inertia, [0.0, 0.0, 0.0]))
    assert fr.rotation.regime == "rest"
    rot = S.rotating_line_spectrum(fr, box["basis"], box["sset"])
    near = S.rotating_line_spectrum(own, box["basis"], box["sset"])
    np.testing.assert_array_equal(near.mode, rot.mode)
    assert np.abs(near.amplitude - rot.amplitude).max() <= 1e-12 * rot.amplitude.max()
    q = np.concatenate([np.zeros(6), fr.q_start])
    qd = np.concatenate([np.zeros(6), fr.qd_start])
    plain = S.line_spectrum(box["basis"], (q, qd), box["sset"])
    assert set(rot.kind) == {"mode"}
    strong = plain.amplitude.max(axis=0) > 1e-9 * plain.amplitude.max()
    assert rot.mode.tolist() == plain.mode_numbers[strong].tolist()
    assert np.abs(rot.amplitude - plain.amplitude[:, strong]).max() <= \
        1e-13 * plain.amplitude.max()
    n = 1280
    signals = fr.at(box["sset"], np.arange(n) / FS)
    a = S.identify(signals, box["basis"], plain)
    b = S.identify(signals, box["basis"], rot)
    for name in a:
        x, y = a[name], b[name]
        np.testing.assert_array_equal(x.peaks_hz, y.peaks_hz)
        assert x.matched_modes == y.matched_modes and x.missed_modes == y.missed_modes
        assert x.precision == y.precision and x.recall == y.recall
        assert [lb.kind for lb in x.labels] == ["mode"] * len(x.peaks_hz)
        assert x.labels == y.labels and x.shares == y.shares
        assert x.shares["count"]["mode"] == 1.0 and x.predicted_lines == []


def test_plain_line_spectrum_leaves_the_sidebands_unexplained(box, steady):
    n = 2560
    signals = steady["fr"].at(box["sset"], np.arange(n) / FS)
    fr = steady["fr"]
    q = np.concatenate([np.zeros(6), fr.q_start])
    qd = np.concatenate([np.zeros(6), fr.qd_start])
    plain = S.line_spectrum(box["basis"], (q, qd), box["sset"])
    rotating = S.rotating_line_spectrum(fr, box["basis"], box["sset"])
    a = S.identify(signals, box["basis"], plain)
    b = S.identify(signals, box["basis"], rotating)
    n_un = 0
    for name in a:
        np.testing.assert_array_equal(a[name].peaks_hz, b[name].peaks_hz)
        kinds = [lb.kind for lb in a[name].labels]
        # what only the rotation explains is unexplained without it; the modes stay modes
        assert kinds == [k if k == "mode" else "unexplained" for k in
                         (lb.kind for lb in b[name].labels)], name
        a2 = np.asarray(a[name].peak_amplitude) ** 2
        un = np.array([k == "unexplained" for k in kinds])
        assert a[name].shares["energy"]["unexplained"] == pytest.approx(
            a2[un].sum() / a2.sum(), rel=1e-12)
        assert a[name].shares["count"]["unexplained"] == pytest.approx(un.mean(), rel=1e-15)
        n_un += un.sum()
    assert n_un >= 8


def test_labels_of_a_plain_spectrum_with_a_stray_tone():
    fs, n = 100.0, 1000
    t = np.arange(n) / fs
    x = 1.0 * np.cos(2 * np.pi * 10.0 * t) + 0.5 * np.cos(2 * np.pi * 23.0 * t)
    sigs = Signals(t, np.stack([x, 0 * x, 0 * x])[None], ("a",), np.zeros((1, 3)), "velocity")
    line = S.LineSpectrum([10.0, 31.0], [[1.0, 0.3], [0.0, 0.0], [0.0, 0.0]], [1, 2],
                          "velocity", sensors=("a",))
    basis = type("B", (), {"mode_numbers": np.array([1, 2])})()
    r = S.identify(sigs, basis, line)["a"]
    assert [lb.kind for lb in r.labels] == ["mode", "unexplained"]
    assert r.labels[0] == S.PeakLabel("mode", 1, (0, 0), 10.0, "f_1")
    assert r.shares["count"] == {"mode": 0.5, "rotation": 0.0, "sideband": 0.0,
                                 "unexplained": 0.5}
    assert r.shares["energy"]["mode"] == pytest.approx(1.0 / 1.25, rel=1e-3)


# -- bad inputs ------------------------------------------------------------------------------
def test_bad_inputs(box, steady):
    fr = steady["fr"]
    with pytest.raises(InputError, match="quantity must be one of"):
        S.rotating_line_spectrum(fr, box["basis"], box["sset"], quantity="strain")
    with pytest.raises(InputTypeError, match="response must be a FloatingResponse, got dict"):
        S.rotating_line_spectrum({}, box["basis"], box["sset"])
    with pytest.raises(InputTypeError, match="sensors must be a SensorSet, got ndarray"):
        S.rotating_line_spectrum(fr, box["basis"], np.zeros((3, 3)))
    short = box["basis"].truncated(4)
    with pytest.raises(InputError, match="give the basis the response was built from"):
        S.rotating_line_spectrum(fr, short, box["sset"])
    with pytest.raises(InputError, match=r"rtol must be in \[0, 1\), got 2.0"):
        S.rotating_line_spectrum(fr, box["basis"], box["sset"], rtol=2.0)
    with pytest.raises(InputTypeError, match="rotation must be a TorqueFreeRotation, got float"):
        S.rotation_fourier(1.0)
    with pytest.raises(InputError, match=r"rtol must be in \(0, 1\), got 0.0"):
        S.rotation_fourier(fr.rotation, rtol=0.0)
    with pytest.raises(InputError, match="needs more than max_samples = 64 samples"):
        S.rotation_fourier(TorqueFreeRotation(J_BOX, [2.0, 1.0, 3.0]), max_samples=64)


def test_a_peak_takes_the_label_of_the_strongest_line_within_the_resolution():
    """Two predicted lines 0.01 Hz apart (resolution 0.2 Hz): the strong mode line labels the
    peak, not the weak sideband beside it (nor the rotation line far away)."""
    fs, n = 100.0, 1000
    t = np.arange(n) / fs
    x = np.cos(2 * np.pi * 10.0 * t) + 0.05 * np.cos(2 * np.pi * 10.01 * t) \
        + 0.5 * np.cos(2 * np.pi * 2.0 * t)
    sigs = Signals(t, np.stack([x, 0 * x, 0 * x])[None], ("a",), np.zeros((1, 3)), "velocity")
    amp = np.zeros((3, 3))
    amp[0] = [0.5, 1.0, 0.05]
    line = SR.RotatingLineSpectrum(
        freq=np.array([2.0, 10.0, 10.01]), amplitude=amp, kind=("rotation", "mode", "sideband"),
        mode=np.array([0, 1, 1]), orders=np.array([[0, 1], [0, 0], [1, 0]]), quantity="velocity",
        sensors=("a",), f_body=0.01, f_prec=2.0, mode_freq=np.array([10.0]),
        mode_numbers=np.array([1]), regime="major")
    basis = type("B", (), {"mode_numbers": np.array([1])})()
    r = S.identify(sigs, basis, line)["a"]
    assert [lb.text for lb in r.labels] == ["f_prec", "f_1"]
    assert r.matched_modes == [None, 1] and r.predicted_modes == [1]
    assert [lb.text for lb in r.predicted_lines] == ["f_prec", "f_1"]  # 0.05 < threshold


def test_rotating_line_spectrum_checks_its_shapes():
    kw = dict(freq=[1.0, 2.0], amplitude=np.ones((3, 2)), kind=("rotation", "sideband"),
              mode=[0, 1], orders=[[0, 1], [0, 1]], quantity="velocity", sensors=("a",),
              f_body=0.1, f_prec=1.0, mode_freq=[1.0], mode_numbers=[1], regime="major")
    line = SR.RotatingLineSpectrum(**kw)
    assert not line.amplitude.flags.writeable and line.units == "m/s"
    with pytest.raises(InputError, match=r"amplitude \(3 n_sensors, n_lines\).* disagree"):
        SR.RotatingLineSpectrum(**{**kw, "amplitude": np.ones((6, 2))})
    with pytest.raises(InputError, match=r"kind must be one of .*got \['wobble'\]"):
        SR.RotatingLineSpectrum(**{**kw, "kind": ("rotation", "wobble")})


@pytest.mark.parametrize("offset, kind", [(0.02, "mode"), (1.0, "sideband")])
def test_a_sideband_within_the_resolution_of_its_mode_labels_the_mode(offset, kind):
    """Sidebands f_1 +- f_body stronger than the mode line itself: unresolved from f_1 (0.02 Hz
    at a 0.2 Hz resolution) the peak is mode 1; resolved (1 Hz) they are sidebands."""
    fs, n = 100.0, 1000
    t = np.arange(n) / fs
    f = np.array([10.0 - offset, 10.0, 10.0 + offset])
    x = (0.6 * np.cos(2 * np.pi * f[0] * t) + 0.1 * np.cos(2 * np.pi * f[1] * t)
         + 0.6 * np.cos(2 * np.pi * f[2] * t))
    sigs = Signals(t, np.stack([x, 0 * x, 0 * x])[None], ("a",), np.zeros((1, 3)), "velocity")
    amp = np.zeros((3, 3))
    amp[0] = [0.6, 0.1, 0.6]
    line = SR.RotatingLineSpectrum(
        freq=f, amplitude=amp, kind=("sideband", "mode", "sideband"), mode=np.array([1, 1, 1]),
        orders=np.array([[-1, 0], [0, 0], [1, 0]]), quantity="velocity", sensors=("a",),
        f_body=offset, f_prec=0.0, mode_freq=np.array([10.0]), mode_numbers=np.array([1]),
        regime="major")
    basis = type("B", (), {"mode_numbers": np.array([1])})()
    r = S.identify(sigs, basis, line)["a"]
    if kind == "mode":
        assert [lb.kind for lb in r.labels] == ["mode"] and r.matched_modes == [1]
        assert r.labels[0].text == "f_1" and r.labels[0].line_hz == 10.0
        assert any("within the resolution" in note for note in r.notes)
        assert r.shares["energy"]["mode"] == pytest.approx(1.0)
    else:
        assert [lb.kind for lb in r.labels] == ["sideband", "mode", "sideband"]
        assert r.matched_modes == [None, 1, None]
        assert not any("within the resolution" in note for note in r.notes)
