"""The /plan_jump service without ROS: request -> JumpSpec -> plan, every failure classified.

The planner node only translates messages to and from these types, so all decisions made on a
request (defaults, validation, error codes, messages) are unit-tested here.

Messages are for people and logs: a request's strings and numbers are echoed shortened (a
string to MAX_ECHO characters with an ellipsis and its length, a number as %g with six
digits), and no message is longer than MAX_MESSAGE characters, whatever a client sends.
`solve_time` is the wall time of the whole request in the service (validation, solve with the
fallback, plan assembly), the time the planner's time limit bounds.
"""

import math
import re
import time
from dataclasses import dataclass

from srb_jump_planner.planner import SolverError
from srb_jump_planner.safe_io import shorten
from srb_jump_planner.spec import InfeasibleError, JumpSpec, SpecError

# Same values as the constants of srb_jump_msgs/srv/PlanJump.Response.
OK, INVALID_REQUEST, INFEASIBLE, SOLVER_FAILED, TIMEOUT = range(5)
ERROR_NAMES = {OK: "OK", INVALID_REQUEST: "INVALID_REQUEST", INFEASIBLE: "INFEASIBLE",
               SOLVER_FAILED: "SOLVER_FAILED", TIMEOUT: "TIMEOUT"}
MAX_ECHO = 40  # characters of a request string echoed in a message [-]
MAX_MESSAGE = 600  # characters of a whole message [-]
# A decimal number written with more than 12 characters (e.g. 1e308 formatted with %.3f).
_LONG_NUMBER = re.compile(r"(?<![\w.])-?(?=[\d.]{13})\d*\.?\d+(?:[eE][-+]?\d+)?(?![\w.])")


def format_number(value):
    """A number as %g with six significant digits (1e+308, not 309 digits)."""
    try:
        return f"{float(value):.6g}"
    except (TypeError, ValueError):
        return shorten(value, MAX_ECHO)


def shorten_message(message, strings=()):
    """A message safe to answer and log: long echoed `strings` and numbers shortened, capped.

    strings: request strings the message may quote (replaced by `shorten` of them, also as
    their repr); numbers longer than 12 characters are rewritten with `format_number`; the
    result has at most MAX_MESSAGE characters (the middle elided).
    """
    message = str(message)
    for text in strings:
        text = str(text)
        if len(text) > MAX_ECHO:
            message = message.replace(repr(text), repr(shorten(text, MAX_ECHO)))
            message = message.replace(text, shorten(text, MAX_ECHO))
    message = _LONG_NUMBER.sub(lambda m: format_number(m.group(0)), message)
    if len(message) > MAX_MESSAGE:
        marker = f" ... [{len(message)} characters] ... "
        half = (MAX_MESSAGE - len(marker)) // 2
        message = f"{message[:half]}{marker}{message[-half:]}"
    return message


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
            raise SpecError(name, f"{name} must be a finite number, got "
                            f"{shorten(repr(value), MAX_ECHO)}")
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
        code, message, plan = self._plan(request)
        strings = (request.jump_type, (request.jump_type or "").strip().lower()) \
            if isinstance(request.jump_type, str) else ()
        return PlanOutcome(code == OK, code, shorten_message(message, strings), plan=plan,
                           solve_time=time.perf_counter() - start)

    def _plan(self, request):
        """(error code, message, plan or None) of one request."""
        try:
            spec = spec_from_request(request, self.robot, self.config)
            plan = self.planner.solve(spec)
        except SpecError as exc:
            return INVALID_REQUEST, f"invalid request: {exc}", None
        except InfeasibleError as exc:
            return INFEASIBLE, str(exc), None
        except SolverError as exc:
            code = TIMEOUT if getattr(exc, "timeout", False) else SOLVER_FAILED
            return code, f"{ERROR_NAMES[code].lower()}: {exc}", None
        except Exception as exc:  # noqa: BLE001 - the service must keep answering
            return SOLVER_FAILED, f"solver failed: {type(exc).__name__}: {exc}", None
        return OK, f"plan {plan.plan_id}: {plan.summary()}", plan
