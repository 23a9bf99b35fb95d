"""Dynamics of a robot on Pinocchio (C++): links, payload, gravity, drives and balancer.

Units: kg, m, s, rad, N, Nm, A. Joint quantities use DH joint angles; motor quantities are at
the gearbox input, q_motor = gear_ratio * q_joint, so a holding torque tau_joint needs the motor
torque tau_joint / gear_ratio and the current tau_motor / K_m.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields

import numpy as np

from .. import _core
from ..io.errors import ServoarmError
from .robotfile import BalancerSpec, BodySpec, DynamicsSpec


def core_struct(struct, values: dict):
    """`struct` (a C++ struct of servoarm._core) with its fields set by name from `values`; an
    unknown name is an error, so a field added on one side only shows at once. Lists become
    arrays (the vectors of Eigen)."""
    for name, value in values.items():
        setattr(struct, name, np.asarray(value, float) if isinstance(value, list) else value)
    return struct


@dataclass(frozen=True)
class SampleTimes:
    """Sample times [s] of the current, speed and position controllers (paper Table 1)."""

    current: float = 125e-6
    speed: float = 125e-6
    position: float = 4e-3

    def to_core(self) -> _core.SampleTimes:
        """The C++ struct of the same fields."""
        return core_struct(_core.SampleTimes(), vars(self))


@dataclass(frozen=True)
class BodyInertia:
    """Mass [kg], centre of mass (3,) [m] and inertia (3, 3) about it [kg m^2], in one frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    @classmethod
    def from_spec(cls, spec: BodySpec) -> BodyInertia:
        i = spec.inertia
        tensor = np.array([[i.ixx, i.ixy, i.ixz], [i.ixy, i.iyy, i.iyz], [i.ixz, i.iyz, i.izz]])
        return cls(float(spec.mass), np.array(spec.com, float), tensor)

    @classmethod
    def point_mass(cls, mass: float, com=(0.0, 0.0, 0.0)) -> BodyInertia:
        return cls(float(mass), np.asarray(com, float), np.zeros((3, 3)))

    def to_core(self) -> _core.BodyInertia:
        """The C++ struct of the same fields; the tensor from its upper triangle, mirrored."""
        upper = np.triu(np.asarray(self.inertia, float))
        return core_struct(
            _core.BodyInertia(),
            {"mass": self.mass, "com": np.asarray(self.com, float), "inertia": upper + np.triu(upper, 1).T},
        )


def core_balancer(b: BalancerSpec | None) -> _core.SpringBalancer:
    """The C++ balancer of a robot file's `balancer` block (None: a disabled one)."""
    core = _core.SpringBalancer()
    if b is None:
        return core
    values = {"enabled": True, "point_on_link1": b.point_on_link1, "point_on_link2": b.point_on_link2}
    if b.kind == "spring":
        values.update(law=_core.BalancerLaw.linear, stiffness=b.stiffness, free_length=b.free_length)
    else:
        values.update(
            law=_core.BalancerLaw.gas,
            piston_area=b.piston_area,
            gas_volume=b.gas_volume,
            reference_length=b.reference_length,
            gas_charge=b.gas_charge,
        )
    return core_struct(core, values)


@dataclass(frozen=True)
class DriveData:
    """Per-axis drive data (6,) arrays: gear_ratio, rotor_inertia [kg m^2], torque_constant
    [Nm/A], max_current [A], max_torque [Nm, motor side], max_speed [rad/s, motor side]."""

    gear_ratio: np.ndarray
    rotor_inertia: np.ndarray
    torque_constant: np.ndarray
    max_current: np.ndarray
    max_torque: np.ndarray
    max_speed: np.ndarray


@dataclass(frozen=True)
class ElasticityData:
    """Per-axis joint elasticity, joint side, (6,) arrays: elastic (bool); stiffness c [Nm/rad],
    inf on rigid joints (so that 1 / c is their deflection per torque, 0); damping [Nm s/rad] and
    backlash [rad, the total play], 0 on rigid joints; feedback, the encoder that closes each
    position loop, "motor" (theta, the motor angle over the gear ratio) or "link" (q);
    friction_side, where each gear friction acts, "motor" (on the rotor, before the spring) or
    "link" (at the link speed, so that the spring carries it)."""

    elastic: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    backlash: np.ndarray
    feedback: tuple[str, ...]
    friction_side: tuple[str, ...]

    @classmethod
    def from_spec(cls, drives) -> ElasticityData:
        e = [d.elasticity for d in drives]
        return cls(
            np.array([x is not None for x in e]),
            np.array([np.inf if x is None else x.stiffness for x in e]),
            np.array([0.0 if x is None else x.damping for x in e]),
            np.array([0.0 if x is None else x.backlash for x in e]),
            tuple(d.feedback for d in drives),
            tuple(d.friction_side for d in drives),
        )

    def core_values(self, j: int) -> dict:
        """The fields of joint j's C++ JointElasticity (stiffness 0: rigid; the encoder and the
        friction's side as flags)."""
        return {
            "stiffness": float(self.stiffness[j]) if self.elastic[j] else 0.0,
            "damping": float(self.damping[j]),
            "backlash": float(self.backlash[j]),
            "link_feedback": self.feedback[j] == "link",
            "link_friction": self.friction_side[j] == "link",
        }

    @property
    def any_elastic(self) -> bool:
        """True if at least one joint is elastic."""
        return bool(self.elastic.any())

    def deflection(self, torque) -> np.ndarray:
        """The static spring deflections ``theta - q`` [rad] (N, 6) that carry the joint torques
        (N, 6) [Nm]: ``phi^-1(tau / c)`` through each joint's backlash, 0 on rigid joints."""
        torque = np.atleast_2d(np.asarray(torque, float))
        out = np.zeros_like(torque)
        for j in np.flatnonzero(self.elastic):
            out[:, j] = _core.dead_zone_inverse(
                float(self.backlash[j]), np.ascontiguousarray(torque[:, j] / self.stiffness[j])
            )
        return out


