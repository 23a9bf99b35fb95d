"""The robot file: a YAML format, its schema, and loading with errors that name file, line and field.

A robot file states its units once (``units: {length: m|mm, angle: rad|deg}``, default m and
rad; time is always seconds) and every length and angle in it follows them. Kinematics are
given either as standard DH rows or as an OPW parameter set with the keys and meaning of
ROS-Industrial's opw_kinematics YAML files. See ``src/servoarm/robots/`` for examples and
``docs/robot-files.md`` for every field.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Literal, Optional

import yaml
from pydantic import BaseModel, ConfigDict, Field, FiniteFloat, ValidationError, field_validator, model_validator

from .errors import ServoarmError

FORMAT = "servoarm-robot/1"

Sign = Literal[-1, 1]
Positive = Annotated[FiniteFloat, Field(gt=0)]
_ANGLE_EXPRESSION = re.compile(r"^\s*(deg|rad)\(\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*\)\s*$")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class UnitsSpec(_Strict):
    length: Literal["m", "mm"] = "m"
    angle: Literal["rad", "deg"] = "rad"


class DHRowSpec(_Strict):
    """Standard DH: A_i = Rz(theta + theta_offset) Tz(d) Tx(a) Rx(alpha)."""

    a: FiniteFloat
    d: FiniteFloat
    alpha: FiniteFloat
    theta_offset: FiniteFloat = 0.0


class OPWGeometrySpec(_Strict):
    a1: FiniteFloat
    a2: FiniteFloat
    b: FiniteFloat
    c1: FiniteFloat
    c2: Positive
    c3: FiniteFloat
    c4: FiniteFloat


class AngleExpression(_Strict):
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


class OPWSpec(_Strict):
    """ROS-Industrial opw_kinematics parameters: q_opw = q_controller * sign - offset."""

    opw_kinematics_geometric_parameters: OPWGeometrySpec
    opw_kinematics_joint_offsets: Annotated[list[AngleExpression], Field(min_length=6, max_length=6)] = Field(
        default_factory=lambda: [AngleExpression(value=0.0)] * 6)
    opw_kinematics_joint_sign_corrections: Annotated[list[Sign], Field(min_length=6, max_length=6)] = Field(
        default_factory=lambda: [1] * 6)

    @field_validator("opw_kinematics_joint_offsets", mode="before")
    @classmethod
    def _offsets(cls, v):
        if not isinstance(v, list):
            raise ValueError("must be a list of 6 angles")
        return [_angle_expression(x) for x in v]


class KinematicsSpec(_Strict):
    dh: Optional[Annotated[list[DHRowSpec], Field(min_length=6, max_length=6)]] = None
    opw: Optional[OPWSpec] = None

    @model_validator(mode="after")
    def _exactly_one(self):
        if (self.dh is None) == (self.opw is None):
            raise ValueError("give exactly one of 'dh' (6 rows) or 'opw' (an opw_kinematics parameter set)")
        return self


class RotationSpec(_Strict):
    angle_set: Optional[Literal["paper", "kuka", "zyz"]] = None
    angles: Optional[Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]] = None
    quaternion_wxyz: Optional[Annotated[list[FiniteFloat], Field(min_length=4, max_length=4)]] = None

    @model_validator(mode="after")
    def _one_form(self):
        by_angles = self.angle_set is not None and self.angles is not None
        if by_angles == (self.quaternion_wxyz is not None) or (self.angle_set is None) != (self.angles is None):
            raise ValueError("give either 'angle_set' with 'angles', or 'quaternion_wxyz'")
        return self


class FrameSpec(_Strict):
    position: Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0])
    rotation: Optional[RotationSpec] = None


class ControllerJointsSpec(_Strict):
    """q_controller = sign * q_dh + offset, per joint."""

    sign: Annotated[list[Sign], Field(min_length=6, max_length=6)]
    offset: Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]


Range = Annotated[list[FiniteFloat], Field(min_length=2, max_length=2)]


class JointSpec(_Strict):
    name: str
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


class RobotSpec(_Strict):
    format: Literal["servoarm-robot/1"]
    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    units: UnitsSpec = UnitsSpec()
    kinematics: KinematicsSpec
    base: FrameSpec = FrameSpec()
    tool: FrameSpec = FrameSpec()
    controller_joints: Optional[ControllerJointsSpec] = None
    joints: Annotated[list[JointSpec], Field(min_length=6, max_length=6)]
    sources: dict[str, str] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _controller_map_once(self):
        if self.kinematics.opw is not None and self.controller_joints is not None:
            raise ValueError("'controller_joints' must be left out with 'opw' kinematics: the opw sign "
                             "corrections and joint offsets already map controller angles")
        return self


def _line_numbers(text: str) -> dict[tuple, int]:
    """Map each key path of a YAML document to its 1-based line."""
    lines: dict[tuple, int] = {}

    def walk(node, path):
        lines[path] = node.start_mark.line + 1
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                walk(value, path + (key.value,))
                lines[path + (key.value,)] = key.start_mark.line + 1
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, path + (i,))

    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return lines
    if root is not None:
        walk(root, ())
    return lines


def _describe(error: dict, source: str, lines: dict[tuple, int]) -> str:
    loc = tuple(p for p in error["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    field = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in loc).replace(".[", "[") or "(top level)"
    line = next((lines[loc[:n]] for n in range(len(loc), -1, -1) if loc[:n] in lines), None)
    where = f"{source}:{line}" if line else source
    msg = error["msg"].removeprefix("Value error, ")
    if error["type"] in ("missing",):
        return f"{where}: field '{field}' is required"
    if error["type"] == "extra_forbidden":
        return f"{where}: field '{field}' is not allowed here"
    value = error.get("input")
    shown = "" if isinstance(value, (dict, list)) else f" = {value!r}"
    return f"{where}: field '{field}'{shown}: {msg}"


def parse_robot_spec(text: str, source: str) -> RobotSpec:
    """Validate the YAML text of a robot file; `source` names it in error messages."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark else source
        raise ServoarmError(f"{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(data, dict):
        raise ServoarmError(f"{source}: a robot file must be a YAML mapping with 'format: {FORMAT}'")
    try:
        return RobotSpec.model_validate(data)
    except ValidationError as exc:
        lines = _line_numbers(text)
        messages = [_describe(e, source, lines) for e in exc.errors()]
        raise ServoarmError("\n".join(messages)) from None


def read_robot_spec(path: Path) -> RobotSpec:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ServoarmError(f"{path}: cannot read robot file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ServoarmError(f"{path}: not a UTF-8 text file") from None
    return parse_robot_spec(text, str(path))
