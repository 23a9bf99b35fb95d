"""Time warping, the planner's first remedy for a joint limit: a Cartesian move run slower only
where it breaks a joint speed, acceleration or jerk limit, its profile warped in time by a
smooth factor (servoarm.motion.profiles.WarpedProfile).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..io.signals import moving_maximum, moving_mean
from .limits import limit_ratios
from .plan import MAX_SAMPLES
from .profiles import WarpedProfile
from .segments import Segment
from .tracking import TrackingJump, sample

if TYPE_CHECKING:
    from .planner import Planner


def needed_slowing(planner: Planner, piece: dict) -> np.ndarray:
    """Per sample, how many times slower the move must run there to keep the joint limits."""
    return np.maximum(np.stack(limit_ratios(planner, piece)).max(axis=(0, 2)), 1.0)


def slow_where_needed(planner: Planner, segment: Segment, piece: dict, k0: float, last: bool):
    """A Cartesian move slowed down only where it breaks a joint limit: its profile warped in
    time by a smooth factor k(tau) >= the need at each sample (an envelope over 0.1 s). Returns
    (segment, piece), or None if a few rounds do not keep the limits (then the caller slows
    the whole move). k0: the index of the move's first sample on the grid of T_Ax; last: the
    plan's last move (its grid ends at or after its end)."""
    if segment.path is None or isinstance(segment.profile, WarpedProfile):
        return None
    base = segment.profile
    tau = np.clip(piece["t"] - segment.t_start, 0.0, base.duration)
    k = np.ones_like(tau)
    width = 2 * max(3, int(round(0.1 / planner.T))) + 1
    warped = segment  # until the first round warps it
    for round_ in range(8):
        need = needed_slowing(planner, piece)
        if need.max() <= 1.0 + 1e-6:
            return warped, piece
        # The need at real time t belongs to tau(t); carry it onto the tau grid. Later rounds
        # add a margin: the change of k itself adds a little acceleration.
        need_tau = np.interp(tau, piece["tau"], need) if "tau" in piece else need
        margin = 1.001 if round_ == 0 else 1.01
        envelope = moving_maximum(k * np.where(need_tau > 1.0, need_tau * margin, 1.0), width)
        k = np.maximum(moving_mean(envelope, width), 1.0)
        warped_profile = WarpedProfile(base, tau, k)
        warped = Segment(
            segment.index, warped_profile, segment.t_start, segment.dwell, segment.q_start, path=segment.path
        )
        end = warped.t_end + segment.dwell
        k1 = np.ceil(end / planner.T - 1e-9) if last else np.floor(end / planner.T + 1e-9)
        if k1 - k0 > MAX_SAMPLES:
            return None
        try:
            piece = sample(planner, warped, np.arange(k0, k1 + 1) * planner.T)
        except TrackingJump:
            return None
        times = warped_profile.real_times
        piece["tau"] = np.interp(piece["t"] - segment.t_start, times, tau)
    return None
