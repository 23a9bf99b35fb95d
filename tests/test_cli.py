import json
import subprocess

import numpy as np
import pytest
from conftest import SCRIPT

from servoarm.cli.main import main
from servoarm.twin.paper import P0, P1


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_robots_lists_the_bundled_robots(capsys):
    code, out, _ = run(capsys, "robots", "--json")
    names = {r["name"] for r in json.loads(out)}
    assert code == 0 and {"comau-nj130", "kuka-kr6-r700-sixx", "abb-irb2400"} <= names


def test_fk_json(capsys):
    code, out, _ = run(capsys, "fk", "comau-nj130", "0", "0", "0", "0", "0", "0", "--json")
    data = json.loads(out)
    assert code == 0
    assert np.allclose(data["position"], P0[:3], atol=1e-5)
    assert np.array(data["rotation"]).shape == (3, 3)
    assert data["angle_set"] == "paper" and np.allclose(data["angles"], P0[3:], atol=1e-4)


def test_fk_degrees_and_controller_angles(capsys):
    # Controller J3 = -90 deg is the DH zero pose.
    code, out, _ = run(capsys, "fk", "comau-nj130", "0", "0", "-90", "0", "0", "0", "--deg", "--controller", "--json")
    assert code == 0 and np.allclose(json.loads(out)["joints"], 0, atol=1e-15)


def test_ik_json(capsys):
    code, out, _ = run(capsys, "ik", "comau-nj130", *map(str, P1), "--json", "--config", "-1", "-1", "1")
    data = json.loads(out)
    assert code == 0 and data["reach"] == "reachable" and len(data["solutions"]) == 1
    sol = data["solutions"][0]
    assert set(sol) >= {"joints", "controller_joints", "arm", "elbow", "flip", "status"}
    assert np.allclose(np.degrees(sol["joints"]), [0, 0, 20, 0, -20, 0], atol=0.005)
    assert (sol["arm"], sol["elbow"], sol["flip"], sol["status"]) == (-1, -1, 1, "ok")


def test_ik_all_and_angle_sets(capsys):
    # P1 in KUKA's angles: R = Ry(pi/2) is (A, B, C) = (0, pi/2, 0) in both sets.
    code, out, _ = run(
        capsys,
        "ik",
        "comau-nj130",
        "1.3975",
        "0",
        "1.3469",
        "0",
        "90",
        "0",
        "--deg",
        "--angles",
        "kuka",
        "--all",
        "--json",
    )
    data = json.loads(out)
    assert code == 0 and len(data["solutions"]) == 8 and data["angle_set"] == "kuka"


def test_ik_of_an_unreachable_pose_exits_1(capsys):
    code, out, err = run(capsys, "ik", "comau-nj130", "9", "0", "1", "0", "0", "0", "--json")
    assert code == 1 and json.loads(out) == {
        "robot": "comau-nj130",
        "angle_set": "paper",
        "reach": "beyond_reach",
        "solutions": [],
    }


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["fk", "no-such-robot", "0", "0", "0", "0", "0", "0"], "neither a bundled robot"),
        (["fk", "/nonexistent/robot.yaml", "0", "0", "0", "0", "0", "0"], "cannot read robot file"),
        (["fk", "comau-nj130", "0", "0", "0", "0", "0", "nan"], "non-finite"),
    ],
)
def test_user_errors_exit_2_with_one_message(capsys, argv, needle):
    code, _, err = run(capsys, *argv)
    assert code == 2 and needle in err and "Traceback" not in err


