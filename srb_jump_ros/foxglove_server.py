"""foxglove_server: the jump's ROS topics served live to Foxglove over its WebSocket protocol.

The viewer needs no ROS: open Foxglove (app or browser), "Open connection", Foxglove WebSocket,
`ws://localhost:8765`, and import config/foxglove_layout.json. Messages go out as the CDR bytes
DDS delivered, with their `ros2msg` definitions as schemas (what Foxglove decodes natively), so
nothing is converted on the way.

Topics are discovered from the ROS graph once a second (every topic whose message definition is
installed), not named in advance: a new robot's or a user's own topics appear too. A topic one
of whose publishers is transient_local (/robot_description, /tf_static, the latched plan) is
subscribed transient_local, and its last message is sent again to every client that subscribes
later, as a late ROS subscriber would get it.

Message times (the log time Foxglove plots against) follow /clock once it runs, so a view of
the simulation shares its time base; before that they are wall time. The server's time (the
Foxglove "Time" capability) follows /clock as well. `package://` and `file://` mesh URIs in the
robot description are served from where the robot loader finds packages (the ament index, pip's
cmeel prefix, `$SRB_JUMP_PACKAGE_PATH`), so a URDF that names meshes shows them.

The server listens on 127.0.0.1 unless `host` says otherwise.
"""

import os
import re
import threading
import time
from pathlib import Path

from srb_jump_ros.node_main import run_node

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80
DISCOVERY_PERIOD_S = 1.0
RESEND_DELAY_S = 0.1      # a latched topic's last message to a new subscriber, within this
TIME_PERIOD_S = 0.02       # server time broadcast: 50 Hz is smooth enough for a time cursor


# ------------------------------------------------------------------ schemas (no ROS imports)
def _share_dirs():
    return [Path(p, "share") for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
            if p]


def _definition_file(package, name, share_dirs):
    for share in share_dirs:
        path = share / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    return None


def _field_types(text, package):
    """Full names (pkg/Name) of the message types the fields of one .msg text use."""
    found = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) > 1 and "=" in tokens[1]:
            continue  # a constant
        base = tokens[0].split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVES:
            continue
        if base == "Header":
            base = "std_msgs/Header"
        elif "/" not in base:
            base = f"{package}/{base}"
        found.append(base.replace("/msg/", "/"))
    return found


def ros2msg_schema(type_name, share_dirs=None):
    """The `ros2msg` schema text of `type_name` (pkg/msg/Name), as ROS 2 bags store them.

    Its .msg text, then each type it uses, each after a line of 80 '=' and 'MSG: pkg/Name'.

    Raises LookupError naming the first definition that is not installed.
    """
    share_dirs = _share_dirs() if share_dirs is None else share_dirs
    root = type_name.replace("/msg/", "/")
    parts, seen, queue = [], {root}, [root]
    while queue:
        full = queue.pop(0)
        package, name = full.split("/")
        path = _definition_file(package, name, share_dirs)
        if path is None:
            raise LookupError(f"no message definition for {full} in AMENT_PREFIX_PATH")
        text = path.read_text()
        parts.append(text if full == root else f"{SEPARATOR}\nMSG: {full}\n{text}")
        for dep in _field_types(text, package):
            if dep not in seen:
                seen.add(dep)
                queue.append(dep)
    return "\n".join(part.rstrip("\n") for part in parts) + "\n"


def resolve_asset(uri, share_dirs=None, files=()):
    """The bytes a `package://pkg/rel` or `file:///abs` URI names, or None.

    A `file://` URI is served only when it is in `files` (the URIs the robot description
    names): the server must not read any file a client asks for.

    Packages are looked for where the robot loader looks for them (`$SRB_JUMP_PACKAGE_PATH`,
    the ament index, pip's cmeel prefix: srb_jump_planner.model_import.package_dirs).
    """
    if share_dirs is None:
        from srb_jump_planner.model_import import package_dirs

        share_dirs = package_dirs()
    if uri.startswith("file://"):
        path = Path(uri[len("file://"):])
        return path.read_bytes() if uri in files and path.is_file() else None
    if not uri.startswith("package://"):
        return None
    package, _, rel = uri[len("package://"):].partition("/")
    for share in share_dirs:
        root = (share / package).resolve()
        path = (root / rel).resolve()
        # Only files inside the package's share folder: a URI cannot climb out with '..'.
        if path.is_file() and root in path.parents:
            return path.read_bytes()
    return None


