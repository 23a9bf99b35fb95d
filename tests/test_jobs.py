"""Jobs end to end: `servoarm run`, its files and summary against independent computations,
`servoarm paper --out`, and the errors of bad job files."""

import json
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from conftest import servoarm_cli

from servoarm.cli.main import main
from servoarm.io.errors import ServoarmError

NAME = "short lin <b>&</b>"  # markup in user text, which the report must escape
JOB = f"""format: servoarm-job/1
name: "{NAME}"
robot: comau-nj130
task:
  units: {{length: mm, angle: deg}}
  angle_set: paper
  start: {{pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}}
  limits: {{path_speed: 500}}
  moves:
    - {{type: lin, to: [1397.5, 200, 1346.9, 0, 90, 0], dwell: 0.1}}
    - {{type: lin, to: [1300, 200, 1250, 0, 90, 0]}}
simulation: {{velocity_feedforward: 1, torque_feedforward: 1, fine_interpolation: true, settle_time: 0.2}}
output: {{animation_frames: 40}}
"""


@pytest.fixture(scope="module")
def job_result(tmp_path_factory):
    folder = tmp_path_factory.mktemp("job")
    (folder / "job.yaml").write_text(JOB)
    out = folder / "out"
    proc = servoarm_cli("run", folder / "job.yaml", "--out", out, "--quiet")
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == ""
    return out


def columns(path: Path) -> dict:
    return {k: np.asarray(v) for k, v in pq.read_table(path).to_pydict().items()}


def stack(cols, pattern):
    return np.stack([cols[pattern.format(j)] for j in range(1, 7)], axis=1)


def test_run_writes_every_file_and_nothing_half_written(job_result):
    names = {p.name for p in job_result.iterdir()}
    assert names == {
        "timeseries.parquet",
        "timeseries.csv",
        "setpoints.parquet",
        "setpoints.csv",
        "summary.json",
        "tcp.png",
        "joints.png",
        "report.html",
    }
    parquet = columns(job_result / "timeseries.parquet")
    csv = {k: np.asarray(v) for k, v in pacsv.read_csv(job_result / "timeseries.csv").to_pydict().items()}
    assert csv.keys() == parquet.keys()
    # Parquet holds every logged sample (T_An = 125 us here), the CSV one per position-loop
    # cycle T_Ax = 4 ms: every 32nd, at the position controller's samples.
    assert np.allclose(np.diff(parquet["t_s"]), 1.25e-4, rtol=0, atol=1e-12)
    assert len(csv["t_s"]) == (len(parquet["t_s"]) - 1) // 32 + 1
    assert np.allclose(csv["t_s"], np.arange(len(csv["t_s"])) * 4e-3, rtol=0, atol=1e-12)
    for name in ("t_s", "q1_rad", "x_actual_m", "motor_torque2_Nm"):
        assert np.array_equal(csv[name], parquet[name][::32]), name  # CSV keeps every digit
    assert (job_result / "tcp.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_csv_at_the_log_rate_when_asked(tmp_path):
    (tmp_path / "job.yaml").write_text(
        JOB.replace(
            "output: {animation_frames: 40}",
            "output: {formats: [parquet, csv], csv_rate: log, plots: false, report: false}",
        )
    )
    assert servoarm_cli("run", tmp_path / "job.yaml", "--out", tmp_path / "out", "--quiet").returncode == 0
    parquet = columns(tmp_path / "out" / "timeseries.parquet")
    csv = {k: np.asarray(v) for k, v in pacsv.read_csv(tmp_path / "out" / "timeseries.csv").to_pydict().items()}
    assert csv.keys() == parquet.keys()
    for name in csv:
        assert np.array_equal(csv[name], parquet[name]), name


def test_the_shipped_column_map_reads_both_time_series(job_result):
    # examples/columns/servoarm-timeseries.yaml reads the Parquet file (every sample) and the
    # CSV (every T_Ax) of a run alike: the CSV's rows are the Parquet file's at those times.
    from servoarm.io.columnmap import load_recording

    column_map = Path(__file__).resolve().parents[1] / "examples" / "columns" / "servoarm-timeseries.yaml"
    full = load_recording(job_result / "timeseries.parquet", column_map)
    thin = load_recording(job_result / "timeseries.csv", column_map)
    parquet = columns(job_result / "timeseries.parquet")
    assert full.n == len(parquet["t_s"]) and thin.n == (full.n - 1) // 32 + 1
    assert np.array_equal(full.joint_angles(), stack(parquet, "q{}_rad"))
    assert np.array_equal(thin.joint_angles(), full.joint_angles()[::32])
    assert np.array_equal(thin.time, full.time[::32])


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda s: "{", "not a servoarm result folder (summary.json: "),
        (lambda s: json.dumps({k: v for k, v in s.items() if k != "peaks"}), "(summary.json: 'peaks')"),
        (lambda s: json.dumps(dict(s, moves=3)), "not a servoarm result folder (summary.json: "),
        (lambda s: json.dumps(dict(s, tcp=[1, 2])), "not a servoarm result folder (summary.json: "),
    ],
)
def test_a_damaged_result_folder_gets_one_message(job_result, tmp_path, change, message):
    from servoarm.twin.results import read_results
    import shutil

    shutil.copy(job_result / "timeseries.csv", tmp_path)
    (tmp_path / "summary.json").write_text(change(json.loads((job_result / "summary.json").read_text())))
    with pytest.raises(ServoarmError, match=re.escape(f"{tmp_path}: ") + ".*" + re.escape(message)):
        read_results(tmp_path)


