"""srb-jump record / analyze: a real recording read back message by message, and the analysis.

The scenario (test/bag_publisher.py) has known numbers; the same scenario is also written
straight to a bag with rosbags, so the analysis is tested without DDS too.
"""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import bag_publisher as scenario
import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.interfaces import MessageDefinitionFormat, Nodetype
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore
from rosbags.typesys.stores import Stores

from srb_jump_apps import cli
from srb_jump_ros.bag import analysis as bag_analysis
from srb_jump_ros.bag.recorder import (
    DEFAULT_TOPICS,
    message_definition,
    project_typestore,
    share_dirs,
)

PUBLISHER = str(Path(__file__).with_name("bag_publisher.py"))
ROOT = Path(__file__).resolve().parents[1]
# What the `srb-jump` console script runs (from this source tree, wherever pytest runs).
SRB_JUMP = ["-c", f"import sys; sys.path.insert(0, {str(ROOT)!r}); "
            "from srb_jump_apps.cli import main; sys.exit(main())"]
STORE = project_typestore()
PLAN_TYPE = "srb_jump_msgs/msg/JumpTrajectory"
TYPES = {
    "/jump_trajectory": PLAN_TYPE,
    "/odom": "nav_msgs/msg/Odometry",
    "/sim/contact_forces": "srb_jump_msgs/msg/ContactForces",
    "/sim/status": "srb_jump_msgs/msg/SimStatus",
    "/jump_trigger": "std_msgs/msg/Empty",
    "/jump_result": "srb_jump_msgs/msg/JumpResult",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/stand_height": "std_msgs/msg/Float64",
}
COUNTS = {"/jump_trajectory": 1, "/odom": 201, "/sim/contact_forces": 201, "/sim/status": 41,
          "/joint_states": 41, "/jump_trigger": 1, "/jump_result": 1, "/stand_height": 1}
TOL = 1e-6


def rosidl_hash(msgtype):
    pkg, kind, name = msgtype.split("/")
    for share in share_dirs():
        path = share / pkg / kind / f"{name}.json"
        if path.is_file():
            hashes = json.loads(path.read_text())["type_hashes"]
            return next(h["hash_string"] for h in hashes if h["type_name"] == msgtype)
    raise AssertionError(f"no installed {msgtype}.json")


# --- message definitions -------------------------------------------------------------------

def test_definition_is_the_installed_msg_text_with_dependencies():
    text, digest = message_definition(PLAN_TYPE, STORE)
    assert text.startswith("# A planned jump")
    assert "# Unique per solve; SimStatus and JumpResult refer to it." in text
    for dep in ("srb_jump_msgs/JumpTrajectoryPoint", "geometry_msgs/Vector3", "std_msgs/Header",
                "builtin_interfaces/Duration", "geometry_msgs/Pose"):
        assert f"{'=' * 80}\nMSG: {dep}\n" in text
    assert digest == rosidl_hash(PLAN_TYPE)
    # A reader that knows nothing of this package rebuilds the type and its hash from the text.
    fresh = get_typestore(Stores.EMPTY)
    fresh.register(get_types_from_msg(text, PLAN_TYPE))
    assert fresh.hash_rihs01(PLAN_TYPE) == digest


@pytest.mark.parametrize("msgtype", sorted(set(TYPES.values()) | {
    "visualization_msgs/msg/MarkerArray", "rosgraph_msgs/msg/Clock"}))
def test_every_default_type_has_a_definition_matching_rosidl(msgtype):
    text, digest = message_definition(msgtype, STORE)
    assert digest == rosidl_hash(msgtype)
    fresh = get_typestore(Stores.EMPTY)
    fresh.register(get_types_from_msg(text, msgtype))
    assert fresh.hash_rihs01(msgtype) == digest


def test_types_missing_from_the_store_are_loaded_from_the_installed_msg_files():
    empty = get_typestore(Stores.EMPTY)
    for msgtype in (PLAN_TYPE, "nav_msgs/msg/Odometry"):
        assert message_definition(msgtype, empty)[1] == rosidl_hash(msgtype)
    assert "srb_jump_msgs/msg/JumpTrajectoryPoint" in empty.fielddefs


def test_unknown_type_is_named():
    with pytest.raises(KeyError, match="no_pkg/msg/Nothing"):
        message_definition("no_pkg/msg/Nothing", STORE)


