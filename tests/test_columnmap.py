"""Column maps: the shipped KR300 and UR10 maps read the repository's data with the README's
conventions; every kind of bad map or file gets one message naming the fault."""

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from scipy.spatial.transform import Rotation

from servoarm.io.columnmap import load_recording, parse_column_map, read_column_map, read_recording
from servoarm.io.errors import ServoarmError

ROOT = Path(__file__).resolve().parents[1]
KR300 = ROOT / "data" / "kuka-kr300"
UR10 = ROOT / "data" / "ur10-laser-tracker"
KR300_MAP = ROOT / "examples" / "columns" / "kuka-kr300.yaml"
UR10_MAP = ROOT / "examples" / "columns" / "ur10-laser-tracker.yaml"


def test_kr300_map_reads_the_recording_with_the_readme_conventions():
    rec = load_recording(KR300 / "trajectory-A.csv", KR300_MAP)
    raw = pacsv.read_csv(KR300 / "trajectory-A.csv")
    assert rec.n == 2501 and np.allclose(np.diff(rec.time), 0.004, atol=1e-6)
    # The start pose q_data = 0 is servoarm's q = [0, -90, +90, 0, 0, 0] deg (README).
    q = rec.joint_angles()
    assert np.allclose(q[0], np.radians([0, -90, 90, 0, 0, 0]), atol=2e-3)
    assert rec.encoder_sides() == ["link"] * 3 + ["motor"] * 3
    assert rec.encoder_sides("motor") == ["motor"] * 6
    assert np.allclose(q[:, 1] + np.pi / 2, raw["q_link_2_rad"].to_numpy(), rtol=0, atol=1e-15)
    assert np.array_equal(rec.joint_angles("motor")[:, 4], raw["q_motor_5_rad"].to_numpy())
    tau = rec.motor_torques(gear_ratio=None)
    assert np.array_equal(tau[:, 2], raw["torque_motor_abs_3_Nm"].to_numpy())
    assert rec.has_torques()
    assert np.array_equal(rec.reference["acceleration"][0], raw["a_plan_1_rad_s2"].to_numpy())
    assert set(rec.speed["link"]) == {0, 1, 2} and set(rec.speed["motor"]) == set(range(6))


def test_parquet_gives_the_same_recording_as_csv(tmp_path):
    table = pacsv.read_csv(KR300 / "trajectory-B.csv")
    pq.write_table(table, tmp_path / "b.parquet")
    a = load_recording(KR300 / "trajectory-B.csv", KR300_MAP)
    b = load_recording(tmp_path / "b.parquet", KR300_MAP)
    assert np.array_equal(a.joint_angles(), b.joint_angles())
    assert np.array_equal(a.motor_torques(None), b.motor_torques(None))


def test_ur10_map_reads_tracker_poses_and_their_optional_uncertainty():
    spec = read_column_map(UR10_MAP)
    a = read_recording(UR10 / "series_A_grid.csv", spec)
    b = read_recording(UR10 / "series_B_joint_configurations.csv", spec)
    assert a.time is None and a.n == 11911 and b.n == 1495
    assert a.poses["tmac"].position_std is None  # series A has no std columns (README)
    std = b.poses["tmac"].position_std
    assert std.shape == (1495, 3) and 5e-6 < np.median(std) < 2e-5  # median 0.012 mm (README)
    # The quaternion and the X-Y'-Z'' Euler columns describe the same orientation (README).
    raw = pacsv.read_csv(UR10 / "series_B_joint_configurations.csv")
    angles = np.column_stack([raw[name].to_numpy() for name in ("rx_rad", "ry_rad", "rz_rad")])
    euler = Rotation.from_euler("XYZ", angles).as_matrix()
    assert np.abs(b.poses["tmac"].rotation - euler).max() < 1e-6
    assert b.poses["goal"].frame == "base_link" and b.poses["tmac"].role == "measured"
    assert np.allclose(b.joint_angles()[0], [-3.14159, -1.5708, 0, -1.5708, 0, 0])


def _map(text: str, tmp_path, name="map.yaml"):
    path = tmp_path / name
    path.write_text("format: servoarm-columns/1\nname: test\n" + text)
    return path


def _csv(tmp_path, columns: dict, name="data.csv"):
    path = tmp_path / name
    pacsv.write_csv(pa.table({k: np.asarray(v, float) for k, v in columns.items()}), path)
    return path


AXES = "axes:\n" + "".join(
    f"  - {{axis: {i}, angle: {{motor: q{i}}}, torque: {{column: tau{i}, side: joint}}}}\n" for i in range(1, 7)
)


def _good_data(tmp_path, n=5, **changes):
    cols = {"t": np.arange(n) * 0.01}
    for i in range(1, 7):
        cols[f"q{i}"] = np.linspace(0, 0.1 * i, n)
        cols[f"tau{i}"] = np.full(n, float(i))
    cols.update(changes)
    return _csv(tmp_path, cols)


