"""A recording of a real robot against the twin: the motor torques its model predicts from the
measured angles (inverse dynamics), and the errors of any prediction per axis.

    qd, qdd = savgol_derivatives(t, q, windows=[41, 41, 41, 11, 11, 11])   # servoarm.io.signals
    tau = motor_torque_along(robot, q, qd, qdd)        # (n, 6) motor side [Nm]
    fit = fit_errors(tau, measured)                     # rmse, nrmse, r2 per axis

Units: s, rad, rad/s, rad/s^2, Nm (motor side, at the gearbox input). Joint angles are DH angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from html import escape as html_escape
from typing import Literal

import numpy as np
from pydantic import Field

from ..drives.tuning import tune_robot
from ..io.errors import ServoarmError
from ..io.schema import Strict
from ..io.signals import interpolate_columns
from ..io.yamlfiles import read_spec
from .job import ControllerSpec, _apply_gains


def motor_torque_along(robot, q, qd, qdd) -> np.ndarray:
    """The model's motor torques [Nm] (n, 6) along a motion: rigid-body inverse dynamics through
    the gears, rotor inertia, gear friction and balancer (``Dynamics.motor_torque`` per sample).

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        A robot with dynamics.
    q, qd, qdd : (n, 6) arrays
        Joint angles [rad], speeds [rad/s] and accelerations [rad/s^2].
    """
    dyn = robot.require_dynamics()
    return np.array([dyn.motor_torque(a, b, c) for a, b, c in zip(q, qd, qdd)])


def fit_errors(predicted, measured) -> dict[str, np.ndarray]:
    """Errors of a prediction per axis: ``rmse`` (in the signals' unit), ``nrmse`` (the RMSE over
    the measured signal's range, max - min) and ``r2`` (1 - SSE / the measured variance times n).

    Parameters
    ----------
    predicted, measured : (n, k) arrays
        The two signals at the same samples.
    """
    p, m = np.asarray(predicted, float), np.asarray(measured, float)
    if p.shape != m.shape or p.ndim != 2 or len(p) < 2:
        raise ServoarmError(f"predicted {p.shape} and measured {m.shape} must be the same (n >= 2, k) shape")
    error = p - m
    rmse = np.sqrt(np.mean(error**2, axis=0))
    spread = np.ptp(m, axis=0)
    variance = np.sum((m - m.mean(axis=0)) ** 2, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        nrmse = np.where(spread > 0, rmse / spread, np.nan)
        r2 = np.where(variance > 0, 1 - np.sum(error**2, axis=0) / variance, np.nan)
    return {"rmse": rmse, "nrmse": nrmse, "r2": r2}


# -- replaying a recording through the closed loop ---------------------------------------------

CONTROLLER_FORMAT = "servoarm-controller/1"


class ControllerFileSpec(Strict):
    """A controller file: a job's ``controller`` block on its own, with where its values come from."""

    format: Literal["servoarm-controller/1"]
    description: str = ""
    controller: ControllerSpec
    sources: dict[str, str] = Field(default_factory=dict)


def read_controllers(path, robot) -> list:
    """The cascade parameters of a controller file: ``format: servoarm-controller/1`` and a
    ``controller`` block as in a job file (preset, speed_rule, per-axis gains), tuned for `robot`.

    Parameters
    ----------
    path : str or Path
        The controller file (YAML).
    robot : servoarm.model.robot.Robot
        The robot the preset is tuned for.

    Returns
    -------
    list of 6 servoarm.drives.tuning.AxisTuning
    """
    spec = read_spec(path, ControllerFileSpec, "controller", CONTROLLER_FORMAT).controller
    at = None if spec.tuned_at is None else np.asarray(spec.tuned_at, float)
    return _apply_gains(tune_robot(robot, spec.preset, spec.damping, spec.speed_rule, at), spec.axes, str(path))


CHANNELS = {  # name: (label, unit)
    "motor_torque": ("motor torque", "Nm"),
    "motor_angle": ("motor-encoder angle (joint side)", "rad"),
    "link_angle": ("link-encoder angle", "rad"),
    "link_minus_motor": ("link - motor angle, each less its mean", "rad"),
}


def _finite(value) -> float | None:
    """A float, or None for what the data cannot give (NaN: a constant measured signal)."""
    return float(value) if np.isfinite(value) else None


@dataclass(frozen=True)
class Channel:
    """One compared quantity: ``predicted`` and ``measured`` (n, k) at the recording's times for
    the (0-based) ``axes`` that the recording has it for, and their errors per axis."""

    axes: tuple[int, ...]
    predicted: np.ndarray
    measured: np.ndarray
    errors: dict[str, np.ndarray]


@dataclass(frozen=True)
class Replay:
    """A recording run through the twin: t (n,) [s] the compared samples, channels by name (see
    CHANNELS), the simulation itself and the settings that made it."""

    t: np.ndarray
    channels: dict[str, Channel]
    simulation: object
    settings: dict

    def summary(self) -> dict:
        """Errors per channel and axis (RMSE in the channel's unit, NRMSE over the measured range,
        R^2), JSON-ready: a value the data cannot give (a constant measured signal) is None."""

        def listed(values):
            return [_finite(v) for v in values]

        return {
            "settings": self.settings,
            "channels": {
                name: {
                    "label": CHANNELS[name][0],
                    "unit": CHANNELS[name][1],
                    "axes": [a + 1 for a in c.axes],
                    **{k: listed(v) for k, v in c.errors.items()},
                }
                for name, c in self.channels.items()
            },
        }


def _reference_on_grid(recording, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The recording's reference angles, speeds, accelerations (N, 6) at `times` (linear)."""
    out = []
    for quantity in ("angle", "speed", "acceleration"):
        series = recording.reference[quantity]
        missing = [i + 1 for i in range(6) if i not in series]
        if missing:
            raise ServoarmError(
                f"{recording.source}: the column map names no reference {quantity} for axes "
                f"{', '.join(map(str, missing))}; a replay needs the reference angle, speed and "
                "acceleration of every axis"
            )
        out.append(np.stack([np.interp(times, recording.time, series[i]) for i in range(6)], axis=1))
    return tuple(out)


def replay(robot, recording, controllers=None, substeps: int = 1) -> Replay:
    """Run the recorded reference through the twin and compare with what was measured.

    The targets are the recording's reference (angles, speeds, accelerations) resampled to the
    robot's position-controller sample time T_Ax. The speed feedforward is the reference speed
    (factor 1) and the torque feedforward the model's full motor torque of the reference
    (inverse dynamics with gravity, balancer and friction, as the KR300's published controller
    computes it), so that a speed controller without integral action holds the robot.

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        The twin (rigid or elastic joints).
    recording : servoarm.io.columnmap.Recording
        A time series with reference angles, speeds and accelerations, motor torques and at
        least the motor-encoder angles.
    controllers : list of 6 AxisTuning, optional
        The cascade parameters (default: the ``consistent`` preset).
    substeps : int
        Integration steps per current-controller sample at least (stiff friction laws need more).

    Returns
    -------
    Replay
    """
    from ..drives.simulate import SimulationOptions, simulate

    dyn = robot.require_dynamics()
    if recording.time is None:
        raise ServoarmError(f"{recording.source}: the column map gives no time column; a replay needs one")
    if not recording.has_torques():
        raise ServoarmError(f"{recording.source}: the column map gives no motor torque for every axis")
    missing = [i + 1 for i in range(6) if i not in recording.angle["motor"]]
    if missing:
        raise ServoarmError(
            f"{recording.source}: the column map names no motor-encoder angle for axes {', '.join(map(str, missing))}"
        )
    t0, t1 = float(recording.time[0]), float(recording.time[-1])
    step = dyn.sample_times.position
    grid = t0 + step * np.arange(int(np.floor((t1 - t0) / step + 1e-9)) + 1)
    q_ref, v_ref, a_ref = _reference_on_grid(recording, grid)
    feedforward = motor_torque_along(robot, q_ref, v_ref, a_ref)
    options = SimulationOptions(substeps=substeps, velocity_feedforward=1.0, torque_feedforward=0.0)
    sim = simulate(robot, controllers, q_ref, options, v_ref, a_ref, motor_torque_feedforward=feedforward)

    inside = recording.time <= t0 + sim.t[-1] + 1e-9
    t = recording.time[inside]

    def at_samples(values):
        return interpolate_columns(t - t0, sim.t, values)

    theta = sim.motor_angle if sim.motor_angle is not None else sim.q
    channels = {}

    def add(name, axes, predicted, measured, centre=False):
        if not axes:
            return
        if centre:  # encoder zero offsets: only the variation is meaningful
            predicted, measured = predicted - predicted.mean(axis=0), measured - measured.mean(axis=0)
        channels[name] = Channel(tuple(axes), predicted, measured, fit_errors(predicted, measured))

    measured_torque = recording.motor_torques(dyn.drive.gear_ratio)[inside]
    add("motor_torque", range(6), at_samples(sim.motor_torque), measured_torque)
    motor = np.stack([recording.angle["motor"][i][inside] for i in range(6)], axis=1)
    add("motor_angle", range(6), at_samples(theta), motor)
    link_axes = sorted(recording.angle["link"])
    if link_axes:
        link = np.stack([recording.angle["link"][i][inside] for i in link_axes], axis=1)
        q_link = at_samples(sim.q)[:, link_axes]
        add("link_angle", link_axes, q_link, link)
        add(
            "link_minus_motor",
            link_axes,
            q_link - at_samples(theta)[:, link_axes],
            link - motor[:, link_axes],
            centre=True,
        )
    settings = {
        "robot": robot.name,
        "recording": recording.source,
        "elastic_joints": [int(j) + 1 for j in np.flatnonzero(dyn.elasticity.elastic)],
        "position_sample_time_s": step,
        "substeps": int(sim.substeps),
        "feedforward": "reference speed, and the model's full motor torque "
        "of the reference (gravity, balancer, friction, inertia)",
        "controllers": [{"K_v": c.K_v, "K_P": c.K_P, "T_n": c.T_n, "T_Gn": c.T_Gn} for c in sim.tuning],
    }
    return Replay(t, channels, sim, settings)


def write_replay(replays: dict[str, Replay], out, title: str) -> list[str]:
    """Write the replays of one recording (by twin name, e.g. ``elastic`` and ``rigid``) into the
    folder `out`: ``summary.json`` (errors per channel and axis), ``series.csv`` (every compared
    signal at the recording's samples, SI units) and a self-contained ``report.html``.

    Returns
    -------
    list of str
        The names of the files written.
    """
    from ..io.files import json_text, output_folder, write_table, write_text_atomically
    from ..io.report import html_table, time_figure, write_report

    out = output_folder(out)
    first = next(iter(replays.values()))
    columns = {"t_s": first.t}
    sections, figures = [], {}
    for name, channel in first.channels.items():
        label, unit = CHANNELS[name]
        rows = []
        for k, axis in enumerate(channel.axes):
            columns[f"{name}_{axis + 1}_measured_{unit}"] = channel.measured[:, k]
            row = [axis + 1]
            for twin, r in replays.items():
                c = r.channels[name]
                columns[f"{name}_{axis + 1}_{twin}_{unit}"] = c.predicted[:, k]
                row += [_finite(c.errors[m][k]) for m in ("rmse", "nrmse", "r2")]
            rows.append(row)
        header = ["axis"] + [f"{twin} {m}" for twin in replays for m in (f"RMSE [{unit}]", "NRMSE", "R^2")]
        sections.append((f"{label} [{unit}]", html_table(header, rows)))
        for k, axis in enumerate(channel.axes):
            series = [("measured", channel.measured[:, k], "solid")]
            series += [(twin, r.channels[name].predicted[:, k], "dash") for twin, r in replays.items()]
            figures[f"{name}_{axis + 1}"] = time_figure(
                first.t, series, f"{label} [{unit}]", f"axis {axis + 1}: {label}"
            )
    notes = "".join(
        f"<li>{html_escape(twin)}: {html_escape(json_text(r.settings))}</li>" for twin, r in replays.items()
    )
    sections.append(
        (
            "Settings",
            f"<ul>{notes}</ul><p>NRMSE is the RMSE over the measured signal's range "
            "(max - min); the link - motor difference is compared without its mean (the "
            "encoders' zero offsets).</p>",
        )
    )
    write_table(columns, csv_path=out / "series.csv")
    write_report(out / "report.html", title, sections, figures)
    # last, so that a folder with a summary holds the whole replay
    write_text_atomically(out / "summary.json", json_text({twin: r.summary() for twin, r in replays.items()}))
    return ["summary.json", "series.csv", "report.html"]
