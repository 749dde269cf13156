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
    assert len(a1.lines) == 3 and max(len(line.get_xdata()) for line in a1.lines) == 1001
    assert len(a2.collections) == 3        # one band per component, not 120001 points
    with pytest.raises(ValueError, match="t_detail must be after the first sample"):
        plot_signal_overview(s, "nose", t_detail=-1.0)
    with pytest.raises(KeyError, match="no sensor 'tail'"):
        plot_signal_overview(s, "tail", t_detail=1.0)
