"""The closed loop as a user would build it with another tool: the same robot and the same six
drive cascades, run in a Python loop at the same rates against the multi-body model of
Pinocchio's Python bindings, MuJoCo or Robotics Toolbox for Python.

Everything servoarm already states is taken from servoarm: the model (the URDF that
servoarm.model.urdf writes, or the DH table and link inertias of the robot), the controller
parameters (servoarm.drives.simulate.axis_cascades of servoarm.drives.tuning's values), the feedforward leads
(servoarm.drives.simulate.feedforward_leads). What a user writes himself is here: the cascade of
drive.hpp in numpy (six axes at once), the gear (rotor inertia as armature, gear friction as a
torque) and the integration step of each tool.

Units: s, rad, rad/s, Nm. Joint quantities are DH joint angles (the URDF's); the cascades run
on the motor side, q_motor = gear_ratio * q_joint.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


def per_axis(axes, part: str, name: str) -> np.ndarray:
    """One parameter of six servoarm AxisCascade (the C++ structs), e.g. ("speed", "K_P"), as (6,)."""
    return np.array([getattr(getattr(axis, part), name) for axis in axes], float)


def build_peer(peer_class, robot):
    """peer_class(robot), or {name, missing} if the peer's package is not installed."""
    try:
        return peer_class(robot)
    except ImportError as exc:
        return {"name": peer_class.name, "missing": f"not installed ({exc.name})"}


@dataclass(frozen=True)
class CascadeJob:
    """A closed-loop job in plain arrays. q, v, a (N, 6): joint targets at T_Ax [rad, rad/s,
    rad/s^2]; T_Ai, T_An, T_Ax [s]; axes: the six servoarm.drives.simulate.axis_cascades; speed_lead,
    torque_lead [s]: how far ahead the feedforwards read the targets; velocity_feedforward and
    torque_feedforward 0..1;
    fine_interpolation: speed setpoint linear over each T_Ax; settle_time [s] after the last
    target."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    T_Ai: float
    T_An: float
    T_Ax: float
    axes: list
    speed_lead: float
    torque_lead: float
    velocity_feedforward: float
    torque_feedforward: float
    fine_interpolation: bool
    settle_time: float

    @classmethod
    def from_servoarm(cls, robot, tuning, options, q, v, a) -> CascadeJob:
        """The job that servoarm.drives.simulate.simulate(robot, tuning, q, options, v, a) runs
        (equivalent current loop, Euler; the options' substeps and log_every are the loop's
        arguments here)."""
        from servoarm.drives.simulate import axis_cascades, feedforward_leads

        assert options.current_model == "equivalent" and options.integrator == "euler"
        times = robot.dynamics.sample_times
        speed_lead, torque_lead = feedforward_leads(times, tuning, options.fine_interpolation)
        return cls(
            np.asarray(q, float),
            np.asarray(v, float),
            np.asarray(a, float),
            times.current,
            times.speed,
            times.position,
            axis_cascades(robot, tuning, options.current_model),
            speed_lead if options.speed_feedforward_lead is None else options.speed_feedforward_lead,
            torque_lead if options.torque_feedforward_lead is None else options.torque_feedforward_lead,
            options.velocity_feedforward,
            options.torque_feedforward,
            options.fine_interpolation,
            options.settle_time,
        )

    def ticks(self) -> int:
        """Control steps (T_Ai) of the whole job."""
        per_position = round(self.T_Ax / self.T_Ai)
        return (len(self.q) - 1) * per_position + math.ceil(self.settle_time / self.T_Ai - 1e-9)


class GearedPlant(ABC):
    """The gears of a robot between motor torques and a joint-side multi-body model: the rotor
    inertias go into the model as armature (gear_ratio^2 rotor_inertia), the gear friction of
    servoarm's law (viscous, Coulomb with a tanh zero crossing, Stribeck) is applied as a joint
    torque. Subclasses hold the state q, v (6,) [rad, rad/s] and give joint_torque_inverse
    (inverse dynamics with armature [Nm]) and step (one semi-implicit Euler step)."""

    def __init__(self, robot):
        drives = robot.dynamics.spec.drives
        self.gear = np.array([d.gear_ratio for d in drives], float)
        self.armature = self.gear**2 * np.array([d.rotor_inertia for d in drives], float)
        f = [d.friction for d in drives]
        self.viscous, self.coulomb, self.stribeck = (
            np.array([getattr(x, n) for x in f], float) for n in ("viscous", "coulomb", "stribeck")
        )
        self.stribeck_speed = np.array([x.stribeck_speed for x in f], float)
        self.smoothing_speed = np.array([x.smoothing_speed for x in f], float)

    def friction(self, w: np.ndarray) -> np.ndarray:
        """Gear friction [Nm, motor side] at motor speeds w [rad/s]."""
        breakaway = self.coulomb + self.stribeck * np.exp(-((w / self.stribeck_speed) ** 2))
        return self.viscous * w + breakaway * np.tanh(w / self.smoothing_speed)

    def joint_torque(self, tau_motor: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Joint torques [Nm] from motor torques [Nm] at joint speeds v, less the gear friction."""
        return self.gear * (tau_motor - self.friction(self.gear * v))

    def motor_torque(self, q, v, a) -> np.ndarray:
        """Motor torques [Nm] for the motion (q, v, a): inverse dynamics through the gear."""
        return self.joint_torque_inverse(q, v, a) / self.gear + self.friction(self.gear * v)

    @abstractmethod
    def joint_torque_inverse(self, q, v, a) -> np.ndarray:
        """Joint torques [Nm] of the motion (q, v, a) by the peer's own inverse dynamics."""

    @abstractmethod
    def reset(self, q0: np.ndarray, h: float) -> None:
        """At rest at q0 [rad]; integration step h [s]."""

    @abstractmethod
    def step(self, tau_motor: np.ndarray) -> None:
        """One step of h under motor torques tau_motor [Nm]: v += h a, then q += h v."""


