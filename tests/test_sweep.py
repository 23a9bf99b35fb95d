"""Sweeps (servoarm.studies.sweep): variations, checks up front, a Parquet file per finished run, runs
on a two-worker Dask cluster with a worker killed in the middle, resume, the command line.
No timing is asserted; the summary values are deterministic, so runs are compared exactly."""

import copy
import os
import signal
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
import yaml

from servoarm.cli.main import main
from servoarm.io.errors import ServoarmError
from servoarm.twin.job import JobSpec
from servoarm.studies.sweep import RunStore, read_sweep, run_sweep
from servoarm.studies.sweep_runner import run_one
from servoarm.studies.sweep_spec import VALUE_NAMES, parse_path, place
from servoarm.studies.sweep_store import RECORD

# The LIN job of the example sweep (0.3 m along y at P1, K_v of axis 1 given).
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "sweep-kv-speed.yaml"
JOB = yaml.safe_load(EXAMPLE.read_text())["job"]
REACHABLE, UNREACHABLE = [1397.5, 300, 1346.9, 0, 90, 0], [3000, 0, 1346.9, 0, 90, 0]
# 10 runs: 5 gains (the last one with a target out of reach, so its runs fail) x 2 path speeds.
VARY = [
    {"zip": {"controller.axes.0.K_v": [10, 20, 40, 80, 30], "task.moves.0.to": [REACHABLE] * 4 + [UNREACHABLE]}},
    {"grid": {"task.limits.path_speed": [400, 800]}},
]


def write_sweep(folder, vary=VARY, job=JOB, name="sweep.yaml", **extra):
    path = folder / name
    path.write_text(yaml.safe_dump({"format": "servoarm-sweep/1", "vary": vary, "job": job, **extra}, sort_keys=False))
    return path


