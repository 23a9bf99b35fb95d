"""Hostile and careless inputs (issue 19): each gets one clear message, fast, in bounded memory;
no file a job reads is overwritten; no content of a foreign file reaches a message."""

import tracemalloc

import numpy as np
import pytest
import yaml

from servoarm.cli.main import main
from servoarm.io.errors import ServoarmError
from servoarm.model.robot import Robot, bundled_robot_files
from servoarm.model.robotfile import parse_robot_spec

NJ130_TEXT = open(bundled_robot_files()["comau-nj130"]).read()


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def one_error(capsys, *argv) -> str:
    """The CLI's single error line (exit 2, nothing on stdout)."""
    code, out, err = run(capsys, *argv)
    assert code == 2, (code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"servoarm {argv[0]}: error: "), err
    return err


# -- 2: YAML bombs, deep nesting, size, merge keys -----------------------------------------------


def billion_laughs(levels=9, width=9) -> str:
    lines = ['a0: &a0 ["lol"]']
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\nformat: servoarm-robot/1\nname: bomb\n"


@pytest.mark.parametrize("kind", ["show", "run", "plan"])
def test_an_alias_bomb_is_refused_fast_in_one_message(tmp_path, capsys, kind):
    file = tmp_path / "bomb.yaml"
    file.write_text(billion_laughs())
    tracemalloc.start()
    if kind == "show":
        err = one_error(capsys, "show", file)
    elif kind == "run":
        err = one_error(capsys, "run", file, "--out", tmp_path / "out")
    else:
        err = one_error(capsys, "plan", "comau-nj130", file, "--out", tmp_path / "out")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "aliases are expanded" in err and str(file) in err
    assert peak < 50e6  # 9^9 values expanded would be gigabytes


def test_a_value_that_holds_itself_is_refused(tmp_path, capsys):
    file = tmp_path / "cycle.yaml"
    file.write_text("format: servoarm-robot/1\nname: &n [*n]\n")
    assert "holds itself" in one_error(capsys, "show", file)


YAML_BOUNDS_SCRIPT = """
import sys
if sys.argv[1] == "python":
    sys.modules["yaml._yaml"] = None  # as if PyYAML had been built without libyaml
from servoarm.io import yamlfiles
from servoarm.io.errors import ServoarmError
print(yamlfiles._Parser.__module__)
texts = ["[" * 100_000, "a: &a [1]\\nb: [*a" + ", *a" * 20_000 + "]", "a: 1\\nb: 2\\na: 3", "x: yes\\ny: [1, {z: 2}]",
         "a: \\u00e9\\nb: x\\u0001y", "# \\u00b1170\\u00b0 \\u4e2d\\u4e2d\\r\\n\\na: \\u001b[2J" + "\\n" * 10]
for text in texts:
    try:
        print("value", yamlfiles.load_yaml(text, "f.yaml"))
    except ServoarmError as e:
        print("refused", e)
"""


def test_yaml_without_libyaml_keeps_the_same_bounds_and_messages():
    """The loader's parser is libyaml's where PyYAML has it, PyYAML's own otherwise: both refuse
    the same documents with the same messages (the bounds are checked by the composer)."""
    import subprocess
    import sys

    outputs = {
        parser: subprocess.run(
            [sys.executable, "-c", YAML_BOUNDS_SCRIPT, parser], capture_output=True, text=True, check=True
        ).stdout.splitlines()
        for parser in ("libyaml", "python")
    }
    assert outputs["libyaml"][0] == "yaml._yaml" and outputs["python"][0] == "servoarm.io.yamlfiles"
    assert (
        outputs["libyaml"][1:]
        == outputs["python"][1:]
        == [
            "refused f.yaml:1: not valid YAML (nested deeper than 64 levels)",
            "refused f.yaml:2: not valid YAML (more than 10000 aliases)",
            "refused f.yaml:3: not valid YAML (duplicate key 'a')",
            "value {'x': 'yes', 'y': [1, {'z': 2}]}",
            "refused f.yaml:2: not valid YAML (character U+0001, which YAML does not allow)",
            "refused f.yaml:3: not valid YAML (character U+001B, which YAML does not allow)",
        ]
    )


