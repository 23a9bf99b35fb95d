"""The commands `identify`, `predict-torque` and `excite`."""

from __future__ import annotations

import numpy as np

from ..io.signals import SignalOptions


def _signal_arguments(p) -> None:
    d = SignalOptions()
    p.add_argument(
        "--columns", required=True, metavar="MAP.yaml", help="column map of the data files (see docs/column-maps.md)"
    )
    p.add_argument(
        "--cutoff",
        type=float,
        default=d.cutoff_hz,
        metavar="HZ",
        help=f"zero-phase low-pass cut-off for angles and torques (default {d.cutoff_hz:g} Hz)",
    )
    p.add_argument(
        "--encoder",
        choices=("motor", "link"),
        default=d.encoder,
        help=f"encoder to use where a file has both (default {d.encoder})",
    )


def _options(args, decimate=None) -> SignalOptions:
    d = SignalOptions()
    return SignalOptions(
        cutoff_hz=args.cutoff,
        encoder=args.encoder,
        decimate=decimate if decimate is not None else d.decimate,
        standstill_speed=np.radians(getattr(args, "standstill", np.degrees(d.standstill_speed))),
    )


def cmd_identify(args) -> int:
    from ..studies.identification import run_identify

    s = run_identify(
        args.robot,
        args.data,
        args.columns,
        args.out,
        args.validate or (),
        args.method,
        _options(args, args.decimate),
        args.stribeck,
    )
    if not args.quiet:
        print(
            f"{s['robot']}: {len(s['base_parameters'])} base parameters, condition number "
            f"{s['condition_number']:.4g}, method {s['method']}"
        )
        for label in ("fit", "validation"):
            for f in s[label]:
                print(f"  {label} {f['file']}: RMSE [Nm] " + " ".join(f"{x:.3f}" for x in f["rmse_Nm"]))
        for note in s["notes"]:
            print(f"  note: {note}")
        print(
            f"wrote {args.out}/: summary.json, report.html"
            + (f", {s['identified_robot_file']}" if s["identified_robot_file"] else "")
        )
    return 0


def cmd_predict_torque(args) -> int:
    from ..studies.identification import run_predict_torque

    n = run_predict_torque(args.robot, args.data, args.columns, args.out, _options(args, 1))
    print(f"wrote {args.out} ({n} rows: t_s, torque_motor_1_Nm ... torque_motor_6_Nm, torque_joint_1_Nm ...)")
    return 0


def cmd_excite(args) -> int:
    from ..studies.identification import run_excite

    info = run_excite(args.robot, args.out, args.harmonics, args.period)
    print(
        f"{info['robot']}: {info['harmonics']} harmonics over {info['period_s']:g} s, condition number "
        f"{info['condition_number']:.4g} ({info['iterations']} iterations)"
    )
    if info["note"]:
        print(f"note: {info['note']}")
    print(f"wrote {args.out}/: excitation.csv, excitation-path.csv, excitation-job.yaml, excitation.json")
    return 0


def add_parsers(sub) -> None:
    """Add the identification commands to the CLI's subparsers."""
    d = SignalOptions()
    p = sub.add_parser("identify", help="identify dynamic parameters (inertias, friction, payload) from measurements")
    p.add_argument("robot", help="bundled robot name or robot file with a dynamics block (the prior)")
    p.add_argument("data", nargs="+", help="measured CSV or Parquet files (joint angles and torques)")
    _signal_arguments(p)
    p.add_argument("--out", required=True, help="folder for the identified robot file, summary.json, report.html")
    p.add_argument("--validate", nargs="+", metavar="DATA", help="files to validate on (not fitted)")
    p.add_argument(
        "--method",
        choices=("ols", "wls", "physical"),
        default="physical",
        help="ordinary or weighted least squares, or physically consistent with the robot file as "
        "prior (default physical)",
    )
    p.add_argument("--decimate", type=int, default=d.decimate, help=f"keep every n-th sample (default {d.decimate})")
    p.add_argument(
        "--standstill",
        type=float,
        default=float(np.degrees(d.standstill_speed)),
        metavar="DEG_S",
        help="samples of an axis slower than this [deg/s] are left out (default 0.5)",
    )
    p.add_argument("--stribeck", action="store_true", help="identify a Stribeck amplitude per axis too")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_identify)

    p = sub.add_parser("predict-torque", help="motor and joint torques a robot file predicts along measured angles")
    p.add_argument("robot", help="bundled robot name or robot file with a dynamics block")
    p.add_argument("data", help="measured CSV or Parquet file (angle columns; torque columns not needed)")
    _signal_arguments(p)
    p.add_argument("--out", required=True, metavar="PRED.csv", help="the CSV to write")
    p.set_defaults(func=cmd_predict_torque)

    p = sub.add_parser("excite", help="design an excitation trajectory (Fourier series) for identification")
    p.add_argument("robot", help="bundled robot name or robot file with a dynamics block")
    p.add_argument(
        "--out",
        required=True,
        help="folder for excitation.csv, excitation-path.csv, excitation-job.yaml, excitation.json",
    )
    p.add_argument("--harmonics", type=int, default=5, help="harmonics of the series (default 5)")
    p.add_argument("--period", type=float, default=10.0, metavar="T", help="period [s] (default 10)")
    p.set_defaults(func=cmd_excite)
