"""`servoarm compare`: deviations at equal times and in space, told apart, on generated measurements."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import servoarm_cli

JOB = """format: servoarm-job/1
robot: comau-nj130
task:
  units: {length: mm, angle: deg}
  angle_set: paper
  start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}
  moves:
    - {type: lin, to: [1397.5, 400, 1346.9, 0, 90, 0]}
    - {type: lin, to: [1250, 400, 1200, 0, 90, 0]}
simulation: {velocity_feedforward: 1, torque_feedforward: 1, settle_time: 0.2}
output: {formats: [parquet], plots: false, report: false}
"""


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    (folder / "job.yaml").write_text(JOB)
    assert servoarm_cli("run", folder / "job.yaml", "--out", folder / "out", "--quiet").returncode == 0
    cols = pq.read_table(folder / "out" / "timeseries.parquet").to_pydict()
    return folder / "out", {k: np.asarray(v) for k, v in cols.items()}


def retimed(cols, rate=100.0):
    """The simulated TCP path run with another velocity profile: sim time g(tau), g monotone with
    the same ends, sampled at `rate` [Hz]. Returns tau and positions (n, 3) [m]."""
    t = cols["t_s"]
    T = t[-1]
    tau = np.arange(0.0, T, 1 / rate)
    g = tau + 0.2 * T / np.pi * np.sin(np.pi * tau / T)  # g' = 1 + 0.2 cos(.) > 0
    path = np.stack([cols[f"{n}_actual_m"] for n in "xyz"], axis=1)
    return tau, np.stack([np.interp(g, t, path[:, i]) for i in range(3)], axis=1)


def write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(f"{v:.9g}" for v in r) for r in rows) + "\n")


def compare(result, tmp_path, csv):
    proc = servoarm_cli("compare", result, csv, "--out", tmp_path / "cmp")
    assert proc.returncode == 0, proc.stderr
    return json.loads((tmp_path / "cmp" / "compare.json").read_text())


def test_another_velocity_profile_deviates_in_time_not_in_space(result, tmp_path):
    folder, cols = result
    tau, p = retimed(cols)
    shift = 1.25  # the recording started 1.25 s before the motion
    write_csv(tmp_path / "m.csv", ["t_s", "x_mm", "y_mm", "z_mm"], np.column_stack([tau + shift, p * 1e3]))
    s = compare(folder, tmp_path, tmp_path / "m.csv")
    # The clocks are aligned where the TCP has moved 1 mm: at t1 in the run, at g^-1(t1) + shift in
    # the measurement; found to within a fraction of its 10 ms sample.
    path = np.stack([cols[f"{n}_actual_m"] for n in "xyz"], axis=1)
    moved = np.linalg.norm(path - path[0], axis=1)
    t1 = np.interp(1e-3, moved[: np.argmax(moved > 2e-3)], cols["t_s"][: np.argmax(moved > 2e-3)])
    T = cols["t_s"][-1]
    g = tau + 0.2 * T / np.pi * np.sin(np.pi * tau / T)
    assert s["time_offset_s"] == pytest.approx(t1 - np.interp(t1, g, tau) - shift, abs=2e-3)
    equal, spatial = s["equal_times"]["tcp_position_mm"], s["spatial"]["tcp_position_mm"]
    assert equal["max_distance"] > 20.0  # a timing difference of up to 0.2 T / pi at 0.5 m/s
    assert spatial["max_distance"] < 1e-3  # the same path: only the rounding of the CSV (1e-9 m)
    assert (tmp_path / "cmp" / "comparison.png").stat().st_size > 1000


def test_a_path_offset_shows_in_space(result, tmp_path):
    folder, cols = result
    t = cols["t_s"][::40]
    p = np.stack([cols[f"{n}_actual_m"][::40] for n in "xyz"], axis=1) + [0.0, 0.0, 0.002]
    write_csv(tmp_path / "m.csv", ["t_s", "x_m", "y_m", "z_m"], np.column_stack([t, p]))
    assert (
        servoarm_cli("compare", folder, tmp_path / "m.csv", "--out", tmp_path / "cmp", "--time-offset", "0").returncode
        == 0
    )
    s = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    # Along the first line (in y) the offset is normal to the path: 2 mm in z, in space and in time.
    assert s["spatial"]["tcp_position_mm"]["max"]["z"] == pytest.approx(2.0, abs=1e-3)
    assert s["spatial"]["tcp_position_mm"]["max_distance"] == pytest.approx(2.0, abs=1e-3)
    assert s["equal_times"]["tcp_position_mm"]["max"]["z"] == pytest.approx(2.0, abs=1e-3)


def test_controller_joints_and_torques_at_equal_times(result, tmp_path, nj130):
    folder, cols = result
    k = slice(None, None, 25)
    q = np.stack([cols[f"q{j}_rad"][k] for j in range(1, 7)], axis=1)
    torque = np.stack([cols[f"motor_torque{j}_Nm"][k] for j in range(1, 7)], axis=1) + [0, 0.5, 0, 0, 0, 0]
    header = ["t_s", *(f"controller_q{j}_deg" for j in range(1, 7)), *(f"motor_torque{j}_Nm" for j in range(1, 7))]
    write_csv(
        tmp_path / "m.csv", header, np.column_stack([cols["t_s"][k], np.degrees(nj130.controller_from_dh(q)), torque])
    )
    proc = servoarm_cli("compare", folder, tmp_path / "m.csv", "--out", tmp_path / "cmp", "--time-offset", "0")
    s = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert proc.returncode == 0 and s["time_alignment"] == "given"
    assert max(s["equal_times"]["joints_rad"]["max"].values()) < 1e-8  # the run's own angles, mapped back
    assert s["equal_times"]["motor_torque_Nm"]["max"]["2"] == pytest.approx(0.5, abs=1e-6)
    assert "spatial" not in s


@pytest.mark.parametrize(
    "text, message",
    [
        ("x_mm,y_mm,z_mm\n1,2,3\n", "the column t_s (time) is required"),
        ("t_s,x_mm,y_mm\n0,1,2\n1,1,2\n", "the position (x, y, z) columns are incomplete: z missing"),
        ("t_s,x_inch,y_mm,z_mm\n0,1,2,3\n", "column 2 'x_inch' is not one of t_s, x_m|x_mm"),
        ("t_s,x_mm,y_mm,z_mm\n0,1,2,3\n0,1,2,3\n", "the times in t_s must increase"),
        ("t_s,x_mm,y_mm,z_mm\n0,1,2,3\n1,nan,2,3\n", "m.csv:3: column 'x_mm' holds nan, not a finite number"),
        ("t_s,x_mm,y_mm,z_mm\n0,1,2,3\n1,1,2\n", "m.csv:3: 3 values, 4 expected"),
        (
            "t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad\n100,0,0,0,0,0,0\n101,0,0,0,0,0,0\n",
            "does not overlap the simulated run",
        ),
    ],
)
def test_bad_measurements_get_one_clear_message(result, tmp_path, text, message):
    (tmp_path / "m.csv").write_text(text)
    proc = servoarm_cli("compare", result[0], tmp_path / "m.csv", "--out", tmp_path / "cmp", "--time-offset", "0")
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr


def test_a_folder_that_is_no_result(tmp_path):
    (tmp_path / "m.csv").write_text("t_s,x_m,y_m,z_m\n0,1,0,1\n1,1,0,1\n")
    proc = servoarm_cli("compare", tmp_path, tmp_path / "m.csv", "--out", tmp_path / "cmp")
    assert proc.returncode == 2 and "not a servoarm result folder" in proc.stderr


def test_a_measurement_from_python_is_checked(result):
    from servoarm.twin.compare import Measurement, compare, read_result
    from servoarm.io.errors import ServoarmError

    sim = read_result(result[0])
    with pytest.raises(ServoarmError, match="measurement: position has shape"):
        compare(sim, Measurement(np.array([0.0, 1.0]), position=np.array([[0, 0, np.nan], [0, 0, 0]])))
    with pytest.raises(ServoarmError, match="measurement: t needs at least two finite times"):
        compare(sim, Measurement(np.array([1.0, 0.0]), joints=np.zeros((2, 6))))


def test_the_nearest_point_on_a_path_with_a_dwell_is_exact():
    from servoarm.twin.compare import nearest_on_path

    # A long segment, then many samples bunched at its end (a dwell): a point beside the long
    # segment is nearest to it, though all its nearest vertices lie in the bunch.
    path = np.vstack([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], np.array([1.0, 0.0, 0.0]) + np.zeros((50, 3))])
    path[2:, 1] = np.linspace(0.3, 0.31, 50)
    point = np.array([[0.7, 0.01, 0.0]])
    assert np.allclose(nearest_on_path(point, path), [[0.7, 0.0, 0.0]], atol=1e-15)
    rng = np.random.default_rng(1)
    walk = np.cumsum(rng.normal(size=(300, 3)), axis=0)
    points = rng.normal(size=(200, 3)) * 5 + walk.mean(axis=0)
    found = nearest_on_path(points, walk)
    # Brute force over every segment.
    a, ab = walk[:-1], np.diff(walk, axis=0)
    u = np.clip(np.einsum("mij,ij->mi", points[:, None] - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    feet = a + u[..., None] * ab
    brute = feet[np.arange(len(points)), np.argmin(np.linalg.norm(points[:, None] - feet, axis=2), axis=1)]
    assert np.allclose(np.linalg.norm(points - found, axis=1), np.linalg.norm(points - brute, axis=1), atol=1e-12)


def brute_force_distance(points, path):
    """Distance from each point to the polyline, over every segment (small inputs only)."""
    a, ab = path[:-1], np.diff(path, axis=0)
    length2 = np.einsum("ij,ij->i", ab, ab)
    u = np.clip(np.einsum("mij,ij->mi", points[:, None] - a, ab) / np.where(length2 > 0, length2, 1), 0, 1)
    return np.linalg.norm(points[:, None] - (a + u[..., None] * ab), axis=2).min(axis=1)


def test_the_nearest_point_where_the_robot_stands_still_needs_bounded_memory():
    # Issue 19.1: a 300 mm LIN, then 60 s at rest (a log of 24,000 samples: equal ones, and
    # ones that differ by 1e-10 m while the loop settles), measured 30,000 times at rest with
    # 50 um of noise. Every measured point had all resting samples as candidates (7e8 pairs).
    import tracemalloc
    from servoarm.twin.compare import nearest_on_path

    rng = np.random.default_rng(3)
    s = np.linspace(0, 1, 200) ** 2 * (3 - 2 * np.linspace(0, 1, 200))
    move = np.array([1.3, 0.0, 1.4]) + s[:, None] * [0.0, 0.3, 0.0]
    rest = move[-1] + np.vstack([rng.normal(size=(12_000, 3)) * 1e-10, np.zeros((12_000, 3))])
    path = np.vstack([move, rest])
    points = np.vstack(
        [
            move[-1] + rng.normal(size=(30_000, 3)) * 5e-5,
            move[rng.integers(0, 200, 2_000)] + rng.normal(size=(2_000, 3)) * 1e-4,
        ]
    )
    tracemalloc.start()
    found = nearest_on_path(points, path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 60e6  # the inputs are 0.6 MB and 0.8 MB; 7e8 candidate pairs would be 50 GB
    # Exact to 1 nm: as near as any point of the path (brute force over every segment, for a sample).
    sample = rng.choice(len(points), 60, replace=False)
    found_distance = np.linalg.norm(points[sample] - found[sample], axis=1)
    assert np.allclose(found_distance, brute_force_distance(points[sample], path), rtol=0, atol=1e-9)


def test_line_numbers_count_blank_lines(result, tmp_path):
    (tmp_path / "m.csv").write_text("t_s,x_mm,y_mm,z_mm\n\n0,1,2,3\n\n1,nan,2,3\n")
    proc = servoarm_cli("compare", result[0], tmp_path / "m.csv", "--out", tmp_path / "cmp")
    assert proc.returncode == 2 and "m.csv:5: column 'x_mm' holds nan" in proc.stderr


def test_a_second_run_at_half_the_speed(result, tmp_path):
    # An independent "measurement": the same task run again at 0.25 m/s instead of 0.5 m/s.
    folder, _ = result
    (tmp_path / "slow.yaml").write_text(
        JOB.replace("angle_set: paper", "angle_set: paper\n  limits: {path_speed: 250}")
    )
    assert servoarm_cli("run", tmp_path / "slow.yaml", "--out", tmp_path / "slow", "--quiet").returncode == 0
    slow = pq.read_table(tmp_path / "slow" / "timeseries.parquet").to_pydict()
    k = slice(None, None, 80)  # 100 Hz
    header = ["t_s", "x_m", "y_m", "z_m", "a_rad", "b_rad", "c_rad"]
    values = [
        slow["t_s"][k],
        *(slow[f"{n}_actual_m"][k] for n in "xyz"),
        *(slow[f"{n}_actual_paper_rad"][k] for n in "abc"),
    ]
    write_csv(tmp_path / "m.csv", header, np.column_stack(values))
    s = compare(folder, tmp_path, tmp_path / "m.csv")
    assert s["equal_times"]["tcp_position_mm"]["max_distance"] > 50  # half the speed: far behind
    assert s["spatial"]["tcp_position_mm"]["max_distance"] < 0.01  # both follow the lines to micrometres
    assert s["equal_times"]["tcp_orientation_deg"]["max"] < 1e-3  # the orientation is held along both


def test_joints_alone_align_the_clocks(result, tmp_path):
    folder, cols = result
    k = slice(None, None, 25)
    header = ["t_s", *(f"q{j}_rad" for j in range(1, 7))]
    q = np.stack([cols[f"q{j}_rad"][k] for j in range(1, 7)], axis=1)
    write_csv(tmp_path / "m.csv", header, np.column_stack([cols["t_s"][k] + 0.7, q]))
    s = compare(folder, tmp_path, tmp_path / "m.csv")
    assert s["time_alignment"].startswith("motion onsets aligned (joints")
    assert s["time_offset_s"] == pytest.approx(-0.7, abs=1e-3)
    assert max(s["equal_times"]["joints_rad"]["max"].values()) < 1e-4
