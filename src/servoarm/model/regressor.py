"""The linear model of the motor torques: tau_motor = Y(q, qd, qdd) theta + tau_known.

Columns of Y, per parameter of theta (all on the motor side, as the drives measure):

- links 1-5 and the payload: the ten inertial parameters of each body (Pinocchio's
  ``computeJointTorqueRegressor``): mass m [kg], first moments m*c_x, m*c_y, m*c_z [kg m] and
  the inertia about the frame origin I_xx, I_xy, I_yy, I_xz, I_yz, I_zz [kg m^2], in DH frame i
  (the payload in the flange frame, DH frame 6), divided by the gear ratio;
- rotor inertia J [kg m^2]: G * qdd; viscous friction [Nm s/rad]: w = G * qd; Coulomb friction
  [Nm]: tanh(w / smoothing_speed) (a smooth zero crossing); the offset [Nm]: 1; where the robot
  file has them, the second Coulomb term and the Stribeck term with their speeds held;
- the balancer's scale [-]: the balancer torque of the robot file / G, so that the scale
  multiplies its stiffness (spring) or gas mass (gas), in which the torque is linear.

Link 6 itself is held at the robot file's values (tau_known): with a payload on the flange the
two cannot be told apart, so what the data add to link 6 is reported as the payload.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from .dynamics import BodyInertia

BODY_PARAMETERS = (
    ("m", "kg", "mass"),
    ("mx", "kg m", "first moment m*c_x"),
    ("my", "kg m", "first moment m*c_y"),
    ("mz", "kg m", "first moment m*c_z"),
    ("Ixx", "kg m^2", "inertia I_xx about the frame origin"),
    ("Ixy", "kg m^2", "inertia I_xy about the frame origin"),
    ("Iyy", "kg m^2", "inertia I_yy about the frame origin"),
    ("Ixz", "kg m^2", "inertia I_xz about the frame origin"),
    ("Iyz", "kg m^2", "inertia I_yz about the frame origin"),
    ("Izz", "kg m^2", "inertia I_zz about the frame origin"),
)
BODIES = ("link1", "link2", "link3", "link4", "link5", "payload")


@dataclass(frozen=True)
class Parameter:
    """One column of the regressor: its name (``link2.mx``, ``axis3.viscous``), unit and meaning."""

    name: str
    unit: str
    meaning: str


def body_parameters(body: BodyInertia) -> np.ndarray:
    """The ten inertial parameters of `body` about its frame's origin (Pinocchio's order)."""
    return pin.Inertia(body.mass, np.asarray(body.com, float), np.asarray(body.inertia, float)).toDynamicParameters()


def body_from_parameters(p) -> BodyInertia:
    """The BodyInertia (mass, centre of mass, inertia about it) of ten inertial parameters."""
    m = float(p[0])
    com = np.asarray(p[1:4], float) / m if m > 0 else np.zeros(3)
    i_origin = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]], float)
    inertia = i_origin + m * (skew(com) @ skew(com))  # parallel axes back to the centre of mass
    return BodyInertia(m, com, 0.5 * (inertia + inertia.T))


def skew(v) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]], float)


def transform_parameters(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The (10, 10) matrix that turns inertial parameters given in a frame B into those in a
    frame A, where B sits at (rotation, translation) in A. Linear: m' = m, h' = R h + m p,
    I' = R I R^T - S(R h) S(p) - S(p) S(R h) - m S(p)^2 (I about the origin)."""
    out = np.zeros((10, 10))
    p = np.asarray(translation, float)
    for k in range(10):
        e = np.zeros(10)
        e[k] = 1.0
        m, h = e[0], rotation @ e[1:4]
        i = np.array([[e[4], e[5], e[7]], [e[5], e[6], e[8]], [e[7], e[8], e[9]]])
        i2 = rotation @ i @ rotation.T - skew(h) @ skew(p) - skew(p) @ skew(h) - m * skew(p) @ skew(p)
        out[:, k] = [m, *(h + m * p), i2[0, 0], i2[0, 1], i2[1, 1], i2[0, 2], i2[1, 2], i2[2, 2]]
    return out


