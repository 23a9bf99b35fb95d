"""The moving maximum and mean of servoarm.io.signals (the time warping's envelope) against
scipy.ndimage's maximum_filter1d and uniform_filter1d with mode "nearest", which they replace:
the same operations in the same order, so the same bits (a maximum is exact; the mean is
scipy's running sum)."""

import numpy as np
import pytest
from scipy.ndimage import maximum_filter1d, uniform_filter1d

from servoarm.io.errors import ServoarmError
from servoarm.io.signals import moving_maximum, moving_mean


@pytest.mark.parametrize("n", [1, 2, 5, 51, 1000, 20000])
@pytest.mark.parametrize("width", [1, 3, 7, 51, 2001])
def test_moving_windows_are_scipys_nearest_filters(n, width):
    rng = np.random.default_rng(n * 7919 + width)
    # values as the warping sees them (need factors from 1 up) and steps of three decades
    x = rng.uniform(1.0, 3.0, n) * rng.choice([1.0, 1e3], n)
    assert np.array_equal(moving_maximum(x, width), maximum_filter1d(x, width, mode="nearest"))
    assert np.array_equal(moving_mean(x, width), uniform_filter1d(x, width, mode="nearest"))


def test_moving_windows_hold_the_ends_and_keep_a_constant():
    x = np.array([5.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0])
    assert moving_maximum(x, 3).tolist() == [5.0, 5.0, 1.0, 1.0, 1.0, 2.0, 2.0]
    assert moving_mean(x, 3)[0] == pytest.approx((5 + 5 + 1) / 3, abs=1e-15)  # the end value twice
    assert np.array_equal(moving_mean(np.full(100, 1.5), 51), np.full(100, 1.5))


@pytest.mark.parametrize("width", [0, 2, -3])
def test_a_window_must_be_odd_and_positive(width):
    with pytest.raises(ServoarmError, match=f"width {width} must be an odd number"):
        moving_mean(np.ones(5), width)
