"""Estimates of the parameters of a TorqueModel from stacked measurements.

- ``ols``: ordinary least squares on the base parameters.
- ``wls``: weighted least squares, each axis weighted by the inverse standard deviation of its
  OLS residual (Gautier's weighting: axes with large torques do not drown the small ones).
- ``physical``: every body a physically consistent rigid body (its 4x4 pseudo-inertia matrix
  J = L L^T positive semi-definite, by its Cholesky factor L: mass >= 0 and principal moments
  that satisfy the triangle inequalities), rotor inertias, viscous and Coulomb friction and the
  balancer scale non-negative, with the robot file's values as a Gaussian prior (maximum a
  posteriori, solved by ``scipy.optimize.least_squares``). The data weight per axis is the
  inverse residual variance times the effective share of independent samples (from the
  residual's autocorrelation): measured torques are not white, and counting every correlated
  sample as new evidence would let one trajectory's model error outweigh the prior.

Standard deviations: sigma^2 (W^T W)^-1 for OLS and WLS (on the base parameters); for
``physical`` the posterior's linearisation at the solution, on every parameter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..io.errors import ServoarmError
from ..model.regressor import BaseParameters, TorqueModel

METHODS = ("ols", "wls", "physical")


@dataclass(frozen=True)
class Stack:
    """Rows of the stacked linear system: regressor (r, p), measured minus known torque (r,),
    the axis of each row (r,)."""

    W: np.ndarray
    y: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class Estimate:
    """theta (p,) with its standard deviations (p,) (NaN-free: None where not defined), base
    parameters beta with sigma, the condition number of the weighted base regressor, the
    per-axis weights used [1/Nm], and the method's notes."""

    method: str
    theta: np.ndarray
    theta_sigma: np.ndarray | None
    beta: np.ndarray
    beta_sigma: np.ndarray
    condition_number: float
    axis_sigma: np.ndarray
    notes: list[str]


def stack(model: TorqueModel, samples_list) -> Stack:
    """The rows of all prepared recordings (standstill rows of each axis left out)."""
    Ws, ys, axes = [], [], []
    for s in samples_list:
        Y, known = model.regressor(s.q, s.qd, s.qdd)
        for i in range(6):
            rows = s.moving[:, i]
            Ws.append(Y[rows, i, :])
            ys.append(s.torque[rows, i] - known[rows, i])
            axes.append(np.full(int(rows.sum()), i))
    W, y, axis = np.concatenate(Ws), np.concatenate(ys), np.concatenate(axes)
    for i in range(6):
        if np.sum(axis == i) == 0:
            raise ServoarmError(
                f"axis {i + 1} never moves in the data (its speed stays below the standstill "
                "threshold): nothing can be identified for it"
            )
    return Stack(W, y, axis)


def _independent_share(residual: np.ndarray) -> float:
    """1 / integrated autocorrelation time of a residual series (summed up to its first zero)."""
    r = residual - residual.mean()
    if r @ r == 0:
        return 1.0
    spectrum = np.fft.rfft(r, 2 * len(r))
    ac = np.fft.irfft(spectrum * np.conj(spectrum))[: len(r)]
    ac = ac / ac[0]
    first_negative = np.argmax(ac < 0) if np.any(ac < 0) else len(ac)
    return float(1.0 / max(1.0, 1.0 + 2.0 * ac[1:first_negative].sum()))


def _base_solve(W: np.ndarray, y: np.ndarray, base: BaseParameters, parameters) -> tuple:
    Wb = W[:, base.independent]
    scale = np.linalg.norm(Wb, axis=0)
    scale[scale == 0] = 1.0
    u, s, vt = np.linalg.svd(Wb / scale, full_matrices=False)
    if s[-1] < 1e-9 * s[0]:
        weak = vt[-1] / scale
        names = [parameters[base.independent[k]].name for k in np.argsort(-np.abs(weak))[:4]]
        raise ServoarmError(
            "the excitation does not identify every base parameter (rank-deficient regressor): "
            f"the data cannot tell apart {', '.join(names)}; excite more, or use --method physical "
            "(priors from the robot file)"
        )
    beta = (vt.T @ ((u.T @ y) / s)) / scale
    dof = max(1, len(y) - len(beta))
    sigma2 = float(np.sum((Wb @ beta - y) ** 2) / dof)
    cov = (vt.T / s**2) @ vt / np.outer(scale, scale)
    return beta, np.sqrt(np.maximum(np.diag(cov) * sigma2, 0.0)), float(s[0] / s[-1])


