"""Robot description: the frozen, validated view of a robot folder config/robots/<name>/.

A robot is its model (MJCF `model.xml`, a scene that includes the robot, or a URDF: see
`srb_jump_planner.model_import`) and `robot.yaml`, which names the model's contact spheres
(geoms or bodies) and holds what a model does not: contact kinds, nominal stance, reach boxes, force
limits, friction and the stand-height range. Mass, the composite inertia at the default stand
posture, gravity, wheel radii and wheel torque limits are computed from the model
(`srb_jump_planner.mjcf`), never typed twice. The model is compiled once, when the
description is read, and travels with it (`RobotConfig.mj_model`) to the simulator and the
controllers. A YAML without `model` is a planning-only single-rigid-body description and gives
mass, inertia, gravity and wheel data itself.

Units are SI: kg, m, kg m^2, N, N m, rad. Contact order in `contacts` is the order of every
per-contact array in the planner and in plan files.
"""

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._validate import number, require, vector
from .errors import ConfigError
from .resources import robot_path
from .safe_io import load_yaml, short

CONTACT_KINDS = ("wheel", "point")


@dataclass(frozen=True)
class ContactConfig:
    """One ground contact (a wheel's contact point or a point foot).

    kind: "wheel" (the contact point rolls along the body heading during stance, no sideways
        slip, its force along the heading bounded by wheel torque / radius) or "point" (a
        foot that stays where it touched down for the whole stance).

    nominal: (x, y) of the contact relative to the CoM in the body frame at stand [m].
    reach: ((x_min, x_max), (y_min, y_max), (z_min, z_max)) box of the contact relative to the
        CoM in the body frame [m]; -z_min is the fully extended leg, -z_max the deepest crouch.
    """

    name: str
    nominal: tuple
    reach: tuple
    kind: str = "point"
    body: str = ""              # MJCF body whose collision sphere touches the ground
    geom: str = ""              # that sphere's geom, when the YAML names it ("" : the body's)

    @property
    def rolls(self):
        """Whether the contact is a wheel that rolls along the heading during stance."""
        return self.kind == "wheel"

    @property
    def reach_lower(self):
        """Lower corner of the reach box, body frame [m]."""
        return np.array([r[0] for r in self.reach])

    @property
    def reach_upper(self):
        """Upper corner of the reach box, body frame [m]."""
        return np.array([r[1] for r in self.reach])


@dataclass(frozen=True)
class StandHeight:
    """CoM height above the ground while standing [m]: default and allowed range."""

    default: float
    min: float
    max: float