def test_the_result_folder_reads_back_as_written(job_result):
    from servoarm.twin.results import RunSummary, read_results

    run = read_results(job_result)
    text = (job_result / "summary.json").read_text()
    assert run.summary.to_dict() == json.loads(text)  # every key and value, in the file's order
    assert list(run.summary.to_dict()) == list(json.loads(text))
    assert run.summary.tcp.max_distance_mm == json.loads(text)["tcp"]["max_distance_mm"]
    assert [m.move for m in run.summary.moves] == [1, 2] and run.summary.process_wrench is None
    assert isinstance(RunSummary.from_dict(json.loads(text)).moves[0].end.joint_overshoot_rad, list)
    parquet = columns(job_result / "timeseries.parquet")
    assert np.array_equal(run.axes("motor_torque", "Nm")[:, 1], parquet["motor_torque2_Nm"])
    position, angles = run.tcp("actual")
    assert np.array_equal(position[:, 2], parquet["z_actual_m"]) and np.array_equal(
        angles[:, 1], parquet["b_actual_paper_rad"]
    )


def test_a_folder_with_only_the_csv_reads_back_at_its_rate(job_result, tmp_path):
    import shutil
    from servoarm.twin.compare import read_result

    for name in ("summary.json", "timeseries.csv"):
        shutil.copy(job_result / name, tmp_path)
    sim, full = read_result(tmp_path), read_result(job_result)  # the CSV, and the Parquet file
    assert np.array_equal(sim.t, full.t[::32]) and np.array_equal(sim.joints, full.joints[::32])
    assert np.allclose(sim.rotation, full.rotation[::32], rtol=0, atol=1e-12)


def test_parquet_float_columns_without_dictionary_encoding(job_result):
    # Dictionary encoding of nearly all-distinct floats costs time and no space: written plainly.
    meta = pq.ParquetFile(job_result / "timeseries.parquet").metadata
    schema = meta.schema.to_arrow_schema()
    floats = [i for i, field in enumerate(schema) if pa.types.is_floating(field.type)]
    assert len(floats) > 10
    for i in floats:
        encodings = meta.row_group(0).column(i).encodings
        assert not any("DICTIONARY" in e for e in encodings), (schema[i].name, encodings)


