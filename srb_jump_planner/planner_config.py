"""Planner settings: the frozen, validated view of config/planner.yaml.

The YAML file documents each value with its unit and tuning advice.
"""

from dataclasses import dataclass, fields, replace
from pathlib import Path

from ._validate import choice, integer, number, require, vector
from .errors import ConfigError
from .resources import config_path
from .safe_io import load_yaml, short

SOLVERS = ("ipopt", "fatrop")
FORMULATIONS = ("seed", "condensed")
MODELS = ("srb", "xyz")


@dataclass(frozen=True)
class Weights:
    """Cost weights per knot (diagonals of the seed's weighting matrices)."""

    position: tuple = (1.0, 1.0, 1.0)
    euler: tuple = (1.0, 1.0, 1.0)
    velocity: tuple = (0.1, 0.1, 0.1)
    omega: tuple = (0.01, 0.01, 0.01)
    acceleration: tuple = (1e-3, 1e-3, 1e-3)
    omega_dot: tuple = (1e-4, 1e-4, 1e-4)
    force: tuple = (1e-4, 1e-4, 1e-5)

    def as_tuple(self):
        """All weights flattened, in field order (hashable cache key)."""
        return tuple(x for f in fields(self) for x in getattr(self, f.name))


@dataclass(frozen=True)
class PlannerConfig:
    """Solver, transcription and default problem settings (units in config/planner.yaml)."""

    solver: str = "fatrop"
    formulation: str = "condensed"
    model: str = "srb"
    knots: tuple = (18, 14, 18)      # [-] knots of push, flight, landing (fixed: one NLP)
    max_tilt_deg: float = 10.0       # [deg] bound on |roll| and |pitch| of the plan
    rolling_weight: float = 0.02     # [s^2/m^2] cost on the rolling speed of wheel contacts
    push_duration: float = 0.25      # [s]
    flight_duration: object = None   # [s] or None: derived from the requested rise
    landing_duration: float = 0.30   # [s]
    weights: Weights = Weights()
    time_limit_s: float = 2.0        # [s]
    tolerance: float = 1e-7          # [-]
    max_iter: int = 300              # [-]
    warm_start: bool = False
    expand: bool = True
    linear_solver: str = "mumps"
    fallback_solver: object = "ipopt"   # solver for the same NLP when the first one fails
    fatrop_max_iter: int = 50        # [-]
    takeoff_fraction: float = 0.8    # [-] take-off lift / (leg_extension - stand_height)
    max_built_nlps: int = 4          # [-] NLPs kept built (one per set of weights), LRU
    robot: str = "wheel_biped"       # robot name (config/robots/NAME.yaml) or YAML path
    source: str = ""

    def with_(self, **changes):
        """Copy with some fields replaced (validated again)."""
        return validate_planner_config(replace(self, **changes))


def validate_planner_config(cfg):
    """Check every field of a PlannerConfig; return it or raise ConfigError."""
    choice(cfg.solver, "solver", SOLVERS)
    choice(cfg.formulation, "formulation", FORMULATIONS)
    choice(cfg.model, "model", MODELS)
    if not isinstance(cfg.knots, tuple) or len(cfg.knots) != 3:
        raise ConfigError("knots", f"expected (push, flight, landing) counts, got "
                          f"{short(cfg.knots)}")
    for name, n in zip(("push", "flight", "landing"), cfg.knots):
        integer(n, f"knots.{name}", 2, 500)
    number(cfg.max_tilt_deg, "max_tilt_deg", 0.5, 60.0)
    number(cfg.rolling_weight, "rolling_weight", 0.0, 1e6)
    number(cfg.push_duration, "durations.push", 0.02, 5.0)
    if cfg.flight_duration is not None:
        number(cfg.flight_duration, "durations.flight", 0.02, 5.0)
    number(cfg.landing_duration, "durations.landing", 0.02, 5.0)
    number(cfg.time_limit_s, "time_limit_s", 0.0, 3600.0, lo_open=True)
    number(cfg.tolerance, "tolerance", 1e-14, 1e-2)
    integer(cfg.max_iter, "max_iter", 1, 100000)
    for f in fields(cfg.weights):
        vector(getattr(cfg.weights, f.name), f"weights.{f.name}", 3, 0.0, 1e9)
    if cfg.fallback_solver is not None:
        choice(cfg.fallback_solver, "fallback_solver", SOLVERS)
    integer(cfg.fatrop_max_iter, "fatrop_max_iter", 1, 100000)
    integer(cfg.max_built_nlps, "max_built_nlps", 1, 1000)
    number(cfg.takeoff_fraction, "takeoff_fraction", 0.0, 1.0, hi_open=True)
    if not isinstance(cfg.robot, str) or not cfg.robot.strip():
        raise ConfigError("robot", f"expected a robot name or a YAML path, got "
                          f"{short(cfg.robot)}")
    if cfg.formulation == "seed" and cfg.solver == "fatrop":
        raise ConfigError("solver", "fatrop needs the stage structure of the condensed "
                          "formulation; use formulation condensed or solver ipopt")
    return cfg