def test_sign_offset_and_units_map_data_angles_to_dh(tmp_path):
    path = _map(
        "time: {column: t, unit: ms}\nunits: {angle: deg, torque: kNm}\n"
        "to_dh: {sign: [-1, 1, 1, 1, 1, 1], offset: [10, 0, 0, 0, 0, 0], offset_unit: deg}\n" + AXES,
        tmp_path,
    )
    rec = load_recording(_good_data(tmp_path), path)
    assert np.allclose(rec.time, np.arange(5) * 1e-5)
    q = rec.joint_angles()
    assert np.allclose(q[:, 0], np.radians(10 - np.linspace(0, 0.1, 5)))
    assert np.allclose(q[:, 1], np.radians(np.linspace(0, 0.2, 5)))
    assert np.allclose(rec.torque["joint"][0], -1e3) and np.allclose(rec.torque["joint"][1], 2e3)
    assert np.allclose(rec.motor_torques(np.full(6, 100.0))[:, 1], 20.0)


def test_motor_shaft_angles_are_divided_by_the_gear_ratio(tmp_path):
    axes = AXES.replace("angle: {motor: q", "motor_encoder_referred_to: motor, angle: {motor: q")
    path = _map("time: t\n" + axes, tmp_path)
    data = _good_data(tmp_path)
    with pytest.raises(ServoarmError, match="need the robot's gear ratios"):
        load_recording(data, path)
    rec = load_recording(data, path, gear_ratio=np.full(6, 50.0))
    assert np.allclose(rec.joint_angles()[-1, 5], 0.6 / 50)


@pytest.mark.parametrize(
    "text, message",
    [
        ("time: t\naxes:\n  - {axis: 1, angle: {motor: q1}}\n", "give each of the axes 1 to 6 once"),
        ("time: t\nunits: {angle: grad}\n" + AXES, "angle unit 'grad' is not one of"),
        ("time: t\n" + AXES.replace("{column: tau1, side: joint}", "tau1"), "'torque' needs its side"),
        ("time: t\n" + AXES.replace("side: joint}}\n", "side: gearbox}}\n", 1), "side"),
        ("time: t\n" + AXES.replace("angle: {motor: q1}", "angle: {}"), "give the 'motor' or the 'link' column"),
        ("time: t\nfoo: 1\n" + AXES, "field 'foo' is not allowed"),
    ],
)
def test_bad_maps_get_one_clear_message(tmp_path, text, message):
    with pytest.raises(ServoarmError, match=message):
        read_column_map(_map(text, tmp_path))


def test_a_column_unit_that_is_not_allowed_names_the_column(tmp_path):
    path = _map(
        "time: t\n" + AXES.replace("{column: tau2, side: joint}", "{column: tau2, unit: lbft, side: joint}"), tmp_path
    )
    with pytest.raises(ServoarmError, match=r"axis 2 torque: unit 'lbft' of column 'tau2' is not one of"):
        load_recording(_good_data(tmp_path), path)


def test_missing_columns_are_named_all_at_once(tmp_path):
    data = _good_data(tmp_path)
    path = _map("time: t\n" + AXES.replace("q3", "angle_3").replace("tau5", "torque_5"), tmp_path)
    with pytest.raises(ServoarmError, match=r"lacks: angle_3, torque_5$"):
        load_recording(data, path)


def test_non_finite_samples_are_named_with_row_and_time(tmp_path):
    q4 = np.linspace(0, 0.4, 5)
    q4[3] = np.nan
    path = _map("time: t\n" + AXES, tmp_path)
    with pytest.raises(ServoarmError, match=r"column 'q4', data row 4 \(t = 0.03 s\): nan is not a finite number"):
        load_recording(_good_data(tmp_path, q4=q4), path)


def test_times_must_increase(tmp_path):
    path = _map("time: t\n" + AXES, tmp_path)
    with pytest.raises(ServoarmError, match="must increase from row to row"):
        load_recording(_good_data(tmp_path, t=[0, 0.1, 0.1, 0.2, 0.3]), path)


def test_text_in_a_number_column_and_unknown_file_types(tmp_path):
    path = _map("time: t\n" + AXES, tmp_path)
    data = _good_data(tmp_path)
    data.write_text(data.read_text().replace("\n0.01,", "\nabc,", 1))
    with pytest.raises(ServoarmError, match="not a readable table of numbers"):
        load_recording(data, path)
    with pytest.raises(ServoarmError, match=r"must be CSV \(.csv\) or Parquet"):
        load_recording(tmp_path / "data.xlsx", path)


def test_map_must_be_a_mapping_with_the_format():
    with pytest.raises(ServoarmError, match="format"):
        parse_column_map("format: servoarm-columns/2\nname: x\n", "m.yaml")
