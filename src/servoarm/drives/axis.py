"""Single-axis analysis of the cascade on a rigid inertia: step and ramp responses (simulated
with the multirate C++ cascade) and frequency responses (the continuous loop model with its
dead times), with overshoot, rise and settling times and phase margins.

Units: s, rad, rad/s; J [kg m^2] is the total inertia at the motor shaft.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..model.dynamics import SampleTimes
from ..model.robot import Robot
from ..model.robotfile import RobotSpec
from .simulate import SimulationOptions, simulate
from .tuning import UNITS, AxisTuning

_H = np.pi / 2


def rigid_axes(J: float, times: SampleTimes) -> Robot:
    """Six independent rigid inertias J [kg m^2] (massless links, gear ratio 1, no gravity, no
    friction): the plant the tuning rules assume."""
    drive = {
        "gear_ratio": 1.0,
        "rotor_inertia": J,
        "torque_constant": 1.0,
        "max_current": 1e9,
        "max_torque": 1e9,
        "max_speed": 1e9,
    }
    body = {"mass": 0.0}
    spec = {
        "format": "servoarm-robot/1",
        "name": "rigid-axis",
        "description": f"rigid inertia {J:g} kg m^2",
        "kinematics": {
            "dh": [
                {"a": 0.4, "d": 0.5, "alpha": -_H},
                {"a": 0.8, "d": 0, "alpha": 0},
                {"a": 0.1, "d": 0, "alpha": -_H},
                {"a": 0, "d": 0.7, "alpha": _H},
                {"a": 0, "d": 0, "alpha": -_H},
                {"a": 0, "d": 0.2, "alpha": 0},
            ]
        },
        "joints": [
            {"name": f"J{i + 1}", "position_dh": [-1e3, 1e3], "velocity": 1e3, "acceleration": 1e3} for i in range(6)
        ],
        "dynamics": {
            "gravity": [0, 0, 0],
            "links": [body] * 6,
            "drives": [drive] * 6,
            "sample_times": {"current": times.current, "speed": times.speed, "position": times.position},
        },
    }
    return Robot(RobotSpec.model_validate(spec), "<rigid axis>")


@dataclass(frozen=True)
class StepMetrics:
    """overshoot [fraction of the step], rise time 10-90 % [s], settling time to 2 % [s]."""

    overshoot: float
    rise_time: float
    settling_time: float


def step_metrics(t: np.ndarray, y: np.ndarray, final: float, start_time: float = 0.0) -> StepMetrics:
    """Metrics of a response y(t) to a step to `final` at start_time; NaN where the response
    does not get there within the record (no rise to 90 %, or no settling to 2 %)."""
    y = np.asarray(y, float) / final
    after = t >= start_time
    t, y = t[after] - start_time, y[after]

    def reached(level):
        return t[np.argmax(y >= level)] if np.any(y >= level) else np.nan

    outside = np.flatnonzero(np.abs(y - 1.0) > 0.02)
    if not len(outside):
        settling = 0.0
    elif outside[-1] + 1 < len(t):
        settling = t[outside[-1] + 1]
    else:
        settling = np.nan
    return StepMetrics(float(max(y.max() - 1.0, 0.0)), float(reached(0.9) - reached(0.1)), float(settling))


@dataclass(frozen=True)
class Response:
    t: np.ndarray  # [s]
    y: np.ndarray  # the response (speed [rad/s] or angle [rad])
    reference: np.ndarray
    metrics: StepMetrics


def _run(tuning: AxisTuning, J: float, times: SampleTimes, q, v, options: SimulationOptions):
    robot = rigid_axes(J, times)
    return simulate(
        robot, [tuning] * 6, np.c_[q, np.zeros((len(q), 5))], options, v_targets=np.c_[v, np.zeros((len(v), 5))]
    )


def speed_step(
    tuning: AxisTuning,
    J: float,
    times: SampleTimes,
    with_filter: bool = True,
    duration: float = 0.03,
    step: float = 1.0,
) -> Response:
    """Speed step of `step` rad/s (from t = T_Ax) with the position loop open (K_v = 0, the
    target speed fed forward): the speed loop alone."""
    t_ = tuning if with_filter else replace(tuning, T_Gn=0.0)
    t_ = replace(t_, K_v=0.0)
    n = int(round(duration / times.position)) + 1
    v = np.where(np.arange(n) >= 1, step, 0.0)
    res = _run(t_, J, times, np.zeros(n), v, SimulationOptions(velocity_feedforward=1.0, speed_feedforward_lead=0.0))
    # The target's step takes effect one T_Ax later (the position controller's dead time).
    start = 2 * times.position
    return Response(
        res.t, res.v[:, 0], np.where(res.t >= start, step, 0.0), step_metrics(res.t, res.v[:, 0], step, start)
    )


def position_step(
    tuning: AxisTuning, J: float, times: SampleTimes, duration: float = 0.3, step: float = 1e-3
) -> Response:
    """Position step of `step` rad (from t = T_Ax): the whole cascade."""
    n = int(round(duration / times.position)) + 1
    q = np.where(np.arange(n) >= 1, step, 0.0)
    res = _run(tuning, J, times, q, np.zeros(n), SimulationOptions())
    start = times.position
    return Response(res.t, res.q[:, 0], res.q_ref[:, 0], step_metrics(res.t, res.q[:, 0], step, start))


def ramp_following_error(
    tuning: AxisTuning,
    J: float,
    times: SampleTimes,
    speed: float = 1.0,
    duration: float = 0.5,
    velocity_feedforward: float = 0.0,
) -> Response:
    """Position ramp of `speed` rad/s: the following error (target - actual) [rad] over time;
    without feedforward it tends to speed / K_v. metrics are of the error's approach to that."""
    n = int(round(duration / times.position)) + 1
    t = np.arange(n) * times.position
    res = _run(
        tuning, J, times, speed * t, np.full(n, speed), SimulationOptions(velocity_feedforward=velocity_feedforward)
    )
    e = res.following_error[:, 0]
    expected = (1 - velocity_feedforward) * speed / tuning.K_v
    metrics = step_metrics(res.t, e, expected) if expected else StepMetrics(np.nan, np.nan, np.nan)
    return Response(res.t, e, np.full_like(e, expected), metrics)


