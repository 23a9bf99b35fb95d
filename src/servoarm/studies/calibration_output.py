"""The files of a calibration: the calibrated robot file, summary.json and report.html."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from ..io.columnmap import load_recording
from ..io.files import json_text, output_folder, write_text_atomically
from ..io.report import html_table, write_report
from ..model.robot import Robot
from ..model.robotfile import parse_robot_spec
from .calibration import Calibration, CalibrationOptions, calibrate, error_stats, measured_poses, position_errors

RIGID_COMPLIANCE = 1e-8  # [rad/Nm]: a stiffness above 1e8 Nm/rad is no measurable deflection
UNIT = {
    "a": "m",
    "d": "m",
    "alpha": "rad",
    "theta": "rad",
    "x": "m",
    "y": "m",
    "z": "m",
    "rx": "rad",
    "ry": "rad",
    "rz": "rad",
    "compliance": "rad/Nm",
}


def _unit(name: str) -> str:
    key = name.split(".")[-1].rstrip("0123456789")
    return UNIT[key]


def _frame_spec(t: np.ndarray) -> dict:
    x, y, z, w = Rotation.from_matrix(t[:3, :3]).as_quat().tolist()
    return {"position": t[:3, 3].tolist(), "rotation": {"quaternion_wxyz": [w, x, y, z]}}


def calibrated_robot_data(
    robot: Robot,
    dh: np.ndarray,
    base: np.ndarray,
    tool: np.ndarray,
    stiffness=None,
    sources: dict | None = None,
    name: str | None = None,
) -> dict:
    """A robot file (as a dict, metres and radians) of `robot` with new DH rows (6, 4), base and
    tool (4, 4) and, where `stiffness` (6,) [Nm/rad] is finite, an elasticity block per drive.
    Joint limits, speeds, the controller mapping and the dynamics are the robot's."""
    data = robot.spec.model_dump(exclude_none=True)
    data["name"] = name or data["name"]
    data["units"] = {"length": "m", "angle": "rad"}
    data["kinematics"] = {
        "dh": [dict(zip(("a", "d", "alpha", "theta_offset"), row)) for row in np.asarray(dh).tolist()]
    }
    if robot.structure:
        data["kinematics"]["structure"] = robot.structure
    data["controller_joints"] = {
        "sign": robot.controller_sign.astype(int).tolist(),
        "offset": robot.controller_offset.tolist(),
    }
    for j, joint in enumerate(data["joints"]):
        joint.pop("position_controller", None)
        joint["position_dh"] = [float(robot.lower[j]), float(robot.upper[j])]
        joint["velocity"], joint["acceleration"] = float(robot.velocity[j]), float(robot.acceleration[j])
        if robot.jerk is not None:
            joint["jerk"] = float(robot.jerk[j])
    data["base"], data["tool"] = _frame_spec(base), _frame_spec(tool)
    if stiffness is not None and "dynamics" in data:
        for drive, c in zip(data["dynamics"]["drives"], stiffness):
            if np.isfinite(c):
                drive["elasticity"] = {**drive.get("elasticity", {}), "stiffness": float(c)}
    data["sources"] = {**data.get("sources", {}), **(sources or {})}
    return data


def robot_yaml(data: dict, header: str) -> str:
    """YAML text of a robot file dict, with a comment header."""
    return "".join(f"# {line}\n" for line in header.splitlines()) + yaml.safe_dump(data, sort_keys=False, width=120)


def calibrated_robot(calibration: Calibration, sources: dict, name: str) -> tuple[Robot, str]:
    """The calibrated robot (its world frame is the first setup's measurement frame, its tool the
    target) and its robot-file text."""
    model, fit = calibration.model, calibration.calibrated
    dh, base, tool, compliance = model.unpack(fit.x, 0)
    stiffness = None
    if model.options.compliance:
        # A compliance at its bound 0 (or below RIGID_COMPLIANCE) leaves the joint rigid.
        elastic = compliance > RIGID_COMPLIANCE
        stiffness = np.where(elastic, 1.0 / np.where(elastic, compliance, 1.0), np.inf)
    data = calibrated_robot_data(model.robot, dh, base, tool, stiffness, sources, name)
    if "dynamics" in data:
        # The fit took gravity along the robot's own vertical; the world frame is now the tracker's.
        data["dynamics"]["gravity"] = (base[:3, :3] @ np.asarray(model.robot.dynamics.gravity)).tolist()
    if model.options.payload_mass is not None and "dynamics" in data:
        data["dynamics"]["payload"] = {"mass": model.options.payload_mass, "com": model.payload_position.tolist()}
    header = (
        f"{name}: {model.robot.name} calibrated by servoarm calibrate.\n"
        "World frame = the measurement frame of the first data file; tool = the measured target.\n"
        + (
            "Positions only: the tool's orientation is the flange's (not fitted).\n"
            if not model.options.full_pose
            else ""
        )
    )
    text = robot_yaml(data, header)
    return Robot(parse_robot_spec(text, name), name), text


