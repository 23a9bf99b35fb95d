"""Comparison of a simulated run with measurements from a real robot.

Two deviations are reported apart, because they have different causes:

- at equal times: measured minus simulated at the same moment (after aligning the clocks), which
  mixes path error with timing (a robot that runs the same path with another speed profile
  deviates here);
- in space: the distance from each measured TCP point to the simulated TCP path, whatever the
  timing (only path error shows here).

Measured CSV columns (each with its unit in the header, see docs/compare.md): ``t_s``; the TCP
``x_m|x_mm, y_.., z_..``; its orientation ``a_rad|a_deg, b_.., c_..`` in the run's angle set; DH
joint angles ``q1_rad|q1_deg .. q6_..`` or the controller's, ``controller_q1_rad|.._deg ..``; motor
torques ``motor_torque1_Nm .. motor_torque6_Nm``. Any subset with ``t_s`` and at least one group.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..io.csvfiles import ANGLE, LENGTH, TIME, TORQUE, increasing_times, read_unit_csv
from ..io.errors import ServoarmError
from ..io.signals import interpolate_columns
from ..kinematics.poses import rotation_angle, rotation_from_angles

ONSET_LENGTH = 1e-3  # m: the TCP has started to move once it is this far from where it began
ONSET_ANGLE = 1e-3  # rad, the same for the joints
COMPARISON_FILES = ("compare.json", "comparison.csv", "comparison.png")
_ALLOWED = (
    "t_s, x_m|x_mm, y_.., z_.., a_rad|a_deg, b_.., c_.., q1_rad|q1_deg .. q6_.., "
    "controller_q1_rad|controller_q1_deg .. controller_q6_.., motor_torque1_Nm .. motor_torque6_Nm"
)


@dataclass
class Measurement:
    """Measured series in SI units: t (n,) [s] and, each None if not measured, TCP positions
    (n, 3) [m], TCP rotations (n, 3, 3), DH joint angles (n, 6) [rad], motor torques (n, 6) [Nm]."""

    t: np.ndarray
    position: Optional[np.ndarray] = None
    rotation: Optional[np.ndarray] = None
    joints: Optional[np.ndarray] = None
    motor_torque: Optional[np.ndarray] = None


def _group(cols: dict, names: list[str], what: str, path) -> Optional[np.ndarray]:
    present = [n for n in names if n in cols]
    if not present:
        return None
    if len(present) != len(names):
        missing = [n for n in names if n not in cols]
        raise ServoarmError(f"{path}: the {what} columns are incomplete: {', '.join(missing)} missing")
    return np.stack([cols[n] for n in names], axis=1)


def read_measurement(path, angle_set: str, robot_loader) -> Measurement:
    """A measured CSV (see the module text). Controller joints are mapped to DH by the robot
    that robot_loader() returns (called only if the file has them)."""
    units = {
        "t": TIME,
        **{n: LENGTH for n in "xyz"},
        **{n: ANGLE for n in "abc"},
        **{f"q{j}": ANGLE for j in range(1, 7)},
        **{f"controller_q{j}": ANGLE for j in range(1, 7)},
        **{f"motor_torque{j}": TORQUE for j in range(1, 7)},
    }
    cols = read_unit_csv(path, units, _ALLOWED)
    if "t" not in cols:
        raise ServoarmError(f"{path}: the column t_s (time) is required")
    increasing_times(path, cols["t"])
    angles = _group(cols, list("abc"), "orientation (a, b, c)", path)
    joints = _group(cols, [f"q{j}" for j in range(1, 7)], "joint (q1..q6)", path)
    controller = _group(cols, [f"controller_q{j}" for j in range(1, 7)], "controller joint", path)
    if joints is not None and controller is not None:
        raise ServoarmError(f"{path}: give DH joints (q1..) or controller joints (controller_q1..), not both")
    m = Measurement(
        cols["t"],
        _group(cols, list("xyz"), "position (x, y, z)", path),
        None if angles is None else rotation_from_angles(angles, angle_set),
        joints if controller is None else robot_loader().dh_from_controller(controller),
        _group(cols, [f"motor_torque{j}" for j in range(1, 7)], "motor torque", path),
    )
    return checked_measurement(m, str(path))


def checked_measurement(meas: Measurement, source: str = "measurement") -> Measurement:
    """`meas` with float arrays, after the checks every measurement gets (from a CSV or built
    in Python): increasing finite times, finite values of the right shapes, proper rotations,
    an orientation only with a position, and something to compare."""
    from ..kinematics.poses import check_rotation

    t = np.asarray(meas.t, dtype=float)
    if t.ndim != 1 or len(t) < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ServoarmError(f"{source}: t needs at least two finite times [s] that increase")
    arrays = {}
    for name, shape in (("position", (3,)), ("rotation", (3, 3)), ("joints", (6,)), ("motor_torque", (6,))):
        x = getattr(meas, name)
        if x is not None:
            try:
                x = np.asarray(x, dtype=float)
            except (TypeError, ValueError):
                raise ServoarmError(f"{source}: {name} is not an array of numbers") from None
            if x.shape != (len(t), *shape) or not np.all(np.isfinite(x)):
                raise ServoarmError(f"{source}: {name} has shape {x.shape}; {(len(t), *shape)} finite values needed")
        arrays[name] = x
    if arrays["rotation"] is not None:
        check_rotation(arrays["rotation"], f"{source}: orientation")
        if arrays["position"] is None:
            raise ServoarmError(f"{source}: an orientation (a, b, c) needs the TCP position (x, y, z) too")
    if arrays["position"] is None and arrays["joints"] is None and arrays["motor_torque"] is None:
        raise ServoarmError(f"{source}: no TCP position, joints or motor torques to compare; allowed: {_ALLOWED}")
    return Measurement(t, **arrays)


@dataclass
class Simulated:
    """The simulated run from a result folder: t (n,) [s], actual TCP positions (n, 3) [m] and
    rotations (n, 3, 3), DH joints (n, 6) [rad], motor torques (n, 6) [Nm]; its angle set."""

    t: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    joints: np.ndarray
    motor_torque: np.ndarray
    angle_set: str
    robot_file: Optional[str]
    robot_file_sha256: Optional[str]
    error: Optional[str]

    def load_robot(self):
        """The run's robot, from its file, which must not have changed since the run."""
        import hashlib
        from ..model.robot import Robot

        if self.robot_file is None:
            raise ServoarmError(
                "the run's robot was built in Python, not read from a file; controller joints need its file"
            )
        try:
            data = Path(self.robot_file).read_bytes()
        except OSError as exc:
            raise ServoarmError(
                f"the run's robot file {self.robot_file} cannot be read ({exc.strerror}); controller joints need it"
            ) from None
        if hashlib.sha256(data).hexdigest() != self.robot_file_sha256:
            raise ServoarmError(
                f"the run's robot file {self.robot_file} has changed since the run; "
                "run the job again to compare controller joints"
            )
        return Robot.from_file(self.robot_file)


