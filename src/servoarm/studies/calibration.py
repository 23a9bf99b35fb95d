"""Kinematic calibration from tracker measurements: DH errors, the measurement frame of each
setup (tracker -> robot base), the target frame (flange -> measured point or frame), encoder
offsets and, optionally, joint compliance under gravity.

Measurement model of row r of setup k (SI units, DH angles)::

    T_meas_target = T_k * FK(q_r - c * g(q_r); DH + dDH) * T_target

with T_k the pose of the DH base in the measurement frame of setup k, g(q) the holding torque of
gravity and payload [Nm] (the robot's inertials) and c the joint compliance [rad/Nm] (1 over
the stiffness). The DH theta-offset errors are the encoder offsets. The fit is Levenberg-Marquardt
style (scipy's trust-region least squares) with a robust loss on residuals weighted by the
measurement's stated uncertainty; parameters the data cannot see are found by a pivoted QR of the
identification Jacobian and fixed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .. import _core
from ..io.errors import ServoarmError
from ..model.dynamics import BodyInertia
from ..model.robot import Robot

DH_NAMES = ("a", "d", "alpha", "theta")
FRAME_NAMES = ("x", "y", "z", "rx", "ry", "rz")
# Prior standard deviations of the corrections (a regularisation that keeps directions the data
# barely see near the data sheet): lengths [m], angles [rad], compliance [rad/Nm]. Generous for
# lengths and angles (data sheets are good to about a millimetre), tight for the compliance,
# 2e-5 rad/Nm = a stiffness of 5e4 Nm/rad (UR10 base joints, fitted here: 1e5 Nm/rad and more).
PRIOR_SIGMA = {"length": 5e-3, "angle": 5e-3, "compliance": 2e-5}
RANK_TOLERANCE = 1e-6  # part of a unit Jacobian column outside the span of the others below which it is unseen
PLANE_TOLERANCE = 1e-3  # [m] RMS distance from the best plane below which the poses are degenerate


@dataclass(frozen=True)
class MeasuredPoses:
    """One measurement setup: DH joint angles q (n, 6) [rad]; measured positions (n, 3) [m] and
    rotations (n, 3, 3) or None, in the setup's measurement frame; their stated standard
    deviations (n, 3) [m] and [rad] (rotation vector components) or None; source names the file."""

    source: str
    q: np.ndarray
    position: np.ndarray
    rotation: Optional[np.ndarray] = None
    position_std: Optional[np.ndarray] = None
    rotation_std: Optional[np.ndarray] = None

    def subset(self, rows) -> MeasuredPoses:
        """The rows `rows` (an index or boolean array) of this setup."""

        def pick(a):
            return None if a is None else a[rows]

        return MeasuredPoses(
            self.source,
            self.q[rows],
            self.position[rows],
            pick(self.rotation),
            pick(self.position_std),
            pick(self.rotation_std),
        )

    @property
    def n(self) -> int:
        return len(self.q)


def measured_poses(recording, pose: Optional[str] = None) -> MeasuredPoses:
    """The measured poses of a column-map recording (:func:`servoarm.io.columnmap.load_recording`):
    the pose series `pose`, by default the one with role ``measured``."""
    measured = {name: p for name, p in recording.poses.items() if p.role == "measured"}
    if pose is None:
        if len(measured) != 1:
            raise ServoarmError(
                f"{recording.source}: the column map has {len(measured)} poses with role "
                f"'measured' ({', '.join(measured) or 'none'}); name the one to fit"
            )
        pose = next(iter(measured))
    if pose not in recording.poses:
        raise ServoarmError(
            f"{recording.source}: the column map has no pose '{pose}' (it has {', '.join(recording.poses) or 'none'})"
        )
    p = recording.poses[pose]
    return MeasuredPoses(
        recording.source,
        recording.joint_angles(prefer="motor"),
        p.position,
        p.rotation,
        p.position_std,
        p.orientation_std,
    )


@dataclass(frozen=True)
class CalibrationOptions:
    """full_pose: fit orientations too (else positions only). compliance: fit the joint
    compliance under gravity. fix: parameter names held at their nominal values (see
    :attr:`CalibrationModel.names`). position_floor [m] and rotation_floor [rad]: added in
    quadrature to the stated uncertainty (the robot's repeatability; the tracker's own figure
    measures reading noise only). payload_mass [kg]: a point mass at the target (the probe), or
    None for the robot file's payload."""

    full_pose: bool = False
    compliance: bool = False
    fix: tuple[str, ...] = ()
    position_floor: float = 5e-5
    rotation_floor: float = 1e-4
    payload_mass: Optional[float] = None


