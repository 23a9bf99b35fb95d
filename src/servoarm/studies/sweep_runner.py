"""Running a sweep: one run on a worker (its record), batches of runs as Dask tasks on a local or
given cluster, each finished run recorded at once, progress and interruption."""

from __future__ import annotations

import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from ..io.errors import ServoarmError
from .sweep_build import Run, Sweep
from .sweep_spec import VALUE_NAMES
from .sweep_store import RunStore


def summary_values(summary) -> dict:
    """The flat values of a run's summary: VALUES, in their units.

    Parameters
    ----------
    summary : servoarm.twin.results.RunSummary
        The run's summary.

    Returns
    -------
    dict
        One value (float, int or None) per name of VALUE_NAMES, in that order.
    """
    tcp, moves = summary.tcp, summary.moves
    return {
        "duration_s": summary.duration_s,
        **{f"max_deviation_{a}_mm": v for a, v in zip("xyz", tcp.max_deviation_mm)},
        **{f"rms_deviation_{a}_mm": v for a, v in zip("xyz", tcp.rms_deviation_mm)},
        "max_distance_mm": tcp.max_distance_mm,
        "max_orientation_deviation_deg": tcp.max_orientation_deviation_deg,
        "rms_orientation_deviation_deg": tcp.rms_orientation_deviation_deg,
        "peak_start_deviation_mm": max(m.start.peak_deviation_mm for m in moves),
        "max_overshoot_mm": max(m.end.overshoot_mm for m in moves),
        # The last move's: moves that run into the next without a dwell have none of their own.
        "final_settling_time_s": moves[-1].end.settling_time_s if moves else None,
        **{f"peak_motor_torque{j + 1}_Nm": v for j, v in enumerate(summary.peaks.motor_torque_Nm)},
        "limits_reached": len(summary.limits_reached),
    }


def run_one(job: dict, folder: str, source: str) -> dict:
    """Run one job and return its record.

    Parameters
    ----------
    job : dict
        The job's fields (as read from YAML).
    folder : str
        The folder its relative robot and task files are in.
    source : str
        Its name in messages.

    Returns
    -------
    dict
        RECORD: status 'ok', 'diverged' (the values cover the run up to then) or 'failed' (no
        values), the summary values (summary_values), the error text, the wall time [s].
    """
    from ..twin.job import job_from_dict, run_job

    start = time.perf_counter()
    try:
        result = run_job(job_from_dict(job, source, Path(folder)))
        values, error = summary_values(result.summary), result.error
        status = "diverged" if error else "ok"
    except Exception as exc:  # noqa: BLE001 - any failure of a run is recorded, not raised
        values, status = dict.fromkeys(VALUE_NAMES), "failed"
        error = str(exc) if isinstance(exc, ServoarmError) else f"{type(exc).__name__}: {exc}"
    return {"status": status, **values, "error": error, "wall_time_s": time.perf_counter() - start}


# Running a sweep

MAX_WORKERS_PER_CORE = 4


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# The embedded cluster's housekeeping at a slower pace (event loop tick, system and memory
# monitors) and without the sampling profiler, whose thread interrupts the runs every 10 ms:
# together some 4 % of a core per process when idle, with Dask's defaults.
LOCAL_CLUSTER_CONFIG = {
    "distributed.admin.tick.interval": "200ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.worker.profile.enabled": False,
}
MAX_BATCH = 8  # runs per Dask task at most


