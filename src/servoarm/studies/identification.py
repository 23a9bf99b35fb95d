"""The identification study: measured files in, an identified robot file, summary.json and
report.html out; and the torques a robot file predicts along a measured motion.

The parts: ``servoarm.io.signals`` prepares the measurements (zero-phase low-pass,
differentiation, decimation, standstill), ``servoarm.model.regressor`` builds the linear model
(Pinocchio's joint torque regressor with rotor inertia, friction, balancer and payload) and its
base parameters, ``servoarm.studies.estimation`` solves it (OLS, WLS, physically consistent),
``servoarm.studies.excitation`` designs excitation trajectories. See docs/identification.md.
"""

from __future__ import annotations

import datetime
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from ..io.columnmap import read_column_map, read_recording
from ..io.errors import ServoarmError
from ..io.files import (
    json_text,
    output_folder,
    remove_files,
    spare_inputs,
    write_table,
    write_text_atomically,
)
from ..io.signals import Samples, SignalOptions, prepare
from ..io.yamlfiles import load_yaml, read_text_file
from ..model.regressor import BODIES, TorqueModel, base_parameters, body_from_parameters
from ..model.robot import Robot, bundled_robot_files
from ..model.robotfile import parse_robot_spec
from ..twin.replay import fit_errors
from .estimation import Estimate, estimate, stack

OUTPUTS = ("summary.json", "report.html")


@dataclass(frozen=True)
class Fit:
    """An identification: the model, its base parameters, the estimate, the prepared samples of
    the fitted and validation files, and per-axis metrics on each."""

    model: TorqueModel
    base: object
    estimate: Estimate
    fitted: list[Samples]
    validation: list[Samples]

    def predict(self, samples: Samples, theta=None) -> np.ndarray:
        """Motor torques (n, 6) [Nm] along prepared samples."""
        Y, known = self.model.regressor(samples.q, samples.qd, samples.qdd)
        return Y @ (self.estimate.theta if theta is None else theta) + known


def metrics(measured: np.ndarray, predicted: np.ndarray, moving: np.ndarray) -> dict:
    """Per axis on its moving samples: RMSE [Nm], NRMSE (RMSE over the measured range), R² and
    the number of samples (:func:`servoarm.twin.replay.fit_errors`)."""
    out = {"rmse_Nm": [], "nrmse": [], "r2": [], "samples": []}
    for i in range(6):
        rows = moving[:, i]
        e = fit_errors(predicted[rows, i : i + 1], measured[rows, i : i + 1])
        for key, name in (("rmse_Nm", "rmse"), ("nrmse", "nrmse"), ("r2", "r2")):
            out[key].append(float(e[name][0]))
        out["samples"].append(int(rows.sum()))
    return out


def load_samples(paths, columns_path, gear, options: SignalOptions, need_torque=True) -> list[Samples]:
    spec = read_column_map(columns_path)
    return [prepare(read_recording(p, spec, gear, str(columns_path)), gear, options, need_torque) for p in paths]


def identify(
    robot: Robot,
    data,
    columns_path,
    validate=(),
    method: str = "physical",
    options: SignalOptions = SignalOptions(),
    stribeck: bool = False,
) -> Fit:
    """Identify the dynamic parameters of `robot` from the measured files `data` (read through
    the column map `columns_path`), validated on the files `validate`.

    Parameters
    ----------
    robot : Robot
        With a dynamics block: the prior, the structure (friction terms, balancer) and link 6.
    data, validate : list of paths
        CSV or Parquet files with joint angles and motor (or joint) torques.
    columns_path : path
        The column map of all files.
    method : str
        ``ols``, ``wls`` or ``physical`` (see :mod:`.estimate`).
    options : SignalOptions
        Filtering, differentiation, decimation, standstill.
    stribeck : bool
        Identify a Stribeck amplitude per axis too.

    Returns
    -------
    Fit
    """
    from threadpoolctl import threadpool_limits

    model = TorqueModel(robot, stribeck)
    fitted = load_samples(data, columns_path, model.gear, options)
    # Validation files are compared sample by sample: no decimation.
    full = SignalOptions(options.cutoff_hz, options.encoder, 1, options.standstill_speed)
    validation = load_samples(validate, columns_path, model.gear, full)
    # One BLAS thread: the matrices are a few thousand rows by 91 columns, where more threads only
    # add overhead, and on a busy machine they make it many times slower.
    with threadpool_limits(limits=1, user_api="blas"):
        base = base_parameters(model)
        est = estimate(stack(model, fitted), model, base, method)
    return Fit(model, base, est, fitted, validation)


