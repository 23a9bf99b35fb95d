"""The commands of the robot and its kinematics: ``robots``, ``show``, ``fk``, ``ik``, ``export-urdf`` and
``import-urdf-inertials``."""

from __future__ import annotations

import sys

import numpy as np

from ..io.errors import ServoarmError
from ..kinematics.poses import ANGLE_SETS, Pose
from .main import DEG, _add_joint_arguments, _fmt, _joints_from, _print_json

ANGLE_SET_TEXT = {
    "paper": "A,B,C with R = Rz(C) Ry(B) Rx(A)",
    "kuka": "A,B,C with R = Rz(A) Ry(B) Rx(C)",
    "zyz": "a,b,c with R = Rz(a) Ry(b) Rz(c)",
}


def cmd_robots(args) -> int:
    from ..model.robot import Robot, bundled_robot_files

    robots = [Robot.from_file(p) for _, p in sorted(bundled_robot_files().items())]
    if args.json:
        _print_json([{"name": r.name, "description": r.description, "analytic_ik": r.analytic} for r in robots])
    else:
        for r in robots:
            print(f"{r.name:24} {r.description}")
    return 0


def cmd_show(args) -> int:
    from ..model.robot import Robot

    print(Robot.load(args.robot))
    return 0


def cmd_fk(args) -> int:
    from ..model.robot import Robot

    robot = Robot.load(args.robot)
    q = _joints_from(args, robot)
    pose = robot.fk(q)
    angles = pose.angles(args.angles)
    if args.json:
        _print_json(
            {
                "position": pose.position.tolist(),
                "rotation": pose.rotation.tolist(),
                "angle_set": args.angles,
                "angles": angles.tolist(),
                "joints": q.tolist(),
                "controller_joints": robot.controller_from_dh(q).tolist(),
            }
        )
        return 0
    print(
        f"robot {robot.name}, DH joints [deg] {_fmt(q * DEG, 4)}, controller joints [deg] "
        f"{_fmt(robot.controller_from_dh(q) * DEG, 4)}"
    )
    print(f"position [m]    {_fmt(pose.position)}")
    print(f"angles [rad]    {_fmt(angles)}   ({args.angles}: {ANGLE_SET_TEXT[args.angles]})")
    print(f"angles [deg]    {_fmt(angles * DEG, 4)}")
    print("rotation        " + "\n                ".join(_fmt(row) for row in pose.rotation))
    return 0


def _check_pose_values(values: np.ndarray) -> None:
    """x y z [m] and a b c [rad] of the command line, bounded as fk bounds joint angles."""
    from ..model.robot import MAX_JOINT_ANGLE
    from ..io.schema import MAGNITUDE_LIMIT

    if not np.all(np.isfinite(values)):
        raise ServoarmError(f"pose {values.tolist()}: every value must be a finite number")
    if np.abs(values[:3]).max() > MAGNITUDE_LIMIT:
        raise ServoarmError(
            f"pose: x y z up to {np.abs(values[:3]).max():g} m, beyond +-{MAGNITUDE_LIMIT:g} m: no position"
        )
    if np.abs(values[3:]).max() > MAX_JOINT_ANGLE:
        raise ServoarmError(
            f"pose: a b c up to {np.abs(values[3:]).max():g} rad, beyond +-{MAX_JOINT_ANGLE:g} rad: no angle"
        )


def cmd_ik(args) -> int:
    from ..model.robot import Robot

    robot = Robot.load(args.robot)
    values = np.array(args.pose, float)
    if args.deg:
        values[3:] /= DEG
    _check_pose_values(values)
    pose = Pose.from_xyzabc(values, args.angles)
    reference = None
    if args.reference is not None:
        reference = robot.checked_joints(
            np.array(args.reference) / (DEG if args.deg else 1.0), "--reference", single=True
        )
    result = robot.ik(pose, reference=reference, include_unusable=args.all)
    if args.config:
        result = result.select(*args.config)
    solutions = result.solutions
    if args.nearest:
        solutions = [s for s in [result.nearest()] if s is not None]
    if args.json:
        _print_json(
            {
                "robot": robot.name,
                "angle_set": args.angles,
                "reach": result.reach,
                "solutions": [s.to_dict() for s in solutions],
            }
        )
    else:
        print(
            f"robot {robot.name}, pose {_fmt(values[:3])} m, {_fmt(values[3:])} rad "
            f"({args.angles}: {ANGLE_SET_TEXT[args.angles]}): {result.reach}"
        )
        if solutions:
            print(" ARM ELBOW FLIP  DH joints [deg]" + " " * 50 + "controller joints [deg]" + " " * 42 + "status")
        for s in solutions:
            print(
                f" {s.arm if s.arm is not None else '-':>3} {s.elbow if s.elbow is not None else '-':>5} "
                f"{s.flip if s.flip is not None else '-':>4}  {_fmt(s.joints * DEG, 4):64} "
                f"{_fmt(s.controller_joints * DEG, 4):64} {','.join(s.flags) or 'ok'}"
            )
    if not any(s.usable for s in solutions):
        if not args.json:
            print("no solution reaches this pose inside the joint limits", file=sys.stderr)
        return 1
    return 0