def test_the_console_script_and_bad_arguments():
    proc = subprocess.run(
        [SCRIPT, "ik", "comau-nj130", "1", "2", "3", "--angles", "euler"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "invalid choice: 'euler'" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run([SCRIPT, "paper"], capture_output=True, text=True)
    assert proc.returncode == 0 and "FK(0)" in proc.stdout and "IK(P0)" in proc.stdout


def test_ik_nearest(capsys):
    code, out, _ = run(
        capsys, "ik", "comau-nj130", *map(str, P1), "--json", "--nearest", "--reference", "0", "0", "0", "3", "0", "3"
    )
    sols = json.loads(out)["solutions"]
    assert code == 0 and len(sols) == 1 and sols[0]["flip"] == -1  # theta4, theta6 = 180 deg are nearer to 3 rad


def test_paper_json(capsys):
    code, out, _ = run(capsys, "paper", "--json")
    data = json.loads(out)
    assert code == 0
    assert np.allclose(data["fk_zero"][:3], P0[:3], atol=1e-5)
    assert np.abs(data["ik_p0"]).max() < 1e-9
    assert len(data["controller"]["axes"]) == 6 and data["controller"]["axes"][0]["K_P"] == pytest.approx(
        6.3934, abs=5e-5
    )
    assert np.allclose(data["holding_torque_p0"], [0, -6, -5.741, 0, -1.572, 0], rtol=0.01, atol=1e-9)
    dev = data["trajectory"]["max_deviation_mm"]
    # With feedforward the axes follow to micrometres; the paper's own model showed 0.3 mm.
    assert set(dev) == {"x", "y", "z"} and 0 < max(dev.values()) < 0.3


def test_holding_json(capsys):
    code, out, _ = run(capsys, "holding", "comau-nj130", "0", "0", "0", "0", "0", "0", "--json")
    data = json.loads(out)
    assert code == 0 and set(data) >= {"joint_torque", "motor_torque", "motor_current"}
    assert np.allclose(data["motor_torque"], [0, -6, -5.741, 0, -1.572, 0], rtol=0.01, atol=1e-9)
    assert data["motor_current"][1] == pytest.approx(data["motor_torque"][1] / 1.23)
    code, out, _ = run(capsys, "holding", "comau-nj130", "0", "0", "0", "0", "0", "0", "--json", "--payload", "130")
    heavier = json.loads(out)["motor_torque"]
    assert heavier[1] < data["motor_torque"][1] < 0  # a payload in front pulls axis 2 further down


def test_holding_errors(capsys):
    code, _, err = run(capsys, "holding", "abb-irb2400", "0", "0", "0", "0", "0", "0")
    assert code == 2 and "has no 'dynamics' block" in err
    code, _, err = run(capsys, "holding", "comau-nj130", "0", "0", "0", "0", "0", "0", "--payload", "-5")
    assert code == 2 and "--payload -5.0: must be a mass of 0 to 100000 kg" in err


def test_export_urdf(capsys, tmp_path):
    path = tmp_path / "nj130.urdf"
    code, out, _ = run(capsys, "export-urdf", "comau-nj130", str(path))
    assert code == 0 and path.read_text().startswith("<?xml") and not list(tmp_path.glob(".*.tmp"))
    code, out, _ = run(capsys, "import-urdf-inertials", "comau-nj130", str(path))
    assert code == 0 and yaml_links(out)[1]["mass"] == 136.0
    code, _, err = run(capsys, "export-urdf", "comau-nj130", str(tmp_path / "missing" / "x.urdf"))
    assert code == 2 and "cannot write" in err


def yaml_links(text):
    import yaml

    return yaml.safe_load(text)["links"]


def test_tune_and_axis_cli(capsys, tmp_path):
    assert main(["axis", "comau-nj130", "--axis", "2", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "axis-2.json").read_text())
    assert 0.38 < data["speed_step_without_filter"]["overshoot"] < 0.48
    assert (tmp_path / "axis-2.png").stat().st_size > 20_000
    code, _, err = run(capsys, "axis", "comau-nj130", "--axis", "7", "--out", str(tmp_path))
    assert code == 2 and "--axis 7: must be 1 to 6" in err


def test_every_command_prints_its_help():
    """--help of every command works (the docs site shows each one) and names its arguments."""
    from servoarm.cli.main import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction").choices
    for name, sub in commands.items():
        text = sub.format_help()
        assert text.startswith("usage: ") and name in text.splitlines()[0], name
    ik_usage = commands["ik"].format_usage()
    assert ik_usage.count("x y z a b c") == 1 and "robot" in ik_usage


PLAN_TASK = """format: servoarm-task/1
units: {length: mm, angle: deg}
angle_set: paper
start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}
moves:
  - {type: lin, to: [1397.5, 200, 1346.9, 0, 90, 0], speed: 500}
"""


def test_the_commands_as_a_user_runs_them(tmp_path):
    """robots, show, fk, holding, tune, axis, plan, export-urdf and import-urdf-inertials through
    the installed console script: their results, and one line and exit 2 for a user error."""
    from conftest import servoarm_cli

    def ok(*argv):
        proc = servoarm_cli(*argv)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout

    def refused(command, *argv, says):
        proc = servoarm_cli(command, *argv)
        assert proc.returncode == 2 and proc.stderr.strip() == f"servoarm {command}: error: {says}", proc.stderr

    assert "comau-nj130" in {r["name"] for r in json.loads(ok("robots", "--json"))}
    assert ok("show", "comau-nj130").startswith("comau-nj130: Comau NJ 130-2.0")
    assert np.allclose(json.loads(ok("fk", "comau-nj130", *["0"] * 6, "--json"))["position"], P0[:3], atol=1e-5)
    held = json.loads(ok("holding", "comau-nj130", *["0"] * 6, "--json"))["motor_torque"]
    assert np.allclose(held, [0, -6, -5.741, 0, -1.572, 0], rtol=0.01, atol=1e-9)  # the paper's Table 4
    axis1 = json.loads(ok("tune", "comau-nj130", "--preset", "paper", "--json"))["axes"][0]
    assert axis1["K_P"] == pytest.approx(6.3934, rel=1e-4) and axis1["T_N"] == pytest.approx(6.1e-4)  # Table 2
    ok("axis", "comau-nj130", "--axis", "2", "--out", tmp_path / "axis")
    overshoot = json.loads((tmp_path / "axis" / "axis-2.json").read_text())["speed_step_without_filter"]["overshoot"]
    assert 0.38 < overshoot < 0.48
    (tmp_path / "task.yaml").write_text(PLAN_TASK)
    ok("plan", "comau-nj130", tmp_path / "task.yaml", "--out", tmp_path / "plan")
    rows = (tmp_path / "plan" / "setpoints.csv").read_text().splitlines()
    assert len(rows) > 100  # 200 mm at 0.5 m/s: over 0.4 s of samples every 4 ms
    ok("export-urdf", "comau-nj130", tmp_path / "nj130.urdf")
    assert yaml_links(ok("import-urdf-inertials", "comau-nj130", tmp_path / "nj130.urdf"))[1]["mass"] == 136.0

    refused(
        "show",
        "nosuch",
        says="robot 'nosuch' is neither a bundled robot (abb-irb2400, comau-nj130, "
        "comau-nj130-elastic, fanuc-r2000ic-165f, kuka-kr300-r2500-ultra, kuka-kr6-r700-sixx, ur10) nor a "
        "robot file",
    )
    refused("tune", "comau-nj130", "--damping", "-1", says="damping -1.0: must lie in [0.001, 1000]")
    refused(
        "plan",
        "comau-nj130",
        tmp_path / "none.yaml",
        "--out",
        tmp_path / "p2",
        says=f"{tmp_path / 'none.yaml'}: cannot read task file (No such file or directory)",
    )
    refused(
        "import-urdf-inertials",
        "comau-nj130",
        tmp_path / "none.urdf",
        says=f"{tmp_path / 'none.urdf'}: no such URDF file",
    )
    refused(
        "holding",
        "comau-nj130",
        *["0"] * 6,
        "--payload",
        "-5",
        says="--payload -5.0: must be a mass of 0 to 100000 kg",
    )
