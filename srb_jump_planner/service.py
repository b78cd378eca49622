"""The /plan_jump service without ROS: request -> JumpSpec -> plan, every failure classified.

The planner node only translates messages to and from these types, so all decisions made on a
request (defaults, validation, error codes, messages) are unit-tested here.
"""

import math
import time
from dataclasses import dataclass

from srb_jump_planner.planner import SolverError
from srb_jump_planner.spec import InfeasibleError, JumpSpec, SpecError

# Same values as the constants of srb_jump_msgs/srv/PlanJump.Response.
OK, INVALID_REQUEST, INFEASIBLE, SOLVER_FAILED, TIMEOUT = range(5)
ERROR_NAMES = {OK: "OK", INVALID_REQUEST: "INVALID_REQUEST", INFEASIBLE: "INFEASIBLE",
               SOLVER_FAILED: "SOLVER_FAILED", TIMEOUT: "TIMEOUT"}


@dataclass(frozen=True)
class PlanRequest:
    """The fields of a PlanJump request, in SI units."""

    jump_type: str = ""
    height: float = 0.0
    forward: float = 0.0
    lateral: float = 0.0
    yaw: float = 0.0
    stand_height: float = 0.0
    dry_run: bool = False


@dataclass
class PlanOutcome:
    """What the service answers: success, an error code with a message, and the plan."""

    success: bool
    error_code: int
    message: str
    plan: object = None
    solve_time: float = 0.0


def spec_from_request(request, robot, config):
    """Turn a PlanJump request into a validated JumpSpec.

    An empty jump type is inferred by the spec; a stand height of 0 means the configured
    default. Raises SpecError (naming the field and its range) or InfeasibleError.
    """
    for name in ("height", "forward", "lateral", "yaw", "stand_height"):
        value = getattr(request, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise SpecError(name, f"{name} must be a finite number, got {value!r}")
    jump_type = (request.jump_type or "").strip().lower() or None
    stand_height = request.stand_height if request.stand_height != 0.0 else None
    return JumpSpec.create(robot, config, jump_type=jump_type, height=float(request.height),
                           forward=float(request.forward), lateral=float(request.lateral),
                           yaw=float(request.yaw), stand_height=stand_height)


class PlanService:
    """Answers plan requests with a planner built once; never raises."""

    def __init__(self, planner, robot, config):
        self.planner = planner
        self.robot = robot
        self.config = config
        self.requests = 0

    def handle(self, request):
        """Plan `request` (a PlanRequest); the outcome carries the plan or the reason."""
        self.requests += 1
        start = time.perf_counter()
        try:
            spec = spec_from_request(request, self.robot, self.config)
        except SpecError as exc:
            return PlanOutcome(False, INVALID_REQUEST, f"invalid request: {exc}")
        except InfeasibleError as exc:
            return PlanOutcome(False, INFEASIBLE, str(exc))
        try:
            plan = self.planner.solve(spec)
        except SpecError as exc:
            return PlanOutcome(False, INVALID_REQUEST, f"invalid request: {exc}")
        except InfeasibleError as exc:
            return PlanOutcome(False, INFEASIBLE, str(exc), solve_time=time.perf_counter() - start)
        except SolverError as exc:
            code = TIMEOUT if getattr(exc, "timeout", False) else SOLVER_FAILED
            return PlanOutcome(False, code, f"{ERROR_NAMES[code].lower()}: {exc}",
                               solve_time=time.perf_counter() - start)
        except Exception as exc:  # noqa: BLE001 - the service must keep answering
            return PlanOutcome(False, SOLVER_FAILED,
                               f"solver failed: {type(exc).__name__}: {exc}",
                               solve_time=time.perf_counter() - start)
        solve_time = float(plan.solver.get("solve_time_s", time.perf_counter() - start))
        return PlanOutcome(True, OK, f"plan {plan.plan_id}: {plan.summary()}", plan=plan,
                           solve_time=solve_time)
