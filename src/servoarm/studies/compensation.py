"""Compensation on the twin: joint targets that make the simulated robot follow the planned path.

    result = compensate(read_job("job.yaml"), method="both", iterations=10)
    write_compensation(result, "out/compensated")   # compensated-job.yaml, corrected-targets.csv, ...

Two methods, and both in turn (see docs/compensation.md):

- ``inverse``: feed forward what the model predicts: each elastic joint read by its motor
  encoder pre-deflected by ``K^-1 tau`` (the spring torque of the plan from the link side's
  inverse dynamics, less ``J^T w`` of a process wrench), and each joint target shifted ahead
  by the lag of its cascade (the low-frequency delay of the closed position loop, from the loop
  model of servoarm.drives.axis);
- ``learning``: iterative learning control on the twin: run, take the deviation of the actual
  from the planned joints on the T_Ax grid (the actual TCP is the forward kinematics of the
  actual joints, so this is the TCP deviation mapped to joint space exactly), and learn the
  correction ``c <- Q(c + gain * e(t + lead))`` with a zero-phase low-pass Q, ``q_cmd = q_ref + c``;
- ``both``: learning on top of the inverse, ``q_cmd = q_ref + c_inverse + c``.

The corrected trajectory runs on past the plan for the job's settle time (the targets held at
the end), so that the correction also covers the robot's settling; the compensated job then
needs no settle time of its own, and its run covers the same times as the original's.
Units: SI, radians (DH joints) inside; the CSV in the controller's joints, in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..drives.axis import frequency_response
from ..drives.simulate import feedforward_leads
from ..io.errors import ServoarmError
from ..model.robot import Robot
from ..motion.process import WRENCH_COLUMNS, process_wrench
from ..motion.moves import JointPath
from ..motion.plan import joint_derivatives
from ..motion.planner import Planner
from ..twin import analysis
from ..twin.job import Job, RunResult, run_plan
from ..twin.results import TcpDeviation

METHODS = ("learning", "inverse", "both")
CUTOFFS_HZ = (30.0, 20.0, 15.0, 10.0, 7.0, 5.0, 3.0, 2.0, 1.0)  # the learning filter's Q: the highest that converges
MODEL_ERRORS = (0.7, 1.0, 1.4)  # the inertia the loop model is checked at (the filter must converge for each)
MAX_BOUND = 0.95  # ... with this margin below 1
DIVERGENCE = 2.0  # learning stops when the deviation grows this many times over its best


class CompensationDiverged(ServoarmError):
    """Learning made the deviation grow; `iterations` holds what was run up to then."""

    def __init__(self, message: str, iterations: list[dict]):
        super().__init__(message)
        self.iterations = iterations


# -- the loop model -----------------------------------------------------------------------


def joint_springs(robot: Robot, q, w, inertia_scale: float = 1.0) -> np.ndarray:
    """Per axis, the link angle over the motor angle of its elastic joint, S(i w) = (c + d s) /
    (m s^2 + d s + c) (6, len(w)), with c, d the joint's stiffness and damping and m the link
    side inertia M(q)_jj [kg m^2] (times inertia_scale) at the DH joints q [rad]; 1 on rigid
    joints. w [rad/s]."""
    dyn = robot.require_dynamics()
    e = dyn.elasticity
    s = 1j * np.asarray(w, float)
    m = np.diag(dyn.mass_matrix(np.asarray(q, float))) * inertia_scale
    out = np.ones((6, len(s)), complex)
    for j in np.flatnonzero(e.elastic):
        out[j] = (e.stiffness[j] + e.damping[j] * s) / (m[j] * s**2 + e.damping[j] * s + e.stiffness[j])
    return out


def closed_loop_response(robot: Robot, controllers, options, w, q, inertia_scale: float = 1.0) -> np.ndarray:
    """Per axis, the closed position loop from joint target to link angle, P(i w) (6, len(w)),
    as the tuning rules model it (servoarm.drives.axis.frequency_response, a rigid inertia
    J * inertia_scale at the motor), with the speed feedforward fraction of `options` taking
    the targets its lead ahead, and behind it the joint's spring (joint_springs at the DH
    joints q [rad]) outside the loop (motor encoder) or inside it (link encoder). The torque
    feedforward is left out of the model (it only brings P nearer to 1). w [rad/s]."""
    dyn = robot.require_dynamics()
    times = dyn.sample_times
    s = 1j * np.asarray(w, float)
    lead = feedforward_leads(times, controllers, options.fine_interpolation)[0]
    lead = lead if options.speed_feedforward_lead is None else options.speed_feedforward_lead
    springs = joint_springs(robot, q, w, inertia_scale)
    out = []
    for t, spring, feedback in zip(controllers, springs, dyn.elasticity.feedback):
        L = frequency_response(t, t.J * inertia_scale, times, w).position_open_loop
        speed_loop = L * s * np.exp(1.5 * s * times.position) / t.K_v  # the closed speed loop behind its filter
        forward = L + options.velocity_feedforward * speed_loop * np.exp(s * (lead - 1.5 * times.position))
        out.append(spring * forward / (1 + (spring * L if feedback == "link" else L)))
    return np.array(out)


def cascade_lags(robot: Robot, controllers, options, q) -> np.ndarray:
    """Per axis, how far [s] the joint lags its target at low frequencies: the group delay of
    closed_loop_response at w -> 0 (about 1 / K_v plus the dead times without feedforward)."""
    w0 = 0.1
    return -np.angle(closed_loop_response(robot, controllers, options, [w0], q)[:, 0]) / w0


# -- the learning filter ------------------------------------------------------------------


@dataclass(frozen=True)
class LearningFilter:
    """The learning law ``c <- Q(c + gain * e(t + lead T))``, per axis.

    lead (6,) [samples of T]: the error this far ahead corrects a target (the cascade's lag);
    near the start the shift grows from 0 (the robot starts at rest at the first target, where
    the error answers the correction at once). cutoff (6,) [Hz]: Q is a Butterworth low-pass of
    `order`, run forwards and backwards (zero phase, ``|Q| = |H|^2``). T [s]: the sample time."""

    lead: tuple
    cutoff: tuple
    T: float
    gain: float = 1.0
    order: int = 2

    def _butter(self, j: int):
        from scipy.signal import butter

        return butter(self.order, self.cutoff[j] * 2 * self.T)

    def q_magnitude(self, w) -> np.ndarray:
        """Per axis, ``|Q(e^(i w T))|`` at w [rad/s] (6, len(w))."""
        from scipy.signal import freqz

        return np.array([np.abs(freqz(*self._butter(j), worN=np.asarray(w, float) * self.T)[1]) ** 2 for j in range(6)])

    def bound(self, P: np.ndarray, w) -> np.ndarray:
        """Per axis, ``sup_w |Q| |1 - gain e^(i w lead T) P(i w)|``: below 1, every frequency
        of the error shrinks from one iteration to the next (the condition for monotonic
        convergence of a long trial)."""
        shift = np.exp(1j * np.outer(np.asarray(self.lead, float), w) * self.T)
        return (self.q_magnitude(w) * np.abs(1 - self.gain * shift * P)).max(axis=1)

    def update(self, correction: np.ndarray, error: np.ndarray) -> np.ndarray:
        """The next correction (N, 6) [rad] from this one and its error (N, 6) [rad] on the grid."""
        from scipy.signal import filtfilt

        n = len(error)
        k = np.arange(n)
        out = np.empty_like(correction)
        for j in range(6):
            ahead = np.minimum(k + np.minimum(k, int(self.lead[j])), n - 1)
            # Odd padding keeps the values at both ends (the start and the held end).
            out[:, j] = filtfilt(
                *self._butter(j),
                correction[:, j] + self.gain * error[ahead, j],
                padtype="odd",
                padlen=min(3 * (self.order + 1), n - 1),
            )
        return out

    def to_dict(self) -> dict:
        return {
            "lead_samples": [int(m) for m in self.lead],
            "lead_s": [float(m * self.T) for m in self.lead],
            "cutoff_hz": [float(c) for c in self.cutoff],
            "order": self.order,
            "gain": self.gain,
            "sample_time_s": self.T,
        }


def design_learning_filter(robot: Robot, controllers, options, q) -> tuple[LearningFilter, dict]:
    """The learning filter for these controllers: per axis, lead = the cascade's lag
    (cascade_lags) in whole samples of T_Ax, and the highest cutoff of CUTOFFS_HZ for which the
    convergence bound stays below MAX_BOUND with the loop model's inertias off by each of
    MODEL_ERRORS (the link inertias at the DH joints q [rad]). Returns the filter and the
    bounds per inertia scale and axis."""
    T = robot.require_dynamics().sample_times.position
    lead = tuple(int(m) for m in np.maximum(np.round(cascade_lags(robot, controllers, options, q) / T), 0))
    w = np.linspace(0.5, np.pi / T, 2000)
    models = [closed_loop_response(robot, controllers, options, w, q, scale) for scale in MODEL_ERRORS]
    bounds = {
        cutoff: np.max([LearningFilter(lead, (cutoff,) * 6, T).bound(P, w) for P in models], axis=0)
        for cutoff in CUTOFFS_HZ
    }
    cutoff = []
    for j in range(6):
        fits = [c for c in CUTOFFS_HZ if bounds[c][j] < MAX_BOUND]
        if not fits:
            raise ServoarmError(
                f"no learning filter with a cutoff of {min(CUTOFFS_HZ):g} Hz or more converges on "
                f"axis {j + 1} of {robot.name} with these controllers (its loop model is too far "
                "from 1)"
            )
        cutoff.append(max(fits))
    f = LearningFilter(lead, tuple(cutoff), T)
    return f, {f"inertia x{scale:g}": f.bound(P, w).tolist() for scale, P in zip(MODEL_ERRORS, models)}


# -- the limits ---------------------------------------------------------------------------


def _largest_fraction(base: np.ndarray, step: np.ndarray, low, high) -> np.ndarray:
    """Per element, the largest a in [0, 1] with low <= base + a step <= high (base inside)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(step > 0, (high - base) / step, np.inf)
        down = np.where(step < 0, (low - base) / step, np.inf)
    return np.clip(np.minimum(up, down), 0.0, 1.0)


LIMIT_NAMES = ("joint range", "joint speed", "joint acceleration")


def cap_to_limits(robot: Robot, reference: np.ndarray, correction: np.ndarray, T: float):
    """The corrected targets reference + a * correction (N, 6) [rad] inside the joint range and
    the speed and acceleration limits (as the planner checks them: central differences at
    T [s]), with a (N, 6) in [0, 1]: per axis, 1 where no limit binds; where one does, the
    fraction that sample allows, smoothed over the shortest window (from 5 ms) whose own change
    breaks no limit. The reference must keep the limits. Returns the targets and where each
    limit capped the correction (axis, limit, first and last time [s], samples, smallest
    fraction kept)."""
    from scipy.ndimage import minimum_filter1d, uniform_filter1d

    bounds = [(robot.lower, robot.upper), (-robot.velocity, robot.velocity), (-robot.acceleration, robot.acceleration)]
    tolerance = 1 + 1e-7  # below the planner's 1e-6
    base = (reference, *joint_derivatives(reference, T)[:2])
    caps = np.zeros((len(bounds), *correction.shape), bool)
    fraction = np.ones_like(correction)
    widths = [w for w in (2 * int(round(0.005 * 1.5**i / T)) + 1 for i in range(30)) if w < 2 * len(reference)]
    for j in range(6):  # the limits of one axis do not depend on the others

        def broken_by(a):
            target = reference[:, j] + a * correction[:, j]
            broken, fits = np.zeros(len(a), bool), np.ones(len(a))
            derived = (target, *joint_derivatives(target[:, None], T)[:2])
            for kind, ((low, high), b, d) in enumerate(zip(bounds, base, derived)):
                b, d, low, high = b[:, j], np.ravel(d), low[j], high[j]
                margin = 0.0 if kind == 0 else (tolerance - 1) * high
                low, high = np.minimum(low - margin, b), np.maximum(high + margin, b)  # where the reference is at it
                over = (d < low) | (d > high)
                caps[kind][:, j] |= over
                broken |= over
                fits = np.where(over, np.minimum(fits, _largest_fraction(b, d - b, low, high)), fits)
            return broken, fits

        # The fraction each sample allows (the limits are linear in it while it changes slowly) ...
        broken, fits = broken_by(fraction[:, j])
        need = np.where(broken, fits * 0.98, 1.0)
        for _ in range(20):
            if not broken.any():
                break
            # ... smoothed (a moving minimum, then a moving mean of it: never above `need`), the
            # wider the fewer limits its own change breaks; where even the widest does, less.
            for width in widths or [1]:
                fraction[:, j] = uniform_filter1d(minimum_filter1d(need, width, mode="nearest"), width, mode="nearest")
                broken, fits = broken_by(fraction[:, j])
                if not broken.any():
                    break
            need = np.where(broken, np.minimum(need, fraction[:, j] * fits * 0.9), need)
        else:
            raise ServoarmError(f"the corrected targets of axis {j + 1} could not be brought inside its joint limits")
    t = np.arange(len(reference)) * T
    where = []
    for kind, name in enumerate(LIMIT_NAMES):
        for j in range(6):
            hit = np.flatnonzero(caps[kind][:, j])
            if len(hit):
                where.append(
                    {
                        "axis": j + 1,
                        "limit": name,
                        "first_time_s": float(t[hit[0]]),
                        "last_time_s": float(t[hit[-1]]),
                        "samples": int(len(hit)),
                        "smallest_fraction_kept": float(fraction[:, j].min()),
                    }
                )
    return reference + fraction * correction, where


# -- runs ---------------------------------------------------------------------------------


def _stiffer(robot: Robot, scale: float) -> Robot:
    """A copy of the robot with every joint stiffness times scale (damping and play kept)."""
    spec = robot.spec
    drives = [
        d
        if d.elasticity is None
        else d.model_copy(
            update={"elasticity": d.elasticity.model_copy(update={"stiffness": d.elasticity.stiffness * scale})}
        )
        for d in spec.dynamics.drives
    ]
    return Robot(
        spec.model_copy(update={"dynamics": spec.dynamics.model_copy(update={"drives": drives})}), robot.source
    )


def variant(
    job: Job, settle_time: Optional[float] = None, payload_scale: float = 1.0, stiffness_scale: float = 1.0
) -> Job:
    """The job on a fresh copy of its robot, with the same controllers (tuned for the nominal
    robot), optionally another settle time [s], the payload's mass and inertia scaled and the
    joint stiffnesses scaled."""
    spec = job.spec
    if settle_time is not None:
        spec = spec.model_copy(update={"simulation": spec.simulation.model_copy(update={"settle_time": settle_time})})
    if payload_scale != 1.0:
        payload = spec.payload if spec.payload is not None else job.robot.require_dynamics().spec.payload
        if payload is None:
            raise ServoarmError(f"job {job.name}: it carries no payload to scale")
        i = payload.inertia
        scaled = payload.model_copy(
            update={
                "mass": payload.mass * payload_scale,
                "inertia": i.model_copy(update={k: v * payload_scale for k, v in i.model_dump().items()}),
            }
        )
        spec = spec.model_copy(update={"payload": scaled})
    out = Job(spec, job.source, job.folder, robot=_stiffer(job.robot, stiffness_scale))
    out.controllers = job.controllers
    return out


def held(rows: np.ndarray, n: int) -> np.ndarray:
    """The rows (M, 6) with the last held to n >= M rows."""
    return np.concatenate([rows, np.repeat(rows[-1:], n - len(rows), axis=0)])


def reference_joints(job: Job, plan) -> np.ndarray:
    """The plan's joints (N, 6) [rad] held at the end for the job's settle time."""
    T = job.robot.require_dynamics().sample_times.position
    return held(plan.q, len(plan.q) + int(round(job.options.settle_time / T)))


def plan_targets(robot: Robot, targets: np.ndarray, reference: np.ndarray):
    """The plan of joint targets (N, 6) [rad] measured against `reference`, as the compensated
    job's task plans it (refusing, not slowing, a target beyond a joint limit)."""
    return Planner(robot, on_joint_limit="refuse").plan([JointPath(targets, reference)], targets[0])


def grid_error(run: RunResult, reference: np.ndarray) -> np.ndarray:
    """Reference minus actual joints (N, 6) [rad] at the reference's T_Ax grid."""
    from scipy.interpolate import interp1d

    T = run.job.robot.require_dynamics().sample_times.position
    t = np.minimum(np.arange(len(reference)) * T, run.sim.t[-1])
    return reference - interp1d(run.sim.t, run.sim.q, axis=0, assume_sorted=True)(t)


def run_targets(job: Job, targets: np.ndarray, reference: np.ndarray, wrench: Optional[np.ndarray] = None) -> RunResult:
    """Run joint targets (N, 6) [rad] on `job` (whose settle time should be 0), measured against
    the reference, under the process wrench (N, 6) if given; a diverged simulation is a
    ServoarmError."""
    run = run_plan(job, plan_targets(job.robot, targets, reference), wrench=wrench)
    if run.error:
        raise ServoarmError(f"the twin diverged on corrected targets: {run.error}")
    return run


def deviation(run: RunResult) -> TcpDeviation:
    """The TCP deviation at equal times (servoarm.twin.analysis.deviation_summary)."""
    return analysis.deviation_summary(run.tracks)


# -- the inverse --------------------------------------------------------------------------


def spring_torques(robot: Robot, reference: np.ndarray, T: float, wrench: Optional[np.ndarray] = None) -> np.ndarray:
    """The joint torques (N, 6) [Nm] that the gears carry if the links follow `reference` (N, 6)
    [rad, every T s] exactly: the link side's inverse dynamics (gravity, balancer, payload and
    inertia; the rotors sit on the motor side of the springs) less ``J(q)^T w`` of the process
    wrench (N, 6) [N, Nm; world frame, moment about the TCP]."""
    dyn = robot.require_dynamics()
    qd, qdd, _ = joint_derivatives(reference, T)
    tau = np.array([dyn.inverse_dynamics(q, v, a) for q, v, a in zip(reference, qd, qdd)])
    if wrench is not None:
        tau -= np.array([robot.jacobian(q).T @ w for q, w in zip(reference, wrench)])
    return tau


def joint_mode_frequencies(robot: Robot, q) -> np.ndarray:
    """Per axis, the natural frequency [Hz] of its link's inertia M(q)_jj on its joint spring
    at the DH joints q [rad], ``sqrt(c / M_jj) / 2 pi``; inf on rigid joints."""
    dyn = robot.require_dynamics()
    return np.sqrt(dyn.elasticity.stiffness / np.diag(dyn.mass_matrix(np.asarray(q, float)))) / (2 * np.pi)


def pre_deflection(robot: Robot, reference: np.ndarray, T: float, wrench: Optional[np.ndarray] = None) -> np.ndarray:
    """How far (N, 6) [rad] each joint's motor must stand ahead of its link so that the link is
    at `reference` (every T [s]): ``K^-1 tau`` (through the backlash) of spring_torques on
    elastic joints whose position loop reads the motor encoder; 0 on rigid joints and on link
    encoders (that loop brings the link to its target by itself). The torques are low-passed
    (zero phase, second order) at each joint's mode (joint_mode_frequencies at the start):
    above it the link does not follow the spring's static law, and the plan's jerk steps would
    otherwise put impulses into the motor's targets that the acceleration limits cut."""
    from scipy.signal import butter, filtfilt

    e = robot.require_dynamics().elasticity
    motor = e.elastic & (np.array(e.feedback) == "motor")
    out = np.zeros_like(reference)
    if not motor.any():
        return out
    tau = spring_torques(robot, reference, T, wrench)
    modes = joint_mode_frequencies(robot, reference[0])
    for j in np.flatnonzero(motor):
        tau[:, j] = filtfilt(
            *butter(2, min(modes[j] * 2 * T, 0.9)), tau[:, j], padtype="odd", padlen=min(9, len(tau) - 1)
        )
    return np.where(motor, e.deflection(tau), 0.0)


def inverse_correction(job: Job, reference: np.ndarray, wrench: Optional[np.ndarray] = None) -> np.ndarray:
    """What the model predicts (N, 6) [rad]: each joint's target pre-deflected (pre_deflection,
    under the process wrench (N, 6) on the reference's grid) and shifted ahead by its cascade's
    lag (cascade_lags), less the reference."""
    T = job.robot.require_dynamics().sample_times.position
    t = np.arange(len(reference)) * T
    lag = cascade_lags(job.robot, job.controllers, job.options, reference[0])
    wanted = reference + pre_deflection(job.robot, reference, T, wrench)
    shifted = np.stack([np.interp(t + lag[j], t, wanted[:, j]) for j in range(6)], axis=1)
    return shifted - reference


# -- compensation -------------------------------------------------------------------------


@dataclass
class Compensation:
    """What compensate() found: the job, the method, the reference (N, 6) and the corrected
    targets (N, 6) [rad, DH] every T [s]; the runs before and after; one entry per iteration;
    the learning filter and its bounds; where the limits capped the correction; the process
    wrench (N, 6) [N, Nm] it was computed under, if any."""

    job: Job
    method: str
    T: float
    reference: np.ndarray
    targets: np.ndarray
    before: RunResult
    after: RunResult
    iterations: list[dict]
    best_iteration: int
    learning_filter: Optional[LearningFilter] = None
    filter_bounds: dict = field(default_factory=dict)
    limits_capped: list[dict] = field(default_factory=list)
    robustness: list[dict] = field(default_factory=list)
    wrench: Optional[np.ndarray] = None

    def summary(self) -> dict:
        before, after = deviation(self.before), deviation(self.after)
        return {
            "job": self.job.name,
            "robot": self.job.robot.name,
            "method": self.method,
            "sample_time_s": self.T,
            "samples": int(len(self.targets)),
            "before": before.to_dict(),
            "after": after.to_dict(),
            "reduction": {
                "max_distance": _ratio(before.max_distance_mm, after.max_distance_mm),
                "rms": {a: _ratio(b, c) for a, b, c in zip("xyz", before.rms_deviation_mm, after.rms_deviation_mm)},
            },
            "iterations": self.iterations,
            "best_iteration": self.best_iteration,
            "learning_filter": self.learning_filter.to_dict() if self.learning_filter else None,
            "learning_filter_bounds": self.filter_bounds,
            "limits_capped": self.limits_capped,
            "largest_correction_rad": np.abs(self.targets - self.reference).max(axis=0).tolist(),
            "robustness": self.robustness,
            "process_wrench": self._wrench_summary(),
        }

    def _wrench_summary(self) -> Optional[dict]:
        if self.wrench is None:
            return None
        return {
            "peak_force_N": float(np.linalg.norm(self.wrench[:, :3], axis=1).max()),
            "peak_moment_Nm": float(np.linalg.norm(self.wrench[:, 3:], axis=1).max()),
            "file": WRENCH_FILE,
        }


def _ratio(before: float, after: float):
    return float(before / after) if after > 0 else None


def _entry(number: int, run: RunResult, error: np.ndarray, capped: list) -> dict:
    d = deviation(run)
    return {
        "iteration": number,
        "max_deviation_mm": d.max_deviation_mm.to_dict(),
        "rms_deviation_mm": d.rms_deviation_mm.to_dict(),
        "max_distance_mm": d.max_distance_mm,
        "max_orientation_deviation_deg": d.max_orientation_deviation_deg,
        "max_joint_error_rad": np.abs(error).max(axis=0).tolist(),
        "capped_samples": sum(c["samples"] for c in capped),
    }


def compensate(
    job: Job,
    method: str = "both",
    iterations: int = 10,
    learning_filter: Optional[LearningFilter] = None,
    progress=None,
    wrench=None,
) -> Compensation:
    """Corrected joint targets for `job` by `method` (METHODS).

    Parameters
    ----------
    job : servoarm.twin.job.Job
        The job as planned.
    method : str
        One of METHODS.
    iterations : int
        Learning updates (ignored by ``inverse``).
    learning_filter : LearningFilter, optional
        None designs one (design_learning_filter).
    progress : callable, optional
        ``progress(iteration, entry)`` is called after each run.
    wrench : (N, 6) array, optional
        A process wrench [N, N, N, Nm, Nm, Nm] on the TCP, one row per target of the job's plan
        (world frame, moment about the TCP, as servoarm.drives.simulate.simulate takes it; held
        after the plan), instead of the task's own ``wrench`` (servoarm.motion.process) taken
        along the job's plan. Every run is made under it, and the inverse pre-deflects for it.

    Returns
    -------
    Compensation
        A learning run whose largest TCP deviation grows DIVERGENCE times over the best so far
        raises CompensationDiverged instead.
    """
    if method not in METHODS:
        raise ServoarmError(f"--method {method!r} is unknown; allowed: {', '.join(METHODS)}")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or not 0 <= iterations <= 1000:
        raise ServoarmError(f"--iterations {iterations!r}: must be a whole number from 0 to 1000")
    robot = job.robot
    T = robot.require_dynamics().sample_times.position
    plan = job.plan()
    if wrench is None and job.task.spec.wrench is not None:
        wrench = process_wrench(job.task.spec.wrench, plan, job.task.folder, f"{job.task.source}: wrench")
    before = run_plan(job, plan, wrench=wrench)
    if before.error:
        raise ServoarmError(f"job {job.name}: the twin diverges already without compensation: {before.error}")
    reference = reference_joints(job, before.plan)
    if wrench is not None:
        wrench = held(np.asarray(wrench, float), len(reference))
    runner = variant(job, settle_time=0.0)
    # The model's correction (the inverse), and what learning adds to it: Q filters only the
    # learned part, so that the inverse's content above the filter's cutoff is kept.
    model = np.zeros_like(reference)
    if method in ("inverse", "both"):
        model = inverse_correction(job, reference, wrench)
    learned = np.zeros_like(reference)
    f, bounds = (None, {})
    if method != "inverse":
        f, bounds = (
            (learning_filter, {})
            if learning_filter is not None
            else design_learning_filter(robot, job.controllers, job.options, reference[0])
        )
    entries, best = [], None
    capped: list = []
    for number in range(iterations + 1 if method != "inverse" else 1):
        targets, capped_now = cap_to_limits(robot, reference, model + learned, T)
        try:
            run = run_targets(runner, targets, reference, wrench)
        except ServoarmError as exc:
            raise CompensationDiverged(f"iteration {number}: {exc}", entries) from None
        error = grid_error(run, reference)
        entries.append(_entry(number, run, error, capped_now))
        if progress:
            progress(number, entries[-1])
        if best is None or entries[-1]["max_distance_mm"] < entries[best[0]]["max_distance_mm"]:
            best, capped = (number, targets, run), capped_now
        elif entries[-1]["max_distance_mm"] > DIVERGENCE * entries[best[0]]["max_distance_mm"]:
            raise CompensationDiverged(
                f"learning diverges: iteration {number} deviates {entries[-1]['max_distance_mm']:.4g} mm at most, "
                f"more than {DIVERGENCE:g} times the {entries[best[0]]['max_distance_mm']:.4g} mm of iteration "
                f"{best[0]}; the learning filter does not suit this robot and its controllers",
                entries,
            )
        if f is not None:
            learned = f.update(targets - reference - model, error)
    number, targets, after = best
    return Compensation(
        job, method, T, reference, targets, before, after, entries, number, f, bounds, capped, wrench=wrench
    )


def robustness(result: Compensation, payload_scales=(0.9, 1.1), stiffness_scales=(0.8, 1.2)) -> list[dict]:
    """The corrected targets, computed on the nominal model, run on perturbed ones: the
    payload's mass and inertia scaled (if the job carries a payload), and the joint stiffnesses
    scaled (if the robot has elastic joints); the deviation without and with compensation there."""
    payload = result.job.spec.payload or result.job.robot.require_dynamics().spec.payload
    cases = []
    if payload is not None and payload.mass > 0:
        cases += [
            (f"payload x{k:g}", {"payload_scale": k}, {"payload_mass_kg": payload.mass * k}) for k in payload_scales
        ]
    if result.job.robot.require_dynamics().elasticity.any_elastic:
        cases += [(f"stiffness x{k:g}", {"stiffness_scale": k}, {}) for k in stiffness_scales]
    out = []
    for name, change, extra in cases:
        job = variant(result.job, settle_time=0.0, **change)
        rows = {}
        for case, targets in (("without", result.reference), ("with", result.targets)):
            rows[case] = deviation(run_targets(job, targets, result.reference, result.wrench))
        out.append(
            {
                "perturbation": name,
                **extra,
                "without_compensation": rows["without"].to_dict(),
                "with_compensation": rows["with"].to_dict(),
                "reduction": _ratio(rows["without"].max_distance_mm, rows["with"].max_distance_mm),
            }
        )
    return out


# -- output -------------------------------------------------------------------------------

OUTPUT_FILES = ("compensated-job.yaml", "corrected-targets.csv", "convergence.png", "report.html", "summary.json")
WRENCH_FILE = "process-wrench.csv"  # written beside them when the compensation ran under a process wrench


def target_columns(result: Compensation) -> dict[str, np.ndarray]:
    """The corrected targets and their reference in the robot controller's joints [deg], every T [s]."""
    robot = result.job.robot
    cols = {"t_s": np.arange(len(result.targets)) * result.T}
    for prefix, q in (("", result.targets), ("reference_", result.reference)):
        controller = np.degrees(robot.controller_from_dh(q))
        for j in range(6):
            cols[f"{prefix}q{j + 1}_deg"] = controller[:, j]
    return cols


def wrench_columns(result: Compensation) -> dict[str, np.ndarray]:
    """The process wrench the compensation ran under, every T [s] in the world frame [N, Nm]."""
    return {
        "t_s": np.arange(len(result.wrench)) * result.T,
        **{f"{n}_{'N' if n.startswith('f') else 'Nm'}": result.wrench[:, i] for i, n in enumerate(WRENCH_COLUMNS)},
    }


def compensated_job(result: Compensation, csv_name: str = "corrected-targets.csv") -> dict:
    """The job with the corrected targets as its task (a 'joints' move of `csv_name`, and the
    process wrench as WRENCH_FILE in the world frame if there is one), as the fields of a job
    file; no settle time (the targets cover the original's)."""
    from ..model.robot import bundled_robot_files
    from ..twin.job import FORMAT

    job, spec = result.job, result.job.spec
    robot = spec.robot if spec.robot in bundled_robot_files() else str((job.folder / spec.robot).resolve())
    start = np.degrees(job.robot.controller_from_dh(result.targets[0]))
    data = {"format": FORMAT, "name": f"{job.name} (compensated: {result.method})", "robot": robot}
    if spec.payload is not None:
        data["payload"] = spec.payload.model_dump()
    data["task"] = {
        "units": {"length": "m", "angle": "deg"},
        "angle_set": job.angle_set,
        "start": {"joints": start.tolist(), "joints_are": "controller"},
        "on_joint_limit": "refuse",
        "moves": [{"type": "joints", "csv": csv_name, "joints_are": "controller"}],
    }
    if result.wrench is not None:
        data["task"]["wrench"] = {"frame": "world", "csv": WRENCH_FILE}
    data["controller"] = spec.controller.model_dump(exclude_none=True)
    data["simulation"] = {**spec.simulation.model_dump(exclude_none=True), "settle_time": 0.0}
    data["analysis"] = spec.analysis.model_dump()
    data["output"] = spec.output.model_dump()
    return data


def convergence_figure(summary: dict):
    """The largest TCP distance and the RMS deviation [mm] per iteration (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    n = [e["iteration"] for e in summary["iterations"]]
    ax.semilogy(n, [e["max_distance_mm"] for e in summary["iterations"]], "o-", label="largest distance")
    for a in "xyz":
        ax.semilogy(
            n, [max(e["rms_deviation_mm"][a], 1e-9) for e in summary["iterations"]], ".--", lw=1, label=f"RMS {a}"
        )
    ax.axhline(summary["before"]["max_distance_mm"], color="k", lw=0.8, ls=":", label="before: largest distance")
    ax.set(
        xlabel="iteration",
        ylabel="TCP deviation at equal times [mm]",
        title=f"{summary['job']}: compensation ({summary['method']})",
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig


def report_sections(summary: dict) -> list[tuple[str, str]]:
    """The compensation's results as report sections (heading, escaped HTML)."""
    from ..io.report import html_table

    b, a = summary["before"], summary["after"]
    rows = [
        [name, *d["max_deviation_mm"].values(), *d["rms_deviation_mm"].values(), d["max_distance_mm"]]
        for name, d in (("before (the job as planned)", b), (f"after (iteration {summary['best_iteration']})", a))
    ]
    head = ["TCP at equal times [mm]", "max x", "max y", "max z", "RMS x", "RMS y", "RMS z", "largest distance"]
    reduction = summary["reduction"]["max_distance"]
    sections = [
        (
            "Deviation from the planned TCP, before and after",
            html_table(head, rows) + (f"<p>The largest distance falls {reduction:.4g} times.</p>" if reduction else ""),
        )
    ]
    sections.append(
        (
            "Iterations",
            html_table(
                [
                    "iteration",
                    "max x [mm]",
                    "max y [mm]",
                    "max z [mm]",
                    "largest distance [mm]",
                    "samples capped by limits",
                ],
                [
                    [e["iteration"], *e["max_deviation_mm"].values(), e["max_distance_mm"], e["capped_samples"]]
                    for e in summary["iterations"]
                ],
            ),
        )
    )
    f = summary["learning_filter"]
    if f is not None:
        bounds = summary["learning_filter_bounds"]
        text = (
            f"<p>lead {f['lead_samples']} samples of {f['sample_time_s']:g} s, zero-phase Butterworth Q of order "
            f"{f['order']} at {f['cutoff_hz']} Hz, gain {f['gain']:g} (per axis).</p>"
        )
        if bounds:
            text += html_table(
                ["loop model", *(f"axis {j + 1}" for j in range(6))],
                [[name, *values] for name, values in bounds.items()],
            )
            text += (
                "<p>Convergence bound sup |Q| |1 - gain e^(i w lead) P(i w)| per axis: below 1, learning converges.</p>"
            )
        sections.append(("Learning filter", text))
    capped = summary["limits_capped"]
    sections.append(
        (
            "Joint limits",
            html_table(
                ["axis", "limit", "first [s]", "last [s]", "samples", "smallest fraction kept"],
                [
                    [
                        c["axis"],
                        c["limit"],
                        c["first_time_s"],
                        c["last_time_s"],
                        c["samples"],
                        c["smallest_fraction_kept"],
                    ]
                    for c in capped
                ],
            )
            if capped
            else "<p>No joint limit capped the correction.</p>",
        )
    )
    rob = summary["robustness"]
    sections.append(
        (
            "Robustness: the targets on a perturbed twin",
            html_table(
                ["twin", "without: largest distance [mm]", "with: largest distance [mm]", "reduction"],
                [
                    [
                        r["perturbation"],
                        r["without_compensation"]["max_distance_mm"],
                        r["with_compensation"]["max_distance_mm"],
                        r["reduction"],
                    ]
                    for r in rob
                ],
            )
            if rob
            else "<p>No perturbation applies (the job carries no payload, and its robot has no elastic joint).</p>",
        )
    )
    return sections


def report_figures(result: Compensation, summary: dict) -> dict[str, dict]:
    """Plotly figures: convergence, TCP deviation before and after, the correction per axis,
    and the robot along the compensated run."""
    from ..io.report import robot_animation, time_figure

    n = [e["iteration"] for e in summary["iterations"]]
    figs = {
        "convergence": {
            "data": [
                {
                    "type": "scatter",
                    "mode": "lines+markers",
                    "name": "largest distance",
                    "x": n,
                    "y": [e["max_distance_mm"] for e in summary["iterations"]],
                }
            ],
            "layout": {
                "title": {"text": "convergence"},
                "xaxis": {"title": {"text": "iteration"}},
                "yaxis": {"title": {"text": "largest TCP distance [mm]"}, "type": "log"},
                "height": 380,
            },
        }
    }
    for name, run in (("before", result.before), ("after", result.after)):
        tr = run.tracks
        figs[f"deviation-{name}"] = time_figure(
            tr.t,
            [(f"{a} actual - planned", tr.deviation[:, i] * 1e3, "solid") for i, a in enumerate("xyz")],
            "deviation [mm]",
            f"TCP deviation at equal times, {name}",
        )
    t = np.arange(len(result.targets)) * result.T
    correction = np.degrees(result.targets - result.reference)
    figs["correction"] = time_figure(
        t,
        [(f"axis {j + 1}", correction[:, j], "solid") for j in range(6)],
        "correction [deg]",
        "corrected minus planned joint targets (DH)",
    )
    figs["robot3d"] = robot_animation(result.after, result.job.spec.output.animation_frames)
    return figs


def write_compensation(result: Compensation, out, with_robustness: bool = True) -> list[str]:
    """Write the compensation's files into `out` (each atomically; the summary last); returns their names."""
    import yaml
    import matplotlib.pyplot as plt
    from ..io.files import (
        json_text,
        output_folder,
        remove_files,
        save_figure,
        spare_inputs,
        write_table,
        write_text_atomically,
    )
    from ..io.report import write_report

    out = output_folder(out)
    names = [*OUTPUT_FILES, WRENCH_FILE]
    spare_inputs(out, names, result.job.input_files())
    remove_files(out, names)
    if with_robustness and not result.robustness:
        result.robustness = robustness(result)
    summary = result.summary()
    write_table(target_columns(result), out / "corrected-targets.csv")
    if result.wrench is not None:
        write_table(wrench_columns(result), out / WRENCH_FILE)
    text = yaml.safe_dump(compensated_job(result), sort_keys=False, width=120, default_flow_style=None)
    write_text_atomically(
        out / "compensated-job.yaml",
        f"# servoarm compensate ({result.method}) of {result.job.source}: run it with\n"
        f"#   servoarm run {out / 'compensated-job.yaml'} --out DIR\n" + text,
    )
    fig = convergence_figure(summary)
    save_figure(fig, out / "convergence.png")
    plt.close(fig)
    write_report(
        out / "report.html",
        f"{result.job.name}: compensation",
        report_sections(summary),
        report_figures(result, summary),
    )
    write_text_atomically(out / "summary.json", json_text(summary))
    return list(OUTPUT_FILES) + ([WRENCH_FILE] if result.wrench is not None else [])
