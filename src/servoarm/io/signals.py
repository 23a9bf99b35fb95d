"""Measured signals made ready for identification: zero-phase low-pass filtering, speeds and
accelerations by differentiation, the same filter on the torques (parallel filtering), decimation
and the exclusion of standstill. Every step has a stated default (:class:`SignalOptions`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import ServoarmError

if TYPE_CHECKING:  # the column maps' pydantic models are not needed to build the command line
    from .columnmap import Recording


@dataclass(frozen=True)
class SignalOptions:
    """How measurements are prepared.

    cutoff_hz : low-pass cut-off [Hz] of the 4th-order Butterworth filter run forwards and
        backwards (zero phase), on angles and torques alike; default 25 Hz, at most 0.4 times the
        Nyquist frequency. The excitation of industrial robots lies below a few Hz; 25 Hz keeps
        the drive's own oscillations (which the rotor inertia sees) and removes encoder noise
        that differentiation would amplify.
    encoder : which encoder's angle to use where a file has both, ``motor`` (default: the
        encoder the drive and its rotor see) or ``link``.
    decimate : keep every n-th sample after filtering (default 2: 8 ms at a 4 ms log; the filter
        has removed what the coarser grid could alias).
    standstill_speed : samples of an axis whose speed is below this [rad/s] are left out for
        that axis (default 0.5 deg/s): at rest the torque sits anywhere in the stiction band.
    """

    cutoff_hz: float = 25.0
    encoder: str = "motor"
    decimate: int = 2
    standstill_speed: float = np.radians(0.5)


@dataclass(frozen=True)
class Samples:
    """Prepared signals on the decimated grid: times (n,) [s], joint angles q, speeds qd,
    accelerations qdd (n, 6) [rad, rad/s, rad/s^2], motor torques filtered and raw (n, 6) [Nm]
    (None without torque columns) and the mask `moving` (n, 6) of samples outside standstill."""

    source: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    torque: np.ndarray | None
    torque_raw: np.ndarray | None
    moving: np.ndarray


def interpolate_columns(t_new, t, values: np.ndarray) -> np.ndarray:
    """Each column of `values` (n, k), sampled at the increasing times (or path parameters) t
    (n,), taken linearly at t_new (m,), held at the ends: an (m, k) array."""
    return np.stack([np.interp(t_new, t, values[:, j]) for j in range(values.shape[1])], axis=1)


def _edge_padded(x: np.ndarray, width: int) -> np.ndarray:
    """x (n,) with width // 2 copies of its first and last values before and after it."""
    if width < 1 or width % 2 == 0:
        raise ServoarmError(f"moving window: width {width} must be an odd number of samples >= 1")
    return np.pad(x, width // 2, mode="edge")


def moving_maximum(x: np.ndarray, width: int) -> np.ndarray:
    """The largest value (n,) of x (n,) over a centred window of `width` samples (odd), the
    window's part beyond an end filled with the end value: scipy.ndimage.maximum_filter1d's
    mode "nearest", exactly, without importing scipy.ndimage (about 0.3 s)."""
    return np.lib.stride_tricks.sliding_window_view(_edge_padded(x, width), width).max(axis=1)


def moving_mean(x: np.ndarray, width: int) -> np.ndarray:
    """The mean (n,) of x (n,) over a centred window of `width` samples (odd), the window's
    part beyond an end filled with the end value: scipy.ndimage.uniform_filter1d's mode
    "nearest" in its operations (a running sum: the first window added up in order, then per
    step the entering sample minus the leaving one; np.cumsum adds in order), so its bits."""
    padded = _edge_padded(np.asarray(x, dtype=float), width)
    first = np.cumsum(padded[:width])[-1]
    sums = np.cumsum(np.concatenate([[first], padded[width:] - padded[:-width]]))
    return sums / width


def lowpass(x: np.ndarray, dt: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass of `x` (n, ...) along axis 0, sampled every
    `dt` [s], cut-off `cutoff_hz` [Hz] (limited to 0.4 of the Nyquist frequency)."""
    from scipy.signal import butter, sosfiltfilt  # here, not above: scipy.signal takes about 0.5 s to import

    nyquist = 0.5 / dt
    sos = butter(4, min(cutoff_hz, 0.4 * nyquist) / nyquist, output="sos")
    return sosfiltfilt(sos, x, axis=0)


def differentiate(x: np.ndarray, dt: float) -> np.ndarray:
    """Central differences of `x` (n, ...) along axis 0 with step `dt` [s] (one-sided at the ends)."""
    return np.gradient(x, dt, axis=0)


def savgol_derivatives(t, q, windows) -> tuple[np.ndarray, np.ndarray]:
    """Speeds and accelerations of sampled angles by zero-phase Savitzky-Golay differentiation
    (cubic) with a window per axis, as the KR300 data's published torque baseline is computed
    (data/kuka-kr300/README.md: 41 samples on axes 1-3, 11 on axes 4-6).

    Parameters
    ----------
    t : (n,) array
        Sample times [s], equally spaced.
    q : (n, 6) array
        Joint angles [rad].
    windows : sequence of 6 int
        Window length per axis [samples], odd and at least 5; longer smooths more.

    Returns
    -------
    qd, qdd : (n, 6) arrays
        Speeds [rad/s] and accelerations [rad/s^2].
    """
    from scipy.signal import savgol_filter

    t, q = np.asarray(t, float), np.asarray(q, float)
    steps = np.diff(t)
    if len(t) < 2 or steps.min() <= 0 or np.ptp(steps) > 1e-6 * steps.mean():
        raise ServoarmError("times: the samples must be equally spaced and increasing")
    dt = float(steps.mean())
    qd, qdd = np.empty_like(q), np.empty_like(q)
    for j, w in enumerate(windows):
        if w < 5 or w % 2 == 0 or w > len(t):
            raise ServoarmError(f"window of axis {j + 1}: {w} samples; it must be odd, >= 5 and at most {len(t)}")
        qd[:, j] = savgol_filter(q[:, j], w, 3, deriv=1, delta=dt)
        qdd[:, j] = savgol_filter(q[:, j], w, 3, deriv=2, delta=dt)
    return qd, qdd


def prepare(
    recording: Recording, gear_ratio, options: SignalOptions = SignalOptions(), need_torque: bool = True
) -> Samples:
    """The recording's angles filtered and differentiated, its motor torques filtered the same
    way (parallel filtering), decimated, with the standstill mask.

    Parameters
    ----------
    recording : Recording
        Read through a column map; needs a time column and angles for all six axes.
    gear_ratio : array_like (6,)
        Motor angle / joint angle, to turn joint-side torque columns into motor torques.
    options : SignalOptions
        Cut-off, encoder, decimation and standstill speed.
    need_torque : bool
        Whether the file must have a torque column per axis.

    Returns
    -------
    Samples
    """
    src = recording.source
    if recording.time is None:
        raise ServoarmError(f"{src}: identification needs a time series; the column map names no time column")
    steps = np.diff(recording.time)
    dt = float(np.median(steps))
    if np.max(np.abs(steps - dt)) > 0.01 * dt:
        raise ServoarmError(
            f"{src}: the samples must be evenly spaced in time (steps from {steps.min():g} s to "
            f"{steps.max():g} s); resample the file first"
        )
    if recording.n < 30:
        raise ServoarmError(f"{src}: {recording.n} samples are too few to filter and differentiate (at least 30)")
    q = lowpass(recording.joint_angles(options.encoder), dt, options.cutoff_hz)
    qd = differentiate(q, dt)
    qdd = differentiate(qd, dt)
    torque = raw = None
    if recording.has_torques():
        raw = recording.motor_torques(gear_ratio)
        torque = lowpass(raw, dt, options.cutoff_hz)
    elif need_torque:
        raise ServoarmError(
            f"{src}: identification needs a torque column for every axis; the column map gives "
            f"them for axes {[i + 1 for i in range(6) if i in recording.torque['motor'] or i in recording.torque['joint']]}"
        )
    k = slice(None, None, max(1, int(options.decimate)))
    moving = np.abs(qd) > options.standstill_speed

    def pick(a):
        return None if a is None else a[k]

    return Samples(src, recording.time[k], q[k], qd[k], qdd[k], pick(torque), pick(raw), moving[k])
