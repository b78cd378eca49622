"""JumpSpec validation: every bad input names its field and range; INFEASIBLE gives the bound."""

import math

import numpy as np
import pytest
from test_planner_support import config, robot

from srb_jump_planner.errors import InfeasibleError, SpecError
from srb_jump_planner.schedule import PHASE_NAMES, PHASES, Phase
from srb_jump_planner.spec import LIFT_SHARE, JumpSpec, max_displacement, max_rise, takeoff_lift


def create(**kw):
    return JumpSpec.create(robot(), config(), **kw)


def test_default_spec_schedule():
    spec = create(height=0.10)
    sched = spec.schedule
    assert spec.jump_type == "vertical"
    assert spec.stand_height == robot().stand_height.default
    # Fixed knot counts from the config; each phase's step is its duration over its knots.
    assert sched.shape == config().knots == (18, 14, 18)
    assert sched.duration(Phase.PUSH) == pytest.approx(config().durations[Phase.PUSH])
    assert sched.duration(Phase.LANDING) == pytest.approx(config().durations[Phase.LANDING])
    for phase in PHASES:
        assert sched.dt(phase) == pytest.approx(sched.duration(phase) / sched.n(phase),
                                                rel=1e-12)
    assert sched.steps == tuple(sched.dt(p) for p in PHASES)
    np.testing.assert_array_equal(sched.phase_index(), [0] * 18 + [1] * 14 + [2] * 18)
    assert sched.start(Phase.LANDING) == pytest.approx(sched.duration(Phase.PUSH)
                                                       + sched.duration(Phase.FLIGHT))
    # Height = lift of the push + flight rise; the flight time follows the flight rise.
    lift = min(config().takeoff_fraction * (robot().leg_extension - spec.stand_height), 0.05)
    assert spec.takeoff_height == pytest.approx(spec.stand_height + lift)
    assert spec.takeoff_lift == pytest.approx(lift)
    assert spec.flight_rise == pytest.approx(0.10 - lift)
    assert spec.takeoff_speed == pytest.approx(math.sqrt(2 * robot().g * spec.flight_rise))
    assert sched.duration(Phase.FLIGHT) == pytest.approx(2 * math.sqrt(2 * spec.flight_rise
                                                                       / robot().g))
    assert sched.n(Phase.FLIGHT) * sched.dt(Phase.FLIGHT) == \
        pytest.approx(sched.duration(Phase.FLIGHT))
    assert sched.n_knots == sum(sched.knots) == 50
    request = spec.to_request().to_dict()
    assert request["height"] == 0.10 and request["n_push"] == 18
    assert request["dt_flight"] == sched.dt(Phase.FLIGHT)


def test_phases_are_defined_once():
    assert [p.label for p in PHASES] == ["push", "flight", "landing"] == list(PHASE_NAMES)
    assert [int(p) for p in PHASES] == [0, 1, 2]
    assert [p.in_contact for p in PHASES] == [True, False, True]
    assert Phase.of_label("flight") is Phase.FLIGHT
    with pytest.raises(ValueError, match="push, flight, landing"):
        Phase.of_label("hover")


@pytest.mark.parametrize("kw, jump_type", [
    (dict(height=0.1), "vertical"), (dict(height=0.1, forward=0.1), "forward"),
    (dict(height=0.1, lateral=-0.05), "forward"), (dict(height=0.1, yaw=0.5), "turn"),
    (dict(height=0.1, yaw=0.5, forward=0.1, jump_type=""), "turn")])
def test_jump_type_is_inferred(kw, jump_type):
    assert create(**kw).jump_type == jump_type


@pytest.mark.parametrize("kw, field, text", [
    (dict(height=-0.05), "height", "must be positive"),
    (dict(height=0.0), "height", "[0.010, 0.279] m"),
    (dict(height=0.005), "height", "too small to leave the ground meaningfully"),
    (dict(height=0.009), "height", "[0.010, 0.279] m"),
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
])
def test_bad_inputs_name_field_and_range(kw, field, text):
    with pytest.raises(SpecError) as err:
        create(**kw)
    assert err.value.field == field
    assert str(err.value).startswith(field + ":")
    assert text in str(err.value)
    assert isinstance(err.value, ValueError)


