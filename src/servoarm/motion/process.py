"""Process forces along a path: a wrench that a process exerts on the robot at the TCP, given
in a task file as a constant, as a CSV over time or path length, or by a milling force model.

    wrench:                                   # in a task file; N and Nm whatever its units
      frame: tool                             # or world
      constant: [0, 0, -200, 0, 0, 0]         # or csv: forces.csv, or milling: {...}

The milling model is Altintas' linear edge-force model (Y. Altintas, Manufacturing Automation,
Cambridge University Press, chapter 2) for a cutter with straight teeth: each engaged tooth j at
immersion angle phi_j cuts a chip of thickness h = c sin(phi_j) (c the feed per tooth) and
feels tangential, radial and axial forces F = K_c a h + K_e a (a the axial depth; K_c the
cutting, K_e the edge coefficients); resolved into the feed (x), normal (y) and axial (z)
directions, with phi measured from the normal direction towards the feed,

    F_x = sum_j (-F_t cos phi_j - F_r sin phi_j),   F_y = sum_j (F_t sin phi_j - F_r cos phi_j),
    F_z = sum_j F_a.

Units: N, Nm, m, s, rad, rad/s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, FiniteFloat, model_validator

from ..io.csvfiles import LENGTH, TIME, read_unit_csv
from ..io.errors import ServoarmError
from ..io.schema import NonNegative, Positive, Strict

FORCE = {"N": 1.0}
MOMENT = {"Nm": 1.0}
WRENCH_COLUMNS = ("fx", "fy", "fz", "mx", "my", "mz")
Coefficients = Annotated[list[NonNegative], Field(min_length=3, max_length=3)]


class MillingSpec(Strict):
    """A milling operation (SI): teeth, spindle_speed [rad/s], feed_per_tooth, axial_depth,
    radial_width and tool_diameter [m], mode (up or down milling), cutting_coefficients
    [tangential, radial, axial] [N/m^2] and edge_coefficients [N/m]. The forces are those on
    the cutter in the tool frame, with x the feed direction and z the tool axis."""

    teeth: Annotated[int, Field(ge=1, le=100)]
    spindle_speed: Positive
    feed_per_tooth: Positive
    axial_depth: Positive
    radial_width: Positive
    tool_diameter: Positive
    mode: Literal["up", "down"] = "down"
    cutting_coefficients: Coefficients
    edge_coefficients: Coefficients = Field(default_factory=lambda: [0.0, 0.0, 0.0])

    @model_validator(mode="after")
    def _width_within_the_cutter(self):
        if self.radial_width > self.tool_diameter:
            raise ValueError(
                f"radial_width {self.radial_width} m is wider than the tool_diameter {self.tool_diameter} m"
            )
        return self


class WrenchSpec(Strict):
    """The process wrench on the TCP: exactly one of ``constant`` (6 values, N and Nm), ``csv``
    (a file of ``t_s`` or ``s_m``/``s_mm`` (path length) and fx_N fy_N fz_N mx_Nm my_Nm mz_Nm,
    linear in between) or ``milling``, in the ``frame`` tool (default) or world."""

    frame: Literal["tool", "world"] = "tool"
    constant: Optional[Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]] = None
    csv: Optional[str] = None
    milling: Optional[MillingSpec] = None

    @model_validator(mode="after")
    def _one_source(self):
        if sum(x is not None for x in (self.constant, self.csv, self.milling)) != 1:
            raise ValueError("give exactly one of 'constant' (6 values), 'csv' (a file) or 'milling'")
        if self.milling is not None and self.frame != "tool":
            raise ValueError("a 'milling' wrench is given in the tool frame (x the feed, z the tool axis)")
        return self


def immersion(mode: str, radial_width: float, tool_diameter: float) -> tuple[float, float]:
    """Entry and exit angles [rad] of a tooth, measured from the normal direction: up milling
    enters at 0, down milling leaves at pi."""
    swept = float(np.arccos(1.0 - 2.0 * radial_width / tool_diameter))
    return (0.0, swept) if mode == "up" else (np.pi - swept, np.pi)


def milling_force(t, spec: MillingSpec) -> np.ndarray:
    """The cutting force [N] (n, 3) on the cutter in the feed, normal and axial directions at
    times t (n,) [s], from Altintas' linear edge-force model (module docstring).

    Parameters
    ----------
    t : (n,) array
        Times [s]; the spindle angle is spindle_speed * t.
    spec : MillingSpec
        The operation.
    """
    start, end = immersion(spec.mode, spec.radial_width, spec.tool_diameter)
    kt, kr, ka = spec.cutting_coefficients
    et, er, ea = spec.edge_coefficients
    a, c = spec.axial_depth, spec.feed_per_tooth
    phi = (spec.spindle_speed * np.asarray(t, float))[:, None] + 2 * np.pi * np.arange(spec.teeth) / spec.teeth
    phi = np.mod(phi, 2 * np.pi)
    engaged = (phi >= start) & (phi <= end)
    h = c * np.sin(phi)
    ft, fr, fa = (engaged * (k * a * h + e * a) for k, e in ((kt, et), (kr, er), (ka, ea)))
    return np.stack(
        [
            np.sum(-ft * np.cos(phi) - fr * np.sin(phi), axis=1),
            np.sum(ft * np.sin(phi) - fr * np.cos(phi), axis=1),
            np.sum(fa, axis=1),
        ],
        axis=1,
    )


def _interval_means(t: np.ndarray, spec: MillingSpec, points: int = 512) -> np.ndarray:
    """The milling force at the setpoints t, each the mean over the whole tooth periods that
    cover its setpoint interval (at least one): the simulator takes the wrench linear between
    setpoints, which cannot carry tooth passes, and sampling them would alias."""
    period = 2 * np.pi / (spec.spindle_speed * spec.teeth)
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    width = period * max(1.0, np.ceil(step / period - 1e-9))
    offsets = ((np.arange(points) + 0.5) / points - 0.5) * width
    return milling_force((t[:, None] + offsets).ravel(), spec).reshape(len(t), points, 3).mean(axis=1)


def _csv_wrench(path: Path, t: np.ndarray, s: np.ndarray, what: str) -> np.ndarray:
    columns = {
        "t": TIME,
        "s": LENGTH,
        **{n: FORCE for n in WRENCH_COLUMNS[:3]},
        **{n: MOMENT for n in WRENCH_COLUMNS[3:]},
    }
    table = read_unit_csv(path, columns, "t_s or s_m|s_mm, fx_N, fy_N, fz_N, mx_Nm, my_Nm, mz_Nm")
    missing = [n for n in WRENCH_COLUMNS if n not in table]
    if missing or ("t" in table) == ("s" in table):
        raise ServoarmError(
            f"{path}: a wrench CSV needs one of t_s or s_m (path length) and fx_N, fy_N, fz_N, "
            f"mx_Nm, my_Nm, mz_Nm{' (missing: ' + ', '.join(missing) + ')' if missing else ''}"
        )
    axis, name, unit, over = (table["t"], "t_s", "s", t) if "t" in table else (table["s"], "s", "m", s)
    if np.any(np.diff(axis) <= 0):
        raise ServoarmError(f"{path}: the values of {name} must increase from row to row")
    if axis[0] > over[0] + 1e-9 or axis[-1] < over[-1] - 1e-9:
        raise ServoarmError(
            f"{what}: {path} covers {name} {axis[0]:g} to {axis[-1]:g} {unit}, but the move runs "
            f"from {over[0]:g} to {over[-1]:g} {unit}: the wrench must cover the whole move"
        )
    return np.stack([np.interp(over, axis, table[n]) for n in WRENCH_COLUMNS], axis=1)


def process_wrench(spec: WrenchSpec, plan, folder: Path = Path("."), what: str = "wrench") -> np.ndarray:
    """The wrench (N, 6) [N, N, N, Nm, Nm, Nm] on the TCP in the world frame at each setpoint of
    `plan` (a servoarm.motion.plan.Plan), the moment about the TCP.

    Parameters
    ----------
    spec : WrenchSpec
        The task file's ``wrench``.
    plan : servoarm.motion.plan.Plan
        Setpoints every T_Ax; a wrench in the tool frame turns with the target TCP, a CSV over
        path length follows the target TCP's travelled distance.
    folder : Path
        The folder a CSV file name is relative to.
    what : str
        Names the wrench in error messages.
    """
    t = plan.t
    travelled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(plan.pose[:, :3, 3], axis=0), axis=1))])
    if spec.constant is not None:
        local = np.tile(np.asarray(spec.constant, float), (len(t), 1))
    elif spec.csv is not None:
        local = _csv_wrench(folder / spec.csv, t - t[0], travelled, what)
    else:
        local = np.concatenate([_interval_means(t - t[0], spec.milling), np.zeros((len(t), 3))], axis=1)
    if spec.frame == "world":
        return local
    r = plan.pose[:, :3, :3]
    return np.concatenate([np.einsum("nij,nj->ni", r, local[:, :3]), np.einsum("nij,nj->ni", r, local[:, 3:])], axis=1)