@dataclass(frozen=True)
class RobotConfig:
    """Single-rigid-body robot parameters (see config/robots/*/robot.yaml for meanings)."""

    name: str
    mass: float                 # [kg]
    inertia: tuple              # 3x3 body-frame inertia about the CoM [kg m^2], row-major tuples
    gravity: tuple              # world-frame gravity vector [m/s^2]
    friction: float             # Coulomb coefficient, used per axis (pyramid) [-]
    contacts: tuple             # tuple of ContactConfig
    max_normal_force: float     # per-contact normal force upper bound [N]
    wheel_torque_limit: float   # [N m]
    wheel_radius: float         # [m]
    wheel_speed_limit: float    # largest wheel spin [rad/s]
    stand_height: StandHeight
    max_yaw: float              # largest yaw change per jump [rad]
    source: str = ""            # file the config was read from (informational)
    model_path: str = ""        # the MJCF model ("" for a planning-only description)
    urdf_path: str = ""         # the URDF the model was imported from ("" for an MJCF)
    base: str = ""              # the floating base body (found in the model or named)
    floor: str = ""             # the floor geom (found, named, or added by the loader)
    keyframe: str = ""          # keyframe seeding the stand posture ("": `stand` or qpos0)
    # The MJCF compiled once, when the description was read (a mujoco.MjModel; None for a
    # planning-only description). Shared and never modified: the planner side read mass and
    # inertia from it, controllers read it as their model of the robot, and a simulation
    # perturbs a copy of it (`compiled_copy`).
    mj_model: object = field(default=None, repr=False, compare=False)

    @property
    def n_contacts(self):
        """Number of contacts C."""
        return len(self.contacts)

    def compiled_copy(self):
        """A copy of the compiled MJCF model that its owner may change (no recompilation)."""
        if self.mj_model is None:
            raise ConfigError("model", f"robot '{self.name}' has no MJCF model (a "
                              f"planning-only description cannot be simulated)")
        return copy.copy(self.mj_model)

    @property
    def contact_names(self):
        """Contact names in array order."""
        return tuple(c.name for c in self.contacts)

    @property
    def inertia_matrix(self):
        """Body-frame inertia as a 3x3 numpy array [kg m^2]."""
        return np.array(self.inertia, dtype=float)

    @property
    def gravity_vector(self):
        """Gravity as a numpy 3-vector [m/s^2]."""
        return np.array(self.gravity, dtype=float)

    @property
    def g(self):
        """Magnitude of gravity [m/s^2]."""
        return float(np.linalg.norm(self.gravity))

    @property
    def max_rolling_force(self):
        """Largest force along a wheel's rolling direction: torque limit / radius [N]."""
        return self.wheel_torque_limit / self.wheel_radius

    @property
    def max_rolling_speed(self):
        """Largest speed of a wheel's contact point along the ground: spin limit * radius [m/s]."""
        return self.wheel_speed_limit * self.wheel_radius

    @property
    def rolling_contacts(self):
        """Indices of the contacts that roll (wheels), in array order."""
        return tuple(i for i, c in enumerate(self.contacts) if c.rolls)

    @property
    def leg_extension(self):
        """CoM height over the ground with the shortest leg fully extended [m]."""
        return float(min(-c.reach[2][0] for c in self.contacts))

    @property
    def leg_crouch(self):
        """Lowest CoM height over the ground the legs allow (deepest crouch) [m]."""
        return float(max(-c.reach[2][1] for c in self.contacts))

    @property
    def leg_stroke(self):
        """Vertical push stroke from the deepest crouch to full extension [m]."""
        return self.leg_extension - self.leg_crouch


def _contact(data, i):
    prefix = f"contacts[{i}]."
    name = require(data, "name", prefix)
    if not isinstance(name, str) or not name:
        raise ConfigError(prefix + "name", "expected a non-empty string")
    nominal = vector(require(data, "nominal", prefix), prefix + "nominal", 2, -2.0, 2.0)
    reach_raw = require(data, "reach", prefix)
    if not isinstance(reach_raw, (list, tuple)) or len(reach_raw) != 3:
        raise ConfigError(prefix + "reach", "expected [[x_min, x_max], [y_min, y_max], "
                          "[z_min, z_max]]")
    reach = []
    for axis, pair in zip("xyz", reach_raw):
        lo, hi = vector(pair, f"{prefix}reach.{axis}", 2, -2.0, 2.0)
        if not lo < hi:
            raise ConfigError(f"{prefix}reach.{axis}", f"min {lo} must be below max {hi}")
        reach.append((lo, hi))
    if not reach[2][1] < 0.0:
        raise ConfigError(prefix + "reach.z", "z_max must be negative (contact below the CoM)")
    for axis in range(2):
        lo, hi = reach[axis]
        if not lo <= nominal[axis] <= hi:
            raise ConfigError(prefix + "nominal", f"{'xy'[axis]}={nominal[axis]} outside the "
                              f"reach box [{lo}, {hi}]")
    kind = data.get("kind", "point")
    if kind not in CONTACT_KINDS:
        raise ConfigError(prefix + "kind", f"{short(kind)} is not one of "
                          f"{', '.join(CONTACT_KINDS)}")
    geom = data.get("geom", "")
    if not isinstance(geom, str):
        raise ConfigError(prefix + "geom", "expected the name of the contact's sphere geom")
    body = data.get("body", "" if geom else name)
    if not isinstance(body, str) or not (body or geom):
        raise ConfigError(prefix + "body", "expected the name of an MJCF body")
    return ContactConfig(name=name, nominal=nominal, reach=tuple(reach), kind=kind, body=body,
                         geom=geom)


