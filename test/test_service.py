"""The /plan_jump decisions without ROS: request -> JumpSpec, and every failure class."""

import math

import pytest

from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot
from srb_jump_planner.service import (
    INFEASIBLE,
    INVALID_REQUEST,
    OK,
    SOLVER_FAILED,
    TIMEOUT,
    PlanRequest,
    PlanService,
    spec_from_request,
)
from srb_jump_planner.spec import SpecError


@pytest.fixture(scope="module")
def robot():
    return load_robot("wheel_biped")


@pytest.fixture(scope="module")
def config():
    return load_planner_config()


@pytest.fixture(scope="module")
def service(robot, config):
    return PlanService(JumpPlanner(robot, config, solver=config.solver,
                                   formulation=config.formulation), robot, config)


def test_zero_stand_height_means_the_configured_default(robot, config):
    spec = spec_from_request(PlanRequest(height=0.1), robot, config)
    assert spec.stand_height == pytest.approx(robot.stand_height.default)
    spec = spec_from_request(PlanRequest(height=0.1, stand_height=0.2), robot, config)
    assert spec.stand_height == pytest.approx(0.2)


def test_empty_jump_type_is_inferred(robot, config):
    assert spec_from_request(PlanRequest(height=0.1), robot, config).jump_type == "vertical"
    assert spec_from_request(PlanRequest(height=0.08, forward=0.2), robot,
                             config).jump_type == "forward"
    assert spec_from_request(PlanRequest(height=0.1, yaw=1.0), robot, config).jump_type == "turn"


@pytest.mark.parametrize("name", ["height", "forward", "lateral", "yaw", "stand_height"])
def test_non_finite_fields_are_named(robot, config, name):
    with pytest.raises(SpecError) as err:
        spec_from_request(PlanRequest(**{"height": 0.1, name: math.inf}), robot, config)
    assert err.value.field == name and name in str(err.value)


def test_outcomes(service):
    good = service.handle(PlanRequest(height=0.10))
    assert good.success and good.error_code == OK and good.plan is not None
    assert good.plan.plan_id in good.message and good.solve_time > 0
    bad = service.handle(PlanRequest(height=float("nan")))
    assert (bad.success, bad.error_code) == (False, INVALID_REQUEST) and "height" in bad.message
    far = service.handle(PlanRequest(height=3.0))
    assert (far.success, far.error_code) == (False, INFEASIBLE)
    assert "height" in far.message
    assert service.handle(PlanRequest(height=0.05)).success


def test_infeasible_answers_name_the_bound(service, robot, config):
    from srb_jump_planner.spec import max_displacement, max_rise

    high = service.handle(PlanRequest(height=0.40))
    assert (high.success, high.error_code) == (False, INFEASIBLE)
    assert high.message.startswith("INFEASIBLE: height:")
    assert f"at most {max_rise(robot):.3f} m" in high.message
    far = service.handle(PlanRequest(height=0.05, forward=3.0))
    assert (far.success, far.error_code) == (False, INFEASIBLE)
    spec = spec_from_request(PlanRequest(height=0.05), robot, config)
    bound = max_displacement(robot, config, 0, *spec.schedule.durations[:2])
    assert far.message.startswith("INFEASIBLE: forward:")
    assert f"achievable {bound:.3f} m" in far.message


def _service(robot, config):
    return PlanService(JumpPlanner(robot, config, solver=config.solver,
                                   formulation=config.formulation), robot, config)


def test_exhausted_time_with_the_fallback_needed_is_a_timeout(robot, config):
    # fatrop stops at its iteration limit after the whole request's time is spent: no time is
    # left for the fallback, and the failure is answered as a timeout.
    tight = config.with_(time_limit_s=1e-4, fatrop_max_iter=2)
    assert tight.fallback_solver == "ipopt"
    outcome = _service(robot, tight).handle(PlanRequest(height=0.10))
    assert (outcome.success, outcome.error_code) == (False, TIMEOUT), outcome.message
    assert outcome.message.startswith("timeout: fatrop did not solve")
    assert "time limit 0.0001 s" in outcome.message and outcome.plan is None


def test_failure_within_the_time_limit_is_solver_failed(robot, config):
    failing = config.with_(fatrop_max_iter=2, fallback_solver=None)
    outcome = _service(robot, failing).handle(PlanRequest(height=0.10))
    assert (outcome.success, outcome.error_code) == (False, SOLVER_FAILED), outcome.message
    assert outcome.message.startswith("solver_failed: fatrop did not solve")