def _physical(fit: Fit) -> list[str]:
    """Why the estimate's bodies cannot go into a robot file (empty if they can)."""
    problems = []
    for b, name in enumerate(BODIES):
        body = body_from_parameters(fit.estimate.theta[10 * b : 10 * b + 10])
        moments = np.linalg.eigvalsh(body.inertia)
        if body.mass <= 0 or moments.min() < -1e-9 * max(1.0, abs(moments).max()):
            problems.append(
                f"{name}: mass {body.mass:.4g} kg, principal moments {np.round(moments, 4).tolist()} kg m^2"
            )
    return problems


def identified_robot_text(robot: Robot, fit: Fit, sources: str) -> str:
    """The robot file of `robot` with its dynamics replaced by the estimate (links 1-5, payload,
    rotor inertias, friction, balancer), `sources` saying where they come from."""
    text = read_text_file(robot.source, "robot")
    data = load_yaml(text, robot.source)
    dyn = data["dynamics"]
    theta = fit.estimate.theta
    for b in range(6):
        body = body_from_parameters(theta[10 * b : 10 * b + 10])
        i = body.inertia
        entry = {
            "mass": float(body.mass),
            "com": [float(x) for x in body.com],
            "inertia": {
                "ixx": float(i[0, 0]),
                "iyy": float(i[1, 1]),
                "izz": float(i[2, 2]),
                "ixy": float(i[0, 1]),
                "ixz": float(i[0, 2]),
                "iyz": float(i[1, 2]),
            },
        }
        if b < 5:
            dyn["links"][b] = entry
        else:
            dyn["payload"] = entry
    model = fit.model
    for k, p in enumerate(model.parameters[60:], start=60):
        head, kind = p.name.split(".")
        value = float(theta[k])
        if head == "balancer":
            balancer = dyn["balancer"]
            key = "gas_mass" if model.balancer.kind == "gas" else "stiffness"
            balancer[key] = float(getattr(model.balancer, key) * value)
            continue
        drive = dyn["drives"][int(head.removeprefix("axis")) - 1]
        if kind == "rotor_inertia":
            drive["rotor_inertia"] = value
        else:
            drive.setdefault("friction", {})[kind] = value
    data["sources"] = {
        key: value
        for key, value in (data.get("sources") or {}).items()
        if not key.startswith(
            (
                "dynamics.links",
                "dynamics.payload",
                "dynamics.drives.friction",
                "dynamics.drives.rotor_inertia",
                "dynamics.balancer",
            )
        )
    }
    data["sources"]["dynamics.identified"] = sources
    data["name"] = f"{robot.name}-identified"
    out = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120, allow_unicode=True)
    parse_robot_spec(out, "identified robot")  # it must load as it is written
    return (
        f"# {data['name']}: dynamics identified by servoarm (links 1-5, payload, rotor inertias,\n"
        f"# friction, balancer); everything else as in {_origin(robot)}.\n" + out
    )


def _is_bundled(robot: Robot) -> bool:
    return Path(robot.source).resolve() in {Path(p).resolve() for p in bundled_robot_files().values()}


def _origin(robot: Robot) -> str:
    """A bundled robot by its name (not the path inside an installation), else its file."""
    return f"the bundled robot {robot.name}" if _is_bundled(robot) else str(robot.source)


