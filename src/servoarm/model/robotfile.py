"""The robot file: a YAML format, its schema, and loading with errors that name file, line and field.

A robot file states its units once (``units: {length: m|mm, angle: rad|deg}``, default m and
rad; time is always seconds) and every length and angle in it follows them. Kinematics are
given either as standard DH rows or as an OPW parameter set with the keys and meaning of
ROS-Industrial's opw_kinematics YAML files. See ``src/servoarm/model/robots/`` for examples and
``docs/robot-files.md`` for every field.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, FiniteFloat, field_validator, model_validator

from ..io.schema import NonNegative, Positive, Strict, Text
from ..io.yamlfiles import read_spec, validate_yaml

FORMAT = "servoarm-robot/1"

Sign = Literal[-1, 1]
_ANGLE_EXPRESSION = re.compile(r"^\s*(deg|rad)\(\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*\)\s*$")


class UnitsSpec(Strict):
    length: Literal["m", "mm"] = "m"
    angle: Literal["rad", "deg"] = "rad"


class DHRowSpec(Strict):
    """Standard DH: A_i = Rz(theta + theta_offset) Tz(d) Tx(a) Rx(alpha)."""

    a: FiniteFloat
    d: FiniteFloat
    alpha: FiniteFloat
    theta_offset: FiniteFloat = 0.0


class OPWGeometrySpec(Strict):
    a1: FiniteFloat
    a2: FiniteFloat
    b: FiniteFloat
    c1: FiniteFloat
    c2: Positive
    c3: FiniteFloat
    c4: FiniteFloat


class AngleExpression(Strict):
    """An angle written as ``deg(x)`` or ``rad(x)`` (as rosparam files do), or a plain number."""

    value: FiniteFloat
    unit: Optional[Literal["deg", "rad"]] = None  # None: the file's angle unit


def _angle_expression(v):
    if isinstance(v, AngleExpression):
        return v
    if isinstance(v, str):
        m = _ANGLE_EXPRESSION.match(v)
        if not m:
            raise ValueError(f"{v!r} is not a number, deg(x) or rad(x)")
        return AngleExpression(value=float(m.group(2)), unit=m.group(1))
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{v!r} is not a number, deg(x) or rad(x)")
    return AngleExpression(value=float(v))


class OPWSpec(Strict):
    """ROS-Industrial opw_kinematics parameters: q_opw = q_controller * sign - offset."""

    opw_kinematics_geometric_parameters: OPWGeometrySpec
    opw_kinematics_joint_offsets: Annotated[list[AngleExpression], Field(min_length=6, max_length=6)] = Field(
        default_factory=lambda: [AngleExpression(value=0.0)] * 6
    )
    opw_kinematics_joint_sign_corrections: Annotated[list[Sign], Field(min_length=6, max_length=6)] = Field(
        default_factory=lambda: [1] * 6
    )

    @field_validator("opw_kinematics_joint_offsets", mode="before")
    @classmethod
    def _offsets(cls, v):
        if not isinstance(v, list):
            raise ValueError("must be a list of 6 angles")
        return [_angle_expression(x) for x in v]


class KinematicsSpec(Strict):
    dh: Optional[Annotated[list[DHRowSpec], Field(min_length=6, max_length=6)]] = None
    opw: Optional[OPWSpec] = None
    # The closed-form class of the arm: 'opw' (ortho-parallel, spherical wrist) or 'ur' (axes 2-4
    # parallel, wrist offsets). Given with DH rows near the class (a calibrated robot), the IK
    # seeds Newton refinement with the closed form; left out, 'opw' is used where it applies exactly.
    structure: Optional[Literal["opw", "ur"]] = None

    @model_validator(mode="after")
    def _exactly_one(self):
        if (self.dh is None) == (self.opw is None):
            raise ValueError("give exactly one of 'dh' (6 rows) or 'opw' (an opw_kinematics parameter set)")
        return self


class RotationSpec(Strict):
    angle_set: Optional[Literal["paper", "kuka", "zyz"]] = None
    angles: Optional[Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]] = None
    quaternion_wxyz: Optional[Annotated[list[FiniteFloat], Field(min_length=4, max_length=4)]] = None

    @model_validator(mode="after")
    def _one_form(self):
        by_angles = self.angle_set is not None and self.angles is not None
        if by_angles == (self.quaternion_wxyz is not None) or (self.angle_set is None) != (self.angles is None):
            raise ValueError("give either 'angle_set' with 'angles', or 'quaternion_wxyz'")
        if self.quaternion_wxyz is not None and np.linalg.norm(self.quaternion_wxyz) < 1e-12:
            raise ValueError(f"quaternion_wxyz {self.quaternion_wxyz} has zero length")
        return self


class FrameSpec(Strict):
    position: Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0]
    )
    rotation: Optional[RotationSpec] = None


class ControllerJointsSpec(Strict):
    """q_controller = sign * q_dh + offset, per joint."""

    sign: Annotated[list[Sign], Field(min_length=6, max_length=6)]
    offset: Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]


Range = Annotated[list[FiniteFloat], Field(min_length=2, max_length=2)]


class JointSpec(Strict):
    name: Text
    position_dh: Optional[Range] = None
    position_controller: Optional[Range] = None
    velocity: Positive
    acceleration: Positive
    jerk: Optional[Positive] = None

    @model_validator(mode="after")
    def _one_range(self):
        if (self.position_dh is None) == (self.position_controller is None):
            raise ValueError("give exactly one of 'position_dh' or 'position_controller' as [lower, upper]")
        lo, hi = self.position_dh or self.position_controller
        if not lo < hi:
            raise ValueError(f"position range [{lo}, {hi}]: lower must be below upper")
        return self


Vec3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]


class InertiaTensorSpec(Strict):
    """About the centre of mass [kg m^2]."""

    ixx: NonNegative
    iyy: NonNegative
    izz: NonNegative
    ixy: FiniteFloat = 0.0
    ixz: FiniteFloat = 0.0
    iyz: FiniteFloat = 0.0

    @model_validator(mode="after")
    def _physical(self):
        t = np.array([[self.ixx, self.ixy, self.ixz], [self.ixy, self.iyy, self.iyz], [self.ixz, self.iyz, self.izz]])
        # Positive semi-definite. The triangle inequality is not demanded: textbook data such as
        # the Puma 560's break it, and rigid-body algorithms do not need it.
        eig = np.linalg.eigvalsh(t)
        if eig.min() < -1e-9 * max(1.0, float(np.abs(eig).max())):
            raise ValueError(f"principal moments {np.round(eig, 9).tolist()} must not be negative")
        return self


class BodySpec(Strict):
    """A rigid body: mass [kg], centre of mass [m] and inertia about it, in the stated frame."""

    mass: NonNegative
    com: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    inertia: InertiaTensorSpec = Field(default_factory=lambda: InertiaTensorSpec(ixx=0, iyy=0, izz=0))


class FrictionSpec(Strict):
    """Gear friction at the motor side: viscous [Nm s/rad], coulomb, stribeck, offset and
    second_coulomb [Nm], speeds [rad/s]. The offset is direction-independent (an asymmetric
    law); the second tanh term is a second Coulomb-like step with its own smoothing speed."""

    viscous: NonNegative = 0.0
    coulomb: NonNegative = 0.0
    stribeck: NonNegative = 0.0
    stribeck_speed: Positive = 1.0
    smoothing_speed: Positive = 0.1
    offset: FiniteFloat = 0.0
    second_coulomb: NonNegative = 0.0
    second_smoothing_speed: Positive = 1.0


class MotorCircuitSpec(Strict):
    """The motor's electrical data, for the explicit current loop: Ohm, H, V s/rad, V."""

    resistance: Positive
    inductance: Positive
    back_emf_constant: Positive
    voltage_limit: Positive