class TorqueModel:
    """The regressor of one robot (built from its robot file's kinematics and dynamics).

    Parameters
    ----------
    robot : Robot
        With a dynamics block: its values are the prior and the parameters held (link 6).
    stribeck : bool
        Identify the Stribeck amplitude too (its speed held at the robot file's value).
    """

    def __init__(self, robot, stribeck: bool = False):
        dyn = robot.require_dynamics()
        self.robot = robot
        self.gear = dyn.drive.gear_ratio.copy()
        self.frictions = [d.friction for d in dyn.spec.drives]
        # Stribeck terms where asked for, or where the robot file has one (so that predictions keep it).
        self.stribeck = [stribeck or f.stribeck > 0 for f in self.frictions]
        self.balancer = dyn.spec.balancer
        self.model = pin.Model()
        self.model.gravity.linear = dyn.gravity
        parent, place = 0, robot.base
        self._to_joint = []  # per body: (10, 10) DH-frame parameters -> joint-frame parameters
        for i in range(6):
            fixed = np.asarray(robot.chain.link(i, 0.0))  # DH frame i in the frame of joint i
            jid = self.model.addJoint(parent, pin.JointModelRZ(), pin.SE3(place[:3, :3], place[:3, 3]), f"joint{i + 1}")
            self.model.appendBodyToJoint(jid, pin.Inertia.Zero(), pin.SE3.Identity())
            self._to_joint.append(transform_parameters(fixed[:3, :3], fixed[:3, 3]))
            parent, place = jid, fixed
        self.data = self.model.createData()
        self.link6 = body_parameters(dyn.links[5])
        self.parameters = self._parameters()
        self.prior = self._prior(dyn)

    def _parameters(self) -> list[Parameter]:
        out = []
        for body in BODIES:
            where = "flange frame" if body == "payload" else f"DH frame {body[-1]}"
            out += [
                Parameter(f"{body}.{n}", u, f"{body.replace('link', 'link ')} {m} ({where})")
                for n, u, m in BODY_PARAMETERS
            ]
        for i in range(6):
            a = f"axis {i + 1}"
            out.append(Parameter(f"axis{i + 1}.rotor_inertia", "kg m^2", f"{a} rotor inertia (motor side)"))
            out.append(Parameter(f"axis{i + 1}.viscous", "Nm s/rad", f"{a} viscous friction (motor side)"))
            out.append(Parameter(f"axis{i + 1}.coulomb", "Nm", f"{a} Coulomb friction (motor side)"))
            out.append(Parameter(f"axis{i + 1}.offset", "Nm", f"{a} friction offset (direction-independent)"))
            if self.frictions[i].second_coulomb > 0:
                out.append(Parameter(f"axis{i + 1}.second_coulomb", "Nm", f"{a} second Coulomb term (motor side)"))
            if self.stribeck[i]:
                out.append(Parameter(f"axis{i + 1}.stribeck", "Nm", f"{a} Stribeck amplitude (motor side)"))
        if self.balancer is not None:
            what = "gas mass" if self.balancer.kind == "gas" else "stiffness"
            out.append(Parameter("balancer.scale", "1", f"balancer {what} over the robot file's"))
        return out

    def _prior(self, dyn) -> np.ndarray:
        values = []
        for i in range(5):
            values += list(body_parameters(dyn.links[i]))
        values += list(body_parameters(dyn.payload) if dyn.payload is not None else np.zeros(10))
        by_name = {}
        for i, (d, f) in enumerate(zip(dyn.spec.drives, self.frictions)):
            by_name.update(
                {
                    f"axis{i + 1}.rotor_inertia": d.rotor_inertia,
                    f"axis{i + 1}.viscous": f.viscous,
                    f"axis{i + 1}.coulomb": f.coulomb,
                    f"axis{i + 1}.offset": f.offset,
                    f"axis{i + 1}.second_coulomb": f.second_coulomb,
                    f"axis{i + 1}.stribeck": f.stribeck,
                }
            )
        by_name["balancer.scale"] = 1.0
        values += [by_name[p.name] for p in self.parameters[60:]]
        return np.array(values, float)

    def index(self, name: str) -> int:
        return next(k for k, p in enumerate(self.parameters) if p.name == name)

    def regressor(self, q, qd, qdd) -> tuple[np.ndarray, np.ndarray]:
        """The regressor (n, 6, p) of the motor torques [Nm] and the known part (n, 6) [Nm]
        (link 6 as in the robot file) along joint angles, speeds, accelerations (n, 6)."""
        q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
        n = len(q)
        rigid = np.empty((n, 6, 60))
        for k in range(n):
            rigid[k] = pin.computeJointTorqueRegressor(self.model, self.data, q[k], qd[k], qdd[k])
        rigid /= self.gear[None, :, None]
        # Bodies given in DH frame i: Y_DH = Y_joint T_i.
        bodies = [rigid[:, :, 10 * i : 10 * i + 10] @ self._to_joint[i] for i in range(6)]
        known = bodies[5] @ self.link6
        columns = bodies  # link 1-5, then the payload on link 6
        w = self.gear * qd
        for i in range(6):
            f = self.frictions[i]
            block = [self.gear[i] * qdd[:, i], w[:, i], np.tanh(w[:, i] / f.smoothing_speed), np.ones(n)]
            if f.second_coulomb > 0:
                block.append(np.tanh(w[:, i] / f.second_smoothing_speed))
            if self.stribeck[i]:
                block.append(np.exp(-((w[:, i] / f.stribeck_speed) ** 2)) * np.tanh(w[:, i] / f.smoothing_speed))
            axis = np.zeros((n, 6, len(block)))
            axis[:, i, :] = np.column_stack(block)
            columns.append(axis)
        if self.balancer is not None:
            dyn = self.robot.dynamics
            balancer = np.array([dyn.balancer_torque(x) for x in q])
            columns.append((-balancer / self.gear)[:, :, None])  # servoarm's joint torque is rnea - balancer
        return np.concatenate(columns, axis=2), known

    def joint_part(self, Y: np.ndarray, known: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Joint-side torques [Nm] of the links, payload and balancer (no rotor, no friction)."""
        rigid = np.zeros(len(self.parameters), bool)
        rigid[:60] = True
        if self.balancer is not None:
            rigid[-1] = True
        return (Y[:, :, rigid] @ theta[rigid] + known) * self.gear


@dataclass(frozen=True)
class BaseParameters:
    """Base parameters beta = theta[independent] + K theta[dependent] (QR with pivoting): the
    combinations of theta that the joint torques depend on, each with its grouping in words."""

    independent: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    unseen: list[int]  # structural columns that no motion moves (all zero)

    def beta(self, theta: np.ndarray) -> np.ndarray:
        return theta[self.independent] + self.K @ theta[self.dependent]

    def theta(self, beta: np.ndarray, prior: np.ndarray) -> np.ndarray:
        """A full parameter vector with these base parameters: the dependent ones at `prior`."""
        out = prior.copy()
        out[self.independent] = beta - self.K @ prior[self.dependent]
        return out

    def describe(self, parameters: list[Parameter]) -> list[str]:
        """Each base parameter in words, e.g. ``link2.mx + 1.15 m * link3.m``."""
        out = []
        for j, col in enumerate(self.independent):
            terms = [parameters[col].name]
            for k, dep in enumerate(self.dependent):
                c = self.K[j, k]
                if abs(c) > 1e-9:
                    unit = _ratio_unit(parameters[col].unit, parameters[dep].unit)
                    terms.append(f"{'-' if c < 0 else '+'} {abs(c):.4g}{unit} * {parameters[dep].name}")
            out.append(" ".join(terms))
        return out


def _ratio_unit(a: str, b: str) -> str:
    if a == b:
        return ""
    return {("kg m", "kg"): " m", ("kg m^2", "kg m"): " m", ("kg m^2", "kg"): " m^2"}.get((a, b), f" {a}/({b})")


def _preference(parameters: list[Parameter]) -> list[int]:
    """Column order for the base parameters: a column that is a combination of earlier ones is
    grouped into them. Inertias come before first moments and masses, links before the payload
    and bodies before the drives, so that a grouping reads as the textbook's (``link2.Izz + ...
    * link3.m``) and a rotor inertia that only adds to a link's is grouped into it."""
    rank = {"I": 0, "m": 1}

    def key(k):
        head, name = parameters[k].name.split(".")
        if head in BODIES:
            return (0, BODIES.index(head), rank["I"] if name.startswith("I") else rank["m"], -len(name), k)
        return (1, 0, 0, 0, k)

    return sorted(range(len(parameters)), key=key)