def records(out, sweep):
    """The recorded runs as {run id: row} without the wall time (which is no result)."""
    rows = RunStore(out, sweep).read().to_pylist()
    return {r["run_id"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in rows}


# ----------------------------------------------------------------------------- variations, paths


def test_grid_zip_and_random_blocks_multiply(tmp_path):
    vary = [
        {"grid": {"controller.axes.0.K_v": [10, 20, 40], "task.limits.path_speed": [250, 500]}},
        {"zip": {"payload.mass": [0, 50], "payload.com": [[0, 0, 0.1], [0, 0, 0.2]]}},
        {
            "random": {
                "seed": 7,
                "samples": 3,
                "fields": {
                    "controller.axes[1].K_v": {"log_uniform": [5, 50]},
                    "task.start.pose": {"uniform": [[1390, -10, 1340, 0, 90, 0], [1400, 10, 1350, 0, 90, 0]]},
                    "simulation.substeps": {"integers": [1, 3]},
                    "controller.preset": {"choice": ["paper", "consistent"]},
                },
            }
        },
    ]
    sweep = read_sweep(write_sweep(tmp_path, vary))
    assert len(sweep.runs) == 3 * 2 * 2 * 3 and len({r.id for r in sweep.runs}) == len(sweep.runs)
    first = sweep.runs[0]
    job = sweep.job(first)
    assert job["controller"]["axes"][0] == {"K_v": 10} and job["payload"] == {"mass": 0, "com": [0, 0, 0.1]}
    assert job["controller"]["axes"][2:] == [None] * 4 and JobSpec.model_validate(job)
    randomised = list(vary[2]["random"]["fields"])
    samples = [{k: r.parameters[k] for k in randomised} for r in sweep.runs[:3]]  # the last block varies fastest
    for s in samples:
        assert 5 <= s["controller.axes[1].K_v"] <= 50 and s["simulation.substeps"] in (1, 2, 3)
        assert np.all(np.array(s["task.start.pose"]) >= [1390, -10, 1340, 0, 90, 0])
        assert np.all(np.array(s["task.start.pose"]) <= [1400, 10, 1350, 0, 90, 0])
    assert len({s["controller.axes[1].K_v"] for s in samples}) == 3
    # Flattened parameter columns, each a dotted path; vectors element by element.
    assert {"task.start.pose.0", "task.start.pose.5", "payload.com.2", "controller.preset"} <= set(sweep.columns)
    assert sweep.columns["simulation.substeps"] == "int" and sweep.columns["controller.preset"] == "string"
    # Reproducible: the same seed gives the same runs; more samples keep the first ones; another seed differs.
    assert [r.id for r in read_sweep(write_sweep(tmp_path, vary, name="again.yaml")).runs] == [r.id for r in sweep.runs]
    more = copy.deepcopy(vary)
    more[2]["random"]["samples"] = 4
    assert [r.parameters for r in read_sweep(write_sweep(tmp_path, more[2:], name="more.yaml")).runs][:3] == samples
    more[2]["random"]["seed"] = 8
    assert read_sweep(write_sweep(tmp_path, more[2:], name="other.yaml")).runs[0].parameters != samples[0]


def test_place_makes_what_the_job_leaves_out():
    job = copy.deepcopy(JOB)
    del job["controller"]["axes"]
    place(job, parse_path("controller.axes[3].T_Gn"), 0.002, JobSpec)
    place(job, parse_path("payload.inertia.ixx"), 1.5, JobSpec)
    place(job, parse_path("task.start.pose.2"), 1300.0, JobSpec)
    assert job["controller"]["axes"] == [None, None, None, {"T_Gn": 0.002}, None, None]
    assert job["payload"] == {"inertia": {"ixx": 1.5}} and job["task"]["start"]["pose"][2] == 1300.0
    assert JOB["task"]["start"]["pose"][2] == 1346.9  # the base is left as it was


def test_job_file_with_a_task_file_relative_to_the_sweep(tmp_path):
    (tmp_path / "jobs").mkdir()
    task = {"format": "servoarm-task/1", **JOB["task"]}
    (tmp_path / "jobs" / "lin.yaml").write_text(yaml.safe_dump(task))
    job = {k: v for k, v in JOB.items() if k != "task"} | {"task_file": "lin.yaml"}
    (tmp_path / "jobs" / "job.yaml").write_text(yaml.safe_dump(job))
    sweep = read_sweep(write_sweep(tmp_path, [{"grid": {"task.limits.path_speed": [250, 500]}}], job="jobs/job.yaml"))
    assert [sweep.job(r)["task"]["limits"]["path_speed"] for r in sweep.runs] == [250, 500]
    assert "task_file" not in sweep.job(sweep.runs[0]) and sweep.folder == (tmp_path / "jobs").resolve()


BAD = [
    (
        [{"grid": {"controller.axes.0.K_x": [1, 2]}}],
        [
            "sweep.yaml:4: field 'vary[0].grid.controller.axes.0.K_x'",
            "'K_x' is no field of controller.axes.0",
            "allowed: K_v, K_P, T_n, T_Gn",
        ],
    ),
    ([{"grid": {"controller.axes.6.K_v": [1]}}], ["controller.axes has 6 entries: index 6 is beyond them"]),
    ([{"grid": {"task.moves.1.to": [[0, 0, 0, 0, 0, 0]]}}], ["task.moves has 1 entries: index 1"]),
    ([{"grid": {"simulation.settle_time.x": [1]}}], ["simulation.settle_time is a single value"]),
    (
        [{"grid": {"controller.axes.0.K_v": [10, -3]}}],
        [
            "sweep.yaml:4: field 'vary[0].grid.controller.axes.0.K_v' = -3: the job refuses it",
            "field 'controller.axes[0].K_v' = -3: Input should be greater than 0",
        ],
    ),
    (
        [{"grid": {"simulation.integrator": ["rk4", "euler2"]}}],
        ['= "euler2": the job refuses it', "Input should be 'euler' or 'rk4'"],
    ),
    ([{"zip": {"payload.mass": [1, 2], "controller.damping": [1]}}], ["lists of a 'zip' must have one length"]),
    ([{"grid": {"payload.mass": [1]}}, {"grid": {"payload.mass": [2]}}], ["varied in two blocks"]),
    (
        [{"grid": {"task.start": [{"joints": [0] * 6}]}}, {"grid": {"task.start.pose": [[0] * 6]}}],
        ["varied already as part of 'task.start'"],
    ),
    ([{"grid": {"payload.mass": [1, 1]}}], ["runs 1 and 2 are the same job"]),
    (
        [{"random": {"seed": 1, "samples": 2, "fields": {"payload.mass": {"uniform": [5, 1]}}}}],
        ["low must not be above high"],
    ),
    (
        [{"random": {"seed": 1, "samples": 2, "fields": {"payload.mass": {"uniform": [1, 5], "normal": [1, 2]}}}}],
        ["give exactly one of uniform, log_uniform, normal, integers, choice"],
    ),
    (
        [{"grid": {"payload.mass": [1]}, "zip": {"payload.mass": [1]}}],
        ["give exactly one of 'grid', 'zip' or 'random'"],
    ),
    (
        [{"random": {"seed": 1, "samples": 2, "fields": {"task.start.pose": {"uniform": [[0, 0], [1, 1, 1]]}}}}],
        ["give two numbers, or two lists of one length"],
    ),
    (
        [{"random": {"seed": 1, "samples": 2, "fields": {"payload.mass": {"log_uniform": [0, 1]}}}}],
        ["log_uniform [0.0, 1.0]: low must be above 0"],
    ),
    ([], ["field 'vary': List should have at least 1 item"]),
]


@pytest.mark.parametrize("vary, expected", BAD, ids=range(len(BAD)))
def test_bad_sweep_files_are_refused_before_any_run(tmp_path, vary, expected):
    path = write_sweep(tmp_path, vary)
    with pytest.raises(ServoarmError) as exc:
        read_sweep(path)
    for text in expected:
        assert text in str(exc.value)


def test_bad_base_job_and_file_fields(tmp_path):
    for job, expected in (
        (dict(JOB, robot="no-such-robot"), "no-such-robot"),
        (dict(JOB, simulation={"settle_time": -1}), "sweep.yaml: job: field 'simulation.settle_time'"),
        ("missing.yaml", "missing.yaml: cannot read job file"),
    ):
        with pytest.raises(ServoarmError) as exc:
            read_sweep(write_sweep(tmp_path, [{"grid": {"payload.mass": [1]}}], job=job))
        assert expected in str(exc.value)
    with pytest.raises(ServoarmError, match="field 'plot_values\\[0\\]' = 'max_speed'"):
        read_sweep(write_sweep(tmp_path, plot_values=["max_speed"]))
    with pytest.raises(ServoarmError, match="field 'extra' is not allowed here"):
        read_sweep(write_sweep(tmp_path, extra=1))


def test_batches_shrink_towards_the_end():
    from servoarm.studies.sweep_runner import MAX_BATCH, batches

    sizes = [len(b) for b in batches(list(range(200)), 2)]
    assert sum(sizes) == 200 and max(sizes) == MAX_BATCH and sizes == sorted(sizes, reverse=True) and sizes[-1] == 1
    assert [len(b) for b in batches(list(range(7)), 2, size=3)] == [3, 3, 1]


def test_a_failing_run_gives_its_error_as_its_record(tmp_path):
    job = copy.deepcopy(JOB)
    job["task"]["moves"][0]["to"] = UNREACHABLE
    record = run_one(job, str(tmp_path), "x")
    assert set(record) == set(RECORD) and record["status"] == "failed"
    assert "out of reach" in record["error"] and all(record[k] is None for k in VALUE_NAMES)


# ----------------------------------------------------------------------------- on a Dask cluster


@pytest.fixture(scope="module")
def cluster():
    import logging
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.CRITICAL
        ) as c,
        Client(c) as client,
    ):
        yield c, client