@dataclass(frozen=True)
class FrequencyResponse:
    """Open-loop responses on a frequency grid w [rad/s] of the speed loop (L_speed) and of
    the position loop (L_position), and their phase margins [deg] at the crossovers [rad/s]."""

    w: np.ndarray
    speed_open_loop: np.ndarray
    position_open_loop: np.ndarray
    speed_phase_margin: float
    speed_crossover: float
    position_phase_margin: float
    position_crossover: float


def _margin(w, L):
    mag = np.abs(L)
    i = np.flatnonzero((mag[:-1] >= 1) & (mag[1:] < 1))
    if not len(i):
        return np.nan, np.nan
    k = i[0]
    f = np.log(mag[k]) / (np.log(mag[k]) - np.log(mag[k + 1]))  # log-linear interpolation of |L| = 1
    wc = w[k] * (w[k + 1] / w[k]) ** f
    phase = np.unwrap(np.angle(L))
    pc = phase[k] + f * (phase[k + 1] - phase[k])
    return float(np.degrees(pc) + 180.0), float(wc)


def frequency_response(tuning: AxisTuning, J: float, times: SampleTimes, w=None) -> FrequencyResponse:
    """The loops as the tuning rules model them, with the dead times as exact delays: speed loop
    K_P (1 + 1/(s T_n)) / (1 + s T_Ei) e^(-2 s T_An) / (J s); position loop
    K_v F_w(s) e^(-1.5 s T_Ax) / s with F_w the closed speed loop behind its setpoint filter."""
    w = np.logspace(-1, 5, 4000) if w is None else np.asarray(w, float)
    s = 1j * w
    pi = tuning.K_P * (1 + (1 / (s * tuning.T_n) if tuning.T_n else 0))
    L_speed = pi / (1 + s * tuning.T_Ei) * np.exp(-2 * s * times.speed) / (J * s)
    F_w = L_speed / (1 + L_speed) / (1 + s * tuning.T_Gn)
    L_pos = tuning.K_v * F_w * np.exp(-1.5 * s * times.position) / s
    pm_n, wc_n = _margin(w, L_speed)
    pm_x, wc_x = _margin(w, L_pos)
    return FrequencyResponse(w, L_speed, L_pos, pm_n, wc_n, pm_x, wc_x)