class ElasticitySpec(Strict):
    """The gear's compliance between motor and link, joint side (SI, whatever `units` says):
    stiffness c [Nm/rad], damping d [Nm s/rad], backlash b [rad] (the total play)."""

    stiffness: Positive
    damping: NonNegative = 0.0
    backlash: NonNegative = 0.0


class DriveSpec(Strict):
    gear_ratio: FiniteFloat
    rotor_inertia: NonNegative
    torque_constant: Positive
    max_current: Positive
    max_torque: Positive
    max_speed: Positive
    friction: FrictionSpec = Field(default_factory=FrictionSpec)
    circuit: Optional[MotorCircuitSpec] = None
    elasticity: Optional[ElasticitySpec] = None  # None: a rigid joint
    feedback: Literal["motor", "link"] = "motor"  # the encoder that closes the position loop
    friction_side: Literal["motor", "link"] = "motor"  # where the gear friction acts (the same on a rigid joint)

    @field_validator("gear_ratio")
    @classmethod
    def _nonzero(cls, v):
        if v == 0:
            raise ValueError("must not be 0")
        return v

    @model_validator(mode="after")
    def _elastic_joint(self):
        if self.feedback == "link" and self.elasticity is None:
            raise ValueError(
                "feedback 'link' needs an 'elasticity' block: on a rigid joint the link and the motor "
                "encoder read the same angle"
            )
        if self.elasticity is not None and self.rotor_inertia == 0:
            raise ValueError("an elastic joint needs rotor_inertia > 0 (the motor side is a mass of its own)")
        return self


_SPRING_FIELDS = ("stiffness", "free_length")
_GAS_FIELDS = (
    "piston_diameter",
    "rod_diameter",
    "gas_volume",
    "reference_length",
    "gas_mass",
    "gas_constant",
    "temperature",
)


