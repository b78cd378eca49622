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


def test_time_limit_is_answered_as_timeout(robot, config):
    tight = config.with_(time_limit_s=1e-4)
    service = PlanService(JumpPlanner(robot, tight, solver=tight.solver,
                                      formulation=tight.formulation), robot, tight)
    outcome = service.handle(PlanRequest(height=0.10))
    assert (outcome.success, outcome.error_code) == (False, TIMEOUT), outcome.message


def test_error_codes_are_the_service_constants():
    from srb_jump_msgs.srv import PlanJump

    from srb_jump_planner.service import ERROR_NAMES

    for code, name in ERROR_NAMES.items():
        assert getattr(PlanJump.Response, name) == code
