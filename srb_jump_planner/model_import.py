"""Robot models as the ecosystem ships them, compiled into one MuJoCo model.

`load(model, folder)` reads the robot YAML's `model:` (a file relative to the robot folder, an
absolute path or a `package://PKG/path` URI) and returns the compiled model with what the
loader added to it. No ROS here; MuJoCo is imported when a model is read.

- **MJCF** (`model.xml`; or a scene that includes the robot, such as MuJoCo Menagerie's
  `scene.xml`): compiled as it is. A model whose world has no plane (a robot file without its
  scene, such as Menagerie's `go2.xml`) gets a floor plane, `floor`, and the loader says so.
- **URDF** (`*.urdf`), through MuJoCo's URDF import, with the additions MuJoCo needs:
  - mesh URIs resolved: `package://PKG/...` through the package search path (below),
    `file://` and relative names against the URDF's folder;
  - meshes MuJoCo cannot read (anything but STL, OBJ and MSH: Collada `.dae` above all) are
    dropped; a link's collision geometry is then what is drawn (collision geoms are in
    group 0, visible by default);
  - links joined by fixed joints are kept as bodies (`fusestatic="false"`), so a foot link
    stays a body the YAML can name, and the visuals that MuJoCo can read are kept;
  - the root link gets a free joint (the floating base);
  - every revolute, continuous or prismatic joint with an effort limit gets a motor whose
    ctrlrange is +-effort [N m];
  - collisions between the robot's own links switched off (a URDF has no collision filter,
    and its link meshes overlap at the joints): the robot's geoms get conaffinity 0, so they
    collide with the floor (contype and conaffinity 1) only;
  - a floor plane, `floor`;
  - the joints' armature (reflected rotor inertia [kg m^2], which URDF cannot carry) from
    the YAML's `armature` (joint name or fnmatch pattern -> value, first match wins); without
    it the legs are lighter than the motors make them (the quadruped's twin then overshoots
    its apex by 13 %);
  - a contact body (`body:` in the YAML) whose one collision geometry is a mesh, not a sphere
    (URDF feet often are), gets a sphere instead: centred in the mesh's bounding box, its
    radius the box's largest half-size.
  Each addition is printed once on stderr (`srb_jump_planner: ...`).

Package search path (`package://PKG/rest` resolves to `<dir>/PKG/rest` in the first `dir`
holding a folder PKG): the robot YAML's `package_path` (folders relative to the robot
folder), then `$SRB_JUMP_PACKAGE_PATH` (colon separated), then `<prefix>/share` of every
`$AMENT_PREFIX_PATH` entry (the ament index, as a ROS install lays packages out), then
`<site-packages>/cmeel.prefix/share` (where pip wheels built with cmeel, such as
example-robot-data, install their packages).
"""

import os
import site
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .safe_io import MAX_MJCF_BYTES, check_mjcf, read_bounded, short

PACKAGE_PATH_ENV = "SRB_JUMP_PACKAGE_PATH"
FLOOR = "floor"
READABLE_MESHES = (".stl", ".obj", ".msh")
_SAID = set()


@dataclass(frozen=True)
class LoadedModel:
    """A compiled robot model and what the loader did to it."""

    model: object           # mujoco.MjModel
    path: Path              # the file read (MJCF or URDF)
    urdf_path: str          # the URDF it was imported from ("" for an MJCF)
    floor: str              # the floor geom's name ("" when the floor geom has no name)
    notes: tuple            # the additions, one line each


def say(message):
    """A line on stderr, once per process and message."""
    if message not in _SAID:
        _SAID.add(message)
        print(f"srb_jump_planner: {message}", file=sys.stderr, flush=True)


# ---- package:// ------------------------------------------------------------------------

def package_path_field(value, folder):
    """The robot YAML's `package_path` (folders relative to the robot folder), absolute."""
    if value is None:
        return ()
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not all(isinstance(v, str) and v for v in items):
        raise ConfigError("package_path", "expected a folder or a list of folders that hold "
                          "packages (relative to the robot folder)")
    return tuple((Path(folder) / v).resolve() for v in items)


def package_dirs(extra=()):
    """The folders searched for `package://PKG`, in order (see the module docstring)."""
    dirs = list(extra)
    dirs += [Path(p) for p in os.environ.get(PACKAGE_PATH_ENV, "").split(os.pathsep) if p]
    dirs += [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(
        os.pathsep) if p]
    sites = [*site.getsitepackages(), site.getusersitepackages(), *sys.path]
    dirs += [Path(p) / "cmeel.prefix" / "share" for p in sites if p]
    seen, out = set(), []
    for d in dirs:
        if str(d) not in seen:
            seen.add(str(d))
            out.append(d)
    return out