def test_summary_against_the_time_series_and_fk(job_result, nj130):
    s = json.loads((job_result / "summary.json").read_text())
    c = columns(job_result / "timeseries.parquet")
    q, q_target = stack(c, "q{}_rad"), stack(c, "q_target{}_rad")
    actual, target = nj130.fk_batch(q), nj130.fk_batch(q_target)
    assert np.allclose(actual[:, 0, 3], c["x_actual_m"], atol=1e-12, rtol=0)
    assert np.allclose(target[:, 2, 3], c["z_target_m"], atol=1e-12, rtol=0)
    d = (actual[:, :3, 3] - target[:, :3, 3]) * 1e3
    for i, axis in enumerate("xyz"):
        assert s["tcp"]["max_deviation_mm"][axis] == pytest.approx(np.abs(d[:, i]).max(), rel=1e-9)
        assert s["tcp"]["rms_deviation_mm"][axis] == pytest.approx(np.sqrt(np.mean(d[:, i] ** 2)), rel=1e-9)
    assert np.allclose(s["peaks"]["joint_speed_rad_s"]["actual"], np.abs(stack(c, "qd{}_rad_s")).max(axis=0))
    assert np.allclose(s["peaks"]["motor_torque_Nm"], np.abs(stack(c, "motor_torque{}_Nm")).max(axis=0))
    assert s["log_samples"] == len(c["t_s"]) and s["duration_s"] == pytest.approx(c["t_s"][-1])
    # The joint targets at the position controller's samples are the planned setpoints.
    plan = columns(job_result / "setpoints.parquet")
    k = np.searchsorted(c["t_s"], plan["t_s"][:-1] - 1e-9)
    assert np.allclose(q_target[k], stack(plan, "q{}_rad")[:-1], atol=1e-12, rtol=0)
    # Two moves; the robot stops after each and settles within the band, without limits reached.
    assert [m["move"] for m in s["moves"]] == [1, 2] and s["limits_reached"] == [] and s["error"] is None
    assert all(m["end"]["settling_time_s"] is not None for m in s["moves"])
    # With feedforward, the TCP follows its target to micrometres.
    assert s["tcp"]["max_distance_mm"] < 0.02


def test_without_feedforward_the_tcp_lags_by_v_over_kv(tmp_path):
    # A P position controller in front of a speed loop that tracks: at constant speed each axis
    # lags by qd / K_v; all axes share K_v, so the TCP lags by v / K_v along the line.
    job = JOB.replace("velocity_feedforward: 1, torque_feedforward: 1", "velocity_feedforward: 0")
    job = job.replace("[1397.5, 200, 1346.9", "[1397.5, 600, 1346.9")  # long enough to cruise at 0.5 m/s
    (tmp_path / "job.yaml").write_text(
        job.replace("output: {animation_frames: 40}", "output: {formats: [parquet], plots: false, report: false}")
    )
    assert servoarm_cli("run", tmp_path / "job.yaml", "--out", tmp_path, "--quiet").returncode == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    c = columns(tmp_path / "timeseries.parquet")
    plan = columns(tmp_path / "setpoints.parquet")
    cruising = plan["t_s"][(plan["move"] == 0) & (np.abs(plan["s_dot"] - 0.5) < 1e-9)]
    middle = (c["t_s"] > cruising.min() + 0.05) & (c["t_s"] < cruising.max())  # after the start transient
    lag = np.mean(np.hypot(c["dx_m"][middle], c["dy_m"][middle]))
    K_v = s["controller"]["axes"][0]["K_v"]
    assert lag == pytest.approx(0.5 / K_v, rel=0.03)


def test_limits_reached_are_reported_and_warned(tmp_path):
    job = """format: servoarm-job/1
robot: comau-nj130
payload: {mass: 150, com: [0, 0, 0.2]}
task:
  angle_set: paper
  start: {joints: [0, 0, 0.35, 0, -0.35, 0]}
  moves: [{type: ptp, joints: [0.5, 0.2, 0.5, 0.3, -0.5, 0.5]}]
simulation: {velocity_feedforward: 1, torque_feedforward: 1, settle_time: 0.1}
output: {formats: [parquet], plots: false, report: false}
"""
    (tmp_path / "heavy.yaml").write_text(job)
    proc = servoarm_cli("run", tmp_path / "heavy.yaml", "--out", tmp_path)
    assert proc.returncode == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    torque_limited = {e["axis"] for e in s["limits_reached"] if e["limit"] == "torque limit"}
    assert 5 in torque_limited and "axis 5 reached its torque limit" in proc.stderr
    c = columns(tmp_path / "timeseries.parquet")
    hit = (c["saturation5"] & 1) != 0
    # Where the bit is set, the speed controller's output is held at the drive's 12 Nm.
    assert hit.sum() == next(
        e["samples"] for e in s["limits_reached"] if e["limit"] == "torque limit" and e["axis"] == 5
    )
    assert np.allclose(np.abs(c["torque_command5_Nm"][hit]), 12.0, rtol=1e-12)


