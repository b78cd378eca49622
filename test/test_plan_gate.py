"""The plan gate: valid plans pass, bad ones are refused with the field and the bound.

Floors: 1000 fuzzed plans given to the simulator (bad numbers, sizes, robots,
phases, forces, positions, dynamics) are all refused, none is armed, the robot keeps balancing
between them, and a valid plan afterwards jumps; the same with 100 fuzzed JumpTrajectory
messages published to a running sim_node. Every plan of the real planner across the envelope
passes (no false rejections), also after the trip through a message.
"""

import functools
import json
import math
import time

import numpy as np
import pytest
from reference_plan import reference_plan
from test_planner_support import plan as planner_plan
from test_planner_support import seed_residuals as reference_residuals

from sim_bridge.config import load_sim_config
from sim_bridge.plan_gate import PlanRejected, seed_residuals
from sim_bridge.simulation import Mode, Simulation
from srb_jump_planner.plan import load_plan

# The envelope of the README and bench/envelope.py: forward x height at stand 0.18, turns,
# lateral and backward jumps, other stand heights.
ENVELOPE = [(("height", h), ("forward", f)) for f in (0.0, 0.1, 0.2, 0.3)
            for h in (0.08, 0.12, 0.16, 0.20)] + [
    (("height", 0.10), ("yaw", 1.57)), (("height", 0.10), ("yaw", -1.57)),
    (("height", 0.10), ("yaw", 3.14)), (("height", 0.10), ("forward", 0.1), ("yaw", 0.8)),
    (("height", 0.08), ("lateral", 0.10)), (("height", 0.08), ("lateral", -0.15)),
    (("height", 0.08), ("forward", -0.2)), (("height", 0.10), ("forward", -0.3)),
    (("height", 0.10), ("stand_height", 0.16)), (("height", 0.15), ("stand_height", 0.16)),
    (("height", 0.10), ("stand_height", 0.20)),
    (("height", 0.08), ("forward", 0.2), ("stand_height", 0.20)),
]
VERTICAL = (("height", 0.10),)
FORWARD = (("height", 0.08), ("forward", 0.20))
TURN = (("height", 0.10), ("yaw", 1.57))


@functools.lru_cache(maxsize=None)
def _plan_json(request):
    return json.dumps(planner_plan(request).to_dict())


def plan_dict(request=VERTICAL):
    """A fresh dict of the real planner's plan for `request` (solved once per session)."""
    return json.loads(_plan_json(request))


@pytest.fixture(scope="module")
def sim():
    return Simulation()


def _label(request):
    return ",".join(f"{k}={v}" for k, v in request)


# ---- no false rejections ----------------------------------------------------------------

@pytest.mark.parametrize("request_", ENVELOPE, ids=_label)
def test_planner_plans_across_the_envelope_pass(sim, request_):
    from srb_jump_ros.msg_convert import msg_to_plan, plan_to_msg

    d = plan_dict(request_)
    data = sim.gate.check(d)  # its time: bench/gate_bench.py
    assert data.plan_id == d["plan_id"]
    # the same plan as sim_node receives it
    sim.gate.check(msg_to_plan(plan_to_msg(d)))


def test_reference_golden_and_file_plans_pass(sim, tmp_path):
    from pathlib import Path

    golden = Path(__file__).with_name("golden") / "default_vertical_plan.json"
    sim.gate.check(str(golden))
    sim.gate.check(reference_plan(0.10))
    sim.gate.check(reference_plan(0.10, forward=0.05))  # the plan test_bag jumps
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan_dict(FORWARD)))
    assert sim.gate.check(str(path)).plan_id == plan_dict(FORWARD)["plan_id"]


def test_gate_residuals_agree_with_the_independent_reference():
    rng = np.random.default_rng(4)
    for request in (VERTICAL, TURN, FORWARD):
        d = plan_dict(request)
        # a plan that does not satisfy its dynamics, so that every residual is non-zero
        for key in ("position", "euler", "velocity", "omega", "acceleration", "omega_dot",
                    "forces", "foot_positions"):
            arr = np.asarray(d[key], float)
            d[key] = (arr + rng.normal(0, 0.01, arr.shape)).tolist()
        plan = load_plan(d)
        inertia, mass = np.asarray(d["robot"]["inertia"]), d["robot"]["mass"]
        mine = seed_residuals(plan)
        ref = reference_residuals(plan, inertia, mass)
        for eq, value in ref.items():
            assert value > 1e-4
            assert np.abs(mine[eq]).max() == pytest.approx(value, rel=1e-9), eq


