"""The sweep definition, its cases, their stable ids and the command that reproduces a case.

A `SweepDefinition` holds everything that decides what a case computes: the robot, the planner
and simulator configs, the stand and settle times of each simulated run, the grid axes and the
Monte Carlo sampling. `build_cases(definition)` expands it into `Case`s: every grid cell
(the product of the axes, height varying slowest) once with the nominal robot, or, with
`samples` > 0, `samples` times with perturbations drawn uniformly from the given ranges.

Sampling is reproducible from the sweep seed: sample i draws mass, friction, tilt and noise
scale (in that order, always all four, so that adding a range does not shift the others) from
numpy's generator seeded with (seed, i), so every grid cell sees the same perturbation values
(common random numbers: cells differ by their request, not by luck). The sensor-noise seed of a
case is its own, derived from (seed, i, request), so no two cases share a noise sequence.

A case id is a stable hash (12 hex digits of SHA-256) of the robot, the request and the
perturbation, so the same case has the same id in every run and in every process.
"""

import hashlib
import json
import shlex
from dataclasses import asdict, dataclass, field

import numpy as np

# Grid axes: request field -> option of `srb-jump sweep` (and of `srb-jump plan`).
AXES = {"height": "--height", "forward": "--forward", "lateral": "--lateral", "yaw": "--yaw",
        "stand_height": "--stand-height"}
AXIS_UNITS = {"height": "m", "forward": "m", "lateral": "m", "yaw": "rad", "stand_height": "m"}
# Monte Carlo parameters, in drawing order, with the range `--perturb` of `srb-jump sim`
# accepts (sim_bridge.model.Perturbation.RANGES).
PERTURB_KEYS = ("mass", "friction", "tilt", "noise")
PERTURB_LIMITS = {"mass": (0.5, 1.5), "friction": (0.2, 2.0), "tilt": (-0.2, 0.2),
                  "noise": (0.0, 5.0)}
NOMINAL = {"mass": 1.0, "friction": None, "tilt": 0.0, "noise": 0.0, "seed": 0}
SEED_MAX = 2**31 - 1


def parse_range(option, text, key):
    """'a:b' (uniform between a and b) or 'v' (fixed) as (lo, hi); ValueError names `option`."""
    lo_lim, hi_lim = PERTURB_LIMITS[key]
    parts = str(text).split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (1, 2) or not all(np.isfinite(values)):
        raise ValueError(f"{option}: {text!r} is not A:B or a single number (allowed "
                         f"{lo_lim}..{hi_lim})")
    lo, hi = values[0], values[-1]
    if lo > hi:
        raise ValueError(f"{option}: {text!r} has its lower end above its upper end")
    if lo < lo_lim or hi > hi_lim:
        raise ValueError(f"{option}: {text!r} is outside the allowed range {lo_lim}..{hi_lim}")
    return (lo, hi)


@dataclass(frozen=True)
class SweepDefinition:
    """What a sweep computes; two runs with equal definitions compute the same cases.

    robot: robot name or robot YAML path; planner_config / sim_config: YAML paths (None: the
    package's config/planner.yaml and config/sim.yaml); stand_time: balancing before the
    trigger [s]; settle_time: simulated after the jump [s]; axes: request field -> grid values
    (every field of AXES, fields not swept hold one value); samples: perturbed runs per grid
    cell (0: one nominal run); ranges: perturbation key -> (lo, hi) for the keys given; seed:
    the Monte Carlo seed.
    """

    robot: str
    planner_config: str | None
    sim_config: str | None
    stand_time: float
    settle_time: float
    axes: dict
    samples: int = 0
    ranges: dict = field(default_factory=dict)
    seed: int = 0

    def to_dict(self):
        """JSON-ready dict (stored in sweep.json, compared on --resume)."""
        out = asdict(self)
        out["axes"] = {k: list(map(float, v)) for k, v in self.axes.items()}
        out["ranges"] = {k: list(map(float, v)) for k, v in self.ranges.items()}
        return out

    @property
    def grid_axes(self):
        """The axes that take more than one value, in AXES order."""
        return [name for name in AXES if len(self.axes[name]) > 1]

    @property
    def n_cells(self):
        """Number of grid cells."""
        return int(np.prod([len(self.axes[name]) for name in AXES]))

    @property
    def n_cases(self):
        """Number of cases: cells times samples (or cells)."""
        return self.n_cells * max(1, self.samples)


