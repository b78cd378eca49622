"""JumpSpec validation: every bad input names its field and range; INFEASIBLE gives the bound."""

import math

import pytest
from test_planner_support import config, robot

from srb_jump_planner.errors import InfeasibleError, SpecError
from srb_jump_planner.spec import JumpSpec, max_rise


def create(**kw):
    return JumpSpec.create(robot(), config(), **kw)


def test_default_spec_schedule():
    spec = create(height=0.10)
    assert spec.jump_type == "vertical"
    assert spec.stand_height == robot().stand_height.default
    assert spec.dt <= 0.010
    # Flight time from the rise: 2 sqrt(2 h / g).
    assert spec.flight_duration == pytest.approx(2 * math.sqrt(2 * 0.10 / robot().g))
    assert spec.n_flight * spec.dt == pytest.approx(spec.flight_duration)
    assert spec.n_knots == spec.n_push + spec.n_flight + spec.n_landing
    assert spec.to_dict()["height"] == 0.10


@pytest.mark.parametrize("kw, jump_type", [
    (dict(height=0.1), "vertical"), (dict(height=0.1, forward=0.1), "forward"),
    (dict(height=0.1, lateral=-0.05), "forward"), (dict(height=0.1, yaw=0.5), "turn"),
    (dict(height=0.1, yaw=0.5, forward=0.1, jump_type=""), "turn")])
def test_jump_type_is_inferred(kw, jump_type):
    assert create(**kw).jump_type == jump_type


@pytest.mark.parametrize("kw, field, text", [
    (dict(height=-0.05), "height", "must be positive"),
    (dict(height=0.0), "height", "(0, 0.279]"),
    (dict(height=float("nan")), "height", "not finite"),
    (dict(height="high"), "height", "expected a number"),
    (dict(height=0.1, yaw=3.5), "yaw", "[-3.14, 3.14] rad"),
    (dict(height=0.1, yaw=float("inf")), "yaw", "not finite"),
    (dict(height=0.1, stand_height=0.10), "stand_height", "[0.15, 0.24] m"),
    (dict(height=0.1, stand_height=0.30), "stand_height", "[0.15, 0.24] m"),
    (dict(height=0.1, forward=float("nan")), "forward", "not finite"),
    (dict(height=0.1, jump_type="backflip"), "jump_type", "vertical, forward, turn"),
    (dict(height=0.1, forward=0.1, jump_type="vertical"), "jump_type", "forward = lateral"),
    (dict(height=0.1, jump_type="turn"), "jump_type", "non-zero yaw"),
    (dict(height=0.1, jump_type="forward"), "jump_type", "non-zero forward"),
    (dict(height=0.1, push_duration=0.01), "push_duration", "[0.05, 3.0] s"),
    (dict(height=0.1, landing_duration=10.0), "landing_duration", "[0.05, 3.0] s"),
    (dict(height=0.1, flight_duration=-1.0), "flight_duration", "[0.02, 3.0] s"),
    (dict(height=0.1, dt_max=0.05), "dt_max", "[0.001, 0.025] s"),
])
def test_bad_inputs_name_field_and_range(kw, field, text):
    with pytest.raises(SpecError) as err:
        create(**kw)
    assert err.value.field == field
    assert str(err.value).startswith(field + ":")
    assert text in str(err.value)
    assert isinstance(err.value, ValueError)


def test_xyz_model_rejects_turns():
    with pytest.raises(SpecError, match="yaw: must be 0 with the xyz-only model"):
        JumpSpec.create(robot(), config().with_(model="xyz"), height=0.1, yaw=0.3)


def test_height_bound_from_force_and_stroke():
    r = robot()
    expected = (r.n_contacts * r.max_normal_force / (r.mass * r.g) - 1) * r.leg_stroke
    assert max_rise(r) == pytest.approx(expected)
    assert expected == pytest.approx((300 / (12 * 9.81) - 1) * 0.18)


def test_infeasible_height_states_the_bound():
    with pytest.raises(InfeasibleError) as err:
        create(height=0.40)
    msg = str(err.value)
    assert msg.startswith("INFEASIBLE: height:")
    assert "at most 0.279 m" in msg and "(F_max/(m g) - 1) * stroke" in msg
    assert err.value.bound == pytest.approx(max_rise(robot()))
    assert err.value.field == "height"


def test_infeasible_displacement_states_the_bound():
    with pytest.raises(InfeasibleError) as err:
        create(height=0.05, forward=2.0)
    assert err.value.field == "forward"
    assert f"achievable {err.value.bound:.3f} m" in str(err.value)
    with pytest.raises(InfeasibleError, match="lateral"):
        create(height=0.05, lateral=-2.0)


def test_spec_is_frozen():
    spec = create(height=0.1)
    with pytest.raises(AttributeError):
        spec.height = 0.2


def test_bad_weights_name_the_weight():
    with pytest.raises(SpecError) as err:
        create(height=0.1, weights={"force": (-1.0, 0.0, 0.0)})
    assert err.value.field == "weights.force" and ">= 0" in str(err.value)
    with pytest.raises(SpecError, match="weights: unknown weights"):
        create(height=0.1, weights={"jerk": (1.0, 1.0, 1.0)})
