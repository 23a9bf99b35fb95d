"""The PNG figures drawn in a process of their own (servoarm.io.figure_worker), as `servoarm run`
does: the very files the in-process drawing writes, one message when they cannot be written, and
no process left behind."""

from pathlib import Path

import numpy as np
import pytest

from servoarm.io.errors import ServoarmError
from servoarm.io.figure_worker import FigureWorker
from servoarm.twin.job import job_from_dict, run_job
from servoarm.twin.results import write_results

JOB = {
    "format": "servoarm-job/1",
    "name": "worker",
    "robot": "comau-nj130",
    "task": {
        "units": {"length": "mm", "angle": "deg"},
        "angle_set": "paper",
        "start": {"pose": [1397.5, 0, 1346.9, 0, 90, 0], "config": [-1, -1, 1]},
        "limits": {"path_speed": 500},
        "moves": [{"type": "lin", "to": [1397.5, 100, 1346.9, 0, 90, 0]}],
    },
    "simulation": {"settle_time": 0.1},
    "output": {"formats": ["parquet"], "report": False},
}


@pytest.fixture(scope="module")
def result():
    return run_job(job_from_dict(JOB, "the test's job"))


def test_the_worker_writes_the_figures_drawn_in_process(result, tmp_path):
    here = write_results(result, tmp_path / "here")
    with FigureWorker.started() as worker:
        there = write_results(result, tmp_path / "there", figures=worker)
    assert sorted(here) == sorted(there) and there[-1] == "summary.json"
    for name in ("tcp.png", "joints.png"):
        drawn_here = (tmp_path / "here" / name).read_bytes()
        assert drawn_here[:8] == b"\x89PNG\r\n\x1a\n" and len(drawn_here) > 20_000
        assert (tmp_path / "there" / name).read_bytes() == drawn_here, name


def test_figures_that_cannot_be_written_give_one_message(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    lines = {f"{kind} {name}": (t, t) for kind in ("target", "actual", "deviation") for name in "xyz"}
    with FigureWorker.started() as worker:
        worker.submit(lines, tmp_path / "no such folder", "t")
        with pytest.raises(ServoarmError) as error:
            worker.finish()
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith(f"{tmp_path / 'no such folder' / 'tcp.png'}: cannot write")


def test_a_worker_given_no_run_is_stopped_and_reaped():
    with FigureWorker.started() as worker:
        pass  # the run failed before its figures: the worker is stopped on the way out
    assert worker._process.returncode is not None


def test_a_worker_that_died_is_reported_and_left_without_a_traceback(tmp_path):
    t = np.linspace(0.0, 1.0, 100_000)  # more than the pipe holds: the write meets the closed pipe
    with FigureWorker.started() as worker:
        worker._process.kill()
        worker._process.wait()
        worker.submit({"target x": (t, t)}, tmp_path, "t")
        with pytest.raises(RuntimeError, match="the process drawing the figures ended with exit code -9"):
            worker.finish()


def test_a_worker_stopped_while_drawing_finishes_its_figures_and_leaves_no_temporary_file(tmp_path):
    import time

    from servoarm.io.figures import JOINT_PANELS

    # Lines of 300,000 points take the worker a second or more to draw: long enough to stop it
    # while it writes tcp.png (a Ctrl-C of the parent does that).
    t = np.linspace(0.0, 1.0, 300_000)
    names = [f"{kind} {axis}" for kind in ("target", "actual", "deviation") for axis in "xyz"]
    names += [f"{panel} {j}" for panel, _, _ in JOINT_PANELS for j in range(1, 7)]
    lines = {name: (t, np.sin(t * 1e4)) for name in names}
    with FigureWorker.started() as worker:
        worker.submit(lines, tmp_path, "t")
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob(".tcp.png.*.tmp")) and time.monotonic() < deadline:
            time.sleep(0.005)
        assert list(tmp_path.glob(".tcp.png.*.tmp")), "the worker never began writing tcp.png"
        worker.stop()
        assert worker._process.returncode == 0  # it ended by itself, not killed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["joints.png", "tcp.png"]


def test_a_job_without_plots_writes_no_figures_and_leaves_no_process(tmp_path):
    import yaml
    from conftest import servoarm_cli

    job = tmp_path / "job.yaml"
    job.write_text(yaml.safe_dump({**JOB, "output": {"formats": ["parquet"], "report": False, "plots": False}}))
    proc = servoarm_cli("run", job, "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 0 and proc.stderr == ""
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "setpoints.parquet",
        "summary.json",
        "timeseries.parquet",
    ]
    assert not workers_running()  # none outlived the command


def workers_running() -> list[str]:
    """The processes whose command line runs servoarm.io.figure_worker (Linux's /proc)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if b"servoarm.io.figure_worker" in cmdline.read_bytes():
                found.append(cmdline.parent.name)
        except OSError:  # it ended while we looked
            continue
    return found