class PinocchioPlant(GearedPlant):
    """Pinocchio's Python bindings (`import pinocchio`) on the URDF that servoarm exports, the
    rotors as model.armature, pinocchio.aba per step."""

    name = "Pinocchio (Python bindings)"

    def __init__(self, robot):
        import pinocchio as pin
        from servoarm.model.urdf import urdf_text

        super().__init__(robot)
        self.pin = pin
        self.model = pin.buildModelFromXML(urdf_text(robot))
        self.model.gravity.linear = robot.dynamics.gravity
        self.model.armature = self.armature
        self.data = self.model.createData()

    def joint_torque_inverse(self, q, v, a):
        return self.pin.rnea(self.model, self.data, q, v, a)

    def reset(self, q0, h):
        self.q, self.v, self.h = np.array(q0, float), np.zeros(6), h

    def step(self, tau_motor):
        a = self.pin.aba(self.model, self.data, self.q, self.v, self.joint_torque(tau_motor, self.v))
        self.v = self.v + self.h * a
        self.q = self.q + self.h * self.v


class MujocoPlant(GearedPlant):
    """MuJoCo on the URDF that servoarm exports: dof_armature for the rotors, the gear friction
    and motor torques as qfrc_applied, mj_step with the (semi-implicit) Euler integrator; no
    contacts or joint-limit constraints (the robot has no geometry and stays inside its range)."""

    name = "MuJoCo"

    def __init__(self, robot):
        import mujoco
        from servoarm.model.urdf import urdf_text

        super().__init__(robot)
        self.mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(urdf_text(robot))
        self.model.dof_armature[:] = self.armature
        self.model.opt.gravity[:] = robot.dynamics.gravity
        self.model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_CONTACT
        self.data = mujoco.MjData(self.model)

    @property
    def q(self):
        return self.data.qpos

    @property
    def v(self):
        return self.data.qvel

    def joint_torque_inverse(self, q, v, a):
        d = self.scratch
        d.qpos[:], d.qvel[:], d.qacc[:] = q, v, a
        self.mj.mj_inverse(self.model, d)
        return d.qfrc_inverse.copy()

    @property
    def scratch(self):
        """A second MjData for inverse dynamics, so that the simulated state is not touched."""
        if not hasattr(self, "_scratch"):
            self._scratch = self.mj.MjData(self.model)
        return self._scratch

    def reset(self, q0, h):
        self.mj.mj_resetData(self.model, self.data)
        self.model.opt.timestep = h
        self.data.qpos[:] = q0

    def step(self, tau_motor):
        self.data.qfrc_applied[:] = self.joint_torque(tau_motor, self.data.qvel)
        self.mj.mj_step(self.model, self.data)