def test_success_close_to_the_time_limit_is_ok(service, robot, config):
    # Measure the request, then allow about 1.5 times that for the whole request.
    request = PlanRequest(height=0.10, forward=0.10)
    times = []
    for _ in range(3):
        measured = service.handle(request)
        assert measured.success, measured.message
        times.append(measured.solve_time)
    limit = 1.5 * max(times)
    close = _service(robot, config.with_(time_limit_s=limit))
    for _ in range(3):
        outcome = close.handle(request)
        assert (outcome.success, outcome.error_code) == (True, OK), outcome.message
        assert outcome.plan.solver.time_limit_s == limit
        assert outcome.plan.solver.fallback_from is None


def test_error_codes_are_the_service_constants():
    from srb_jump_msgs.srv import PlanJump

    from srb_jump_planner.service import ERROR_NAMES

    for code, name in ERROR_NAMES.items():
        assert getattr(PlanJump.Response, name) == code


def test_requests_across_the_whole_range_are_planned_or_refused_with_the_bound(service):
    # Every request the spec admits is either planned or refused as INFEASIBLE naming a
    # physical bound; none runs into the solver's time limit or fails in the solver.
    import numpy as np

    rng = np.random.default_rng(7)
    codes = []
    for _ in range(30):
        request = PlanRequest(height=float(rng.uniform(0.02, 0.27)),
                              forward=float(rng.uniform(-1.0, 1.0)),
                              lateral=float(rng.choice([0.0, rng.uniform(-0.5, 0.5)])),
                              yaw=float(rng.choice([0.0, rng.uniform(-3.0, 3.0)])),
                              stand_height=float(rng.uniform(0.15, 0.24)))
        outcome = service.handle(request)
        assert outcome.error_code in (OK, INFEASIBLE), (request, outcome.message)
        if outcome.error_code == INFEASIBLE:
            assert "exceeds" in outcome.message and "m" in outcome.message
        codes.append(outcome.error_code)
    assert OK in codes and INFEASIBLE in codes


def test_echoed_numbers_and_strings_are_shortened(service):
    from srb_jump_planner.service import MAX_ECHO, MAX_MESSAGE

    high = service.handle(PlanRequest(height=1e308))
    assert (high.success, high.error_code) == (False, INFEASIBLE)
    assert high.message.startswith("INFEASIBLE: height: a rise of 1e+308 m exceeds")
    far = service.handle(PlanRequest(height=0.1, forward=-1e308))
    assert far.error_code == INFEASIBLE and "forward: 1e+308 m exceeds" in far.message
    huge = "Backflip" * 1280  # 10 kB
    bad = service.handle(PlanRequest(height=0.1, jump_type=huge))
    assert bad.error_code == INVALID_REQUEST and bad.message.startswith("invalid request: "
                                                                        "jump_type: 'backflip")
    assert "... (10240 characters)' is not one of vertical, forward, turn" in bad.message
    for outcome in (high, far, bad):
        assert len(outcome.message) <= MAX_MESSAGE and "0000000000" not in outcome.message
    quoted = bad.message.split("'")[1]
    assert len(quoted) <= MAX_ECHO + len(" (10240 characters)")


def test_shortening_helpers():
    from srb_jump_planner.safe_io import shorten
    from srb_jump_planner.service import MAX_ECHO, MAX_MESSAGE, format_number, shorten_message

    assert shorten("vertical", MAX_ECHO) == "vertical"
    assert shorten("x" * 41, MAX_ECHO) == "x" * 37 + "... (41 characters)"
    # The one cutter of the packages: counted, exact to the limit, or on one line.
    assert shorten("x" * 41, 40, count=False) == "x" * 37 + "..."
    assert shorten("a\n  b" + "c" * 50, 10, one_line=True, count=False) == "a bcccc..."
    assert format_number(1e308) == "1e+308" and format_number(0.1 + 0.2) == "0.3"
    text = f"rise {1e308:.3f} m, {-1e300:.2f} m and 0.125 m; plan 20261215T144430-c4"
    assert shorten_message(text) == "rise 1e+308 m, -1e+300 m and 0.125 m; plan 20261215T144430-c4"
    long = shorten_message("reason " * 500)
    assert len(long) <= MAX_MESSAGE and "characters] ..." in long


def test_the_time_limit_bounds_the_whole_request(robot, config):
    # Near the height bound fatrop stalls and IPOPT gets what is left: planned within the
    # configured limit or a TIMEOUT that used it; the reported time is the whole request's.
    # (Tighter limits can be overrun by more: the solver stops between iterations.)
    limit = config.time_limit_s
    service = _service(robot, config)
    for height in (0.272, 0.276):
        outcome = service.handle(PlanRequest(height=height))
        assert outcome.error_code in (OK, TIMEOUT), outcome.message
        assert outcome.solve_time <= 1.1 * limit, outcome.message
        if outcome.error_code == TIMEOUT:
            assert outcome.solve_time >= limit and not outcome.success
        else:
            assert outcome.solve_time >= outcome.plan.solver.solve_time_s
