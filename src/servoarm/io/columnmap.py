"""Column maps: one YAML format (``format: servoarm-columns/1``) that says what every column of a
measured file (CSV or Parquet) is, and a reader that returns a typed :class:`Recording` in SI
units and DH joint angles.

A map names the time column (or none, for pose-by-pose tracker data); per axis the angle
column(s) with the encoder side (``motor`` or ``link``), speeds, the torque column and its side
(``motor``: at the motor shaft, ``joint``: after the gearbox), reference (command) columns; the
units of each column; the sign and offset from the data's joint zero to the robot's DH angles;
and measured poses (tracker positions and orientations, their frame and stated uncertainties).
``docs/column-maps.md`` describes every field; ``examples/columns/`` holds the maps of the
repository's data.

The DH angles are servoarm's joint angles q (the robot file adds its ``theta_offset`` on top).
The sign applies to angles, speeds and torques alike (a joint counted the other way also counts
its torque the other way): ``q = sign * q_data + offset``, ``tau = sign * tau_data``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import BeforeValidator, Field, FiniteFloat, model_validator

from .errors import ServoarmError
from .yamlfiles import read_text_file, validate_yaml
from .schema import Strict

FORMAT = "servoarm-columns/1"

# Allowed units per quantity and their factors to SI.
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3},
    "angle": {"rad": 1.0, "deg": np.pi / 180},
    "speed": {"rad/s": 1.0, "deg/s": np.pi / 180},
    "acceleration": {"rad/s^2": 1.0, "deg/s^2": np.pi / 180},
    "torque": {"Nm": 1.0, "kNm": 1e3},
    "length": {"m": 1.0, "mm": 1e-3},
}

Side = Literal["motor", "link"]
ColumnName = Annotated[str, Field(min_length=1)]


class ColumnSpec(Strict):
    """One column: its name in the file and, if it differs from the map's default, its unit."""

    column: ColumnName
    unit: Optional[str] = None


def _column(v):
    return {"column": v} if isinstance(v, str) else v


# A column may be written as its plain name or as {column: name, unit: deg}.
Col = Annotated[ColumnSpec, BeforeValidator(_column)]


class UnitsSpec(Strict):
    """The default unit of each quantity; a column may state its own."""

    time: str = "s"
    angle: str = "rad"
    speed: str = "rad/s"
    acceleration: str = "rad/s^2"
    torque: str = "Nm"
    length: str = "m"

    @model_validator(mode="after")
    def _allowed(self):
        for quantity, unit in self.model_dump().items():
            if unit not in UNITS[quantity]:
                raise ValueError(f"{quantity} unit {unit!r} is not one of {sorted(UNITS[quantity])}")
        return self


class EncoderColumns(Strict):
    """Columns per encoder side; at least one."""

    motor: Optional[Col] = None
    link: Optional[Col] = None

    @model_validator(mode="after")
    def _one(self):
        if self.motor is None and self.link is None:
            raise ValueError("give the 'motor' or the 'link' column (or both)")
        return self


class TorqueColumn(Strict):
    column: ColumnName
    unit: Optional[str] = None
    side: Literal["motor", "joint"]


class ReferenceColumns(Strict):
    """The commanded (reference) joint motion of one axis."""

    angle: Optional[Col] = None
    speed: Optional[Col] = None
    acceleration: Optional[Col] = None


class AxisSpec(Strict):
    axis: Annotated[int, Field(ge=1, le=6)]
    angle: Optional[EncoderColumns] = None
    speed: Optional[EncoderColumns] = None
    # Motor-encoder values as the file holds them: `joint` (already divided by the gear ratio,
    # joint-side radians) or `motor` (the motor shaft's angle; the reader divides by the ratio).
    motor_encoder_referred_to: Literal["joint", "motor"] = "joint"
    torque: Optional[TorqueColumn] = None
    feedforward_torque: Optional[TorqueColumn] = None
    reference: Optional[ReferenceColumns] = None

    @model_validator(mode="before")
    @classmethod
    def _torque_side(cls, data):
        for key in ("torque", "feedforward_torque"):
            if isinstance(data, dict) and isinstance(data.get(key), str):
                raise ValueError(f"'{key}' needs its side: {{column: {data[key]}, side: motor|joint}}")
        return data


