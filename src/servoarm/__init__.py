"""servoarm: a digital twin of a six-axis industrial robot's motion chain.

The package follows the block diagram of the model, one subpackage per block, each importing
only those before it (tests/test_layout.py checks this)::

    io          files, schemas, CSV, figures, the HTML report, progress
    kinematics  poses and angle sets
    model       robot files, the robot (FK, IK), its dynamics and drives, URDF
    motion      moves, profiles, paths, the planner, task files
    drives      cascade tuning, the closed-loop simulation, single-axis analysis
    twin        jobs, the analysis of a run, its result folder, comparison with measurements, the paper
    studies     sweeps, identification, calibration, compensation
    cli         the command line

The names below are what the README's first lines need; everything else is imported from its
module (``from servoarm.motion.moves import Circ``). They load on first use, so that
``import servoarm`` stays cheap.
"""

from __future__ import annotations

import importlib

# name -> module that defines it
_EXPORTS = {
    "Pose": "servoarm.kinematics.poses",
    "Robot": "servoarm.model.robot",
    "SimulationOptions": "servoarm.drives.simulate",
    "simulate": "servoarm.drives.simulate",
    "CartesianLimits": "servoarm.motion.moves",
    "Lin": "servoarm.motion.moves",
    "Planner": "servoarm.motion.planner",
    "read_job": "servoarm.twin.job",
    "run_job": "servoarm.twin.job",
    "write_results": "servoarm.twin.results",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'servoarm' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
