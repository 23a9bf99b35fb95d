"""Excitation trajectories for identification: a finite Fourier series per joint (Swevers et al.
1997), q_i(t) = q0_i + sum_k a_ik / (k w) sin(k w t) - b_ik / (k w) cos(k w t), w = 2 pi / T,
whose coefficients minimise the condition number of the base regressor along the motion while
positions, speeds and accelerations stay inside the robot's limits (scipy SLSQP).

The series starts and ends at rest (speed and acceleration zero at t = 0 and t = T: the first
harmonic's coefficients are fixed by the others), so that the robot can be brought to its start
and stopped there. The condition number is that of the base regressor with columns scaled to
unit norm, which makes it independent of the parameters' units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ..io.errors import ServoarmError
from ..model.regressor import TorqueModel, base_parameters

WRIST_CLEARANCE = np.radians(10.0)  # the least |theta_5| (mod pi) along an excitation


@dataclass(frozen=True)
class Excitation:
    """A designed excitation: period T [s], offsets q0 (6,) [rad], coefficients a, b (6, N)
    [rad/s] of N harmonics, the condition number of the scaled base regressor along it and along
    the random start of the optimisation, and the optimiser's iterations."""

    period: float
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    condition_number: float
    start_condition_number: float
    iterations: int

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint angles, speeds and accelerations (n, 6) [rad, rad/s, rad/s^2] at times t (n,) [s]."""
        return _series(self.q0, self.a, self.b, self.period, np.asarray(t, float))


def _series(q0, a, b, period, t):
    w = 2 * np.pi / period
    k = np.arange(1, a.shape[1] + 1)
    wt = np.outer(t, k) * w  # (n, N)
    s, c = np.sin(wt), np.cos(wt)
    q = q0 + (s / (k * w)) @ a.T - (c / (k * w)) @ b.T
    qd = c @ a.T + s @ b.T
    qdd = (-s * k * w) @ a.T + (c * k * w) @ b.T
    return q, qd, qdd


def _coefficients(x, harmonics):
    """q0, a, b from the free variables: the first harmonic makes speed and acceleration zero at t = 0."""
    q0 = x[:6]
    free = x[6:].reshape(2, 6, harmonics - 1)
    k = np.arange(2, harmonics + 1)
    a = np.concatenate([-free[0].sum(axis=1, keepdims=True), free[0]], axis=1)
    b = np.concatenate([-(free[1] * k).sum(axis=1, keepdims=True), free[1]], axis=1)
    return q0, a, b


def _one_branch_interval(robot, q, lo: float, hi: float) -> tuple[float, float]:
    """The widest interval of joint 3 in [lo, hi] (the other joints at q) on which the IK branch
    does not change, less WRIST_CLEARANCE at a branch change."""
    grid = np.linspace(lo, hi, 361)
    joints = np.tile(q, (len(grid), 1))
    joints[:, 2] = grid
    branch, _ = robot.branches_of(joints)
    edges = np.flatnonzero(np.diff(branch.astype(int)) != 0)
    starts, ends = np.r_[0, edges + 1], np.r_[edges, len(grid) - 1]
    widest = int(np.argmax(grid[ends] - grid[starts]))
    a = grid[starts[widest]] + (WRIST_CLEARANCE if starts[widest] > 0 else 0.0)
    b = grid[ends[widest]] - (WRIST_CLEARANCE if ends[widest] < len(grid) - 1 else 0.0)
    return a, max(b, a)


def design_excitation(
    robot,
    harmonics: int = 5,
    period: float = 10.0,
    samples: int = 80,
    margin: float = 0.1,
    max_iterations: int = 40,
    seed: int = 0,
) -> Excitation:
    """An excitation trajectory for `robot` (with dynamics).

    Parameters
    ----------
    robot : Robot
    harmonics : int
        Harmonics N of the series (at least 2).
    period : float
        Period T [s]: the base frequency is 1/T.
    samples : int
        Times along the period at which the regressor and the limits are evaluated.
    margin : float
        Share of each limit kept free: positions stay `margin` of the range inside, speeds and
        accelerations below (1 - margin) of the robot file's limits.
    max_iterations : int
        SLSQP iterations.
    seed : int
        Seed of the random start.

    Returns
    -------
    Excitation
    """
    if harmonics < 2:
        raise ServoarmError(f"--harmonics {harmonics}: at least 2 (the first is fixed by starting at rest)")
    if not (np.isfinite(period) and period > 0):
        raise ServoarmError(f"--period {period}: must be a positive number of seconds")
    model = TorqueModel(robot)
    base = base_parameters(model)
    lo, hi = robot.lower, robot.upper
    span = hi - lo
    lo_in, hi_in = lo + margin * span, hi - margin * span
    v_max, a_max = (1 - margin) * robot.velocity, (1 - margin) * robot.acceleration
    t = np.linspace(0, period, samples, endpoint=False)

    def motion(x):
        return _series(*_coefficients(x, harmonics), period, t)

    def objective(x):
        q, qd, qdd = motion(x)
        Y, _ = model.regressor(q, qd, qdd)
        W = Y.reshape(-1, Y.shape[2])[:, base.independent]
        W = W / np.maximum(np.linalg.norm(W, axis=0), 1e-300)
        s = np.linalg.svd(W, compute_uv=False)
        return float(np.log(s[0] / max(s[-1], 1e-300)))

    # The job runs the motion as a TCP path through the IK, which cannot pass the wrist
    # singularity (theta_5 = 0 or pi) at speed: the wrist stays WRIST_CLEARANCE away from it.
    theta5_offset = robot.dh[4, 3]

    def limits(x):
        q, qd, qdd = motion(x)
        wrist = np.abs(np.sin(q[:, 4] + theta5_offset)) - np.sin(WRIST_CLEARANCE)
        return np.concatenate(
            [
                (q - lo_in).ravel(),
                (hi_in - q).ravel(),
                (v_max - np.abs(qd)).ravel(),
                (a_max - np.abs(qdd)).ravel(),
                wrist,
            ]
        )

    rng = np.random.default_rng(seed)
    w = 2 * np.pi / period
    # A feasible start: small random coefficients about the middle of the range.
    scale = np.tile(np.repeat(np.minimum(v_max, a_max / w), harmonics - 1), 2)  # the (2, 6, N - 1) order
    middle = (lo_in + hi_in) / 2
    grid = np.linspace(lo_in[4], hi_in[4], 181)
    middle[4] = grid[np.argmax(np.abs(np.sin(grid + theta5_offset)))]  # the wrist's start away from singular
    if robot.analytic:  # the elbow, too, stays on one IK branch: q3 within one branch's interval
        lo_in[2], hi_in[2] = _one_branch_interval(robot, middle, lo_in[2], hi_in[2])
        middle[2] = (lo_in[2] + hi_in[2]) / 2
    x0 = np.concatenate([middle, 0.05 * scale * rng.uniform(-1, 1, scale.size)])
    for _ in range(20):
        if limits(x0).min() >= 0:
            break
        x0[6:] *= 0.5
    result = minimize(
        objective,
        x0,
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": limits}],
        options={"maxiter": max_iterations, "ftol": 1e-4},
    )
    x = result.x.copy()
    for _ in range(50):  # SLSQP may end a little outside: shrink the amplitudes until inside
        if limits(x).min() >= 0:
            break
        x[6:] *= 0.98
    else:
        x = x0
    q0, a, b = _coefficients(x, harmonics)
    return Excitation(period, q0, a, b, float(np.exp(objective(x))), float(np.exp(objective(x0))), int(result.nit))