def test_deep_nesting_is_refused_without_a_recursion_error(tmp_path, capsys):
    file = tmp_path / "deep.yaml"
    file.write_text("[" * 100_000)
    err = one_error(capsys, "show", file)
    assert "nested deeper than" in err and f"{file}:1" in err


def test_a_huge_robot_file_is_refused_before_it_is_parsed(tmp_path, capsys):
    joints = "".join("  - {name: J, velocity: 1, acceleration: 1, position_dh: [-1, 1]}\n" for _ in range(40_000))
    file = tmp_path / "huge.yaml"
    file.write_text(NJ130_TEXT + "extra_joints:\n" + joints)
    assert file.stat().st_size > 2**21
    assert "too large for a robot file" in one_error(capsys, "show", file)


def test_merge_keys_are_supported_and_the_keys_beside_them_win():
    lines = NJ130_TEXT.splitlines(keepends=True)
    first = lines.index(next(line for line in lines if line.startswith("  - {name: J1,")))
    lines[first] = "  - &j1 {name: J1, position_dh: [-180, 180], velocity: 110, acceleration: 600, jerk: 10000}\n"
    lines[first + 1] = "  - {<<: *j1, name: J2, position_dh: [-60, 125], acceleration: 500}\n"
    robot = Robot(parse_robot_spec("".join(lines), "merge.yaml"))
    reference = Robot.load("comau-nj130")
    assert np.allclose(robot.velocity, reference.velocity) and np.allclose(robot.acceleration, reference.acceleration)
    assert robot.joint_names[:2] == ["J1", "J2"] and np.allclose(robot.lower, reference.lower)


def test_a_duplicate_key_is_still_refused_beside_a_merge():
    from servoarm.io.yamlfiles import load_yaml

    with pytest.raises(ServoarmError, match=r"m.yaml:2: .*duplicate key 'a'"):
        load_yaml("b: &b {x: 1}\nm: {<<: *b, a: 1, a: 2}\n", "m.yaml")


# -- 4: no content of a foreign file in messages -----------------------------------------------

SECRET = "root:$6$secretsalt$hashhashhash:19000:0:99999:7:::\ndaemon:*:19000:0:99999:7:::\n"


def test_a_foreign_robot_file_gives_one_line_without_its_content(tmp_path, capsys):
    foreign = tmp_path / "shadow"
    foreign.write_text(SECRET)
    job = tmp_path / "job.yaml"
    job.write_text("format: servoarm-job/1\nrobot: shadow\ntask_file: t.yaml\n")
    err = one_error(capsys, "run", job, "--out", tmp_path / "out")
    assert "secretsalt" not in err and "daemon" not in err and "19000" not in err
    assert "not a robot file: it has no 'format: servoarm-robot/1'" in err and err.count("\n") == 1


@pytest.mark.parametrize("text", [SECRET, "name: x\npassword: hunter2\n", "- hunter2\n", "hunter2\n"])
def test_foreign_yaml_is_refused_for_every_kind_without_content(tmp_path, capsys, text):
    file = tmp_path / "foreign.yaml"
    file.write_text(text)
    for argv in (
        ["show", file],
        ["run", file, "--out", tmp_path / "o"],
        ["plan", "comau-nj130", file, "--out", tmp_path / "o"],
        ["sweep", file, "--out", tmp_path / "o"],
    ):
        err = one_error(capsys, *argv)
        assert "hunter2" not in err and "secretsalt" not in err, err
        assert "it has no 'format: servoarm-" in err


