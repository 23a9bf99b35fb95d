"""The servoarm command line. User errors print one message and exit 2; an IK without any
usable solution exits 1."""

from __future__ import annotations

import argparse
import re
import sys

import numpy as np

from ..io.errors import ServoarmError
from ..io.files import json_text, output_folder, write_text_atomically
from ..kinematics.poses import ANGLE_SETS, Pose

DEG = 180.0 / np.pi
DESCRIPTION = ("servoarm: a digital twin of a six-axis industrial robot (kinematics, drive cascades, "
               "multi-body model). User errors print one message and exit 2.")
MAX_PAYLOAD = 1e5  # kg: forty times the largest industrial robot's payload (2.3 t)
ANGLE_SET_TEXT = {"paper": "A,B,C with R = Rz(C) Ry(B) Rx(A)", "kuka": "A,B,C with R = Rz(A) Ry(B) Rx(C)",
                  "zyz": "a,b,c with R = Rz(a) Ry(b) Rz(c)"}


def _fmt(values, digits=6) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"


def _print_json(data) -> None:
    print(json_text(data), end="")


def _add_joint_arguments(p) -> None:
    p.add_argument("q", type=float, nargs=6, metavar="q", help="6 joint angles (rad, or deg with --deg)")
    p.add_argument("--deg", action="store_true", help="joint angles are in degrees")
    p.add_argument("--controller", action="store_true", help="joint angles are the controller's, not DH")


