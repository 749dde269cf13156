"""Tests of `modalsuper.report.plot`: the artists each figure holds, saving, lazy import."""

import doctest
import subprocess
import sys

import numpy as np
import pytest

mpl = pytest.importorskip("matplotlib", reason="matplotlib (extra 'plot') is not installed")

from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import modalsuper.report.plot as P  # noqa: E402
from modalsuper.report.plot import (plot_conservation, plot_frequency_table,  # noqa: E402
                             plot_signals, plot_spectrum, save_figure)
from modalsuper.sensors import Signals  # noqa: E402


@pytest.fixture
def signals():
    t = np.linspace(0.0, 0.2, 401)
    v = np.zeros((2, 3, t.size))
    v[1, 0] = 0.1 * np.sin(2 * np.pi * 40 * t)
    v[1, 1] = 0.05 * np.cos(2 * np.pi * 90 * t)
    v[1, 2] = -0.02
    return Signals(t, v, ("nose", "tail"), np.zeros((2, 3)), "velocity")


def _spans(ax):
    return [p for p in ax.patches if p.get_gid() == "pulse"]


def _x_range(patch):
    """Data x-range of an axvspan (a Rectangle from matplotlib 3.9, a Polygon before)."""
    if hasattr(patch, "get_width"):
        return patch.get_x(), patch.get_x() + patch.get_width()
    x = np.asarray(patch.get_xy())[:, 0]
    return float(np.min(x)), float(np.max(x))