def test_a_foreign_path_csv_is_refused_without_its_first_line(tmp_path, capsys):
    (tmp_path / "passwd").write_text("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/:/usr/sbin/nologin\n")
    task = tmp_path / "task.yaml"
    task.write_text(
        "format: servoarm-task/1\nangle_set: paper\nstart: {joints: [0, 0, 0.3, 0, -0.3, 0]}\n"
        "moves:\n  - {type: path, csv: passwd}\n"
    )
    err = one_error(capsys, "plan", "comau-nj130", task, "--out", tmp_path / "out")
    assert "nologin" not in err and "bash" not in err
    assert "passwd" in err and "names none of the columns" in err


def test_a_bad_cell_of_our_own_csv_is_still_quoted(tmp_path, capsys):
    (tmp_path / "p.csv").write_text("x_m,y_m,z_m,a_rad,b_rad,c_rad\n1,0,1,0,1.5,0\n1,0,1,0,oops,0\n")
    task = tmp_path / "task.yaml"
    task.write_text(
        "format: servoarm-task/1\nangle_set: paper\nstart: {joints: [0, 0, 0.3, 0, -0.3, 0]}\n"
        "moves:\n  - {type: path, csv: p.csv}\n"
    )
    err = one_error(capsys, "plan", "comau-nj130", task, "--out", tmp_path / "out")
    assert "p.csv:3" in err and "'oops'" in err and "b_rad" in err


def test_names_with_control_characters_are_refused_and_echoed_escaped(tmp_path, capsys):
    file = tmp_path / "r.yaml"
    file.write_text(NJ130_TEXT.replace("name: comau-nj130", 'name: "a\\nservoarm show: error: fake\\u001b[31m"', 1))
    err = one_error(capsys, "show", file)
    assert "\x1b" not in err and "\nservoarm show: error: fake" not in err
    assert "field 'name' = 'a\\nservoarm show: error: fake\\x1b[31m'" in err and "control character" in err
    job = tmp_path / "job.yaml"
    job.write_text('format: servoarm-job/1\nname: "x\\u001b[2J"\nrobot: comau-nj130\ntask_file: t.yaml\n')
    assert "control character" in one_error(capsys, "run", job, "--out", tmp_path / "out")


def test_a_raw_control_character_in_a_file_gets_one_line_naming_its_line(tmp_path, capsys):
    file = tmp_path / "r.yaml"
    file.write_text("format: servoarm-robot/1\nname: a\x1b[2Jb\n")
    err = one_error(capsys, "show", file)
    assert f"{file}:2: not valid YAML (character U+001B" in err and "\x1b" not in err


# -- 3: --out '' and --out /, and outputs that would replace the job's inputs --------------------

PATH_TASK = (
    "format: servoarm-task/1\nangle_set: paper\nstart: {pose: [1.3975, 0, 1.3469, 0, 1.5708, 0], "
    "config: [-1, -1, 1]}\nmoves:\n  - {type: path, csv: setpoints.csv}\n"
)
PATH_CSV = "x_m,y_m,z_m,a_rad,b_rad,c_rad\n1.3975,0,1.3469,0,1.5708,0\n1.3975,0.01,1.3469,0,1.5708,0\n"


def job_folder(tmp_path):
    (tmp_path / "task.yaml").write_text(PATH_TASK)
    (tmp_path / "setpoints.csv").write_text(PATH_CSV)
    (tmp_path / "report.html").write_text("the user's own report")
    job = tmp_path / "job.yaml"
    job.write_text(
        "format: servoarm-job/1\nrobot: comau-nj130\ntask_file: task.yaml\n"
        "simulation: {settle_time: 0.01}\noutput: {plots: false, report: false}\n"
    )
    return job