def _joints_from(args, robot) -> np.ndarray:
    """The DH joint vector [rad] that the arguments of _add_joint_arguments give."""
    q = robot.checked_joints(np.array(args.q) / (DEG if args.deg else 1.0), "q", single=True)
    return robot.dh_from_controller(q) if args.controller else q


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
        _print_json({"position": pose.position.tolist(), "rotation": pose.rotation.tolist(),
                     "angle_set": args.angles, "angles": angles.tolist(), "joints": q.tolist(),
                     "controller_joints": robot.controller_from_dh(q).tolist()})
        return 0
    print(f"robot {robot.name}, DH joints [deg] {_fmt(q * DEG, 4)}, controller joints [deg] "
          f"{_fmt(robot.controller_from_dh(q) * DEG, 4)}")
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
        raise ServoarmError(f"pose: x y z up to {np.abs(values[:3]).max():g} m, beyond +-{MAGNITUDE_LIMIT:g} m: "
                            "no position")
    if np.abs(values[3:]).max() > MAX_JOINT_ANGLE:
        raise ServoarmError(f"pose: a b c up to {np.abs(values[3:]).max():g} rad, beyond +-{MAX_JOINT_ANGLE:g} rad: "
                            "no angle")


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
        reference = robot.checked_joints(np.array(args.reference) / (DEG if args.deg else 1.0), "--reference",
                                         single=True)
    result = robot.ik(pose, reference=reference, include_unusable=args.all)
    if args.config:
        result = result.select(*args.config)
    solutions = result.solutions
    if args.nearest:
        solutions = [s for s in [result.nearest()] if s is not None]
    if args.json:
        _print_json({"robot": robot.name, "angle_set": args.angles, "reach": result.reach,
                     "solutions": [s.to_dict() for s in solutions]})
    else:
        print(f"robot {robot.name}, pose {_fmt(values[:3])} m, {_fmt(values[3:])} rad "
              f"({args.angles}: {ANGLE_SET_TEXT[args.angles]}): {result.reach}")
        if solutions:
            print(" ARM ELBOW FLIP  DH joints [deg]" + " " * 50 + "controller joints [deg]" + " " * 42 + "status")
        for s in solutions:
            print(f" {s.arm if s.arm is not None else '-':>3} {s.elbow if s.elbow is not None else '-':>5} "
                  f"{s.flip if s.flip is not None else '-':>4}  {_fmt(s.joints * DEG, 4):64} "
                  f"{_fmt(s.controller_joints * DEG, 4):64} {','.join(s.flags) or 'ok'}")
    if not any(s.usable for s in solutions):
        if not args.json:
            print("no solution reaches this pose inside the joint limits", file=sys.stderr)
        return 1
    return 0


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
        _print_json({"robot": robot.name, "joints": q.tolist(), "payload_kg": args.payload,
                     "joint_torque": joint.tolist(), "motor_torque": motor.tolist(), "motor_current": current.tolist()})
        return 0
    print(f"robot {robot.name}, DH joints [deg] {_fmt(q * DEG, 4)}"
          + (f", payload {args.payload:g} kg at the TCP" if args.payload is not None else ""))
    print("axis   joint torque [Nm]   motor torque [Nm]   motor current [A]   of max current")
    for i in range(6):
        print(f"  {i + 1}    {joint[i]:16.3f}    {motor[i]:16.4f}    {current[i]:16.4f}    "
              f"{abs(current[i]) / dyn.drive.max_current[i]:10.1%}")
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
    links = [{"mass": b.mass, "com": b.com.tolist(),
              "inertia": {key: float(b.inertia[ij]) for key, ij in names.items()}} for b in bodies]
    print(f"# inertial data of {args.urdf} in the DH link frames of {robot.name} (kg, m, kg m^2)")
    print(yaml.safe_dump({"links": links}, default_flow_style=None, sort_keys=False), end="")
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
    print(f"robot {robot.name}, preset {args.preset}, speed controller by the {args.speed_rule} optimum; "
          f"T_Ai = {t.current:g} s, T_An = {t.speed:g} s, T_Ax = {t.position:g} s")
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
        raise ServoarmError(f"the position loop (K_v = {tuning.K_v:.4g} 1/s) needs {settle:.0f} s to settle; "
                            "choose a smaller --damping")
    steps = {"speed_step_without_filter": single.speed_step(tuning, tuning.J, times, with_filter=False),
             "speed_step": single.speed_step(tuning, tuning.J, times),
             "position_step": single.position_step(tuning, tuning.J, times, duration=settle)}
    freq = single.frequency_response(tuning, tuning.J, times)
    summary = {"robot": robot.name, "axis": args.axis, "preset": args.preset, "tuning": tuning.to_dict(),
               **{name: vars(r.metrics) for name, r in steps.items()},
               "speed_loop": {"phase_margin_deg": freq.speed_phase_margin, "crossover_rad_s": freq.speed_crossover},
               "position_loop": {"phase_margin_deg": freq.position_phase_margin,
                                 "crossover_rad_s": freq.position_crossover}}
    stem = out / f"axis-{args.axis}"
    write_text_atomically(stem.with_suffix(".json"), json_text(summary))
    fig = single.plot_axis_analysis(tuning, tuning.J, times, f"{robot.name} axis {args.axis}, preset {args.preset}",
                                    steps)
    save_figure(fig, stem.with_suffix(".png"), dpi=90)
    for name, r in steps.items():
        m = r.metrics
        print(f"{name:26} overshoot {m.overshoot:6.1%}  rise {m.rise_time * 1e3:7.2f} ms  "
              f"settling (2 %) {m.settling_time * 1e3:8.1f} ms")
    print(f"speed loop:    phase margin {freq.speed_phase_margin:5.1f} deg at {freq.speed_crossover:8.1f} rad/s")
    print(f"position loop: phase margin {freq.position_phase_margin:5.1f} deg at {freq.position_crossover:8.2f} rad/s")
    print(f"wrote {stem}.json and {stem}.png")
    return 0


def cmd_plan(args) -> int:
    from ..io.files import save_figure, spare_inputs, write_table
    from ..model.robot import Robot
    from ..io.figures import joint_kinematics_figure
    from ..motion.limits import joint_jerk_limits
    from ..motion.planner import Planner
    from ..motion.task import plan_columns, read_task
    robot = Robot.load(args.robot)
    task = read_task(args.task, robot)
    spec = task.spec
    plan = Planner(robot, task.limits, spec.profile, spec.on_joint_limit).plan(task.moves, task.start)
    out = output_folder(args.out)
    spare_inputs(out, ("setpoints.csv", "setpoints.parquet", "plan.json", "joint_kinematics.png"),
                 [robot.source, args.task, *task.files])
    columns = plan_columns(plan, robot, spec.angle_set)
    write_table(columns, out / "setpoints.csv", out / "setpoints.parquet")
    summary = {"robot": robot.name, "task": str(args.task), "samples": len(plan.t), "duration_s": float(plan.t[-1]),
               "sample_time_s": float(plan.t[1] - plan.t[0]) if len(plan.t) > 1 else None,
               "moves": len(task.moves), "events": plan.events,
               "peak_joint_speed_rad_s": np.abs(plan.qd).max(axis=0).tolist(),
               "peak_joint_acceleration_rad_s2": np.abs(plan.qdd).max(axis=0).tolist(),
               "peak_joint_jerk_rad_s3": np.abs(plan.qddd).max(axis=0).tolist()}
    write_text_atomically(out / "plan.json", json_text(summary))
    limits = (robot.velocity, robot.acceleration, joint_jerk_limits(robot))
    save_figure(joint_kinematics_figure(plan, robot.joint_names, limits, f"{robot.name}: {args.task}"),
                out / "joint_kinematics.png")
    if not args.quiet:
        print(f"planned {len(task.moves)} moves, {plan.t[-1]:.3f} s, {len(plan.t)} setpoints every "
              f"{summary['sample_time_s'] or 0:g} s")
        for event in plan.events:
            print(f"  {event}")
        print(f"wrote {out}/setpoints.csv, setpoints.parquet, plan.json, joint_kinematics.png")
    return 0