class RTBPlant(GearedPlant):
    """Robotics Toolbox for Python: a DHRobot of the robot's DH table and link inertias, motor
    inertia Jm and gear ratio G per link (its own friction B, Tc set to zero: servoarm's law is
    applied instead), DHRobot.accel per step."""

    name = "Robotics Toolbox for Python"

    def __init__(self, robot):
        import roboticstoolbox as rtb
        from spatialmath import SE3

        super().__init__(robot)
        dyn = robot.dynamics
        links = [
            rtb.RevoluteDH(
                a=a,
                d=d,
                alpha=alpha,
                offset=offset,
                m=body.mass,
                r=body.com,
                I=body.inertia,
                Jm=drive.rotor_inertia,
                G=drive.gear_ratio,
                B=0.0,
                Tc=[0.0, 0.0],
            )
            for (a, d, alpha, offset), body, drive in zip(robot.dh, dyn.links, dyn.spec.drives)
        ]
        self.robot = rtb.DHRobot(links, base=SE3(robot.base), tool=SE3(robot.tool), gravity=dyn.gravity)

    def joint_torque_inverse(self, q, v, a):
        return np.asarray(self.robot.rne(q, v, a), float)

    def reset(self, q0, h):
        self.q, self.v, self.h = np.array(q0, float), np.zeros(6), h

    def step(self, tau_motor):
        a = self.robot.accel(self.q, self.v, self.joint_torque(tau_motor, self.v)).ravel()
        self.v = self.v + self.h * a
        self.q = self.q + self.h * self.v


PLANTS = {"pinocchio": PinocchioPlant, "mujoco": MujocoPlant, "rtb": RTBPlant}


def target_at(series: np.ndarray, s: float) -> np.ndarray:
    """A target series (N, 6) at time s in samples of T_Ax: linear between samples, held at the ends."""
    s = max(s, 0.0)
    lo = min(int(s), len(series) - 1)
    hi = min(lo + 1, len(series) - 1)
    w = min(s - lo, 1.0)
    return (1.0 - w) * series[lo] + w * series[hi]


class SpeedControllers:
    """Six speed PI controllers in velocity form with a PT1 setpoint filter, a torque limit and
    anti-windup (drive.hpp's SpeedController), at sample time T [s]; torques in Nm, speeds in
    rad/s at the motor."""

    def __init__(self, axes: list, T: float, hold: np.ndarray):
        self.K_P = per_axis(axes, "speed", "K_P")
        T_n, T_Gn, limit = (per_axis(axes, "speed", name) for name in ("T_n", "T_Gn", "torque_limit"))
        integral = T_n > 0
        self.I = np.where(integral, T / np.where(integral, T_n, 1.0), 0.0)  # T / T_n, 0 for P only
        self.integral = integral
        self.filter = np.where(T_Gn > 0, 1.0 - np.exp(-T / np.where(T_Gn > 0, T_Gn, 1.0)), 1.0)
        self.limit = np.where(limit > 0, limit, np.inf)
        self.filtered, self.error, self.output = np.zeros(6), np.zeros(6), np.array(hold, float)

    def update(self, w_ref: np.ndarray, w: np.ndarray, feedforward: np.ndarray) -> np.ndarray:
        """The torque command [Nm] for setpoint w_ref and measured speed w, feedforward added before the limit."""
        self.filtered = self.filtered + self.filter * (w_ref - self.filtered)
        e = self.filtered - w
        pi = np.where(self.integral, self.output + self.K_P * ((e - self.error) + self.I * e), self.K_P * e)
        m = np.clip(pi + feedforward, -self.limit, self.limit)
        self.error, self.output = e, m - feedforward
        return m


