"""Planner settings: the frozen, validated view of config/planner.yaml.

The YAML file documents each value with its unit and tuning advice.
"""

from dataclasses import dataclass, fields, replace
from pathlib import Path

from ._validate import choice, integer, number, require, vector
from .errors import ConfigError
from .resources import config_path
from .safe_io import load_yaml, short
from .schedule import PHASE_NAMES, PHASES, Phase

# The choices of `solver` (and `fallback_solver`), `formulation` and `model`: every check and
# every command-line or parameter description reads them here.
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
    """Solver, transcription and default problem settings (units in config/planner.yaml).

    Build it with `load_planner_config` or `planner_config_from_dict`, change it with
    `with_`: each validates it (`validate_planner_config`), the one place of every bound.
    """

    solver: str = "fatrop"
    formulation: str = "condensed"
    model: str = "srb"
    knots: tuple = (18, 14, 18)      # [-] knots per phase (schedule.Phase order; fixed: one NLP)
    max_tilt_deg: float = 10.0       # [deg] bound on |roll| and |pitch| of the plan
    rolling_weight: float = 0.02     # [s^2/m^2] cost on the rolling speed of wheel contacts
    durations: tuple = (0.25, None, 0.30)   # [s] default per phase; flight None: from the rise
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
    """Check every field of a PlannerConfig; return it with its numbers normalised.

    ConfigError names the field (by its YAML key) and the allowed range or choices.
    """
    choice(cfg.solver, "solver", SOLVERS)
    choice(cfg.formulation, "formulation", FORMULATIONS)
    choice(cfg.model, "model", MODELS)
    if not isinstance(cfg.knots, tuple) or len(cfg.knots) != len(PHASES):
        raise ConfigError("knots", f"expected ({', '.join(PHASE_NAMES)}) counts, got "
                          f"{short(cfg.knots)}")
    knots = tuple(integer(n, f"knots.{p.label}", 2, 500) for p, n in zip(PHASES, cfg.knots))
    if not isinstance(cfg.durations, tuple) or len(cfg.durations) != len(PHASES):
        raise ConfigError("durations", f"expected ({', '.join(PHASE_NAMES)}) durations, got "
                          f"{short(cfg.durations)}")
    # A null flight duration is derived per request from the flight rise.
    durations = tuple(None if p is Phase.FLIGHT and d is None
                      else number(d, f"durations.{p.label}", 0.02, 5.0)
                      for p, d in zip(PHASES, cfg.durations))
    if not isinstance(cfg.weights, Weights):
        raise ConfigError("weights", f"expected a Weights, got {short(cfg.weights)}")
    weights = Weights(**{f.name: vector(getattr(cfg.weights, f.name), f"weights.{f.name}", 3,
                                        0.0, 1e9) for f in fields(Weights)})
    if cfg.fallback_solver is not None:
        choice(cfg.fallback_solver, "fallback_solver", SOLVERS)
    for name in ("linear_solver", "robot"):
        value = getattr(cfg, name)
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(name, f"expected a non-empty string, got {short(value)}")
    for name in ("warm_start", "expand"):
        if not isinstance(getattr(cfg, name), bool):
            raise ConfigError(name, f"expected true or false, got {short(getattr(cfg, name))}")
    if cfg.formulation == "seed" and cfg.solver == "fatrop":
        raise ConfigError("solver", "fatrop needs the stage structure of the condensed "
                          "formulation; use formulation condensed or solver ipopt")
    return replace(
        cfg, knots=knots, durations=durations, weights=weights,
        max_tilt_deg=number(cfg.max_tilt_deg, "max_tilt_deg", 0.5, 60.0),
        rolling_weight=number(cfg.rolling_weight, "rolling_weight", 0.0, 1e6),
        time_limit_s=number(cfg.time_limit_s, "time_limit_s", 0.0, 3600.0, lo_open=True),
        tolerance=number(cfg.tolerance, "tolerance", 1e-14, 1e-2),
        max_iter=integer(cfg.max_iter, "max_iter", 1, 100000),
        fatrop_max_iter=integer(cfg.fatrop_max_iter, "fatrop_max_iter", 1, 100000),
        takeoff_fraction=number(cfg.takeoff_fraction, "takeoff_fraction", 0.0, 1.0,
                                hi_open=True),
        max_built_nlps=integer(cfg.max_built_nlps, "max_built_nlps", 1, 1000))


def planner_config_from_dict(data, source=""):
    """A PlannerConfig of a parsed planner YAML mapping (validated; ConfigError names a field)."""
    if not isinstance(data, dict):
        raise ConfigError("planner", "expected a YAML mapping")
    dur = require(data, "durations")
    w = require(data, "weights")
    for name, value in (("durations", dur), ("weights", w)):
        if not isinstance(value, dict):
            raise ConfigError(name, f"expected a mapping, got {short(value)}")
    default = PlannerConfig()
    weights = Weights(**{f.name: require(w, f.name, "weights.") for f in fields(Weights)})
    cfg = PlannerConfig(
        solver=_word(require(data, "solver")),
        formulation=_word(require(data, "formulation")),
        model=_word(data.get("model", default.model)),
        knots=_per_phase(require(data, "knots"), "knots", required=PHASES),
        max_tilt_deg=data.get("max_tilt_deg", default.max_tilt_deg),
        rolling_weight=data.get("rolling_weight", default.rolling_weight),
        durations=_per_phase(dur, "durations", required=(Phase.PUSH, Phase.LANDING)),
        weights=weights,
        time_limit_s=require(data, "time_limit_s"),
        tolerance=require(data, "tolerance"),
        max_iter=require(data, "max_iter"),
        warm_start=bool(data.get("warm_start", default.warm_start)),
        expand=bool(data.get("expand", default.expand)),
        linear_solver=data.get("linear_solver", default.linear_solver),
        fallback_solver=data.get("fallback_solver", default.fallback_solver),
        fatrop_max_iter=data.get("fatrop_max_iter", default.fatrop_max_iter),
        takeoff_fraction=data.get("takeoff_fraction", default.takeoff_fraction),
        max_built_nlps=data.get("max_built_nlps", default.max_built_nlps),
        robot=_robot(data.get("robot", default.robot), source),
        source=str(source),
    )
    return validate_planner_config(cfg)


def _per_phase(value, field, required):
    """A {push, flight, landing} mapping as a tuple in phase order (None where absent)."""
    if not isinstance(value, dict):
        raise ConfigError(field, f"expected a mapping with {', '.join(PHASE_NAMES)}, got "
                          f"{short(value)}")
    for phase in required:
        require(value, phase.label, f"{field}.")
    return tuple(value.get(p.label) for p in PHASES)


def _word(value):
    """A scalar as text (solver: 1 is checked as '1'); a list or mapping is kept as it is.

    The choice check then refuses it without printing it whole.
    """
    return value if isinstance(value, (list, dict)) else str(value)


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