class ToDHSpec(Strict):
    """q = sign * q_data + offset per joint: the data's angles to servoarm's joint angles (before the
    robot file's theta_offset); the offset in `offset_unit`."""

    sign: Annotated[list[Literal[-1, 1]], Field(min_length=6, max_length=6)] = Field(default_factory=lambda: [1] * 6)
    offset: Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)] = Field(default_factory=lambda: [0.0] * 6)
    offset_unit: Literal["rad", "deg"] = "rad"


class OrientationSpec(Strict):
    """An orientation as a unit quaternion (scalar last) or as three Euler angles in scipy's
    notation (``xyz``: extrinsic, R = Rz·Ry·Rx; ``XYZ``: intrinsic X-Y'-Z'')."""

    quaternion_xyzw: Optional[Annotated[list[Col], Field(min_length=4, max_length=4)]] = None
    euler: Optional[Annotated[list[Col], Field(min_length=3, max_length=3)]] = None
    sequence: Optional[Annotated[str, Field(pattern=r"^([xyz]{3}|[XYZ]{3})$")]] = None

    @model_validator(mode="after")
    def _one_form(self):
        if (self.quaternion_xyzw is None) == (self.euler is None):
            raise ValueError("give either 'quaternion_xyzw' (4 columns) or 'euler' (3 columns) with 'sequence'")
        if (self.euler is None) != (self.sequence is None):
            raise ValueError("'euler' and 'sequence' go together")
        return self


class UncertaintySpec(Strict):
    """Stated standard deviations, one column per component; `optional`: a file may lack them."""

    columns: Annotated[list[Col], Field(min_length=3, max_length=3)]
    of: Optional[str] = None  # what the components are, e.g. "euler XYZ" for orientation
    optional: bool = False


class PoseSpec(Strict):
    """A measured, commanded or reported pose of frame `target` in frame `frame`."""

    name: Annotated[str, Field(min_length=1)]
    role: Literal["measured", "commanded", "reported"]
    frame: Annotated[str, Field(min_length=1)]
    target: Annotated[str, Field(min_length=1)]
    position: Annotated[list[Col], Field(min_length=3, max_length=3)]
    orientation: Optional[OrientationSpec] = None
    position_std: Optional[UncertaintySpec] = None
    orientation_std: Optional[UncertaintySpec] = None


class ColumnMapSpec(Strict):
    format: Literal["servoarm-columns/1"]
    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    units: UnitsSpec = Field(default_factory=UnitsSpec)
    time: Optional[Col] = None  # None: the rows are separate samples (poses), not a time series
    to_dh: ToDHSpec = Field(default_factory=ToDHSpec)
    axes: Annotated[list[AxisSpec], Field(max_length=6)] = Field(default_factory=list)
    poses: list[PoseSpec] = Field(default_factory=list)
    extra: list[ColumnName] = Field(default_factory=list)  # kept as they are, by column name
    sources: dict[str, str] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _axes_once_each(self):
        numbers = [a.axis for a in self.axes]
        if self.axes and sorted(numbers) != [1, 2, 3, 4, 5, 6]:
            raise ValueError(f"axes {numbers}: give each of the axes 1 to 6 once (or no axes)")
        names = [p.name for p in self.poses]
        if len(set(names)) != len(names):
            raise ValueError(f"pose names {names} must differ")
        return self


def parse_column_map(text: str, source: str) -> ColumnMapSpec:
    """Validate the YAML text of a column map; `source` names it in error messages."""
    return validate_yaml(ColumnMapSpec, text, source, "column map", FORMAT)


def read_column_map(path) -> ColumnMapSpec:
    """The column map in the YAML file `path`, validated (one message per fault)."""
    return parse_column_map(read_text_file(path, "column map"), str(path))


@dataclass(frozen=True)
class PoseSeries:
    """Poses of frame `target` in frame `frame`: positions (n, 3) [m], rotation matrices
    (n, 3, 3) or None, stated standard deviations (n, 3) [m] / [rad] or None."""

    role: str
    frame: str
    target: str
    position: np.ndarray
    rotation: Optional[np.ndarray] = None
    position_std: Optional[np.ndarray] = None
    orientation_std: Optional[np.ndarray] = None
    orientation_std_of: Optional[str] = None