# --- the scenario written with rosbags -----------------------------------------------------

_DTYPES = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "octet": np.uint8}


def _default(desc):
    kind, arg = desc
    if kind == Nodetype.BASE:
        t = arg[0]
        return "" if t == "string" else False if t == "bool" else \
            0.0 if t.startswith("float") else 0
    if kind == Nodetype.NAME:
        return make(arg)
    inner, n = arg
    numeric = inner[0] == Nodetype.BASE and inner[1][0] != "string"
    if numeric:
        dtype = _DTYPES.get(inner[1][0], np.dtype(inner[1][0]))
        return np.zeros(n if kind == Nodetype.ARRAY else 0, dtype=dtype)
    return [_default(inner) for _ in range(n)] if kind == Nodetype.ARRAY else []


def make(typename, **values):
    fields = STORE.fielddefs[typename][1]
    unknown = set(values) - {f for f, _ in fields}
    assert not unknown, unknown
    return STORE.types[typename](**{f: values[f] if f in values else _default(d)
                                    for f, d in fields})


def _time(ns):
    return make("builtin_interfaces/msg/Time", sec=ns // 10**9, nanosec=ns % 10**9)


def _header(ns):
    return make("std_msgs/msg/Header", stamp=_time(ns), frame_id="odom")


def _vec(x=0.0, y=0.0, z=0.0, kind="Vector3"):
    return make(f"geometry_msgs/msg/{kind}", x=x, y=y, z=z)


def _quat_pitch(pitch):
    return make("geometry_msgs/msg/Quaternion", w=math.cos(pitch / 2), y=math.sin(pitch / 2))


def scenario_plan():
    points = []
    for k in scenario.plan_knots():
        ns = round(k["t"] * 1e9)
        pose = make("geometry_msgs/msg/Pose", position=_vec(*k["pos"], kind="Point"),
                    orientation=_quat_pitch(k["pitch"]))
        points.append(make(
            "srb_jump_msgs/msg/JumpTrajectoryPoint",
            time_from_start=make("builtin_interfaces/msg/Duration", sec=ns // 10**9,
                                 nanosec=ns % 10**9),
            pose=pose, euler=_vec(y=k["pitch"]), forces=[_vec(*f) for f in k["forces"]],
            feet=[_vec(y=0.15, kind="Point"), _vec(y=-0.15, kind="Point")],
            in_contact=np.array(k["in_contact"]), phase=k["phase"]))
    return make(PLAN_TYPE, header=_header(0), plan_id=scenario.PLAN_ID, robot="wheel_biped",
                contact_names=list(scenario.CONTACTS), dt=scenario.DT, stand_height=0.18,
                points=points, t_liftoff=0.3, t_touchdown=0.6, t_end=1.0, jump_type="forward",
                height=0.1, forward=0.2)


def write_scenario(path, plan=True, odom=True, statuses=True, trigger_at=55, receive_offset=5.0,
                   copies=1):
    """The publisher's scenario as a bag (receive time = stamp + receive_offset).

    `copies` > 1 repeats the stream as after a sim reset: the same stamps again, received 3 s
    later each time; the JumpResult comes only after the last copy.
    """
    msgs = []
    if plan:
        msgs.append(("/jump_trajectory", 1, scenario_plan()))
    stream = [(c, i, s) for c in range(copies) for i, s in enumerate(scenario.stream())]
    for c, i, s in stream:
        off = int((receive_offset + 3.0 * c) * 1e9)
        ns = s["ns"]
        if odom:
            pose = make("geometry_msgs/msg/Pose", position=_vec(s["x"], 0.0, s["z"], "Point"),
                        orientation=_quat_pitch(s["pitch"]))
            msgs.append(("/odom", ns + off, make(
                "nav_msgs/msg/Odometry", header=_header(ns), child_frame_id="base_link",
                pose=make("geometry_msgs/msg/PoseWithCovariance", pose=pose))))
        msgs.append(("/sim/contact_forces", ns + off, make(
            "srb_jump_msgs/msg/ContactForces", header=_header(ns),
            contact_names=list(scenario.CONTACTS), in_contact=np.array(s["in_contact"]),
            forces=[_vec(z=f) for f in s["fz"]])))
        if statuses and i % scenario.STATUS_EVERY == 0:
            msgs.append(("/sim/status", ns + off, make(
                "srb_jump_msgs/msg/SimStatus", header=_header(ns), mode=scenario.status_mode(i),
                armed_plan_id=scenario.PLAN_ID, stand_height=0.18)))
        if i == trigger_at:
            msgs.append(("/jump_trigger", ns + off, make("std_msgs/msg/Empty")))
        if i == 180 and c == copies - 1:
            msgs.append(("/jump_result", ns + off, make(
                "srb_jump_msgs/msg/JumpResult", header=_header(ns), **scenario.RESULT)))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {}
        for topic, _, _ in msgs:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, TYPES[topic], typestore=STORE)
        for topic, ns, msg in msgs:
            writer.write(conns[topic], ns, STORE.serialize_cdr(msg, TYPES[topic]))
    return path


