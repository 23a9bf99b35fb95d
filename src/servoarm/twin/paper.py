"""The paper's results, reproduced: each value computed by servoarm beside the paper's own.

Values from Schleinitz et al., "Modelling of a 6DoF Robot with Integration of a Controller
Structure for Investigating Trajectories and Kinematic Parameters" (section 4).
Poses are [X, Y, Z (m), A, B, C (rad)] in the paper's angle set, R = Rz(C) Ry(B) Rx(A).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..io.errors import ServoarmError
from ..kinematics.poses import Pose, rotation_angle
from ..model.robot import Robot

ROBOT = "comau-nj130"
P0 = np.array([1.37158, 0.0, 1.62, 0.0, 1.5708, 0.0])
P1 = np.array([1.3975, 0.0, 1.3469, 0.0, 1.5708, 0.0])
P2 = np.array([0.0, 1.3975, 1.346, 0.0, 1.5708, 1.5708])
# The configuration of the zero pose (ARM, ELBOW, FLIP); see robot.IKSolution.
P0_CONFIG = (-1, -1, 1)
# Table 4: motor torques [Nm] at the gearbox inputs, holding P0.
TABLE4_SIMULATION = [0.0, -6.0, -5.741, 0.0, -1.572, 0.0]
TABLE4_ROBOT = [0.1, -5.89, -5.94, 0.0, -1.52, 0.02]


def pose_difference(a: np.ndarray, b: Pose) -> dict:
    """Position distance [m] and rotation angle [rad] between pose row `a` (paper set) and `b`."""
    target = Pose.from_xyzabc(a, "paper")
    return {
        "position_m": float(np.linalg.norm(b.position - target.position)),
        "rotation_rad": float(rotation_angle(target.rotation, b.rotation)),
    }


# The paper gives no speed for its P1 -> P2 move; servoarm runs it at this path speed.
PAPER_MOVE_SPEED = 0.5  # m/s
PAPER_DEVIATION_MM = {"x": 0.3, "y": 0.3}
# Table 2 (axis 1) as printed.
TABLE2_AXIS1 = {
    "T_Ei": 3.6e-4,
    "T_En": 0.0012,
    "T_N": 6.1e-4,
    "K_P": 6.3934,
    "T_n": 0.0024,
    "T_Gn": 0.0024,
    "T_x": 0.0096,
    "K_v": 0.5210,
}
# How servoarm runs the move: the consistent tuning with speed and torque feedforward.
PAPER_SIMULATION = {
    "velocity_feedforward": 1.0,
    "torque_feedforward": 1.0,
    "fine_interpolation": True,
    "settle_time": 0.5,
}
# Other ways to run it, to show what each part of the controller does.
PAPER_VARIANTS = {
    "without feedforward (a plain P-PI cascade)": {"velocity_feedforward": 0.0, "torque_feedforward": 0.0},
    "starting from zero torque (the robot first sags)": {"start_from_holding": False},
}


def joints_at(robot: Robot, pose) -> np.ndarray:
    """The DH joints [rad] of a paper pose row [X Y Z A B C] in the configuration of P0."""
    found = robot.ik(Pose.from_xyzabc(pose, "paper")).select(*P0_CONFIG).solutions
    if not found:
        raise ServoarmError(
            f"robot {robot.name}: the paper's pose {list(pose)} has no IK solution in the "
            f"configuration {P0_CONFIG} inside the joint limits"
        )
    return found[0].joints


def paper_job(robot: Robot, preset: str = "consistent", **simulation):
    """The P1 -> P2 LIN as a job: from IK(P1) in the configuration of P0, at PAPER_MOVE_SPEED,
    controllers tuned by `preset`, simulated with PAPER_SIMULATION updated by `simulation`."""
    from .job import Job, JobSpec

    spec = JobSpec.model_validate(
        {
            "format": "servoarm-job/1",
            "name": "paper: LIN P1 -> P2",
            "robot": robot.name,
            "task": {
                "angle_set": "paper",
                "start": {"joints": joints_at(robot, P1).tolist()},
                "limits": {"path_speed": PAPER_MOVE_SPEED},
                "moves": [{"type": "lin", "to": P2.tolist()}],
            },
            "controller": {"preset": preset},
            "simulation": {**PAPER_SIMULATION, **simulation},
        }
    )
    return Job(spec, "paper", robot=robot)


def trajectory_summary(run) -> dict:
    """The paper's Figure 6 quantities of a run of paper_job.

    Parameters
    ----------
    run : servoarm.twin.job.RunResult
        A run of paper_job.

    Returns
    -------
    dict
        JSON-ready: the preset, path speed [m/s] and duration [s], the deviations at equal times
        [mm, deg], the transients at the start and end of the move, the paper's deviation.
    """
    tcp, move = run.summary.tcp, run.summary.moves[0]
    return {
        "preset": run.job.spec.controller.preset,
        "path_speed_m_s": PAPER_MOVE_SPEED,
        "duration_s": float(run.plan.t[-1]),
        "max_deviation_mm": tcp.max_deviation_mm.to_dict(),
        "rms_deviation_mm": tcp.rms_deviation_mm.to_dict(),
        "max_orientation_deviation_deg": tcp.max_orientation_deviation_deg,
        "start": move.start.to_dict(),
        "end": move.end.to_dict(),
        "paper_max_deviation_mm": PAPER_DEVIATION_MM,
    }


def reproduce(robot: Robot | None = None):
    """The paper's results as a JSON-ready dict (SI units, radians; labelled mm and deg where
    the paper uses them), and the run of the P1 -> P2 move (None for a robot without dynamics)."""
    robot = robot or Robot.load(ROBOT)
    fk0 = robot.fk(np.zeros(6))
    result = {
        "robot": robot.name,
        "angle_set": "paper",
        "fk_zero": fk0.xyzabc("paper").tolist(),
        "fk_zero_paper": P0.tolist(),
        "fk_zero_difference": pose_difference(P0, fk0),
    }
    # P0 is printed to 5 digits; its exact value is FK(0), so IK(P0) is taken of that.
    for name, pose in (("p0", fk0.xyzabc("paper")), ("p1", P1), ("p2", P2)):
        found = robot.ik(Pose.from_xyzabc(pose, "paper")).select(*P0_CONFIG).solutions
        if not found:
            result[f"ik_{name}"] = None
            continue
        q = found[0].joints
        result[f"ik_{name}"] = q.tolist()
        result[f"ik_{name}_controller"] = found[0].controller_joints.tolist()
        result[f"ik_{name}_fk_difference"] = pose_difference(pose, robot.fk(q))
    result["ik_p0_paper"] = [0.0] * 6
    run = None
    if robot.dynamics is not None:
        from .job import run_job
        from ..drives.tuning import tuning_report

        result["controller"] = tuning_report(robot, "paper")
        result["holding_torque_p0"] = robot.dynamics.motor_holding_torque(np.zeros(6)).tolist()
        result["holding_torque_p0_paper_simulation"] = TABLE4_SIMULATION
        result["holding_torque_p0_paper_robot"] = TABLE4_ROBOT
        result["table2_axis1_paper"] = TABLE2_AXIS1
        run = run_job(paper_job(robot))
        result["trajectory"] = trajectory_summary(run)
        result["trajectory_variants"] = {
            name: trajectory_summary(run_job(paper_job(robot, **change))) for name, change in PAPER_VARIANTS.items()
        }
    return result, run


@dataclass(frozen=True)
class Table:
    """One table of the paper's results: its heading, column names, rows (floats, ints, text or
    None for no value) and the notes under it; the report shows it as HTML, `servoarm paper` as text."""

    heading: str
    header: list[str]
    rows: list[list]
    notes: list[str] = field(default_factory=list)


def _rounded(values):
    """To 1e-9: FK and IK rounding noise (1e-17) shown as 0."""
    return [None if v is None else round(v, 9) + 0.0 for v in values]


def paper_tables(result: dict) -> list[Table]:
    """The paper's values beside servoarm's, as tables.

    Parameters
    ----------
    result : dict
        What reproduce() returns (the JSON of `servoarm paper --json`).

    Returns
    -------
    list of Table
        FK(0), the IK of P0, P1, P2, and for a robot with dynamics Table 2, Table 4 and the
        P1 -> P2 move.
    """
    deg = 180 / np.pi
    names = ["X [m]", "Y [m]", "Z [m]", "A [rad]", "B [rad]", "C [rad]"]
    d = result["fk_zero_difference"]
    tables = [
        Table(
            "Forward transformation FK(0) (paper: P0)",
            ["", "servoarm", "paper"],
            [[n, *_rounded([a, b])] for n, a, b in zip(names, result["fk_zero"], result["fk_zero_paper"])],
            [
                f"difference {d['position_m'] * 1e3:.4f} mm, {d['rotation_rad'] * deg:.5f} deg "
                "(the paper prints P0 to 5 digits)"
            ],
        )
    ]
    poses = ("p0", "p1", "p2")
    rows = [
        [
            f"theta{j + 1} [deg]",
            *_rounded([None if result[f"ik_{p}"] is None else result[f"ik_{p}"][j] * deg for p in poses]),
            0.0,
        ]
        for j in range(6)
    ]
    notes = []
    for p in poses:
        if result[f"ik_{p}"] is None:
            notes.append(f"IK({p.upper()}): no solution in this configuration")
            continue
        miss = result[f"ik_{p}_fk_difference"]
        controller = ", ".join(f"{v * deg:.4f}" for v in result[f"ik_{p}_controller"])
        notes.append(
            f"IK({p.upper()}): controller joints [{controller}] deg; FK of it misses the pose by "
            f"{miss['position_m']:.1e} m, {miss['rotation_rad']:.1e} rad"
        )
    notes.append(
        "The paper: 'During this movement [P1 to P2], theta_1 must rotate by -90 deg' (the controller's "
        "count; the DH theta1 turns by +90 deg)"
    )
    tables.append(
        Table(
            f"Inverse transformation, configuration ARM, ELBOW, FLIP = {P0_CONFIG} (DH joints)",
            ["", "IK(P0)", "IK(P1)", "IK(P2)", "paper IK(P0)"],
            rows,
            notes,
        )
    )
    if "controller" not in result:
        return tables
    axes = result["controller"]["axes"]
    tables.append(
        Table(
            "Table 2: controller parameters (preset paper; SI units)",
            ["", "paper (axis 1)", *(f"axis {j + 1}" for j in range(6))],
            [[p, TABLE2_AXIS1[p], *(a[p] for a in axes)] for p in TABLE2_AXIS1],
            list(axes[0]["notes"]),
        )
    )
    rows = [
        [j + 1, *_rounded([a, b, c])]
        for j, (a, b, c) in enumerate(
            zip(
                result["holding_torque_p0"],
                result["holding_torque_p0_paper_simulation"],
                result["holding_torque_p0_paper_robot"],
            )
        )
    ]
    tables.append(
        Table(
            "Table 4: motor torques holding P0 [Nm]",
            ["axis", "servoarm", "paper simulation", "real Comau NJ130 2.05"],
            rows,
            [
                "servoarm's gear ratios of axes 2, 3, 5 are calibrated to the paper's simulation column "
                "(see the robot file)."
            ],
        )
    )
    rows = []
    for name, tr in [
        ("servoarm (consistent preset, feedforward)", result["trajectory"]),
        *result["trajectory_variants"].items(),
    ]:
        m = tr["max_deviation_mm"]
        rows.append([name, m["x"], m["y"], m["z"], tr["start"]["peak_deviation_mm"], tr["end"]["overshoot_mm"]])
    p = result["trajectory"]["paper_max_deviation_mm"]
    rows.append(["paper (Figure 6)", p["x"], p["y"], None, None, None])
    tables.append(
        Table(
            f"LIN P1 -> P2 at {PAPER_MOVE_SPEED} m/s (the paper gives no speed): largest deviation of the "
            "actual from the target TCP at equal times",
            ["run", "x [mm]", "y [mm]", "z [mm]", "start: peak deviation [mm]", "end: overshoot [mm]"],
            rows,
            [
                f"the move takes {result['trajectory']['duration_s']:.2f} s; the paper's Figure 6 "
                "shows 'oscillations at the beginning'"
            ],
        )
    )
    return tables


def report_sections(result: dict) -> list[tuple[str, str]]:
    """The paper's tables (paper_tables) as report sections (heading, escaped HTML).

    Parameters
    ----------
    result : dict
        What reproduce() returns.

    Returns
    -------
    list of (str, str)
    """
    import html
    from ..io.report import html_table

    return [
        (t.heading, html_table(t.header, t.rows) + "".join(f"<p>{html.escape(n)}</p>" for n in t.notes))
        for t in paper_tables(result)
    ]


def paper_text(result: dict) -> str:
    """The paper's tables (paper_tables) as text, as `servoarm paper` prints them.

    Parameters
    ----------
    result : dict
        What reproduce() returns.

    Returns
    -------
    str
        Lines of text, the last without a line end.
    """
    from ..io.tables import text_table

    lines = [
        f"servoarm reproduces: Schleinitz et al., 6DoF robot model, robot {result['robot']}",
        "poses [X Y Z (m), A B C (rad)] in the paper's angle set, R = Rz(C) Ry(B) Rx(A)",
    ]
    for t in paper_tables(result):
        lines += ["", t.heading, *("  " + line for line in text_table(t.header, t.rows)), *("  " + n for n in t.notes)]
    return "\n".join(lines)
