"""The frame tree, the robot description and one time base, with planner_node and sim_node up.

- /tf + /tf_static hold one tree from `odom` to every link of the URDF on /robot_description
  (the wheel biped and the quadruped), with `plan` in it;
- /robot_description is URDF whose moving joints are the names on /joint_states;
- planner_node runs with use_sim_time: a request answered before the first /clock is answered
  (stamped 0), and with the simulator running every stamp of every topic (odom, joint states,
  tf, contact forces, status, jump result, plan, markers, joint trajectory) lies within 1 s of
  /clock through a real plan, trigger and jump.
"""

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import call_service, ros_node, ros_process, spin_until
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from srb_jump_msgs.msg import ContactForces, JumpResult, JumpTrajectory, SimStatus
from srb_jump_msgs.srv import PlanJump
from std_msgs.msg import Empty, String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from srb_jump_planner.urdf import Pose, UrdfTree

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RESULTS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
SIM = ["-m", "srb_jump_ros.sim_node"]
PLANNER = ["-m", "srb_jump_ros.planner_node", "--ros-args", "-p", "use_sim_time:=true"]
STAMPED = {"/odom": Odometry, "/joint_states": JointState, "/tf": TFMessage,
           "/sim/contact_forces": ContactForces, "/sim/status": SimStatus,
           "/sim/reference": Odometry, "/sim/planned_forces": ContactForces}
LATCHED_STAMPED = {"/jump_trajectory": JumpTrajectory, "/jump_markers": MarkerArray,
                   "/jump_joint_trajectory": JointTrajectory}


def seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def xyz(v):
    return [v.x, v.y, v.z]


def stamps_of(msg):
    if isinstance(msg, TFMessage):
        return [seconds(t.header.stamp) for t in msg.transforms]
    if isinstance(msg, MarkerArray):
        return [seconds(m.header.stamp) for m in msg.markers]
    return [seconds(msg.header.stamp)]


class Listener:
    """What a ROS user's tools would see: the tree, the description, every stamp vs /clock."""

    def __init__(self, node):
        self.clock = None
        self.static, self.dynamic = {}, {}
        self.description, self.joint_names = [], None
        self.plan_track = []  # (stamp, odom -> plan translation)
        self.stamps = {topic: [] for topic in [*STAMPED, *LATCHED_STAMPED, "/jump_result"]}
        self.messages = {topic: [] for topic in self.stamps}
        node.create_subscription(Clock, "/clock", self.on_clock, 10)
        node.create_subscription(String, "/robot_description", self.description.append, LATCHED)
        node.create_subscription(TFMessage, "/tf_static", self.on_static, LATCHED)
        for topic, kind in STAMPED.items():
            node.create_subscription(kind, topic, self.recorder(topic), 50)
        for topic, kind in LATCHED_STAMPED.items():
            node.create_subscription(kind, topic, self.recorder(topic), LATCHED)
        node.create_subscription(JumpResult, "/jump_result", self.recorder("/jump_result"),
                                 RESULTS)

    def on_clock(self, msg):
        self.clock = seconds(msg.clock)

    def on_static(self, msg):
        for t in msg.transforms:
            self.static[t.child_frame_id] = t

    def recorder(self, topic):
        def record(msg):
            self.messages[topic].append(msg)
            if self.clock is not None:
                self.stamps[topic].extend((s, self.clock) for s in stamps_of(msg))
            if topic == "/tf":
                for t in msg.transforms:
                    self.dynamic[t.child_frame_id] = t
                    if t.child_frame_id == "plan":
                        self.plan_track.append((seconds(t.header.stamp),
                                                xyz(t.transform.translation)))
            elif topic == "/joint_states":
                self.joint_names = list(msg.name)
        return record

    def parents(self):
        edges = {child: t.header.frame_id for child, t in self.static.items()}
        edges.update({child: t.header.frame_id for child, t in self.dynamic.items()})
        return edges

    def tree_complete(self, links):
        edges = self.parents()

        def reaches_odom(frame, depth=0):
            return frame == "odom" or (depth < 100 and frame in edges
                                       and reaches_odom(edges[frame], depth + 1))
        return bool(links) and all(reaches_odom(link) for link in links)


def assert_tree_and_joints(listener, executor, proc, log):
    assert spin_until(executor, lambda: listener.description and listener.joint_names, 60,
                      proc), log.read_text()
    text = listener.description[-1].data
    ET.fromstring(text)  # parsable XML
    tree = UrdfTree(text)
    assert spin_until(executor, lambda: listener.tree_complete(tree.links), 20, proc), \
        (sorted(tree.links), listener.parents())
    assert all(listener.parents()[frame] == "odom" for frame in ("base_link", "plan", "com"))
    assert sorted(listener.joint_names) == sorted(tree.moving_names)
    return tree