def test_an_empty_out_is_refused_and_the_current_folder_is_untouched(tmp_path, capsys, monkeypatch):
    job = job_folder(tmp_path)
    (tmp_path / "s.yaml").write_text(
        "format: servoarm-sweep/1\njob: job.yaml\nvary:\n  - grid: {simulation.settle_time: [0.01, 0.02]}\n"
    )
    monkeypatch.chdir(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    for argv in (
        ["run", job, "--out", ""],
        ["plan", "comau-nj130", "task.yaml", "--out", " "],
        ["sweep", "s.yaml", "--out", ""],
    ):
        assert "an empty folder name" in one_error(capsys, *argv)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_the_root_is_refused_as_an_output_folder(tmp_path, capsys):
    assert "the root of the file system" in one_error(capsys, "run", job_folder(tmp_path), "--out", "/")


@pytest.mark.parametrize("command", ["run", "plan"])
def test_outputs_never_replace_a_file_the_job_reads(tmp_path, capsys, command, monkeypatch):
    job = job_folder(tmp_path)
    monkeypatch.chdir(tmp_path)
    argv = ["run", job] if command == "run" else ["plan", "comau-nj130", "task.yaml"]
    err = one_error(capsys, *argv, "--out", ".")
    assert "would replace setpoints.csv, which this run reads" in err
    assert (tmp_path / "setpoints.csv").read_text() == PATH_CSV
    assert (tmp_path / "report.html").read_text() == "the user's own report"
    code, _, _ = run(capsys, *argv, "--out", tmp_path / "out", *(["--quiet"] if command == "run" else []))
    assert code == 0 and (tmp_path / "out" / "setpoints.csv").read_text() != PATH_CSV


def test_compare_never_replaces_its_measured_file(tmp_path, capsys):
    job = job_folder(tmp_path)
    assert run(capsys, "run", job, "--out", tmp_path / "run", "--quiet")[0] == 0
    (tmp_path / "m").mkdir()
    measured = tmp_path / "m" / "comparison.csv"
    measured.write_text("t_s,x_m,y_m,z_m\n0,1.3975,0,1.3469\n0.1,1.3975,0.001,1.3469\n")
    err = one_error(capsys, "compare", tmp_path / "run", measured, "--out", tmp_path / "m")
    assert "would replace comparison.csv" in err and measured.read_text().startswith("t_s,x_m")


# -- 6, 11, 14: Ctrl-C, a read-only folder, temporaries of a killed run ------------------------


def test_ctrl_c_during_a_run_prints_one_line_and_exits_130(tmp_path):
    import signal
    import subprocess
    import time
    from conftest import SCRIPT

    job = job_folder(tmp_path)
    job.write_text(job.read_text().replace("settle_time: 0.01", "settle_time: 600"))
    # A Ctrl-C reaches the run as from a terminal: SIGINT at its default in the child, however
    # pytest was started (a shell starts a background job `cmd &` with SIGINT ignored; children
    # inherit that, and Python then installs no KeyboardInterrupt handler).
    proc = subprocess.Popen(
        [SCRIPT, "run", str(job), "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while not (tmp_path / "out").exists() and time.monotonic() < deadline:  # the run has begun
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == "servoarm run: interrupted"
    assert not (tmp_path / "out" / "summary.json").exists()


def test_an_earlier_runs_files_that_are_not_there_are_not_removed(tmp_path, monkeypatch):
    # A read-only folder fails every unlink, even of a file not there (root ignores the mode,
    # so the refusal is simulated): nothing to remove must not give "cannot remove".
    from pathlib import Path
    from servoarm.io.files import remove_files

    def refuse(self, missing_ok=False):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "unlink", refuse)
    remove_files(tmp_path, ["summary.json", "tcp.png"])
    (tmp_path / "tcp.png").write_text("old")
    with pytest.raises(ServoarmError, match="tcp.png: cannot remove this file of an earlier run"):
        remove_files(tmp_path, ["summary.json", "tcp.png"])


def test_temporaries_of_a_killed_run_are_removed_by_the_next(tmp_path, capsys):
    job = job_folder(tmp_path)
    job.write_text(job.read_text().replace("plots: false", "plots: true"))
    out = tmp_path / "out"
    out.mkdir()
    for name in (".tcp.png.x8f2k1.tmp", ".summary.json.ab12.tmp", ".notes.txt.tmp", "tcp.png.tmp"):
        (out / name).write_text("left over")
    assert run(capsys, "run", job, "--out", out, "--quiet")[0] == 0
    names = {p.name for p in out.iterdir()}
    assert ".tcp.png.x8f2k1.tmp" not in names and ".summary.json.ab12.tmp" not in names
    assert {".notes.txt.tmp", "tcp.png.tmp", "tcp.png", "summary.json"} <= names  # not servoarm's own


# -- 5: damaged run files of a sweep --------------------------------------------------------------


def test_a_resumed_sweep_redoes_damaged_run_files_and_names_an_unreadable_one(tmp_path, capsys):
    from servoarm.studies.sweep import RunStore, read_sweep

    job = job_folder(tmp_path)
    sweep_file = tmp_path / "s.yaml"
    sweep_file.write_text(
        "format: servoarm-sweep/1\njob: job.yaml\nvary:\n  - grid: {simulation.settle_time: [0.01, 0.02]}\n"
    )
    out = tmp_path / "sweep"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    first, second = sorted((out / "runs").glob("*.parquet"))
    kept = {p.name: p.read_bytes() for p in (first, second)}
    first.write_bytes(b"")
    second.write_text("not parquet\n")
    capsys.readouterr()
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1"]) == 0
    assert "2 runs, 0 recorded before, 2 done" in capsys.readouterr().out
    assert {p.name: p.read_bytes()[:4] for p in (first, second)} == {n: b"PAR1" for n in kept}
    first.write_bytes(b"PAR1" + b"\0" * 64 + b"PAR1")  # the marks, but no Parquet inside
    with pytest.raises(ServoarmError, match=f"{first}: a damaged run file that cannot be read; delete it"):
        RunStore(out, read_sweep(sweep_file)).read()
    assert job.is_file()


# -- 8, 13, 15: numbers in exponent form, bounds of ik and holding, help texts --------------------


def test_negative_numbers_in_exponent_form_are_numbers(capsys):
    import json
    from servoarm.cli.main import build_parser

    code, out, err = run(capsys, "fk", "comau-nj130", "-1e-3", "0", "0", "0", "0", "-6.0e-18", "--json")
    code2, out2, _ = run(capsys, "fk", "comau-nj130", "-0.001", "0", "0", "0", "0", "0", "--json")
    assert code == code2 == 0 and json.loads(out)["position"] == json.loads(out2)["position"]
    code, out, err = run(
        capsys,
        "ik",
        "comau-nj130",
        "1.3975",
        "0",
        "1.3469",
        "0",
        "1.5708",
        "0",
        "--reference",
        "-1e-3",
        "0",
        "0",
        "0",
        "0",
        "0",
        "--json",
    )
    assert code == 0, err
    args = build_parser().parse_args(["compare", "r", "m.csv", "--out", "o", "--time-offset", "-1e-3"])
    assert args.time_offset == -1e-3


def test_ik_and_holding_bound_their_inputs(capsys):
    assert "beyond +-10000 rad: no angle" in one_error(
        capsys, "ik", "comau-nj130", "1", "0", "1", "0", "0", "1e20", "--deg"
    )
    assert "no position" in one_error(capsys, "ik", "comau-nj130", "1e300", "0", "1", "0", "0", "0")
    assert "--reference" in one_error(
        capsys, "ik", "comau-nj130", "1", "0", "1", "0", "0", "0", "--reference", "1e9", "0", "0", "0", "0", "0"
    )
    assert "--payload 1e+300: must be a mass of 0 to 100000 kg" in one_error(
        capsys, "holding", "comau-nj130", "0", "0", "0", "0", "0", "0", "--payload", "1e300"
    )


def test_the_help_texts_are_whole(capsys):
    from servoarm.cli.main import build_parser

    text = build_parser().format_help()
    assert "User errors print one message and exit 2." in " ".join(text.split())
    ik = [a for a in build_parser()._subparsers._group_actions[0].choices.items() if a[0] == "ik"][0][1]
    assert ik.format_usage().count("x y z a b c") == 1


# -- 7, 10: a blend at a reversal, a blend of exactly half a line ----------------------------------


def blended_task(tmp_path, back_to, blend, length_unit="mm", y0=0.0, length=300.0):
    scale = 1.0 if length_unit == "mm" else 1e-3
    start = [1397.5 * scale, y0 * scale, 1346.9 * scale, 0, 90, 0]
    out = [1397.5 * scale, (y0 + length) * scale, 1346.9 * scale, 0, 90, 0]
    file = tmp_path / "task.yaml"
    file.write_text(
        yaml.safe_dump(
            {
                "format": "servoarm-task/1",
                "units": {"length": length_unit, "angle": "deg"},
                "angle_set": "paper",
                "start": {"pose": start, "config": [-1, -1, 1]},
                "moves": [
                    {"type": "lin", "to": out, "blend": blend * scale},
                    {"type": "lin", "to": [v * scale if i in (0, 1, 2) else v for i, v in enumerate(back_to)]},
                ],
            }
        )
    )
    return file


def test_a_blend_at_a_reversal_is_refused_in_words(tmp_path, capsys):
    import warnings

    task = blended_task(tmp_path, [1397.5, 0, 1346.9, 0, 90, 0], 10)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no NaN RuntimeWarning on the way
        err = one_error(capsys, "plan", "comau-nj130", task, "--out", tmp_path / "out")
    assert "turns back by 180.00 deg" in err and "blend: 0" in err


@pytest.mark.parametrize("unit", ["mm", "m"])
def test_a_blend_of_exactly_half_a_line_is_accepted_in_either_unit(tmp_path, capsys, unit):
    # 70 mm from y = 7 mm, then 70 mm at 90 deg: 35 mm * 1e-3 rounds above half of |b - a| in m
    task = blended_task(tmp_path, [1327.5, 77, 1346.9, 0, 90, 0], 35, unit, y0=7.0, length=70.0)
    code, out, err = run(capsys, "plan", "comau-nj130", task, "--out", tmp_path / "out", "--quiet")
    assert code == 0, err


# -- 11: messages that name the field in the file's own units, and numbers that are not 0.000000 ---


def test_a_limit_out_of_range_is_named_in_the_tasks_units(tmp_path, capsys):
    task = tmp_path / "task.yaml"
    task.write_text(
        "format: servoarm-task/1\nunits: {length: mm, angle: deg}\nangle_set: paper\n"
        "start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}\nlimits: {path_jerk: 1e-9}\n"
        "moves:\n  - {type: lin, to: [1397.5, 300, 1346.9, 0, 90, 0]}\n"
    )
    err = one_error(capsys, "plan", "comau-nj130", task, "--out", tmp_path / "out")
    assert f"{task}: field 'limits.path_jerk' = 1e-09 mm/s^3: must lie in [1e-06, 1e+15] mm/s^3" in err


def test_a_tiny_rotor_inertia_is_printed_as_a_number_and_named(tmp_path):
    from servoarm.drives.simulate import simulate

    spec = yaml.safe_load(NJ130_TEXT)
    spec["dynamics"]["drives"][5]["rotor_inertia"] = 1e-12
    robot = Robot(parse_robot_spec(yaml.safe_dump(spec), "tiny"))
    with pytest.raises(ServoarmError, match=r"axis 6: .*over rotor inertia 1e-12 kg m\^2\): check the rotor inertia"):
        simulate(robot, None, np.zeros((5, 6)))


# -- 15: no minus signs on zeros --------------------------------------------------------------------


def test_a_zero_length_move_and_a_tiny_offset_print_no_negative_zero(tmp_path, capsys):
    import json

    task = tmp_path / "task.yaml"
    task.write_text(
        "format: servoarm-task/1\nunits: {length: mm, angle: deg}\nangle_set: paper\n"
        "start: {pose: [1397.5, 0, 1346.9, 0, 90, 0], config: [-1, -1, 1]}\n"
        "moves:\n  - {type: lin, to: [1397.5, 0, 1346.9, 0, 90, 0]}\n"
    )
    code, out, err = run(capsys, "plan", "comau-nj130", task, "--out", tmp_path / "plan")
    assert code == 0 and "planned 1 moves, 0.000 s" in out
    assert '"duration_s": 0.0,' in (tmp_path / "plan" / "plan.json").read_text()
    assert (tmp_path / "plan" / "setpoints.csv").read_text().splitlines()[1].startswith("0,")
    job = job_folder(tmp_path)
    assert run(capsys, "run", job, "--out", tmp_path / "run", "--quiet")[0] == 0
    (tmp_path / "m.csv").write_text("t_s,x_m,y_m,z_m\n0.01,1.3975,0,1.3469\n0.1,1.3975,0.001,1.3469\n")
    code, out, err = run(
        capsys, "compare", tmp_path / "run", tmp_path / "m.csv", "--out", tmp_path / "cmp", "--time-offset", "-1e-12"
    )
    assert code == 0 and "time offset 0.0000 s (given)" in out, err
    assert json.loads((tmp_path / "cmp" / "compare.json").read_text())["time_offset_s"] == -1e-12


# -- 9: a sweep's workers bounded, its checking shown -----------------------------------------------


def test_sweep_workers_are_bounded_and_checking_reports_progress(tmp_path, capsys):
    from servoarm.studies.sweep import read_sweep
    from servoarm.studies.sweep_runner import MAX_WORKERS_PER_CORE, available_cores

    job_folder(tmp_path)
    sweep = tmp_path / "s.yaml"
    sweep.write_text(
        "format: servoarm-sweep/1\njob: job.yaml\n"
        "vary:\n  - grid: {simulation.settle_time: [0.01, 0.02, 0.03], simulation.log_every: [1, 2]}\n"
    )
    most = MAX_WORKERS_PER_CORE * available_cores()
    err = one_error(capsys, "sweep", sweep, "--out", tmp_path / "o", "--workers", "100000")
    assert f"--workers 100000: must be 1 to {most}" in err and not (tmp_path / "o").exists()
    seen = []
    assert len(read_sweep(sweep, lambda checked, total: seen.append((checked, total))).runs) == 6
    assert seen == [(i, 6) for i in range(1, 7)]


# -- 16: plausibility -------------------------------------------------------------------------------


def test_millimetres_labelled_metres_and_degrees_labelled_radians_are_warned_about(tmp_path, capsys):
    from servoarm.io.errors import ServoarmWarning

    job = job_folder(tmp_path)
    assert run(capsys, "run", job, "--out", tmp_path / "run", "--quiet")[0] == 0
    (tmp_path / "m.csv").write_text("t_s,x_m,y_m,z_m\n0.01,1397.5,0,1346.9\n0.1,1397.5,1,1346.9\n")
    code, out, err = run(capsys, "compare", tmp_path / "run", tmp_path / "m.csv", "--out", tmp_path / "cmp", "--quiet")
    assert code == 0 and err.count("\n") == 1
    assert err.startswith(
        f"servoarm compare: warning: {tmp_path / 'm.csv'}: columns 'x_m', 'y_m', 'z_m': lengths up to 1397.5 m"
    )
    assert "millimetres labelled as metres?" in err
    file = tmp_path / "r.yaml"
    file.write_text(NJ130_TEXT.replace("units: {length: m, angle: deg}", "units: {length: m, angle: rad}", 1))
    with pytest.warns(ServoarmWarning, match=r"joint ranges: angles up to 720 rad \(41253 deg\).*degrees labelled"):
        Robot.load(str(file))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", ServoarmWarning)
        for name in bundled_robot_files():
            Robot.load(name)
