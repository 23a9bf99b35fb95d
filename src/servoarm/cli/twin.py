"""The commands of the whole twin: ``plan`` (setpoints), ``run`` (a job through the closed loop),
``compare`` (a run against measurements), ``compensate`` and ``paper``."""

from __future__ import annotations

import sys

import numpy as np

from ..io.errors import ServoarmError
from ..io.files import json_text, output_folder, write_text_atomically
from .main import _print_json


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
    spare_inputs(
        out,
        ("setpoints.csv", "setpoints.parquet", "plan.json", "joint_kinematics.png"),
        [robot.source, args.task, *task.files],
    )
    columns = plan_columns(plan, robot, spec.angle_set)
    write_table(columns, out / "setpoints.csv", out / "setpoints.parquet")
    summary = {
        "robot": robot.name,
        "task": str(args.task),
        "samples": len(plan.t),
        "duration_s": float(plan.t[-1]),
        "sample_time_s": float(plan.t[1] - plan.t[0]) if len(plan.t) > 1 else None,
        "moves": len(task.moves),
        "events": plan.events,
        "peak_joint_speed_rad_s": np.abs(plan.qd).max(axis=0).tolist(),
        "peak_joint_acceleration_rad_s2": np.abs(plan.qdd).max(axis=0).tolist(),
        "peak_joint_jerk_rad_s3": np.abs(plan.qddd).max(axis=0).tolist(),
    }
    write_text_atomically(out / "plan.json", json_text(summary))
    limits = (robot.velocity, robot.acceleration, joint_jerk_limits(robot))
    save_figure(
        joint_kinematics_figure(plan, robot.joint_names, limits, f"{robot.name}: {args.task}"),
        out / "joint_kinematics.png",
    )
    if not args.quiet:
        print(
            f"planned {len(task.moves)} moves, {plan.t[-1]:.3f} s, {len(plan.t)} setpoints every "
            f"{summary['sample_time_s'] or 0:g} s"
        )
        for event in plan.events:
            print(f"  {event}")
        print(f"wrote {out}/setpoints.csv, setpoints.parquet, plan.json, joint_kinematics.png")
    return 0


def cmd_paper(args) -> int:
    from ..twin.paper import paper_text, report_sections, reproduce

    r, run = reproduce()
    if args.out is not None:
        from ..twin.results import write_results

        out = output_folder(args.out)
        written = write_results(run, out, "servoarm: the paper reproduced", report_sections(r), "run-summary.json")
        write_text_atomically(out / "summary.json", json_text(r))  # after the run's files: it marks them whole
        written.append("summary.json")
    if args.json:
        _print_json(r)
        return 0
    print(paper_text(r))
    if args.out is not None:
        print(f"\nwrote {out}/: {', '.join(written)}")
    return 0


def _run_and_write(job, out, figures, quiet: bool):
    """Run `job` with a progress bar (unless `quiet`) and write its files into `out`, the
    figures by the worker `figures` (None: no figures, or drawn here)."""
    from ..io.progress import ProgressBar
    from ..twin.job import run_job
    from ..twin.results import write_results

    bar = None

    def progress(stage, done, total):
        nonlocal bar
        bar = bar or ProgressBar(total, job.name, "s simulated", enabled=not quiet)
        bar.update(done, stage)

    try:
        result = run_job(job, progress)
        bar.update(bar.total, "writing the files")
        return result, write_results(result, out, figures=figures)
    finally:
        if bar is not None:
            bar.close()


def cmd_run(args) -> int:
    from ..io.figure_worker import FigureWorker

    # The PNG figures' process starts first: matplotlib's import, the longest part of drawing them,
    # runs while the job is read, planned and simulated. A job without plots dismisses it.
    with FigureWorker.started() as worker:
        from ..io.files import spare_inputs
        from ..twin.job import read_job
        from ..twin.results import RESULT_FILES

        job = read_job(args.job)
        out = output_folder(args.out)
        spare_inputs(out, RESULT_FILES, job.input_files())  # before a long simulation
        figures = worker if job.spec.output.plots else None
        if figures is None:
            worker.dismiss()
        result, written = _run_and_write(job, out, figures, args.quiet)
    if result.error:
        raise ServoarmError(f"{result.error}; the log up to then is in {out}/")
    s = result.summary
    if not args.quiet:
        for warning in s.warnings:
            print(f"servoarm run: warning: {warning}", file=sys.stderr)
        d = s.tcp.max_deviation_mm
        print(f"{job.name}: {s.duration_s:.3f} s simulated, {s.log_samples} log samples")
        print(
            f"  largest TCP deviation at equal times: x {d.x:.4f} mm, y {d.y:.4f} mm, z {d.z:.4f} mm, "
            f"orientation {s.tcp.max_orientation_deviation_deg:.5f} deg"
        )
        print(f"  limits reached: {len(s.limits_reached) or 'none'}")
        print(f"wrote {out}/: {', '.join(written)}")
    return 0