def summary(robot: Robot, fit: Fit, data, validate, columns_path, method: str, options: SignalOptions) -> dict:
    """summary.json: inputs, condition number, base parameters, every parameter with sigma, and
    per-axis RMSE, NRMSE and R² on the fitted and validation files."""
    est, model = fit.estimate, fit.model
    beta_names = fit.base.describe(model.parameters)
    parameters = []
    for k, p in enumerate(model.parameters):
        sigma = None if est.theta_sigma is None else float(est.theta_sigma[k])
        parameters.append(
            {
                "name": p.name,
                "unit": p.unit,
                "meaning": p.meaning,
                "value": float(est.theta[k]),
                "sigma": sigma,
                "prior": float(model.prior[k]),
            }
        )
    if est.theta_sigma is None:  # OLS/WLS: sigma of a parameter that is a base parameter by itself
        for j, col in enumerate(fit.base.independent):
            if not np.any(fit.base.K[j]):
                parameters[col]["sigma"] = float(est.beta_sigma[j])

    def on(samples_list, files):
        return [
            {"file": str(f), **metrics(s.torque_raw, fit.predict(s), s.moving)} for s, f in zip(samples_list, files)
        ]

    return {
        "robot": robot.name,
        "robot_file": robot.source,
        "method": method,
        "data": [str(p) for p in data],
        "validation_data": [str(p) for p in validate],
        "columns": str(columns_path),
        "signals": asdict(options),
        "condition_number": est.condition_number,
        "base_parameters": [
            {"grouping": g, "value": float(v), "sigma": float(s)}
            for g, v, s in zip(beta_names, est.beta, est.beta_sigma)
        ],
        "structurally_unidentifiable": [model.parameters[k].name for k in fit.base.unseen],
        "parameters": parameters,
        "fit": on(fit.fitted, data),
        "validation": on(fit.validation, validate),
        "notes": est.notes,
        "metrics_on": "raw measured motor torques, samples outside standstill per axis",
    }


def _report(path, robot: Robot, fit: Fit, s: dict) -> None:
    from ..io.report import html_table, time_figure, write_report

    rows = [
        [name, f["file"], *[round(x, 4) for x in f["rmse_Nm"]]]
        for name, group in (("fit", s["fit"]), ("validation", s["validation"]))
        for f in group
    ]
    sections = [
        (
            "Torque prediction, RMSE per axis [Nm]",
            html_table(["data", "file", *[f"axis {i}" for i in range(1, 7)]], rows),
        ),
        (
            "Base parameters",
            f"<p>condition number {s['condition_number']:.4g}</p>"
            + html_table(
                ["base parameter", "value", "σ"],
                [[b["grouping"], b["value"], b["sigma"]] for b in s["base_parameters"]],
            ),
        ),
        (
            "Parameters",
            html_table(
                ["parameter", "unit", "prior", "identified", "σ"],
                [[p["name"], p["unit"], p["prior"], p["value"], p["sigma"]] for p in s["parameters"]],
            ),
        ),
    ]
    figures = {}
    for label, group, files in (("fit", fit.fitted, s["fit"]), ("validation", fit.validation, s["validation"])):
        for n, (samples, f) in enumerate(zip(group, files)):
            predicted = fit.predict(samples)
            for i in range(6):
                figures[f"{label}{n}-axis{i + 1}"] = time_figure(
                    samples.t,
                    [
                        ("measured", samples.torque_raw[:, i], "solid"),
                        ("predicted", predicted[:, i], "dash"),
                        ("residual", samples.torque_raw[:, i] - predicted[:, i], "dot"),
                    ],
                    "motor torque [Nm]",
                    f"{label}: {Path(f['file']).name}, axis {i + 1}",
                )
    write_report(path, f"Identification of {robot.name}", sections, figures)