def test_dt_max_is_gone():
    # The knots are fixed by the config; a knot spacing is no longer a request field.
    with pytest.raises(TypeError, match="dt_max"):
        create(height=0.1, dt_max=0.01)


def test_knots_from_config_set_the_steps():
    spec = JumpSpec.create(robot(), config().with_(knots=(10, 20, 30)), height=0.10)
    sched, base = spec.schedule, create(height=0.10).schedule
    assert sched.shape == (10, 20, 30) and sched.n_knots == 60
    # The same durations, other steps.
    assert sched.durations == pytest.approx(base.durations)
    for phase, n in zip(PHASES, (10, 20, 30)):
        assert sched.dt(phase) == pytest.approx(base.duration(phase) / n)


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
    assert f"{max_rise(robot()):.3f} m" in msg
    assert err.value.field == "height"


@pytest.mark.parametrize("height", [max_rise(robot()) + 0.001, 0.35, 1.0])
def test_any_height_above_max_rise_names_the_bound(height):
    with pytest.raises(InfeasibleError) as err:
        create(height=height)
    assert err.value.field == "height" and err.value.bound == pytest.approx(max_rise(robot()))
    assert f"a rise of {height:.3f} m" in str(err.value)
    assert f"at most {max_rise(robot()):.3f} m" in str(err.value)


def test_infeasible_displacement_states_the_bound():
    with pytest.raises(InfeasibleError) as err:
        create(height=0.05, forward=2.0)
    assert err.value.field == "forward"
    assert str(err.value).startswith("INFEASIBLE: forward:")
    spec = create(height=0.05)
    push, flight = (spec.schedule.duration(p) for p in (Phase.PUSH, Phase.FLIGHT))
    bound = max_displacement(robot(), config(), 0, push, flight)
    assert err.value.bound == pytest.approx(bound)
    assert f"2.000 m exceeds the achievable {bound:.3f} m" in str(err.value)
    with pytest.raises(InfeasibleError, match="lateral") as err:
        create(height=0.05, lateral=-2.0)
    assert err.value.field == "lateral"
    side = max_displacement(robot(), config(), 1, push, flight)
    assert f"achievable {side:.3f} m" in str(err.value)
    # Just inside the bound is accepted (the spec does not reject what may be solvable).
    assert create(height=0.05, forward=0.99 * bound).forward == pytest.approx(0.99 * bound)


def test_spec_is_frozen():
    spec = create(height=0.1)
    with pytest.raises(AttributeError):
        spec.height = 0.2


def test_bad_weights_name_the_weight():
    from dataclasses import replace

    from srb_jump_planner.errors import ConfigError

    with pytest.raises(SpecError) as err:
        create(height=0.1, weights=replace(config().weights, force=(-1.0, 0.0, 0.0)))
    assert err.value.field == "weights.force" and ">= 0" in str(err.value)
    # Weights are typed: a mapping is parsed at the edge, not by the spec.
    with pytest.raises(SpecError, match="weights: expected a planner_config.Weights"):
        create(height=0.1, weights={"force": (1.0, 1.0, 1.0)})
    with pytest.raises(ConfigError, match="weights: unknown weights"):
        config().weights.with_(jerk=(1.0, 1.0, 1.0))
    with pytest.raises(ConfigError) as err:
        config().weights.with_(force=(-1.0, 0.0, 0.0))
    assert err.value.field == "weights.force[0]"
    soft = config().weights.with_(force=(1e-2, 1e-2, 1e-2))
    assert soft.force == (1e-2, 1e-2, 1e-2) and soft.position == config().weights.position


@pytest.mark.parametrize("height, stand", [(0.01, 0.18), (0.05, 0.15), (0.10, 0.18),
                                           (0.10, 0.24), (0.20, 0.16), (0.27, 0.18)])
def test_takeoff_height_splits_the_rise(height, stand):
    r, cfg = robot(), config()
    spec = create(height=height, stand_height=stand)
    lift = spec.takeoff_height - stand
    # Short of the legs' travel, at most half the height: the robot always leaves the ground.
    assert 0.0 < lift <= cfg.takeoff_fraction * (r.leg_extension - stand) + 1e-12
    assert lift <= height / 2 + 1e-12
    assert spec.flight_rise == pytest.approx(height - lift, abs=1e-15)
    assert spec.takeoff_height < r.leg_extension
    assert spec.to_request().to_dict()["takeoff_height"] == spec.takeoff_height


