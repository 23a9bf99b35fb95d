"""The examples run as they are, and the benchmark suite runs in its smoke mode (no timing is
asserted: speed is measured in bench/, on purpose outside the tests)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("script", sorted((ROOT / "examples").glob("*.py")), ids=lambda p: p.name)
def test_example_runs(script):
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


def test_benchmark_smoke(tmp_path):
    out, measured = tmp_path / "RESULTS.md", tmp_path / "results.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "run.py"), "--smoke", "--output", str(out), "--json", str(measured)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    for section in ("Closed loop against other tools", "IK against other solvers", "Scaling of servoarm"):
        assert section in text
    compare = json.loads(measured.read_text())
    # The peers of the test extra ran the same closed loop as servoarm, to well within 1 um at the TCP.
    for name in ("pinocchio", "mujoco"):
        peer = compare["loop"]["peers"][name]
        assert "missing" not in peer, peer
        assert peer["tcp_to_servoarm_m"] < 1e-6 and peer["tcp_to_reference_m"] < 1e-6
    assert compare["loop"]["servoarm"]["tcp_to_reference_m"] < 1e-6
    # servoarm's IK answers are all right, single and batch, near and far seeds.
    for row in compare["ik"]["rows"]:
        if row.get("key", "").startswith("servoarm"):
            assert row["no_answer"] == row["off_pose"] == row["outside_limits"] == 0, row
    assert {row["key"] for row in compare["ik"]["rows"] if "key" in row} >= {"servoarm", "opw", "pinocchio", "ikpy"}
    assert "IK, all 8 branches per pose, C++ loop" in text
    servoarm_line = next(line for line in text.splitlines() if line.startswith("Answers checked: servoarm"))
    assert " 0 of them off by more than 1e-09 m or rad" in servoarm_line  # servoarm's answers are all right
    assert "planning and IK of the whole move" in text and "one control step" in text


def test_the_readmes_python_lines_run(tmp_path):
    import re

    code = re.search(r"## Ten lines that work\n\n```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    (tmp_path / "readme.py").write_text(code.replace('"examples/', f'"{ROOT}/examples/'))
    proc = subprocess.run(
        [sys.executable, str(tmp_path / "readme.py")], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "lin-circ" / "summary.json").is_file()