def read_result(folder) -> Simulated:
    """The actual TCP, joints and torques of a `servoarm run` result folder
    (servoarm.twin.results.read_results).

    Parameters
    ----------
    folder : str or pathlib.Path
        The result folder.

    Returns
    -------
    Simulated
    """
    from .results import read_results

    run = read_results(folder)
    s = run.summary
    try:
        position, angles = run.tcp("actual")
        joints, torque = run.axes("q", "rad"), run.axes("motor_torque", "Nm")
    except KeyError as exc:
        raise ServoarmError(f"{folder}: the time series of the run cannot be read (no column {exc})") from None
    return Simulated(
        run.t,
        position,
        rotation_from_angles(angles, s.angle_set),
        joints,
        torque,
        s.angle_set,
        s.robot_file,
        s.robot_file_sha256,
        s.error,
    )


def onset(t: np.ndarray, values: np.ndarray, threshold: float) -> Optional[float]:
    """The first time [s] at which `values` (n, k) are farther than `threshold` from their first row."""
    distance = np.linalg.norm(values - values[0], axis=1)
    moved = distance > threshold
    if not moved.any():
        return None
    k = int(np.argmax(moved))  # > 0: the first row is at distance 0
    # Between the samples, where the distance crosses the threshold (linear).
    w = (threshold - distance[k - 1]) / (distance[k] - distance[k - 1])
    return float(t[k - 1] + w * (t[k] - t[k - 1]))


def time_offset(sim: Simulated, meas: Measurement) -> tuple[float, str]:
    """The shift [s] to add to measured times to put them on the simulation's clock: the two
    motion onsets aligned (the TCP if measured, else the joints), or 0 if none is found."""
    if meas.position is not None:
        pair, what = (sim.position, meas.position), f"TCP moved {ONSET_LENGTH * 1e3:g} mm"
        threshold = ONSET_LENGTH
    elif meas.joints is not None:
        pair, what, threshold = (sim.joints, meas.joints), f"joints moved {ONSET_ANGLE:g} rad", ONSET_ANGLE
    else:
        return 0.0, "no positions measured: clocks taken as they are"
    t_sim, t_meas = onset(sim.t, pair[0], threshold), onset(meas.t, pair[1], threshold)
    if t_sim is None or t_meas is None:
        return 0.0, "no motion found in both: clocks taken as they are"
    return t_sim - t_meas, f"motion onsets aligned ({what})"


PAIRS_AT_ONCE = 1 << 18  # (point, box) pairs a search holds at once: bounds its memory (~30 MB)
POINTS_AT_ONCE = 1 << 14
NEAREST_TOLERANCE = 1e-9  # m: the distance found is at most this much above the shortest