# ------------------------------------------------------------------ the node
def make_node(host=None, port=None):
    """The foxglove_server node; `host`/`port` override its parameters of the same names."""
    import foxglove
    from foxglove import Capability, Channel, Schema
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    class FoxgloveServer(Node):
        def __init__(self):
            super().__init__("foxglove_server")
            self.declare_parameter("host", "127.0.0.1" if host is None else host)
            self.declare_parameter("port", 8765 if port is None else int(port))
            self.host = self.get_parameter("host").value
            self.port = int(self.get_parameter("port").value)
            if not 0 <= self.port <= 65535:
                raise ValueError(f"port: {self.port} is outside 0..65535")
            self.channels = {}      # topic -> foxglove Channel
            self.latched = {}       # channel id -> last (bytes, log_time) of a latched topic
            self.skipped = set()    # topics whose definitions are not installed
            self.served = {}        # topic -> (its subscription, transient_local?)
            self.clock_ns = None
            self.resend = set()     # latched channels a client subscribed to since the last tick
            self.description_files = frozenset()   # the file:// URIs /robot_description names
            self.last_time_sent = 0.0
            self.lock = threading.Lock()
            self.server = foxglove.start_server(
                name="srb_jump_planner", host=self.host, port=self.port,
                capabilities=[Capability.Time], supported_encodings=["cdr"],
                server_listener=self,
                asset_handler=lambda uri: resolve_asset(uri, files=self.description_files))
            self.Channel, self.Schema = Channel, Schema
            self.qos = {
                True: QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL),
                False: QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                                  reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.VOLATILE),
            }
            self.discover()
            self.create_timer(DISCOVERY_PERIOD_S, self.discover)
            self.create_timer(RESEND_DELAY_S, self._resend_latched)
            self.get_logger().info(f"Foxglove WebSocket server on ws://{self.host}:"
                                   f"{self.server.port}")

        # ServerListener (the server calls every method of its protocol): a late subscriber
        # gets a latched topic's last message too. Sent from the node's timer shortly after:
        # in the server's callback the new subscription may not take messages yet.
        def on_unsubscribe(self, client, channel):
            pass

        def on_subscribe(self, client, channel):
            with self.lock:
                if channel.id in self.latched:
                    self.resend.add(channel.id)

        def _resend_latched(self):
            with self.lock:
                due, self.resend = self.resend, set()
                messages = [(cid, self.latched[cid]) for cid in due]
            channels = self.channels_by_id
            for cid, (data, when) in messages:
                channels[cid].log(data, log_time=when)

        @property
        def channels_by_id(self):
            return {ch.id(): ch for ch in self.channels.values()}

        def log_time(self):
            return self.clock_ns if self.clock_ns is not None else time.time_ns()

        def discover(self):
            """Serve the topics that have publishers; a topic's QoS follows its publishers.

            A topic seen with subscribers only is left for a later round: its publishers'
            durability is not known yet. A topic first served volatile whose publisher turns
            out transient_local (one that appeared later) is subscribed again, transient_local,
            so its last message is not missed.
            """
            for topic, types in self.get_topic_names_and_types():
                if topic in self.skipped or len(types) != 1:
                    continue
                publishers = self.get_publishers_info_by_topic(topic)
                if not publishers:
                    continue
                latched = any(info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                              for info in publishers)
                served = self.served.get(topic)
                if served is not None and (served[1] or not latched):
                    continue
                try:
                    kind = _msg_class(types[0])
                    schema = ros2msg_schema(types[0]) if served is None else None
                except (LookupError, ImportError, ValueError, AttributeError) as exc:
                    self.skipped.add(topic)
                    self.get_logger().info(f"not serving {topic}: {exc}")
                    continue
                if served is None:
                    self.channels[topic] = self.Channel(
                        topic, message_encoding="cdr", schema=self.Schema(
                            name=types[0], encoding="ros2msg", data=schema.encode()))
                else:
                    self.destroy_subscription(served[0])
                channel = self.channels[topic]
                subscription = self.create_subscription(
                    kind, topic, self._forward(channel, latched, topic), self.qos[latched],
                    raw=True)
                self.served[topic] = (subscription, latched)

        def _forward(self, channel, latched, topic):
            is_clock, is_description = topic == "/clock", topic == "/robot_description"

            def forward(data):
                if is_clock:
                    self._on_clock(data)
                if is_description:
                    self._on_description(data)
                when = self.log_time()
                if latched:
                    with self.lock:
                        self.latched[channel.id()] = (data, when)
                channel.log(data, log_time=when)
            return forward

        def _on_description(self, data):
            from rclpy.serialization import deserialize_message
            from std_msgs.msg import String

            text = deserialize_message(data, String).data
            self.description_files = frozenset(re.findall(r"file://[^\"'<>\s]+", text))

        def _on_clock(self, data):
            from rclpy.serialization import deserialize_message
            from rosgraph_msgs.msg import Clock

            stamp = deserialize_message(data, Clock).clock
            self.clock_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
            now = time.monotonic()
            if now - self.last_time_sent >= TIME_PERIOD_S:
                self.last_time_sent = now
                self.server.broadcast_time(self.clock_ns)

        def close(self):
            self.server.stop()

    return FoxgloveServer()


def _msg_class(type_name):
    from rosidl_runtime_py.utilities import get_message

    return get_message(type_name)


def main(argv=None, host=None, port=None):
    """`ros2 run srb_jump_planner foxglove_server [--ros-args -p port:=8765]`."""
    return run_node("foxglove_server", lambda: make_node(host=host, port=port), args=argv)


# The srb-jump sub-command of this module (setup.py entry point) and its help line.
COMMANDS = {"foxglove": "serve the ROS topics live to Foxglove (WebSocket, localhost)"}


def add_arguments(parser, name):
    """Arguments of `srb-jump foxglove`."""
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1: this machine only)")
    parser.add_argument("--port", type=int, default=8765, help="TCP port (default 8765)")


def run(args):
    """`srb-jump foxglove`: the foxglove_server node until Ctrl-C."""
    return main(host=args.host, port=args.port)


if __name__ == "__main__":
    raise SystemExit(main())