@dataclass(frozen=True)
class Recording:
    """A measured file in SI units, joint quantities in DH angles and directions.

    Per axis (0-based index 0..5), only what the file holds: angles [rad] and speeds [rad/s] by
    encoder side (``"motor"``: from the motor encoder, referred to the joint; ``"link"``),
    torques [Nm] by side (``"motor"``: at the motor shaft; ``"joint"``), feed-forward torques,
    reference angles, speeds and accelerations. `time` [s] is None for pose-by-pose data."""

    source: str
    name: str
    n: int
    time: Optional[np.ndarray]
    angle: dict[str, dict[int, np.ndarray]]
    speed: dict[str, dict[int, np.ndarray]]
    torque: dict[str, dict[int, np.ndarray]]
    feedforward_torque: dict[str, dict[int, np.ndarray]]
    reference: dict[str, dict[int, np.ndarray]]
    poses: dict[str, PoseSeries] = field(default_factory=dict)
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def joint_angles(self, prefer: Side = "link") -> np.ndarray:
        """DH joint angles (n, 6) [rad]: per axis the encoder that `prefer` names where the file has it,
        else the other one."""
        other = "motor" if prefer == "link" else "link"
        out = np.empty((self.n, 6))
        for i in range(6):
            values = self.angle[prefer].get(i, self.angle[other].get(i))
            if values is None:
                raise ServoarmError(f"{self.source}: the column map gives no angle column for axis {i + 1}")
            out[:, i] = values
        return out

    def encoder_sides(self, prefer: Side = "link") -> list[str]:
        """Which encoder :meth:`joint_angles` takes per axis."""
        return [prefer if i in self.angle[prefer] else ("motor" if prefer == "link" else "link") for i in range(6)]

    def motor_torques(self, gear_ratio) -> np.ndarray:
        """Motor-side torques (n, 6) [Nm]: the motor column, or the joint column / gear ratio."""
        out = np.empty((self.n, 6))
        for i in range(6):
            if i in self.torque["motor"]:
                out[:, i] = self.torque["motor"][i]
            elif i in self.torque["joint"]:
                out[:, i] = self.torque["joint"][i] / gear_ratio[i]
            else:
                raise ServoarmError(f"{self.source}: the column map gives no torque column for axis {i + 1}")
        return out

    def has_torques(self) -> bool:
        return all(i in self.torque["motor"] or i in self.torque["joint"] for i in range(6))


def _column_names(path: Path) -> list[str]:
    """The column names of a CSV (its header) or Parquet file (its schema)."""
    import pyarrow.parquet as pq

    if path.suffix.lower() == ".parquet":
        return pq.read_schema(path).names
    with open(path, encoding="utf-8-sig") as f:
        header = f.readline()
    return [h.strip().strip('"') for h in header.rstrip("\r\n").split(",")]