@pytest.mark.parametrize(
    "change, message",
    [
        (
            lambda j: j.replace("settle_time: 0.2", "settle_time: 0.2, substep: 2"),
            "job.yaml:12: field 'simulation.substep' is not allowed here",
        ),
        (
            lambda j: j.replace("settle_time: 0.2", "settle_time: 0.2, substeps: 0"),
            "field 'simulation.substeps' = 0: Input should be greater than or equal to 1",
        ),
        (lambda j: j.replace("robot: comau-nj130", "robot: abb-irb2400"), "abb-irb2400 has no dynamics block"),
        (
            lambda j: j.replace("robot: comau-nj130", "robot: comau-nj130\ntask_file: t.yaml"),
            "give either 'task' (a task's fields inline) or 'task_file'",
        ),
        (lambda j: j.replace("path_speed: 500", "path_speed: -1"), "field 'task.limits.path_speed' = -1"),
        (lambda j: j.replace("format: servoarm-job/1", "format: servoarm-job/2"), "field 'format' = 'servoarm-job/2'"),
        (
            lambda j: j.replace("formats: ", "").replace("{animation_frames: 40}", "{formats: [xlsx]}"),
            "field 'output.formats[0]' = 'xlsx'",
        ),
    ],
)
def test_bad_jobs_get_one_clear_message(tmp_path, change, message):
    (tmp_path / "job.yaml").write_text(change(JOB))
    proc = servoarm_cli("run", tmp_path / "job.yaml", "--out", tmp_path / "out")
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert not (tmp_path / "out" / "summary.json").exists()


def test_a_missing_task_file_is_named(tmp_path):
    (tmp_path / "job.yaml").write_text("format: servoarm-job/1\nrobot: comau-nj130\ntask_file: nowhere.yaml\n")
    proc = servoarm_cli("run", tmp_path / "job.yaml", "--out", tmp_path)
    assert proc.returncode == 2 and "nowhere.yaml: cannot read task file" in proc.stderr