def resolve_uri(uri, base, extra=(), field="model"):
    """The file a URI names: `package://PKG/rest`, `file://path`, absolute or under `base`.

    ConfigError(field) names the package and where it was looked for.
    """
    if uri.startswith("package://"):
        pkg, _, rest = uri[len("package://"):].partition("/")
        dirs = package_dirs(extra)
        for d in dirs:
            if (d / pkg).is_dir():
                return d / pkg / rest
        where = ", ".join(str(d) for d in dirs if d.is_dir()) or "no existing folder"
        raise ConfigError(field, f"package '{pkg}' of {short(uri)} is not installed: not found "
                          f"in {where} (robot.yaml `package_path`, ${PACKAGE_PATH_ENV}, "
                          f"$AMENT_PREFIX_PATH/share, <site-packages>/cmeel.prefix/share)")
    if uri.startswith("file://"):
        uri = uri[len("file://"):]
    path = Path(uri)
    return path if path.is_absolute() else Path(base) / path


# ---- the two formats ----------------------------------------------------------------------

def armature_field(value):
    """The robot YAML's `armature` mapping {joint name or pattern: kg m^2}, checked."""
    if value is None:
        return {}
    if not isinstance(value, dict) or not value:
        raise ConfigError("armature", "expected a mapping of joint names (or patterns such as "
                          "'*_knee') to the reflected rotor inertia [kg m^2]")
    out = {}
    for key, v in value.items():
        if not isinstance(key, str) or isinstance(v, bool) or not isinstance(v, (int, float)) \
                or not 0.0 <= v <= 10.0:
            raise ConfigError(f"armature.{str(key)[:80]}", f"{short(v)} is not an inertia in "
                              f"[0, 10] kg m^2")
        out[key] = float(v)
    return out


def load(model, folder, floor="", package_path=(), feet=(), armature=None):
    """Compile the robot YAML's `model` (see the module docstring); ConfigError("model", ...).

    floor: the YAML's floor geom name ("" finds the world's plane, or adds one). feet: the
    bodies the YAML names as contacts (a URDF's mesh feet become spheres). armature:
    {joint or pattern: kg m^2} for a URDF (`armature_field`); refused for an MJCF, which sets
    its joints' armature itself.
    """
    path = resolve_uri(model, folder, package_path).resolve()
    if not path.is_file():
        raise ConfigError("model", f"no such model file '{path}'")
    if path.suffix.lower() == ".urdf":
        spec, notes = _urdf_spec(path, package_path)
        _armature(spec, armature or {}, notes)
        urdf = str(path)
    else:
        if armature:
            raise ConfigError("armature", "applies to URDF models only: an MJCF model sets "
                              "<joint armature=...> itself")
        check_mjcf(path, "model")
        spec, notes, urdf = _spec(lambda m: m.MjSpec.from_file(str(path)), path), [], ""
    floor_name = _floor(spec, floor, path, notes)
    compiled = _compile(spec, path)
    if urdf and _round_feet(spec, compiled, feet, notes):
        compiled = _compile(spec, path)
    for line in notes:
        say(f"{path.name}: {line}")
    return LoadedModel(model=compiled, path=path, urdf_path=urdf, floor=floor_name,
                       notes=tuple(notes))


def _armature(spec, table, notes):
    """Set each hinge's armature from the first pattern of `table` that matches its name."""
    import fnmatch
    if not table:
        return
    used, done = set(), []
    for joint in spec.joints:
        for pattern, value in table.items():
            if fnmatch.fnmatchcase(joint.name, pattern):
                joint.armature = value
                used.add(pattern)
                done.append(joint.name)
                break
    unused = [p for p in table if p not in used]
    if unused:
        raise ConfigError(f"armature.{unused[0][:80]}", "matches no joint of the model")
    notes.append(f"armature of {len(done)} joints from robot.yaml `armature`")


def _compile(spec, path):
    try:
        return spec.compile()
    except ValueError as exc:
        raise ConfigError("model", f"'{path.name}' does not compile: {exc}") from None


def _round_feet(spec, model, feet, notes):
    """Replace the one colliding mesh of each foot body without a sphere by a sphere."""
    import mujoco
    changed = []
    for name in feet:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if b < 0:
            continue                    # mjcf.find_legs names the contact
        ids = [g for g in range(model.ngeom) if model.geom_bodyid[g] == b
               and (model.geom_contype[g] or model.geom_conaffinity[g])]
        owned = [g for g in spec.body(name).geoms if g.contype or g.conaffinity]
        if len(ids) != 1 or len(owned) != 1 or \
                model.geom_type[ids[0]] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        g = ids[0]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        centre = model.geom_pos[g] + rot.reshape(3, 3) @ model.geom_aabb[g, :3]
        radius = float(np.max(model.geom_aabb[g, 3:]))
        geom = owned[0]
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [radius, 0.0, 0.0]
        geom.pos = centre
        geom.quat = [1.0, 0.0, 0.0, 0.0]
        geom.meshname = ""
        changed.append(f"{name} (r = {radius * 1e3:.1f} mm)")
    if changed:
        notes.append(f"the foot meshes of {', '.join(changed)} replaced by spheres "
                     f"(centred in each mesh's bounding box, radius its largest half-size)")
    return bool(changed)