def _read_table(path: Path, wanted: list[str]) -> dict[str, np.ndarray]:
    """The named columns of a CSV or Parquet file as float arrays; one message names any missing."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    wanted = list(dict.fromkeys(wanted))
    if path.suffix.lower() not in (".csv", ".parquet"):
        raise ServoarmError(f"{path}: a measured file must be CSV (.csv) or Parquet (.parquet), not '{path.suffix}'")
    try:
        missing = [c for c in wanted if c not in _column_names(path)]
        if missing:
            raise ServoarmError(f"{path}: the column map names columns that the file lacks: {', '.join(missing)}")
        if path.suffix.lower() == ".parquet":
            table = pq.read_table(path, columns=wanted)
        else:
            table = pacsv.read_csv(
                path,
                convert_options=pacsv.ConvertOptions(
                    include_columns=wanted, column_types={c: pa.float64() for c in wanted}
                ),
            )
    except OSError as exc:
        raise ServoarmError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    except (pa.ArrowInvalid, UnicodeDecodeError) as exc:
        raise ServoarmError(f"{path}: not a readable table of numbers ({str(exc).splitlines()[0]})") from None
    out = {}
    for name in wanted:
        try:
            out[name] = np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)
        except (pa.ArrowInvalid, TypeError, ValueError):
            raise ServoarmError(f"{path}: column '{name}' does not hold numbers") from None
    return out


class _Plan:
    """The columns to read with their unit factors, checked against the allowed units."""

    def __init__(self, spec: ColumnMapSpec, source: str):
        self.units, self.source = spec.units, source
        self.scale: dict[str, float] = {}

    def add(self, column: ColumnSpec, quantity: Optional[str], where: str) -> str:
        """Plan to read `column` as `quantity` (None: a number without unit)."""
        factor = 1.0
        if quantity is not None:
            unit = column.unit or getattr(self.units, quantity)
            if unit not in UNITS[quantity]:
                raise ServoarmError(
                    f"{self.source}: {where}: unit {unit!r} of column '{column.column}' is not one "
                    f"of the {quantity} units {sorted(UNITS[quantity])}"
                )
            factor = UNITS[quantity][unit]
        self.scale[column.column] = factor
        return column.column


def _check_finite(path, values: dict[str, np.ndarray], time_column: Optional[str]) -> None:
    t = values.get(time_column) if time_column else None
    for name, v in values.items():
        bad = ~np.isfinite(v)
        if bad.any():
            row = int(np.argmax(bad))
            at = f" (t = {t[row]:g} s)" if t is not None and np.isfinite(t[row]) else ""
            raise ServoarmError(
                f"{path}: column '{name}', data row {row + 1}{at}: {v[row]} is not a finite "
                f"number ({int(bad.sum())} such samples in the column)"
            )


def read_recording(path, columns: ColumnMapSpec, gear_ratio=None, map_source: str = "column map") -> Recording:
    """Read the measured file `path` (CSV or Parquet) through the column map `columns`.

    Parameters
    ----------
    path : str or Path
        The measured file.
    columns : ColumnMapSpec
        The column map (see :func:`read_column_map`).
    gear_ratio : array_like (6,), optional
        Motor angle / joint angle per axis; needed only where motor-encoder columns hold the
        motor shaft's angle (``motor_encoder_referred_to: motor``).
    map_source : str
        Names the map in error messages.

    Returns
    -------
    Recording
        Times [s], DH angles [rad], speeds [rad/s], torques [Nm] per side and axis, poses [m].
    """
    path = Path(path)
    plan = _Plan(columns, map_source)
    time_name = plan.add(columns.time, "time", "time") if columns.time else None
    joint_columns = []  # (group, key, axis index, column name, axis spec)
    for a in columns.axes:
        i = a.axis - 1
        for kind in ("angle", "speed"):
            for side in ("motor", "link"):
                col = getattr(getattr(a, kind), side) if getattr(a, kind) else None
                if col is not None:
                    joint_columns.append((kind, side, i, plan.add(col, kind, f"axis {a.axis} {kind}.{side}"), a))
        for kind in ("torque", "feedforward_torque"):
            col = getattr(a, kind)
            if col is not None:
                name = plan.add(ColumnSpec(column=col.column, unit=col.unit), "torque", f"axis {a.axis} {kind}")
                joint_columns.append((kind, col.side, i, name, a))
        for key in ("angle", "speed", "acceleration"):
            col = getattr(a.reference, key) if a.reference else None
            if col is not None:
                joint_columns.append(("reference", key, i, plan.add(col, key, f"axis {a.axis} reference.{key}"), a))
    optional_blocks = []
    for p in columns.poses:
        for c in p.position:
            plan.add(c, "length", f"pose '{p.name}' position")
        orientation = p.orientation
        for c in (orientation.quaternion_xyzw or []) if orientation else []:
            plan.add(c, None, f"pose '{p.name}' orientation")
        for c in (orientation.euler or []) if orientation else []:
            plan.add(c, "angle", f"pose '{p.name}' orientation")
        for what, quantity in (("position_std", "length"), ("orientation_std", "angle")):
            block = getattr(p, what)
            if block is None:
                continue
            names = [plan.add(c, quantity, f"pose '{p.name}' {what}") for c in block.columns]
            if block.optional:
                optional_blocks.append(names)
    for name in columns.extra:
        plan.add(ColumnSpec(column=name), None, "extra")
    optional = {c for block in optional_blocks for c in block}
    if path.suffix.lower() in (".csv", ".parquet") and path.is_file():
        present = set(_column_names(path))
        optional_missing = {c for block in optional_blocks if not set(block) <= present for c in block}
    else:
        optional_missing = set()
    raw = _read_table(path, [c for c in plan.scale if c not in optional or c not in optional_missing])
    _check_finite(path, raw, time_name)
    si = {name: values * plan.scale[name] for name, values in raw.items()}
    n = len(next(iter(si.values()))) if si else 0
    if n == 0:
        raise ServoarmError(f"{path}: the file holds no rows of data")

    time = None
    if time_name:
        time = si[time_name]
        steps = np.diff(time)
        if len(time) < 2 or np.any(steps <= 0):
            row = int(np.argmax(steps <= 0)) + 2 if len(time) >= 2 else 1
            raise ServoarmError(
                f"{path}: the times in '{time_name}' must increase from row to row, over at least "
                f"two rows (data row {row})"
            )

    sign = np.array(columns.to_dh.sign, float)
    offset = np.array(columns.to_dh.offset, float) * (np.pi / 180 if columns.to_dh.offset_unit == "deg" else 1.0)
    groups = {
        "angle": {"motor": {}, "link": {}},
        "speed": {"motor": {}, "link": {}},
        "torque": {"motor": {}, "joint": {}},
        "feedforward_torque": {"motor": {}, "joint": {}},
        "reference": {"angle": {}, "speed": {}, "acceleration": {}},
    }
    for kind, key, i, name, axis in joint_columns:
        v = si[name]
        if kind in ("angle", "speed") and key == "motor" and axis.motor_encoder_referred_to == "motor":
            if gear_ratio is None:
                raise ServoarmError(
                    f"{map_source}: axis {i + 1}: motor-encoder columns referred to the motor "
                    "shaft need the robot's gear ratios"
                )
            v = v / gear_ratio[i]
        v = sign[i] * v
        if key == "angle" or kind == "angle":
            v = v + offset[i]
        groups[kind][key][i] = v
    return Recording(
        source=str(path),
        name=columns.name,
        n=n,
        time=time,
        angle=groups["angle"],
        speed=groups["speed"],
        torque=groups["torque"],
        feedforward_torque=groups["feedforward_torque"],
        reference=groups["reference"],
        poses={p.name: _pose_series(p, si, path) for p in columns.poses},
        extra={name: si[name] for name in columns.extra},
    )


def _pose_series(p: PoseSpec, si: dict[str, np.ndarray], path) -> PoseSeries:
    from scipy.spatial.transform import Rotation

    position = np.column_stack([si[c.column] for c in p.position])
    rotation = None
    if p.orientation is not None and p.orientation.quaternion_xyzw is not None:
        quat = np.column_stack([si[c.column] for c in p.orientation.quaternion_xyzw])
        error = np.abs(np.linalg.norm(quat, axis=1) - 1)
        if np.any(error > 1e-3):
            row = int(np.argmax(error))
            raise ServoarmError(
                f"{path}: pose '{p.name}', data row {row + 1}: the quaternion "
                f"{quat[row].tolist()} has length {np.linalg.norm(quat[row]):.6g}, not 1"
            )
        rotation = Rotation.from_quat(quat).as_matrix()
    elif p.orientation is not None:
        angles = np.column_stack([si[c.column] for c in p.orientation.euler])
        rotation = Rotation.from_euler(p.orientation.sequence, angles).as_matrix()

    def block(spec):
        if spec is None or spec.columns[0].column not in si:
            return None
        return np.column_stack([si[c.column] for c in spec.columns])

    return PoseSeries(
        role=p.role,
        frame=p.frame,
        target=p.target,
        position=position,
        rotation=rotation,
        position_std=block(p.position_std),
        orientation_std=block(p.orientation_std),
        orientation_std_of=p.orientation_std.of if p.orientation_std else None,
    )


def load_recording(data_path, map_path, gear_ratio=None) -> Recording:
    """Read the column map file `map_path`, then the measured file `data_path` through it."""
    return read_recording(data_path, read_column_map(map_path), gear_ratio, str(map_path))