def summary(calibration: Calibration, files: list[str]) -> dict:
    """The summary.json content: errors before and after, parameters with sigma, what was fixed."""
    model, nom, cal = calibration.model, calibration.nominal, calibration.calibrated
    fitted = []
    for k, s in enumerate(model.setups):
        fitted.append(
            {
                "source": files[k],
                "before": error_stats(position_errors(model, nom.x, k)),
                "after": error_stats(position_errors(model, cal.x, k)),
            }
        )
    params = [
        {
            "name": n,
            "unit": _unit(n),
            "value": float(cal.x[i]),
            "correction": float(cal.x[i] - model.x0[i]) if not n.startswith("frame") else None,
            "sigma": float(cal.sigma[i]) if cal.free[i] else None,
            "fitted": bool(cal.free[i]),
        }
        for i, n in enumerate(model.names)
    ]
    o = model.options
    return {
        "robot": model.robot.name,
        "fit": "full pose" if o.full_pose else "positions only",
        "compliance": o.compliance,
        "payload_mass_kg": o.payload_mass,
        "free_parameters": int(cal.free.sum()),
        "condition_number": cal.condition,
        "robust_loss": {
            "kind": "soft_l1",
            "scale": cal.robust_scale,
            "note": "in units of the weighted residual (1 = one stated standard deviation)",
        },
        "weights": {"position_floor_m": o.position_floor, "rotation_floor_rad": o.rotation_floor},
        "fitted": fitted,
        "validation": calibration.validation,
        "fixed": [{"name": n, "why": why} for n, why in cal.fixed.items()],
        "parameters": params,
        "note": (
            "'before' is the nominal robot with only the measurement frames and the target fitted; "
            "'after' the calibration. DH parameters: corrections to the nominal rows; theta = encoder offset."
        ),
    }


def _histogram(errors: dict[str, np.ndarray], title: str) -> dict:
    traces = [
        {"type": "histogram", "name": name, "x": (e * 1e3).tolist(), "opacity": 0.6, "nbinsx": 60}
        for name, e in errors.items()
    ]
    return {
        "data": traces,
        "layout": {
            "title": {"text": title},
            "barmode": "overlay",
            "height": 380,
            "xaxis": {"title": {"text": "position error [mm]"}},
            "yaxis": {"title": {"text": "poses"}},
        },
    }


