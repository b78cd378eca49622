"""Plan files: JSON round trip, CSV rows, the C header compiles with the right sizes, PNG."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from test_planner_support import DEFAULT, TURN, plan, run_c_program

from srb_jump_planner import export
from srb_jump_planner.plan import (
    FORMAT,
    JumpRequest,
    PhaseSpan,
    PlanMetrics,
    PlanRobot,
    SolverInfo,
    Takeoff,
    load_plan,
)
from srb_jump_planner.schedule import PHASES, Phase

GOLDEN = Path(__file__).resolve().parent / "golden" / "default_vertical_plan.json"

REQUIRED_KEYS = {"format", "plan_id", "robot", "gravity", "dt", "stand_height", "t", "position",
                 "euler", "velocity", "omega", "acceleration", "omega_dot", "forces",
                 "in_contact", "foot_positions", "phase_index", "phases", "solver", "request"}


def test_json_round_trip(tmp_path):
    p = plan(DEFAULT)
    path = tmp_path / "plan.json"
    p.save_json(path)
    data = json.loads(path.read_text())
    assert REQUIRED_KEYS <= set(data)
    assert data["format"] == FORMAT == "srb_jump_plan/2"
    assert set(data["robot"]) >= {"name", "mass", "inertia", "contact_names", "friction"}
    assert set(data["solver"]) >= {"name", "formulation", "status", "success", "iterations",
                                   "solve_time_s", "setup_time_s", "solve_times_s"}
    n, c = p.n_knots, p.n_contacts
    assert np.shape(data["position"]) == (n + 1, 3) and np.shape(data["forces"]) == (n, c, 3)
    assert np.shape(data["in_contact"]) == (n, c) and len(data["phase_index"]) == n
    back = load_plan(path)
    for key in ("t", "position", "euler", "velocity", "omega", "acceleration", "omega_dot",
                "forces", "foot_positions"):
        np.testing.assert_array_equal(getattr(back, key), getattr(p, key))
    np.testing.assert_array_equal(back.in_contact, p.in_contact)
    assert back.in_contact.dtype == bool and back.phase_index.dtype.kind == "i"
    assert back.to_dict() == p.to_dict()


def test_golden_file_loads_into_typed_records_and_writes_its_keys_back():
    data = json.loads(GOLDEN.read_text())
    p = load_plan(GOLDEN)
    assert isinstance(p.robot, PlanRobot) and isinstance(p.takeoff, Takeoff)
    assert isinstance(p.metrics, PlanMetrics) and isinstance(p.solver, SolverInfo)
    assert isinstance(p.request, JumpRequest) and all(isinstance(s, PhaseSpan) for s in p.phases)
    assert [s.phase for s in p.phases] == list(PHASES)
    assert p.request.schedule.knots == (18, 14, 18) and p.request.height == 0.1
    assert p.metrics.rise == data["metrics"]["rise"] and p.robot.mass == data["robot"]["mass"]
    out = p.to_dict()
    # The rise under its former name is read, no longer written.
    assert out["metrics"] == {k: v for k, v in data["metrics"].items() if k != "apex_over_stand"}
    # The golden file is a srb_jump_plan/1 file: it is written back as /2, without joints.
    assert data["format"] == "srb_jump_plan/1" and p.joints is None
    assert out["format"] == FORMAT and out["joints"] is None
    # Without the key, a plan is the seed's semi-implicit Euler.
    assert "integration" not in data and out["integration"] == "semi_implicit_euler"
    new = ("metrics", "format", "joints", "integration")
    assert {k: v for k, v in out.items() if k not in new} == \
        {k: v for k, v in data.items() if k not in new}


def test_older_files_and_messages_without_metrics_keep_the_planned_rise():
    data = json.loads(GOLDEN.read_text())
    rise = data["metrics"]["rise"]
    older = dict(data, metrics={k: v for k, v in data["metrics"].items() if k != "rise"})
    assert load_plan(older).metrics.rise == rise  # from apex_over_stand
    # Without metrics and take-off the rise is the take-off's ballistic apex, as the planner's.
    bare = load_plan({k: v for k, v in data.items() if k not in ("metrics", "takeoff")})
    assert bare.metrics is None and bare.takeoff is None
    assert bare.rise == pytest.approx(rise, abs=1e-12)
    assert bare.takeoff_state.knot == data["takeoff"]["knot"]
    assert bare.phase_end(Phase.PUSH) == data["phases"][0]["t_end"]


def test_a_file_without_some_weights_reads_them_as_unknown():
    data = json.loads(GOLDEN.read_text())
    weights = data["request"]["weights"]
    assert load_plan(data).request.weights.force == tuple(weights["force"])
    partial = dict(data, request=dict(data["request"], weights={"force": weights["force"]}))
    read = load_plan(partial).request
    assert read.weights.force == tuple(weights["force"]) and read.weights.position is None
    assert read.to_dict()["weights"]["position"] is None  # null, not an invented value


def test_from_dict_rejects_other_formats_and_shapes():
    d = plan(DEFAULT).to_dict()
    with pytest.raises(ValueError, match="format"):
        load_plan(dict(d, format="other/1"))
    with pytest.raises(ValueError, match="field 'position' has 50 entries, expected 51"):
        load_plan(dict(d, position=d["position"][:-1]))


def test_csv_has_one_row_per_knot(tmp_path):
    p = plan(TURN)
    path = tmp_path / "plan.csv"
    export.write_csv(p, path)
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == p.n_knots + 1
    assert rows[0]["knot"] == "0" and rows[0]["ax"] == ""
    k = p.n_knots // 2
    assert float(rows[k]["z"]) == pytest.approx(p.position[k, 2], abs=0)
    assert float(rows[k]["yaw"]) == p.euler[k, 2]
    assert float(rows[1]["left_wheel_fz"]) == p.forces[0, 0, 2]
    assert rows[k]["phase"] in ("push", "flight", "landing")


def test_c_header_compiles_and_holds_the_sizes(tmp_path):
    p = plan(DEFAULT)
    export.write_c_header(p, tmp_path / "plan.h")
    out = run_c_program(
        '#include <stdio.h>\n#include "plan.h"\n'
        "int main(void) {\n"
        '  printf("%d %d %d %.17g %.17g %.17g %d %d\\n", SRB_JUMP_PLAN_N_KNOTS,\n'
        "         SRB_JUMP_PLAN_N_CONTACTS, (int)(sizeof srb_jump_plan_t / sizeof(double)),\n"
        "         SRB_JUMP_PLAN_DT, srb_jump_plan_position[SRB_JUMP_PLAN_N_KNOTS][2],\n"
        "         srb_jump_plan_forces[0][SRB_JUMP_PLAN_CONTACT_RIGHT_WHEEL][2],\n"
        "         (int)srb_jump_plan_phase_index[SRB_JUMP_PLAN_N_KNOTS - 1],\n"
        "         (int)(sizeof srb_jump_plan_forces / sizeof(double)));\n"
        "  return 0;\n}\n", tmp_path).split()
    n, c = p.n_knots, p.n_contacts
    assert int(out[0]) == n and int(out[1]) == c and int(out[2]) == n + 1
    assert float(out[3]) == p.dt
    assert float(out[4]) == p.position[n, 2]
    assert float(out[5]) == p.forces[0, 1, 2]
    assert int(out[6]) == 2 and int(out[7]) == n * c * 3


def test_c_header_rejects_bad_prefix():
    with pytest.raises(ValueError, match="prefix"):
        export.c_header_text(plan(DEFAULT), prefix="1bad-name")


def test_png_figure(tmp_path):
    path = tmp_path / "plan.png"
    export.write_plot(plan(TURN), path)
    head = path.read_bytes()[:8]
    assert head == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20000