def test_paper_out_writes_the_summary_beside_the_papers_values(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    s = json.loads((tmp_path / "summary.json").read_text())
    assert np.allclose(s["fk_zero"], [1.37158, 0, 1.62, 0, 1.5708, 0], atol=5e-5)
    assert np.abs(s["ik_p0"]).max() < 1e-12
    assert np.allclose(s["holding_torque_p0"], [0, -6, -5.741, 0, -1.572, 0], rtol=1e-3, atol=1e-9)
    assert main(["tune", "comau-nj130", "--preset", "paper", "--json"]) == 0
    assert s["controller"] == json.loads(capsys.readouterr().out)
    tr = s["trajectory"]
    assert set(tr["max_deviation_mm"]) == {"x", "y", "z"} and max(tr["max_deviation_mm"].values()) < 0.3
    # Starting from zero torque, the robot sags first: the transient at the start the paper saw.
    sag = s["trajectory_variants"]["starting from zero torque (the robot first sags)"]
    assert sag["start"]["peak_deviation_mm"] > 5 * tr["start"]["peak_deviation_mm"]
    # Without feedforward the TCP lags by v / K_v (0.5 m/s / 58.8 1/s = 8.5 mm) along the diagonal.
    plain = s["trajectory_variants"]["without feedforward (a plain P-PI cascade)"]["max_deviation_mm"]
    assert np.hypot(plain["x"], plain["y"]) == pytest.approx(0.5 / 58.8 * 1e3, rel=0.05)
    for name in ("report.html", "tcp.png", "joints.png", "timeseries.parquet", "run-summary.json"):
        assert (tmp_path / name).stat().st_size > 1000, name
    report = (tmp_path / "report.html").read_text()
    assert "Table 4: motor torques holding P0 [Nm]" in report and "K_v &lt;= 1/(2 T_x)" in report  # escaped
    assert_drawn(open_in_chromium(tmp_path / "report.html"), frames=120)
    assert "Table 2" in printed and "wrote" in printed
    # The text and the report show the same tables, row for row.
    from servoarm.io.report import html_table
    from servoarm.io.tables import text_table
    from servoarm.twin.paper import paper_tables

    tables = paper_tables(s)
    assert [t.heading.split(":")[0] for t in tables] == [
        "Forward transformation FK(0) (paper",
        "Inverse transformation, configuration ARM, ELBOW, FLIP = (-1, -1, 1) (DH joints)",
        "Table 2",
        "Table 4",
        "LIN P1 -> P2 at 0.5 m/s (the paper gives no speed)",
    ]
    for t in tables:
        assert t.heading in printed and html_table(t.header, t.rows) in report
        assert all(line in printed for line in text_table(t.header, t.rows))
    holding = next(t for t in tables if t.heading.startswith("Table 4")).rows
    assert [row[1] for row in holding] == pytest.approx(s["holding_torque_p0"], abs=1e-9)


def test_progress_bar_draws_on_request():
    import io
    from servoarm.io.progress import ProgressBar

    stream = io.StringIO()
    bar = ProgressBar(2.0, "job", "s", stream=stream, always=True)
    bar.update(2.0, "simulating")
    bar.close()
    assert "job [" + "#" * 30 + "] 100% 2/2 s" in stream.getvalue() and stream.getvalue().endswith("\n")


def test_an_exception_in_progress_stops_the_simulation(nj130):
    from servoarm.drives.simulate import simulate

    calls = []

    def progress(t):
        calls.append(t)
        if t > 0.2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        simulate(nj130, None, np.zeros((2000, 6)), progress=progress)
    assert calls[0] == 0.0 and 0.2 < calls[-1] < 0.4  # called every 0.1 s, stopped at once


def test_an_interrupted_write_leaves_no_file(tmp_path, monkeypatch):
    from servoarm.io.files import write_table

    def broken(table, where, **kw):
        Path(where).write_bytes(b"PAR1 half")
        raise KeyboardInterrupt

    monkeypatch.setattr(pq, "write_table", broken)
    with pytest.raises(KeyboardInterrupt):
        write_table({"a": np.arange(3.0)}, parquet_path=tmp_path / "t.parquet")
    assert list(tmp_path.iterdir()) == []


def test_job_from_a_mapping_names_the_field():
    from servoarm.twin.job import job_from_dict

    with pytest.raises(ServoarmError, match=r"sweep run 3: field 'controller.preset' = 'fast'"):
        job_from_dict(
            {
                "format": "servoarm-job/1",
                "robot": "comau-nj130",
                "task_file": "x.yaml",
                "controller": {"preset": "fast"},
            },
            "sweep run 3",
        )


def open_in_chromium(report: Path) -> dict:
    """Open a report in headless Chromium: its console errors, the requests it made, the
    animation's frames, which plots were drawn, and a screenshot (RGB pixels) of the 3D view."""
    import io
    import shutil
    from PIL import Image
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    assert chromium, "Debian's chromium is needed (make test installs it)"
    errors, requests = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1300, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: requests.append(r.url))
        page.goto(report.as_uri())
        page.wait_for_function(
            "() => { const g = document.getElementById('robot3d');"
            " return g && g._transitionData && g._transitionData._frames.length > 0; }",
            timeout=60_000,
        )
        frames = page.evaluate("document.getElementById('robot3d')._transitionData._frames.length")
        plots = page.evaluate("[...document.querySelectorAll('div.plot')].map(d => !!d.querySelector('.main-svg'))")
        shot = page.locator("#robot3d").screenshot()
        browser.close()
    pixels = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB")).reshape(-1, 3)
    return {
        "errors": errors,
        "requests": [u for u in requests if not u.startswith("file:")],
        "frames": frames,
        "plots": plots,
        "pixels": pixels,
    }


def assert_drawn(page: dict, frames: int) -> None:
    """No console error, no request beyond the file, every plot and every frame there, and a 3D
    view that is not blank (the robot and its paths drawn)."""
    assert page["errors"] == [] and page["requests"] == []
    assert page["frames"] == frames and page["plots"] == [True] * 10  # TCP x, y, z, deviation, orientation,
    #                                                                   4 per axis, 3D
    pixels = page["pixels"]
    assert np.any(pixels < 240, axis=1).mean() > 0.03 and len(np.unique(pixels, axis=0)) > 50