def run_cascade(plant: GearedPlant, job: CascadeJob, substeps: int = 1, log_every: int = 32) -> np.ndarray:
    """The closed loop of servoarm.drives.simulate in Python on `plant`: position P at T_Ax, speed PI
    at T_An, the current loop's first-order equivalent T_Ei integrated exactly over each of
    `substeps` steps per T_Ai, the mechanics by the plant's Euler step. Returns the joint angles
    (rows, 6) [rad] at every log_every-th speed sample, from t = 0."""
    gear, K_m, T_Ei = plant.gear, per_axis(job.axes, "current", "K_m"), per_axis(job.axes, "current", "T_Ei")
    K_v, k_v, speed_limit = (
        per_axis(job.axes, "position", "K_v"),
        job.velocity_feedforward,
        per_axis(job.axes, "position", "speed_limit"),
    )
    speed_limit = np.where(speed_limit > 0, speed_limit, np.inf)
    per_speed = round(job.T_An / job.T_Ai)
    per_position = per_speed * round(job.T_Ax / job.T_An)
    h = job.T_Ai / substeps
    decay = np.exp(-h / T_Ei)
    mean_weight = T_Ei / h * (1.0 - decay)  # mean over a step of (i_start - i_end) e^(-s/T_Ei), over (i_start - i_end)
    n, total = len(job.q), job.ticks()
    speed_lead, torque_lead = job.speed_lead / job.T_Ax, job.torque_lead / job.T_Ax
    feedforward = job.torque_feedforward > 0

    plant.reset(job.q[0], h)
    hold = plant.motor_torque(job.q[0], np.zeros(6), np.zeros(6))
    speed = SpeedControllers(job.axes, job.T_An, hold)
    current = hold / K_m
    torque_active = torque_pending = hold
    setpoint = current
    theta_prev = gear * plant.q
    speed_from = speed_active = speed_pending = ff_active = ff_pending = np.zeros(6)
    log = []
    for k in range(total + 1):
        if k % per_speed == 0:
            theta = gear * plant.q
            motor_speed = np.zeros(6) if k == 0 else (theta - theta_prev) / job.T_An  # from the encoder
            theta_prev = theta
            phase, index = k % per_position, min(k // per_position, n - 1)
            if phase == 0:  # the position controllers; their output of one T_Ax ago takes effect now
                speed_from, speed_active, ff_active = speed_active, speed_pending, ff_pending
                w = K_v * gear * (job.q[index] - plant.q) + k_v * gear * target_at(job.v, index + speed_lead)
                speed_pending = np.clip(w, -speed_limit, speed_limit)
                if feedforward:
                    ahead = index + torque_lead
                    q_ff, v_ff, a_ff = (target_at(x, ahead) for x in (job.q, job.v, job.a))
                    ff_pending = job.torque_feedforward * (
                        plant.motor_torque(q_ff, v_ff, a_ff) - plant.motor_torque(q_ff, np.zeros(6), np.zeros(6))
                    )
            speed_ref = (
                speed_from + phase / per_position * (speed_active - speed_from)
                if job.fine_interpolation
                else speed_active
            )
            if (k // per_speed) % log_every == 0:
                log.append(np.array(plant.q))
            torque_active = torque_pending  # the speed controllers' output of one T_An ago
            torque_pending = speed.update(speed_ref, motor_speed, ff_active)
            setpoint = torque_active / K_m
        if k == total:
            break
        for _ in range(substeps):
            plant.step(K_m * (setpoint + (current - setpoint) * mean_weight))  # the mean current over the step
            current = setpoint + (current - setpoint) * decay
    return np.array(log)