# ---- each check names the field and the bound ---------------------------------------------

def _stance(d):
    return [k for k, p in enumerate(d["phase_index"]) if p != 1]


def _flight(d):
    return [k for k, p in enumerate(d["phase_index"]) if p == 1]


def _set_force(d, k, i, axis, value):
    d["forces"][k][i][axis] = value


CASES = {
    "huge force": (lambda d: _set_force(d, 3, 0, 2, 1e12), "max_normal_force 150 N"),
    "pulling contact": (lambda d: _set_force(d, 3, 1, 2, -20.0), "can only push"),
    "friction": (lambda d: _set_force(d, 3, 0, 1, 80.0), "friction pyramid"),
    "wheel torque": (lambda d: (_set_force(d, 3, 0, 0, 95.0), _set_force(d, 3, 0, 2, 140.0)),
                     "wheel_torque_limit / wheel_radius 83.33 N"),
    "force in flight": (lambda d: _set_force(d, _flight(d)[2], 0, 2, 50.0), "in flight"),
    "com far away": (lambda d: [p.__setitem__(0, p[0] + 50.0) for p in d["position"][1:]],
                     "max_com_distance"),
    "com underground": (lambda d: d["position"][20].__setitem__(2, -0.5), "com_height"),
    "foot out of reach": (lambda d: d["foot_positions"][2][0].__setitem__(0, 0.3),
                          "reach -0.08..0.08 m"),
    "foot in the air": (lambda d: d["foot_positions"][2][1].__setitem__(2, 0.1),
                        "on the ground"),
    "feet moved in flight": (lambda d: [d["foot_positions"][k][0].__setitem__(0, 1.5)
                                        for k in _flight(d)[:-1]], r"moves 1\.\d+ m in flight"),
    "flight feet off the touchdown": (lambda d: [d["foot_positions"][k][1].__setitem__(0, 0.6)
                                                 for k in _flight(d)],
                                      r"foot_positions\[\d+\]\[1\].* in flight"),
    "wheel slides sideways": (lambda d: d["foot_positions"][4][1].__setitem__(1, -0.16),
                              "sideways"),
    "nan mass": (lambda d: d["robot"].update(mass=float("nan")), "robot.mass is nan"),
    "heavier robot": (lambda d: d["robot"].update(mass=14.0), "robot.mass 14 kg"),
    "nan inertia": (lambda d: d["robot"]["inertia"][1].__setitem__(1, float("nan")),
                    r"robot.inertia\[1\]\[1\]"),
    "other inertia": (lambda d: d["robot"]["inertia"][2].__setitem__(2, 0.3),
                      "inertia_tolerance"),
    "slippery plan": (lambda d: d["robot"].update(friction=1.5), "robot.friction 1.5"),
    "gravity up": (lambda d: d.update(gravity=[0.0, 0.0, 9.81]), "gravity"),
    "flight in contact": (lambda d: d["in_contact"][_flight(d)[0]].__setitem__(0, True),
                          "no contact in flight"),
    "stance without contact": (lambda d: d["in_contact"][1].__setitem__(1, False),
                               "every contact in stance"),
    "phase order": (lambda d: d["phase_index"].__setitem__(0, 2), "phase_index must run"),
    "phase times": (lambda d: d["phases"][1].update(t_end=d["phases"][1]["t_end"] + 0.05),
                    "flight.t_end"),
    "flight step": (lambda d: d.update(dt=d["dt"] * 3), "flight phase's step"),
    "too many points": (lambda d: d.update(t=list(range(100_001))), "plan_gate.max_points"),
    "long plan id": (lambda d: d.update(plan_id="x" * 10_000), "plan_id has 10000 characters"),
    "other robot": (lambda d: d["robot"].update(name="quadruped"), "robot.name is 'quadruped'"),
    "contact names a number": (lambda d: d["robot"].update(contact_names=7),
                               "robot.contact_names"),
    "swapped contacts": (lambda d: d["robot"]["contact_names"].reverse(), "contact_names"),
    "string force": (lambda d: _set_force(d, 3, 0, 2, "100"), "'forces' holds"),
    "bool mass": (lambda d: d["robot"].update(mass=True), "robot.mass is a bool"),
    "tilted plan": (lambda d: d["euler"][10].__setitem__(1, 0.6), "max_tilt"),
    "not at rest at the end": (lambda d: d["velocity"][-1].__setitem__(0, 0.5), "end at rest"),
    "moved start": (lambda d: d.update(stand_height=d["stand_height"] + 0.02),
                    "start at"),
    "dynamics": (lambda d: d["acceleration"][5].__setitem__(2, d["acceleration"][5][2] + 0.1),
                 "eq1 residual"),
    "spin without torque": (lambda d: d["omega_dot"][5].__setitem__(2, 5.0), "eq2 residual"),
    "position jump": (lambda d: d["position"][30].__setitem__(0, d["position"][30][0] + 0.01),
                      "eq6 residual"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_each_bad_plan_is_refused_naming_field_and_bound(sim, case):
    mutate, words = CASES[case]
    d = plan_dict(FORWARD)
    mutate(d)
    before = sim.gate.rejected
    with pytest.raises(PlanRejected, match=words) as info:
        sim.arm(d)
    assert sim.mode == Mode.STANDING and sim.plan is None
    assert sim.gate.rejected == before + 1
    assert sim.gate.last_rejection == str(info.value) and len(str(info.value)) <= 420
    assert "nan nan" not in str(info.value) and len(sim.gate.last_rejected_plan_id) <= 200


def test_a_refused_plan_keeps_the_armed_one():
    sim = Simulation()
    good = plan_dict(VERTICAL)
    sim.arm(good)
    bad = plan_dict(VERTICAL)
    bad["forces"][2][0][2] = 1e12
    bad["plan_id"] = "bad"
    with pytest.raises(PlanRejected):
        sim.arm(bad)
    assert sim.mode == Mode.ARMED and sim.plan.plan_id == good["plan_id"]
    assert sim.gate.last_rejected_plan_id == "bad"


def test_message_size_is_checked_before_conversion(sim):
    with pytest.raises(PlanRejected, match="points has 100000 entries, above the limit of 2000"):
        sim.gate.check_message_size("big", 100_000, lambda: pytest.fail("sized a huge plan"))
    with pytest.raises(PlanRejected, match="3000000 bytes, above the limit of 2000000"):
        sim.gate.check_message_size("fat", 51, 3_000_000)
    sim.gate.check_message_size("ok", 51, 16_000)


# ---- the fuzz floor ------------------------------------------------------------------------

def _knot(rng, d, kinds=(0, 1, 2)):
    ks = [k for k, p in enumerate(d["phase_index"]) if p in kinds]
    return int(rng.choice(ks))


def _nudge(rng, d):
    """One number of the motion moved by more than the dynamics tolerance allows."""
    field, base = [("position", 1e-3), ("euler", 1e-3), ("velocity", 1e-2), ("omega", 1e-2),
                   ("acceleration", 1e-2), ("omega_dot", 0.2), ("forces", 1.0),
                   ("foot_positions", 0.02)][rng.integers(8)]
    delta = float(rng.choice([-1, 1]) * base * rng.uniform(1.0, 10.0))
    if field in ("forces", "foot_positions"):  # stance: flight feet are only informative
        k = _knot(rng, d, (0, 2) if field == "foot_positions" else (0, 1, 2))
        d[field][k][rng.integers(2)][rng.integers(3)] += delta
    else:
        row = d[field][rng.integers(len(d[field]))]
        row[rng.integers(3)] += delta
    return f"nudge {field}"


BAD_NUMBERS = [float("nan"), float("inf"), float("-inf"), 1e12, -1e12, 1e308, "1.0", None,
               [], {}, 10**400]
NUMERIC = ("t", "position", "euler", "velocity", "omega", "acceleration", "omega_dot",
           "forces", "foot_positions", "gravity")


def _bad_number(rng, d):
    field = NUMERIC[rng.integers(len(NUMERIC))]
    value = BAD_NUMBERS[rng.integers(len(BAD_NUMBERS))]
    arr = d[field]
    while isinstance(arr[0], list):  # descend to a random innermost list
        arr = arr[rng.integers(len(arr))]
    arr[rng.integers(len(arr))] = value
    return f"number {field}"


def _bad_scalar(rng, d):
    where, key = [(d, "dt"), (d, "stand_height"), (d["robot"], "mass"),
                  (d["robot"], "friction")][rng.integers(4)]
    choices = [float("nan"), -1.0, 0.0, 1e12, "x", None, [1.0]]
    if key == "dt":
        choices.append(where[key] * rng.uniform(1.05, 3.0))
    elif key == "stand_height":
        choices.append(where[key] + rng.choice([-1, 1]) * rng.uniform(0.01, 0.05))
    elif key == "mass":
        choices.append(where[key] * (1 + rng.choice([-1, 1]) * rng.uniform(0.05, 0.9)))
    else:
        choices.append(where[key] * rng.uniform(1.5, 4.0))
    where[key] = choices[rng.integers(len(choices))]
    return f"scalar {key}"


def _bad_size(rng, d):
    n = len(d["t"])
    kind = rng.integers(6)
    if kind == 0:  # consistent but far too many knots
        reps = int(rng.integers(45, 2000))
        for key in ("position", "euler", "velocity", "omega", "acceleration", "omega_dot",
                    "forces", "in_contact", "foot_positions", "phase_index"):
            d[key] = d[key] * reps
        d["t"] = [0.01 * k for k in range(len(d["position"]))]
    elif kind == 1:
        d["t"] = list(range(int(rng.integers(2001, 200_000))))
    elif kind == 2:  # one array a knot short or long
        key = ("position", "forces", "in_contact", "phase_index", "acceleration")[
            rng.integers(5)]
        d[key] = d[key][:-1] if rng.random() < 0.5 else d[key] + d[key][-1:]
    elif kind == 3:
        d["t"] = d["t"][: int(rng.integers(0, 3))]
    elif kind == 4:
        d["plan_id"] = "p" * int(rng.integers(129, 20_000))
    else:  # a per-knot entry with the wrong number of contacts
        k = int(rng.integers(n - 1))
        key = ("forces", "foot_positions", "in_contact")[rng.integers(3)]
        d[key][k] = d[key][k] * 3
    return "size"


def _bad_robot(rng, d):
    rob = d["robot"]
    kind = rng.integers(10)
    if kind == 0:
        rob["name"] = ["quadruped", "", 42, None, "wheel_biped2"][rng.integers(5)]
    elif kind == 1:
        rob["contact_names"] = [7, "left_wheel", None, [], ["left_wheel"],
                                ["right_wheel", "left_wheel"], ["a", "b"], ["x"] * 100][
            rng.integers(8)]
    elif kind == 2:
        rob["inertia"][rng.integers(3)][rng.integers(3)] = [float("nan"), -0.1, 1.0, "big"][
            rng.integers(4)]
    elif kind == 3:
        rob["inertia"] = [[0.1, 0, 0], [0, 0.1, 0]]
    elif kind == 4:
        d["gravity"] = [[0.0, 0.0, 9.81], [0.0, 0.0, 0.0], [1.0, 0.0, -9.81],
                        [0.0, 0.0, -9.81 * 1.1], [0.0, 0.0, -1.62]][rng.integers(5)]
    elif kind == 5:
        d["format"] = ["srb_jump_plan/3", None, 1, ""][rng.integers(4)]
    elif kind == 6:
        d["robot"] = [None, "wheel_biped", [], 3][rng.integers(4)]
    elif kind == 7:
        rob["inertia"] = (np.asarray(rob["inertia"]) * rng.uniform(1.2, 5.0)).tolist()
    elif kind == 8:
        rob["friction"] = float(rng.uniform(1.0, 3.0))
    else:
        rob["mass"] = float(rob["mass"] * rng.uniform(1.05, 10.0))
    return "robot"


def _bad_phases(rng, d):
    kind = rng.integers(8)
    if kind == 0:  # flip one contact flag
        k, i = int(rng.integers(len(d["in_contact"]))), int(rng.integers(2))
        d["in_contact"][k][i] = not d["in_contact"][k][i]
    elif kind == 1:  # move one knot to another phase
        k = int(rng.integers(len(d["phase_index"])))
        d["phase_index"][k] = int((d["phase_index"][k] + rng.integers(1, 3)) % 3)
    elif kind == 2:
        d["phase_index"][rng.integers(len(d["phase_index"]))] = [3, -1, 7][rng.integers(3)]
    elif kind == 3:  # no flight at all: stance all the way
        d["phase_index"] = [0 if p == 0 else 2 for p in d["phase_index"]]
        d["in_contact"] = [[True, True] for _ in d["in_contact"]]
    elif kind == 4:  # phase list that contradicts the knots
        ph = d["phases"][rng.integers(3)]
        ph[["t_start", "t_end"][rng.integers(2)]] += float(rng.choice([-1, 1]) *
                                                           rng.uniform(0.01, 0.2))
    elif kind == 5:  # force while flying
        k = _knot(rng, d, (1,))
        d["forces"][k][rng.integers(2)][rng.integers(3)] = float(rng.uniform(1.0, 300.0))
    elif kind == 6:  # knot times that stand still or run backwards
        k = int(rng.integers(1, len(d["t"])))
        d["t"][k] = d["t"][k - 1] - float(rng.uniform(0.0, 0.01))
    else:
        d["in_contact"] = [[int(c) for c in row] for row in d["in_contact"]]
    return "phases"


def _bad_forces(rng, d):
    kind = rng.integers(5)
    k, i = _knot(rng, d, (0, 2)), int(rng.integers(2))
    f = d["forces"][k][i]
    if kind == 0:  # everything stronger
        s = float(rng.uniform(1.5, 1e12))
        d["forces"] = [[[s * x for x in fc] for fc in fk] for fk in d["forces"]]
    elif kind == 1:
        f[2] = float(rng.uniform(160.0, 1e12))
    elif kind == 2:
        f[2] = -float(rng.uniform(1.0, 100.0))
    elif kind == 3:  # outside the friction pyramid
        f[int(rng.integers(2))] = float(rng.choice([-1, 1]) * (0.8 * f[2] + rng.uniform(2, 50)))
    else:  # beyond the wheel's torque along the heading
        f[0] = float(rng.choice([-1, 1]) * rng.uniform(90.0, 1000.0))
    return "forces"


def _bad_positions(rng, d):
    kind = rng.integers(5)
    if kind == 0:  # the whole jump somewhere else
        off = rng.normal(0, 1, 3)
        off *= rng.uniform(0.02, 50.0) / np.linalg.norm(off)
        d["position"] = [[p[j] + off[j] for j in range(3)] for p in d["position"]]
        d["foot_positions"] = [[[p[0] + off[0], p[1] + off[1], p[2]] for p in fk]
                               for fk in d["foot_positions"]]
    elif kind == 1:  # CoM far away from some knot on
        k = int(rng.integers(1, len(d["position"])))
        for p in d["position"][k:]:
            p[0] += float(rng.uniform(3.0, 50.0))
    elif kind == 2:  # a stance foot out of its reach box
        k, i = _knot(rng, d, (0, 2)), int(rng.integers(2))
        d["foot_positions"][k][i][int(rng.integers(2))] += float(rng.choice([-1, 1]) *
                                                                 rng.uniform(0.15, 5.0))
    elif kind == 3:  # under the ground / far up
        d["position"][int(rng.integers(1, len(d["position"])))][2] = float(
            rng.choice([-1.0, 1.0]) * rng.uniform(1.0, 100.0))
    else:  # a stance foot lifted
        k, i = _knot(rng, d, (0, 2)), int(rng.integers(2))
        d["foot_positions"][k][i][2] = float(rng.uniform(0.02, 1.0))
    return "positions"


def _bad_type(rng, d):
    key = ["t", "position", "forces", "in_contact", "phase_index", "phases", "robot",
           "foot_positions", "euler"][rng.integers(9)]
    d[key] = ["text", 3.0, None, {"a": 1}, [[[[1.0]]]], True][rng.integers(6)]
    return "types"


MUTATIONS = (_nudge, _bad_number, _bad_scalar, _bad_size, _bad_robot, _bad_phases,
             _bad_forces, _bad_positions, _bad_type)


def fuzzed_plans(count, seed, bases=(VERTICAL, FORWARD, TURN)):
    """(category, plan dict) of `count` plans that each break the contract one way."""
    rng = np.random.default_rng(seed)
    texts = [_plan_json(b) for b in bases] + [json.dumps(reference_plan(0.10))]
    for n in range(count):
        d = json.loads(texts[rng.integers(len(texts))])
        d["plan_id"] = f"fuzz-{n}"
        category = MUTATIONS[rng.integers(len(MUTATIONS))](rng, d)
        yield category, d


def _jump(sim, plan):
    sim.arm(plan)
    sim.step_for(0.3)
    assert sim.trigger()
    t_end = sim.time + 5.0
    while not sim.results and sim.time < t_end:
        sim.step()
    assert sim.results, "no result"
    return sim.results.popleft()


def test_1000_fuzzed_plans_none_armed_robot_balances_then_a_valid_plan_jumps():
    sim = Simulation()
    sim.step_for(0.3)
    times, categories, worst_tilt = [], {}, 0.0
    odd = [None, 42, "no/such/plan.json", ["list"], b"bytes"]
    for n, (category, d) in enumerate(fuzzed_plans(1000, seed=9)):
        plan = odd[n // 200] if n % 200 == 199 else d  # a few that are not plans at all
        t0 = time.perf_counter()
        with pytest.raises(ValueError) as info:
            sim.arm(plan)
        times.append(time.perf_counter() - t0)
        categories[category] = categories.get(category, 0) + 1
        assert "Traceback" not in str(info.value) and str(info.value)
        assert sim.mode == Mode.STANDING and sim.plan is None, (category, str(info.value))
        sim.step_for(0.005)
        worst_tilt = max(worst_tilt, float(np.abs(sim.true_euler[:2]).max()))
        assert sim.mode == Mode.STANDING
    assert sim.gate.rejected == 1000
    assert worst_tilt < math.radians(2.0)
    assert len({c.split()[0] for c in categories}) == len(MUTATIONS)
    ms = np.array(times) * 1e3
    print(f"gate: median {np.median(ms):.2f} ms, 99th percentile {np.percentile(ms, 99):.2f} "
          f"ms, max {ms.max():.2f} ms over 1000 fuzzed plans; categories {categories}")
    # The gate's speed is measured by bench/gate_bench.py, not asserted on a shared machine.
    # Balanced all along; the valid plan afterwards jumps and lands where it was planned.
    result = _jump(sim, plan_dict(VERTICAL))
    assert result.success and not result.fell, result.failed


# ---- the ROS version: 100 fuzzed messages to a running sim_node -----------------------------

def _messages(count, seed):
    """JumpTrajectory messages of fuzzed plans, plus two too big for the gate.

    Only plans whose fault a message can carry: some cannot be converted (a string for a
    number), and the conversion erases others (the format tag, integer contact flags, a
    `phases` list: a message has its phases in its points), so those are left out. Which
    ones is decided by a gate in this process on the message's plan.
    """
    from srb_jump_ros.msg_convert import msg_to_plan, plan_to_msg

    gate = Simulation().gate
    out = []
    for category, d in fuzzed_plans(count * 4, seed):
        try:
            msg = plan_to_msg(d)
        except Exception:  # noqa: BLE001 - not expressible as a message: another one
            continue
        try:
            gate.check(msg_to_plan(msg))
            continue  # the fault did not survive the conversion
        except ValueError:
            pass
        out.append((category, msg))
        if len(out) == count - 2:
            break
    big = plan_to_msg(plan_dict(VERTICAL))
    big.plan_id, big.points = "fuzz-big", list(big.points) * 100   # 5100 points
    fat = plan_to_msg(plan_dict(VERTICAL))
    fat.plan_id = "fuzz-fat-" + "x" * 3_000_000                     # 3 MB in one string
    return out + [("size", big), ("size", fat)]


def test_100_fuzzed_messages_to_sim_node_none_armed_then_a_valid_one_jumps(
        ros_env, ros_domain, tmp_path):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from ros_helpers import ros_node, ros_process, spin_until
    from srb_jump_msgs.msg import JumpResult, JumpTrajectory, SimStatus
    from std_msgs.msg import Empty

    from srb_jump_ros.msg_convert import plan_to_msg

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    messages = _messages(100, seed=21)
    assert len(messages) == 100
    log = tmp_path / "sim.log"
    with ros_process(["-m", "srb_jump_ros.sim_node"], ros_env, log) as proc, \
            ros_node("gate_fuzzer", ros_domain) as (node, executor):
        status, results = [], []
        node.create_subscription(SimStatus, "/sim/status", status.append, 200)
        node.create_subscription(JumpResult, "/jump_result", results.append, reliable)
        pub = node.create_publisher(JumpTrajectory, "/jump_trajectory", latched)
        trigger = node.create_publisher(Empty, "/jump_trigger", 10)
        assert spin_until(executor, lambda: status and pub.get_subscription_count() > 0, 60,
                          proc), log.read_text()
        for n, (category, msg) in enumerate(messages):
            pub.publish(msg)
            assert spin_until(executor, lambda n=n: status[-1].rejected_plans == n + 1, 20,
                              proc), \
                (category, msg.plan_id[:40], log.read_text()[-3000:])
            last = status[-1]
            # A message over the byte limit is refused before it is deserialized: no id yet.
            if "message_bytes" in last.last_rejection:
                assert last.last_rejected_plan_id == "(not deserialized)"
            else:
                assert last.last_rejected_plan_id.startswith(msg.plan_id[:40])
            assert last.last_rejection.startswith("plan") and len(last.last_rejection) <= 420
        assert "rejected" in log.read_text()
        modes = {s.mode for s in status}
        assert modes == {"STANDING"}, modes
        assert all(s.armed_plan_id == "" for s in status)
        good = plan_to_msg(plan_dict(VERTICAL))
        pub.publish(good)
        assert spin_until(executor, lambda: status[-1].armed_plan_id == good.plan_id, 20, proc)
        assert spin_until(executor, lambda: trigger.get_subscription_count() > 0, 10)
        trigger.publish(Empty())
        assert spin_until(executor, lambda: results, 60, proc), log.read_text()[-3000:]
        assert results[0].plan_id == good.plan_id
        assert results[0].success and not results[0].fell
        assert "FALLEN" not in {s.mode for s in status}
        assert status[-1].rejected_plans == 100


# ---- plan files: size limit, errors that name the field -------------------------------------

def test_sim_cli_refuses_a_huge_file_before_reading_it(tmp_path, capsys):
    from srb_jump_apps.cli import main

    path = tmp_path / "huge.json"
    with open(path, "wb") as fh:  # 200 MB, sparse: nothing is really written or read
        fh.truncate(200_000_000)
    assert main(["sim", "--plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert "200.0 MB, above the limit of 20 MB" in err and "Traceback" not in err


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d["robot"].update(contact_names=7), "robot.contact_names"),
    (lambda d: d.update(forces="many"), "field 'forces' is a str"),
    (lambda d: d["robot"].update(mass="12"), "robot.mass is a str"),
    (lambda d: d.update(t=[0.0, 0.1]), "field 't' needs at least 3"),
    (lambda d: _set_force(d, 4, 0, 2, 1e12), "max_normal_force"),
])
def test_sim_cli_names_the_field_of_a_bad_plan(tmp_path, capsys, mutate, words):
    from srb_jump_apps.cli import main

    d = plan_dict(VERTICAL)
    mutate(d)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    out = tmp_path / "result.json"
    assert main(["sim", "--plan", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert not out.exists()


def test_load_plan_reports_bad_json_and_non_plans(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_plan(str(bad))
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match="nests JSON too deeply|not a JSON object"):
        load_plan(str(deep))
    listed = tmp_path / "list.json"
    listed.write_text("[1, 2]")
    with pytest.raises(ValueError, match="top level is a list, not a JSON object"):
        load_plan(str(listed))
    with pytest.raises(ValueError, match="cannot read a plan from list"):
        load_plan([1, 2])


# ---- results that tell the truth ------------------------------------------------------------

def _vertical_result(**result_cfg):
    config = load_sim_config().with_("result", **result_cfg)
    sim = Simulation(config=config)
    return _jump(sim, plan_dict(VERTICAL))


def test_success_means_apex_and_touchdown_within_the_configured_tolerances():
    ok = _vertical_result()
    assert ok.success and ok.failed == ()
    assert abs(ok.apex_error_rel) <= 0.15 and ok.landing_error <= 0.05
    # the same jump graded with tolerances it cannot meet
    strict = _vertical_result(apex_tolerance=1e-4, apex_tolerance_min=0.0,
                              landing_tolerance=1e-5)
    assert not strict.success and not strict.fell and strict.settled
    assert any("result.apex_tolerance" in f for f in strict.failed)
    assert any("result.landing_tolerance" in f for f in strict.failed)


def test_a_jump_that_does_not_rise_is_no_success():
    """The robot held down during the push (a weight on it) rises ~0 against 0.10 planned."""
    sim = Simulation()
    sim.arm(plan_dict(VERTICAL))
    sim.step_for(0.3)
    assert sim.trigger()
    base = sim.rm.base_body
    t_end = sim.time + 5.0
    t_push = sim.time + 0.8
    while not sim.results and sim.time < t_end:
        # 150 N down on the base while the plan runs: the push cannot lift it
        sim.data.xfrc_applied[base, 2] = -150.0 if sim.time < t_push else 0.0
        sim.step()
    r = sim.results.popleft()
    assert r.planned_apex == pytest.approx(0.10, abs=0.005)
    # the case: no fall, settled, landed where it stood, and no jump at all
    assert r.achieved_apex < 0.01 and not r.fell and r.settled
    assert not r.success
    assert r.failed == (f"apex {r.achieved_apex:.3f} m vs planned 0.100 m: off by 0.100 m,"
                        f" above 0.015 m (result.apex_tolerance 15%)",)


def test_sim_node_sizes_a_raw_trajectory_before_deserializing_it(ros_domain):
    """sim_node's callback sizes serialized bytes (a raw subscription) before reading them.

    A 30 MB trajectory is refused by its byte count in well under a millisecond of the control
    loop, where deserializing it (rclpy does that before a message callback) takes seconds.
    """
    import rclpy
    from rclpy.serialization import serialize_message

    from srb_jump_ros.msg_convert import plan_to_msg
    from srb_jump_ros.sim_node import SimNode

    good = plan_to_msg(plan_dict(VERTICAL))
    huge = plan_to_msg(plan_dict(VERTICAL))
    huge.plan_id, huge.points = "huge", (list(huge.points) * 2000)[:100_000]
    raw_huge, raw_good = serialize_message(huge), serialize_message(good)
    assert len(raw_huge) > 30e6
    rclpy.init(domain_id=ros_domain)
    try:
        node = SimNode()
        t0 = time.perf_counter()
        node.on_trajectory(raw_huge)
        elapsed = time.perf_counter() - t0
        gate = node.sim.gate
        assert gate.rejected == 1 and "bytes, above the limit" in gate.last_rejection
        assert node.sim.mode == Mode.STANDING
        # Deserializing these 100 000 points takes seconds: refused by its size before that.
        assert elapsed < 1.0, f"{elapsed:.3f} s"
        node.on_trajectory(raw_good)
        assert node.sim.mode == Mode.ARMED and node.sim.plan.plan_id == good.plan_id
        node.on_trajectory(huge)  # a deserialized message: refused by its point count
        assert gate.rejected == 2 and "points has 100000 entries" in gate.last_rejection
        assert node.sim.plan.plan_id == good.plan_id
        node.destroy_node()
    finally:
        rclpy.shutdown()