def test_the_report_in_headless_chromium(job_result):
    import html

    page_text = (job_result / "report.html").read_text()
    assert "<script src" not in page_text and "<link" not in page_text  # everything inline
    assert html.escape(NAME) in page_text and NAME not in page_text
    assert_drawn(open_in_chromium(job_result / "report.html"), frames=40)


def test_a_job_is_bit_identical_whatever_the_number_of_threads(tmp_path):
    import os

    (tmp_path / "job.yaml").write_text(
        JOB.replace("output: {animation_frames: 40}", "output: {formats: [parquet], plots: false, report: false}")
    )
    runs = []
    for threads in ("1", "2"):
        env = dict(os.environ, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
        out = tmp_path / f"threads-{threads}"
        proc = servoarm_cli("run", tmp_path / "job.yaml", "--out", out, "--quiet", env=env)
        assert proc.returncode == 0, proc.stderr
        runs.append(columns(out / "timeseries.parquet"))
    assert runs[0].keys() == runs[1].keys()
    for name in runs[0]:
        assert np.array_equal(runs[0][name], runs[1][name]), name


def test_a_new_run_replaces_every_file_of_the_old_one(job_result, tmp_path):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(job_result, out)
    (tmp_path / "job.yaml").write_text(
        JOB.replace("output: {animation_frames: 40}", "output: {formats: [csv], plots: false, report: false}")
    )
    assert servoarm_cli("run", tmp_path / "job.yaml", "--out", out, "--quiet").returncode == 0
    assert {p.name for p in out.iterdir()} == {"timeseries.csv", "setpoints.csv", "summary.json"}


def test_a_job_carries_its_payload_and_never_changes_the_robot_passed_in(nj130):
    from servoarm.twin.job import JobSpec, Job

    base = {
        "format": "servoarm-job/1",
        "robot": "comau-nj130",
        "task": {
            "angle_set": "paper",
            "start": {"joints": [0, 0, 0.35, 0, -0.35, 0]},
            "moves": [{"type": "ptp", "joints": [0, 0, 0.3, 0, -0.3, 0]}],
        },
    }
    empty = nj130.dynamics.motor_holding_torque(np.zeros(6))
    loaded = Job(JobSpec.model_validate({**base, "payload": {"mass": 50.0}}), robot=nj130)
    assert loaded.robot.dynamics.payload.mass == 50.0
    # 50 kg at the flange (the TCP at P0) hangs on axis 2 with the lever from axis 2 (a1 = 0.4 m
    # ahead of the base) to the TCP: that much more motor torque through the gear.
    lever = nj130.fk(np.zeros(6)).position[0] - nj130.dh[0, 0]
    extra = loaded.robot.dynamics.motor_holding_torque(np.zeros(6))[1] - empty[1]
    assert abs(extra) == pytest.approx(50.0 * 9.81 * lever / nj130.dynamics.drive.gear_ratio[1], rel=1e-9)
    assert nj130.dynamics.payload is None  # the robot passed in stays as it was
    assert np.array_equal(nj130.dynamics.motor_holding_torque(np.zeros(6)), empty)
    plain = Job(JobSpec.model_validate(base), robot=loaded.robot)  # no payload in the job: the robot file's (none)
    assert plain.robot.dynamics.payload is None
    assert np.array_equal(plain.robot.dynamics.motor_holding_torque(np.zeros(6)), empty)


def test_a_move_that_does_not_move_and_a_run_that_stops_early(nj130):
    from servoarm.twin.analysis import move_transients
    from servoarm.twin.job import job_from_dict, run_job

    job = job_from_dict(
        {
            "format": "servoarm-job/1",
            "robot": "comau-nj130",
            "task": {
                "angle_set": "paper",
                "start": {"joints": [0, 0, 0.35, 0, -0.35, 0]},
                "moves": [
                    {"type": "ptp", "joints": [0, 0, 0.35, 0, -0.35, 0], "dwell": 0.1},
                    {"type": "ptp", "joints": [0.1, 0, 0.35, 0, -0.35, 0]},
                    {"type": "ptp", "joints": [0.1, 0, 0.35, 0, -0.35, 0]},
                ],
            },
            "simulation": {"settle_time": 0.1, "log_every": 3},
        }
    )  # moves shorter than a log step
    r = run_job(job)
    still, moved, again = r.summary.moves
    assert still.start_s == still.end_s == 0.0 and still.end.overshoot_mm == 0.0
    assert again.start_s == again.end_s and again.joint_speed_overshoot == [None] * 6
    assert moved.start_s == pytest.approx(0.1) and moved.end_s > moved.start_s
    assert again.end.settling_time_s is not None  # the robot comes to rest after the last move
    # The log of a run that stopped during the first move: the second is left out, nothing fails.
    import dataclasses

    n = int(np.searchsorted(r.sim.t, 0.05))
    cut = dataclasses.replace(
        r.sim,
        **{
            f.name: getattr(r.sim, f.name)[:n]
            for f in dataclasses.fields(r.sim)
            if isinstance(getattr(r.sim, f.name), np.ndarray)
        },
    )
    from servoarm.twin.analysis import tracks

    assert [m.move for m in move_transients(r.plan, cut, tracks(nj130, r.plan, cut), 5e-5)] == [1]


def test_a_diverged_run_keeps_its_log_and_exits_2(tmp_path, monkeypatch, capsys):
    import dataclasses
    import servoarm.twin.job
    from servoarm.drives.simulate import SimulationDiverged, simulate

    def diverging(*args, **kwargs):  # the real run, cut at 0.3 s with a NaN row as the core leaves it
        r = simulate(*args, **kwargs)
        n = int(np.searchsorted(r.t, 0.3))
        cut = dataclasses.replace(
            r,
            **{
                f.name: getattr(r, f.name)[:n].copy()
                for f in dataclasses.fields(r)
                if isinstance(getattr(r, f.name), np.ndarray)
            },
        )
        cut.q[-1, 2] = np.nan
        raise SimulationDiverged("the simulation diverged at t = 0.3 s on axis 3", cut)

    monkeypatch.setattr(servoarm.twin.job, "simulate", diverging)
    (tmp_path / "job.yaml").write_text(JOB)
    assert main(["run", str(tmp_path / "job.yaml"), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert "diverged at t = 0.3 s on axis 3; the log up to then is in" in capsys.readouterr().err
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    c = columns(tmp_path / "out" / "timeseries.parquet")
    assert s["error"].startswith("the simulation diverged") and c["t_s"][-1] < 0.3
    assert all(np.all(np.isfinite(v)) for v in c.values())  # up to the last finite sample


def test_the_end_of_each_move_recomputed_from_the_files(job_result):
    s = json.loads((job_result / "summary.json").read_text())
    c, plan = columns(job_result / "timeseries.parquet"), columns(job_result / "setpoints.parquet")
    band = s["settle_band_m"]
    for m in s["moves"]:
        k = np.nonzero(plan["move"] == m["move"] - 1)[0]
        k_end = k[np.abs(plan["s_dot"][k]) > 1e-12][-1] + 1
        assert m["end_s"] == pytest.approx(plan["t_s"][k_end], abs=1e-12)
        p_end = np.array([plan[f"{n}_m"][k_end] for n in "xyz"])
        later = plan["t_s"][plan["move"] > m["move"] - 1]
        after = (c["t_s"] >= m["end_s"] - 1e-9) & (c["t_s"] < (later[0] if len(later) else np.inf) - 1e-9)
        err = np.stack([c[f"{n}_actual_m"][after] for n in "xyz"], axis=1) - p_end
        direction = p_end - np.array([plan[f"{n}_m"][k_end - 1] for n in "xyz"])
        assert m["end"]["overshoot_mm"] == pytest.approx(
            max(0, (err @ direction).max() / np.linalg.norm(direction)) * 1e3, abs=1e-12
        )
        outside = np.nonzero(np.linalg.norm(err, axis=1) > band)[0]
        t_after = c["t_s"][after]
        expected = 0.0 if len(outside) == 0 else t_after[outside[-1] + 1] - m["end_s"]
        assert m["end"]["settling_time_s"] == pytest.approx(expected, abs=1e-12)
        # With feedforward the axes stop on their end points to within micrometres.
        assert m["end"]["overshoot_mm"] < 0.01