@pytest.fixture(scope="module")
def reference(cluster, tmp_path_factory):
    """The sweep run once, uninterrupted."""
    folder = tmp_path_factory.mktemp("reference")
    sweep = read_sweep(write_sweep(folder))
    outcome = run_sweep(sweep, folder / "out", cluster[0].scheduler_address, show_progress=False)
    assert (outcome.done, outcome.failed, outcome.lost) == (8, 2, [])
    return sweep, records(folder / "out", sweep)


def test_the_sweep_records_every_run_with_its_values(reference):
    sweep, rows = reference
    assert list(rows) == [r.id for r in sweep.runs]
    by_gain = {}
    for row in rows.values():
        by_gain.setdefault(row["controller.axes.0.K_v"], []).append(row)
    for row in by_gain[30]:  # the unreachable target: recorded with its error, no values
        assert row["status"] == "failed" and "out of reach" in row["error"] and row["max_distance_mm"] is None
    ok = [r for r in rows.values() if r["status"] == "ok"]
    assert len(ok) == 8 and all(r["error"] is None and r["limits_reached"] == 0 for r in ok)
    assert all(0 < r["max_distance_mm"] < 0.1 and r["peak_motor_torque2_Nm"] > 1 for r in ok)
    # A stiffer position loop follows the path more closely, at either path speed.
    for speed in (400, 800):
        d = [
            next(r["max_distance_mm"] for r in by_gain[k] if r["task.limits.path_speed"] == speed)
            for k in (10, 20, 40, 80)
        ]
        assert d == sorted(d, reverse=True)