def run_identify(
    robot_name,
    data,
    columns_path,
    out,
    validate=(),
    method="physical",
    options: SignalOptions = SignalOptions(),
    stribeck=False,
) -> dict:
    """`servoarm identify`: writes DIR/<robot>-identified.yaml, summary.json and report.html."""
    robot = Robot.load(robot_name)
    folder = output_folder(out)
    robot_file = folder / f"{robot.name}-identified.yaml"
    spare_inputs(folder, (*OUTPUTS, robot_file.name), [robot.source, columns_path, *data, *validate])
    remove_files(folder, (*OUTPUTS, robot_file.name))
    fit = identify(robot, data, columns_path, validate, method, options, stribeck)
    s = summary(robot, fit, data, validate, columns_path, method, options)
    problems = _physical(fit)
    if problems:
        s["identified_robot_file"] = None
        s["notes"].append(
            "no robot file written: the estimate is not physically consistent ("
            + "; ".join(problems)
            + "); use --method physical"
        )
    else:
        when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
        sources = (
            f"servoarm identify --method {method} ({when}) from {', '.join(Path(p).name for p in data)} "
            f"through the column map {Path(columns_path).name}, prior {_origin(robot)}"
        )
        write_text_atomically(robot_file, identified_robot_text(robot, fit, sources))
        s["identified_robot_file"] = str(robot_file)
    _report(folder / "report.html", robot, fit, s)
    write_text_atomically(folder / "summary.json", json_text(s))
    return s


def predict_torque(robot: Robot, data, columns_path, options: SignalOptions = SignalOptions()) -> dict:
    """Motor and joint torques [Nm] that `robot` predicts along the measured motion of `data`
    (its angle columns only): columns t_s, torque_motor_1_Nm ... torque_joint_6_Nm."""
    model = TorqueModel(robot)
    full = SignalOptions(options.cutoff_hz, options.encoder, 1, options.standstill_speed)
    samples = load_samples([data], columns_path, model.gear, full, need_torque=False)[0]
    Y, known = model.regressor(samples.q, samples.qd, samples.qdd)
    motor = Y @ model.prior + known
    joint = model.joint_part(Y, known, model.prior)
    columns = {"t_s": samples.t}
    columns.update({f"torque_motor_{i + 1}_Nm": motor[:, i] for i in range(6)})
    columns.update({f"torque_joint_{i + 1}_Nm": joint[:, i] for i in range(6)})
    return columns


def run_predict_torque(robot_name, data, columns_path, out, options: SignalOptions = SignalOptions()) -> int:
    """`servoarm predict-torque`: writes the CSV `out`; returns the number of rows."""
    robot = Robot.load(robot_name)
    if not str(out).endswith(".csv"):
        raise ServoarmError(f"--out {out}: the predicted torques are written as CSV (a name ending in .csv)")
    spare_inputs(Path(out).parent, [Path(out).name], [robot.source, columns_path, data])
    columns = predict_torque(robot, data, columns_path, options)
    write_table(columns, csv_path=out)
    return len(columns["t_s"])


EXCITE_OUTPUTS = ("excitation.csv", "excitation-path.csv", "excitation-job.yaml", "excitation.json")


