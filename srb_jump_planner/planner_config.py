"""Planner settings: the frozen, validated view of config/planner.yaml.

config/planner.yaml holds every default and documents each value with its unit and tuning
advice; a user's planner YAML needs only the keys it changes (merged over it, unknown keys
refused). There are no defaults in code.
"""

from dataclasses import dataclass, fields, replace
from pathlib import Path

from ._validate import choice, integer, number, require, vector
from .errors import ConfigError
from .resources import config_path
from .safe_io import load_yaml, short, shorten
from .schedule import PHASE_NAMES, PHASES, Phase

# The choices of `solver` (and `fallback_solver`), `formulation` and `model`: every check and
# every command-line or parameter description reads them here.
SOLVERS = ("ipopt", "fatrop")
FORMULATIONS = ("seed", "condensed", "kinodynamic")
MODELS = ("srb", "xyz")


@dataclass(frozen=True)
class Weights:
    """Cost weights per knot (diagonals of the seed's weighting matrices), 3 numbers each.

    Units and defaults: `weights` of config/planner.yaml.
    """

    position: tuple
    euler: tuple
    velocity: tuple
    omega: tuple
    acceleration: tuple
    omega_dot: tuple
    force: tuple

    def as_tuple(self):
        """All weights flattened, in field order (hashable cache key)."""
        return tuple(x for f in fields(self) for x in getattr(self, f.name))

    def with_(self, **changes):
        """Copy with some weights replaced; ConfigError names an unknown weight or a bad value."""
        names = [f.name for f in fields(self)]
        unknown = set(changes) - set(names)
        if unknown:
            raise ConfigError("weights", f"unknown weights {sorted(unknown)}; "
                              f"allowed: {', '.join(names)}")
        return _checked_weights(replace(self, **changes))


@dataclass(frozen=True)
class KinodynamicSettings:
    """Settings of the kinodynamic formulation (`kinodynamic` of config/planner.yaml)."""

    joint_margin: float         # [rad] kept off each joint stop of the MJCF ranges
    joint_rate_weight: float    # [s^2/rad^2] cost on joint speeds where a leg is in the air
    reach_margin: float         # [m] each face of the robot's reach box moved out
    force_headroom: float       # [-] share of the force and torque limits left to tracking
    acceptable_tol: float       # [-] fatrop's acceptable KKT error (tol_acceptable)
    acceptable_iter: int        # [-] iterations in a row within it to stop there


@dataclass(frozen=True)
class PlannerConfig:
    """Solver, transcription and default problem settings (units in config/planner.yaml).

    config/planner.yaml holds every default; build it with `load_planner_config` (a user's
    YAML merged over that file), change it with `with_`: each validates it
    (`validate_planner_config`), the one place of every bound.
    """

    solver: str
    formulation: str
    model: str
    knots: tuple                # [-] knots per phase (schedule.Phase order; fixed: one NLP)
    max_tilt_deg: float         # [deg] bound on |roll| and |pitch| of the plan
    rolling_weight: float       # [s^2/m^2] cost on the rolling speed of wheel contacts
    durations: tuple            # [s] default per phase; flight None: from the rise
    weights: Weights
    time_limit_s: float         # [s]
    tolerance: float            # [-]
    max_iter: int               # [-]
    warm_start: bool
    expand: bool
    linear_solver: str
    fallback_solver: object     # solver for the same NLP when the first one fails (or None)
    fatrop_max_iter: int        # [-]
    takeoff_fraction: float     # [-] take-off lift / (leg_extension - stand_height)
    max_built_nlps: int         # [-] NLPs kept built (one per set of weights), LRU
    kinodynamic: KinodynamicSettings    # the legs of formulation kinodynamic
    robot: str                  # robot name (config/robots/NAME.yaml) or YAML path
    source: str                 # the planner YAML read (the user's, else config/planner.yaml)

    def with_(self, **changes):
        """Copy with some fields replaced (validated again)."""
        return validate_planner_config(replace(self, **changes))