class BalancerSpec(Strict):
    """A balancer between a point of link 1 (DH frame 1) and a point of link 2 (DH frame 2) [m].

    kind "spring": a linear spring, stiffness [N/m] and free_length [m]. kind "gas": a gas-loaded
    cylinder (a hydropneumatic counterbalance) whose gas is compressed as it extends: it pulls
    the points together with A p, A = pi (piston_diameter^2 - rod_diameter^2) / 4 [m^2] and
    p = compressibility * gas_constant * temperature * gas_mass / (gas_volume - A (L - reference_length))
    [Pa] at the length L between the points (isothermal); gas_volume [m^3] at reference_length
    [m], gas_mass [kg], gas_constant [J/(kg K)], temperature [K].
    """

    kind: Literal["spring", "gas"] = "spring"
    point_on_link1: Vec3
    point_on_link2: Vec3
    stiffness: Optional[NonNegative] = None
    free_length: Optional[NonNegative] = None
    piston_diameter: Optional[Positive] = None
    rod_diameter: Optional[NonNegative] = None
    gas_volume: Optional[Positive] = None
    reference_length: Optional[NonNegative] = None
    gas_mass: Optional[Positive] = None
    gas_constant: Optional[Positive] = None
    temperature: Optional[Positive] = None
    compressibility: Optional[Positive] = None

    @model_validator(mode="after")
    def _fields_of_kind(self):
        needed, other = (
            (_SPRING_FIELDS, _GAS_FIELDS + ("compressibility",))
            if self.kind == "spring"
            else (_GAS_FIELDS, _SPRING_FIELDS)
        )
        missing = [f for f in needed if getattr(self, f) is None]
        if missing:
            raise ValueError(f"a balancer of kind {self.kind!r} needs {', '.join(missing)}")
        extra = [f for f in other if getattr(self, f) is not None]
        if extra:
            raise ValueError(f"{', '.join(extra)} do not belong to a balancer of kind {self.kind!r}")
        if self.kind == "gas" and not self.rod_diameter < self.piston_diameter:
            raise ValueError(
                f"rod_diameter {self.rod_diameter} m must be below piston_diameter {self.piston_diameter} m"
            )
        return self

    @property
    def piston_area(self) -> float:
        """The annular area [m^2] the gas pressure acts on (kind "gas")."""
        return np.pi * (self.piston_diameter**2 - self.rod_diameter**2) / 4

    @property
    def gas_charge(self) -> float:
        """p V of the gas [J] (kind "gas"): compressibility * gas_constant * temperature * gas_mass."""
        return (self.compressibility or 1.0) * self.gas_constant * self.temperature * self.gas_mass


class SampleTimesSpec(Strict):
    """Controller sample times [s] (the paper's Table 1)."""

    current: Positive = 125e-6
    speed: Positive = 125e-6
    position: Positive = 4e-3

    @model_validator(mode="after")
    def _multiples(self):
        for name, slow, fast in (("speed", self.speed, self.current), ("position", self.position, self.speed)):
            ratio = slow / fast
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(f"the {name} sample time {slow:g} s must be a whole multiple of {fast:g} s")
        return self


class DynamicsSpec(Strict):
    """SI throughout (kg, m, s, rad, N, Nm, A), whatever `units` says. Link i's body is given in
    DH frame i, the payload in the flange frame (DH frame 6)."""

    gravity: Vec3 = Field(default_factory=lambda: [0.0, 0.0, -9.81])
    links: Annotated[list[BodySpec], Field(min_length=6, max_length=6)]
    payload: Optional[BodySpec] = None
    drives: Annotated[list[DriveSpec], Field(min_length=6, max_length=6)]
    balancer: Optional[BalancerSpec] = None
    sample_times: SampleTimesSpec = Field(default_factory=SampleTimesSpec)


class RobotSpec(Strict):
    format: Literal["servoarm-robot/1"]
    name: Annotated[Text, Field(min_length=1)]
    description: Text = ""
    units: UnitsSpec = Field(default_factory=UnitsSpec)
    kinematics: KinematicsSpec
    base: FrameSpec = Field(default_factory=FrameSpec)
    tool: FrameSpec = Field(default_factory=FrameSpec)
    controller_joints: Optional[ControllerJointsSpec] = None
    joints: Annotated[list[JointSpec], Field(min_length=6, max_length=6)]
    dynamics: Optional[DynamicsSpec] = None
    sources: dict[Text, Text] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _jerk_for_all_or_none(self):
        given = [j.jerk is not None for j in self.joints]
        if any(given) and not all(given):
            raise ValueError(
                f"'jerk' is given for joints {[j.name for j in self.joints if j.jerk is not None]} "
                "only: give it for all six joints or for none"
            )
        return self

    @model_validator(mode="after")
    def _controller_map_once(self):
        if self.kinematics.opw is not None and self.controller_joints is not None:
            raise ValueError(
                "'controller_joints' must be left out with 'opw' kinematics: the opw sign "
                "corrections and joint offsets already map controller angles"
            )
        return self


def parse_robot_spec(text: str, source: str) -> RobotSpec:
    """Validate the YAML text of a robot file; `source` names it in error messages."""
    return validate_yaml(RobotSpec, text, source, "robot", FORMAT)


def read_robot_spec(path: Path) -> RobotSpec:
    return read_spec(path, RobotSpec, "robot", FORMAT)
