"""Rest-to-rest profiles of a path parameter s: Ruckig's time-optimal jerk-limited one, the
acceleration-limited trapezoid, the smooth quintic, and a profile warped in time where it must
run slower. Each has ``length``, ``duration`` and ``sample(t)``, which gives s and its first
three derivatives at times t.

Units: s in the move's unit (m, rad, or the fraction of a joint move), t in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.errors import ServoarmError

PROFILES = ("ruckig", "trapezoid", "quintic")


@dataclass(frozen=True)
class Profile:
    """A rest-to-rest motion of s from 0 to `length` in phases of constant jerk: phase i lasts
    durations[i] [s], starts in state (p0, v0, a0)[i] and has jerk[i]."""

    length: float
    durations: np.ndarray
    jerk: np.ndarray
    p0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.durations.sum())

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(s, s', s'', s''') at times t [s]; before 0 at rest at 0, after the end at rest at length."""
        t = np.asarray(t, float)
        starts = np.concatenate([[0.0], np.cumsum(self.durations)])
        i = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.durations) - 1)
        dt = np.clip(t, 0.0, self.duration) - starts[i]
        j, a, v, p = self.jerk[i], self.a0[i], self.v0[i], self.p0[i]
        pos = p + v * dt + a * dt**2 / 2 + j * dt**3 / 6
        vel = v + a * dt + j * dt**2 / 2
        acc = a + j * dt
        done = t >= self.duration
        return (
            np.where(done, self.length, pos),
            np.where(done, 0.0, vel),
            np.where(done, 0.0, acc),
            np.where(done | (t < 0), 0.0, j),
        )


PROFILE_LIMITS = (1e-9, 1e12)  # SI: the range of a profile's speed, acceleration and jerk limits


def _check_limits(length, v, a, jerk=None):
    low, high = PROFILE_LIMITS
    for name, value in (("speed", v), ("acceleration", a), ("jerk", jerk)):
        if value is not None and not (np.isfinite(value) and low <= value <= high):
            raise ServoarmError(f"profile {name} limit {value!r} must lie in [{low:g}, {high:g}]")
    if not (np.isfinite(length) and length >= 0):
        raise ServoarmError(f"profile length {length!r} must be finite and >= 0")


def ruckig_profile(length: float, v: float, a: float, jerk: float) -> Profile:
    """The time-optimal jerk-limited rest-to-rest profile (Ruckig) over `length`."""
    from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

    _check_limits(length, v, a, jerk)
    if length == 0:
        return Profile(0.0, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [float(length)]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [float(v)], [float(a)], [float(jerk)]
    traj = Trajectory(1)
    try:
        result = Ruckig(1).calculate(inp, traj)
    except RuckigError as exc:  # limits it cannot work with
        raise ServoarmError(
            f"Ruckig found no profile for length {length:g} with limits {v:g}, {a:g}, {jerk:g} "
            f"({str(exc).strip() or type(exc).__name__})"
        ) from None
    if result not in (Result.Working, Result.Finished):
        raise ServoarmError(
            f"Ruckig found no profile for length {length:g} with limits {v:g}, {a:g}, {jerk:g} ({result})"
        )
    p = traj.profiles[0][0]
    return Profile(
        float(length), np.array(p.t), np.array(p.j), np.array(p.p[:-1]), np.array(p.v[:-1]), np.array(p.a[:-1])
    )


def trapezoid_profile(length: float, v: float, a: float) -> Profile:
    """The acceleration-limited rest-to-rest profile (trapezoidal speed) over `length`."""
    _check_limits(length, v, a)
    if length == 0:
        return Profile(0.0, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    v = min(v, np.sqrt(length * a))  # a triangle if the top speed is not reached
    t_acc = v / a
    t_const = max(length / v - t_acc, 0.0)
    s_acc = 0.5 * a * t_acc**2
    return Profile(
        float(length),
        np.array([t_acc, t_const, t_acc]),
        np.zeros(3),
        np.array([0.0, s_acc, length - s_acc]),
        np.array([0.0, v, v]),
        np.array([a, 0.0, -a]),
    )


@dataclass(frozen=True)
class QuinticProfile:
    """The rest-to-rest quintic s = L (10 x^3 - 15 x^4 + 6 x^5), x = t / duration: smooth in
    acceleration and jerk-limited, but not time-optimal. Its duration is the shortest that keeps
    the peaks 1.875 L/T, (10/sqrt 3) L/T^2 and 60 L/T^3 within the limits."""

    length: float
    duration: float

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, float)
        if self.duration == 0:
            z = np.zeros_like(t)
            return np.full_like(t, self.length), z, z, z
        T, L = self.duration, self.length
        x = np.clip(t / T, 0.0, 1.0)
        inside = (t > 0) & (t < T)
        s = L * (10 * x**3 - 15 * x**4 + 6 * x**5)
        v = L / T * (30 * x**2 - 60 * x**3 + 30 * x**4)
        a = L / T**2 * (60 * x - 180 * x**2 + 120 * x**3)
        j = L / T**3 * (60 - 360 * x + 360 * x**2)
        return s, np.where(inside, v, 0.0), np.where(inside, a, 0.0), np.where(inside, j, 0.0)


def quintic_profile(length: float, v: float, a: float, jerk: float) -> QuinticProfile:
    _check_limits(length, v, a, jerk)
    duration = max(1.875 * length / v, np.sqrt(10 / np.sqrt(3) * length / a), np.cbrt(60 * length / jerk))
    return QuinticProfile(float(length), float(duration))


@dataclass(frozen=True)
class WarpedProfile:
    """A profile run slower where needed: at its own time tau it runs k(tau) >= 1 times slower,
    so real time is t(tau) = integral of k. tau [s] and k on a grid; k varies slowly (its
    envelope is smoothed), so the speeds scale by 1/k and the accelerations nearly by 1/k^2."""

    base: object
    tau: np.ndarray
    k: np.ndarray

    @property
    def length(self) -> float:
        return self.base.length

    @property
    def real_times(self) -> np.ndarray:
        """t(tau) [s] on the tau grid: the trapezoidal integral of k."""
        return np.concatenate([[0.0], np.cumsum((self.k[1:] + self.k[:-1]) / 2 * np.diff(self.tau))])

    @property
    def duration(self) -> float:
        return float(self.real_times[-1] + max(self.base.duration - self.tau[-1], 0.0))

    def sample(self, t):
        t = np.asarray(t, float)
        times = self.real_times
        inside = t <= times[-1]
        tau = np.where(inside, np.interp(t, times, self.tau), self.tau[-1] + (t - times[-1]))
        k = np.where(inside, np.interp(t, times, self.k), 1.0)
        s, sd, sdd, sddd = self.base.sample(tau)
        return s, sd / k, sdd / k**2, sddd / k**3


def make_profile(kind: str, length: float, v: float, a: float, jerk: float):
    """A rest-to-rest profile over `length` under the limits: "ruckig" (time-optimal,
    jerk-limited), "trapezoid" (acceleration-limited), "quintic" (jerk-limited, smooth)."""
    if kind == "ruckig":
        return ruckig_profile(length, v, a, jerk)
    if kind == "trapezoid":
        return trapezoid_profile(length, v, a)
    if kind == "quintic":
        return quintic_profile(length, v, a, jerk)
    raise ServoarmError(f"profile {kind!r} is unknown; allowed: {', '.join(PROFILES)}")