def check_report(report, t0=10.5, time_base="header stamps", warnings=()):
    p, a = report["planned"], report["achieved"]
    assert report["plan_id"] == scenario.PLAN_ID
    assert report["alignment"]["time_base"] == time_base
    assert report["alignment"]["t0"] == pytest.approx(t0, abs=TOL)
    assert p["rise"] == pytest.approx(0.10, abs=TOL)
    assert a["rise"] == pytest.approx(0.08, abs=TOL)
    assert a["start_z"] == pytest.approx(0.18, abs=TOL)
    assert report["rise_error"] == pytest.approx(-0.02, abs=TOL)
    assert (p["forward"], a["forward"]) == (pytest.approx(0.2, abs=TOL),
                                            pytest.approx(0.15, abs=TOL))
    assert abs(p["lateral"]) < TOL and abs(a["lateral"]) < TOL
    assert p["max_abs_pitch"] == pytest.approx(0.05, abs=TOL)
    assert a["max_abs_pitch"] == pytest.approx(0.10, abs=TOL)
    assert (p["t_liftoff"], p["t_touchdown"], p["t_end"]) == (0.3, 0.6, 1.0)
    assert a["t_touchdown"] == pytest.approx(0.62, abs=TOL)
    assert a["flight_time"] == pytest.approx(0.32, abs=TOL)
    assert report["landing_error"] == pytest.approx(abs(0.15 * 0.62 - 0.2 * 0.6), abs=TOL)
    assert p["peak_force"]["left_wheel"]["z"] == pytest.approx(100.0, abs=TOL)
    assert p["peak_force"]["right_wheel"]["z"] == pytest.approx(90.0, abs=TOL)
    assert a["peak_force"]["left_wheel"]["z"] == pytest.approx(110.0, abs=TOL)
    assert a["peak_force"]["right_wheel"]["z"] == pytest.approx(100.0, abs=TOL)
    assert report["result"] == pytest.approx(scenario.RESULT)
    assert report["warnings"] == list(warnings)


