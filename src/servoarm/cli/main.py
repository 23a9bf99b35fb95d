"""The servoarm command line: the parser, the entry point and the helpers the command groups
share. Each group of commands is a module with add_parsers(sub): kinematics (robots, show, fk,
ik, URDF), drives (holding, tune, axis), twin (plan, run, compare, compensate, paper), elastic,
calibration, identification, sweep. User errors print one message and exit 2; an IK without any
usable solution exits 1."""

from __future__ import annotations

import argparse
import os
import re
import sys

# pydantic looks for plugins (observability hooks) in the entry points of every installed
# distribution when it builds its first validator: 20-60 ms of a short command, for plugins no
# command of servoarm uses. Set it to an empty value to have them looked for after all.
os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")

import numpy as np

from ..io.errors import ServoarmError
from ..io.files import json_text

DEG = 180.0 / np.pi
DESCRIPTION = (
    "servoarm: a digital twin of a six-axis industrial robot (kinematics, drive cascades, "
    "multi-body model). User errors print one message and exit 2."
)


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


class _Parser(argparse.ArgumentParser):
    """argparse that takes -1e-3 (a negative number in exponent form) for a number, not an
    option, as it does -0.001 (its subcommands' parsers are of this class too)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (each group's add_parsers)."""
    from . import calibration, drives, elastic, identification, kinematics, sweep, twin

    parser = _Parser(prog="servoarm", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True)
    for group in (kinematics, drives, twin, sweep, elastic, calibration, identification):
        group.add_parsers(sub)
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