def ordinary(st: Stack, model: TorqueModel, base: BaseParameters, weighted: bool) -> Estimate:
    """OLS, or WLS with one weight per axis from the OLS residuals."""
    W, y = st.W, st.y
    beta, sigma, cond = _base_solve(W, y, base, model.parameters)
    residual = W[:, base.independent] @ beta - y
    axis_sigma = np.array([residual[st.axis == i].std() for i in range(6)])
    if weighted:
        w = 1.0 / np.maximum(axis_sigma, 1e-12)
        beta, sigma, cond = _base_solve(W * w[st.axis, None], y * w[st.axis], base, model.parameters)
    return Estimate(
        "wls" if weighted else "ols", base.theta(beta, model.prior), None, beta, sigma, cond, axis_sigma, []
    )


# Pseudo-inertia parameterisation of one body's ten parameters (Wensing, Kim, Slotine 2017).
_TRIL = np.tril_indices(4)


def _pseudo_inertia(p: np.ndarray) -> np.ndarray:
    m, h = p[0], p[1:4]
    i = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(i) * np.eye(3) - i
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def _parameters_of(J: np.ndarray) -> np.ndarray:
    S = J[:3, :3]
    i = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], *J[:3, 3], i[0, 0], i[0, 1], i[1, 1], i[0, 2], i[1, 2], i[2, 2]])


