"""Robot description: loaded frozen and validated; errors name the field."""

import copy

import numpy as np
import pytest
import yaml

from srb_jump_planner.errors import ConfigError
from srb_jump_planner.resources import robot_path
from srb_jump_planner.robot import load_robot, robot_from_dict


@pytest.fixture(scope="module")
def raw():
    """The wheel biped as a planning-only description (mass and inertia typed, no model)."""
    with open(robot_path("wheel_biped"), encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    data.pop("model")
    data.update(mass=12.0, inertia=[[0.12, 0, 0], [0, 0.08, 0], [0, 0, 0.11]],
                gravity=[0.0, 0.0, -9.81], wheel_torque_limit=5.0, wheel_radius=0.06)
    return data


def test_default_robot_values():
    r = load_robot()
    assert r.name == "wheel_biped" and r.mass == 12.0
    assert r.contact_names == ("left_wheel", "right_wheel")
    # computed from the MJCF at the default stand (the model was built for these values)
    np.testing.assert_allclose(r.inertia_matrix, np.diag([0.12, 0.08, 0.11]), atol=1e-5)
    assert r.g == pytest.approx(9.81)
    assert r.max_rolling_force == pytest.approx(5.0 / 0.06)
    assert r.leg_extension == pytest.approx(0.30) and r.leg_crouch == pytest.approx(0.12)
    assert r.stand_height.min <= r.stand_height.default <= r.stand_height.max


def test_robot_is_frozen():
    r = load_robot()
    with pytest.raises(AttributeError):
        r.mass = 10.0


def test_load_by_path(tmp_path, raw):
    path = tmp_path / "quad.yaml"
    quad = copy.deepcopy(raw)
    quad["name"] = "quad"
    quad["contacts"] = [dict(raw["contacts"][0], name=f"foot{i}") for i in range(4)]
    path.write_text(yaml.safe_dump(quad))
    r = load_robot(str(path))
    assert r.n_contacts == 4 and r.name == "quad"


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.update(mass=-1.0), "mass"),
    (lambda d: d.pop("mass"), "mass"),
    (lambda d: d.update(inertia=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "inertia"),
    (lambda d: d.update(inertia=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), "inertia"),
    (lambda d: d.update(gravity=[0, 0, 9.81]), "gravity"),
    (lambda d: d.update(friction=0.0), "friction"),
    (lambda d: d["contacts"][0].update(reach=[[0.1, -0.1], [0, 1], [-0.3, -0.1]]),
     "contacts[0].reach.x"),
    (lambda d: d["contacts"][1].update(nominal=[0.5, -0.15]), "contacts[1].nominal"),
    (lambda d: d["stand_height"].update(max=0.5), "stand_height"),
    (lambda d: d["stand_height"].update(default=0.3), "stand_height"),
    (lambda d: d.update(max_normal_force=50.0), "max_normal_force"),
    (lambda d: d.update(max_yaw=4.0), "max_yaw"),
])
def test_invalid_robot_names_field(raw, mutate, field):
    data = copy.deepcopy(raw)
    mutate(data)
    with pytest.raises(ConfigError) as err:
        robot_from_dict(data)
    assert err.value.field == field
    assert str(err.value).startswith(field + ":")


def test_unknown_robot_name():
    with pytest.raises(ConfigError, match="robot: unknown robot 'nope'.*wheel_biped"):
        load_robot("nope")
