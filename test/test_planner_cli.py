"""`srb-jump plan` end to end: outputs, summary line, exit codes and messages."""

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_plan_process(*args):
    """`srb-jump plan` as its own process: the console path, exit status and streams."""
    return subprocess.run([sys.executable, "-m", "srb_jump_apps.cli", "plan", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)


def run_plan(*args):
    """`srb-jump plan` in this process: the console script's status and streams.

    argparse exits included, without an interpreter start per case; an uncaught exception
    fails the test as a traceback would.
    """
    from srb_jump_apps.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(["plan", *args])
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 2
    return subprocess.CompletedProcess(args, status, out.getvalue(), err.getvalue())


def test_default_jump_writes_all_outputs(tmp_path):
    out = run_plan_process("--height", "0.10", "--out", str(tmp_path / "plan.json"), "--plot",
                   str(tmp_path / "plan.png"), "--export-c", str(tmp_path / "plan.h"), "--csv",
                   str(tmp_path / "plan.csv"), "--repeat", "3")
    assert out.returncode == 0, out.stderr
    line = out.stdout.splitlines()[0]
    for word in ("rise 10.0 cm", "flight", "peak force", "solve", "iterations"):
        assert word in line
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["format"] == "srb_jump_plan/2" and len(data["solver"]["solve_times_s"]) == 3
    for name in ("plan.png", "plan.h", "plan.csv"):
        assert (tmp_path / name).stat().st_size > 0


def test_turn_with_seed_formulation_and_ipopt(tmp_path):
    out = run_plan("--yaw", "1.57", "--height", "0.10", "--solver", "ipopt", "--formulation",
                   "seed", "--out", str(tmp_path / "p.json"), "--stand-height", "0.18")
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "p.json").read_text())
    assert data["solver"]["name"] == "ipopt" and data["solver"]["formulation"] == "seed"
    assert abs(data["euler"][-1][2] - 1.57) < 0.02 and data["request"]["jump_type"] == "turn"


@pytest.mark.parametrize("args, text", [
    (("--height", "-0.1"), "height: -0.1 m must be positive"),
    (("--height", "0.005"), "height: 0.005 m is too small to leave the ground meaningfully"),
    (("--height", "nan"), "height: nan is not finite"),
    (("--height", "0.6"), "INFEASIBLE: height: a rise of 0.600 m exceeds"),
    (("--height", "1e308"), "INFEASIBLE: height: a rise of 1e+308 m exceeds"),
    (("--type", "Y" * 5000), "jump_type: '" + "y" * 37 + "... (5000 characters)' is not one of"),
    (("--yaw", "4"), "yaw: 4.0 rad is beyond what wheel_biped can turn"),
    (("--stand-height", "0.3"), "stand_height: 0.3 m outside the allowed range [0.15, 0.24] m"),
    (("--robot", "nope"), "unknown robot 'nope'"),
    (("--solver", "fatrop", "--formulation", "seed"), "fatrop needs the stage structure"),
    (("--repeat", "0"), "--repeat: 0 must be an integer >= 1"),
    (("--knots", "18,14"), "--knots: '18,14' must be three integers P,F,L"),
    (("--knots", "a,b,c"), "--knots: 'a,b,c' must be three integers P,F,L"),
    (("--knots", "1,14,18"), "knots.push: 1 is not an integer in [2, 500]"),
])
def test_bad_requests_exit_nonzero_without_traceback(args, text):
    out = run_plan(*args)
    assert out.returncode == 2
    assert text in out.stderr
    assert "Traceback" not in out.stderr and out.stdout == ""


def test_robot_comes_from_the_planner_yaml(tmp_path):
    import yaml

    from srb_jump_planner.resources import config_path

    data = yaml.safe_load(config_path("planner.yaml").read_text())
    data["robot"] = "nope"
    path = tmp_path / "planner.yaml"
    path.write_text(yaml.safe_dump(data))
    out = run_plan("--config", str(path))
    assert out.returncode == 2 and "unknown robot 'nope'" in out.stderr
    # An explicit --robot wins over the file.
    out = run_plan("--config", str(path), "--robot", "wheel_biped", "--quiet")
    assert out.returncode == 0, out.stderr