def _vectors(position: np.ndarray, error: np.ndarray, title: str, scale: float = 100.0) -> dict:
    """Error vectors (n, 3) [m] drawn from the measured positions (n, 3) [m], `scale` times enlarged."""
    k = max(1, len(position) // 1500)
    p, e = position[::k], error[::k]
    lines = np.full((len(p) * 3, 3), np.nan)
    lines[0::3], lines[1::3] = p, p + scale * e
    size = np.linalg.norm(e, axis=1) * 1e3
    seg = {
        "type": "scatter3d",
        "mode": "lines",
        "name": f"error x {scale:g}",
        "x": [None if np.isnan(v) else v for v in lines[:, 0]],
        "y": [None if np.isnan(v) else v for v in lines[:, 1]],
        "z": [None if np.isnan(v) else v for v in lines[:, 2]],
        "line": {"width": 3, "color": "#c0392b"},
    }
    pts = {
        "type": "scatter3d",
        "mode": "markers",
        "name": "measured position",
        "x": p[:, 0].tolist(),
        "y": p[:, 1].tolist(),
        "z": p[:, 2].tolist(),
        "marker": {"size": 2, "color": size.tolist(), "colorscale": "Viridis", "colorbar": {"title": {"text": "mm"}}},
    }
    return {
        "data": [pts, seg],
        "layout": {
            "title": {"text": title},
            "height": 600,
            "scene": {
                "aspectmode": "data",
                "xaxis": {"title": {"text": "x [m]"}},
                "yaxis": {"title": {"text": "y [m]"}},
                "zaxis": {"title": {"text": "z [m]"}},
            },
        },
    }


def write_report_page(calibration: Calibration, s: dict, path: Path) -> None:
    """report.html: error tables, histograms before and after, error vectors over the workspace."""
    model, nom, cal = calibration.model, calibration.nominal, calibration.calibrated
    rows = [
        [
            f["source"],
            "fitted",
            f["before"]["rows"],
            f["before"]["mean_mm"],
            f["after"]["mean_mm"],
            f["before"]["rms_mm"],
            f["after"]["rms_mm"],
            f["before"]["max_mm"],
            f["after"]["max_mm"],
        ]
        for f in s["fitted"]
    ]
    rows += [
        [
            v["source"],
            f"validation (frame {v['frame']})",
            v["before"]["rows"],
            v["before"]["mean_mm"],
            v["after"]["mean_mm"],
            v["before"]["rms_mm"],
            v["after"]["rms_mm"],
            v["before"]["max_mm"],
            v["after"]["max_mm"],
        ]
        for v in s["validation"]
    ]
    errors = html_table(
        [
            "data",
            "rows",
            "poses",
            "mean before [mm]",
            "mean after",
            "RMS before",
            "RMS after",
            "max before",
            "max after",
        ],
        rows,
    )
    params = html_table(
        ["parameter", "unit", "value", "correction", "sigma"],
        [[p["name"], p["unit"], p["value"], p["correction"], p["sigma"]] for p in s["parameters"] if p["fitted"]],
    )
    fixed = html_table(["parameter", "why fixed"], [[f["name"], f["why"]] for f in s["fixed"]])
    intro = (
        f"<p>{html.escape(model.robot.name)}, {html.escape(s['fit'])}"
        f"{', with joint compliance' if s['compliance'] else ''}: {s['free_parameters']} free parameters, "
        f"condition number {s['condition_number']:.4g}.</p>"
    )
    figures = {}
    for k, setup in enumerate(model.setups):
        before, after = position_errors(model, nom.x, k), position_errors(model, cal.x, k)
        figures[f"hist{k}"] = _histogram(
            {"nominal (frames fitted)": before, "calibrated": after},
            f"{Path(s['fitted'][k]['source']).name}: position errors",
        )
        vec = model.predict(cal.x, k)[:, :3, 3] - setup.position
        figures[f"vec{k}"] = _vectors(
            setup.position,
            vec,
            f"{Path(s['fitted'][k]['source']).name}: calibrated model's error vectors (measurement frame)",
        )
    write_report(
        path,
        f"Calibration of {model.robot.name}",
        [("Position errors", intro + errors), ("Fitted parameters", params), ("Fixed parameters", fixed)],
        figures,
    )


def run_calibration(
    robot_name: str,
    data_files: list[str],
    columns: str,
    out,
    validate: list[str] = (),
    options: CalibrationOptions = CalibrationOptions(),
    refit_frame: bool = False,
    pose: str | None = None,
) -> dict:
    """Read the data through the column map, calibrate, validate and write into `out`:
    ``<robot>-calibrated.yaml``, summary.json and report.html. Returns the summary."""
    robot = Robot.load(robot_name)
    folder = output_folder(out)
    setups = [measured_poses(load_recording(f, columns), pose) for f in data_files]
    calibration = calibrate(robot, setups, options)
    for f in validate:
        calibration.validate(measured_poses(load_recording(f, columns), pose), refit_frame)
    s = summary(calibration, list(data_files))
    name = f"{robot.name}-calibrated"
    sources = {
        "kinematics": f"calibrated by servoarm calibrate from {', '.join(Path(f).name for f in data_files)} "
        f"(column map {Path(columns).name}); nominal: {robot.source}",
        "base": f"the measurement frame of {Path(data_files[0]).name}",
        "tool": "the measured target" + ("" if options.full_pose else " (position only)"),
    }
    if options.compliance:
        sources["dynamics.drives.elasticity"] = "joint stiffness fitted by servoarm calibrate (gravity deflection)"
    _, text = calibrated_robot(calibration, sources, name)
    s["robot_file"] = f"{name}.yaml"
    write_text_atomically(folder / f"{name}.yaml", text)
    write_text_atomically(folder / "summary.json", json_text(s))
    write_report_page(calibration, s, folder / "report.html")
    return s
