"""The commands of the elastic robot: ``modes`` (natural frequencies and mode shapes) and
``deflection`` (joint and TCP deflections, Cartesian stiffness)."""

from __future__ import annotations


from .main import DEG, _add_joint_arguments, _fmt, _joints_from, _print_json


def cmd_modes(args) -> int:
    from ..model.elasticity import modes
    from ..model.robot import Robot

    robot = Robot.load(args.robot)
    q = _joints_from(args, robot)
    result = modes(robot, q, args.motors)
    if args.plot:
        _plot_map(robot, q, args)
    if args.json:
        _print_json({"robot": robot.name, **result.to_dict()})
        return 0
    coordinates = [f"q{j + 1}" for j in range(6)] + (
        [f"theta{j + 1}" for j in range(6)] if args.motors == "free" else []
    )
    print(f"robot {robot.name}, DH joints [deg] {_fmt(q * DEG, 4)}, motors {args.motors}")
    if result.rigid_joints:
        print(f"rigid joints (no mode of their own): {', '.join(str(j + 1) for j in result.rigid_joints)}")
    if result.rigid_body_modes:
        print(f"{result.rigid_body_modes} rigid-body modes at 0 Hz left out (free motors)")
    print("mode  frequency [Hz]   shape (largest entry 1): " + " ".join(f"{c:>7}" for c in coordinates))
    for k, (f, shape) in enumerate(zip(result.frequencies_hz, result.mode_shapes)):
        print(f"  {k + 1}   {f:12.4f}     " + " " * 25 + " ".join(f"{x:7.3f}" for x in shape))
    return 0


def _plot_map(robot, q, args) -> None:
    from ..io.figures import frequency_map_figure
    from ..io.files import save_figure
    from ..model.elasticity import lowest_frequency_map

    first, second, frequency = lowest_frequency_map(robot, q, (1, 2), args.grid, args.motors)
    names = (f"{robot.joint_names[1]} (DH)", f"{robot.joint_names[2]} (DH)")
    fig = frequency_map_figure(
        first, second, frequency, names, f"{robot.name}: lowest natural frequency, motors {args.motors}"
    )
    save_figure(fig, args.plot)


def cmd_deflection(args) -> int:
    from ..model.elasticity import deflection
    from ..model.robot import Robot

    robot = Robot.load(args.robot)
    q = _joints_from(args, robot)
    result = deflection(robot, q, args.wrench, args.frame)
    if args.json:
        _print_json({"robot": robot.name, **result.to_dict()})
        return 0
    print(f"robot {robot.name}, DH joints [deg] {_fmt(q * DEG, 4)}")
    print(
        f"wrench at the TCP, world frame: force {_fmt(result.wrench[:3], 3)} N, moment {_fmt(result.wrench[3:], 3)} Nm"
    )
    for name, joint, tcp in (
        ("the wrench", result.joint_deflection, result.tcp_deflection),
        ("gravity and payload", result.gravity_joint_deflection, result.gravity_tcp_deflection),
    ):
        print(f"deflection under {name}:")
        print(f"  joints (link - motor) [mrad] {_fmt(joint * 1e3, 5)}")
        print(
            f"  TCP translation [mm] {_fmt(tcp[:3] * 1e3, 5)}, rotation [mrad] {_fmt(tcp[3:] * 1e3, 5)} (world frame)"
        )
    if result.cartesian_stiffness is None:
        print(f"Cartesian stiffness: none, {result.stiffness_note}")
    else:
        print("Cartesian stiffness at the TCP, world frame [N/m, N/rad; Nm/m, Nm/rad]:")
        for row in result.cartesian_stiffness:
            print("  " + " ".join(f"{x:12.4g}" for x in row))
    return 0


def cmd_replay(args) -> int:
    from ..io.columnmap import load_recording
    from ..model.elasticity import without_elasticity
    from ..model.robot import Robot
    from ..twin.replay import read_controllers, replay, write_replay

    robot = Robot.load(args.robot)
    recording = load_recording(args.data, args.columns, robot.require_dynamics().drive.gear_ratio)
    twins = {"twin": robot} if not args.rigid else {"elastic": robot, "rigid": without_elasticity(robot)}
    replays = {}
    for name, twin in twins.items():
        controllers = read_controllers(args.controller, twin) if args.controller else None
        replays[name] = replay(twin, recording, controllers, args.substeps)
    written = write_replay(replays, args.out, f"{robot.name}: replay of {args.data}")
    if not args.quiet:
        for name, r in replays.items():
            for channel, c in r.channels.items():
                print(
                    f"{name:8} {channel:17} RMSE per axis {', '.join(f'{x:.4g}' for x in c.errors['rmse'])} "
                    f"(axes {', '.join(str(a + 1) for a in c.axes)})"
                )
        print(f"wrote {args.out}/: {', '.join(written)}")
    return 0


def grid_points(text: str) -> int:
    value = int(text)
    if not 2 <= value <= 200:
        raise ValueError
    return value


def add_parsers(sub) -> None:
    """The elastic commands as subparsers of the servoarm command line."""
    p = sub.add_parser("modes", help="natural frequencies and mode shapes of the elastic robot at a joint vector")
    p.add_argument("robot", help="bundled robot name or robot file (with elastic joints)")
    _add_joint_arguments(p)
    p.add_argument(
        "--motors",
        choices=("locked", "free"),
        default="locked",
        help="locked: M(q) against the joint stiffness; free: the rotors as second masses (default locked)",
    )
    p.add_argument(
        "--plot", metavar="FILE.png", help="also draw the lowest frequency over joints 2 x 3 (the others at q)"
    )
    p.add_argument(
        "--grid", type=grid_points, default=25, metavar="N", help="points per joint of the plot (2-200, default 25)"
    )
    p.add_argument("--json", action="store_true", help="print JSON (Hz, shapes scaled to a largest entry 1)")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("deflection", help="joint and TCP deflections under a wrench and gravity, Cartesian stiffness")
    p.add_argument("robot", help="bundled robot name or robot file (with elastic joints)")
    _add_joint_arguments(p)
    p.add_argument(
        "--wrench",
        type=float,
        nargs=6,
        required=True,
        metavar=("fx", "fy", "fz", "mx", "my", "mz"),
        help="force (N) and moment about the TCP (Nm) acting on the robot",
    )
    p.add_argument("--frame", choices=("tool", "world"), default="world", help="frame of the wrench (default world)")
    p.add_argument("--json", action="store_true", help="print JSON (rad, m, N, Nm)")
    p.set_defaults(func=cmd_deflection)

    p = sub.add_parser("replay", help="run a recording's reference through the twin and compare with what was measured")
    p.add_argument("robot", help="bundled robot name or robot file")
    p.add_argument("data", help="the measured CSV file")
    p.add_argument("--columns", required=True, metavar="MAP.yaml", help="the column map of the measured file")
    p.add_argument("--controller", metavar="FILE.yaml", help="controller file (default: the consistent preset)")
    p.add_argument(
        "--substeps", type=int, default=1, metavar="N", help="integration steps per T_Ai at least (default 1)"
    )
    p.add_argument("--rigid", action="store_true", help="also replay the twin with rigid joints, side by side")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for summary.json, series.csv, report.html")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_replay)
