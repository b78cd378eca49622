"""bench/envelope.py: the grid, the force figures, the pass criteria, RESULTS.md and the figure.

No planning or simulation here (bench/envelope.py --quick runs those); the pieces that turn
plans and results into verdicts and files are checked on hand-made inputs.
"""

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import envelope  # noqa: E402


def good_row(**plan):
    """A case that passes every criterion; keyword arguments override plan fields."""
    row = {"request": envelope.case(0.20, 0.12), "plan_id": "p", "solver": "fatrop",
           "fallback_from": None, "iterations": 9, "solve_ms": 25.0, "setup_s": 0.7,
           "plan_pitch_deg": 1.0, "plan_roll_deg": 0.0, "force_step_n": 12.0,
           "at_bound_share": 0.1,
           "sim": {"success": True, "fell": False, "apex_error_rel": 0.02,
                   "landing_error": 0.005, "max_abs_pitch": np.radians(5.0),
                   "settle_time_s": 0.4}}
    row.update(plan)
    return row


def test_grid_has_the_requested_cases():
    cases = envelope.grid_cases()
    assert len(cases) == 16 + 3 + 4
    keys = {(c["forward"], c["lateral"], c["yaw"], c["height"], c["stand_height"])
            for c in cases}
    assert len(keys) == len(cases)
    assert (-0.20, 0.0, 0.0, 0.12, 0.18) in keys
    assert (0.0, 0.10, 0.0, 0.12, 0.18) in keys
    assert (0.20, 0.0, 1.5708, 0.12, 0.18) in keys
    for stand in (0.16, 0.20):
        assert (0.0, 0.0, 0.0, 0.12, stand) in keys and (0.20, 0.0, 0.0, 0.12, stand) in keys
    assert len(envelope.grid_cases(quick=True)) == 4


def test_force_figures_ignore_take_off_and_touchdown_steps():
    # push (3 knots), flight (2), landing (3); one contact. The step from 150 N to 0 at
    # take-off and back at touchdown is the schedule; within stance the largest step is 30 N.
    fz = [100.0, 130.0, 150.0, 0.0, 0.0, 150.0, 140.0, 120.0]
    forces = np.zeros((8, 1, 3))
    forces[:, 0, 2] = fz
    forces[1, 0, 0] = -5.0  # a tangential step of 5 N is smaller
    plan = SimpleNamespace(forces=forces, phase_index=np.array([0, 0, 0, 1, 1, 2, 2, 2]))
    step, share = envelope.force_figures(plan, max_normal_force=150.0)
    assert step == pytest.approx(30.0)
    assert share == pytest.approx(2 / 6)  # knots 3 and 6 of the 6 stance knots


def test_a_good_case_passes_and_each_criterion_fails_it():
    assert envelope.evaluate(good_row())["passed"]
    bad_sim = [("fell", {"fell": True, "fall_reason": "pitch"}),
               ("apex", {"apex_error_rel": -0.06}),
               ("landing", {"landing_error": 0.021}),
               ("landing", {"landing_error": None}),
               ("sim pitch", {"max_abs_pitch": np.radians(15.5)}),
               ("settle", {"settle_time_s": None}),
               ("settle", {"settle_time_s": 2.1})]
    for code, change in bad_sim:
        row = good_row()
        row["sim"].update(change)
        envelope.evaluate(row)
        assert not row["passed"] and [c for c, _ in row["reasons"]] == [code], change
    for code, change in [("solver", {"solver": "ipopt", "fallback_from": "fatrop"}),
                         ("plan pitch", {"plan_pitch_deg": 10.5})]:
        row = envelope.evaluate(good_row(**change))
        assert [c for c, _ in row["reasons"]] == [code]
    failed = envelope.evaluate({"request": envelope.case(), "plan_error": "SolverError: x"})
    assert not failed["passed"] and failed["reasons"][0][0] == "plan failed"
    crashed = envelope.evaluate(good_row(sim={"success": False, "error": "ValueError: y"}))
    assert [c for c, _ in crashed["reasons"]] == ["sim error"]


def test_perturbations_are_reproducible_and_in_range():
    a, b = envelope.perturbations(5, seed=3), envelope.perturbations(5, seed=3)
    assert a == b and a != envelope.perturbations(5, seed=4)
    for i, text in enumerate(a):
        fields = dict(item.split("=") for item in text.split(","))
        assert 0.9 <= float(fields["mass"]) <= 1.1
        assert 0.6 <= float(fields["friction"]) <= 1.2
        assert abs(float(fields["tilt"])) <= 0.035
        assert fields["noise"] == "1.0" and fields["seed"] == str(i)


def test_section_replace_is_idempotent_and_leaves_other_sections(tmp_path):
    path = tmp_path / "RESULTS.md"
    path.write_text("# Benchmark results\n\n## Planner\n\nplanner text\n\n### sub\n\nx\n\n"
                    "## Simulator\n\nsim text\n")
    rows = [envelope.evaluate(good_row()),
            envelope.evaluate({"request": envelope.case(0.30, 0.20),
                               "plan_error": "SolverError: a | b\nc"})]
    text = envelope.report(rows, [])
    envelope.write_section(text, path)
    once = path.read_text()
    envelope.write_section(text, path)
    assert path.read_text() == once
    assert once.count("## Jump envelope") == 1
    assert "planner text" in once and "sim text" in once and "### sub" in once
    envelope.write_section(text.replace("1/2 cases", "2/2 cases"), path)
    assert path.read_text().count("## Jump envelope") == 1 and "2/2 cases" in path.read_text()
    # Placed before another section, it is replaced in place.
    path.write_text("# Benchmark results\n\n" + text + "\n## Planner\n\nplanner text\n")
    envelope.write_section(text, path)
    again = path.read_text()
    assert again.count("## Jump envelope") == 1
    assert again.index("## Jump envelope") < again.index("## Planner")
    assert again.endswith("## Planner\n\nplanner text\n")


def test_table_has_one_row_per_case_and_safe_cells():
    rows = [envelope.evaluate(good_row()),
            envelope.evaluate({"request": envelope.case(0.30, 0.20),
                               "plan_error": "SolverError: a | b\nc"})]
    lines = envelope.table(rows)
    assert len(lines) == 2 + len(rows)
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    assert lines[2].endswith("| pass |") and "FAIL" in lines[3]


def test_heatmap_is_written_with_missing_cells(tmp_path):
    rows = [envelope.evaluate(good_row()),
            envelope.evaluate({"request": envelope.case(0.30, 0.20),
                               "plan_error": "SolverError: x"})]
    path = envelope.write_heatmap(rows, tmp_path / "envelope.png")
    assert path.stat().st_size > 10_000
    vals, notes = envelope._grid_values(rows)
    assert vals["pass"][1, 2] == 1.0 and vals["pass"][3, 3] == 0.0
    assert np.isnan(vals["pass"][0, 0]) and notes[3, 3] == "FAIL\nplan failed"