def cmd_paper(args) -> int:
    from ..twin.paper import P0, P0_CONFIG, TABLE2_AXIS1, report_sections, reproduce
    r, run = reproduce()
    if args.out is not None:
        from ..twin.job import write_results
        out = output_folder(args.out)
        written = write_results(run, out, "servoarm: the paper reproduced", report_sections(r), "run-summary.json")
        write_text_atomically(out / "summary.json", json_text(r))  # after the run's files: it marks them whole
        written.append("summary.json")
    if args.json:
        _print_json(r)
        return 0
    print(f"servoarm reproduces: Schleinitz et al., 6DoF robot model, robot {r['robot']}")
    print("poses [X Y Z (m), A B C (rad)] in the paper's angle set, R = Rz(C) Ry(B) Rx(A)\n")
    print("Forward transformation of the zero joint vector")
    print(f"  servoarm FK(0)  {_fmt(r['fk_zero'])}")
    print(f"  paper    P0     {_fmt(P0, 5)}")
    d = r["fk_zero_difference"]
    print(f"  difference      {d['position_m'] * 1e3:.4f} mm, {d['rotation_rad'] * DEG:.5f} deg "
          "(the paper prints P0 to 5 digits)\n")
    arm, elbow, flip = P0_CONFIG
    print(f"Inverse transformation, configuration ARM={arm} ELBOW={elbow} FLIP={flip}, DH joints [deg]")
    paper_values = {"p0": "0, 0, 0, 0, 0, 0", "p1": "not printed", "p2": "not printed"}
    for name in ("p0", "p1", "p2"):
        q = r[f"ik_{name}"]
        if q is None:
            print(f"  IK({name.upper()})  no solution in this configuration")
            continue
        fkd = r[f"ik_{name}_fk_difference"]
        print(f"  IK({name.upper()})  servoarm {_fmt(np.array(q) * DEG, 4)}   paper: {paper_values[name]}")
        print(f"           controller joints {_fmt(np.array(r[f'ik_{name}_controller']) * DEG, 4)}, "
              f"FK of it misses the pose by {fkd['position_m']:.1e} m, {fkd['rotation_rad']:.1e} rad")
    print("\n  The paper: 'During this movement [P1 to P2], theta_1 must rotate by -90 deg' (controller count).")
    if "holding_torque_p0" in r:
        print("\nTable 4: motor torques at the gearbox inputs holding P0 [Nm]")
        print("  axis   servoarm   paper simulation   real Comau NJ130 2.05")
        for i, (ours, sim, real) in enumerate(zip(r["holding_torque_p0"], r["holding_torque_p0_paper_simulation"],
                                                  r["holding_torque_p0_paper_robot"])):
            print(f"  {i + 1}    {ours:9.3f}   {sim:12.3f}       {real:12.3f}")
        print("  (servoarm's gear ratios of axes 2, 3, 5 are calibrated to the simulation column; see the robot file)")
        axes = r["controller"]["axes"]
        print("\nTable 2: controller parameters, preset paper (SI units; the paper prints axis 1)")
        print("  " + " " * 6 + f"{'paper':>11}" + "".join(f"{f'axis {j + 1}':>11}" for j in range(6)))
        for name, printed in TABLE2_AXIS1.items():
            print(f"  {name:5} {printed:11.5g}" + "".join(f"{a[name]:11.5g}" for a in axes))
        for note in axes[0]["notes"]:
            print(f"  note: {note}")
        tr = r["trajectory"]
        print(f"\nLIN P1 -> P2 through the closed loop (path speed {tr['path_speed_m_s']} m/s, the paper gives none), "
              f"{tr['duration_s']:.2f} s; largest deviation of the actual from the target TCP at equal times [mm]")
        for name, t in [(f"servoarm, preset {tr['preset']} with feedforward", tr), *r["trajectory_variants"].items()]:
            d = t["max_deviation_mm"]
            print(f"  x {d['x']:8.4f}  y {d['y']:8.4f}  z {d['z']:8.4f}   start transient {t['start']['peak_deviation_mm']:8.4f}"
                  f"   {name}")
        print(f"  x {tr['paper_max_deviation_mm']['x']:8.4f}  y {tr['paper_max_deviation_mm']['y']:8.4f}"
              "                start transient: 'oscillations at the beginning'   paper (Figure 6)")
    if args.out is not None:
        print(f"\nwrote {out}/: {', '.join(written)}")
    return 0


