"""The default jump against a stored plan, so formulation or tuning changes show up.

Regenerate after an intended change with:
    SRB_UPDATE_GOLDEN=1 .venv/bin/python -m pytest test/test_planner_golden.py
and review the diff of test/golden/default_vertical_plan.json.
"""

import os
from pathlib import Path

import numpy as np
import pytest
from test_planner_support import DEFAULT, plan

from srb_jump_planner.plan import load_plan

GOLDEN = Path(__file__).resolve().parent / "golden" / "default_vertical_plan.json"

# Tolerances well above the solver tolerance (1e-8) and the IPOPT/fatrop difference (~1e-7),
# well below any change of the formulation that matters.
TOL = {"position": 1e-6, "euler": 1e-6, "velocity": 1e-5, "omega": 1e-5, "acceleration": 1e-3,
       "omega_dot": 1e-3, "forces": 1e-2, "foot_positions": 1e-6}


@pytest.fixture(scope="module")
def golden():
    current = plan(DEFAULT)
    if os.environ.get("SRB_UPDATE_GOLDEN"):
        GOLDEN.parent.mkdir(exist_ok=True)
        current.save_json(GOLDEN)
    return load_plan(GOLDEN), current


def test_same_schedule(golden):
    ref, cur = golden
    assert cur.n_knots == ref.n_knots and cur.dt == pytest.approx(ref.dt, rel=1e-12)
    # Knot times (a time step per phase) and the phases with their steps and knot counts.
    np.testing.assert_allclose(cur.t, ref.t, rtol=0, atol=1e-12)
    assert [ph.name for ph in cur.phases] == [ph.name for ph in ref.phases]
    for a, b in zip(cur.phases, ref.phases):
        assert a.knots == b.knots
        for key in ("t_start", "t_end", "dt"):
            assert getattr(a, key) == pytest.approx(getattr(b, key), rel=1e-12, abs=1e-15), (a, b)
    np.testing.assert_array_equal(cur.phase_index, ref.phase_index)
    np.testing.assert_array_equal(cur.in_contact, ref.in_contact)
    assert cur.request == ref.request


@pytest.mark.parametrize("key", sorted(TOL))
def test_same_trajectory(golden, key):
    ref, cur = golden
    np.testing.assert_allclose(getattr(cur, key), getattr(ref, key), atol=TOL[key], rtol=0)


def test_same_cost_and_metrics(golden):
    ref, cur = golden
    assert cur.solver.cost == pytest.approx(ref.solver.cost, rel=1e-6)
    for key in ("rise", "flight_rise", "apex_height", "takeoff_height", "flight_time",
                "peak_force", "max_force_step"):
        want = getattr(ref.metrics, key)
        assert getattr(cur.metrics, key) == pytest.approx(want, rel=1e-5, abs=1e-9), key
    # A vertical jump stays level and its wheels stay put (up to the solver tolerance).
    for key in ("max_abs_roll", "max_abs_pitch", "max_wheel_travel"):
        assert getattr(cur.metrics, key) == pytest.approx(getattr(ref.metrics, key), abs=1e-6), key
        assert getattr(cur.metrics, key) < 1e-6, key