class Dynamics:
    """The multi-body model of one robot with a payload, immutable: links, gravity, drives,
    balancer and sample times. Each simulation runs in a workspace of its own (`workspace()`),
    so one Dynamics serves runs on many threads at once; `with_payload` gives the same model
    with another payload. The methods below use a workspace of this object's, under the GIL.

    Attributes: spec (the robot file's block), links (six BodyInertia), gravity (3,) [m/s^2],
    sample_times, drive (DriveData), elasticity (ElasticityData), payload (BodyInertia or
    None), model (the C++ DynamicsModel)."""

    def __init__(self, chain, spec: DynamicsSpec):
        self.spec = spec
        self.links = [BodyInertia.from_spec(b) for b in spec.links]
        self.gravity = np.array(spec.gravity, float)
        self.sample_times = SampleTimes(**spec.sample_times.model_dump())
        d = spec.drives
        self.drive = DriveData(*(np.array([getattr(x, f.name) for x in d], float) for f in fields(DriveData)))
        self.elasticity = ElasticityData.from_spec(d)
        drives = [core_struct(_core.Drive(), {f.name: getattr(x, f.name) for f in fields(DriveData)}) for x in d]
        for j, (core, x) in enumerate(zip(drives, d)):
            core_struct(core.friction, x.friction.model_dump())
            core_struct(core.elasticity, self.elasticity.core_values(j))
        try:
            self.model = _core.DynamicsModel(
                chain, [body.to_core() for body in self.links], self.gravity, drives, core_balancer(spec.balancer)
            )
        except ValueError as exc:
            raise ServoarmError(f"dynamics.balancer: {exc}") from None
        self._mount(BodyInertia.from_spec(spec.payload) if spec.payload else None)

    def with_payload(self, payload: BodyInertia | None) -> Dynamics:
        """The same model with another payload (a BodyInertia in the flange frame, DH frame 6),
        or with none; this one stays as it is."""
        other = copy.copy(self)
        other._mount(payload)
        return other

    def _mount(self, payload: BodyInertia | None) -> None:
        if payload is not None:
            com, inertia = np.asarray(payload.com, float), np.asarray(payload.inertia, float)
            if not (np.isfinite(payload.mass) and payload.mass >= 0):
                raise ServoarmError(f"payload mass {payload.mass!r} kg must be finite and non-negative")
            if (
                com.shape != (3,)
                or inertia.shape != (3, 3)
                or not (np.all(np.isfinite(com)) and np.all(np.isfinite(inertia)))
            ):
                raise ServoarmError("payload: the centre of mass (3,) [m] and inertia (3, 3) [kg m^2] must be finite")
            if np.abs(inertia - inertia.T).max() > 1e-12 or np.linalg.eigvalsh(inertia).min() < -1e-12:
                raise ServoarmError("payload: the inertia tensor must be symmetric and positive semi-definite")
        self.payload = payload
        self._payload = (payload or BodyInertia.point_mass(0.0)).to_core()
        self._workspace = self.workspace()

    def workspace(self) -> _core.Dynamics:
        """A new C++ workspace (Pinocchio's data) on the model with this payload, for one run."""
        return _core.Dynamics(self.model, self._payload)

    # Link side [Nm]
    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """Joint torques [Nm] for q [rad], v [rad/s], a [rad/s^2] (balancer included)."""
        return self._workspace.inverse_dynamics(q, v, a)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """Joint accelerations [rad/s^2] under joint torques tau [Nm] (no rotors, no friction)."""
        return self._workspace.forward_dynamics(q, v, tau)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) [kg m^2], link side (without rotor inertia)."""
        return self._workspace.mass_matrix(q)

    def holding_torque(self, q) -> np.ndarray:
        """Joint torques [Nm] that hold the robot still at q: gravity less the balancer."""
        return self._workspace.holding_torque(q)

    def balancer_torque(self, q) -> np.ndarray:
        """Torque [Nm] of the balancer (spring or gas) on each joint at q [rad] (only axis 2 is non-zero)."""
        return self.model.balancer_torque(q)

    def energy(self, q, v) -> tuple[float, float]:
        """(kinetic, potential) energy [J] of the links; potential includes the spring."""
        return self._workspace.kinetic_energy(q, v), self._workspace.potential_energy(q)

    # Motor side [Nm]
    def motor_torque(self, q, v, a) -> np.ndarray:
        """Motor torques [Nm] at the gearbox inputs: joint torque / gear ratio, rotor inertia,
        gear friction."""
        return self._workspace.motor_torque(q, v, a)

    def forward_dynamics_motor(self, q, v, tau_motor) -> np.ndarray:
        """Joint accelerations [rad/s^2] under motor torques [Nm], with rotors and friction."""
        return self._workspace.forward_dynamics_motor(q, v, tau_motor)

    def motor_holding_torque(self, q) -> np.ndarray:
        """Motor torques [Nm] that hold the robot still at q."""
        return self.holding_torque(q) / self.drive.gear_ratio

    def motor_current(self, tau_motor) -> np.ndarray:
        """Motor currents [A] for motor torques [Nm]."""
        return np.asarray(tau_motor, float) / self.drive.torque_constant

    def motor_side_inertia(self, q) -> np.ndarray:
        """Total inertia per axis seen by each motor [kg m^2]: rotor + M_ii(q) / gear_ratio^2."""
        return self.drive.rotor_inertia + np.diag(self.mass_matrix(q)) / self.drive.gear_ratio**2
