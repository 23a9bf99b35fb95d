"""A plan: the setpoints of a sequence of moves every T_Ax (poses, DH joints and their
derivatives, IK branches and status), with the events met on the way."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..model.robot import BRANCH_FLAGS, Robot

MAX_SAMPLES = 5_000_000  # setpoints of one plan (5.5 hours at 4 ms)


@dataclass
class Plan:
    """Setpoints every T_Ax: t (N,) [s]; move (N,) index; s, s_dot, s_ddot (path parameter and
    its derivatives, per move's unit); pose (N, 4, 4); q, qd, qdd, qddd (N, 6) DH joint angles
    [rad] and their derivatives [rad/s, rad/s^2, rad/s^3]; branch (N,) (see BRANCH_FLAGS),
    status (N,) IK status bits; events: configuration changes, singularities, slow-downs;
    reference (N, 6) [rad] or None: the joints a JointPath's targets are meant to achieve (for
    the other moves their own q)."""

    t: np.ndarray
    move: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    s_ddot: np.ndarray
    pose: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray
    branch: np.ndarray
    status: np.ndarray
    events: list[str] = field(default_factory=list)
    reference: Optional[np.ndarray] = None

    @property
    def configuration(self) -> np.ndarray:
        """(N, 3) ARM, ELBOW, FLIP per sample."""
        return BRANCH_FLAGS[self.branch]


def joint_derivatives(q: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speeds, accelerations and jerks of samples q (N, 6) every T [s] of a move that starts and
    ends at rest, by the narrowest central differences (second order), with the rest before and
    after as padding."""
    x = np.concatenate([q[:1], q[:1], q, q[-1:], q[-1:]])
    qd = (x[3:-1] - x[1:-3]) / (2 * T)
    qdd = (x[3:-1] - 2 * x[2:-2] + x[1:-3]) / T**2
    qddd = (x[4:] - 2 * x[3:-1] + 2 * x[1:-3] - x[:-4]) / (2 * T**3)
    return qd, qdd, qddd


def assemble(robot: Robot, samples: list[dict], events: list[str]) -> Plan:
    """The plan of `robot` from the sampled pieces of its moves (dicts of arrays, as
    servoarm.motion.tracking.sample gives them) and the events so far, with the singularities
    passed and the configuration changes added to the events."""
    for piece in samples:
        piece.pop("tau", None)
    given = [piece.pop("reference", None) for piece in samples]
    data = {k: np.concatenate([p[k] for p in samples]) for k in samples[0]}
    cartesian = data.pop("cartesian")
    reference = (
        None
        if all(r is None for r in given)
        else np.concatenate([p["q"] if r is None else r for p, r in zip(samples, given)])
    )
    plan = Plan(**data, events=events, reference=reference)
    # A singularity passed: sin(theta5 + offset5) or the elbow's measure changes sign between
    # samples of a Cartesian move, or a sample lies on it.
    theta5 = plan.q[:, 4] + robot.dh[4, 3]
    crossing = np.flatnonzero(np.diff(np.sign(np.sin(theta5))) != 0)
    near = np.flatnonzero(plan.status & 1)
    for k in sorted(set(crossing[cartesian[crossing]].tolist()) | set(near[cartesian[near]].tolist())):
        plan.events.append(f"wrist singularity (theta5 = 0) passed at t = {plan.t[k]:.4f} s in move {plan.move[k] + 1}")
    for name, bit in (("shoulder", 2), ("elbow", 4)):
        hit = np.flatnonzero((plan.status & bit) & cartesian)
        if len(hit):
            plan.events.append(
                f"{name} singularity on the path: {len(hit)} samples from t = "
                f"{plan.t[hit[0]]:.4f} s in move {plan.move[hit[0]] + 1}"
            )
    for k in np.flatnonzero(np.diff(plan.branch.astype(int)) != 0):
        before, after = BRANCH_FLAGS[plan.branch[k]], BRANCH_FLAGS[plan.branch[k + 1]]
        plan.events.append(
            f"configuration change at t = {plan.t[k + 1]:.4f} s in move {plan.move[k + 1] + 1}: "
            f"(ARM, ELBOW, FLIP) {tuple(int(x) for x in before)} -> {tuple(int(x) for x in after)}"
        )
    return plan