@dataclass(frozen=True)
class Case:
    """One task of a sweep: a request, a perturbation and how to run them."""

    case_id: str
    index: int         # position in the sweep (cell-major)
    cell: int          # grid cell index
    sample: int        # Monte Carlo sample index (-1: nominal)
    robot: str
    request: dict      # height, forward, lateral, yaw, stand_height
    perturb: dict      # mass, friction (None: the robot's), tilt, noise, seed
    planner_config: str | None
    sim_config: str | None
    stand_time: float
    settle_time: float
    plans_dir: str | None = None  # write each plan here as <case_id>.json (None: not kept)

    @property
    def perturb_text(self):
        """The perturbation as `srb-jump sim --perturb` takes it (exact floats)."""
        return perturb_text(self.perturb)

    def label(self):
        """Short human text: 'h 0.10 fwd +0.20 stand 0.18 | mass=1.03,...'."""
        q = self.request
        parts = [f"h {q['height']:.3f}"]
        for key, name in (("forward", "fwd"), ("lateral", "lat"), ("yaw", "yaw")):
            if q[key]:
                parts.append(f"{name} {q[key]:+.3f}")
        parts.append(f"stand {q['stand_height']:.3f}")
        text = " ".join(parts)
        return text + (f" | {self.perturb_text}" if self.sample >= 0 else "")

    def reproduce(self, plan_path=None):
        """The shell command that plans and simulates this case alone, as the sweep did."""
        plan_path = plan_path or f"out/case-{self.case_id}.json"
        q = self.request
        plan = ["srb-jump", "plan", "--robot", self.robot]
        if self.planner_config:
            plan += ["--config", self.planner_config]
        for key, option in AXES.items():
            plan += [option, repr(float(q[key]))]
        plan += ["--quiet", "--out", plan_path]
        sim = ["srb-jump", "sim", "--plan", plan_path, "--robot", self.robot]
        text = self.perturb_text
        if text:
            sim += ["--perturb", text]
        sim += ["--stand-time", repr(float(self.stand_time)),
                "--settle-time", repr(float(self.settle_time))]
        if self.sim_config:
            sim += ["--config", self.sim_config]
        return shlex.join(plan) + " && " + shlex.join(sim)


def perturb_text(perturb):
    """'mass=...,friction=...,tilt=...,noise=...,seed=...' with round-tripping floats.

    Keys at their nominal value are left out (friction None keeps the robot's), so the nominal
    robot is the empty text.
    """
    items = []
    for key in (*PERTURB_KEYS, "seed"):
        value = perturb.get(key, NOMINAL[key])
        if value is None or value == NOMINAL[key]:
            continue
        items.append(f"{key}={int(value)}" if key == "seed" else f"{key}={float(value)!r}")
    return ",".join(items)


def case_id(robot, request, perturb):
    """Stable id of a case: SHA-256 over the robot, request and perturbation (12 hex digits)."""
    key = {"robot": str(robot),
           "request": {k: _canonical(request[k]) for k in AXES},
           "perturb": {k: _canonical(perturb.get(k, NOMINAL[k])) for k in (*PERTURB_KEYS,
                                                                            "seed")}}
    text = json.dumps(key, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _canonical(value):
    """Numbers as their shortest round-trip text, so 0.1 and 0.1000000000000000055 agree."""
    if value is None:
        return None
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return int(value)
    return repr(float(value))


def cells(definition):
    """The grid cells as request dicts, height varying slowest (AXES order)."""
    values = [definition.axes[name] for name in AXES]
    grids = np.meshgrid(*[np.arange(len(v)) for v in values], indexing="ij")
    out = []
    for idx in zip(*[g.ravel() for g in grids]):
        out.append({name: float(values[a][i]) for a, (name, i) in enumerate(zip(AXES, idx))})
    return out


def sample_perturbation(definition, sample):
    """Mass, friction, tilt and noise scale of Monte Carlo sample `sample` (uniform draws)."""
    rng = np.random.default_rng([int(definition.seed), int(sample)])
    out = {}
    for key in PERTURB_KEYS:
        u = rng.random()  # drawn for every key, so the streams do not depend on which are set
        if key in definition.ranges:
            lo, hi = definition.ranges[key]
            out[key] = float(lo + (hi - lo) * u)
        else:
            out[key] = NOMINAL[key]
    return out


def noise_seed(definition, sample, request):
    """The sensor-noise seed of one case: from the sweep seed, the sample and the request."""
    text = json.dumps([int(definition.seed), int(sample),
                       [_canonical(request[k]) for k in AXES]])
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") % SEED_MAX


def build_cases(definition, plans_dir=None):
    """Every case of `definition`, in a fixed order (cell-major, then sample)."""
    draws = [sample_perturbation(definition, i) for i in range(definition.samples)]
    out = []
    for c, request in enumerate(cells(definition)):
        runs = [(-1, dict(NOMINAL))] if definition.samples == 0 else [
            (i, dict(draws[i], seed=noise_seed(definition, i, request)))
            for i in range(definition.samples)]
        for sample, perturb in runs:
            out.append(Case(case_id=case_id(definition.robot, request, perturb),
                            index=len(out), cell=c, sample=sample, robot=definition.robot,
                            request=dict(request), perturb=perturb,
                            planner_config=definition.planner_config,
                            sim_config=definition.sim_config,
                            stand_time=float(definition.stand_time),
                            settle_time=float(definition.settle_time), plans_dir=plans_dir))
    ids = {case.case_id for case in out}
    if len(ids) != len(out):
        raise ValueError("the sweep has repeated cases (equal grid values or perturbations)")
    return out
