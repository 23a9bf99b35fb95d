"""Figures draw long lines thinned (servoarm.io.figures.thinned): at most a few thousand of the
samples, the smallest and largest of each bucket, so what the eye sees (peaks, the envelope of an
oscillation, the ends) is the same as with every sample."""

import numpy as np
import pytest

from servoarm.io.figures import thinned
from servoarm.io.report import MAX_POINTS, time_figure


def oscillation(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A 125 us log over n samples: a slow swing, a 400 Hz ringing and a few single-sample spikes."""
    t = np.arange(n) * 125e-6
    rng = np.random.default_rng(seed)
    y = np.sin(2 * np.pi * 0.3 * t) + 0.05 * np.sin(2 * np.pi * 400 * t) * np.exp(-t)
    y[rng.integers(0, n, 5)] += rng.choice([-3.0, 3.0], 5)
    return t, y


@pytest.mark.parametrize("n, points", [(38_001, 4000), (38_000, 4001), (10_007, 1000), (7, 4)])
def test_a_thinned_line_keeps_its_ends_and_every_buckets_extremes(n, points):
    t, y = oscillation(n)
    tt, yy = thinned(t, y, points)
    assert len(tt) <= points and len(tt) == len(yy)
    assert np.all(np.diff(tt) > 0)  # a subset of the samples, in their order
    assert np.array_equal(yy, y[np.searchsorted(t, tt)])
    assert (tt[0], yy[0], tt[-1], yy[-1]) == (t[0], y[0], t[-1], y[-1])
    assert yy.max() == y.max() and yy.min() == y.min()  # the spikes are drawn
    # Every stretch of samples that falls into one bucket has its extremes in the thinned line.
    buckets = (points - 2) // 2
    size = -(-n // buckets)
    for start in range(0, n, size):
        part = y[start : start + size]
        kept = yy[(tt >= t[start]) & (tt <= t[min(start + size, n) - 1])]
        assert part.max() in kept and part.min() in kept


def test_a_short_line_is_drawn_as_it_is():
    t, y = oscillation(3000)
    tt, yy = thinned(t, y)
    assert tt is t and yy is y


def test_the_reports_time_plots_carry_the_thinned_lines():
    t, y = oscillation(40_000, seed=3)
    figure = time_figure(t, [("y", y, "solid")], "y [1]", "an oscillation")
    trace = figure["data"][0]
    assert len(trace["x"]) <= MAX_POINTS
    assert max(trace["y"]) == y.max() and min(trace["y"]) == y.min()
    assert trace["x"][0] == t[0] and trace["x"][-1] == t[-1]