MODEL_KEYS = ("mass", "inertia", "gravity", "wheel_torque_limit", "wheel_radius")


def _srb_from_yaml(data):
    """Mass, inertia, gravity, wheel torque and radius of a planning-only description."""
    mass = number(require(data, "mass"), "mass", 0.0, 1e4, lo_open=True)
    inertia_raw = require(data, "inertia")
    if not isinstance(inertia_raw, (list, tuple)) or len(inertia_raw) != 3:
        raise ConfigError("inertia", "expected a 3x3 matrix (list of 3 rows)")
    inertia = tuple(vector(row, f"inertia[{i}]", 3) for i, row in enumerate(inertia_raw))
    gravity = vector(require(data, "gravity"), "gravity", 3, -100.0, 100.0)
    torque = number(require(data, "wheel_torque_limit"), "wheel_torque_limit", 0.0, 1e5,
                    lo_open=True)
    radius = number(require(data, "wheel_radius"), "wheel_radius", 0.0, 2.0, lo_open=True)
    return mass, inertia, gravity, torque, radius


def _name_field(data, key, what):
    value = data.get(key, "")
    if not isinstance(value, str):
        raise ConfigError(key, f"expected the name of {what}")
    return value


def _srb_from_model(data, contacts, folder):
    """The same, computed from the model at the default stand posture, and its names.

    Returns (mass, inertia, gravity, torque, radius, contacts, RobotConfig model fields).
    """
    from dataclasses import replace

    import mujoco

    from . import mjcf, model_import

    typed = [k for k in MODEL_KEYS if k in data]
    if typed:
        raise ConfigError(typed[0], "is computed from the MJCF model; remove it from the YAML")
    raw = require(data, "model")
    if not isinstance(raw, str) or not raw:
        raise ConfigError("model", "expected the model file name (relative to the robot "
                          "folder, or a package:// URI)")
    names = {k: _name_field(data, k, w) for k, w in (
        ("base", "the floating base body"), ("floor", "the floor geom"),
        ("keyframe", "a keyframe of the model"))}
    search = model_import.package_path_field(data.get("package_path"), folder)
    loaded = model_import.load(raw, folder, floor=names["floor"], package_path=search,
                               feet=[c.body for c in contacts if not c.geom],
                               armature=model_import.armature_field(data.get("armature")))
    model = loaded.model
    base = mjcf.find_base(model, names["base"])
    mjcf.find_floor(model, loaded.floor)            # refused here, not in the simulator
    kin = mjcf.Kinematics(model, contacts, names["base"], names["keyframe"])
    contacts = tuple(replace(c, body=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY,
                                                       leg.body))
                     for c, leg in zip(contacts, kin.legs))
    sh = require(data, "stand_height")
    default = number(require(sh, "default", "stand_height."), "stand_height.default", 0.0, 5.0)
    mass, inertia = kin.stand_inertia(default)
    wheels = [leg for leg, c in zip(kin.legs, contacts) if c.rolls]
    torque = min((leg.wheel_torque for leg in wheels), default=0.0)
    radius = min((leg.radius for leg in wheels), default=1.0)
    gravity = tuple(float(v) for v in model.opt.gravity)
    fields = dict(model_path=str(loaded.path), mj_model=model, urdf_path=loaded.urdf_path,
                  base=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, base),
                  floor=loaded.floor, keyframe=names["keyframe"])
    return (mass, tuple(tuple(float(v) for v in row) for row in inertia), gravity, torque,
            radius, contacts, fields)