def _spec(make, path):
    import mujoco
    try:
        return make(mujoco)
    except ValueError as exc:
        raise ConfigError("model", f"'{path.name}' does not compile: {exc}") from None


def _floor(spec, name, path, notes):
    """The floor's name: the YAML's, the world's one plane, or a plane added here."""
    import mujoco
    if name:
        return name
    planes = [g for g in spec.worldbody.geoms if g.type == mujoco.mjtGeom.mjGEOM_PLANE]
    if planes:
        return planes[0].name if len(planes) == 1 else ""   # several: mjcf.find_floor refuses
    taken = {g.name for g in spec.geoms}
    floor = FLOOR if FLOOR not in taken else "srb_jump_floor"
    # A checkered plane and a light from above, as Menagerie's scenes have them.
    look = "srb_jump_floor"
    spec.add_texture(name=look, type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.2, 0.3, 0.4],
                     rgb2=[0.1, 0.2, 0.3], width=300, height=300)
    material = spec.add_material(name=look, texrepeat=[5, 5], texuniform=True)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = look
    spec.worldbody.add_light(pos=[0, 0, 1.5], dir=[0, 0, -1],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    spec.worldbody.add_geom(name=floor, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            material=look)
    notes.append(f"no floor in the model: added the plane '{floor}' at z = 0")
    return floor


def _urdf_spec(path, package_path):
    """A MuJoCo spec of a URDF file, with the additions MuJoCo needs."""
    import mujoco
    text = read_bounded(path, MAX_MJCF_BYTES, "model").decode("utf-8", "replace")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ConfigError("model", f"'{path.name}' is not XML: {exc}") from None
    if root.tag != "robot":
        raise ConfigError("model", f"'{path.name}' is not a URDF (root <{root.tag}>)")
    notes = []
    dropped = {"visual": 0, "collision": 0}
    kinds = set()
    for link in root.iter("link"):
        for kind in ("visual", "collision"):
            for element in list(link.findall(kind)):
                mesh = element.find("geometry/mesh")
                if mesh is None:
                    continue
                uri = mesh.get("filename", "")
                file = resolve_uri(uri, path.parent, package_path)
                if file.suffix.lower() not in READABLE_MESHES:
                    link.remove(element)
                    dropped[kind] += 1
                    kinds.add(file.suffix.lower() or "(none)")
                    continue
                if not file.is_file():
                    raise ConfigError("model", f"'{path.name}': link '{link.get('name')}' "
                                      f"names the mesh {short(uri)}, not found at '{file}'")
                mesh.set("filename", str(file.resolve()))
    if dropped["visual"]:
        notes.append(f"dropped {dropped['visual']} visual meshes MuJoCo cannot read "
                     f"({', '.join(sorted(kinds))}); the collision geometry is drawn instead")
    if dropped["collision"]:
        notes.append(f"dropped {dropped['collision']} collision meshes MuJoCo cannot read "
                     f"({', '.join(sorted(kinds))}): those links do not collide")
    efforts = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "continuous", "prismatic") and limit is not None:
            try:
                effort = float(limit.get("effort", "0"))
            except ValueError:
                effort = 0.0
            if effort > 0.0:
                efforts[joint.get("name")] = effort
    extension = root.find("mujoco")
    if extension is None:
        extension = ET.SubElement(root, "mujoco")
    compiler = extension.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(extension, "compiler")
    compiler.attrib.update(strippath="false", fusestatic="false", discardvisual="false")
    xml = ET.tostring(root, encoding="unicode")
    spec = _spec(lambda m: m.MjSpec.from_string(xml), path)
    body = spec.worldbody.first_body()
    if body is None:
        raise ConfigError("model", f"'{path.name}' has no links")
    if not body.joints:
        body.add_freejoint()
        notes.append(f"free joint added to the root link '{body.name}' (the floating base)")
    own = 0
    for geom in spec.geoms:
        if geom.conaffinity:
            geom.conaffinity = 0
            own += 1
    if own:
        notes.append(f"self-collision off: the {own} collision geoms collide with the floor "
                     f"only (conaffinity 0)")
    names = {j.name for j in spec.joints}
    missing = [n for n in efforts if n not in names]
    if missing:
        raise ConfigError("model", f"'{path.name}': joints {', '.join(missing)} were not "
                          f"imported")
    taken = {a.target for a in spec.actuators}
    added = 0
    for name, effort in efforts.items():
        if name in taken:
            continue
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          ctrlrange=[-effort, effort])
        added += 1
    if added:
        notes.append(f"{added} motors added, ctrlrange +-effort of each joint's URDF limit")
    return spec, notes
