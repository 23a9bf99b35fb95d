"""Closed-loop benchmarks: the paper's P1 -> P2 job in servoarm against the same job in a
Python loop on other tools (bench/peers.py), at equal accuracy; and how servoarm's cost scales
with the length of a job, the log rate, and the memory of a long run.

    python bench/closed_loop.py --memory SECONDS LOG_EVERY   # one run in this fresh process,
                                                             # prints its peak memory as JSON

Units: s, rad, m; times per run are wall-clock seconds.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

import peers

TCP_TOLERANCE_M = 1e-6  # equal accuracy: within 1 um of the reference run
REFERENCE_SUBSTEPS = 10  # the reference: the same model at a ten times finer step
PEER_SUBSTEPS = (1, 2, 4, 8)  # what a peer may be given to reach the tolerance


@dataclass(frozen=True)
class Job:
    """A closed-loop job for servoarm.drives.simulate: joint targets q, v, a (N, 6) at T_Ax [rad, rad/s,
    rad/s^2], the controllers and the options."""

    robot: object
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tuning: list
    options: object

    def run(self, **changes):
        """servoarm.drives.simulate of the job, with `changes` to its SimulationOptions."""
        from servoarm.drives.simulate import simulate

        return simulate(
            self.robot, self.tuning, self.q, replace(self.options, **changes), v_targets=self.v, a_targets=self.a
        )

    def simulated_s(self) -> float:
        return (len(self.q) - 1) * self.robot.dynamics.sample_times.position + self.options.settle_time

    def for_peers(self) -> peers.CascadeJob:
        return peers.CascadeJob.from_servoarm(self.robot, self.tuning, self.options, self.q, self.v, self.a)

    def cut(self, seconds: float, settle_time: float) -> Job:
        """The first `seconds` of the targets, then `settle_time` [s]."""
        n = int(round(seconds / self.robot.dynamics.sample_times.position)) + 1
        return replace(
            self, q=self.q[:n], v=self.v[:n], a=self.a[:n], options=replace(self.options, settle_time=settle_time)
        )


def paper_job(robot) -> Job:
    """The paper's P1 -> P2 LIN through the closed loop as `servoarm paper` runs it
    (servoarm.twin.paper.paper_job: 0.5 m/s, the ``consistent`` tuning, speed and torque feedforward,
    the speed setpoint interpolated, 0.5 s to settle), with the targets of its plan."""
    from servoarm.twin.paper import paper_job as servoarm_paper_job

    job = servoarm_paper_job(robot)
    plan = job.plan()
    return Job(robot, plan.q, plan.qd, plan.qdd, job.controllers, job.options)


def back_and_forth(job: Job, seconds: float) -> Job:
    """The job's move, then back in reverse, and so on, cut after `seconds` [s]; no settling."""
    n = int(round(seconds / job.robot.dynamics.sample_times.position)) + 1
    there = (job.q, job.v, job.a)
    back = (job.q[::-1], -job.v[::-1], job.a[::-1])
    parts, k = [[x[:1]] for x in there], 0
    while sum(len(p) for p in parts[0]) < n:
        for part, x in zip(parts, there if k % 2 == 0 else back):
            part.append(x[1:])
        k += 1
    q, v, a = (np.concatenate(p)[:n] for p in parts)
    return replace(job, q=q, v=v, a=a, options=replace(job.options, settle_time=0.0))


def timed(fn, repeats: int) -> tuple[list[float], object]:
    """Wall-clock seconds of `repeats` calls of fn, and the last result."""
    walls, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return walls, out


def tcp(robot, q: np.ndarray) -> np.ndarray:
    """TCP positions (N, 3) [m] of joint vectors (N, 6), by servoarm's FK (the same kinematics in
    every tool, checked in tests)."""
    return robot.fk_batch(q)[:, :3, 3]


def tcp_gap(robot, q: np.ndarray, q_other: np.ndarray) -> float:
    """Largest TCP distance [m] between two runs sampled at the same instants."""
    return float(np.linalg.norm(tcp(robot, q) - tcp(robot, q_other), axis=1).max())


