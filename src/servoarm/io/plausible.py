"""Warnings for values that are valid numbers but implausible for a six-axis industrial robot:
most often millimetres under a metre label, or degrees under a radian label."""

from __future__ import annotations

import warnings

import numpy as np

from .errors import ServoarmWarning

REACH = 10.0  # m: the largest arms of this class reach about 4 m
TURNS = 4 * np.pi  # rad: joints turn at most two turns (+-720 deg) either way


def check_lengths(values_m, what: str) -> None:
    """Warn if any of `values_m` [m] is beyond REACH; `what` names them (file, column)."""
    largest = float(np.max(np.abs(values_m), initial=0.0))
    if largest > REACH:
        warnings.warn(
            f"{what}: lengths up to {largest:g} m, more than a robot of this class spans ({REACH:g} m); "
            "millimetres labelled as metres?",
            ServoarmWarning,
            stacklevel=2,
        )


def check_angles(values_rad, what: str) -> None:
    """Warn if any of `values_rad` [rad] is beyond TURNS; `what` names them (file, column)."""
    largest = float(np.max(np.abs(values_rad), initial=0.0))
    if largest > TURNS * (1 + 1e-9):
        warnings.warn(
            f"{what}: angles up to {largest:g} rad ({np.degrees(largest):g} deg), more than two turns; "
            "degrees labelled as radians?",
            ServoarmWarning,
            stacklevel=2,
        )
