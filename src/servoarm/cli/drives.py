"""The commands of the drives: ``holding`` (holding torques and currents), ``tune`` (the cascades'
parameters) and ``axis`` (single-axis step and frequency responses)."""

from __future__ import annotations

import numpy as np

from ..io.errors import ServoarmError
from ..io.files import json_text, output_folder, write_text_atomically
from .main import DEG, _add_joint_arguments, _fmt, _joints_from, _print_json

MAX_PAYLOAD = 1e5  # kg: forty times the largest industrial robot's payload (2.3 t)


def cmd_holding(args) -> int:
    from ..model.dynamics import BodyInertia
    from ..model.robot import Robot

    robot = Robot.load(args.robot)
    dyn = robot.require_dynamics()
    q = _joints_from(args, robot)
    if args.payload is not None:
        if not (np.isfinite(args.payload) and 0 <= args.payload <= MAX_PAYLOAD):
            raise ServoarmError(f"--payload {args.payload!r}: must be a mass of 0 to {MAX_PAYLOAD:g} kg")
        dyn = dyn.with_payload(BodyInertia.point_mass(args.payload, robot.tool[:3, 3]))  # a point mass at the TCP
    joint = dyn.holding_torque(q)
    motor = dyn.motor_holding_torque(q)
    current = dyn.motor_current(motor)
    if args.json:
        _print_json(
            {
                "robot": robot.name,
                "joints": q.tolist(),
                "payload_kg": args.payload,
                "joint_torque": joint.tolist(),
                "motor_torque": motor.tolist(),
                "motor_current": current.tolist(),
            }
        )
        return 0
    print(
        f"robot {robot.name}, DH joints [deg] {_fmt(q * DEG, 4)}"
        + (f", payload {args.payload:g} kg at the TCP" if args.payload is not None else "")
    )
    print("axis   joint torque [Nm]   motor torque [Nm]   motor current [A]   of max current")
    for i in range(6):
        print(
            f"  {i + 1}    {joint[i]:16.3f}    {motor[i]:16.4f}    {current[i]:16.4f}    "
            f"{abs(current[i]) / dyn.drive.max_current[i]:10.1%}"
        )
    return 0


def cmd_tune(args) -> int:
    from ..model.robot import Robot
    from ..drives.tuning import UNITS, tune_robot, tuning_report

    robot = Robot.load(args.robot)
    at = None if args.at is None else np.array(args.at) / (DEG if args.deg else 1.0)
    if args.json:
        _print_json(tuning_report(robot, args.preset, args.damping, args.speed_rule, at))
        return 0
    axes = tune_robot(robot, args.preset, args.damping, args.speed_rule, at)
    t = robot.dynamics.sample_times
    print(
        f"robot {robot.name}, preset {args.preset}, speed controller by the {args.speed_rule} optimum; "
        f"T_Ai = {t.current:g} s, T_An = {t.speed:g} s, T_Ax = {t.position:g} s"
    )
    for i, a in enumerate(axes):
        print(f"\naxis {i + 1}: J = {a.J:.5g} kg m^2 (total at the motor shaft)")
        for name, unit in list(UNITS.items())[1:]:
            value = getattr(a, name)
            shown = "none" if value is None else f"{value:.5g} {unit}"
            print(f"  {name:5} = {shown:20} {a.rules[name]}")
        for note in a.notes:
            print(f"  note: {note}")
    return 0