def cmd_run(args) -> int:
    from ..io.files import spare_inputs
    from ..twin.job import RESULT_FILES, read_job, run_job, write_results
    from ..io.progress import ProgressBar
    job = read_job(args.job)
    out = output_folder(args.out)
    spare_inputs(out, RESULT_FILES + ("summary.json",), job.input_files())  # before a long simulation
    bar = None

    def progress(stage, done, total):
        nonlocal bar
        bar = bar or ProgressBar(total, job.name, "s simulated", enabled=not args.quiet)
        bar.update(done, stage)

    try:
        result = run_job(job, progress)
        bar.update(bar.total, "writing the files")
        written = write_results(result, out)
    finally:
        if bar is not None:
            bar.close()
    if result.error:
        raise ServoarmError(f"{result.error}; the log up to then is in {out}/")
    s = result.summary
    if not args.quiet:
        for warning in s["warnings"]:
            print(f"servoarm run: warning: {warning}", file=sys.stderr)
        d, tcp = s["tcp"]["max_deviation_mm"], s["tcp"]
        print(f"{job.name}: {s['duration_s']:.3f} s simulated, {s['log_samples']} log samples")
        print(f"  largest TCP deviation at equal times: x {d['x']:.4f} mm, y {d['y']:.4f} mm, z {d['z']:.4f} mm, "
              f"orientation {tcp['max_orientation_deviation_deg']:.5f} deg")
        print(f"  limits reached: {len(s['limits_reached']) or 'none'}")
        print(f"wrote {out}/: {', '.join(written)}")
    return 0


def cmd_compare(args) -> int:
    from ..twin.compare import write_comparison
    if args.time_offset is not None and not np.isfinite(args.time_offset):
        raise ServoarmError(f"--time-offset {args.time_offset}: must be a finite number of seconds")
    s = write_comparison(args.result, args.measured, args.out, args.time_offset)
    if not args.quiet:
        print(f"measured {s['measured']} against the run in {s['result']}")
        print(f"  time offset {round(s['time_offset_s'], 4) + 0.0:.4f} s ({s['time_alignment']}); {s['samples_compared']} samples "
              f"compared, {s['samples_outside_the_run']} outside the run")
        eq = s["equal_times"]
        if "tcp_position_mm" in eq:
            e, sp = eq["tcp_position_mm"]["max"], s["spatial"]["tcp_position_mm"]["max"]
            print(f"  TCP, at equal times (path and timing):  x {e['x']:.3f} mm, y {e['y']:.3f} mm, z {e['z']:.3f} mm")
            print(f"  TCP, in space (path only):              x {sp['x']:.3f} mm, y {sp['y']:.3f} mm, "
                  f"z {sp['z']:.3f} mm; largest distance {s['spatial']['tcp_position_mm']['max_distance']:.3f} mm")
        if "tcp_orientation_deg" in eq:
            print(f"  orientation at equal times: {eq['tcp_orientation_deg']['max']:.4f} deg")
        for key, label in (("joints_rad", "joints [rad]"), ("motor_torque_Nm", "motor torques [Nm]")):
            if key in eq:
                print(f"  {label} at equal times, largest per axis: "
                      + ", ".join(f"{v:.4g}" for v in eq[key]["max"].values()))
        print(f"wrote {args.out}/: compare.json, comparison.csv" + (", comparison.png" if "spatial" in s else ""))
    return 0