def position_step_duration(tuning: AxisTuning) -> float:
    """A record long enough for the position step to settle [s]: about ten times 1/K_v."""
    return max(0.3, 10.0 / tuning.K_v)


def plot_axis_analysis(tuning: AxisTuning, J: float, times: SampleTimes, title: str = "", steps: dict | None = None):
    """A matplotlib Figure: speed steps with and without filter, position step, ramp following
    error, and the Bode plot of both open loops (labelled units). `steps` may hand in the
    responses already simulated ("speed_step_without_filter", "speed_step", "position_step")."""
    from ..io.figures import new_figure

    steps = steps or {}
    fig, ax = new_figure(2, 3, figsize=(15, 8), layout=None)
    for with_filter, style in ((False, "--"), (True, "-")):
        r = steps.get("speed_step" if with_filter else "speed_step_without_filter") or speed_step(
            tuning, J, times, with_filter
        )
        ax[0, 0].plot(
            r.t * 1e3,
            r.y,
            style,
            label=f"{'with' if with_filter else 'without'} T_Gn: overshoot {r.metrics.overshoot:.1%}",
        )
    ax[0, 0].set(title="speed step (speed loop)", xlabel="t [ms]", ylabel="motor speed [rad/s]")
    r = steps.get("position_step") or position_step(tuning, J, times, duration=position_step_duration(tuning))
    ax[0, 1].plot(
        r.t * 1e3,
        r.y * 1e3,
        label=f"overshoot {r.metrics.overshoot:.1%}, settling {r.metrics.settling_time * 1e3:.0f} ms",
    )
    ax[0, 1].plot(r.t * 1e3, r.reference * 1e3, ":", label="target")
    ax[0, 1].set(title="position step (cascade)", xlabel="t [ms]", ylabel="motor angle [mrad]")
    for vff in (0.0, 1.0):
        r = ramp_following_error(tuning, J, times, velocity_feedforward=vff)
        ax[0, 2].plot(r.t, r.y * 1e3, label=f"velocity feedforward {vff:g}")
    ax[0, 2].axhline(1e3 / tuning.K_v, ls=":", c="k", label="v / K_v")
    ax[0, 2].set(title="ramp 1 rad/s: following error", xlabel="t [s]", ylabel="error [mrad]")
    f = frequency_response(tuning, J, times)
    for L, name, pm in (
        (f.speed_open_loop, "speed loop", f.speed_phase_margin),
        (f.position_open_loop, "position loop", f.position_phase_margin),
    ):
        ax[1, 0].semilogx(f.w, 20 * np.log10(np.abs(L)), label=f"{name}")
        ax[1, 1].semilogx(f.w, np.degrees(np.unwrap(np.angle(L))), label=f"{name}: phase margin {pm:.1f} deg")
    ax[1, 0].axhline(0, c="k", lw=0.5)
    ax[1, 0].set(title="open loops: magnitude", xlabel="w [rad/s]", ylabel="|L| [dB]", ylim=(-60, 80))
    ax[1, 1].axhline(-180, c="k", lw=0.5)
    ax[1, 1].set(title="open loops: phase", xlabel="w [rad/s]", ylabel="phase [deg]", ylim=(-400, 0))
    ax[1, 2].axis("off")
    ax[1, 2].text(
        0,
        0.9,
        "\n".join(
            f"{k:5} = {getattr(tuning, k):.5g} {unit}" if getattr(tuning, k) is not None else f"{k:5} = none"
            for k, unit in UNITS.items()
        ),
        va="top",
        family="monospace",
    )
    for a in ax.flat[:5]:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
