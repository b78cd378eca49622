"""A robot the product has never seen, built in a temporary folder, plans and jumps.

The folder is the shipped quadruped with 20 % longer legs and 30 % more mass (and motors 30 %
stronger): a new MJCF and robot.yaml, nothing else. No product file names this robot.
"""

import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from sim_bridge.runner import run_jump
from sim_bridge.simulation import Simulation
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.resources import config_path
from srb_jump_planner.robot import load_robot

NAME = "long_heavy_quadruped"
LEG, MASS = 1.2, 1.3


def _scale(text, factor):
    return " ".join(f"{float(v) * factor:.6g}" for v in text.split())


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    src = config_path("robots", "quadruped")
    dst = tmp_path_factory.mktemp("robots") / NAME
    shutil.copytree(src, dst)
    tree = ET.parse(dst / "model.xml")
    root = tree.getroot()
    root.set("model", NAME)
    for body in root.iter("body"):
        name = body.get("name", "")
        if name.endswith(("_shank", "_foot")):
            body.set("pos", _scale(body.get("pos"), LEG))
    for geom in root.iter("geom"):
        if geom.get("type") == "capsule":
            geom.set("fromto", _scale(geom.get("fromto"), LEG))
    for inertial in root.iter("inertial"):
        inertial.set("mass", _scale(inertial.get("mass"), MASS))
        for key in ("diaginertia", "fullinertia"):
            if inertial.get(key):
                inertial.set(key, _scale(inertial.get(key), MASS))
    for motor in root.find("actuator").iter("motor"):
        motor.set("ctrlrange", _scale(motor.get("ctrlrange"), MASS))
    tree.write(dst / "model.xml")
    raw = yaml.safe_load((dst / "robot.yaml").read_text())
    raw["name"] = NAME
    raw["max_normal_force"] *= MASS
    for contact in raw["contacts"]:
        contact["reach"][2] = [z * LEG for z in contact["reach"][2]]
    raw["stand_height"] = {k: round(v * LEG, 3) for k, v in raw["stand_height"].items()}
    (dst / "robot.yaml").write_text(yaml.safe_dump(raw))
    return dst


def test_no_product_file_names_the_robot():
    root = config_path("robots").parents[1]
    for path in root.rglob("*"):
        if path.is_file() and path.suffix in (".py", ".yaml", ".xml", ".md", ".txt") \
                and ".venv" not in path.parts and "test" not in path.parts:
            assert NAME not in path.read_text(errors="ignore"), path


def test_the_description_is_computed_from_the_new_model(folder):
    robot = load_robot(str(folder))
    shipped = load_robot("quadruped")
    assert robot.name == NAME
    assert robot.mass == pytest.approx(MASS * shipped.mass, rel=1e-6)
    # heavier and with longer legs: more inertia about the pitch axis
    assert robot.inertia_matrix[1, 1] > MASS * shipped.inertia_matrix[1, 1]
    sim = Simulation(robot=str(folder))
    assert sim.rm.total_mass == pytest.approx(robot.mass)
    sim.step_for(1.0)
    com, _ = sim.com_state()
    assert com[2] - sim.contact_points()[:, 2].mean() == pytest.approx(
        robot.stand_height.default, abs=0.005)


def test_it_plans_and_jumps(folder):
    robot = load_robot(str(folder))
    planner = JumpPlanner(robot, load_planner_config())
    plan = planner.solve(planner.create_spec(height=0.12))
    assert plan.robot_name == NAME and plan.robot.mass == pytest.approx(robot.mass)
    result = run_jump(plan, keep_log=False, robot=str(folder), settle_time=0.5)
    assert result.success, result.failed
    assert abs(result.apex_error_rel) < 0.10
    assert result.max_abs_pitch < np.radians(10.0)
