"""Record ROS topics to a rosbag2 MCAP bag that `ros2 bag info` / `ros2 bag play` read.

Messages are taken from raw subscriptions (serialized CDR, written as received, never
re-serialised) and written with the `rosbags` library. Every connection carries its full
message definition (the installed `.msg` texts, comments included, as rosbag2 embeds them) and
its RIHS01 type hash, so a reader needs neither this package nor a ROS install.

The typestore helpers are importable without rclpy; only `record()` imports it, lazily.
"""

import importlib
import json
import os
import signal
import sys
import time
from pathlib import Path

from rosbags.interfaces import (
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

# The project's message package; its definitions are registered on top of ROS 2 Jazzy's.
MSG_PACKAGE = "srb_jump_msgs"

# Recorded when no topic is named (the public topics of DESIGN.md, /clock left out: it doubles
# the bag size and every message carries its own stamp).
DEFAULT_TOPICS = (
    "/jump_trajectory",
    "/jump_trigger",
    "/jump_result",
    "/sim/status",
    "/sim/contact_forces",
    "/odom",
    "/joint_states",
    "/stand_height",
    "/jump_markers",
)

_SEPARATOR = "=" * 80
# rmw's "infinite" duration as rosbag2 (Jazzy) writes it into metadata.yaml.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)


def share_dirs():
    """Folders `<prefix>/share` that may hold installed interface definitions, in search order."""
    dirs = [Path(sys.prefix) / "share"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    seen, out = set(), []
    for d in dirs:
        if d not in seen and d.is_dir():
            seen.add(d)
            out.append(d)
    return out


def _interface_file(msgtype, suffix):
    """Path of `<share>/<pkg>/msg/<Name><suffix>` for 'pkg/msg/Name', or None."""
    pkg, kind, name = msgtype.split("/")
    for share in share_dirs():
        path = share / pkg / kind / f"{name}{suffix}"
        if path.is_file():
            return path
    return None


def project_typestore():
    """A rosbags typestore: ROS 2 Jazzy's types plus every message of srb_jump_msgs."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for share in share_dirs():
        folder = share / MSG_PACKAGE / "msg"
        if folder.is_dir():
            for path in sorted(folder.glob("*.msg")):
                types.update(get_types_from_msg(path.read_text(), f"{MSG_PACKAGE}/msg/{path.stem}"))
            break
    else:
        # A source tree without the built package: the definitions sit in msg_defs/.
        folder = Path(__file__).resolve().parents[2] / "msg_defs" / "msg"
        for path in sorted(folder.glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"{MSG_PACKAGE}/msg/{path.stem}"))
    store.register(types)
    return store


def ensure_type(store, msgtype):
    """Register `msgtype` (and what it uses) from its installed `.msg` if `store` lacks it.

    Raises KeyError naming the type when no definition can be found.
    """
    if msgtype in store.fielddefs:
        return
    path = _interface_file(msgtype, ".msg")
    if path is None:
        raise KeyError(f"unknown message type '{msgtype}' (not in ROS 2 Jazzy or "
                       f"{MSG_PACKAGE}, and no installed {msgtype}.msg)")
    types = get_types_from_msg(path.read_text(), msgtype)
    store.register(types)
    for _, fields in types.values():
        for _, desc in fields:
            while desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                desc = desc[1][0]
            if desc[0] == Nodetype.NAME:
                ensure_type(store, desc[1])


def _dependencies(store, msgtype):
    """Names of every message type `msgtype` uses, depth first, each once."""
    order = []

    def visit(name):
        for _, desc in store.fielddefs[name][1]:
            while desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                desc = desc[1][0]
            if desc[0] == Nodetype.NAME and desc[1] not in order:
                order.append(desc[1])
                visit(desc[1])

    visit(msgtype)
    return order


def _short(msgtype):
    """'pkg/msg/Name' -> 'pkg/Name' (the form rosbag2 uses in MSG: headers)."""
    pkg, _, name = msgtype.split("/")
    return f"{pkg}/{name}"


def message_definition(msgtype, store):
    """The ros2msg definition text and RIHS01 hash to embed for `msgtype` ('pkg/msg/Name').

    The text is the type's installed `.msg` file followed by those of its dependencies, each
    after a line of '=' and 'MSG: pkg/Name', as rosbag2 writes it. Types without an installed
    file fall back to the definition rosbags generates. The hash is rosidl's (from the
    installed `.json`) when available, else rosbags' own; both are checked to agree.
    """
    ensure_type(store, msgtype)
    parts = []
    for name in [msgtype, *_dependencies(store, msgtype)]:
        path = _interface_file(name, ".msg")
        if path is None:
            return store.generate_msgdef(msgtype, ros_version=2)[0], store.hash_rihs01(msgtype)
        text = path.read_text()
        parts.append(text if name == msgtype else f"{_SEPARATOR}\nMSG: {_short(name)}\n{text}")
    digest = store.hash_rihs01(msgtype)
    path = _interface_file(msgtype, ".json")
    if path is not None:
        hashes = json.loads(path.read_text()).get("type_hashes", [])
        rosidl = [h["hash_string"] for h in hashes if h.get("type_name") == msgtype]
        if rosidl and rosidl[0] != digest:
            raise ValueError(f"{msgtype}: installed type hash {rosidl[0]} differs from the hash "
                             f"of its definition {digest}; rebuild {msgtype.split('/')[0]}")
    return "\n".join(p.rstrip("\n") for p in parts) + "\n", digest


def _time(duration):
    ns = int(duration.nanoseconds)
    if ns >= 2**63 - 1 or ns < 0:
        return _INFINITE
    return QosTime(sec=ns // 10**9, nsec=ns % 10**9)


def to_rosbags_qos(profile):
    """Convert an rclpy QoSProfile into the rosbags Qos written to metadata.yaml."""
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def normalize_topic(name):
    """'odom' -> '/odom'; a topic given on the command line is always absolute."""
    return name if name.startswith("/") else "/" + name


def _message_class(msgtype):
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _subscription_qos(publishers):
    """A QoS that matches every publisher: reliable/transient_local only if all offer it."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                  for p in publishers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def record(bag_path, topics=None, all_topics=False, duration=None, log=print,
           node_name="srb_jump_recorder", poll_period=0.25):
    """Record topics to a new MCAP bag at `bag_path` until SIGINT/SIGTERM or `duration` [s].

    `topics`: names to record (default `DEFAULT_TOPICS`); `all_topics`: every topic that
    appears instead. Topics are subscribed as soon as a publisher appears in the graph, with a
    QoS that matches it (transient_local for the latched plan). The bag is closed cleanly on
    every exit path. Returns {topic: message count}.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from rosbags.rosbag2 import StoragePlugin, Writer

    bag_path = Path(bag_path)
    if bag_path.exists():
        raise FileExistsError(f"output '{bag_path}' exists already; choose a new bag path")
    if duration is not None and duration <= 0:
        raise ValueError(f"duration: must be > 0 s, got {duration}")
    wanted = None if all_topics else [normalize_topic(t) for t in (topics or DEFAULT_TOPICS)]
    store = project_typestore()

    stop = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        try:
            previous[sig] = signal.signal(sig, lambda signum, frame: stop.append(signum))
        except ValueError:  # not the main thread: rely on duration
            break

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(node_name, context=context, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    writer = Writer(bag_path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    subscribed, skipped, counts, keep = {}, set(), {}, []
    start = time.monotonic()
    next_poll = 0.0
    announced_wait = False
    try:
        while not stop and context.ok():
            now = time.monotonic()
            if duration is not None and now - start >= duration:
                break
            if now >= next_poll:
                next_poll = now + poll_period
                _discover(node, store, writer, wanted, subscribed, skipped, counts, keep, log)
                missing = [t for t in (wanted or []) if t not in subscribed and t not in skipped]
                if missing and not announced_wait and now - start > 2.0:
                    log(f"waiting for: {' '.join(missing)}")
                    announced_wait = True
            executor.spin_once(timeout_sec=0.05)
    finally:
        writer.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    total = sum(counts.values())
    log(f"wrote {total} messages on {len(counts)} topics to {bag_path}")
    for topic, n in counts.items():
        log(f"  {topic}: {n}")
    return dict(counts)


def _discover(node, store, writer, wanted, subscribed, skipped, counts, keep, log):
    """Subscribe to every wanted topic that has a publisher and is not recorded yet."""
    for topic, types in node.get_topic_names_and_types():
        if topic in subscribed or topic in skipped:
            continue
        if wanted is not None and topic not in wanted:
            continue
        publishers = node.get_publishers_info_by_topic(topic)
        if not publishers:
            continue
        if len(types) != 1:
            log(f"skipping {topic}: published with several types {types}")
            skipped.add(topic)
            continue
        msgtype = types[0]
        try:
            msgdef, digest = message_definition(msgtype, store)
            cls = _message_class(msgtype)
        except (KeyError, ValueError, ImportError, AttributeError) as exc:
            log(f"skipping {topic}: {exc}")
            skipped.add(topic)
            continue
        offered = [to_rosbags_qos(p.qos_profile) for p in publishers]
        conn = writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=digest,
                                     offered_qos_profiles=offered)
        counts[topic] = 0

        def write(data, conn=conn, topic=topic):
            writer.write(conn, time.time_ns(), data)
            counts[topic] += 1

        qos = _subscription_qos(publishers)
        keep.append(node.create_subscription(cls, topic, write, qos, raw=True))
        subscribed[topic] = msgtype
        log(f"recording {topic} [{msgtype}] {qos.reliability.name.lower()} "
            f"{qos.durability.name.lower()}")
