"""Input files are bounded: alias bombs, deep nesting and huge files are refused at once.

Every hostile file is read by the real loader (robot, planner config, sim config, plan, MJCF)
in one fresh Python process that times each refusal and tracks its peak memory (ru_maxrss),
so a loader that expands a bomb or reads a huge file whole fails here by time or memory.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from srb_jump_planner import safe_io
from srb_jump_planner.errors import ConfigError
from srb_jump_planner.resources import config_path

ROOT = Path(__file__).resolve().parents[1]
SRB_JUMP = str(Path(sys.executable).with_name("srb-jump"))
MB = 1_000_000
HUGE = 100 * MB


def billion_laughs(levels=9, fanout=10):
    """Top-level keys l0..l<levels-1>, each a list of `fanout` aliases of the one before."""
    lines = [f"l0: &l0 [{', '.join(['lol'] * fanout)}]"]
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * fanout)}]")
    return "\n".join(lines) + "\n", f"*l{levels - 1}"


def nested_mappings(levels=10, fanout=10):
    """Mappings m0..m9, each holding the one before under ten keys: 10^10 nodes expanded."""
    keys = [f"k{j}" for j in range(fanout)]
    lines = ["m0: &m0 {" + ", ".join(f"{k}: x" for k in keys) + "}"]
    for i in range(1, levels):
        lines.append(f"m{i}: &m{i} {{" + ", ".join(f"{k}: *m{i - 1}" for k in keys) + "}")
    return "\n".join(lines) + "\n", f"*m{levels - 1}"


def alias_chain(levels=60):
    """Each anchor a one-element list of the one before: small, but 61 levels deep expanded."""
    lines = ["d0: &d0 [x]"] + [f"d{i}: &d{i} [*d{i - 1}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n", f"*d{levels - 1}"


def deep_flow(levels=200_000):
    return "", "[" * levels + "]" * levels


HOSTILE = {"billion_laughs": billion_laughs, "nested_aliases": nested_mappings,
           "alias_depth": alias_chain, "deep_flow": deep_flow}


def sparse(path, size=HUGE):
    """A file of `size` bytes that takes no disk (the loaders must not read it)."""
    with open(path, "wb") as fh:
        fh.truncate(size)
    return path


def hostile_yaml(text, key, kind):
    """A shipped YAML of `kind` with the value of `key` replaced by a hostile one."""
    prefix, value = kind
    lines = [f"{key}: {value}" if line.startswith(f"{key}:") else line
             for line in text.splitlines()]
    return prefix + "\n".join(lines) + "\n"


def robot_folder(base, name, robot_yaml=None, model_xml=None):
    """A copy of the shipped wheel_biped folder with its robot.yaml or model.xml replaced."""
    folder = base / name
    shutil.copytree(config_path("robots", "wheel_biped"), folder)
    if robot_yaml is not None:
        (folder / "robot.yaml").write_text(robot_yaml)
    if model_xml is not None:
        model_xml(folder / "model.xml")
    return folder


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    """Each hostile case: its name -> (loader kind, path, file the error must name)."""
    base = tmp_path_factory.mktemp("hostile")
    robot_text = config_path("robots", "wheel_biped", "robot.yaml").read_text()
    planner_text = config_path("planner.yaml").read_text()
    out = {}
    for name, make in HOSTILE.items():
        kind = make()
        folder = robot_folder(base, f"robot_{name}", hostile_yaml(robot_text, "name", kind))
        out[f"robot_{name}"] = ("robot", folder, folder / "robot.yaml")
        planner = base / f"planner_{name}.yaml"
        planner.write_text(hostile_yaml(planner_text, "solver", kind))
        out[f"planner_{name}"] = ("planner", planner, planner)
        sim = base / f"sim_{name}.yaml"
        sim.write_text(kind[0] + f"control_dt: {kind[1]}\n")
        out[f"sim_{name}"] = ("sim", sim, sim)
    folder = robot_folder(base, "robot_huge")
    sparse(folder / "robot.yaml")
    out["robot_huge"] = ("robot", folder, folder / "robot.yaml")
    for kind in ("planner", "sim"):
        path = sparse(base / f"{kind}_huge.yaml")
        out[f"{kind}_huge"] = (kind, path, path)
    path = sparse(base / "plan_huge.json")
    out["plan_huge"] = ("plan", path, path)
    path = base / "plan_deep.json"  # 10 MB, under the size limit: the parser's depth counts
    path.write_text("[" * 10_000_000)
    out["plan_deep"] = ("plan", path, path)
    path = base / "plan_depth_60.json"  # valid JSON, nested beyond MAX_DEPTH
    path.write_text('{"format": ' + "[" * 60 + "]" * 60 + "}")
    out["plan_depth_60"] = ("plan", path, path)
    folder = robot_folder(base, "robot_huge_model", model_xml=sparse)
    out["robot_huge_model"] = ("robot", folder, folder / "model.xml")
    folder = robot_folder(base, "robot_replicate_model", model_xml=lambda p: p.write_text(
        '<mujoco model="wheel_biped"><worldbody>' + '<replicate count="100">' * 3
        + '<geom size="0.01"/>' + "</replicate>" * 3 + "</worldbody></mujoco>"))
    out["robot_replicate_model"] = ("robot", folder, folder / "model.xml")
    path = base / "hfield.xml"
    path.write_text('<mujoco><asset><hfield name="h" nrow="8000" ncol="8000" size="1 1 1 1"/>'
                    "</asset><worldbody/></mujoco>")
    out["mjcf_hfield"] = ("mjcf", path, path)
    out["yaml_dev_zero"] = ("yaml", Path("/dev/zero"), Path("/dev/zero"))
    return out


PROBE = r"""
import json, resource, sys, time
from sim_bridge.config import load_sim_config
from srb_jump_planner import mjcf, safe_io
from srb_jump_planner.plan import load_plan
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot

