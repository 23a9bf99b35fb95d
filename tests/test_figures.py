"""Figures draw long lines thinned (servoarm.io.figures.thinned): at most a few thousand of the
samples, the smallest and largest of each bucket, so what the eye sees (peaks, the envelope of an
oscillation, the ends) is the same as with every sample."""

import numpy as np
import pytest

from servoarm.io.figures import thinned
from servoarm.io.report import MAX_POINTS, SPAN_FRACTION, plot_values, time_figure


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
    # The page holds them as float32 (plot_values: within 1e-4 of the span), the samples rounded.
    assert trace["x"].dtype == trace["y"].dtype == np.float32
    assert trace["y"].max() == np.float32(y.max()) and trace["y"].min() == np.float32(y.min())
    assert trace["x"][0] == np.float32(t[0]) and trace["x"][-1] == np.float32(t[-1])


def test_plot_values_are_float32_only_where_the_plot_looks_the_same():
    t, y = oscillation(1000)
    assert plot_values(y).dtype == np.float32
    assert np.abs(plot_values(y) - y).max() <= SPAN_FRACTION * np.ptp(y)
    # Micrometres on a line at 1.4 m (a TCP z that hardly moves): float32's steps (0.1 um) would
    # show as stairs, so the values stay exact.
    flat = 1.4 + 1e-6 * np.sin(t)
    assert plot_values(flat).dtype == np.float64 and np.array_equal(plot_values(flat), flat)
    assert plot_values(np.full(5, 0.5)).dtype == np.float32  # a constant float32 holds exactly
    assert plot_values(np.full(5, 0.1)).dtype == np.float64  # one it does not


def test_the_page_carries_the_plots_as_typed_arrays_and_refuses_nan(tmp_path):
    import base64
    import json

    from servoarm.io.report import write_report

    t, y = oscillation(5000)
    write_report(tmp_path / "r.html", "typed", [], {"p": time_figure(t, [("y", y, "solid")], "y [1]", "y")})
    page = (tmp_path / "r.html").read_text()
    figures = json.loads(page[page.index("const figures = ") + 16 :].split(";\n", 1)[0])
    trace = figures["p"]["data"][0]
    assert trace["y"]["dtype"] == "f4" and "shape" not in trace["y"]
    drawn = np.frombuffer(base64.b64decode(trace["y"]["bdata"]), "<f4")
    assert np.array_equal(drawn, time_figure(t, [("y", y, "solid")], "y [1]", "y")["data"][0]["y"])
    y[100] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        write_report(tmp_path / "nan.html", "typed", [], {"p": time_figure(t, [("y", y, "solid")], "y [1]", "y")})