def cmd_export_urdf(args) -> int:
    from ..model.robot import Robot
    from ..model.urdf import export_urdf

    robot = Robot.load(args.robot)
    export_urdf(robot, args.file)
    print(f"wrote {args.file} ({robot.name}, URDF joint angles = DH angles)")
    return 0


def cmd_import_urdf(args) -> int:
    import yaml
    from ..model.robot import Robot
    from ..model.urdf import link_bodies_from_urdf

    robot = Robot.load(args.robot)
    bodies = link_bodies_from_urdf(robot, args.urdf, args.angles)
    names = {"ixx": (0, 0), "iyy": (1, 1), "izz": (2, 2), "ixy": (0, 1), "ixz": (0, 2), "iyz": (1, 2)}
    links = [
        {"mass": b.mass, "com": b.com.tolist(), "inertia": {key: float(b.inertia[ij]) for key, ij in names.items()}}
        for b in bodies
    ]
    print(f"# inertial data of {args.urdf} in the DH link frames of {robot.name} (kg, m, kg m^2)")
    print(yaml.safe_dump({"links": links}, default_flow_style=None, sort_keys=False), end="")
    return 0


def add_parsers(sub) -> None:
    """The commands of this group, on the command line's subparsers."""
    p = sub.add_parser("robots", help="list the bundled robots")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_robots)

    p = sub.add_parser("show", help="print a robot's DH table, limits and joint mapping")
    p.add_argument("robot", help="bundled robot name or robot file")
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("fk", help="forward kinematics: TCP pose of a joint vector")
    p.add_argument("robot", help="bundled robot name or robot file")
    _add_joint_arguments(p)
    p.add_argument("--angles", choices=ANGLE_SETS, default="paper", help="angle set of the output (default paper)")
    p.add_argument("--json", action="store_true", help="print JSON (SI units, radians)")
    p.set_defaults(func=cmd_fk)

    # The usage is written out: argparse repeats a one-word metavar six times there, and a tuple
    # metavar on a positional breaks --help (Python 3.11).
    p = sub.add_parser(
        "ik",
        help="inverse kinematics: joint vectors of a TCP pose",
        usage="servoarm ik [-h] [--angles SET] [--deg] [--all] [--config ARM ELBOW FLIP] "
        "[--reference q1 ... q6] [--nearest] [--json] robot x y z a b c",
    )
    p.add_argument("robot", help="bundled robot name or robot file")
    p.add_argument(
        "pose",
        type=float,
        nargs=6,
        metavar="x y z a b c",
        help="position (m) and three angles (rad, or deg with --deg) of the angle set",
    )
    p.add_argument("--angles", choices=ANGLE_SETS, default="paper", help="angle set of a b c (default paper)")
    p.add_argument("--deg", action="store_true", help="a b c and --reference are in degrees")
    p.add_argument("--all", action="store_true", help="also list branches outside the limits or unreachable")
    p.add_argument(
        "--config",
        type=int,
        nargs=3,
        metavar=("ARM", "ELBOW", "FLIP"),
        choices=(-1, 1),
        help="only the solution with these flags (each -1 or 1)",
    )
    p.add_argument(
        "--reference",
        type=float,
        nargs=6,
        metavar="q",
        help="DH joint vector whose 2*pi turns and singular angles the solutions keep (default 0)",
    )
    p.add_argument(
        "--nearest", action="store_true", help="only the usable solution nearest to the reference (after --config)"
    )
    p.add_argument("--json", action="store_true", help="print JSON (SI units, radians)")
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser("export-urdf", help="write the robot as URDF (kinematics, limits, inertias)")
    p.add_argument("robot", help="bundled robot name or robot file")
    p.add_argument("file", help="the URDF file to write")
    p.set_defaults(func=cmd_export_urdf)

    p = sub.add_parser("import-urdf-inertials", help="print a URDF's inertial data as the robot file's links block")
    p.add_argument("robot", help="bundled robot name or robot file whose kinematics the URDF has")
    p.add_argument("urdf", help="the URDF file to read")
    p.add_argument(
        "--angles",
        choices=("dh", "controller"),
        default="dh",
        help="the URDF's joint angles are DH angles (servoarm's export) or the controller's",
    )
    p.set_defaults(func=cmd_import_urdf)
