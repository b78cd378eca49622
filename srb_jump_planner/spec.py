"""JumpSpec: one validated jump request, resolved into a knot schedule.

`JumpSpec.create(robot, config, ...)` checks every field (errors name the field and the
allowed range) and answers requests beyond the robot's capability with InfeasibleError.

Meaning of the fields (SI units):
  jump_type     vertical | forward | turn; None or "" infers it from the displacement and yaw
  height        apex rise of the CoM above its start height [m] (the start height is the
                stand height): apex z = stand_height + height. The rise is split into the lift
                of the push (take-off CoM height over the stand height, see `takeoff_lift`) and
                the ballistic flight rise v_z^2 / 2g over the take-off height
  takeoff_height   resolved CoM height at the take-off instant [m] (stand_height + lift)
  flight_rise   resolved apex rise over the take-off height [m] (height - lift)
  forward, lateral   CoM displacement of the whole jump in the start frame [m]
  yaw           heading change [rad]
  stand_height  CoM height over the ground at start and end [m] (robot default if None)
  push_duration, landing_duration   (arguments of `create`) stance phase lengths [s]
                (config defaults if None; the default push grows with the rise, to 0.45 s at
                the height bound)
  flight_duration   (argument of `create`) [s]; None derives it from the flight rise:
                2 sqrt(2 flight_rise / g), so the robot lands at its take-off height
  weights       cost weights (a planner_config.Weights, e.g. `config.weights.with_(force=...)`;
                None: the config's); other weights than the config's build their own NLP
  schedule      the resolved phase durations with the config's knots per phase
                (`schedule.Schedule`)
The knot counts of the phases are fixed by the config (`knots`), so every request has the
same NLP shape; each phase's time step is its duration over its knots, a parameter of the
built NLP.
"""

import math
from dataclasses import dataclass, fields

from .errors import InfeasibleError, SpecError
from .plan import JumpRequest
from .planner_config import Weights
from .schedule import Phase, Schedule

JUMP_TYPES = ("vertical", "forward", "turn")
PUSH_AT_BOUND = 0.45  # default push duration for a jump at the height bound [s]
# Smallest height [m]: the flight rise (at least half the height) then lifts the wheels at least
# 5 mm off the ground for at least 64 ms; lower jumps are lost in the tracking error of a
# simulated or real robot (a few mm), so they are rejected rather than planned.
MIN_HEIGHT = 0.01
# Largest share of the height taken by the lift of the push (see `takeoff_lift`) [-].
LIFT_SHARE = 0.5


