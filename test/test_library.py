"""`srb-jump library`: plans, index, and a C header whose lookup a compiled C program uses.

One library is built for the module: height {0.08, 0.12, 0.30} x forward {0, 0.2} x yaw
{0, 1.0} at stand 0.18 m. A rise of 0.30 m is beyond the wheel biped (0.279 m), so those four
entries are listed as infeasible and left out of the header. test/c/library_lookup.c is
compiled against the header and its lookups are compared with the plan files.
"""

import json
import shutil
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from srb_jump_apps import library
from srb_jump_apps.cli import main as cli_main
from srb_jump_planner.plan import load_plan

C_SOURCE = Path(__file__).resolve().parent / "c" / "library_lookup.c"
GRID = ["--height", "0.08,0.12,0.30", "--forward", "0:0.2:2", "--yaw", "0,1.0",
        "--stand-height", "0.18"]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    """The library, its index and plans, and the C lookup program (None without a compiler)."""
    base = tmp_path_factory.mktemp("library")
    out = base / "lib"
    code = cli_main(["library", *GRID, "--out", str(out), "--quiet"])
    index = json.loads((out / "index.json").read_text())
    plans = {e["index"]: load_plan(out / e["file"])
             for e in index["entries"] if e["file"]}
    cc = shutil.which("cc") or shutil.which("gcc")
    exe = None
    if cc:
        exe = base / "library_lookup"
        build = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                                "-I", str(out), str(C_SOURCE), "-o", str(exe)],
                               capture_output=True, text=True, timeout=120)
        assert build.returncode == 0, build.stderr[-3000:]
    return SimpleNamespace(out=out, code=code, index=index, plans=plans, exe=exe)


def lookup(lib, *query):
    if lib.exe is None:
        pytest.skip("no C compiler (cc or gcc) on this machine")
    proc = subprocess.run([str(lib.exe), *map(repr, query)], capture_output=True, text=True,
                          timeout=30)
    assert proc.returncode in (0, 1), proc.stderr
    return json.loads(proc.stdout)


def test_index_lists_every_grid_point_and_the_infeasible_ones_with_the_bound(lib):
    assert lib.code == 1   # written, but not every entry could be planned
    idx = lib.index
    assert idx["format"] == library.FORMAT and idx["lookup"] == "nearest"
    assert idx["axes"] == {"height": [0.08, 0.12, 0.3], "forward": [0.0, 0.2],
                           "yaw": [0.0, 1.0]}
    assert idx["lookup_steps"] == pytest.approx([0.04, 0.2, 1.0])
    entries = idx["entries"]
    assert len(entries) == 12 and [e["index"] for e in entries] == list(range(12))
    # Height varies slowest, then forward, then yaw.
    assert [(e["height"], e["forward"], e["yaw"]) for e in entries[:3]] == [
        (0.08, 0.0, 0.0), (0.08, 0.0, 1.0), (0.08, 0.2, 0.0)]
    planned = [e for e in entries if e["status"] == "ok"]
    beyond = [e for e in entries if e["height"] == 0.3]
    assert len(planned) == 8 and len(beyond) == 4
    for e in beyond:
        assert e["status"] == "infeasible" and "0.279 m" in e["error"]
        assert e["file"] is None and e["header_index"] is None
    assert sorted(e["header_index"] for e in planned) == list(range(8))


def test_each_plan_file_is_a_plan_that_does_the_requested_jump(lib):
    for e in lib.index["entries"]:
        if e["status"] != "ok":
            continue
        plan = lib.plans[e["index"]]
        assert plan.format == "srb_jump_plan/2" and plan.plan_id == e["plan_id"]
        assert plan.metrics.rise == pytest.approx(e["height"], abs=1e-6)
        assert plan.position[-1, 0] == pytest.approx(e["forward"], abs=1e-6)
        assert plan.euler[-1, 2] == pytest.approx(e["yaw"], abs=1e-6)
        assert plan.stand_height == 0.18
        assert e["metrics"]["peak_force"] == pytest.approx(plan.metrics.peak_force)


def test_header_lookup_matches_the_plan_files(lib):
    entries = [e for e in lib.index["entries"] if e["status"] == "ok"]
    for e in entries:
        # Exact match on the grid point.
        got = lookup(lib, e["height"], e["forward"], e["yaw"], 1e-9)
        plan = lib.plans[e["index"]]
        assert got["entry"] == e["header_index"] and got["plan_id"] == plan.plan_id
        assert (got["n_entries"], got["n_knots"], got["n_contacts"]) == (8, plan.n_knots, 2)
        assert got["key"] == [e["height"], e["forward"], e["yaw"]]
        # The header holds the plan's numbers exactly (printed with 17 digits).
        assert got["duration"] == plan.t[-1] and got["stand_height"] == plan.stand_height
        assert got["final_position"] == plan.position[-1].tolist()
        assert got["final_euler"] == plan.euler[-1].tolist()
        assert got["first_force"] == plan.forces[0, 0].tolist()
        assert got["phase_dt"] == [ph.dt for ph in plan.phases]
        assert got["apex_z"] == float(plan.position[:, 2].max())
        assert got["stance_contact_knots"] == int(plan.in_contact.sum())
        # The joints, named as in the model, exactly as in the plan file.
        joints = plan.joints
        assert got["n_joints"] == 6 and got["joint_names"] == list(joints.names) \
            == lib.index["joint_names"]
        assert got["final_joint_position"] == joints.position[-1].tolist()
        assert got["first_joint_velocity"] == joints.velocity[1].tolist()
        assert got["first_joint_effort"] == joints.effort[1].tolist()
        # Physics: over the push the normal impulse gives the take-off momentum plus gravity's.
        push = plan.phase_index == 0
        dt = np.diff(plan.t)
        k_end = int(np.flatnonzero(push)[-1]) + 1
        m, g = plan.robot.mass, -plan.gravity[2]
        expected = m * (plan.velocity[k_end, 2] - plan.velocity[0, 2]) + m * g * dt[push].sum()
        assert got["push_normal_impulse"] == pytest.approx(expected, rel=1e-6)
        assert got["push_normal_impulse"] == pytest.approx(
            float((plan.forces[push, :, 2].sum(axis=1) * dt[push]).sum()), rel=1e-12)