def _checked_weights(weights):
    """`weights` (a Weights) with each entry checked and normalised to 3 floats."""
    if not isinstance(weights, Weights):
        raise ConfigError("weights", f"expected a Weights, got {short(weights)}")
    return Weights(**{f.name: vector(getattr(weights, f.name), f"weights.{f.name}", 3, 0.0,
                                     1e9) for f in fields(Weights)})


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
    weights = _checked_weights(cfg.weights)
    if cfg.fallback_solver is not None:
        choice(cfg.fallback_solver, "fallback_solver", SOLVERS)
    for name in ("linear_solver", "robot"):
        value = getattr(cfg, name)
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(name, f"expected a non-empty string, got {short(value)}")
    for name in ("warm_start", "expand"):
        if not isinstance(getattr(cfg, name), bool):
            raise ConfigError(name, f"expected true or false, got {short(getattr(cfg, name))}")
    if not isinstance(cfg.kinodynamic, KinodynamicSettings):
        raise ConfigError("kinodynamic", f"expected a KinodynamicSettings, got "
                          f"{short(cfg.kinodynamic)}")
    kinodynamic = KinodynamicSettings(
        joint_margin=number(cfg.kinodynamic.joint_margin, "kinodynamic.joint_margin", 0.0, 0.5),
        joint_rate_weight=number(cfg.kinodynamic.joint_rate_weight,
                                 "kinodynamic.joint_rate_weight", 0.0, 1e6),
        reach_margin=number(cfg.kinodynamic.reach_margin, "kinodynamic.reach_margin", 0.0,
                            1.0),
        force_headroom=number(cfg.kinodynamic.force_headroom, "kinodynamic.force_headroom",
                              0.0, 0.5),
        acceptable_tol=number(cfg.kinodynamic.acceptable_tol, "kinodynamic.acceptable_tol",
                              1e-14, 1e-2),
        acceptable_iter=integer(cfg.kinodynamic.acceptable_iter,
                                "kinodynamic.acceptable_iter", 1, 100000))
    if cfg.formulation == "kinodynamic" and cfg.model != "srb":
        raise ConfigError("model", "the kinodynamic formulation hangs the legs from a rotating "
                          "body: use model srb (or formulation condensed for xyz)")
    if cfg.formulation == "seed" and cfg.solver == "fatrop":
        raise ConfigError("solver", "fatrop needs the stage structure of the condensed "
                          "formulation; use formulation condensed or solver ipopt")
    return replace(
        cfg, knots=knots, durations=durations, weights=weights, kinodynamic=kinodynamic,
        max_tilt_deg=number(cfg.max_tilt_deg, "max_tilt_deg", 0.5, 60.0),
        rolling_weight=number(cfg.rolling_weight, "rolling_weight", 0.0, 1e6),
        time_limit_s=number(cfg.time_limit_s, "time_limit_s", 0.0, 3600.0, lo_open=True),
        tolerance=number(cfg.tolerance, "tolerance", 1e-14, 1e-2),
        max_iter=integer(cfg.max_iter, "max_iter", 1, 100000),
        fatrop_max_iter=integer(cfg.fatrop_max_iter, "fatrop_max_iter", 1, 100000),
        takeoff_fraction=number(cfg.takeoff_fraction, "takeoff_fraction", 0.0, 1.0,
                                hi_open=True),
        max_built_nlps=integer(cfg.max_built_nlps, "max_built_nlps", 1, 1000))


def _parse(data, source, robot_source):
    """A PlannerConfig of a merged planner YAML mapping (validated; ConfigError names a field).

    robot_source: the file whose folder a relative `robot` path is taken from.
    """
    dur = require(data, "durations")
    w = require(data, "weights")
    kino = require(data, "kinodynamic")
    for name, value in (("durations", dur), ("weights", w), ("kinodynamic", kino)):
        if not isinstance(value, dict):
            raise ConfigError(name, f"expected a mapping, got {short(value)}")
    weights = Weights(**{f.name: require(w, f.name, "weights.") for f in fields(Weights)})
    cfg = PlannerConfig(
        solver=_word(require(data, "solver")),
        formulation=_word(require(data, "formulation")),
        model=_word(require(data, "model")),
        knots=_per_phase(require(data, "knots"), "knots", required=PHASES),
        max_tilt_deg=require(data, "max_tilt_deg"),
        rolling_weight=require(data, "rolling_weight"),
        durations=_per_phase(dur, "durations", required=(Phase.PUSH, Phase.LANDING)),
        weights=weights,
        time_limit_s=require(data, "time_limit_s"),
        tolerance=require(data, "tolerance"),
        max_iter=require(data, "max_iter"),
        warm_start=bool(require(data, "warm_start")),
        expand=bool(require(data, "expand")),
        linear_solver=require(data, "linear_solver"),
        fallback_solver=require(data, "fallback_solver"),
        fatrop_max_iter=require(data, "fatrop_max_iter"),
        takeoff_fraction=require(data, "takeoff_fraction"),
        max_built_nlps=require(data, "max_built_nlps"),
        kinodynamic=KinodynamicSettings(
            **{f.name: require(kino, f.name, "kinodynamic.") for f in fields(KinodynamicSettings)}),
        robot=_robot(require(data, "robot"), robot_source),
        source=str(source),
    )
    return validate_planner_config(cfg)


def _merged(base, over, where=""):
    """`over` (a user's planner YAML) over `base` (config/planner.yaml): keys of the base only.

    Mappings of both merge key by key; any other value replaces the base's (and is checked
    by `_parse` as the base's would be).
    """
    out = dict(base)
    for key, value in over.items():
        if key not in base:
            raise ConfigError(f"{where}{shorten(key, 40)}",
                              f"unknown key; known: {', '.join(base)}")
        if isinstance(base[key], dict) and isinstance(value, dict):
            out[key] = _merged(base[key], value, f"{where}{shorten(key, 40)}.")
        else:
            out[key] = value
    return out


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


def _read(path):
    """One planner YAML as a mapping (an empty file: no settings)."""
    data = load_yaml(path, "planner config")
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError("planner", "expected a YAML mapping")
    return data


def load_planner_config(path=None):
    """A validated, frozen PlannerConfig: `path` (every key optional) over config/planner.yaml.

    config/planner.yaml is the one place of every default; a relative `robot` path is taken
    from the folder of the file that sets it.
    """
    base_path = config_path("planner.yaml")
    data = _read(base_path)
    if path is None:
        return _parse(data, base_path, base_path)
    user = _read(path)
    return _parse(_merged(data, user), path, path if "robot" in user else base_path)