def servoarm_vs_peers(job: Job, names: list[str], repeats: int, rounds: int) -> dict:
    """servoarm's run of the job (its default log: every T_An) against each peer's Python loop
    (logging q every T_Ax); TCP gaps to servoarm and to the reference run, compared at every
    T_Ax. A peer gets the fewest substeps (of PEER_SUBSTEPS) that keep it within TCP_TOLERANCE_M
    of the reference. Timed in `rounds` rounds of about repeats / rounds servoarm runs and one run
    of each peer, so that a disturbance of the shared machine falls on all alike."""
    from servoarm import _core

    per_log = round(job.robot.dynamics.sample_times.position / job.robot.dynamics.sample_times.speed)
    reference = job.run(substeps=REFERENCE_SUBSTEPS, log_every=per_log).q
    mine = job.run().q[::per_log]  # and a warm-up
    cascade = job.for_peers()
    found = {name: peers.build_peer(peers.PLANTS[name], job.robot) for name in names}
    plants = {name: plant for name, plant in found.items() if not isinstance(plant, dict)}
    out = {
        "simulated_s": job.simulated_s(),
        "steps": cascade.ticks(),
        "targets": len(job.q),
        "servoarm": {"wall": [], "tcp_to_reference_m": tcp_gap(job.robot, mine, reference), "substeps": 1},
        "peers": {name: plant for name, plant in found.items() if isinstance(plant, dict)},
    }
    for name, plant in plants.items():
        substeps, q = accurate_substeps(plant, cascade, job.robot, reference)
        out["peers"][name] = {
            "name": plant.name,
            "version": plant_version(name),
            "substeps": substeps,
            "wall": [],
            "tcp_to_servoarm_m": tcp_gap(job.robot, q, mine),
            "tcp_to_reference_m": tcp_gap(job.robot, q, reference),
        }
    dyn = job.robot.dynamics.workspace()
    q_mid, v_mid = job.q[len(job.q) // 2], job.v[len(job.v) // 2]
    out.update(aba_us=[], fd_motor_us=[], python_aba_us=[])
    for _ in range(rounds):
        for _ in range(max(1, round(repeats / rounds))):  # servoarm and the ABA calls side by side
            out["servoarm"]["wall"] += timed(job.run, 1)[0]
            out["aba_us"].append(_core.time_forward_dynamics(dyn, q_mid, v_mid, np.ones(6), 20000) * 1e6)
            out["fd_motor_us"].append(_core.time_forward_dynamics_motor(dyn, q_mid, v_mid, np.ones(6), 20000) * 1e6)
            out["python_aba_us"].append(python_aba_us(job.robot, q_mid, v_mid, 20000))
        for name, plant in plants.items():
            peer = out["peers"][name]
            peer["wall"] += timed(lambda: peers.run_cascade(plant, cascade, peer["substeps"]), 1)[0]
    return out


def accurate_substeps(plant, cascade: peers.CascadeJob, robot, reference: np.ndarray) -> tuple[int, np.ndarray]:
    """The fewest substeps of PEER_SUBSTEPS with which the peer's TCP stays within
    TCP_TOLERANCE_M of the reference (the most, if none does), and the joints of that run."""
    for substeps in PEER_SUBSTEPS:
        q = peers.run_cascade(plant, cascade, substeps)
        if tcp_gap(robot, q, reference) <= TCP_TOLERANCE_M:
            break
    return substeps, q


def python_aba_us(robot, q: np.ndarray, v: np.ndarray, calls: int) -> float:
    """Microseconds per call of pinocchio.aba from Python (the Pinocchio peer's model), the least
    a Python loop pays per control step."""
    plant = peers.PinocchioPlant(robot)
    aba, model, data, tau = plant.pin.aba, plant.model, plant.data, np.ones(6)
    t0 = time.perf_counter()
    for _ in range(calls):
        aba(model, data, q, v, tau)
    return (time.perf_counter() - t0) / calls * 1e6


def plant_version(name: str) -> str:
    from importlib.metadata import version

    return version({"pinocchio": "pin", "mujoco": "mujoco", "rtb": "roboticstoolbox-python"}[name])


def scaling(job: Job, lengths: list[float], log_rates: list[int], log_length: float, repeats: int) -> dict:
    """servoarm's wall time against the simulated length [s] of a back-and-forth job (default
    log), and against log_every on a job of log_length [s]; `repeats` rounds, each running every
    length (and every log rate) once, so that a disturbance falls on all alike."""
    long_jobs = [back_and_forth(job, seconds) for seconds in lengths]
    log_job = back_and_forth(job, log_length)
    length_rows = [{"simulated_s": seconds, "wall": []} for seconds in lengths]
    log_rows = [
        {
            "log_every": every,
            "period_s": every * job.robot.dynamics.sample_times.speed,
            "rows": len(log_job.run(log_every=every).t),
            "wall": [],
        }
        for every in log_rates
    ]
    for _ in range(repeats):
        for row, long_job in zip(length_rows, long_jobs):
            row["wall"] += timed(long_job.run, 1)[0]
        for row in log_rows:
            row["wall"] += timed(lambda: log_job.run(log_every=row["log_every"]), 1)[0]
    return {"length": length_rows, "log_length_s": log_length, "log": log_rows}


def peak_memory(seconds: float, log_every: int) -> dict:
    """In a fresh process (Linux): the resident memory [bytes] before one back-and-forth run of
    `seconds` [s] with log_every, the peak during it, and the size of its log."""
    import subprocess

    out = subprocess.run(
        [sys.executable, __file__, "--memory", repr(seconds), str(log_every)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out)


def resident_bytes(field: str) -> int:
    """VmRSS (now) or VmHWM (the peak) of this process [bytes], from /proc/self/status (Linux)."""
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) * 1024 for line in status if line.startswith(field + ":"))


def reset_peak() -> None:
    """Set this process' peak resident set (VmHWM) to the present one (Linux: clear_refs 5)."""
    with open("/proc/self/clear_refs", "w") as refs:
        refs.write("5")


def _memory_probe(seconds: float, log_every: int) -> None:
    from servoarm.model.robot import Robot

    paper = paper_job(Robot.load("comau-nj130"))
    back_and_forth(paper, 0.1).run(log_every=log_every)  # load and warm up everything but the log
    job = back_and_forth(paper, seconds)
    reset_peak()
    before = resident_bytes("VmRSS")
    result = job.run(log_every=log_every)
    after = resident_bytes("VmHWM")
    log_bytes = sum(v.nbytes for v in vars(result).values() if isinstance(v, np.ndarray))
    print(
        json.dumps(
            {
                "simulated_s": seconds,
                "log_every": log_every,
                "rows": len(result.t),
                "resident_before": before,
                "peak_during": after,
                "log_bytes": log_bytes,
                "targets_bytes": 3 * job.q.nbytes,
            }
        )
    )


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--memory":
        _memory_probe(float(sys.argv[2]), int(sys.argv[3]))
    else:
        sys.exit(__doc__)
