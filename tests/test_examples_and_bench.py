"""The examples run as they are, and the benchmark suite runs in its smoke mode (no timing is
asserted: speed is measured in bench/, on purpose outside the tests)."""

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
    out = tmp_path / "RESULTS.md"
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "run.py"), "--smoke", "--output", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert "IK, all 8 branches per pose, C++ loop" in text
    servoarm_line = next(line for line in text.splitlines() if line.startswith("Answers checked: servoarm"))
    assert " 0 of them off by more than 1e-09 m or rad" in servoarm_line  # servoarm's answers are all right
    assert "planning and IK of the whole move" in text and "one control step" in text