def cmd_compensate(args) -> int:
    from ..io.files import spare_inputs
    from ..studies.compensation import OUTPUT_FILES, WRENCH_FILE, CompensationDiverged, compensate, write_compensation
    from ..twin.job import read_job
    job = read_job(args.job)
    out = output_folder(args.out)
    spare_inputs(out, (*OUTPUT_FILES, WRENCH_FILE), job.input_files())  # before the runs

    def progress(number, entry):
        if not args.quiet:
            d = entry["max_deviation_mm"]
            print(f"  iteration {number}: largest deviation x {d['x']:.5f} y {d['y']:.5f} z {d['z']:.5f} mm, "
                  f"distance {entry['max_distance_mm']:.5f} mm" +
                  (f" ({entry['capped_samples']} samples capped by joint limits)" if entry["capped_samples"] else ""))

    try:
        result = compensate(job, args.method, args.iterations, progress=progress)
    except CompensationDiverged as exc:
        write_text_atomically(out / "summary.json", json_text({"job": job.name, "method": args.method,
                                                               "error": str(exc), "iterations": exc.iterations}))
        raise ServoarmError(f"{exc}; the iterations up to then are in {out}/summary.json") from None
    written = write_compensation(result, out)
    if not args.quiet:
        s = result.summary()
        b, a = s["before"]["max_distance_mm"], s["after"]["max_distance_mm"]
        print(f"{job.name}: largest TCP deviation at equal times {b:.5f} mm before, {a:.5f} mm after "
              f"(iteration {s['best_iteration']}, {s['reduction']['max_distance'] or float('inf'):.4g} times less)")
        for c in s["limits_capped"]:
            print(f"  the {c['limit']} limit of axis {c['axis']} capped the correction from t = {c['first_time_s']:.3f} "
                  f"to {c['last_time_s']:.3f} s ({c['samples']} samples)")
        for r in s["robustness"]:
            print(f"  on a twin with {r['perturbation']}: {r['without_compensation']['max_distance_mm']:.5f} mm without, "
                  f"{r['with_compensation']['max_distance_mm']:.5f} mm with the corrected targets")
        print(f"wrote {out}/: {', '.join(written)}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse that takes -1e-3 (a negative number in exponent form) for a number, not an
    option, as it does -0.001 (its subcommands' parsers are of this class too)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="servoarm", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True)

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
    p = sub.add_parser("ik", help="inverse kinematics: joint vectors of a TCP pose",
                       usage="servoarm ik [-h] [--angles SET] [--deg] [--all] [--config ARM ELBOW FLIP] "
                             "[--reference q1 ... q6] [--nearest] [--json] robot x y z a b c")
    p.add_argument("robot", help="bundled robot name or robot file")
    p.add_argument("pose", type=float, nargs=6, metavar="x y z a b c",
                   help="position (m) and three angles (rad, or deg with --deg) of the angle set")
    p.add_argument("--angles", choices=ANGLE_SETS, default="paper", help="angle set of a b c (default paper)")
    p.add_argument("--deg", action="store_true", help="a b c and --reference are in degrees")
    p.add_argument("--all", action="store_true", help="also list branches outside the limits or unreachable")
    p.add_argument("--config", type=int, nargs=3, metavar=("ARM", "ELBOW", "FLIP"), choices=(-1, 1),
                   help="only the solution with these flags (each -1 or 1)")
    p.add_argument("--reference", type=float, nargs=6, metavar="q",
                   help="DH joint vector whose 2*pi turns and singular angles the solutions keep (default 0)")
    p.add_argument("--nearest", action="store_true",
                   help="only the usable solution nearest to the reference (after --config)")
    p.add_argument("--json", action="store_true", help="print JSON (SI units, radians)")
    p.set_defaults(func=cmd_ik)

    p = sub.add_parser("holding", help="holding torques and motor currents at a joint vector")
    p.add_argument("robot", help="bundled robot name or robot file (with a dynamics block)")
    _add_joint_arguments(p)
    p.add_argument("--payload", type=float, metavar="KG", help="a point mass at the TCP instead of the file's payload")
    p.add_argument("--json", action="store_true", help="print JSON (Nm, A)")
    p.set_defaults(func=cmd_holding)

    p = sub.add_parser("export-urdf", help="write the robot as URDF (kinematics, limits, inertias)")
    p.add_argument("robot", help="bundled robot name or robot file")
    p.add_argument("file", help="the URDF file to write")
    p.set_defaults(func=cmd_export_urdf)

    p = sub.add_parser("import-urdf-inertials", help="print a URDF's inertial data as the robot file's links block")
    p.add_argument("robot", help="bundled robot name or robot file whose kinematics the URDF has")
    p.add_argument("urdf", help="the URDF file to read")
    p.add_argument("--angles", choices=("dh", "controller"), default="dh",
                   help="the URDF's joint angles are DH angles (servoarm's export) or the controller's")
    p.set_defaults(func=cmd_import_urdf)

    p = sub.add_parser("tune", help="controller parameters of every axis, with the rule behind each")
    p.add_argument("robot", help="bundled robot name or robot file (with a dynamics block)")
    p.add_argument("--preset", choices=("paper", "consistent"), default="consistent",
                   help="paper: reproduce Table 2; consistent: the rules as the theory states them")
    p.add_argument("--damping", type=float, help="damping of the position loop (default 7.07 paper, 0.707 consistent)")
    p.add_argument("--speed-rule", choices=("symmetrical", "magnitude"), default="symmetrical",
                   help="tuning rule of the speed PI controller")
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

    p = sub.add_parser("plan", help="plan the moves of a task file: setpoints, joint targets, plots")
    p.add_argument("robot", help="bundled robot name or robot file")
    p.add_argument("task", help="task file (YAML), see docs/task-files.md")
    p.add_argument("--out", required=True, help="folder for setpoints.csv/.parquet, plan.json, joint_kinematics.png")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("run", help="run a job (robot, controllers, task) through the closed loop, write results")
    p.add_argument("job", help="job file (YAML), see docs/job-files.md")
    p.add_argument("--out", required=True, help="folder for the time series, summary.json, PNG figures, report.html")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors (no progress bar)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("compensate", help="corrected joint targets that make the twin follow the planned path")
    p.add_argument("job", help="job file (YAML), see docs/job-files.md")
    p.add_argument("--out", required=True, help="folder for compensated-job.yaml, corrected-targets.csv, "
                   "summary.json, convergence.png, report.html")
    p.add_argument("--iterations", type=int, default=10, help="learning iterations (default 10)")
    p.add_argument("--method", choices=("learning", "inverse", "both"), default="both",
                   help="inverse: the model's lag and deflection fed forward; learning: iterative learning on the "
                   "twin; both (default): learning from the inverse")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_compensate)

    p = sub.add_parser("compare", help="compare a run with measurements: at equal times, and in space")
    p.add_argument("result", help="a result folder of `servoarm run`")
    p.add_argument("measured", help="measured CSV (columns with units, see docs/compare.md)")
    p.add_argument("--out", required=True, help="folder for compare.json, comparison.csv, comparison.png")
    p.add_argument("--time-offset", type=float, metavar="S",
                   help="add S seconds to the measured times (default: align the motion onsets)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("paper", help="reproduce the paper's results beside its own values")
    p.add_argument("--json", action="store_true", help="print JSON (SI units, radians)")
    p.add_argument("--out", help="folder for summary.json, report.html, PNG figures and the P1 -> P2 time series")
    p.set_defaults(func=cmd_paper)
    from .sweep import add_parsers as add_sweep_parsers
    add_sweep_parsers(sub)
    from .elastic import add_parsers as add_elastic_parsers
    add_elastic_parsers(sub)
    from .calibration import add_parsers as add_calibration_parsers
    add_calibration_parsers(sub)
    from .identification import add_parsers as add_identification_parsers
    add_identification_parsers(sub)
    return parser


def main(argv=None) -> int:
    import warnings
    from ..io.errors import ServoarmWarning
    args = build_parser().parse_args(argv)
    shown = warnings.showwarning

    def show(message, category, *rest, **kwargs):  # ours as one line; others as Python shows them
        if issubclass(category, ServoarmWarning):
            print(f"servoarm {args.command}: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, *rest, **kwargs)

    try:
        warnings.showwarning = show
        return args.func(args)
    except ServoarmError as exc:
        print(f"servoarm {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: one line, as sweep gives (files are written whole or not at all)
        print(f"servoarm {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader (e.g. `head`) went away: not an error of ours
        sys.stderr.close()
        return 0
    finally:
        warnings.showwarning = shown


if __name__ == "__main__":
    sys.exit(main())
