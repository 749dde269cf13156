"""Fast demo figures: a reused figure draws the same picture, `save_figures`, the envelope bands.

`plot_signal_overview` and `plot_spectrum_overview` accept ``fig=`` (a figure they returned
before) and draw into it again; the oracle is a new figure of the same data, compared pixel by
pixel after both are rendered by Agg.
"""

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from modalsuper.report import _figures, plot  # noqa: E402
from modalsuper.sensors import Signals  # noqa: E402


def _signals(n=24001, t_end=600.0):
    t = np.linspace(0.0, t_end, n)
    rng = np.random.default_rng(3)
    f = rng.uniform(0.5, 8.0, (2, 3, 4))
    v = np.stack([[np.sin(2 * np.pi * np.outer(fi, t)).sum(axis=0) * (0.1 + j)
                   for j, fi in enumerate(fs)] for fs in f])
    return Signals(t, v, ("nose", "tail"), np.zeros((2, 3)), "velocity")


def _pixels(fig):
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def test_reused_signal_figure_is_the_new_figure():
    s = _signals()
    kw = dict(t_detail=6.0, shade=[(0.0, 0.7)])
    other = plot.plot_signal_overview(s, "tail", t_detail=20.0, shade=[(1.0, 2.0), (3.0, 4.0)])
    _pixels(other)
    again = plot.plot_signal_overview(s, "nose", fig=other, **kw)
    assert again is other
    fresh = plot.plot_signal_overview(s, "nose", **kw)
    np.testing.assert_array_equal(_pixels(again), _pixels(fresh))
    assert [len(ax.collections) for ax in again.axes] == [0, 3]
    assert again.axes[0].get_title() == "sensor nose: velocity (contact shaded)"


def test_reused_spectrum_figure_is_the_new_figure():
    f = np.linspace(0.0, 20.0, 8001)
    peaks = [1.0, 3.0, 3.02, 9.0]
    amp = sum(np.exp(-((f - p) / 0.01) ** 2) for p in peaks)
    other = plot.plot_spectrum_overview(f, 3.0 * amp[::-1], peaks_hz=[11.0, 17.0],
                                        matched_modes=[5, None], f_max=20.0, title="other")
    _pixels(other)
    kw = dict(peaks_hz=peaks, matched_modes=[1, 14, 15, None], f_max=20.0, f_zoom=5.0)
    again = plot.plot_spectrum_overview(f, amp, fig=other, **kw)
    fresh = plot.plot_spectrum_overview(f, amp, **kw)
    assert again.axes[0].get_title() == ""          # the old title does not stay
    assert [t.get_text() for t in again.axes[0].texts] == ["mode 1", "modes 14-15", "?"]
    np.testing.assert_array_equal(_pixels(again), _pixels(fresh))


def test_fig_must_come_from_the_same_builder():
    s = _signals(n=101, t_end=10.0)
    spec = plot.plot_spectrum_overview([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    with pytest.raises(TypeError, match="fig must be None or a figure returned by "
                                        "plot_signal_overview, got Figure labelled "
                                        "'plot_spectrum_overview'"):
        plot.plot_signal_overview(s, "nose", t_detail=1.0, fig=spec)
    with pytest.raises(TypeError, match="got str"):
        plot.plot_spectrum_overview([0.0, 1.0], [0.0, 1.0], fig="figure.png")


def test_envelope_bands_are_split_and_cover_the_record():
    s = _signals()
    fig = plot.plot_signal_overview(s, "nose", t_detail=5.0, n_bins=1500)
    bands = fig.axes[1].collections
    tb, lo, hi = plot.envelope(s.t, s["nose"], 1500)
    for band, low, high in zip(bands, lo, hi):
        paths = band.get_paths()
        # more than one path: Agg's single-path (marker) route is the slow one
        assert len(paths) >= 3 and len(paths) == int(np.ceil((tb.size - 1) / _figures._BAND_CHUNK))
        xy = np.concatenate([p.vertices for p in paths])
        assert xy[:, 0].min() == tb[0] and xy[:, 0].max() == tb[-1]
        assert xy[:, 1].min() == low.min() and xy[:, 1].max() == high.max()
        # every bin's low and high value is a vertex of some path
        for k in (0, 499, 500, 501, tb.size - 1):
            assert np.any((xy[:, 0] == tb[k]) & (xy[:, 1] == low[k]))
            assert np.any((xy[:, 0] == tb[k]) & (xy[:, 1] == high[k]))


def test_save_figures_reuses_and_collects(tmp_path):
    s = _signals(n=2001, t_end=60.0)
    seen = []

    def spy(*args, **kwargs):
        seen.append(kwargs.get("fig"))
        return plot.plot_signal_overview(*args, **kwargs)

    spy.__signature__ = __import__("inspect").signature(plot.plot_signal_overview)
    tasks = [(f"{n}.png", spy, (s, n), dict(t_detail=5.0)) for n in ("nose", "tail", "nose")]
    tasks.insert(1, ("bad.png", plot.plot_frequency_table, ([],), {}))
    tasks.append(("table.svg", plot.plot_frequency_table, ([1.0, 2.0],), {}))
    written, errors = plot.save_figures(tasks, tmp_path / "figs", on_error="collect")
    assert written == ["nose.png", "tail.png", "nose.png", "table.svg"]
    assert errors == ["bad.png: InputError: freq_hz must not be empty"]
    assert seen[0] is None and seen[1] is not None and seen[2] is seen[1]
    assert (tmp_path / "figs" / "tail.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "figs" / "table.svg").exists()
    _, _ = plot.save_figures(tasks[:1] + tasks[2:3], tmp_path, reuse=False)
    assert seen[3] is None and seen[4] is None
    with pytest.raises(ValueError, match="freq_hz must not be empty"):
        plot.save_figures(tasks[1:2], tmp_path)
    with pytest.raises(ValueError, match='on_error must be "raise" or "collect", got \'skip\''):
        plot.save_figures(tasks, tmp_path, on_error="skip")