@pytest.mark.parametrize("kw", [dict(forward=0.20), dict(lateral=-0.05), dict(yaw=0.5), {}],
                         ids=["forward", "lateral", "turn", "vertical"])
def test_every_jump_lifts_by_at_most_half_the_height(kw):
    # Displaced jumps get their horizontal speed from the rolling wheels: the same share.
    assert LIFT_SHARE == 0.5
    spec = create(height=0.08, **kw)
    assert spec.takeoff_lift == pytest.approx(0.04)
    assert spec.flight_rise == pytest.approx(0.04)
    assert takeoff_lift(robot(), config(), 0.08, spec.stand_height) == pytest.approx(
        spec.takeoff_lift, abs=1e-15)


def test_takeoff_fraction_from_config():
    low = JumpSpec.create(robot(), config().with_(takeoff_fraction=0.2), height=0.20)
    high = JumpSpec.create(robot(), config().with_(takeoff_fraction=0.8), height=0.20)
    extension = robot().leg_extension - low.stand_height
    assert low.takeoff_lift == pytest.approx(0.2 * extension)
    assert high.takeoff_lift == pytest.approx(min(0.8 * extension, 0.10))
    # A higher take-off needs less flight: shorter flight time, lower take-off speed.
    assert high.schedule.duration(Phase.FLIGHT) < low.schedule.duration(Phase.FLIGHT)
    assert high.takeoff_speed < low.takeoff_speed


@pytest.mark.parametrize("changes, field", [
    (dict(takeoff_fraction=1.0), "takeoff_fraction"),
    (dict(takeoff_fraction=-0.1), "takeoff_fraction"),
    (dict(robot=""), "robot"),
    (dict(knots=(1, 14, 18)), "knots.push"),
    (dict(knots=(18, 14)), "knots"),
    (dict(max_tilt_deg=0.0), "max_tilt_deg"),
    (dict(rolling_weight=-1.0), "rolling_weight")])
def test_bad_planner_settings_name_the_field(changes, field):
    from srb_jump_planner.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        config().with_(**changes)
    assert err.value.field == field


def test_planner_yaml_names_the_robot(tmp_path):
    import yaml

    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.resources import config_path

    assert config().robot == "wheel_biped" and config().takeoff_fraction == pytest.approx(0.8)
    data = yaml.safe_load(config_path("planner.yaml").read_text())
    data["robot"] = "robots/mine.yaml"
    path = tmp_path / "planner.yaml"
    path.write_text(yaml.safe_dump(data))
    # A relative robot path is taken from the planner file's folder.
    assert load_planner_config(str(path)).robot == str(tmp_path / "robots" / "mine.yaml")


def test_a_partial_planner_yaml_is_merged_over_the_shipped_one(tmp_path):
    from srb_jump_planner.errors import ConfigError
    from srb_jump_planner.planner_config import load_planner_config

    path = tmp_path / "planner.yaml"
    path.write_text("solver: ipopt\nknots: {flight: 10}\n"
                    "weights: {force: [1.0e-3, 1.0e-3, 1.0e-3]}\n")
    mine, base = load_planner_config(str(path)), config()
    assert (mine.solver, mine.knots) == ("ipopt", (18, 10, 18))
    assert mine.weights.force == (1e-3,) * 3
    assert mine.weights.position == base.weights.position and mine.source == str(path)
    assert mine.with_(solver=base.solver, knots=base.knots, weights=base.weights,
                      source=base.source) == base
    path.write_text("")
    assert load_planner_config(str(path)).with_(source=base.source) == base
    for text, field, message in (
            ("solvr: ipopt\n", "solvr", "unknown key; known: robot, solver"),
            ("weights: {jerk: [1, 1, 1]}\n", "weights.jerk", "unknown key; known: position"),
            ("durations: 0.3\n", "durations", "expected a mapping, got 0.3"),
            ("knots: {push: 1}\n", "knots.push", "1 is not an integer in [2, 500]"),
            ("- solver\n", "planner", "expected a YAML mapping")):
        path.write_text(text)
        with pytest.raises(ConfigError) as err:
            load_planner_config(str(path))
        assert err.value.field == field and message in str(err.value), text