def test_quadruped_frame_tree_and_joints(ros_env, ros_domain, tmp_path):
    log = tmp_path / "sim.log"
    with ros_process([*SIM, "--ros-args", "-p", "robot:=config/robots/quadruped"], ros_env,
                     log) as sim, ros_node("frames_quadruped", ros_domain) as (node, executor):
        listener = Listener(node)
        tree = assert_tree_and_joints(listener, executor, sim, log)
        assert len(tree.moving_names) == 12
        # the feet are bodies without a joint: fixed joints, on /tf_static
        assert {f"{leg}_foot" for leg in ("front_left", "front_right", "rear_left",
                                          "rear_right")} <= set(listener.static)


@pytest.fixture(scope="module")
def system(ros_env_module, ros_domain_module, tmp_path_factory):
    """planner_node (sim time) alone first, then sim_node; a listener subscribed throughout."""
    logs = tmp_path_factory.mktemp("frames")
    with ros_process(PLANNER, ros_env_module, logs / "planner.log") as planner, \
            ros_node("frames_client", ros_domain_module) as (node, executor):
        listener = Listener(node)
        client = node.create_client(PlanJump, "/plan_jump")
        try:
            early = call_service(executor, client, PlanJump.Request(height=0.08, dry_run=True),
                                 120, planner)
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n{(logs / 'planner.log').read_text()}") from None
        with ros_process(SIM, ros_env_module, logs / "sim.log") as sim:
            yield dict(node=node, executor=executor, listener=listener, client=client,
                       planner=planner, sim=sim, logs=logs, early=early)


def test_a_request_before_the_first_clock_is_answered(system):
    early = system["early"]
    assert early.success, early.message
    assert seconds(early.trajectory.header.stamp) == 0.0  # no /clock yet: sim time 0


def test_wheel_biped_frame_tree_and_joints(system):
    s = system
    assert_tree_and_joints(s["listener"], s["executor"], s["sim"], s["logs"] / "sim.log")


def frame(listener, child):
    """The last odom -> child transform on /tf, as a Pose."""
    t = listener.dynamic[child].transform
    r = t.rotation
    return Pose.of(xyz(t.translation), [r.w, r.x, r.y, r.z])


def test_every_stamp_is_simulation_time_through_a_jump(system):
    s = system
    node, ex, listen, sim = s["node"], s["executor"], s["listener"], s["sim"]
    trigger = node.create_publisher(Empty, "/jump_trigger", 10)
    assert spin_until(ex, lambda: listen.clock is not None and listen.clock > 0.5
                      and listen.messages["/sim/status"] and trigger.get_subscription_count(),
                      60, sim), (s["logs"] / "sim.log").read_text()
    # The planner stamps 0 until its own /clock subscription has heard the simulator (a
    # loaded machine can take a while to match it): dry runs until it has.
    assert spin_until(ex, lambda: seconds(call_service(
        ex, s["client"], PlanJump.Request(height=0.10, dry_run=True, return_trajectory=False),
        60, s["planner"]).trajectory.header.stamp) > 0, 30, s["planner"])
    response = call_service(ex, s["client"], PlanJump.Request(height=0.10), 60, s["planner"])
    assert response.success, response.message
    plan_id = response.trajectory.plan_id
    assert abs(seconds(response.trajectory.header.stamp) - listen.clock) < 1.0
    assert spin_until(ex, lambda: any(m.armed_plan_id == plan_id
                                      for m in listen.messages["/sim/status"]), 30, sim)
    # The plan is placed where it runs: its first knot is the CoM at the take-off stance.
    start = frame(listen, "plan") * Pose.of(xyz(response.trajectory.points[0].pose.position))
    assert np.linalg.norm(start.xyz - frame(listen, "com").xyz) < 0.005
    trigger.publish(Empty())
    assert spin_until(ex, lambda: listen.messages["/jump_result"], 60, sim), \
        (s["logs"] / "sim.log").read_text()
    assert listen.messages["/jump_result"][-1].plan_id == plan_id
    # From the trigger to the result, `plan` stays where the jump started.
    result = listen.messages["/jump_result"][-1]
    push = min(seconds(m.header.stamp) for m in listen.messages["/sim/status"]
               if m.mode == "PUSH")
    during = [p for t, p in listen.plan_track if push <= t < seconds(result.header.stamp)]
    assert len(during) > 50 and np.ptp(np.array(during), axis=0).max() < 1e-12
    # The plan at the simulator's clock, where it runs: it starts at the CoM and rises as
    # planned; its forces carry the weight at the start of the push.
    refs = listen.messages["/sim/reference"]
    assert len(refs) > 30
    z = np.array([r.pose.pose.position.z for r in refs])
    assert abs(z.max() - z[0] - 0.10) < 0.005, (z[0], z.max())
    assert abs(z[0] - start.xyz[2]) < 0.005
    push_forces = listen.messages["/sim/planned_forces"][0]
    assert list(push_forces.contact_names) == ["left_wheel", "right_wheel"]
    assert sum(f.z for f in push_forces.forces) > 50.0
    spin_until(ex, lambda: False, 0.3)
    for topic, pairs in listen.stamps.items():
        assert pairs, f"no stamped message on {topic} while /clock ran"
        worst = max(abs(stamp - clock) for stamp, clock in pairs)
        assert worst < 1.0, f"{topic}: a stamp {worst:.3f} s from /clock"