def _body_and_jacobian(l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    L = np.zeros((4, 4))
    L[_TRIL] = l
    theta = _parameters_of(L @ L.T)
    jac = np.empty((10, 10))
    for k, (a, b) in enumerate(zip(*_TRIL)):
        dL = np.zeros((4, 4))
        dL[a, b] = 1.0
        jac[:, k] = _parameters_of(dL @ L.T + L @ dL.T)  # theta is linear in J
    return theta, jac


def _factor(p: np.ndarray) -> np.ndarray:
    J = _pseudo_inertia(p)
    lift = max(0.0, -np.linalg.eigvalsh(J).min()) + 1e-6 * max(1.0, abs(p[0]))
    return np.linalg.cholesky(J + lift * np.eye(4))[_TRIL]


# Prior standard deviations, relative to the robot file's values (a published identification of
# the robot, or data-sheet and CAD values): bodies, rotor inertias (data sheets), the balancer
# (its torque follows from measured geometry and gas data) and friction. The values were chosen
# by leave-one-recording-out validation on the KR300's two recordings (fit on one, predict the
# other, both ways); see docs/identification.md.
PRIOR_RELATIVE = {"body": 0.05, "rotor_inertia": 0.02, "scale": 0.01, "friction": 0.1}


def prior_sigma(model: TorqueModel, relative: dict = PRIOR_RELATIVE) -> np.ndarray:
    """Standard deviations of the prior [unit of each parameter]: `relative` times the robot
    file's value, with floors where a value is zero or small: 1 % of the body's mass [kg], 2 mm
    times its mass for the first moments, 0.001 m^2 times its mass for the inertias; 0.01 Nm for
    Coulomb terms and offsets, 1e-4 Nm s/rad for viscous friction, 1e-6 kg m^2 for rotors."""
    prior = model.prior
    s = np.empty_like(prior)
    for b in range(6):
        m = max(prior[10 * b], 1.0)
        floors = np.r_[0.01 * m, np.full(3, 0.002 * m), np.full(6, 0.001 * m)]
        s[10 * b : 10 * b + 10] = np.maximum(relative["body"] * np.abs(prior[10 * b : 10 * b + 10]), floors)
    for k, p in enumerate(model.parameters[60:], start=60):
        kind = p.name.split(".")[1]
        if kind == "rotor_inertia":
            s[k] = max(relative["rotor_inertia"] * prior[k], 1e-6)
        elif kind == "scale":
            s[k] = relative["scale"]
        else:
            floor = 1e-4 if kind == "viscous" else 0.01
            s[k] = max(relative["friction"] * abs(prior[k]), floor)
    return s


def physical(st: Stack, model: TorqueModel, base: BaseParameters, max_evaluations: int = 400) -> Estimate:
    """The physically consistent maximum a posteriori estimate (see the module's docstring).
    The weights per axis come from the residual of a least-squares fit of the base parameters
    (what the model cannot explain): its deviation and its share of independent samples."""
    prior, sp = model.prior, prior_sigma(model)
    Wb = st.W[:, base.independent]
    unexplained = Wb @ np.linalg.lstsq(Wb, st.y, rcond=1e-10)[0] - st.y
    axis_sigma = np.array([unexplained[st.axis == i].std() for i in range(6)])
    share = np.array([_independent_share(unexplained[st.axis == i]) for i in range(6)])
    w = np.sqrt(share) / np.maximum(axis_sigma, 1e-12)
    A, b = st.W * w[st.axis, None], st.y * w[st.axis]
    Q, R = np.linalg.qr(A)  # the data enter only through R and Q^T b: p rows instead of r
    z = Q.T @ b
    p = len(prior)
    lower = np.full(p, -np.inf)
    for k, par in enumerate(model.parameters[60:], start=60):
        if par.name.split(".")[1] in ("rotor_inertia", "viscous", "coulomb", "second_coulomb", "stribeck", "scale"):
            lower[k] = 0.0
    # Start from the prior-regularised linear solution, lifted into the feasible set.
    P = np.diag(1.0 / sp)
    start = np.linalg.lstsq(np.vstack([R, P]), np.concatenate([z, P @ prior]), rcond=None)[0]
    x0 = np.concatenate(
        [
            np.concatenate([_factor(start[10 * i : 10 * i + 10]) for i in range(6)]),
            np.maximum(start[60:], np.where(np.isfinite(lower[60:]), 0.0, -np.inf)),
        ]
    )
    bounds = (np.r_[np.full(60, -np.inf), lower[60:]], np.full(p, np.inf))

    def theta_and_jacobian(x):
        theta, jac = np.empty(p), np.zeros((p, p))
        for i in range(6):
            theta[10 * i : 10 * i + 10], jac[10 * i : 10 * i + 10, 10 * i : 10 * i + 10] = _body_and_jacobian(
                x[10 * i : 10 * i + 10]
            )
        theta[60:] = x[60:]
        jac[60:, 60:] = np.eye(p - 60)
        return theta, jac

    def residual(x):
        theta, _ = theta_and_jacobian(x)
        return np.concatenate([R @ theta - z, (theta - prior) / sp])

    def jacobian(x):
        _, jac = theta_and_jacobian(x)
        return np.vstack([R @ jac, jac / sp[:, None]])

    solution = least_squares(
        residual, x0, jac=jacobian, bounds=bounds, method="trf", x_scale="jac", max_nfev=max_evaluations
    )
    theta, _ = theta_and_jacobian(solution.x)
    # Posterior covariance of theta, linearised (active bounds ignored).
    information = R.T @ R + np.diag(1.0 / sp**2)
    cov = np.linalg.inv(information)
    Wb = A[:, base.independent]
    beta = base.beta(theta)
    T = np.zeros((len(base.independent), p))
    T[np.arange(len(base.independent)), base.independent] = 1.0
    if len(base.dependent):
        T[:, base.dependent] = base.K
    beta_sigma = np.sqrt(np.maximum(np.diag(T @ cov @ T.T), 0.0))
    s = np.linalg.svd(Wb / np.maximum(np.linalg.norm(Wb, axis=0), 1e-300), compute_uv=False)
    notes = [
        f"data weight per axis: inverse residual deviation times the square root of the share of "
        f"independent samples {np.round(share, 4).tolist()}"
    ]
    if not solution.success:
        notes.append(f"the solver stopped after {solution.nfev} evaluations: {solution.message}")
    return Estimate(
        "physical",
        theta,
        np.sqrt(np.maximum(np.diag(cov), 0.0)),
        beta,
        beta_sigma,
        float(s[0] / s[-1]) if s[-1] > 0 else float("inf"),
        axis_sigma,
        notes,
    )


def estimate(st: Stack, model: TorqueModel, base: BaseParameters, method: str) -> Estimate:
    """The estimate of `method` (``ols``, ``wls`` or ``physical``)."""
    if method not in METHODS:
        raise ServoarmError(f"--method {method!r} is not one of {', '.join(METHODS)}")
    if len(st.y) < 2 * len(base.independent):
        raise ServoarmError(
            f"{len(st.y)} moving samples (rows over all axes) are too few for "
            f"{len(base.independent)} base parameters (at least twice as many are needed)"
        )
    if method in ("ols", "wls"):
        return ordinary(st, model, base, weighted=method == "wls")
    return physical(st, model, base)