def planner_config_from_dict(data, source=""):
    """Validate a parsed planner YAML mapping and return a PlannerConfig."""
    if not isinstance(data, dict):
        raise ConfigError("planner", "expected a YAML mapping")
    dur = require(data, "durations")
    w = require(data, "weights")
    for name, value in (("durations", dur), ("weights", w)):
        if not isinstance(value, dict):
            raise ConfigError(name, f"expected a mapping, got {short(value)}")
    weights = Weights(**{f.name: vector(require(w, f.name, "weights."), f"weights.{f.name}", 3,
                                        0.0, 1e9) for f in fields(Weights)})
    flight = dur.get("flight")
    cfg = PlannerConfig(
        solver=_word(require(data, "solver")),
        formulation=_word(require(data, "formulation")),
        model=_word(data.get("model", "srb")),
        knots=_knots(require(data, "knots")),
        max_tilt_deg=number(data.get("max_tilt_deg", 10.0), "max_tilt_deg", 0.5, 60.0),
        rolling_weight=number(data.get("rolling_weight", 0.02), "rolling_weight", 0.0, 1e6),
        push_duration=number(require(dur, "push", "durations."), "durations.push", 0.02, 5.0),
        flight_duration=None if flight is None else number(flight, "durations.flight", 0.02,
                                                           5.0),
        landing_duration=number(require(dur, "landing", "durations."), "durations.landing",
                                0.02, 5.0),
        weights=weights,
        time_limit_s=number(require(data, "time_limit_s"), "time_limit_s", 0.0, 3600.0,
                            lo_open=True),
        tolerance=number(require(data, "tolerance"), "tolerance", 1e-14, 1e-2),
        max_iter=integer(require(data, "max_iter"), "max_iter", 1, 100000),
        warm_start=bool(data.get("warm_start", False)),
        expand=bool(data.get("expand", True)),
        linear_solver=_text(data.get("linear_solver", "mumps"), "linear_solver"),
        fallback_solver=data.get("fallback_solver", "ipopt"),
        fatrop_max_iter=integer(data.get("fatrop_max_iter", 50), "fatrop_max_iter", 1, 100000),
        takeoff_fraction=number(data.get("takeoff_fraction", 0.8), "takeoff_fraction", 0.0,
                                1.0, hi_open=True),
        max_built_nlps=integer(data.get("max_built_nlps", 4), "max_built_nlps", 1, 1000),
        robot=_robot(data.get("robot", "wheel_biped"), source),
        source=str(source),
    )
    return validate_planner_config(cfg)


def _word(value):
    """A scalar as text (solver: 1 is checked as '1'); a list or mapping is kept as it is.

    The choice check then refuses it without printing it whole.
    """
    return value if isinstance(value, (list, dict)) else str(value)


def _text(value, field):
    """A string setting; ConfigError for anything else."""
    if not isinstance(value, str):
        raise ConfigError(field, f"expected a string, got {short(value)}")
    return value


def _knots(value):
    """The `knots` entry: {push, flight, landing} knot counts."""
    if not isinstance(value, dict):
        raise ConfigError("knots", f"expected a mapping with push, flight, landing, got "
                          f"{short(value)}")
    return tuple(integer(require(value, name, "knots."), f"knots.{name}", 2, 500)
                 for name in ("push", "flight", "landing"))


def _robot(value, source):
    """The `robot` entry: a name, or a YAML path (relative paths from the config's folder)."""
    if not isinstance(value, str) or not value.strip():
        raise ConfigError("robot", f"expected a robot name or a YAML path, got {short(value)}")
    path = Path(value)
    if path.suffix in (".yaml", ".yml") and not path.is_absolute() and source:
        path = Path(source).resolve().parent / path
        return str(path)
    return value


def load_planner_config(path=None):
    """Load config/planner.yaml (or `path`) into a validated, frozen PlannerConfig."""
    path = config_path("planner.yaml") if path is None else path
    data = load_yaml(path, "planner config")
    return planner_config_from_dict(data, source=path)
