"""foxglove_server: a real WebSocket client receives the channels, the URDF, TF and a plan."""

import json
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message
from ros_helpers import call_service, ros_node, ros_process
from srb_jump_msgs.msg import JumpTrajectory
from srb_jump_msgs.srv import PlanJump
from std_msgs.msg import String
from websockets.sync.client import connect

from srb_jump_ros.foxglove_server import resolve_asset, ros2msg_schema

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA, TIME, FETCH_ASSET_RESPONSE = 1, 2, 4
SETTLE_S = 0.5


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FoxgloveClient:
    """The client side of the Foxglove WebSocket protocol, as the Foxglove app speaks it."""

    def __init__(self, port, timeout=60):
        deadline = time.monotonic() + timeout
        while True:
            try:
                self._connection = connect(f"ws://127.0.0.1:{port}",
                                           subprotocols=[SUBPROTOCOL], open_timeout=5)
                self.ws = self._connection.__enter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        self.info, self.channels, self.subscribed, self.advertised = None, {}, set(), {}
        self.messages, self.times, self.assets = {}, [], {}

    def close(self):
        self._connection.__exit__(None, None, None)

    def pump(self, until, timeout):
        """Receive (subscribing to every channel advertised) until `until()` or timeout."""
        deadline = time.monotonic() + timeout
        while not until():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self._subscribe_settled()
            try:
                frame = self.ws.recv(timeout=min(left, 0.2))
            except TimeoutError:
                continue
            if isinstance(frame, str):
                self._control(json.loads(frame))
            elif frame[0] == MESSAGE_DATA:
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                topic = self.channels[sub]["topic"]
                self.messages.setdefault(topic, []).append((log_time, frame[13:]))
            elif frame[0] == TIME:
                self.times.append(struct.unpack_from("<Q", frame, 1)[0])
            elif frame[0] == FETCH_ASSET_RESPONSE:
                request, status, n = struct.unpack_from("<IBI", frame, 1)
                self.assets[request] = (status, frame[10 + n:])
        return True

    def _control(self, msg):
        if msg["op"] == "serverInfo":
            self.info = msg
        elif msg["op"] == "advertise":
            for channel in msg["channels"]:
                self.channels[channel["id"]] = channel
                self.advertised.setdefault(channel["id"], time.monotonic())

    def _subscribe_settled(self):
        """Subscribe to channels advertised a moment ago, as the app does when a panel opens.

        The server may refuse a subscription sent the instant a channel is advertised
        ("unknown channel"). Subscription id = channel id.
        """
        now = time.monotonic()
        due = [cid for cid, t in self.advertised.items()
               if cid not in self.subscribed and now - t > SETTLE_S]
        if due:
            self.subscribed.update(due)
            self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": cid, "channelId": cid} for cid in due]}))

    def topics(self):
        return {c["topic"]: c for c in self.channels.values()}

    def last(self, topic, cls):
        return deserialize_message(self.messages[topic][-1][1], cls)


@pytest.fixture(scope="module")
def system(ros_env_module, ros_domain_module, tmp_path_factory):
    """planner_node, sim_node and foxglove_server; a plan published."""
    logs = tmp_path_factory.mktemp("foxglove")
    port = free_port()
    with ros_process(["-m", "srb_jump_ros.planner_node"], ros_env_module,
                     logs / "planner.log") as planner, \
            ros_process(["-m", "srb_jump_ros.sim_node"], ros_env_module, logs / "sim.log"), \
            ros_process(["-m", "srb_jump_ros.foxglove_server", "--ros-args", "-p",
                         f"port:={port}"], ros_env_module, logs / "foxglove.log") as server, \
            ros_node("foxglove_test", ros_domain_module) as (node, executor):
        client = node.create_client(PlanJump, "/plan_jump")
        response = call_service(executor, client, PlanJump.Request(height=0.10), 120, planner)
        assert response is not None and response.success, (logs / "planner.log").read_text()
        fox = FoxgloveClient(port)
        try:
            yield dict(fox=fox, server=server, logs=logs, plan_id=response.trajectory.plan_id)
        finally:
            fox.close()


def test_client_receives_channels_urdf_tf_and_the_plan(system):
    fox = system["fox"]
    wanted = ("/robot_description", "/tf", "/tf_static", "/jump_trajectory", "/clock")
    assert fox.pump(lambda: all(t in fox.messages for t in wanted), 60), \
        (sorted(fox.topics()), (system["logs"] / "foxglove.log").read_text())
    assert {"time", "assets"} <= set(fox.info["capabilities"])
    topics = fox.topics()
    assert topics["/tf"]["schemaName"] == "tf2_msgs/msg/TFMessage"
    for topic in wanted:
        assert topics[topic]["encoding"] == "cdr"
        assert topics[topic]["schemaEncoding"] == "ros2msg"
    assert "MSG: geometry_msgs/TransformStamped" in topics["/tf"]["schema"]

    import xml.etree.ElementTree as ET

    from tf2_msgs.msg import TFMessage

    urdf = ET.fromstring(fox.last("/robot_description", String).data)
    assert urdf.tag == "robot" and urdf.findall("link")
    frames = {t.child_frame_id for topic in ("/tf", "/tf_static")
              for _, raw in fox.messages[topic]
              for t in deserialize_message(raw, TFMessage).transforms}
    assert "base_link" in frames
    plan = fox.last("/jump_trajectory", JumpTrajectory)
    assert plan.plan_id == system["plan_id"] and len(plan.points) > 10
    # Log times are the simulation's: within a second of the server's time (from /clock).
    assert fox.pump(lambda: len(fox.times) > 5, 10)
    assert abs(fox.messages["/tf"][-1][0] - fox.times[-1]) < 1e9