def cmd_axis(args) -> int:
    from ..drives import axis as single
    from ..io.files import save_figure
    from ..model.robot import Robot
    from ..drives.tuning import tune_robot

    robot = Robot.load(args.robot)
    if args.axis not in range(1, 7):
        raise ServoarmError(f"--axis {args.axis}: must be 1 to 6")
    tuning = tune_robot(robot, args.preset, args.damping)[args.axis - 1]
    times = robot.dynamics.sample_times
    out = output_folder(args.out)
    settle = single.position_step_duration(tuning)
    if settle > 60.0:
        raise ServoarmError(
            f"the position loop (K_v = {tuning.K_v:.4g} 1/s) needs {settle:.0f} s to settle; choose a smaller --damping"
        )
    steps = {
        "speed_step_without_filter": single.speed_step(tuning, tuning.J, times, with_filter=False),
        "speed_step": single.speed_step(tuning, tuning.J, times),
        "position_step": single.position_step(tuning, tuning.J, times, duration=settle),
    }
    freq = single.frequency_response(tuning, tuning.J, times)
    summary = {
        "robot": robot.name,
        "axis": args.axis,
        "preset": args.preset,
        "tuning": tuning.to_dict(),
        **{name: vars(r.metrics) for name, r in steps.items()},
        "speed_loop": {"phase_margin_deg": freq.speed_phase_margin, "crossover_rad_s": freq.speed_crossover},
        "position_loop": {"phase_margin_deg": freq.position_phase_margin, "crossover_rad_s": freq.position_crossover},
    }
    stem = out / f"axis-{args.axis}"
    write_text_atomically(stem.with_suffix(".json"), json_text(summary))
    fig = single.plot_axis_analysis(
        tuning, tuning.J, times, f"{robot.name} axis {args.axis}, preset {args.preset}", steps
    )
    save_figure(fig, stem.with_suffix(".png"), dpi=90)
    for name, r in steps.items():
        m = r.metrics
        print(
            f"{name:26} overshoot {m.overshoot:6.1%}  rise {m.rise_time * 1e3:7.2f} ms  "
            f"settling (2 %) {m.settling_time * 1e3:8.1f} ms"
        )
    print(f"speed loop:    phase margin {freq.speed_phase_margin:5.1f} deg at {freq.speed_crossover:8.1f} rad/s")
    print(f"position loop: phase margin {freq.position_phase_margin:5.1f} deg at {freq.position_crossover:8.2f} rad/s")
    print(f"wrote {stem}.json and {stem}.png")
    return 0


def add_parsers(sub) -> None:
    """The commands of this group, on the command line's subparsers."""
    p = sub.add_parser("holding", help="holding torques and motor currents at a joint vector")
    p.add_argument("robot", help="bundled robot name or robot file (with a dynamics block)")
    _add_joint_arguments(p)
    p.add_argument("--payload", type=float, metavar="KG", help="a point mass at the TCP instead of the file's payload")
    p.add_argument("--json", action="store_true", help="print JSON (Nm, A)")
    p.set_defaults(func=cmd_holding)

    p = sub.add_parser("tune", help="controller parameters of every axis, with the rule behind each")
    p.add_argument("robot", help="bundled robot name or robot file (with a dynamics block)")
    p.add_argument(
        "--preset",
        choices=("paper", "consistent"),
        default="consistent",
        help="paper: reproduce Table 2; consistent: the rules as the theory states them",
    )
    p.add_argument("--damping", type=float, help="damping of the position loop (default 7.07 paper, 0.707 consistent)")
    p.add_argument(
        "--speed-rule",
        choices=("symmetrical", "magnitude"),
        default="symmetrical",
        help="tuning rule of the speed PI controller",
    )
    p.add_argument("--at", type=float, nargs=6, metavar="q", help="joint vector whose inertia is tuned for (default 0)")
    p.add_argument("--deg", action="store_true", help="--at is in degrees")
    p.add_argument("--json", action="store_true", help="print JSON (SI units)")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("axis", help="single-axis analysis: step responses, frequency responses, plots")
    p.add_argument("robot", help="bundled robot name or robot file (with a dynamics block)")
    p.add_argument("--axis", type=int, default=1, help="axis 1 to 6 (default 1)")
    p.add_argument("--preset", choices=("paper", "consistent"), default="consistent")
    p.add_argument("--damping", type=float, help="damping of the position loop")
    p.add_argument("--out", required=True, help="folder for axis-N.json and axis-N.png")
    p.set_defaults(func=cmd_axis)