# -- lazy import --------------------------------------------------------------------
def test_import_does_not_import_matplotlib():
    out = subprocess.run(
        [sys.executable, "-c", "import modalsuper.report.plot, sys; print('matplotlib' in sys.modules)"],
        capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_docstring_examples_run():
    res = doctest.testmod(P, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert res.attempted > 0 and res.failed == 0


# -- plot_signals -------------------------------------------------------------------
def test_signals_three_coloured_lines(signals):
    fig = plot_signals(signals, "tail")
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["x", "y", "z"]
    assert [to_rgba(ln.get_color()) for ln in lines] == [to_rgba(c) for c in
                                                          ("green", "red", "blue")]
    for c, ln in enumerate(lines):
        np.testing.assert_array_equal(ln.get_xdata(), signals.t)
        np.testing.assert_array_equal(ln.get_ydata(), signals["tail"][c])
    assert ax.get_ylabel() == "velocity (m/s)"
    assert "(s)" in ax.get_xlabel()


def test_signals_into_given_axes(signals):
    fig = Figure()
    ax = fig.add_subplot()
    assert plot_signals(signals, "nose", ax=ax) is fig
    assert len(ax.get_lines()) >= 3


def test_signals_unknown_name_lists_names(signals):
    with pytest.raises(KeyError, match=r"'ear'.*nose.*tail"):
        plot_signals(signals, "ear")


def test_signals_bad_type():
    with pytest.raises(TypeError, match="signals must be"):
        plot_signals(np.zeros((1, 3, 4)), "a")


def test_bad_ax(signals):
    with pytest.raises(TypeError, match="ax must be"):
        plot_signals(signals, "nose", ax="here")


# -- plot_spectrum ------------------------------------------------------------------
def _spectrum():
    freq = np.linspace(0.0, 500.0, 1001)
    peaks = np.array([40.0, 90.0, 300.0])
    amp = np.zeros((3, freq.size))
    for c, (f, a) in enumerate(zip(peaks, (1.0, 0.5, 0.2))):
        amp[c] += a * np.exp(-0.5 * ((freq - f) / 2.0) ** 2)
    return freq, amp, peaks


def test_spectrum_three_components_peaks_labelled():
    freq, amp, peaks = _spectrum()
    fig = plot_spectrum(freq, amp, peaks_hz=peaks, matched_modes=[4, 0, None], title="nose")
    ax = fig.axes[0]
    comp = [ln for ln in ax.get_lines() if ln.get_label() in ("x", "y", "z")]
    assert [to_rgba(ln.get_color()) for ln in comp] == [to_rgba(c) for c in
                                                         ("green", "red", "blue")]
    marks = [ln for ln in ax.get_lines() if ln.get_gid() == "peaks"]
    assert len(marks) == 1
    np.testing.assert_allclose(marks[0].get_xdata(), peaks)
    np.testing.assert_allclose(marks[0].get_ydata(), [1.0, 0.5, 0.2], rtol=1e-12)
    assert [t.get_text() for t in ax.texts] == ["mode 4", "?", "?"]
    assert ax.get_title() == "nose"
    assert "Hz" in ax.get_xlabel() and "m/s" in ax.get_ylabel()


def test_spectrum_zoom_hides_high_peaks():
    freq, amp, peaks = _spectrum()
    fig = plot_spectrum(freq, amp[1], peaks_hz=peaks, matched_modes=[4, 7, 12], f_max=100.0)
    ax = fig.axes[0]
    assert ax.get_xlim() == (0.0, 100.0)
    assert [t.get_text() for t in ax.texts] == ["mode 4", "mode 7"]
    (marks,) = [ln for ln in ax.get_lines() if ln.get_gid() == "peaks"]
    np.testing.assert_allclose(marks.get_xdata(), [40.0, 90.0])
    assert ax.get_ylim()[1] == pytest.approx(1.3 * amp[1][freq <= 100.0].max())


def test_spectrum_peaks_without_modes_unlabelled():
    freq, amp, peaks = _spectrum()
    ax = plot_spectrum(freq, amp, peaks_hz=peaks).axes[0]
    assert len(ax.texts) == 0
    assert len([ln for ln in ax.get_lines() if ln.get_gid() == "peaks"]) == 1


@pytest.mark.parametrize("kwargs, match", [
    (dict(amp=np.zeros((2, 1001))), r"amp must have shape"),
    (dict(amp=np.zeros(10)), r"amp must have shape"),
    (dict(freq=np.zeros(1001)), r"freq must hold"),
    (dict(matched_modes=[1, 2]), r"matched_modes must be empty or have one entry per peak"),
    (dict(matched_modes=[1, -2, 3]), r"matched_modes must hold mode numbers >= 1"),
    (dict(matched_modes=[1, 2.5, 3]), r"matched_modes must hold integer"),
    (dict(f_max=-1.0), r"f_max must be a positive"),
    (dict(peaks_hz=[[1.0]], matched_modes=()), r"peaks_hz must have shape"),
])
def test_spectrum_bad_inputs(kwargs, match):
    freq, amp, peaks = _spectrum()
    args = dict(freq=freq, amp=amp, peaks_hz=peaks, matched_modes=[1, 2, 3])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        plot_spectrum(args.pop("freq"), args.pop("amp"), **args)


# -- plot_frequency_table -----------------------------------------------------------
def test_frequency_table_first_n():
    f = np.sort(np.random.default_rng(0).uniform(10.0, 900.0, 150))
    ax = plot_frequency_table(f).axes[0]
    (line,) = ax.get_lines()
    np.testing.assert_array_equal(line.get_xdata(), np.arange(1, 101))
    np.testing.assert_array_equal(line.get_ydata(), f[:100])
    assert ax.get_ylabel() == "frequency (Hz)"
    (short,) = plot_frequency_table(f[:7], n=100).axes[0].get_lines()
    assert short.get_xdata().tolist() == list(range(1, 8))


@pytest.mark.parametrize("freq_hz, n, match", [
    ([], 10, "freq_hz must not be empty"),
    ([[1.0, 2.0]], 10, r"freq_hz must have shape"),
    ([1.0, np.nan], 10, "freq_hz must be finite"),
    ([1.0, 2.0], 0, "n must be a positive integer"),
    ([1.0, 2.0], 2.5, "n must be a positive integer"),
])
def test_frequency_table_bad_inputs(freq_hz, n, match):
    with pytest.raises(ValueError, match=match):
        plot_frequency_table(freq_hz, n=n)


# -- plot_conservation --------------------------------------------------------------
def _history(n_t=201):
    t = np.linspace(0.0, 0.1, n_t)
    on = t <= 0.01
    e = np.where(on, 0.5 * (t / 0.01), 0.5)
    p = np.zeros((3, n_t))
    p[0] = np.where(on, -1.0 + 2.0 * t / 0.01, 1.0)
    L = np.zeros((3, n_t))
    L[0] = np.where(on, 0.3 * t / 0.01, 0.3)
    return t, e, p, L


def test_conservation_panels_and_pulse():
    t, e, p, L = _history()
    fig = plot_conservation(t, e, p, L, pulse=(0.0, 0.01))
    assert len(fig.axes) == 3
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["energy (J)", "linear momentum (kg m/s)", "angular momentum (kg m²/s)"]
    for ax in fig.axes:
        (span,) = _spans(ax)
        assert _x_range(span) == pytest.approx((0.0, 0.01))
    for ax, x in zip(fig.axes[1:], (p, L)):
        lines = [ln for ln in ax.get_lines() if ln.get_label() in ("x", "y", "z")]
        assert [to_rgba(ln.get_color()) for ln in lines] == [to_rgba(c) for c in
                                                              ("green", "red", "blue")]
        np.testing.assert_array_equal(lines[0].get_ydata(), x[0])
    assert "(s)" in fig.axes[-1].get_xlabel()


def test_conservation_two_panels_no_pulse_into_axes():
    t, e, p, _ = _history()
    fig = Figure()
    axes = fig.subplots(2, 1)
    assert plot_conservation(t, e, p, ax=axes) is fig
    assert all(_spans(ax) == [] for ax in axes)
    with pytest.raises(ValueError, match="ax must hold 2 axes"):
        plot_conservation(t, e, p, ax=[axes[0]])


@pytest.mark.parametrize("change, match", [
    (dict(energy=np.zeros(5)), r"energy must have shape \(n_t,\) = \(201,\)"),
    (dict(momentum=np.zeros((201, 3))), r"momentum must have shape \(3, n_t\)"),
    (dict(angular_momentum=np.zeros(201)), r"angular_momentum must have shape"),
    (dict(pulse=(0.02, 0.01)), r"pulse must be finite times with t0 <= t1"),
    (dict(pulse=0.01), r"pulse must be a pair"),
    (dict(t=np.zeros((2, 201))), r"t must have shape"),
])
def test_conservation_bad_inputs(change, match):
    t, e, p, L = _history()
    args = dict(t=t, energy=e, momentum=p, angular_momentum=L, pulse=(0.0, 0.01))
    args.update(change)
    with pytest.raises(ValueError, match=match):
        plot_conservation(args.pop("t"), args.pop("energy"), args.pop("momentum"), **args)


# -- save_figure --------------------------------------------------------------------
def test_save_png_and_svg(tmp_path, signals):
    fig = plot_signals(signals, "tail")
    png = save_figure(fig, tmp_path / "new" / "dir" / "tail.png", dpi=50)
    data = png.read_bytes()
    assert png.stat().st_size > 0 and data[:8] == b"\x89PNG\r\n\x1a\n"
    svg = save_figure(fig, str(tmp_path / "tail.SVG"))
    assert b"<svg" in svg.read_bytes()[:2000]


def test_save_draws_with_its_settings_and_restores_them(tmp_path, signals):
    """`save_figure` draws under `SAVE_RC` (text unhinted) and leaves rcParams as they were."""
    import matplotlib

    from modalsuper.report._figures import SAVE_RC

    fig = plot_signals(signals, "tail")
    seen = []
    fig.canvas.mpl_connect("draw_event",
                           lambda _: seen.append(matplotlib.rcParams["text.hinting"]))
    before = matplotlib.rcParams["text.hinting"]
    save_figure(fig, tmp_path / "tail.png")
    assert seen == [SAVE_RC["text.hinting"]] and SAVE_RC["text.hinting"] == "no_hinting"
    assert matplotlib.rcParams["text.hinting"] == before


@pytest.mark.parametrize("transparent", [False, True])
def test_save_png_is_what_matplotlib_writes(tmp_path, signals, transparent):
    """Oracle: the figure as matplotlib's own savefig writes it, pixel for pixel (drawn under
    the same settings); an opaque figure is stored as RGB, a transparent one keeps alpha."""
    import matplotlib
    from matplotlib.image import imread
    from PIL import Image

    from modalsuper.report._figures import SAVE_RC

    fig = plot_signals(signals, "tail")
    if transparent:
        fig.patch.set_alpha(0.0)
    ours = save_figure(fig, tmp_path / "ours.png", dpi=73)
    with matplotlib.rc_context(SAVE_RC):
        fig.savefig(tmp_path / "theirs.png", dpi=73)
    a, b = imread(ours), imread(tmp_path / "theirs.png")
    with Image.open(ours) as im:
        assert im.mode == ("RGBA" if transparent else "RGB")
        assert im.info["dpi"] == pytest.approx((73, 73), abs=0.01)
    assert a.shape[:2] == b.shape[:2] == (int(3.5 * 73), int(7.0 * 73))
    np.testing.assert_array_equal(a[..., :3], b[..., :3])
    if transparent:
        np.testing.assert_array_equal(a[..., 3], b[..., 3])


def test_save_bad_inputs(tmp_path, signals):
    fig = plot_signals(signals, "tail")
    with pytest.raises(ValueError, match=r"path must end in one of \['.png', '.svg'\]"):
        save_figure(fig, tmp_path / "a.jpg")
    with pytest.raises(ValueError, match="dpi must be a positive"):
        save_figure(fig, tmp_path / "a.png", dpi=0)
    with pytest.raises(TypeError, match="fig must be a matplotlib Figure"):
        save_figure("fig", tmp_path / "a.png")
