"""The ``calibrate`` command: kinematic calibration from tracker measurements
(see ``docs/calibration.md``)."""

from __future__ import annotations

import numpy as np

from ..io.errors import ServoarmError


def cmd_calibrate(args) -> int:
    from ..studies.calibration import CalibrationOptions
    from ..studies.calibration_output import run_calibration

    if args.payload_mass is not None and not (np.isfinite(args.payload_mass) and args.payload_mass >= 0):
        raise ServoarmError(f"--payload-mass {args.payload_mass}: must be a finite mass >= 0 kg")
    options = CalibrationOptions(
        full_pose=args.full_pose, compliance=args.compliance, fix=tuple(args.fix), payload_mass=args.payload_mass
    )
    s = run_calibration(
        args.robot, args.data, args.columns, args.out, args.validate, options, args.refit_frame, args.pose
    )
    if not args.quiet:
        for f in s["fitted"]:
            print(
                f"{f['source']}: {f['before']['mean_mm']:.3f} mm mean ({f['before']['max_mm']:.3f} max) nominal, "
                f"{f['after']['mean_mm']:.3f} mm ({f['after']['max_mm']:.3f}) calibrated, {f['after']['rows']} poses"
            )
        for v in s["validation"]:
            print(
                f"validation {v['source']}: {v['before']['mean_mm']:.3f} mm mean nominal, "
                f"{v['after']['mean_mm']:.3f} mm calibrated ({v['after']['rows']} poses, frame {v['frame']})"
            )
        print(
            f"{s['free_parameters']} free parameters, condition number {s['condition_number']:.4g}; fixed: "
            + ", ".join(f["name"] for f in s["fixed"])
        )
        print(f"wrote {args.out}/: {s['robot_file']}, summary.json, report.html")
    return 0


def add_parsers(sub) -> None:
    """The ``calibrate`` subcommand."""
    p = sub.add_parser("calibrate", help="kinematic calibration from tracker measurements: a calibrated robot file")
    p.add_argument("robot", help="bundled robot name or robot file (the nominal model)")
    p.add_argument("data", nargs="+", help="measured files (CSV or Parquet); each has its own measurement frame")
    p.add_argument("--columns", required=True, help="column map (YAML), see docs/column-maps.md")
    p.add_argument("--out", required=True, help="folder for <robot>-calibrated.yaml, summary.json, report.html")
    p.add_argument(
        "--validate", nargs="+", default=[], metavar="DATA", help="measured files to validate on (not fitted)"
    )
    p.add_argument(
        "--refit-frame",
        action="store_true",
        help="validation files were measured from another tracker placement: fit their frame (6 "
        "parameters) before comparing; default: the frame of the first data file",
    )
    p.add_argument(
        "--compliance",
        action="store_true",
        help="fit the joint compliance under gravity and payload (needs the robot's dynamics block)",
    )
    p.add_argument(
        "--payload-mass",
        type=float,
        metavar="KG",
        help="mass of the probe at the target [kg] for the compliance (default: the robot file's payload)",
    )
    p.add_argument("--full-pose", action="store_true", help="fit measured orientations too (default: positions only)")
    p.add_argument("--fix", nargs="+", default=[], metavar="NAME", help="parameters to hold (e.g. d2 theta6)")
    p.add_argument("--pose", help="the column map's measured pose to fit (default: the one with role 'measured')")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_calibrate)