def robot_from_dict(data, source="", folder=None):
    """Validate a parsed robot YAML mapping and return a RobotConfig.

    With a `model` key (an MJCF or URDF file relative to `folder`, default the source's
    folder, or a package:// URI) mass, inertia, gravity and wheel data are computed from the
    model.
    """
    if not isinstance(data, dict):
        raise ConfigError("robot", "expected a YAML mapping")
    name = require(data, "name")
    if isinstance(name, (list, dict)) or name is None:
        raise ConfigError("name", f"expected the robot's name, got {short(name)}")
    name = str(name)
    contacts_raw = require(data, "contacts")
    if not isinstance(contacts_raw, list) or not contacts_raw:
        raise ConfigError("contacts", "expected a non-empty list")
    contacts = tuple(_contact(c, i) for i, c in enumerate(contacts_raw))
    names = [c.name for c in contacts]
    if len(set(names)) != len(names):
        raise ConfigError("contacts", f"duplicate contact names in {short(names)}")
    fields = {}
    if "model" in data:
        folder = Path(source).parent if folder is None else Path(folder)
        mass, inertia, gravity, torque, radius, contacts, fields = _srb_from_model(
            data, contacts, folder)
    else:
        mass, inertia, gravity, torque, radius = _srb_from_yaml(data)
    inertia_np = np.array(inertia)
    if not np.allclose(inertia_np, inertia_np.T, atol=1e-12):
        raise ConfigError("inertia", "must be symmetric")
    if np.linalg.eigvalsh(inertia_np).min() <= 0.0:
        raise ConfigError("inertia", "must be positive definite")
    if not (gravity[0] == 0.0 and gravity[1] == 0.0 and gravity[2] < 0.0):
        raise ConfigError("gravity", "expected [0, 0, -g] with g > 0 (world z up)")
    friction = number(require(data, "friction"), "friction", 0.0, 5.0, lo_open=True)
    fmax = number(require(data, "max_normal_force"), "max_normal_force", 0.0, 1e6, lo_open=True)
    spin = number(data.get("wheel_speed_limit", 30.0), "wheel_speed_limit", 0.0, 1e4,
                  lo_open=True)
    sh = require(data, "stand_height")
    stand = StandHeight(
        default=number(require(sh, "default", "stand_height."), "stand_height.default", 0.0, 5.0),
        min=number(require(sh, "min", "stand_height."), "stand_height.min", 0.0, 5.0),
        max=number(require(sh, "max", "stand_height."), "stand_height.max", 0.0, 5.0))
    if not stand.min <= stand.default <= stand.max:
        raise ConfigError("stand_height", f"need min <= default <= max, got {stand}")
    max_yaw = number(require(data, "max_yaw"), "max_yaw", 0.0, np.pi + 1e-9)
    robot = RobotConfig(name=name, mass=mass, inertia=inertia, gravity=gravity,
                        friction=friction, contacts=contacts, max_normal_force=fmax,
                        wheel_torque_limit=torque, wheel_radius=radius,
                        wheel_speed_limit=spin, stand_height=stand,
                        max_yaw=max_yaw, source=str(source), **fields)
    if stand.min < robot.leg_crouch or stand.max > robot.leg_extension:
        raise ConfigError("stand_height", f"range [{stand.min}, {stand.max}] must lie inside "
                          f"the legs' reach [{robot.leg_crouch}, {robot.leg_extension}] m")
    if fmax * len(contacts) <= mass * robot.g:
        raise ConfigError("max_normal_force", f"{fmax} N per contact cannot carry the weight "
                          f"{mass * robot.g:.1f} N")
    return robot


def load_robot(name_or_path="wheel_biped"):
    """Load a robot by name (config/robots/NAME/), a robot folder or a YAML path; validated."""
    if isinstance(name_or_path, RobotConfig):
        return name_or_path
    try:
        path = robot_path(str(name_or_path))
    except FileNotFoundError as exc:
        raise ConfigError("robot", str(exc).removeprefix("robot: ")) from None
    data = load_yaml(path, "robot")
    return robot_from_dict(data, source=Path(path))