def test_unwritable_output_is_a_clean_error(tmp_path):
    out = run_plan("--height", "0.1", "--out", str(tmp_path / "missing" / "plan.json"))
    assert out.returncode == 2 and "cannot write" in out.stderr
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize("bad, reason", [
    (("--plot", "/missing/x.png"), "--plot: cannot write /missing/x.png: folder /missing does "
     "not exist; nothing was written"),
    (("--plot", "{tmp}/x.nope"), "--plot: cannot write {tmp}/x.nope: '.nope' is not one of the "
     "formats .png, .svg, .pdf, .jpg, .jpeg"),
    (("--csv", "{tmp}"), "--csv: cannot write {tmp}: it is a folder"),
    (("--csv", "{tmp}/keep.json"), "--csv: cannot write {tmp}/keep.json: the same path is "
     "given for another output"),
])
def test_a_failing_output_leaves_every_file_untouched(tmp_path, bad, reason):
    keep = tmp_path / "keep.json"
    keep.write_text('{"kept": true}\n')
    args = [a.replace("{tmp}", str(tmp_path)) for a in bad]
    out = run_plan("--height", "0.1", "--out", str(keep), "--export-c", str(tmp_path / "p.h"),
                   *args)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert reason.replace("{tmp}", str(tmp_path)) in out.stderr
    assert keep.read_text() == '{"kept": true}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.json"]  # no temp files left


def test_outputs_replace_existing_files_whole_and_keep_their_mode(tmp_path):
    keep = tmp_path / "plan.json"
    keep.write_text("old")
    keep.chmod(0o640)
    out = run_plan("--height", "0.1", "--out", str(keep), "--csv", str(tmp_path / "p.csv"),
                   "--quiet")
    assert out.returncode == 0, out.stderr
    assert json.loads(keep.read_text())["format"] == "srb_jump_plan/2"
    assert keep.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.csv", "plan.json"]


def test_output_set_writes_all_or_nothing(tmp_path):
    from srb_jump_planner.export import OutputError, OutputSet

    first, second = tmp_path / "a.txt", tmp_path / "b.txt"
    first.write_text("old a")

    def broken(path):
        raise OSError(28, "No space left on device")

    outputs = OutputSet()
    outputs.add("--a", str(first), lambda p: open(p, "w").write("new a"))
    outputs.add("--b", str(second), broken)
    outputs.add("--none", None, broken)  # an option not given is skipped
    assert len(outputs) == 2
    with pytest.raises(OutputError, match="--b: cannot write .*b.txt: No space left on device; "
                       "nothing was written"):
        outputs.commit()
    assert first.read_text() == "old a" and sorted(p.name for p in tmp_path.iterdir()) == \
        ["a.txt"]
    good = OutputSet()
    good.add("--a", str(first), lambda p: open(p, "w").write("new a"))
    good.add("--b", str(second), lambda p: open(p, "w").write("new b"))
    assert good.commit() == [str(first), str(second)]
    assert (first.read_text(), second.read_text()) == ("new a", "new b")


def test_call_refuses_a_bad_output_path_before_calling(tmp_path, ros_env):
    # No planner is running: the path is checked before the service is looked for.
    out = subprocess.run([sys.executable, "-m", "srb_jump_apps.cli", "call", "--out",
                          str(tmp_path / "missing" / "p.json"), "--timeout", "60"],
                         capture_output=True, text=True, cwd=ROOT, timeout=30, env=ros_env)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"--out: cannot write {tmp_path}/missing/p.json: folder {tmp_path}/missing does " \
        "not exist" in out.stderr


def test_solver_failure_is_a_clean_error():
    out = run_plan("--height", "0.1", "--solver", "ipopt", "--time-limit", "0.001")
    assert out.returncode == 2
    assert "solver failed: ipopt did not solve" in out.stderr and "time limit" in out.stderr
    assert "Traceback" not in out.stderr


def test_knots_option_sets_the_phase_knots(tmp_path):
    out = run_plan("--height", "0.10", "--knots", "10, 8,12", "--out", str(tmp_path / "p.json"))
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "p.json").read_text())
    assert [ph["knots"] for ph in data["phases"]] == [10, 8, 12]
    assert len(data["t"]) == 10 + 8 + 12 + 1
    for ph in data["phases"]:
        assert ph["dt"] * ph["knots"] == pytest.approx(ph["t_end"] - ph["t_start"], rel=1e-12)
    assert data["dt"] == data["phases"][1]["dt"]
    assert "N=30 (10+8+12)" in out.stdout.splitlines()[1]


def test_dt_max_option_is_gone():
    out = run_plan("--height", "0.10", "--dt-max", "0.01")
    assert out.returncode == 2 and "unrecognized arguments: --dt-max" in out.stderr