def _frame(x6) -> np.ndarray:
    """4x4 transform of [x, y, z (m), rotation vector (rad)]."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec(x6[3:]).as_matrix()
    t[:3, 3] = x6[:3]
    return t


def _frame_vector(t) -> np.ndarray:
    return np.concatenate([t[:3, 3], Rotation.from_matrix(t[:3, :3]).as_rotvec()])


def _kabsch(a, b) -> np.ndarray:
    """The rigid transform T (4x4) that best maps points a (n, 3) onto b (n, 3)."""
    ca, cb = a.mean(0), b.mean(0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    t = np.eye(4)
    t[:3, :3] = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    t[:3, 3] = cb - t[:3, :3] @ ca
    return t


def check_poses(data: MeasuredPoses, full_pose: bool) -> None:
    """Refuse data that cannot be fitted: non-finite values, orientations missing for a
    full-pose fit, and poses that all lie in one plane (the frame is then undetermined)."""
    arrays = {"joint angles": data.q, "positions": data.position}
    if full_pose:
        if data.rotation is None:
            raise ServoarmError(
                f"{data.source}: a full-pose fit needs measured orientations, and the column map "
                "gives none; fit positions only"
            )
        arrays["rotations"] = data.rotation
    for name, values in arrays.items():
        bad = ~np.isfinite(values.reshape(len(values), -1)).all(axis=1)
        if bad.any():
            raise ServoarmError(
                f"{data.source}: {name} of pose {int(np.argmax(bad))} are not finite ({int(bad.sum())} such poses)"
            )
    centred = data.position - data.position.mean(axis=0)
    thickness = np.linalg.svd(centred, compute_uv=False)[-1] / np.sqrt(max(data.n, 1))
    if data.n < 4 or thickness < PLANE_TOLERANCE:
        raise ServoarmError(
            f"{data.source}: the {data.n} measured positions lie within {thickness * 1e3:.3g} mm "
            f"(RMS) of one plane: calibration needs poses spread in all three directions "
            f"(at least {PLANE_TOLERANCE * 1e3:g} mm out of every plane)"
        )


class CalibrationModel:
    """The parameters and the prediction of the measurement model for some setups.

    Parameter vector: 24 DH corrections (a1..a6, d1..d6 [m], alpha1..alpha6, theta1..theta6
    [rad], in this order per joint: a1, d1, alpha1, theta1, a2, ...), then per setup k the frame
    correction ``frame<k>.x .. frame<k>.rz`` [m, rad], then the target ``target.x, .y, .z`` [m]
    (and ``target.rx .. .rz`` [rad] for full poses), then ``compliance1 .. 6`` [rad/Nm] if asked.
    """

    def __init__(self, robot: Robot, setups: list[MeasuredPoses], options: CalibrationOptions):
        self.robot, self.setups, self.options = robot, setups, options
        self.names = [f"{k}{i + 1}" for i in range(6) for k in DH_NAMES]
        kinds = ["length", "length", "angle", "angle"] * 6
        for k in range(len(setups)):
            self.names += [f"frame{k}.{n}" for n in FRAME_NAMES]
            kinds += [None] * 6
        target = FRAME_NAMES if options.full_pose else FRAME_NAMES[:3]
        self.names += [f"target.{n}" for n in target]
        kinds += [None] * len(target)
        self.holding, self.payload_position = None, np.zeros(3)
        if options.compliance:
            self.names += [f"compliance{i + 1}" for i in range(6)]
            kinds += ["compliance"] * 6
        self.prior = np.array([PRIOR_SIGMA[k] if k else np.inf for k in kinds])
        self.x0 = np.zeros(len(self.names))
        self.x0[self.index("target.x") : self.index("target.x") + len(target)] = _frame_vector(robot.tool)[
            : len(target)
        ]
        if options.compliance:
            dyn = robot.require_dynamics()
            stiffness = dyn.elasticity.stiffness if dyn.elasticity is not None else np.full(6, np.inf)
            self.x0[self.index("compliance1") :] = np.where(np.isfinite(stiffness), 1.0 / stiffness, 0.0)
        self._initial_frames = [np.eye(4)] * len(setups)
        unknown = [n for n in options.fix if n not in self.names]
        if unknown:
            raise ServoarmError(f"--fix {unknown[0]}: no such parameter; the parameters are {', '.join(self.names)}")

    def index(self, name: str) -> int:
        return self.names.index(name)

    def unpack(self, x, k: int):
        """DH rows (6, 4), base (world = measurement frame of setup k), tool (4, 4), compliance (6,)."""
        dh = self.robot.dh + x[:24].reshape(6, 4)
        i = 24 + 6 * k
        base = self._initial_frames[k] @ _frame(x[i : i + 6])
        t = self.index("target.x")
        tool = _frame(np.concatenate([x[t : t + 3], x[t + 3 : t + 6] if self.options.full_pose else np.zeros(3)]))
        compliance = x[self.index("compliance1") :] if self.options.compliance else np.zeros(6)
        return dh, base, tool, compliance

    def set_holding_torques(self, target_position) -> None:
        """Holding torques g(q) [Nm] of every row, with the payload at the target position [m]."""
        self.payload_position = np.asarray(target_position, float)
        self.holding = [self.holding_torques(s.q) for s in self.setups]

    def holding_torques(self, q) -> np.ndarray:
        """Holding torques (n, 6) [Nm] at joint angles q (n, 6) [rad] under gravity and the payload
        (options.payload_mass at the target, else the robot file's); the robot is left as it is."""
        robot = self.robot
        if self.options.payload_mass is not None:  # a copy with it: the robot given stays as it is
            robot = robot.with_payload(BodyInertia.point_mass(self.options.payload_mass, self.payload_position))
        dyn = robot.require_dynamics()
        return np.array([dyn.holding_torque(x) for x in q])

    def predict(self, x, k: int, data: Optional[MeasuredPoses] = None, holding=None):
        """Predicted target poses (n, 4, 4) of setup k (or of `data` measured in setup k's frame)."""
        dh, base, tool, compliance = self.unpack(x, k)
        data = self.setups[k] if data is None else data
        q = data.q
        if self.options.compliance:
            q = q - compliance * (self.holding[k] if holding is None else holding)
        return _core.DHChain(dh, base, tool).tcp_batch(np.ascontiguousarray(q))

    def weights(self, data: MeasuredPoses):
        """1 / sigma per row and coordinate: positions (n, 3) [1/m], rotations (n, 3) [1/rad]."""
        o = self.options
        pos_std = np.zeros((data.n, 3)) if data.position_std is None else data.position_std
        rot_std = np.zeros((data.n, 3)) if data.rotation_std is None else data.rotation_std
        return 1.0 / np.hypot(pos_std, o.position_floor), 1.0 / np.hypot(rot_std, o.rotation_floor)

    def residuals(self, x, k: int, data=None, holding=None) -> np.ndarray:
        """Weighted residuals of setup k (n * 3 or n * 6 values, dimensionless)."""
        data = self.setups[k] if data is None else data
        t = self.predict(x, k, data, holding)
        wp, wr = self.weights(data)
        r = [((t[:, :3, 3] - data.position) * wp).ravel()]
        if self.options.full_pose:
            err = Rotation.from_matrix(np.einsum("nji,njk->nik", data.rotation, t[:, :3, :3])).as_rotvec()
            r.append((err * wr).ravel())
        return np.concatenate(r)

    def all_residuals(self, x) -> np.ndarray:
        return np.concatenate([self.residuals(x, k) for k in range(len(self.setups))])

    def initialise_frames(self) -> None:
        """Each setup's measurement frame from a rigid fit of the nominal target positions to the
        measured ones (Kabsch), so that the corrections start small."""
        for k, s in enumerate(self.setups):
            self._initial_frames[k] = np.eye(4)
            nominal = self.predict(self.x0, k, holding=np.zeros_like(s.q))
            self._initial_frames[k] = _kabsch(nominal[:, :3, 3], s.position)
            if self.options.full_pose:
                # The target's rotation: the mean of the rotation error in the target frame.
                r = np.einsum("nji,njk->nik", self._initial_frames[k][None, :3, :3] @ nominal[:, :3, :3], s.rotation)
                u, _, vt = np.linalg.svd(r.sum(axis=0))
                t = self.index("target.rx")
                self.x0[t : t + 3] = Rotation.from_matrix(u @ np.diag([1, 1, np.linalg.det(u @ vt)]) @ vt).as_rotvec()


def deflected_joints(robot: Robot, q) -> np.ndarray:
    """Link-side joint angles (n, 6) [rad] of motor-side angles q (n, 6) [rad] under gravity and
    payload: q - g(q) / stiffness on the joints with an elasticity block (the others rigid). The
    FK of a calibrated robot file with compliance takes these angles."""
    q = robot.checked_joints(q).reshape(-1, 6)
    dyn = robot.dynamics
    if dyn is None or dyn.elasticity is None or not dyn.elasticity.any_elastic:
        return q
    compliance = np.where(dyn.elasticity.elastic, 1.0 / dyn.elasticity.stiffness, 0.0)
    return q - compliance * np.array([dyn.holding_torque(x) for x in q])


@dataclass
class FitResult:
    """x: the parameter vector; sigma: its standard deviations (0 where fixed); free: which were
    fitted; fixed: name -> why; condition: of the scaled identification Jacobian of the free ones."""

    x: np.ndarray
    sigma: np.ndarray
    free: np.ndarray
    fixed: dict[str, str]
    condition: float
    robust_scale: float
    iterations: int


def _fit(model: CalibrationModel, x0, free, loss="linear", f_scale=1.0):
    prior_idx = np.flatnonzero(free & np.isfinite(model.prior))

    def fun(xf):
        x = x0.copy()
        x[free] = xf
        return np.concatenate([model.all_residuals(x), (x[prior_idx] - model.x0[prior_idx]) / model.prior[prior_idx]])

    lower = np.where([n.startswith("compliance") for n in model.names], 0.0, -np.inf)[free]
    start = np.clip(x0[free], lower, np.inf)
    sol = least_squares(
        fun, start, bounds=(lower, np.inf), loss=loss, f_scale=f_scale, x_scale="jac", method="trf", max_nfev=200
    )
    x = x0.copy()
    x[free] = sol.x
    return x, sol


def identification_jacobian(model: CalibrationModel, x, step: float = 1e-7) -> np.ndarray:
    """d(weighted residuals)/d(parameters) at x, by forward differences (step in m or rad)."""
    r0 = model.all_residuals(x)
    jac = np.empty((len(r0), len(x)))
    for i in range(len(x)):
        xi = x.copy()
        # A compliance [rad/Nm] acts through torques of about 100 Nm.
        xi[i] += step * (1e-2 if model.names[i].startswith("compliance") else 1.0)
        jac[:, i] = (model.all_residuals(xi) - r0) / (xi[i] - x[i])
    return jac


def unseen_parameters(jac: np.ndarray, names: list[str], candidates: np.ndarray) -> dict[str, str]:
    """Parameters among `candidates` (bool) that the data cannot see, by a QR decomposition of the
    column-scaled Jacobian in order of priority (frames and target first, since every setup needs
    them, then the DH rows joint by joint, then the compliance): a column is kept if it is not
    within RANK_TOLERANCE of the span of those kept before it. Each one left out is named with
    the kept parameters it moves together with."""
    order = sorted(
        np.flatnonzero(candidates),
        key=lambda i: (not names[i].startswith(("frame", "target")), names[i].startswith("compliance"), i),
    )
    unseen, kept = {}, []
    basis = np.zeros((jac.shape[0], 0))
    for i in order:
        norm = np.linalg.norm(jac[:, i])
        if norm == 0:
            unseen[names[i]] = "the measurements do not depend on it"
            continue
        col = jac[:, i] / norm
        coef = basis.T @ col
        rest = col - basis @ coef
        rest -= basis @ (basis.T @ rest)  # a second pass keeps the basis orthogonal
        if np.linalg.norm(rest) > RANK_TOLERANCE:
            basis = np.column_stack([basis, rest / np.linalg.norm(rest)])
            kept.append(i)
            continue
        scaled = jac[:, kept] / np.linalg.norm(jac[:, kept], axis=0)
        weights = np.linalg.lstsq(scaled, col, rcond=None)[0]
        partners = [names[kept[j]] for j in np.argsort(-np.abs(weights))[:3] if abs(weights[j]) > 1e-3]
        unseen[names[i]] = "not identifiable from these data: it acts like a combination of " + ", ".join(partners)
    return unseen


def fit_calibration(model: CalibrationModel) -> tuple[FitResult, FitResult]:
    """Fit the nominal model (frames and target only) and then the calibration.

    Returns
    -------
    nominal, calibrated : FitResult
        The nominal robot with only the measurement frames and the target fitted (the baseline),
        and the full calibration (robust loss; unseen and user-fixed parameters held).
    """
    o = model.options
    target = slice(model.index("target.x"), model.index("target.x") + 3)
    if o.compliance:
        model.set_holding_torques(model.x0[target])
    model.initialise_frames()
    frames = np.array([n.startswith(("frame", "target")) for n in model.names])
    x_frames, sol_f = _fit(model, model.x0.copy(), frames)
    if o.compliance:  # again, with the payload at the fitted target
        model.set_holding_torques(x_frames[target])
    nominal = _result(model, x_frames, frames, {}, sol_f, 1.0)

    fixed = {name: "fixed by the user (--fix)" for name in o.fix}
    candidates = np.array([n not in fixed for n in model.names])
    jac = identification_jacobian(model, x_frames)
    fixed.update(unseen_parameters(jac, model.names, candidates))
    free = np.array([n not in fixed for n in model.names])
    n_poses = sum(s.n for s in model.setups)
    if n_poses < free.sum():
        raise ServoarmError(
            f"{n_poses} poses for {int(free.sum())} free parameters: give at least "
            f"{int(free.sum())} poses, or fix parameters with --fix"
        )
    # A first least-squares pass finds the residual scale; the robust pass then down-weights
    # rows beyond 3 of it (glitches of the tracker) without letting them pull the fit.
    x_ls, _ = _fit(model, x_frames, free)
    r = model.all_residuals(x_ls)
    scale = 3.0 * 1.4826 * float(np.median(np.abs(r - np.median(r))))
    x, sol = _fit(model, x_ls, free, loss="soft_l1", f_scale=scale)
    return nominal, _result(model, x, free, fixed, sol, scale)


def _result(model, x, free, fixed, sol, scale) -> FitResult:
    jac = sol.jac
    m, n = jac.shape
    dof = max(m - n, 1)
    s2 = 2.0 * sol.cost / dof
    col = np.linalg.norm(jac, axis=0)
    col[col == 0] = 1.0
    sv = np.linalg.svd(jac / col, compute_uv=False)
    cov = np.linalg.pinv(jac.T @ jac) * s2
    sigma = np.zeros(len(x))
    sigma[free] = np.sqrt(np.clip(np.diag(cov), 0, None))
    return FitResult(x, sigma, free, fixed, float(sv[0] / sv[-1]), scale, int(sol.nfev))


def position_errors(
    model: CalibrationModel, x, k: int, data: Optional[MeasuredPoses] = None, holding=None
) -> np.ndarray:
    """Distance [m] between the predicted and the measured position of every row."""
    data = model.setups[k] if data is None else data
    return np.linalg.norm(model.predict(x, k, data, holding)[:, :3, 3] - data.position, axis=1)


def error_stats(err_m: np.ndarray) -> dict:
    """Mean, RMS and max of position errors, in mm."""
    mm = np.asarray(err_m) * 1e3
    return {
        "rows": int(len(mm)),
        "mean_mm": float(mm.mean()),
        "rms_mm": float(np.sqrt(np.mean(mm**2))),
        "max_mm": float(mm.max()),
    }


@dataclass
class Calibration:
    """The result of :func:`calibrate`: the model, the nominal (frames only) and the calibrated fit."""

    model: CalibrationModel
    nominal: FitResult
    calibrated: FitResult
    validation: list = field(default_factory=list)

    def validate(self, data: MeasuredPoses, refit_frame: bool = False) -> dict:
        """Position errors before and after on poses that were not fitted, measured in the frame
        of the first setup or (refit_frame) in a frame of their own fitted to them (6 parameters,
        all else held): the nominal model's and the calibrated model's, in mm."""
        check_poses(data, False)
        holding = self.model.holding_torques(data.q) if self.model.options.compliance else None
        out = {"source": data.source, "frame": "refitted" if refit_frame else "of the first data file"}
        for key, fit in (("before", self.nominal), ("after", self.calibrated)):
            x = fit.x
            if refit_frame:
                x = refit_measurement_frame(self.model, x, data, holding)
            out[key] = error_stats(position_errors(self.model, x, 0, data, holding))
        self.validation.append(out)
        return out


def refit_measurement_frame(model: CalibrationModel, x, data: MeasuredPoses, holding=None) -> np.ndarray:
    """x with the first setup's frame fitted to `data` (a new placement of the tracker)."""
    base = model.unpack(x, 0)[1]
    nominal = model.predict(x, 0, data, holding)
    start = _kabsch(nominal[:, :3, 3], data.position) @ base
    i = 24
    x = x.copy()
    saved = model._initial_frames[0]
    try:
        model._initial_frames[0] = start
        x[i : i + 6] = 0.0

        def fun(f):
            xf = x.copy()
            xf[i : i + 6] = f
            return ((model.predict(xf, 0, data, holding)[:, :3, 3] - data.position) * 1e3).ravel()

        x[i : i + 6] = least_squares(fun, np.zeros(6), loss="soft_l1", f_scale=0.2).x
        # Express the result relative to the saved initial frame, so x stays consistent with it.
        x[i : i + 6] = _frame_vector(np.linalg.inv(saved) @ start @ _frame(x[i : i + 6]))
    finally:
        model._initial_frames[0] = saved
    return x


def calibrate(
    robot: Robot, setups: list[MeasuredPoses], options: CalibrationOptions = CalibrationOptions()
) -> Calibration:
    """Calibrate `robot` from measured poses of one or more setups (each its own tracker frame).

    Parameters
    ----------
    robot : Robot
        The nominal robot (its DH rows, tool as the first guess of the target, inertials for
        the compliance).
    setups : list of MeasuredPoses
        The fitted measurements; each has its own measurement frame.
    options : CalibrationOptions

    Returns
    -------
    Calibration
        With the nominal (frames only) and calibrated fits; see :meth:`Calibration.validate`.
    """
    if not setups:
        raise ServoarmError("no measured poses to calibrate from")
    for s in setups:
        check_poses(s, options.full_pose)
    model = CalibrationModel(robot, setups, options)
    nominal, calibrated = fit_calibration(model)
    return Calibration(model, nominal, calibrated)
