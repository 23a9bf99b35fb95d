"""Commands that draw nothing load no plotting or Dask, and planning and running a LIN/CIRC job
load no scipy (issue 14): a fresh interpreter runs the command and lists the top-level packages
it imported. No timing is asserted here."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = {"matplotlib", "plotly", "dask"}
KINEMATICS_ONLY = {"fk", "ik"}  # these load no scipy either
MODULES = "print(json.dumps(sorted({name.split('.')[0] for name in sys.modules})))"
SCRIPT = f"""
import json, runpy, sys
sys.argv = ["servoarm", *json.loads(sys.argv[1])]
try:
    runpy.run_module("servoarm.cli.main", run_name="__main__")
except SystemExit as exc:
    assert exc.code in (0, None), exc.code
{MODULES}
"""
LIN_CIRC_JOB = Path(__file__).resolve().parent.parent / "examples" / "jobs" / "lin-circ.yaml"
PLAN_LIN_CIRC = f"""
import json, sys
from servoarm.motion.moves import Circ, Lin
from servoarm.twin.job import read_job
job = read_job(sys.argv[1])
assert {{type(m) for m in job.task.moves}} == {{Lin, Circ}}, job.task.moves
plan = job.plan()
assert len(plan.t) > 1000 and plan.t[-1] > 1.0, (len(plan.t), plan.t[-1])
{MODULES}
"""
PLAN_SLOWED_WHERE_NEEDED = f"""
import json, sys
from servoarm.kinematics.poses import Pose
from servoarm.model.robot import Robot
from servoarm.motion.moves import CartesianLimits, Lin
from servoarm.motion.planner import Planner
from servoarm.twin.paper import P0_CONFIG, P1, P2
robot = Robot.load("comau-nj130")
start = robot.ik(Pose.from_xyzabc(P1, "paper")).select(*P0_CONFIG).solutions[0].joints
fast = CartesianLimits(speed=5.0, acceleration=50.0, jerk=500.0)
plan = Planner(robot, fast).plan([Lin(Pose.from_xyzabc(P2, "paper"))], start)
assert any("where needed" in event for event in plan.events), plan.events
{MODULES}
"""


def modules_imported_by(script: str, *args: str) -> set[str]:
    """The top-level packages a fresh interpreter has imported after running `script` (which
    prints them as its last line)."""
    proc = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.splitlines()[-1]))


@pytest.mark.parametrize(
    "command",
    [
        ["fk", "comau-nj130", "0", "0", "0", "0", "0", "0"],
        ["ik", "comau-nj130", "1.37158", "0", "1.62", "0", "1.5708", "0"],
        ["holding", "comau-nj130", "0", "0.3", "0.2", "0", "0", "0"],
        ["show", "comau-nj130"],
        ["paper", "--json"],  # a whole closed-loop run that writes nothing
    ],
)
def test_commands_that_draw_nothing_import_no_plotting(command):
    imported = modules_imported_by(SCRIPT, json.dumps(command))
    assert "servoarm" in imported
    assert not imported & HEAVY, sorted(imported & HEAVY)
    if command[0] in KINEMATICS_ONLY:
        assert "scipy" not in imported


def test_planning_lin_and_circ_imports_no_scipy():
    # The SLERP and the rotation conversions are servoarm's own (servoarm.kinematics.poses).
    imported = modules_imported_by(PLAN_LIN_CIRC, str(LIN_CIRC_JOB))
    assert "servoarm" in imported and "scipy" not in imported


def test_slowing_a_move_where_needed_imports_no_scipy():
    # The time warping's moving maximum and mean are servoarm's own (servoarm.io.signals).
    imported = modules_imported_by(PLAN_SLOWED_WHERE_NEEDED)
    assert "servoarm" in imported and "scipy" not in imported


def test_running_the_lin_circ_job_imports_no_scipy(tmp_path):
    # The whole `run` (plan, closed loop, analysis, files, figures and report) of a LIN and a CIRC.
    command = ["run", str(LIN_CIRC_JOB), "--out", str(tmp_path / "run"), "--quiet"]
    imported = modules_imported_by(SCRIPT, json.dumps(command))
    assert "servoarm" in imported and "scipy" not in imported
    assert (tmp_path / "run" / "summary.json").is_file()
