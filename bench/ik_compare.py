"""IK benchmark: servoarm against the IK solvers of other PyPI packages (bench/ik_peers.py), one
pose at a time on the same random poses and seeds, and servoarm's batch form on them.

Poses: TCP poses of random joint vectors inside the joint limits. Seeds, as a user would give
them: "near", the joints the pose came from plus uniform noise of +-0.1 rad (tracking a path,
the last solution as the seed); "far", the zero joint vector (no prior). An answer counts if
its FK reaches the pose within POSE_TOLERANCE (m and rad) inside the joint limits; otherwise it
is a failure: no answer, an answer off the pose, or one outside the joint limits.
"""

from __future__ import annotations

import time

import numpy as np

import ik_peers
import peers

POSE_TOLERANCE = 1e-6  # m and rad
NEAR_NOISE_RAD = 0.1


def poses_and_seeds(robot, n: int, seed: int = 3) -> tuple[np.ndarray, dict]:
    """n target poses (n, 4, 4) and the seeds (n, 6) [rad] per seed kind."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.lower, robot.upper, (n, 6))
    near = np.clip(q + rng.uniform(-NEAR_NOISE_RAD, NEAR_NOISE_RAD, q.shape), robot.lower, robot.upper)
    return robot.fk_batch(q), {"near": near, "far": np.zeros_like(q)}


def misses(robot, q: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,) bool each: answer q (n, 6) [rad] misses its target (n, 4, 4) by more than
    POSE_TOLERANCE in position [m] or rotation angle [rad]; it reaches it, but outside the joint
    limits."""
    from servoarm.kinematics.poses import rotation_angle

    t = robot.fk_batch(q)
    position = np.linalg.norm(t[:, :3, 3] - targets[:, :3, 3], axis=1)
    off = (position > POSE_TOLERANCE) | (rotation_angle(targets[:, :3, :3], t[:, :3, :3]) > POSE_TOLERANCE)
    return off, ~off & ~robot.within_limits(q)


def failures(robot, answers: list, targets: np.ndarray) -> dict:
    """Counts of the answers (joint vectors or None) that are no answer, off the pose, or outside
    the joint limits."""
    none = np.array([a is None for a in answers])
    off, outside = misses(robot, np.array([np.zeros(6) if a is None else a for a in answers]), targets)
    return {
        "no_answer": int(none.sum()),
        "off_pose": int(np.sum(~none & off)),
        "outside_limits": int(np.sum(~none & outside)),
        "n": len(targets),
    }


def solve_part(solver, targets: np.ndarray, seeds: np.ndarray, part: np.ndarray, record: dict) -> None:
    """Solve the poses of `part` one by one; add their answers, per-pose times [s] and the part's
    poses per second to `record`. Only the solver's own call is timed (ik_peers: `call`), not
    the bench's post-processing of its result (`answer`)."""
    seconds = 0.0
    for i in part:
        t0 = time.perf_counter()
        raw = solver.call(targets[i], seeds[i])
        elapsed = time.perf_counter() - t0
        record["answers"].append(solver.answer(raw, seeds[i]))
        record["per_pose"].append(elapsed)
        seconds += elapsed
    record["rate"].append(len(part) / seconds)


def solve_batch(robot, targets: np.ndarray, seeds: np.ndarray, record: dict) -> None:
    """servoarm's Robot.ik_batch of all poses with the seeds as references, the nearest usable
    branch of each: add the answers and the poses per second to `record`."""
    t0 = time.perf_counter()
    q, branch = robot.ik_batch(targets, seeds).nearest()
    record["rate"].append(len(targets) / (time.perf_counter() - t0))
    record["answers"] = [None if b < 0 else x for x, b in zip(q, branch)]


def ik_comparison(robot, n: int, parts: int, solvers: list[str]) -> dict:
    """Every solver of `solvers` (keys of ik_peers.SOLVERS) with both seed kinds on the same n
    poses, and servoarm's batch form. Timed in `parts` rounds: each solver solves one part of the
    poses per round (and the batch all of them), so that a disturbance of the shared machine falls
    on all alike. A solver that is not installed is reported as such."""
    targets, seeds = poses_and_seeds(robot, n)
    made = {name: peers.build_peer(ik_peers.SOLVERS[name], robot) for name in solvers}
    ready = {name: s for name, s in made.items() if not isinstance(s, dict)}
    records = {
        (name, kind): {"answers": [], "per_pose": [], "rate": []}
        for name in [*ready, "servoarm_batch"]
        for kind in seeds
    }
    for part in np.array_split(np.arange(n), parts):
        for name, solver in ready.items():
            for kind, seed in seeds.items():
                solve_part(solver, targets, seed, part, records[(name, kind)])
        for kind, seed in seeds.items():
            solve_batch(robot, targets, seed, records[("servoarm_batch", kind)])
    rows = [s for s in made.values() if isinstance(s, dict)]
    for (name, kind), r in records.items():
        row = {
            "name": ready[name].name if name in ready else "servoarm (Robot.ik_batch, nearest)",
            "key": name,
            "seed": kind,
            "rate": r["rate"],
            **failures(robot, r["answers"], targets),
        }
        if r["per_pose"]:
            row["median_s"] = float(np.median(r["per_pose"]))
        rows.append(row)
    return {"n": n, "rows": rows}