def base_parameters(model: TorqueModel, samples: int = 200, tolerance: float = 1e-6, seed: int = 0) -> BaseParameters:
    """The structural base parameters of `model`: QR of its regressor at `samples` random states
    inside the joint limits, columns taken in a readable order (:func:`_preference`), each column
    scaled to unit norm; a column whose diagonal entry of R is below `tolerance` is a combination
    of the earlier ones."""
    rng = np.random.default_rng(seed)
    lo, hi = model.robot.lower, model.robot.upper
    q = lo + (hi - lo) * rng.random((samples, 6))
    Y, _ = model.regressor(q, rng.normal(size=(samples, 6)), rng.normal(size=(samples, 6)))
    W = Y.reshape(-1, Y.shape[2])
    norms = np.linalg.norm(W, axis=0)
    unseen = [int(k) for k in np.where(norms < 1e-12 * norms.max())[0]]
    order = [k for k in _preference(model.parameters) if k not in unseen]
    Ws = W[:, order] / norms[order]
    R = scipy.linalg.qr(Ws, mode="r")[0]
    keep = np.abs(np.diag(R)) > tolerance
    independent = np.array([k for k, ok in zip(order, keep) if ok], int)
    dependent = np.array([k for k, ok in zip(order, keep) if not ok], int)
    K = np.zeros((len(independent), len(dependent)))
    if len(dependent):
        Ks = np.linalg.lstsq(W[:, independent] / norms[independent], W[:, dependent] / norms[dependent], rcond=None)[0]
        Ks[np.abs(Ks) < 1e-6] = 0.0  # numerical noise, not a grouping
        K = Ks * norms[dependent][None, :] / norms[independent][:, None]
    return BaseParameters(independent, dependent, K, unseen)