def nearest_on_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """For each of `points` (m, 3) [m], the nearest point on the polyline `path` (n, 3) [m]:
    a point on the path whose distance is within NEAREST_TOLERANCE of the shortest, found in
    bounded memory. Segments of zero length (a robot at rest logs many) are dropped; a tree of
    boxes around runs of 1, 2, 4, ... consecutive segments is searched from the top, keeping
    only the boxes nearer than the nearest point found so far (less the tolerance, so that a
    cloud of resting samples 1e-10 m apart is not searched through); that starts as the
    nearest vertex (a k-d tree)."""
    from scipy.spatial import cKDTree

    points, path = np.asarray(points, float), np.asarray(path, float)
    vertices = path[np.r_[True, np.any(np.diff(path, axis=0) != 0, axis=1)]]
    distance, nearest_vertex = cKDTree(vertices).query(points)
    best = vertices[nearest_vertex]
    if len(vertices) > 1:
        boxes = _segment_boxes(vertices)
        for start in range(0, len(points), POINTS_AT_ONCE):
            _search_boxes(
                points, np.arange(start, min(start + POINTS_AT_ONCE, len(points))), vertices, boxes, distance, best
            )
    return best


def _segment_boxes(vertices: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(lower, upper) corners of the axis-aligned boxes around runs of 2^L consecutive
    segments, for L = 0 (each segment) up to one box around the whole polyline."""
    lower, upper = np.minimum(vertices[:-1], vertices[1:]), np.maximum(vertices[:-1], vertices[1:])
    levels = [(lower, upper)]
    while len(lower) > 1:
        if len(lower) % 2:
            lower, upper = np.vstack([lower, lower[-1:]]), np.vstack([upper, upper[-1:]])
        lower, upper = np.minimum(lower[0::2], lower[1::2]), np.maximum(upper[0::2], upper[1::2])
        levels.append((lower, upper))
    return levels


def _search_boxes(points, who, vertices, boxes, distance, best) -> None:
    """Update distance[who] and best[who] (the nearest found so far, in place) from the
    segments whose boxes the search keeps; halves `who` if the pairs outgrow PAIRS_AT_ONCE."""
    point, box = who, np.zeros(len(who), dtype=np.intp)
    for level in range(len(boxes) - 2, -1, -1):
        lower, upper = boxes[level]
        point, box = np.repeat(point, 2), (2 * box[:, None] + np.arange(2)).ravel()
        inside = box < len(lower)
        point, box = point[inside], box[inside]
        p = points[point]
        gap = np.maximum(np.maximum(lower[box] - p, p - upper[box]), 0.0)
        near = np.sqrt(np.einsum("ij,ij->i", gap, gap)) < distance[point] - NEAREST_TOLERANCE
        point, box = point[near], box[near]
        if len(point) > PAIRS_AT_ONCE and len(who) > 1:
            for part in np.array_split(who, 2):
                _search_boxes(points, part, vertices, boxes, distance, best)
            return
    p, a = points[point], vertices[box]  # the boxes of level 0 are the segments themselves
    ab = vertices[box + 1] - a
    u = np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab)
    foot = a + np.clip(u, 0.0, 1.0)[:, None] * ab
    d = np.linalg.norm(p - foot, axis=1)
    order = np.lexsort((d, point))  # by point, nearest first
    first = order[np.r_[True, point[order][1:] != point[order][:-1]]] if len(order) else order
    closer = d[first] < distance[point[first]]
    distance[point[first][closer]] = d[first][closer]
    best[point[first][closer]] = foot[first][closer]


def _axis_stats(d: np.ndarray, scale: float, names) -> dict:
    return {
        "max": {n: float(np.abs(d[:, i]).max() * scale) for i, n in enumerate(names)},
        "rms": {n: float(np.sqrt(np.mean(d[:, i] ** 2)) * scale) for i, n in enumerate(names)},
    }


def compare(sim: Simulated, meas: Measurement, offset: Optional[float] = None) -> tuple[dict, dict]:
    """The comparison (JSON-ready summary) and its per-sample columns. offset [s]: added to the
    measured times (None: found by aligning the motion onsets)."""
    meas = checked_measurement(meas)
    how = "given"
    if offset is None:
        offset, how = time_offset(sim, meas)
    t = meas.t + offset
    inside = (t >= sim.t[0]) & (t <= sim.t[-1])
    if inside.sum() < 2:
        raise ServoarmError(
            f"the measurement ({meas.t[0]:.4g} to {meas.t[-1]:.4g} s, shifted by {offset:.4g} s) "
            f"does not overlap the simulated run ({sim.t[0]:.4g} to {sim.t[-1]:.4g} s)"
        )
    cols = {"t_measured_s": meas.t[inside], "t_s": t[inside]}
    out = {
        "time_offset_s": offset,
        "time_alignment": how,
        "samples_compared": int(inside.sum()),
        "samples_outside_the_run": int((~inside).sum()),
        "run_error": sim.error,
    }
    equal = {}
    if meas.position is not None:
        p = meas.position[inside]
        d = p - interpolate_columns(t[inside], sim.t, sim.position)
        equal["tcp_position_mm"] = {
            **_axis_stats(d, 1e3, "xyz"),
            "max_distance": float(np.linalg.norm(d, axis=1).max() * 1e3),
        }
        # In space: all measured points (timing does not matter), against the whole simulated path.
        nearest = nearest_on_path(meas.position, sim.position)
        s = meas.position - nearest
        out["spatial"] = {
            "tcp_position_mm": {
                **_axis_stats(s, 1e3, "xyz"),
                "max_distance": float(np.linalg.norm(s, axis=1).max() * 1e3),
            },
            "samples": int(len(s)),
        }
        for i, n in enumerate("xyz"):
            cols[f"d{n}_equal_time_m"] = d[:, i]
            cols[f"d{n}_spatial_m"] = s[inside, i]
        cols["distance_to_path_m"] = np.linalg.norm(s[inside], axis=1)
    if meas.rotation is not None:
        from scipy.spatial.transform import Rotation, Slerp

        simulated = Slerp(sim.t, Rotation.from_matrix(sim.rotation))(t[inside]).as_matrix()
        turn = rotation_angle(simulated, meas.rotation[inside])
        equal["tcp_orientation_deg"] = {
            "max": float(np.degrees(turn.max())),
            "rms": float(np.degrees(np.sqrt(np.mean(turn**2)))),
        }
        cols["orientation_deviation_rad"] = turn
    for key, name, values, scale in (
        ("joints_rad", "q", meas.joints, 1.0),
        ("motor_torque_Nm", "motor_torque", meas.motor_torque, 1.0),
    ):
        if values is None:
            continue
        simulated = sim.joints if name == "q" else sim.motor_torque
        d = values[inside] - interpolate_columns(t[inside], sim.t, simulated)
        equal[key] = _axis_stats(d, scale, [str(j) for j in range(1, 7)])
        for j in range(6):
            cols[f"d{name}{j + 1}_{'rad' if name == 'q' else 'Nm'}"] = d[:, j]
    out["equal_times"] = equal
    return out, cols


def write_comparison(result_dir, measured_csv, out, offset: Optional[float] = None) -> dict:
    """Compare, and write comparison.csv, comparison.png (with TCP positions) and, last,
    compare.json into `out`, after removing those of an earlier comparison there."""
    from ..io.files import (
        json_text,
        output_folder,
        remove_files,
        save_figure,
        spare_inputs,
        write_table,
        write_text_atomically,
    )

    sim = read_result(result_dir)
    meas = read_measurement(measured_csv, sim.angle_set, sim.load_robot)
    summary, cols = compare(sim, meas, offset)
    summary = {"result": str(result_dir), "measured": str(measured_csv), **summary}
    folder = output_folder(out)
    spare_inputs(folder, COMPARISON_FILES, [measured_csv, *Path(result_dir).iterdir()])
    remove_files(folder, COMPARISON_FILES)
    write_table(cols, folder / "comparison.csv")
    if meas.position is not None:
        save_figure(comparison_figure(sim, meas, summary["time_offset_s"], cols), folder / "comparison.png")
    write_text_atomically(folder / "compare.json", json_text(summary))
    return summary


def comparison_figure(sim: Simulated, meas: Measurement, offset: float, cols: dict):
    """Simulated and measured x, y, z over time, and the two deviations [mm] over time."""
    from ..io.figures import new_figure

    fig, ax = new_figure(4, 1, figsize=(9, 9), sharex=True)
    for i, n in enumerate("xyz"):
        ax[i].plot(sim.t, sim.position[:, i] * 1e3, label="simulated")
        ax[i].plot(meas.t + offset, meas.position[:, i] * 1e3, "--", label="measured")
        ax[i].set_ylabel(f"{n} [mm]")
        ax[i].grid(alpha=0.3)
    ax[0].legend(loc="upper left")  # "best" scans every point: minutes for 10^6
    for n in "xyz":
        ax[3].plot(cols["t_s"], cols[f"d{n}_equal_time_m"] * 1e3, label=f"{n} at equal times")
    ax[3].plot(cols["t_s"], cols["distance_to_path_m"] * 1e3, "k", lw=2, label="distance to the simulated path")
    ax[3].set_ylabel("measured - simulated [mm]")
    ax[3].set_xlabel("t (simulation clock) [s]")
    ax[3].legend(fontsize=8, loc="upper left")
    ax[3].grid(alpha=0.3)
    ax[0].set_title("measured against simulated TCP: at equal times, and in space")
    return fig