def cmd_compare(args) -> int:
    from ..twin.compare import write_comparison

    if args.time_offset is not None and not np.isfinite(args.time_offset):
        raise ServoarmError(f"--time-offset {args.time_offset}: must be a finite number of seconds")
    s = write_comparison(args.result, args.measured, args.out, args.time_offset)
    if not args.quiet:
        print(f"measured {s['measured']} against the run in {s['result']}")
        print(
            f"  time offset {round(s['time_offset_s'], 4) + 0.0:.4f} s ({s['time_alignment']}); {s['samples_compared']} samples "
            f"compared, {s['samples_outside_the_run']} outside the run"
        )
        eq = s["equal_times"]
        if "tcp_position_mm" in eq:
            e, sp = eq["tcp_position_mm"]["max"], s["spatial"]["tcp_position_mm"]["max"]
            print(f"  TCP, at equal times (path and timing):  x {e['x']:.3f} mm, y {e['y']:.3f} mm, z {e['z']:.3f} mm")
            print(
                f"  TCP, in space (path only):              x {sp['x']:.3f} mm, y {sp['y']:.3f} mm, "
                f"z {sp['z']:.3f} mm; largest distance {s['spatial']['tcp_position_mm']['max_distance']:.3f} mm"
            )
        if "tcp_orientation_deg" in eq:
            print(f"  orientation at equal times: {eq['tcp_orientation_deg']['max']:.4f} deg")
        for key, label in (("joints_rad", "joints [rad]"), ("motor_torque_Nm", "motor torques [Nm]")):
            if key in eq:
                print(
                    f"  {label} at equal times, largest per axis: "
                    + ", ".join(f"{v:.4g}" for v in eq[key]["max"].values())
                )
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
            print(
                f"  iteration {number}: largest deviation x {d['x']:.5f} y {d['y']:.5f} z {d['z']:.5f} mm, "
                f"distance {entry['max_distance_mm']:.5f} mm"
                + (f" ({entry['capped_samples']} samples capped by joint limits)" if entry["capped_samples"] else "")
            )

    try:
        result = compensate(job, args.method, args.iterations, progress=progress)
    except CompensationDiverged as exc:
        write_text_atomically(
            out / "summary.json",
            json_text({"job": job.name, "method": args.method, "error": str(exc), "iterations": exc.iterations}),
        )
        raise ServoarmError(f"{exc}; the iterations up to then are in {out}/summary.json") from None
    written = write_compensation(result, out)
    if not args.quiet:
        s = result.summary()
        b, a = s["before"]["max_distance_mm"], s["after"]["max_distance_mm"]
        print(
            f"{job.name}: largest TCP deviation at equal times {b:.5f} mm before, {a:.5f} mm after "
            f"(iteration {s['best_iteration']}, {s['reduction']['max_distance'] or float('inf'):.4g} times less)"
        )
        for c in s["limits_capped"]:
            print(
                f"  the {c['limit']} limit of axis {c['axis']} capped the correction from t = {c['first_time_s']:.3f} "
                f"to {c['last_time_s']:.3f} s ({c['samples']} samples)"
            )
        for r in s["robustness"]:
            print(
                f"  on a twin with {r['perturbation']}: {r['without_compensation']['max_distance_mm']:.5f} mm without, "
                f"{r['with_compensation']['max_distance_mm']:.5f} mm with the corrected targets"
            )
        print(f"wrote {out}/: {', '.join(written)}")
    return 0


def add_parsers(sub) -> None:
    """The commands of this group, on the command line's subparsers."""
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
    p.add_argument(
        "--out",
        required=True,
        help="folder for compensated-job.yaml, corrected-targets.csv, summary.json, convergence.png, report.html",
    )
    p.add_argument("--iterations", type=int, default=10, help="learning iterations (default 10)")
    p.add_argument(
        "--method",
        choices=("learning", "inverse", "both"),
        default="both",
        help="inverse: the model's lag and deflection fed forward; learning: iterative learning on the "
        "twin; both (default): learning from the inverse",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_compensate)

    p = sub.add_parser("compare", help="compare a run with measurements: at equal times, and in space")
    p.add_argument("result", help="a result folder of `servoarm run`")
    p.add_argument("measured", help="measured CSV (columns with units, see docs/compare.md)")
    p.add_argument("--out", required=True, help="folder for compare.json, comparison.csv, comparison.png")
    p.add_argument(
        "--time-offset",
        type=float,
        metavar="S",
        help="add S seconds to the measured times (default: align the motion onsets)",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("paper", help="reproduce the paper's results beside its own values")
    p.add_argument("--json", action="store_true", help="print JSON (SI units, radians)")
    p.add_argument("--out", help="folder for summary.json, report.html, PNG figures and the P1 -> P2 time series")
    p.set_defaults(func=cmd_paper)