def test_a_worker_killed_in_the_middle_loses_nothing(cluster, reference, tmp_path):
    local_cluster, client = cluster
    sweep = read_sweep(write_sweep(tmp_path))
    out, before, killed = tmp_path / "out", {}, []

    def kill_a_busy_worker(run, record):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy  # the worker killed has a run in hand
        pids = client.run(os.getpid, workers=busy[:1])
        for path in (out / "runs").glob("*.parquet"):
            before[path.name] = path.read_bytes()
        os.kill(next(iter(pids.values())), signal.SIGKILL)
        killed.append(pids)

    outcome = run_sweep(
        sweep, out, local_cluster.scheduler_address, show_progress=False, on_record=kill_a_busy_worker, batch=3
    )  # the first record arrives (as an event) while the rest of its batch runs
    assert killed and before and outcome.lost == [] and outcome.done + outcome.failed == 10
    assert all((out / "runs" / name).read_bytes() == data for name, data in before.items())
    assert records(out, sweep) == reference[1]


class Interrupted(Exception):
    pass


def test_resume_after_an_interruption_gives_the_same_dataset(cluster, reference, tmp_path, capsys):
    address = cluster[0].scheduler_address
    path = write_sweep(tmp_path)
    sweep, out = read_sweep(path), tmp_path / "out"
    seen = []

    def interrupt_after_four(run, record):
        seen.append(run.id)
        if len(seen) == 4:
            raise Interrupted

    with pytest.raises(Interrupted):
        run_sweep(sweep, out, address, show_progress=False, on_record=interrupt_after_four)
    assert RunStore(out, sweep).done() == set(seen)
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", address]) == 0
    printed = capsys.readouterr().out
    assert "10 runs, 4 recorded before, " in printed and "failed " in printed
    assert records(out, sweep) == reference[1]
    table = pacsv.read_csv(out / "summary.csv")
    assert table.num_rows == 10 and table.column("run_id").to_pylist() == [r.id for r in sweep.runs]
    assert table.column("status").to_pylist().count("failed") == 2
    assert {p.name for p in out.glob("*.png")} == {
        "sweep-controller.axes.0.K_v.png",
        "sweep-task.limits.path_speed.png",
    }
    # A dataset that other tools read as one: a Parquet file per run, one schema.
    dataset = pq.read_table(out / "runs")
    assert dataset.num_rows == 10 and "max_deviation_y_mm" in dataset.column_names


def test_command_line_on_its_own_local_cluster(tmp_path, capsys):
    path = write_sweep(tmp_path, [{"grid": {"controller.axes.0.K_v": [20, 40]}}])
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")
    assert len(list((out / "runs").glob("*.parquet"))) == 2 and (out / "summary.csv").is_file()
    assert main(["sweep", str(path), "--out", str(out)]) == 0  # all recorded: nothing runs, no cluster starts
    assert "2 runs, 2 recorded before, 0 done" in capsys.readouterr().out


def test_command_line_errors(tmp_path, capsys):
    import dask

    path = write_sweep(tmp_path, [{"grid": {"controller.axes.0.K_x": [20]}}])
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("servoarm sweep: error: ") and "'K_x' is no field of controller.axes.0" in err
    path = write_sweep(tmp_path, [{"grid": {"controller.axes.0.K_v": [20]}}])
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "--scheduler tcp://127.0.0.1:9: cannot connect" in capsys.readouterr().err


def test_the_example_sweep_file_and_the_benchmark_smoke(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    assert len(read_sweep(root / "examples" / "sweep-kv-speed.yaml").runs) == 30
    out = tmp_path / "RESULTS-sweep.md"
    proc = subprocess.run(
        [sys.executable, str(root / "bench" / "sweep_bench.py"), "--smoke", "--output", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert "parallel efficiency = serial / (2 x cluster)" in out.read_text()


def test_the_command_killed_while_it_runs_then_resumed(cluster, tmp_path):
    import subprocess
    import time
    from conftest import SCRIPT

    job = copy.deepcopy(JOB)
    job["simulation"]["settle_time"] = 1.5  # about a quarter of a second a run
    path = write_sweep(tmp_path, [{"grid": {"controller.axes.0.K_v": [10, 20, 30, 40, 50, 60, 70, 80]}}], job)
    sweep, address, out = read_sweep(path), cluster[0].scheduler_address, tmp_path / "out"
    proc = subprocess.Popen([SCRIPT, "sweep", str(path), "--out", str(out), "--scheduler", address, "--quiet"])
    deadline = time.monotonic() + 120
    while len(list((out / "runs").glob("*.parquet"))) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.kill()  # as a crash would: no chance to tidy up
    proc.wait()
    assert 2 <= len(list((out / "runs").glob("*.parquet"))) < 8
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", address, "--quiet"]) == 0
    whole = tmp_path / "whole"
    run_sweep(sweep, whole, address, show_progress=False)
    assert records(out, sweep) == records(whole, sweep) and len(records(out, sweep)) == 8
    assert pq.read_table(out / "runs").num_rows == 8  # what the kill left half-written is no part of it