def test_the_tf_template_serializes_what_the_message_would():
    from rclpy.serialization import deserialize_message

    from srb_jump_ros.frames import TfTemplate

    frames = [("odom", "base_link"), ("odom", "plan"), ("base", "left_thigh_with_a_long_name")]
    template = TfTemplate(frames)
    rng = np.random.default_rng(3)
    for _ in range(3):
        xyz, quat = rng.normal(size=(3, 3)), rng.normal(size=(3, 4))
        sec, nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
        msg = deserialize_message(template.fill(sec, nanosec, xyz, quat), TFMessage)
        for (parent, child), t, p, q in zip(frames, msg.transforms, xyz, quat, strict=True):
            assert (t.header.frame_id, t.child_frame_id) == (parent, child)
            assert (t.header.stamp.sec, t.header.stamp.nanosec) == (sec, nanosec)
            v, r = t.transform.translation, t.transform.rotation
            assert [v.x, v.y, v.z] == p.tolist() and [r.w, r.x, r.y, r.z] == q.tolist()


def test_the_markers_draw_the_planned_robot_on_its_contacts():
    from reference_plan import reference_plan

    from srb_jump_planner.joint_plan import attach_joints
    from srb_jump_planner.plan import load_plan
    from srb_jump_planner.robot import load_robot
    from srb_jump_planner.urdf import robot_description
    from srb_jump_ros.msg_convert import plan_markers

    robot = load_robot("wheel_biped")
    plan = attach_joints(load_plan(reference_plan(height=0.10, forward=0.05)), robot)
    tree = UrdfTree(robot_description(robot))
    markers = [m for m in plan_markers(plan, tree=tree, poses=6).markers
               if m.ns == "planned_robot"]
    assert len(markers) == 6 and all(m.header.frame_id == "plan" for m in markers)
    knots = np.unique(np.linspace(0, len(plan.t) - 1, 6).round().astype(int))
    wheels = [i for i, j in enumerate(tree.joints) if j.child in plan.contact_names]
    for m, k in zip(markers, knots, strict=True):
        points = np.array([xyz(p) for p in m.points]).reshape(-1, 2, 3)
        stance = plan.in_contact[max(k - 1, 0)]
        for c, i in enumerate(wheels):
            if k > 0 and stance[c]:  # a wheel in stance: its centre a radius above the contact
                assert np.linalg.norm(points[i, 1] - plan.foot_positions[k - 1, c]
                                      - [0, 0, robot.wheel_radius]) < 0.005


def test_the_rviz_config_shows_what_sim_node_publishes():
    from pathlib import Path

    import yaml

    config = yaml.safe_load((Path(__file__).parents[1] / "config" / "jump.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "odom"
    displays = {d["Class"].split("/")[-1]: d for d in manager["Displays"]}
    assert displays["RobotModel"]["Description Source"] == "Topic"
    for kind, topic in (("RobotModel", "Description Topic"), ("MarkerArray", "Topic")):
        qos = displays[kind][topic]
        assert qos["Durability Policy"] == "Transient Local"
    assert displays["RobotModel"]["Description Topic"]["Value"] == "/robot_description"
    assert displays["MarkerArray"]["Topic"]["Value"] == "/jump_markers"
    assert displays["Odometry"]["Topic"]["Value"] == "/odom"
    assert "TF" in displays