@contextmanager
def dask_client(scheduler: Optional[str] = None, workers: Optional[int] = None):
    """A Dask client: of the cluster at `scheduler` (an address such as tcp://host:8786), or of an
    embedded local cluster with `workers` processes (default: every core), one thread each."""
    import logging
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler)  # timeout: dask's distributed.comm.timeouts.connect
        except (OSError, TimeoutError, ValueError) as exc:
            raise ServoarmError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            yield client
        return
    with (
        dask.config.set(LOCAL_CLUSTER_CONFIG),
        LocalCluster(
            n_workers=workers or available_cores(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.CRITICAL,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def run_batch(runs: list[tuple[str, dict]], folder: str, source: str, topic: Optional[str] = None) -> list:
    """Run (run id, job) pairs one after the other (on a worker); each record is sent as an
    event on `topic` as soon as it is ready, and all come back as [(run id, record)] at the end."""
    records = []
    for run_id, job in runs:
        records.append((run_id, run_one(job, folder, source)))
        if topic is not None:
            from distributed import get_worker

            get_worker().log_event(topic, records[-1])
    return records


def batches(runs: list, workers: int, size: Optional[int] = None) -> list[list]:
    """The runs cut into batches (one Dask task each) of `size`, or by default guided: each a
    half of what is left per worker, at most MAX_BATCH (so that Dask's cost per task, some
    milliseconds, is shared) and down to single runs at the end (so that the workers finish
    together)."""
    out, i = [], 0
    while i < len(runs):
        k = size or max(1, min(MAX_BATCH, (len(runs) - i) // (2 * max(1, workers))))
        out.append(runs[i : i + k])
        i += k
    return out


@dataclass
class Outcome:
    """What a call of run_sweep did: runs of the sweep, recorded before (skipped), recorded now
    (done: ok or diverged; failed), and lost (their worker died too often; retried next time)."""

    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    lost: list = field(default_factory=list)  # (run id, error text)


class _Recorder:
    """Writes each run's record once, whichever comes first: its event or its batch's result."""

    def __init__(self, sweep: Sweep, out, on_record, bar):
        self.store, self.on_record, self.bar = RunStore(out, sweep), on_record, bar
        self.runs = {r.id: r for r in sweep.runs}
        self.written = self.store.done() & set(self.runs)
        self.outcome = Outcome(len(sweep.runs), skipped=len(self.written))

    def todo(self) -> list[Run]:
        return [r for r in self.runs.values() if r.id not in self.written]

    def record(self, run_id: str, record: dict) -> None:
        if run_id in self.written:
            return
        self.store.write(self.runs[run_id], record)
        self.written.add(run_id)
        if record["status"] == "failed":
            self.outcome.failed += 1
        else:
            self.outcome.done += 1
        self.show()
        if self.on_record is not None:
            self.on_record(self.runs[run_id], record)

    def batch_done(self, batch: list[Run], future) -> None:
        try:
            results = future.result()
        except Exception as exc:  # noqa: BLE001 - the cluster lost it (KilledWorker, ...): retried next time
            self.outcome.lost += [(r.id, f"{type(exc).__name__}: {exc}") for r in batch if r.id not in self.written]
            self.show()
            return
        for run_id, record in results:
            self.record(run_id, record)

    def show(self) -> None:
        o = self.outcome
        finished = o.skipped + o.done + o.failed + len(o.lost)
        self.bar.update(finished, f"{o.failed} failed, {len(o.lost)} lost, {o.total - finished} left")


def run_sweep(
    sweep: Sweep,
    out,
    scheduler: Optional[str] = None,
    workers: Optional[int] = None,
    show_progress: bool = True,
    on_record=None,
    batch: Optional[int] = None,
) -> Outcome:
    """Run the sweep's runs that the folder `out` holds no file of, on Dask, and write each
    run's record the moment it arrives.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    out : str or pathlib.Path
        Its output folder; the runs recorded there already are skipped.
    scheduler : str, optional
        A Dask scheduler's address (default: a local cluster, see dask_client).
    workers : int, optional
        Processes of the local cluster (default: every core).
    show_progress : bool
        Draw a progress bar.
    on_record : callable, optional
        on_record(run, record), called after each file is written (a hook for tests).
    batch : int, optional
        Runs per Dask task (default: see batches).

    Returns
    -------
    Outcome
    """
    from ..io.progress import ProgressBar

    bar = ProgressBar(len(sweep.runs), f"sweep {sweep.name}", "runs", enabled=show_progress)
    recorder = _Recorder(sweep, out, on_record, bar)
    todo = recorder.todo()
    recorder.show()
    try:
        if todo:
            with dask_client(scheduler, workers) as client:
                _run_on(client, todo, sweep, recorder, batch)
    finally:
        bar.close()
    return recorder.outcome


def _run_on(client, todo: list[Run], sweep: Sweep, recorder: _Recorder, batch: Optional[int]) -> None:
    """Submit the runs in batches and record what comes back (in this thread) until every batch is done."""
    import queue
    import uuid

    arrived = queue.SimpleQueue()  # ("event", (run id, record)) or ("batch", runs, future), from Dask's thread
    topic = f"servoarm-sweep-{uuid.uuid4().hex}"
    client.subscribe_topic(topic, lambda event: arrived.put(("event", event[1])))
    workers = sum(w["nthreads"] for w in client.scheduler_info()["workers"].values())
    folder = str(sweep.folder)
    cut = batches(todo, workers, batch)
    for runs in cut:
        future = client.submit(
            run_batch,
            [(r.id, sweep.job(r)) for r in runs],
            folder,
            sweep.source,
            topic,
            key=f"servoarm-runs-{runs[0].id}-{len(runs)}",
        )
        future.add_done_callback(lambda f, runs=runs: arrived.put(("batch", runs, f)))
    left = len(cut)
    try:
        while left:
            try:
                item = arrived.get(timeout=0.5)  # with a timeout, Ctrl-C gets through
            except queue.Empty:
                continue
            if item[0] == "event":
                recorder.record(*item[1])
            else:
                recorder.batch_done(item[1], item[2])
                left -= 1
    finally:
        client.unsubscribe_topic(topic)
