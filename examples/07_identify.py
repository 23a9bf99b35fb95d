"""Identify the KUKA KR300's dynamics from one real recording and check the result on the other:
the published model is the prior, the physically consistent estimate the result.
Run: python examples/07_identify.py"""

from pathlib import Path

import numpy as np

from servoarm.model.robot import Robot
from servoarm.studies.identification import identify, metrics

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "kuka-kr300"
COLUMNS = Path(__file__).parent / "columns" / "kuka-kr300.yaml"

robot = Robot.load("kuka-kr300-r2500-ultra")
fit = identify(robot, [DATA / "trajectory-A.csv"], COLUMNS, validate=[DATA / "trajectory-B.csv"])
print(
    f"{len(fit.base.independent)} base parameters of {len(fit.model.parameters)}, condition number "
    f"{fit.estimate.condition_number:.4g}"
)
names = [p.name for p in fit.model.parameters]
for name in ("payload.m", "axis2.viscous", "balancer.scale"):
    k = names.index(name)
    print(
        f"  {name}: {fit.estimate.theta[k]:.5g} ± {fit.estimate.theta_sigma[k]:.2g} "
        f"{fit.model.parameters[k].unit} (robot file: {fit.model.prior[k]:.5g})"
    )
validation = fit.validation[0]
ours = metrics(validation.torque_raw, fit.predict(validation), validation.moving)
published = metrics(validation.torque_raw, fit.predict(validation, fit.model.prior), validation.moving)
print("trajectory B, RMSE per axis [Nm] while moving:")
print("  identified on A:", np.round(ours["rmse_Nm"], 3))
print("  published model:", np.round(published["rmse_Nm"], 3))