def test_analysis_of_a_written_bag(tmp_path):
    bag = write_scenario(tmp_path / "bag")
    report = bag_analysis.analyze(bag, plot_path=tmp_path / "out.png")
    check_report(report)
    assert report["alignment"]["source"] == "PUSH start in /sim/status"
    assert (tmp_path / "out.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The .mcap file itself is accepted too.
    check_report(bag_analysis.analyze(bag / "bag.mcap"))


def test_trigger_between_the_last_status_and_push_refines_the_start(tmp_path):
    report = bag_analysis.analyze(write_scenario(tmp_path / "bag", trigger_at=47))
    assert report["alignment"]["source"].startswith("/jump_trigger just before the PUSH")
    assert report["alignment"]["t0"] == pytest.approx(10.47, abs=TOL)


def test_after_a_reset_receive_times_order_the_bag_and_the_resulting_jump_is_taken(tmp_path):
    report = bag_analysis.analyze(write_scenario(tmp_path / "bag", copies=2))
    # Second copy: received 5 s + 3 s after its stamps.
    check_report(report, t0=10.5 + 8.0, time_base="receive times", warnings=[
        "/odom stamps go back in time (a reset?): receive times used"])


def test_without_status_the_trigger_aligns(tmp_path):
    report = bag_analysis.analyze(write_scenario(tmp_path / "bag", statuses=False,
                                                 trigger_at=50))
    assert report["alignment"]["source"] == "/jump_trigger (no PUSH in /sim/status)"
    check_report(report)


def test_without_status_or_trigger_it_warns(tmp_path):
    report = bag_analysis.analyze(write_scenario(tmp_path / "bag", statuses=False,
                                                 trigger_at=-1))
    assert report["alignment"]["t0"] == pytest.approx(10.0, abs=TOL)
    assert "not meaningful" in report["warnings"][0]


@pytest.mark.parametrize("missing, message", [
    ("plan", "bag has no plan: no message on /jump_trajectory"),
    ("odom", "bag has no odometry: no message on /odom"),
])
def test_bag_without_plan_or_odom_is_a_clear_error(tmp_path, capsys, missing, message):
    bag = write_scenario(tmp_path / "bag", **{missing: False})
    with pytest.raises(bag_analysis.BagError, match=message):
        bag_analysis.analyze(bag)
    assert cli.main(["analyze", str(bag)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("srb-jump analyze: error: " + message) and "Traceback" not in err


def test_analyze_errors_name_the_path_and_the_plan_id(tmp_path, capsys):
    assert cli.main(["analyze", str(tmp_path / "nope")]) == 2
    assert "no such bag" in capsys.readouterr().err
    assert cli.main(["analyze", str(tmp_path)]) == 2
    assert "not a rosbag2 bag" in capsys.readouterr().err
    bag = write_scenario(tmp_path / "bag")
    assert cli.main(["analyze", str(bag), "--plan-id", "other"]) == 2
    assert "'other' not in bag (plans: test-plan-1)" in capsys.readouterr().err


def test_record_refuses_an_existing_output(tmp_path, capsys):
    assert cli.main(["record", "-o", str(tmp_path)]) == 2
    assert "exists already" in capsys.readouterr().err


# --- a real recording ----------------------------------------------------------------------

def _wait_for(path, text, timeout, proc=None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.1)
    return False


def record_scenario(ros_env, tmp_path):
    from ros_helpers import ros_process

    bag = tmp_path / "jump_bag"
    pub_log, rec_log = tmp_path / "pub.log", tmp_path / "rec.log"
    with ros_process([PUBLISHER], ros_env, pub_log) as pub:
        assert _wait_for(pub_log, "plan latched", 60, pub), pub_log.read_text()
        # The recorder starts after the plan was published: only transient_local gets it.
        with ros_process([*SRB_JUMP, "record", "-o", str(bag)], ros_env,
                         rec_log) as rec:
            assert _wait_for(pub_log, "published", 90, pub), \
                pub_log.read_text() + rec_log.read_text()
            time.sleep(1.5)
            rec.send_signal(signal.SIGINT)
            assert rec.wait(timeout=30) == 0, rec_log.read_text()
    return bag, rec_log.read_text()


@pytest.fixture(scope="module")
def recorded(ros_env_module, tmp_path_factory):
    # One recording for the tests below, in a domain held for the module.
    tmp = tmp_path_factory.mktemp("recorded")
    return record_scenario(ros_env_module, tmp)


def test_recording_has_every_message_intact(recorded):
    bag, log = recorded
    with AnyReader([bag]) as reader:  # only the definitions embedded in the bag
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == COUNTS, log
        assert {c.topic: c.msgtype for c in reader.connections} == TYPES
        got = {t: [] for t in TYPES}
        for conn, _, raw in reader.messages():
            got[conn.topic].append(reader.deserialize(raw, conn.msgtype))

    plan = got["/jump_trajectory"][0]
    assert (plan.plan_id, plan.robot, plan.mass, plan.friction) == \
        (scenario.PLAN_ID, "wheel_biped", 12.0, 0.8)
    assert list(plan.inertia) == [0.12, 0.0, 0.0, 0.0, 0.08, 0.0, 0.0, 0.0, 0.11]
    assert plan.gravity.z == -9.81 and plan.header.frame_id == "odom"
    assert (plan.t_liftoff, plan.t_touchdown, plan.t_end, plan.dt) == (0.3, 0.6, 1.0, 0.05)
    assert (plan.solver, plan.formulation, plan.solver_status, plan.iterations) == \
        ("ipopt", "seed", "Solve_Succeeded", 42)
    assert plan.contact_names == scenario.CONTACTS
    knots = scenario.plan_knots()
    assert len(plan.points) == len(knots) == scenario.KNOTS
    for p, k in zip(plan.points, knots, strict=True):
        assert p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 == \
            pytest.approx(k["t"], abs=1e-12)
        assert (p.pose.position.x, p.pose.position.y, p.pose.position.z) == k["pos"]
        assert p.euler.y == k["pitch"] and p.pose.orientation.y == math.sin(k["pitch"] / 2)
        assert [(f.x, f.y, f.z) for f in p.forces] == k["forces"]
        assert [(f.x, f.y) for f in p.feet] == [(0.0, 0.15), (0.0, -0.15)]
        assert list(p.in_contact) == k["in_contact"] and p.phase == k["phase"]

    stream = scenario.stream()
    for m, s in zip(got["/odom"], stream, strict=True):
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == s["ns"]
        assert (m.pose.pose.position.x, m.pose.pose.position.z) == (s["x"], s["z"])
        assert m.pose.pose.orientation.y == math.sin(s["pitch"] / 2)
        assert m.twist.twist.linear.x == 0.15 and m.child_frame_id == "base_link"
    for m, s in zip(got["/sim/contact_forces"], stream, strict=True):
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == s["ns"]
        assert m.contact_names == scenario.CONTACTS
        assert list(m.in_contact) == s["in_contact"]
        assert [f.z for f in m.forces] == list(s["fz"])
    modes = [scenario.status_mode(i) for i in range(0, scenario.SAMPLES, scenario.STATUS_EVERY)]
    assert [m.mode for m in got["/sim/status"]] == modes
    assert all(m.armed_plan_id == scenario.PLAN_ID for m in got["/sim/status"])
    assert [list(m.position) for m in got["/joint_states"]] == \
        [[0.1 * i, -0.2 * i] for i in range(0, scenario.SAMPLES, scenario.STATUS_EVERY)]
    result = got["/jump_result"][0]
    assert {k: getattr(result, k) for k in scenario.RESULT} == scenario.RESULT
    assert got["/stand_height"][0].data == 0.18


def test_recording_is_rosbag2_mcap_with_definitions_and_qos(recorded):
    bag, _ = recorded
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9
    assert meta["relative_file_paths"] == ["jump_bag.mcap"]
    data = (bag / "jump_bag.mcap").read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    assert meta["message_count"] == sum(COUNTS.values())
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert "/clock" not in topics and set(topics) <= set(DEFAULT_TOPICS)
    for name, entry in topics.items():
        md = entry["topic_metadata"]
        assert md["type"] == TYPES[name] and md["serialization_format"] == "cdr"
        assert md["type_description_hash"] == rosidl_hash(TYPES[name])
        assert entry["message_count"] == COUNTS[name]
    latched = topics["/jump_trajectory"]["topic_metadata"]["offered_qos_profiles"][0]
    assert (latched["durability"], latched["reliability"]) == ("transient_local", "reliable")
    with Reader(bag) as reader:
        conn = next(c for c in reader.connections if c.topic == "/jump_trajectory")
        assert conn.msgdef.format == MessageDefinitionFormat.MSG
        assert "# Unique per solve" in conn.msgdef.data
        assert "MSG: srb_jump_msgs/JumpTrajectoryPoint" in conn.msgdef.data
        qos = conn.ext.offered_qos_profiles[0]
        assert (qos.durability.name, qos.reliability.name) == ("TRANSIENT_LOCAL", "RELIABLE")
    # The MCAP channels carry the offered QoS as well (the mcap storage plugin reads it there).
    data = (bag / "jump_bag.mcap").read_bytes()
    assert b"offered_qos_profiles" in data and b"durability: transient_local" in data


def test_analyze_a_recording(recorded, tmp_path):
    bag, _ = recorded
    png, out = tmp_path / "jump.png", tmp_path / "jump.json"
    proc = subprocess.run([sys.executable, *SRB_JUMP, "analyze", str(bag),
                           "--plot", str(png), "--json", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    check_report(report)
    assert report["topics"] == COUNTS
    text = proc.stdout
    assert "plan: test-plan-1 (robot wheel_biped, forward" in text
    assert "aligned at: PUSH start in /sim/status (t0 = 10.500 s, header stamps)" in text
    for line in ("rise [m]                      0.1000    0.0800",
                 "forward [m]                   0.2000    0.1500",
                 "max |pitch| [rad]             0.0500    0.1000",
                 "peak Fz left_wheel [N]        100.00    110.00",
                 "landing error: 0.0270 m",
                 "JumpResult: plan_id=test-plan-1 success=True fell=False"):
        assert line in text, text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_record_with_duration_on_a_quiet_graph_writes_an_empty_readable_bag(ros_env, tmp_path):
    bag = tmp_path / "empty"
    proc = subprocess.run([sys.executable, *SRB_JUMP, "record", "-o",
                           str(bag), "--duration", "1.5", "/odom"],
                          capture_output=True, text=True, timeout=60, env=ros_env)
    assert proc.returncode == 0, proc.stderr
    assert "wrote 0 messages on 0 topics" in proc.stdout
    with Reader(bag) as reader:
        assert reader.message_count == 0
    ana = subprocess.run([sys.executable, "-m", "srb_jump_ros.bag.cli", "analyze", str(bag)],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert ana.returncode == 2, ana.stderr
    assert ana.stderr.startswith("srb-jump analyze: error: bag has no plan")
    assert "Traceback" not in ana.stderr


def test_record_and_analyze_a_simulated_jump(ros_env, ros_domain, tmp_path):
    """sim_node jumps a reference plan while being recorded; the analysis agrees with it."""
    pytest.importorskip("mujoco")
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from reference_plan import reference_plan
    from ros_helpers import ros_node, ros_process, spin_until
    from srb_jump_msgs.msg import JumpResult, JumpTrajectory, SimStatus
    from std_msgs.msg import Empty

    from srb_jump_ros.msg_convert import plan_to_msg

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    bag, logs = tmp_path / "sim_bag", tmp_path
    with ros_process(["-m", "srb_jump_ros.sim_node"], ros_env, logs / "sim.log") as sim, \
            ros_process([*SRB_JUMP, "record", "-o", str(bag)], ros_env, logs / "rec.log") as rec, \
            ros_node("sim_jump_client", ros_domain) as (node, executor):
        status, results = [], []
        node.create_subscription(SimStatus, "/sim/status", status.append, 50)
        node.create_subscription(JumpResult, "/jump_result", results.append, 10)
        trigger = node.create_publisher(Empty, "/jump_trigger", 10)
        plan_pub = node.create_publisher(JumpTrajectory, "/jump_trajectory", latched)
        assert spin_until(executor, lambda: status, 60, sim), (logs / "sim.log").read_text()
        assert _wait_for(logs / "rec.log", "recording /sim/status", 30, rec)
        plan = plan_to_msg(reference_plan(height=0.10, forward=0.05, plan_id="sim-ref-1"))
        plan_pub.publish(plan)
        assert spin_until(executor, lambda: status[-1].armed_plan_id == "sim-ref-1", 30, sim), \
            (logs / "sim.log").read_text()
        # Both the simulator and the recorder must have the trigger.
        assert spin_until(executor, lambda: trigger.get_subscription_count() >= 2, 20)
        assert _wait_for(logs / "rec.log", "recording /jump_trigger", 20, rec)
        spin_until(executor, lambda: False, 1.0)
        trigger.publish(Empty())
        assert spin_until(executor, lambda: results, 60, sim), (logs / "sim.log").read_text()
        spin_until(executor, lambda: False, 1.5)
        rec.send_signal(signal.SIGINT)
        assert rec.wait(timeout=30) == 0, (logs / "rec.log").read_text()

    report = bag_analysis.analyze(bag, plot_path=tmp_path / "sim.png")
    result = results[-1]
    assert report["plan_id"] == "sim-ref-1" and report["result"]["plan_id"] == "sim-ref-1"
    assert report["topics"]["/jump_trigger"] == 1 and report["topics"]["/jump_result"] == 1
    assert report["alignment"]["source"].startswith("/jump_trigger just before the PUSH") or \
        report["alignment"]["source"] == "PUSH start in /sim/status"
    assert report["alignment"]["time_base"] == "header stamps"
    assert report["planned"]["rise"] == pytest.approx(0.10, abs=0.005)
    # The CoM from /tf (odom -> com): its rise is the one the simulator reports.
    assert report["achieved_from"] == "/tf odom -> com"
    assert report["achieved"]["rise"] == pytest.approx(result.achieved_apex, abs=0.005)
    assert {"/tf", "/tf_static", "/robot_description"} <= set(report["topics"])
    assert report["achieved"]["flight_time"] == pytest.approx(report["planned"]["flight_time"],
                                                               abs=0.06)
    assert report["landing_error"] < 0.03 and report["warnings"] == []
    assert (tmp_path / "sim.png").stat().st_size > 10_000