@dataclass(frozen=True)
class JumpSpec:
    """A validated jump request with its resolved schedule (build with `JumpSpec.create`)."""

    jump_type: str
    height: float
    forward: float
    lateral: float
    yaw: float
    stand_height: float
    schedule: Schedule          # knots (the config's) and durations [s] per phase
    flight_from_rise: bool
    takeoff_height: float
    flight_rise: float
    robot_name: str
    g: float
    weights: Weights

    @property
    def takeoff_lift(self):
        """Take-off CoM height over the stand height [m] (height = lift + flight_rise)."""
        return self.takeoff_height - self.stand_height

    @property
    def takeoff_speed(self):
        """Vertical speed at the take-off instant that gives the flight rise [m/s].

        From the take-off height it carries the CoM to stand_height + height.
        """
        return math.sqrt(2.0 * self.g * self.flight_rise)

    def to_request(self):
        """The plan's record of this request (`request` of a plan file)."""
        return JumpRequest(jump_type=self.jump_type, height=self.height, forward=self.forward,
                           lateral=self.lateral, yaw=self.yaw, stand_height=self.stand_height,
                           schedule=self.schedule, flight_from_rise=self.flight_from_rise,
                           takeoff_height=self.takeoff_height, flight_rise=self.flight_rise,
                           robot_name=self.robot_name, g=self.g, weights=self.weights)

    @classmethod
    def create(cls, robot, config, jump_type=None, height=None, forward=0.0, lateral=0.0,
               yaw=0.0, stand_height=None, push_duration=None, flight_duration=None,
               landing_duration=None, weights=None):
        """Validate a request against `robot` (RobotConfig) and `config` (PlannerConfig)."""
        g = robot.g
        height = _finite("height", height, "a number in [{lo:.3f}, {bound:.3f}] m",
                         lo=MIN_HEIGHT, bound=max_rise(robot))
        forward = _finite("forward", forward, "a number in [-{b:.2f}, {b:.2f}] m",
                          b=max_displacement(robot, config, 0))
        lateral = _finite("lateral", lateral, "a number in [-{b:.2f}, {b:.2f}] m",
                          b=max_displacement(robot, config, 1))
        yaw = _finite("yaw", yaw, "a number in [-{b:.2f}, {b:.2f}] rad", b=robot.max_yaw)
        sh = robot.stand_height
        stand = sh.default if stand_height is None else stand_height
        stand = _finite("stand_height", stand, "a number in [{lo}, {hi}] m", lo=sh.min, hi=sh.max)

        if height <= 0.0:
            raise SpecError("height", f"{height} m must be positive: the apex rise over the "
                            f"stand height lies in [{MIN_HEIGHT:.3f}, {max_rise(robot):.3f}] m")
        if abs(yaw) > robot.max_yaw:
            raise SpecError("yaw", f"{yaw} rad is beyond what {robot.name} can turn in one "
                            f"jump: allowed [-{robot.max_yaw}, {robot.max_yaw}] rad")
        if not sh.min <= stand <= sh.max:
            raise SpecError("stand_height", f"{stand} m outside the allowed range "
                            f"[{sh.min}, {sh.max}] m")
        if config.model == "xyz" and yaw != 0.0:
            raise SpecError("yaw", "must be 0 with the xyz-only model (no attitude); "
                            "use model srb for turn jumps")

        inferred = "turn" if yaw != 0.0 else ("forward" if forward or lateral else "vertical")
        jump_type = inferred if jump_type in (None, "") else str(jump_type).lower()
        if jump_type not in JUMP_TYPES:
            raise SpecError("jump_type", f"{jump_type!r} is not one of "
                            f"{', '.join(JUMP_TYPES)} (or empty to infer it)")
        if jump_type == "vertical" and (forward or lateral or yaw):
            raise SpecError("jump_type", "vertical needs forward = lateral = yaw = 0; "
                            f"got forward={forward}, lateral={lateral}, yaw={yaw}")
        if jump_type == "forward" and (yaw or not (forward or lateral)):
            raise SpecError("jump_type", "forward needs a non-zero forward or lateral "
                            "displacement and yaw = 0")
        if jump_type == "turn" and yaw == 0.0:
            raise SpecError("jump_type", "turn needs a non-zero yaw")

        # Before the phase durations, which scale with the rise and would reject it first.
        bound = max_rise(robot)
        if height > bound:
            raise InfeasibleError(
                "height", f"a rise of {height:.3f} m exceeds what {robot.name} can reach: at "
                f"most {bound:.3f} m = (F_max/(m g) - 1) * stroke with total normal force "
                f"F_max = {robot.n_contacts * robot.max_normal_force:.0f} N, m g = "
                f"{robot.mass * g:.1f} N, stroke = {robot.leg_stroke:.3f} m", bound=bound)

        if height < MIN_HEIGHT:
            raise SpecError("height", f"{height} m is too small to leave the ground "
                            f"meaningfully: the apex rise over the stand height lies in "
                            f"[{MIN_HEIGHT:.3f}, {bound:.3f}] m")
        lift = takeoff_lift(robot, config, height, stand)
        flight_rise = height - lift

        if push_duration is None:
            # High jumps need time to crouch and then push over the full stroke: scale the
            # default push up to PUSH_AT_BOUND s at the height bound.
            push_duration = max(config.durations[Phase.PUSH],
                                PUSH_AT_BOUND * height / max_rise(robot))
        push = _duration("push_duration", push_duration, 0.05, 3.0)
        landing = _duration("landing_duration", config.durations[Phase.LANDING]
                            if landing_duration is None else landing_duration, 0.05, 3.0)
        flight_given = flight_duration if flight_duration is not None \
            else config.durations[Phase.FLIGHT]
        if flight_given is None:
            flight = 2.0 * math.sqrt(2.0 * flight_rise / g)
        else:
            flight = _duration("flight_duration", flight_given, 0.02, 3.0)

        for field, value, axis in (("forward", forward, 0), ("lateral", lateral, 1)):
            b = max_displacement(robot, config, axis, push, flight)
            if abs(value) > b:
                raise InfeasibleError(
                    field, f"{abs(value):.3f} m exceeds the achievable {b:.3f} m for a "
                    f"{flight:.3f} s flight (stance travel inside the reach box plus the "
                    "take-off speed that friction, the wheel torque and speed limits and, "
                    "across the wheels, the reach box allow, times the flight time)", bound=b)

        schedule = Schedule(knots=tuple(config.knots), durations=(push, flight, landing))
        return cls(jump_type=jump_type, height=height, forward=forward, lateral=lateral,
                   yaw=yaw, stand_height=stand, schedule=schedule,
                   flight_from_rise=flight_given is None, takeoff_height=stand + lift,
                   flight_rise=flight_rise, robot_name=robot.name, g=g,
                   weights=_weights(config.weights if weights is None else weights))