LOADERS = {"robot": load_robot, "planner": load_planner_config, "sim": load_sim_config,
           "plan": load_plan, "mjcf": mjcf.load_model,
           "yaml": lambda p: safe_io.load_yaml(p, "test")}
load_robot("wheel_biped")  # every module and MuJoCo loaded before the baseline
load_sim_config()


def peak():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


base = peak()
out = {}
for name, kind, path in json.loads(sys.argv[1]):
    t = time.perf_counter()
    try:
        LOADERS[kind](path)
        error = None
    except ValueError as exc:
        error = str(exc)
    out[name] = {"seconds": time.perf_counter() - t, "error": error, "growth": peak() - base}
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def refusals(cases):
    """What each loader did with each hostile file, measured in one fresh process."""
    arg = json.dumps([[name, kind, str(path)] for name, (kind, path, _) in cases.items()])
    proc = subprocess.run([sys.executable, "-c", PROBE, arg], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


CASE_NAMES = ([f"{kind}_{name}" for kind in ("robot", "planner", "sim") for name in HOSTILE]
              + ["robot_huge", "planner_huge", "sim_huge", "plan_huge", "plan_deep",
                 "plan_depth_60", "robot_huge_model", "robot_replicate_model", "mjcf_hfield",
                 "yaml_dev_zero"])


@pytest.mark.parametrize("name", CASE_NAMES)
def test_hostile_file_is_refused_fast_with_bounded_memory(refusals, cases, name):
    result = refusals[name]
    _, _, named = cases[name]
    assert result["error"] is not None, f"{name} was loaded"
    assert str(named) in result["error"], result["error"]
    assert "\n" not in result["error"] and len(result["error"]) < 400, result["error"]
    assert result["seconds"] < 1.0, result
    # Peak memory is monotonic: the growth after this case bounds every case so far.
    assert result["growth"] < 100 * MB, result


@pytest.mark.parametrize("name, words", [
    ("robot_billion_laughs", "expands to more than 50000 nodes"),
    ("planner_nested_aliases", "expands to more than 50000 nodes"),
    ("sim_alias_depth", "nests deeper than 50 levels"),
    ("robot_deep_flow", "nests deeper than 50 levels"),
    ("robot_huge", "is 100.0 MB, above the limit of 1 MB"),
    ("plan_huge", "is 100.0 MB, above the limit of 50 MB"),
    ("plan_deep", "nests JSON too deeply"),
    ("plan_depth_60", "nests JSON too deeply (more than 50 levels)"),
    ("robot_huge_model", "is 100.0 MB, above the limit of 2 MB"),
    ("robot_replicate_model", "more than 1000 copies with <replicate>"),
    ("mjcf_hfield", "<hfield> of 64000000 cells"),
    ("yaml_dev_zero", "holds more than the limit of 1 MB"),
])
def test_the_refusal_says_which_limit(refusals, name, words):
    assert words in refusals[name]["error"]


def test_cli_refuses_a_bomb_robot_in_one_line(cases):
    _, folder, named = cases["robot_billion_laughs"]
    t0 = time.perf_counter()
    out = subprocess.run([SRB_JUMP, "plan", "--robot", str(folder)], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr
    assert f"robot: '{named}' expands to more than 50000 nodes" in out.stderr
    assert time.perf_counter() - t0 < 30


def test_cli_refuses_a_bomb_planner_config(cases):
    _, path, _ = cases["planner_billion_laughs"]
    out = subprocess.run([SRB_JUMP, "plan", "--config", str(path)], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"planner config: '{path}' expands to more than" in out.stderr


def test_sim_refuses_a_huge_sim_config_before_simulating(cases):
    _, path, _ = cases["sim_huge"]
    out = subprocess.run([SRB_JUMP, "sim", "--plan", str(ROOT / "test/golden/"
                          "default_vertical_plan.json"), "--config", str(path)],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2 and out.stdout == "" and "Traceback" not in out.stderr
    assert f"sim config: '{path}' is 100.0 MB, above the limit of 1 MB" in out.stderr


def test_aliases_a_config_really_uses_still_load(tmp_path):
    from srb_jump_planner.robot import load_robot

    text = config_path("robots", "wheel_biped", "robot.yaml").read_text()
    # The x and z ranges of the reach box written once, used by both wheels.
    edits = {"reach: [[-0.08, 0.08], [0.10, 0.20], [-0.30, -0.12]]":
             "reach: [&x [-0.08, 0.08], [0.10, 0.20], &z [-0.30, -0.12]]",
             "reach: [[-0.08, 0.08], [-0.20, -0.10], [-0.30, -0.12]]":
             "reach: [*x, [-0.20, -0.10], *z]"}
    for old, new in edits.items():
        assert old in text
        text = text.replace(old, new)
    robot = load_robot(robot_folder(tmp_path, "aliased", text))
    assert robot.contacts == load_robot("wheel_biped").contacts
    data = safe_io.parse_yaml("base: &b {x: 1, y: 2}\nother: {<<: *b, y: 3}\n", "test", "p")
    assert data == {"base": {"x": 1, "y": 2}, "other": {"x": 1, "y": 3}}


@pytest.mark.parametrize("text, words", [
    ("a: &a [1, *a]\n", "has an alias *a inside the node it names at line 1"),
    ("a: [1, 2\n", "is not valid YAML at line 2"),
    ("a: *nope\n", "is not valid YAML at line 1 (found undefined alias 'nope')"),
    ("a: " + "9" * 5000 + "\n", "has a value that cannot be read"),
    ("- a\n---\n- b\n", "expected a single document"),
])
def test_bad_yaml_is_one_line_naming_the_file(tmp_path, text, words):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        safe_io.load_yaml(path, "robot")
    message = str(err.value)
    assert message.startswith(f"robot: '{path}' ") and words in message, message
    assert "\n" not in message


def test_the_shipped_files_load_unchanged():
    for path in (config_path("planner.yaml"), config_path("sim.yaml"),
                 config_path("robots", "wheel_biped", "robot.yaml"),
                 config_path("robots", "quadruped", "robot.yaml")):
        assert safe_io.load_yaml(path, "test") == yaml.safe_load(path.read_text())
    for robot in ("wheel_biped", "quadruped"):
        safe_io.check_mjcf(config_path("robots", robot, "model.xml"))


def test_error_messages_cut_unbounded_values():
    from srb_jump_planner._validate import choice, integer, number, vector
    from srb_jump_planner.robot import robot_from_dict

    big = list(range(1_000_000))
    for call in (lambda: number(big, "f"), lambda: vector(big, "f", 3),
                 lambda: choice(big, "f", ("a", "b")), lambda: integer("x" * 10**6, "f", 0, 1),
                 lambda: number(10**400, "f", 0, 1),
                 lambda: robot_from_dict({"name": big, "contacts": []})):
        with pytest.raises(ConfigError) as err:
            call()
        assert len(str(err.value)) < 200, str(err.value)[:300]
    assert safe_io.short("x" * 1000).endswith("...") and len(safe_io.short("x" * 1000)) == 80


def test_the_biggest_plan_of_a_large_robot_still_loads(tmp_path):
    """2000 knot times (plan.MAX_POINTS), 48 contacts, 3-hinge legs (144 joints), as saved."""
    import numpy as np

    from srb_jump_planner.plan import FORMAT, MAX_FILE_BYTES, MAX_POINTS, load_plan

    data = json.loads((ROOT / "test/golden/default_vertical_plan.json").read_text())
    n, c = MAX_POINTS - 1, 48
    rng = np.random.default_rng(0)

    def rand(*shape):
        return (rng.standard_normal(shape) * 10).tolist()  # ~19 characters per number

    data["robot"]["contact_names"] = [f"contact_{i:02d}" for i in range(c)]
    data["robot"]["contact_kinds"] = ["point"] * c
    data["t"] = np.linspace(0.0, 4.0, n + 1).tolist()
    for key in ("position", "euler", "velocity", "omega"):
        data[key] = rand(n + 1, 3)
    for key in ("acceleration", "omega_dot"):
        data[key] = rand(n, 3)
    data["forces"], data["foot_positions"] = rand(n, c, 3), rand(n, c, 3)
    data["in_contact"] = np.ones((n, c), bool).tolist()
    data["phase_index"] = [0] * n
    j = 3 * c
    data["format"] = FORMAT
    data["joints"] = {"names": [f"contact_{i // 3:02d}_joint_{i % 3}" for i in range(j)],
                      "position": rand(n + 1, j), "velocity": rand(n + 1, j),
                      "effort": rand(n + 1, j), "source": "ik", "max_contact_error": 1e-12}
    path = tmp_path / "big.json"
    path.write_text(json.dumps(data, indent=1) + "\n")
    assert 35 * MB < os.path.getsize(path) < MAX_FILE_BYTES
    plan = load_plan(path)
    assert plan.forces.shape == (n, c, 3) and plan.joints.effort.shape == (n + 1, j)


def test_mjcf_includes_are_bounded_too(tmp_path):
    sparse(tmp_path / "part.xml", 3 * MB)
    (tmp_path / "main.xml").write_text('<mujoco><include file="part.xml"/></mujoco>')
    with pytest.raises(ConfigError, match=r"part.xml' is 3.0 MB, above the limit of 2 MB"):
        safe_io.check_mjcf(tmp_path / "main.xml")
    # A comment does not count; sequential replicates add up, nested ones multiply.
    (tmp_path / "ok.xml").write_text('<mujoco><!-- <replicate count="9999"> --><worldbody>'
                                     '<replicate count="20"><replicate count="20"><geom/>'
                                     '</replicate></replicate></worldbody></mujoco>')
    safe_io.check_mjcf(tmp_path / "ok.xml")
    (tmp_path / "many.xml").write_text('<mujoco><worldbody>' + '<replicate count="400">'
                                       '<geom/></replicate>' * 3 + '</worldbody></mujoco>')
    with pytest.raises(ConfigError, match="more than 1000 copies"):
        safe_io.check_mjcf(tmp_path / "many.xml")