def run_excite(robot_name, out, harmonics: int = 5, period: float = 10.0) -> dict:
    """`servoarm excite`: an excitation trajectory as joint targets (excitation.csv, every T_Ax),
    as a timed TCP path with a job that runs it through the twin (excitation-path.csv,
    excitation-job.yaml) and its coefficients (excitation.json)."""
    from ..kinematics.poses import angles_from_rotation
    from .excitation import design_excitation

    robot = Robot.load(robot_name)
    folder = output_folder(out)
    spare_inputs(folder, EXCITE_OUTPUTS, [robot.source])
    remove_files(folder, EXCITE_OUTPUTS)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):  # as in identify: small matrices
        ex = design_excitation(robot, harmonics, period)
    dt = robot.require_dynamics().sample_times.position
    t = np.arange(int(round(period / dt)) + 1) * dt
    q, qd, qdd = ex.sample(t)
    columns = {"t_s": t}
    for name, values, unit in (("q", q, "rad"), ("qd", qd, "rad_s"), ("qdd", qdd, "rad_s2")):
        columns.update({f"{name}{i + 1}_{unit}": values[:, i] for i in range(6)})
    write_table(columns, csv_path=folder / "excitation.csv")
    tcp = robot.fk_batch(q)
    angles = angles_from_rotation(tcp[:, :3, :3], "paper")
    path = {
        "t_s": t,
        "x_m": tcp[:, 0, 3],
        "y_m": tcp[:, 1, 3],
        "z_m": tcp[:, 2, 3],
        "a_rad": angles[:, 0],
        "b_rad": angles[:, 1],
        "c_rad": angles[:, 2],
    }
    write_table(path, csv_path=folder / "excitation-path.csv")
    # Does the twin's IK, following the path from the start joints, give the designed joints back?
    tracked, note = None, None
    if robot.analytic:
        q_ik, _, _, solved = robot.ik_track(tcp, q[0], max_step=0.1)
        off = np.abs(q_ik[:solved] - q[:solved]).max(axis=1) > 1e-6
        tracked = bool(solved == len(q) and not off.any())
        if not tracked:
            first = int(np.argmax(off)) if off.any() else solved
            note = (
                f"along the TCP path the IK leaves the designed joints at t = {t[first]:.3f} s (a singularity or "
                "another branch): excitation-job.yaml runs another motion; use the joint targets in excitation.csv"
            )
    source = robot.name if _is_bundled(robot) else str(Path(robot.source).resolve())
    # The simulator's explicit friction step needs h * slope / rotor inertia <= 1 (h = T_Ai / substeps).
    dyn = robot.dynamics
    slopes = [
        d.friction.viscous
        + (d.friction.coulomb + d.friction.stribeck) / d.friction.smoothing_speed
        + d.friction.second_coulomb / d.friction.second_smoothing_speed
        for d in dyn.spec.drives
    ]
    substeps = max(
        [1]
        + [
            int(np.ceil(dyn.sample_times.current * slope / d.rotor_inertia))
            for slope, d in zip(slopes, dyn.spec.drives)
            if d.rotor_inertia > 0
        ]
    )
    job = {
        "format": "servoarm-job/1",
        "name": f"excitation of {robot.name}",
        "robot": source,
        "task": {
            "angle_set": "paper",
            "start": {"joints": [float(x) for x in q[0]], "joints_are": "dh"},
            "moves": [{"type": "path", "csv": "excitation-path.csv"}],
        },
        "simulation": {"velocity_feedforward": 1, "torque_feedforward": 1, "substeps": substeps},
    }
    write_text_atomically(
        folder / "excitation-job.yaml",
        f"# Runs the excitation of {robot.name} through the twin: servoarm run excitation-job.yaml\n"
        + yaml.safe_dump(job, sort_keys=False, default_flow_style=None),
    )
    info = {
        "robot": robot.name,
        "period_s": period,
        "harmonics": harmonics,
        "condition_number": ex.condition_number,
        "start_condition_number": ex.start_condition_number,
        "iterations": ex.iterations,
        "job_follows_the_joints": tracked,
        "note": note,
        "q0_rad": ex.q0.tolist(),
        "a_rad_s": ex.a.tolist(),
        "b_rad_s": ex.b.tolist(),
        "law": "q_i(t) = q0_i + sum_k a_ik/(k w) sin(k w t) - b_ik/(k w) cos(k w t), w = 2 pi / period",
        "peak_speed_rad_s": np.abs(qd).max(axis=0).tolist(),
        "peak_acceleration_rad_s2": np.abs(qdd).max(axis=0).tolist(),
    }
    write_text_atomically(folder / "excitation.json", json_text(info))
    return info