def takeoff_lift(robot, config, height, stand_height):
    """Take-off CoM height over the stand height [m] for a jump of `height` from `stand_height`.

    lift = min(takeoff_fraction * (leg_extension - stand_height), share * height): the push
    ends that far up the legs' travel above the stand (short of full extension, where the
    legs could not push at take-off speed), and takes at most a share of the height, so the
    flight rise height - lift is at least (1 - share) * height and the robot leaves the
    ground. share is 1/2 for every jump: with rolling wheels a displaced jump gets its
    horizontal speed from the wheels, not from a longer flight (with 1/4 its push needed the
    full normal force and fatrop stalled on some of them).
    """
    share = LIFT_SHARE
    reach = config.takeoff_fraction * (robot.leg_extension - stand_height)
    return max(0.0, min(reach, share * height))


def max_rise(robot):
    """Upper bound of the requested height [m]: (F_max/(m g) - 1) * stroke.

    Pushing with the full normal force of all legs over the whole stroke (deepest crouch to
    full extension) gives the largest take-off energy, (F_max - m g) * stroke, i.e. this rise
    over the take-off height. Applied to `height` (the rise over the stand height) it is
    conservative by the lift from the stand to the take-off height.
    """
    ratio = robot.n_contacts * robot.max_normal_force / (robot.mass * robot.g)
    return (ratio - 1.0) * robot.leg_stroke


def max_displacement(robot, config, axis, push=None, flight=None):
    """Upper bound of the horizontal displacement along `axis` (0 forward, 1 lateral) [m].

    Stance: the CoM crosses the reach box (half of it in the push, from the centred start,
    half in the landing). Flight: the take-off speed times the flight time. Along the
    rolling direction of wheels (forward, when every contact rolls) the wheels roll with the
    body, so the take-off speed is bounded by the horizontal impulse of the push (friction
    mu * F_max per contact and the wheel force limit) and by the wheel speed plus what the CoM
    gains on the wheels inside the reach box. Across it (and for point feet) the contacts stay
    put, so the CoM must reach its speed within half the reach box: v^2 <= 2 a_max span/2
    with a_max = mu * (total F_max) / m.
    """
    push = config.durations[Phase.PUSH] if push is None else push
    flight = 1.0 if flight is None else flight
    span = min(c.reach[axis][1] - c.reach[axis][0] for c in robot.contacts)
    f_h = robot.friction * robot.max_normal_force
    v_impulse = robot.n_contacts * f_h * push / robot.mass
    v_in_box = math.sqrt(robot.n_contacts * f_h / robot.mass * span)
    if axis == 0 and len(robot.rolling_contacts) == robot.n_contacts:
        f_roll = robot.n_contacts * min(f_h, robot.max_rolling_force)
        v_max = min(f_roll * push / robot.mass, robot.max_rolling_speed + v_in_box)
    else:
        v_max = min(v_impulse, v_in_box)
    return span + v_max * flight


def _finite(field, value, allowed, **fmt):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SpecError(field, f"expected {allowed.format(**fmt)}, got {value!r}") from None
    if not math.isfinite(x):
        raise SpecError(field, f"{x} is not finite: expected {allowed.format(**fmt)}")
    return x


def _weights(value):
    """The request's Weights, each entry checked (SpecError names the weight)."""
    if not isinstance(value, Weights):
        raise SpecError("weights", f"expected a planner_config.Weights (e.g. "
                        f"config.weights.with_(force=...)), got a {type(value).__name__}")
    for f in fields(Weights):
        w = getattr(value, f.name)
        try:
            ok = len(w) == 3 and all(math.isfinite(x) and x >= 0.0 for x in map(float, w))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise SpecError(f"weights.{f.name}", f"{w!r}: expected 3 finite numbers >= 0")
    return value


def _duration(field, value, lo, hi):
    x = _finite(field, value, "a number in [{lo}, {hi}] s", lo=lo, hi=hi)
    if not lo <= x <= hi:
        raise SpecError(field, f"{x} s outside the allowed range [{lo}, {hi}] s")
    return x