def test_nearest_lookup_takes_the_closest_planned_entry_in_grid_steps(lib):
    for query in ((0.10, 0.12, 0.9), (0.09, 0.02, 0.3), (0.13, 0.19, 0.6), (0.5, -1.0, 2.0),
                  (0.29, 0.0, 0.0)):
        want = library.nearest(lib.index, *query)
        got = lookup(lib, *query)
        assert got["entry"] == want["header_index"], query
    # A query at an infeasible grid point gets the nearest planned entry, never that one.
    got = lookup(lib, 0.30, 0.2, 1.0)
    assert lib.index["entries"][[e["header_index"] for e in lib.index["entries"]]
                                .index(got["entry"])]["height"] == 0.12
    missing = lookup(lib, 0.30, 0.0, 0.0, 1e-9)
    assert missing["entry"] == -1


def test_nearest_counts_the_distance_in_grid_steps(lib, tmp_path):
    # Two entries: X is 0.1 m of forward travel (0.5 steps of 0.2 m) from the query, Y 0.04 m
    # of height (1 step of 0.04 m). In metres Y is nearer; in grid steps X is.
    keys = [[0.10, 0.1, 0.0], [0.14, 0.0, 0.0]]
    steps = [0.04, 0.2, 1.0]
    index = {"lookup_steps": steps, "entries": [
        {"height": k[0], "forward": k[1], "yaw": k[2], "header_index": i}
        for i, k in enumerate(keys)]}
    assert library.nearest(index, 0.10, 0.0, 0.0)["header_index"] == 0
    if lib.exe is None:
        pytest.skip("no C compiler (cc or gcc) on this machine")
    from srb_jump_planner.export import write_c_library_header

    plans = [lib.plans[0], lib.plans[2]]
    write_c_library_header(plans, keys, steps, tmp_path / "srb_jump_library.h")
    exe = tmp_path / "lookup"
    cc = shutil.which("cc") or shutil.which("gcc")
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I",
                    str(tmp_path), str(C_SOURCE), "-o", str(exe)], check=True, timeout=120)
    got = json.loads(subprocess.run([str(exe), "0.10", "0.0", "0.0"], capture_output=True,
                                    text=True, check=True).stdout)
    assert got["entry"] == 0 and got["plan_id"] == plans[0].plan_id
    got = json.loads(subprocess.run([str(exe), "0.14", "0.09", "0.0"], capture_output=True,
                                    text=True, check=True).stdout)
    assert got["entry"] == 1   # 0.45 steps from Y, 1 step from X
    with pytest.raises(ValueError, match="three positive lookup scales"):
        write_c_library_header(plans, keys, [0.04, 0.0, 1.0], tmp_path / "bad.h")


def test_the_library_replaces_an_older_one_but_not_a_foreign_folder(tmp_path, capsys):
    out = tmp_path / "lib"
    assert cli_main(["library", "--height", "0.10", "--out", str(out), "--quiet"]) == 0
    first = json.loads((out / "index.json").read_text())["entries"][0]["plan_id"]
    assert cli_main(["library", "--height", "0.10", "--forward", "0,0.1", "--out", str(out),
                     "--quiet"]) == 0
    index = json.loads((out / "index.json").read_text())
    assert len(index["entries"]) == 2 and index["entries"][0]["plan_id"] != first
    assert sorted(p.name for p in (out / "plans").iterdir()) == ["jump_000.json",
                                                                 "jump_001.json"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]   # no leftovers
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    assert cli_main(["library", "--height", "0.10", "--out", str(other)]) == 2
    assert "holds no jump library" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "keep"


@pytest.mark.parametrize("options, message", [
    (["--height", "0.1:0.2"], "--height: '0.1:0.2' is not A:B:N"),
    (["--yaw", "5"], "--yaw: yaw: 5.0 rad is beyond what wheel_biped can turn"),
    (["--stand-height", "0.5"], "--stand-height: stand_height: 0.5 m outside the allowed"),
    (["--height", "0.40"], "no entry of the grid could be planned: INFEASIBLE: height"),
    (["--prefix", "9lives"], "--prefix: '9lives' is not a C identifier"),
])
def test_bad_input_names_the_option(tmp_path, capsys, options, message):
    assert cli_main(["library", *options, "--out", str(tmp_path / "lib"), "--quiet"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "lib").exists()