def test_a_late_client_gets_the_latched_description_and_plan(system):
    port = system["fox"].ws.remote_address[1]
    late = FoxgloveClient(port)
    try:
        assert late.pump(lambda: {"/robot_description", "/jump_trajectory"} <= set(late.messages),
                         30), sorted(late.messages)
        assert late.last("/jump_trajectory", JumpTrajectory).plan_id == system["plan_id"]
    finally:
        late.close()


def test_schema_text_holds_every_nested_definition():
    text = ros2msg_schema("srb_jump_msgs/msg/JumpTrajectory")
    for name in ("std_msgs/Header", "builtin_interfaces/Time", "srb_jump_msgs/JumpTrajectoryPoint",
                 "geometry_msgs/Pose", "geometry_msgs/Vector3", "builtin_interfaces/Duration"):
        assert f"\nMSG: {name}\n" in text
    assert text.count("MSG: geometry_msgs/Vector3\n") == 1
    with pytest.raises(LookupError, match="no_such_pkg/Nope"):
        ros2msg_schema("no_such_pkg/msg/Nope")


def test_assets_are_served_from_package_share_folders_only(tmp_path):
    share = tmp_path / "share"
    (share / "robot" / "meshes").mkdir(parents=True)
    (share / "robot" / "meshes" / "foot.stl").write_bytes(b"solid foot")
    (tmp_path / "secret").write_text("no")
    assert resolve_asset("package://robot/meshes/foot.stl", [share]) == b"solid foot"
    assert resolve_asset("package://robot/../../secret", [share]) is None
    assert resolve_asset("package://other/x.stl", [share]) is None
    assert resolve_asset("http://example.com/x.stl", [share]) is None
    # A file:// URI only when the robot description names it.
    secret = f"file://{tmp_path / 'secret'}"
    assert resolve_asset(secret, [share]) is None
    assert resolve_asset(secret, [share], files={secret}) == b"no"


def test_a_urdf_robots_package_meshes_are_found_where_the_loader_finds_them():
    pytest.importorskip("cmeel", reason="example-robot-data (pip) is not installed")
    from srb_jump_planner.model_import import package_dirs

    urdf = next((d / "example-robot-data" / "robots" / "go2_description" / "urdf" / "go2.urdf"
                 for d in package_dirs() if (d / "example-robot-data").is_dir()), None)
    if urdf is None:
        pytest.skip("example-robot-data (pip) is not installed")
    uris = set(re.findall(r'package://[^"]+', urdf.read_text()))
    assert uris and all(resolve_asset(uri) for uri in uris)


def test_a_port_out_of_range_is_refused_with_the_field(ros_env):
    proc = subprocess.run([sys.executable, "-m", "srb_jump_ros.foxglove_server", "--ros-args",
                           "-p", "port:=70000"], env=ros_env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 1
    assert "port: 70000 is outside 0..65535" in proc.stderr


def test_layout_is_current_and_names_only_topics_the_nodes_publish(system):
    root = Path(__file__).resolve().parents[1]
    check = subprocess.run([sys.executable, str(root / "tools" / "foxglove_layout.py"),
                            "--check"], capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr
    text = (root / "config" / "foxglove_layout.json").read_text()
    named = set(re.findall(r'"(/[a-z_/]+)(?:[.\[][^"]*)?"', text))
    assert {"/robot_description", "/jump_markers", "/odom", "/sim/reference"} <= named
    fox = system["fox"]
    assert fox.pump(lambda: named <= set(fox.topics()), 30), named - set(fox.topics())


def test_the_server_survives_any_bytes_on_the_topics_it_decodes(ros_env, ros_domain, tmp_path):
    """/clock and /robot_description are the two it reads; everything else it only forwards."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from test_cdr_fuzz import RawWriter, corpus, send

    port = free_port()
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with ros_process(["-m", "srb_jump_ros.foxglove_server", "--ros-args", "-p",
                      f"port:={port}"], ros_env, tmp_path / "foxglove.log") as server, \
            ros_node("foxglove_fuzz", ros_domain) as (node, executor):
        clock = node.create_publisher(Clock, "/clock", 10)
        description = node.create_publisher(String, "/robot_description", latched)
        description.publish(String(data="<robot name='r'/>"))
        clock.publish(Clock())
        fox = FoxgloveClient(port)
        try:
            assert fox.pump(lambda: "/robot_description" in fox.messages, 30), \
                (tmp_path / "foxglove.log").read_text()
            for topic, kind, valid, latch in (
                    ("clock", Clock, serialize_message(Clock()), False),
                    ("robot_description", String, serialize_message(String(data="<robot/>")),
                     True)):
                with RawWriter(node, kind, f"rt/{topic}", latched=latch) as writer:
                    writer.wait_matched()
                    send(writer.publish, corpus(valid, n=200, oversized=(1 << 20,)))
            executor.spin_once(timeout_sec=0.5)
            assert server.poll() is None, (tmp_path / "foxglove.log").read_text()
            # Still serving: a new clock reaches the client, with the server's time.
            msg = Clock()
            msg.clock.sec = 42
            fox.times.clear()
            clock.publish(msg)
            assert fox.pump(lambda: 42_000_000_000 in fox.times, 10), fox.times[-5:]
        finally:
            fox.close()
    assert "Traceback" not in (tmp_path / "foxglove.log").read_text()
