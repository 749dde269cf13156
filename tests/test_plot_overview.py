"""The readable signal figure: detail window plus the record's min/max envelope."""

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from modalsuper.report.plot import envelope, plot_signal_overview  # noqa: E402
from modalsuper.sensors import Signals  # noqa: E402


@pytest.mark.parametrize("n, n_bins", [(10, 3), (1000, 7), (5, 50), (60001, 1500)])
def test_envelope_is_the_binwise_min_and_max(n, n_bins):
    rng = np.random.default_rng(n)
    t = np.sort(rng.uniform(0, 10, n))
    y = rng.standard_normal((3, n))
    tb, lo, hi = envelope(t, y, n_bins)
    assert tb.size <= n_bins and lo.shape == (3, tb.size) and np.all(np.diff(tb) > 0)
    # every sample lies in exactly one bin: the envelope holds the global extremes
    np.testing.assert_array_equal(lo.min(axis=1), y.min(axis=1))
    np.testing.assert_array_equal(hi.max(axis=1), y.max(axis=1))
    edges = np.unique(np.linspace(0, n, min(n_bins, n) + 1).astype(int))
    for k in range(tb.size):
        seg = y[:, edges[k]:edges[k + 1]]
        np.testing.assert_array_equal(lo[:, k], seg.min(axis=1))
        np.testing.assert_array_equal(hi[:, k], seg.max(axis=1))


def test_overview_draws_the_detail_and_the_envelope():
    t = np.linspace(0.0, 600.0, 120001)
    v = np.vstack([np.sin(2 * np.pi * 0.7 * t), 0.5 * np.cos(t), np.zeros_like(t)])
    s = Signals(t, v[None], ("nose",), np.zeros((1, 3)), "velocity")
    fig = plot_signal_overview(s, "nose", t_detail=5.0, shade=[(0.0, 0.6)])
    a1, a2 = fig.axes
    assert a1.get_xlim() == (0.0, 5.0)
    assert a2.get_xlim() == (0.0, 600.0)    # the whole record, no autoscale margins
    assert len(a1.lines) == 3 and max(len(line.get_xdata()) for line in a1.lines) == 1001
    assert len(a2.collections) == 3        # one band per component, not 120001 points
    with pytest.raises(ValueError, match="t_detail must be after the first sample"):
        plot_signal_overview(s, "nose", t_detail=-1.0)
    with pytest.raises(KeyError, match="no sensor 'tail'"):
        plot_signal_overview(s, "tail", t_detail=1.0)


def test_spectrum_overview_labels_clusters_once_and_marks_unmatched_peaks():
    from modalsuper.report.plot import group_labels, plot_spectrum_overview

    f = np.linspace(0.0, 20.0, 4001)
    peaks = [1.0, 3.0, 3.02, 3.04, 3.06, 9.0, 15.0]
    modes = [1, 14, 15, 16, 17, None, 30]
    amp = sum(np.exp(-((f - p) / 0.01) ** 2) for p in peaks)
    fig = plot_spectrum_overview(f, amp, peaks_hz=peaks, matched_modes=modes, f_max=20.0,
                                 f_zoom=5.0, label_gap=0.025)
    full, zoom = fig.axes
    assert [t.get_text() for t in full.texts] == ["mode 1", "modes 14-17", "?", "mode 30"]
    assert [t.get_text() for t in zoom.texts] == ["mode 1", "modes 14-17"]
    assert zoom.get_xlim() == (0.0, 5.0)
    unmatched = [ln for ln in full.lines if ln.get_gid() == "unmatched"]
    assert len(unmatched) == 1 and list(unmatched[0].get_xdata()) == [9.0]
    # clusters: neighbours closer than the gap, chained
    assert [idx for _, idx, _ in group_labels(peaks, modes, 0.5)] == [[0], [1, 2, 3, 4], [5], [6]]
