"""Record ROS topics to a rosbag2 MCAP bag that `ros2 bag` reads; repair one that was cut short.

Messages are taken from raw subscriptions (serialized CDR, written as received, never
re-serialised). Every channel carries its full message definition (the installed `.msg` texts,
comments included, as rosbag2 embeds them) and its RIHS01 type hash, so a reader needs neither
this package nor a ROS install. The MCAP records are those of the `mcap` library; the file
layout is written here because the library's writer keeps schemas and channels inside chunks.

Crash safety: the bag folder BAG is a rosbag2 bag from its first moment.

- BAG/BAG.mcap starts with the MCAP header. A topic's schema and channel are written outside
  any chunk as soon as the topic is subscribed (before "recording TOPIC" is logged).
- Messages collect in one chunk, written with its message index in a single write() every
  FLUSH_PERIOD (0.5 s) or as soon as it holds CHUNK_SIZE (1 MiB), whichever comes first.
- BAG/metadata.yaml is written at start and replaced (temp file, rename) after every flush;
  until the bag is closed its custom_data holds `srb_jump.recording` (pid and host).
- Closing writes the summary (schemas, channels, statistics, chunk indexes), the footer and
  the final metadata.yaml, as `ros2 bag record` does.

Loss bound: a recorder that dies without closing (kill -9, a crash, the OOM killer) loses only
the chunk in progress, the messages it received in the last FLUSH_PERIOD plus one pass of its
loop, and what DDS still held for it: at most 1 s (test/test_bag_crash.py); measured at most
0.52 s, median 0.2-0.3 s, over 70 kills at random moments of a jump session, 30 of them with
three recorders at once on a loaded machine (bench/record_crash_bench.py). What was written is
in the kernel, which keeps it when the process dies; a power cut can also take what the kernel
had not yet written back (no fsync while recording). A kill can tear the last write (Linux
stops a large write at a page boundary for SIGKILL); that unfinished chunk is dropped too.

Such a bag has no summary or footer. `srb-jump analyze` reads it as it is and says so;
`recover_bag` (`srb-jump bag recover BAG`) rewrites it into a complete bag, as `ros2 bag
reindex` and `mcap recover` do. Nothing else is left on disk, at most `metadata.yaml.tmp`
(a kill inside its rename window), which recovery removes.

The typestore helpers are importable without rclpy; only `record()` imports it, lazily.
"""

import importlib
import json
import mmap
import os
import signal
import socket
import struct
import sys
import time
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import yaml
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import breakup_chunk
from mcap.writer import LIBRARY_IDENTIFIER as MCAP_LIBRARY
from rosbags.interfaces import (
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from srb_jump_planner import safe_io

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
    "/jump_joint_trajectory",
    "/robot_description",
    "/tf",
    "/tf_static",
)

FLUSH_PERIOD = 0.5        # [s] longest a received message waits in memory
CHUNK_SIZE = 1 << 20      # [bytes] a chunk this full is written at once
RECORDING_KEY = "srb_jump.recording"  # custom_data key of a bag that is still being written
METADATA_TMP = "metadata.yaml.tmp"
ROSBAG2_VERSION = 9
MAGIC = b"\x89MCAP0\r\n"
LIBRARY = f"srb_jump_planner record; {MCAP_LIBRARY}"

_SEPARATOR = "=" * 80
# rmw's "infinite" duration as rosbag2 (Jazzy) writes it into metadata.yaml.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)
_FOOTER_SIZE = 9 + 20 + 8  # opcode + length, 3 fields, closing magic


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


# --- writing ------------------------------------------------------------------------------

def _encode(*records):
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


def _qos_text(qos):
    """Offered QoS profiles (metadata.yaml's list) as the YAML text of the channel metadata."""
    return yaml.safe_dump(list(qos), default_flow_style=False, sort_keys=False).strip()


@dataclass
class TopicInfo:
    """A recorded topic as metadata.yaml lists it."""

    name: str
    msgtype: str
    digest: str                                # RIHS01 type hash ('' if unknown)
    qos: list = field(default_factory=list)    # offered QoS profiles, metadata.yaml (v9) form
    serialization_format: str = "cdr"


class McapFile:
    """One MCAP file of profile "ros2" whose every prefix on disk is a readable MCAP stream.

    Schemas and channels are written at once, outside chunks. Messages collect in a chunk that
    `flush()` (or a full chunk) writes, with its message index, in one write(); `close()` adds
    the rosbag2 metadata record, the summary and the footer. Chunks are not compressed, as
    rosbag2 writes them by default. An existing file is never overwritten (O_EXCL).
    """

    def __init__(self, path, chunk_size=CHUNK_SIZE, library=LIBRARY):
        if chunk_size < 1:
            raise ValueError(f"chunk_size: must be >= 1 byte, got {chunk_size}")
        self.path = Path(path)
        self.chunk_size = chunk_size
        # Unbuffered: what write() returned from is in the kernel, whatever happens next.
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC,
                           0o644)
        self._offset = 0
        self.schemas = {}    # id -> Schema
        self.channels = {}   # id -> Channel
        self.counts = {}     # channel id -> messages written (flushed or pending)
        self.start_time = self.end_time = None
        self._chunk_indexes = []
        self._new_chunk()
        self._write(MAGIC + _encode(Header(profile="ros2", library=library)))

    def _write(self, data):
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]
        self._offset += len(data)

    def _new_chunk(self):
        self._chunk = RecordBuilder()
        self._index = {}   # channel id -> [(log time, offset in the chunk)]
        self._chunk_start = self._chunk_end = None

    def add_schema(self, name, encoding, data):
        """Write a schema record now; return its id."""
        schema = Schema(id=len(self.schemas) + 1, name=name, encoding=encoding, data=data)
        self._write(_encode(schema))
        self.schemas[schema.id] = schema
        return schema.id

    def add_channel(self, topic, schema_id, message_encoding, metadata):
        """Write a channel record now; return its id."""
        if schema_id and schema_id not in self.schemas:
            raise KeyError(f"schema_id: {schema_id} not written (1..{len(self.schemas)})")
        channel = Channel(id=len(self.channels) + 1, topic=topic, schema_id=schema_id,
                          message_encoding=message_encoding, metadata=dict(metadata))
        self._write(_encode(channel))
        self.channels[channel.id] = channel
        self.counts[channel.id] = 0
        return channel.id

    def write(self, channel_id, log_time, data, publish_time=None, sequence=0):
        """Add one message to the chunk in progress (written when full or by `flush()`)."""
        if channel_id not in self.channels:
            raise KeyError(f"channel_id: {channel_id} not written (1..{len(self.channels)})")
        offset = self._chunk.count
        Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                publish_time=log_time if publish_time is None else publish_time,
                data=data).write(self._chunk)
        self._index.setdefault(channel_id, []).append((log_time, offset))
        if self._chunk_start is None:
            self._chunk_start = self._chunk_end = log_time
        self._chunk_start = min(self._chunk_start, log_time)
        self._chunk_end = max(self._chunk_end, log_time)
        self.start_time = log_time if self.start_time is None else min(self.start_time, log_time)
        self.end_time = log_time if self.end_time is None else max(self.end_time, log_time)
        self.counts[channel_id] += 1
        if self._chunk.count >= self.chunk_size:
            self.flush()

    def flushed_counts(self):
        """{channel id: messages on disk} (without the chunk in progress)."""
        return {cid: n - len(self._index.get(cid, ())) for cid, n in self.counts.items()}

    def flush(self):
        """Write the chunk in progress and its message index; return its message count."""
        if self._chunk_start is None:
            return 0
        body = self._chunk.end()
        builder = RecordBuilder()
        Chunk(compression="", data=body, message_start_time=self._chunk_start,
              message_end_time=self._chunk_end, uncompressed_crc=zlib.crc32(body),
              uncompressed_size=len(body)).write(builder)
        chunk_length = builder.count
        offsets = {}
        for cid in sorted(self._index):
            offsets[cid] = self._offset + builder.count
            MessageIndex(channel_id=cid, records=self._index[cid]).write(builder)
        data = builder.end()
        index = ChunkIndex(message_start_time=self._chunk_start, message_end_time=self._chunk_end,
                           chunk_start_offset=self._offset, chunk_length=chunk_length,
                           message_index_offsets=offsets,
                           message_index_length=len(data) - chunk_length, compression="",
                           compressed_size=len(body), uncompressed_size=len(body))
        count = sum(len(v) for v in self._index.values())
        # One write() for the chunk and its index: a kill leaves all of it or none of it.
        self._write(data)
        self._chunk_indexes.append(index)
        self._new_chunk()
        return count

    def close(self, metadata=()):
        """Flush, then write `metadata` ((name, {key: value}) records), summary and footer."""
        self.flush()
        tail = RecordBuilder()
        metadata_indexes = []
        for name, values in metadata:
            start = self._offset + tail.count
            Metadata(name=name, metadata=dict(values)).write(tail)
            metadata_indexes.append(MetadataIndex(offset=start, name=name,
                                                  length=self._offset + tail.count - start))
        DataEnd(data_section_crc=0).write(tail)
        summary_start = self._offset + tail.count
        summary = RecordBuilder()
        groups = []

        def group(opcode, records):
            begin = summary.count
            for record in records:
                record.write(summary)
            if records:
                groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                            group_length=summary.count - begin))

        group(Opcode.SCHEMA, list(self.schemas.values()))
        group(Opcode.CHANNEL, list(self.channels.values()))
        group(Opcode.STATISTICS, [Statistics(
            message_count=sum(self.counts.values()), schema_count=len(self.schemas),
            channel_count=len(self.channels), attachment_count=0,
            metadata_count=len(metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self.start_time or 0, message_end_time=self.end_time or 0,
            channel_message_counts=dict(self.counts))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.METADATA_INDEX, metadata_indexes)
        offsets_start = summary_start + summary.count
        for offset in groups:
            offset.write(summary)
        summary_data = summary.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start),
                         zlib.crc32(summary_data))
        footer = _encode(Footer(summary_start=summary_start, summary_offset_start=offsets_start,
                                summary_crc=crc))
        self._write(tail.end() + summary_data + footer + MAGIC)
        os.fsync(self._fd)
        self.abort()

    def abort(self):
        """Close the file as it is (no summary: readers see a cut-short file)."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)


def bag_metadata(mcap_name, topics, counts, start_time=None, end_time=None, custom_data=None):
    """metadata.yaml of a one-file rosbag2 bag (version 9), as rosbag2 Jazzy writes it.

    `topics`: {channel id: TopicInfo}; `counts`: {channel id: messages}.
    """
    total = sum(counts.get(cid, 0) for cid in topics)
    start = start_time if total and start_time is not None else 0
    duration = max(0, end_time - start_time) if total and end_time is not None else 0
    return {"rosbag2_bagfile_information": {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "relative_file_paths": [mcap_name],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.msgtype,
                                "serialization_format": t.serialization_format,
                                "offered_qos_profiles": list(t.qos),
                                "type_description_hash": t.digest},
             "message_count": counts.get(cid, 0)}
            for cid, t in topics.items()],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": mcap_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total}],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": "jazzy",
    }}


def _yaml_text(data):
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


def write_metadata(folder, metadata, durable=False):
    """Replace `folder`/metadata.yaml in one rename (readers see the old or the new file)."""
    tmp = Path(folder) / METADATA_TMP
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(_yaml_text(metadata))
        if durable:
            fh.flush()
            os.fsync(fh.fileno())
    os.replace(tmp, Path(folder) / "metadata.yaml")


class BagWriter:
    """A rosbag2 bag folder with one MCAP file, readable at every moment (see the module doc).

    `flush()` is the caller's to call every FLUSH_PERIOD; a full chunk is written by itself.
    """

    def __init__(self, path, chunk_size=CHUNK_SIZE):
        self.path = Path(path)
        self.path.mkdir(mode=0o755)  # FileExistsError: a bag is never written into twice
        self.mcap = McapFile(self.path / f"{self.path.name}.mcap", chunk_size)
        self.topics = {}       # channel id -> TopicInfo
        self._schema_ids = {}  # msgtype -> schema id
        self._marker = {RECORDING_KEY: f"pid {os.getpid()} on {socket.gethostname()} since "
                                       f"{time.strftime('%Y-%m-%dT%H:%M:%S%z')}"}
        self._stale = False
        self._update_metadata()

    def add_topic(self, topic, msgtype, msgdef, digest, qos, serialization_format="cdr"):
        """Write the schema (once per type) and the channel of a topic now; return its id."""
        if msgtype not in self._schema_ids:
            encoding = "ros2idl" if msgdef.startswith(f"{_SEPARATOR}\nIDL: ") else "ros2msg"
            self._schema_ids[msgtype] = self.mcap.add_schema(msgtype, encoding, msgdef.encode())
        cid = self.mcap.add_channel(topic, self._schema_ids[msgtype], serialization_format,
                                    {"offered_qos_profiles": _qos_text(qos),
                                     "topic_type_hash": digest})
        self.topics[cid] = TopicInfo(topic, msgtype, digest, list(qos), serialization_format)
        self._update_metadata()
        return cid

    def write(self, channel_id, log_time, data, publish_time=None):
        """Add one message (on disk at the next flush or when the chunk is full)."""
        self.mcap.write(channel_id, log_time, data, publish_time)
        self._stale = True

    def flush(self):
        """Write the chunk in progress, then metadata.yaml if anything changed."""
        self.mcap.flush()
        if self._stale:
            self._update_metadata()

    def _metadata(self, counts, custom_data):
        return bag_metadata(self.mcap.path.name, self.topics, counts, self.mcap.start_time,
                            self.mcap.end_time, custom_data)

    def _update_metadata(self):
        # The counts of what is on disk: the chunk in progress is not there yet.
        write_metadata(self.path, self._metadata(self.mcap.flushed_counts(), self._marker))
        self._stale = False

    def close(self):
        """Write the summary and footer, then the final metadata.yaml."""
        self.mcap.flush()
        metadata = self._metadata(self.mcap.counts, None)
        self.mcap.close([("rosbag2", {"serialized_metadata": _yaml_text(
            metadata["rosbag2_bagfile_information"]).strip()})])
        write_metadata(self.path, metadata, durable=True)

    @property
    def counts(self):
        """{topic: messages written}."""
        return {t.name: self.mcap.counts[cid] for cid, t in self.topics.items()}


# --- recording ----------------------------------------------------------------------------

def record(bag_path, topics=None, all_topics=False, duration=None, log=print,
           node_name="srb_jump_recorder", poll_period=0.25, flush_period=FLUSH_PERIOD):
    """Record topics to a new MCAP bag at `bag_path` until SIGINT/SIGTERM or `duration` [s].

    `topics`: names to record (default `DEFAULT_TOPICS`); `all_topics`: every topic that
    appears instead. Topics are subscribed as soon as a publisher appears in the graph, with a
    QoS that matches it (transient_local for the latched plan). The bag is on disk from the
    start and written every `flush_period` [s]; it is closed cleanly on every exit path a
    Python process has. Returns {topic: message count}.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    bag_path = Path(bag_path)
    if bag_path.exists():
        raise FileExistsError(f"output '{bag_path}' exists already; choose a new bag path")
    if duration is not None and duration <= 0:
        raise ValueError(f"duration: must be > 0 s, got {duration}")
    if not 0 < flush_period <= 1.0:
        raise ValueError(f"flush_period: must be in (0, 1] s, got {flush_period}")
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
    writer = None
    subscribed, skipped, keep = {}, set(), []
    try:
        writer = BagWriter(bag_path)
        log(f"writing {bag_path} (chunks flushed every {flush_period:g} s)")
        start = time.monotonic()
        next_poll = 0.0
        next_flush = start + flush_period
        announced_wait = False
        while not stop and context.ok():
            now = time.monotonic()
            if duration is not None and now - start >= duration:
                break
            if now >= next_flush:
                writer.flush()
                next_flush = now + flush_period
            if now >= next_poll:
                next_poll = now + poll_period
                _discover(node, store, writer, wanted, subscribed, skipped, keep, log)
                missing = [t for t in (wanted or []) if t not in subscribed and t not in skipped]
                if missing and not announced_wait and now - start > 2.0:
                    log(f"waiting for: {' '.join(missing)}")
                    announced_wait = True
            # Short slices: the flush above must not wait for a quiet topic.
            executor.spin_once(timeout_sec=min(0.05, flush_period / 5))
    finally:
        try:
            if writer is not None:
                writer.close()
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    counts = writer.counts
    total = sum(counts.values())
    log(f"wrote {total} messages on {len(counts)} topics to {bag_path}")
    for topic, n in counts.items():
        log(f"  {topic}: {n}")
    return counts


def _discover(node, store, writer, wanted, subscribed, skipped, keep, log):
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
        offered = dump_qos_v9([to_rosbags_qos(p.qos_profile) for p in publishers])
        channel = writer.add_topic(topic, msgtype, msgdef, digest, offered)

        # Two parameters: rclpy passes the message info (the sender's timestamp).
        def write(data, info, *, channel=channel):
            now = time.time_ns()
            writer.write(channel, now, data, publish_time=info.get("source_timestamp") or now)

        qos = _subscription_qos(publishers)
        keep.append(node.create_subscription(cls, topic, write, qos, raw=True))
        subscribed[topic] = msgtype
        log(f"recording {topic} [{msgtype}] {qos.reliability.name.lower()} "
            f"{qos.durability.name.lower()}")


# --- reading back and recovery ------------------------------------------------------------

class BagFormatError(ValueError):
    """Not a bag, or not one that can be checked or repaired; the message names the path."""


@dataclass
class BagState:
    """What is on disk for a bag: its files, and why it is not a complete bag (if it is not)."""

    path: Path                 # what to read: the bag folder, or a lone .mcap file
    files: list                # its MCAP files
    standalone: bool           # a .mcap file outside any bag folder
    complete: bool             # every MCAP file ends with its summary, footer and magic
    problem: str = None        # why the bag is not complete; None: it is
    metadata: dict = None      # metadata.yaml's rosbag2_bagfile_information, when readable

    @property
    def cut_short(self):
        """True when the bag needs recovery: cut short, or its metadata.yaml is stale."""
        return self.problem is not None

    @property
    def recorder(self):
        """'pid N on HOST since ...' of a recorder that has not closed the bag, else None."""
        return ((self.metadata or {}).get("custom_data") or {}).get(RECORDING_KEY)


def _mcap_complete(path):
    """True if `path` ends with an MCAP footer and magic; BagFormatError if it is no MCAP."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(8)
            if size >= 8 + _FOOTER_SIZE:
                fh.seek(size - _FOOTER_SIZE)
            tail = fh.read(_FOOTER_SIZE)
    except OSError as exc:
        raise BagFormatError(f"cannot read '{path}': {exc.strerror}") from None
    if size == 0:
        raise BagFormatError(f"'{path}' is empty (0 bytes): not an MCAP file")
    if head != MAGIC[:len(head)] or len(head) < len(MAGIC):
        raise BagFormatError(f"'{path}' is not an MCAP file (it starts with {head!r})")
    return (size >= 8 + _FOOTER_SIZE and tail[-8:] == MAGIC and tail[0] == Opcode.FOOTER
            and tail[1:9] == struct.pack("<Q", 20))


def _read_metadata(folder):
    """(rosbag2_bagfile_information, None) or (None, what is wrong with metadata.yaml)."""
    path = folder / "metadata.yaml"
    if not path.is_file():
        return None, "metadata.yaml is missing"
    try:
        info = safe_io.load_yaml(path, "bag metadata")["rosbag2_bagfile_information"]
        files = info["relative_file_paths"]
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            raise TypeError("relative_file_paths is not a list of file names")
        int(info["message_count"])
    except (OSError, KeyError, TypeError, ValueError) as exc:  # InputFileError: a ValueError
        return None, f"metadata.yaml is unreadable ({type(exc).__name__}: {str(exc)[:200]})"
    return info, None


def _message_count(path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    return summary.statistics.message_count if summary and summary.statistics else None


def inspect_bag(path):
    """The `BagState` of a bag folder or .mcap file; BagFormatError when there is no bag."""
    path = Path(path)
    if not path.exists():
        raise BagFormatError(f"no such bag '{path}'")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagFormatError(f"'{path}' is not a rosbag2 bag (a folder) or its .mcap file")
        info, _ = _read_metadata(path.parent)
        if info is None or path.name not in [Path(f).name for f in info["relative_file_paths"]]:
            complete = _mcap_complete(path)
            return BagState(path, [path], True, complete,
                            None if complete else f"{path.name} has no summary or footer: "
                                                  f"the recording was cut short")
        path = path.parent
    if not path.is_dir():
        raise BagFormatError(f"'{path}' is not a rosbag2 bag (a folder) or its .mcap file")
    info, problem = _read_metadata(path)
    if info is not None:
        files = [path / Path(f).name for f in info["relative_file_paths"]]
        missing = [f.name for f in files if not f.is_file()]
        if missing:
            raise BagFormatError(f"'{path}': metadata.yaml names {', '.join(missing)}, "
                                 f"which is missing")
        if not files:
            raise BagFormatError(f"'{path}': metadata.yaml names no file")
    else:
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagFormatError(f"'{path}' is not a rosbag2 bag (no metadata.yaml and no "
                                 f".mcap file)")
    if info is not None and info.get("storage_identifier", "mcap") != "mcap":
        # Another storage (sqlite3): nothing here can judge it; readers take it as it is.
        return BagState(path, files, False, True, None, info)
    cut = [f.name for f in files if not _mcap_complete(f)]
    state = BagState(path, files, False, not cut, problem, info)
    if cut:
        state.problem = (f"{', '.join(cut)} has no summary or footer: the recording was cut "
                         f"short")
    elif state.recorder:
        state.problem = "metadata.yaml was not updated when the bag was closed"
    elif info is not None and len(files) == 1:
        count = _message_count(files[0])
        if count is not None and count != int(info["message_count"]):
            state.problem = (f"metadata.yaml counts {info['message_count']} messages, "
                             f"{files[0].name} holds {count}")
    return state


def _alive(pid):
    """True if process `pid` runs on this machine (a zombie does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def recorder_alive(state):
    """The pid of a live recorder still writing this bag on this machine, else None."""
    words = (state.recorder or "").split()
    if len(words) >= 4 and words[0] == "pid" and words[1].isdigit() and int(words[1]) > 0 \
            and words[2] == "on" and words[3] == socket.gethostname() and _alive(int(words[1])):
        return int(words[1])
    return None


def _parse(opcode, body):
    """The records of one complete MCAP record (a chunk's content for a chunk)."""
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.CHUNK:
        return breakup_chunk(Chunk.read(stream), validate_crc=True)
    if opcode == Opcode.SCHEMA:
        return [Schema.read(stream)]
    if opcode == Opcode.CHANNEL:
        return [Channel.read(stream)]
    return [Message.read(stream, len(body))]


def scan_mcap(path, stats):
    """Yield the schemas, channels and messages of an MCAP file's data section, in order.

    Reads record by record and stops before the first one the file does not hold whole (the
    end of a cut-short file) or that cannot be parsed. A chunk that fails its CRC is skipped.
    `stats` gets: size, end (offset after the last record read), bad_chunks.
    """
    stats.update(size=0, end=len(MAGIC), bad_chunks=0)
    with open(path, "rb") as fh:
        size = stats["size"] = os.fstat(fh.fileno()).st_size
        if size <= len(MAGIC):
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
            pos = len(MAGIC)
            while pos + 9 <= size:
                opcode = data[pos]
                (length,) = struct.unpack_from("<Q", data, pos + 1)
                end = pos + 9 + length
                # Opcode 0 is reserved: zeros where the file was extended but never written.
                if opcode == 0 or end > size:
                    break
                if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                    stats["end"] = end
                    break
                if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK):
                    try:
                        records = _parse(opcode, data[pos + 9:end])
                    except (McapError, ValueError, struct.error, UnicodeDecodeError,
                            zlib.error, RuntimeError) as exc:
                        if opcode != Opcode.CHUNK or isinstance(exc, EndOfFile):
                            break
                        stats["bad_chunks"] += 1
                        records = []
                    yield from records
                pos = stats["end"] = end


def _schema_hash(schema):
    """RIHS01 of a ros2msg schema, computed from its text ('' if that is not possible)."""
    try:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(schema.data.decode(), schema.name))
        return store.hash_rihs01(schema.name)
    except Exception:  # noqa: BLE001 - any definition rosbags cannot parse: no hash
        return ""


def _topic_info(channel, schema, old_topics):
    msgtype = schema.name if schema else ""
    old = old_topics.get(channel.topic, {})
    try:
        qos = safe_io.parse_yaml(channel.metadata.get("offered_qos_profiles", ""),
                                 "channel QoS", channel.topic) or []
    except ValueError:
        qos = []
    if not isinstance(qos, list):
        qos = []
    digest = (channel.metadata.get("topic_type_hash") or old.get("type_description_hash")
              or (_schema_hash(schema) if schema and schema.encoding == "ros2msg" else ""))
    return TopicInfo(channel.topic, msgtype, digest, qos or old.get("offered_qos_profiles", []),
                     channel.message_encoding)


def rebuild_mcap(src, dst, old_metadata=None, name=None):
    """Copy every complete record of MCAP file `src` into a new, complete file `dst`.

    `old_metadata` (the bag's metadata.yaml, if any) fills in what the channels lack; `name`
    is the file name the returned metadata gives the copy (default: `dst`'s). Returns
    (metadata.yaml dict of the copy, scan stats). `dst` is removed on failure.
    """
    stats = {}
    old_topics = {t["topic_metadata"]["name"]: t["topic_metadata"]
                  for t in (old_metadata or {}).get("topics_with_message_count") or []
                  if isinstance(t, dict) and "topic_metadata" in t}
    out = McapFile(dst, library=f"{LIBRARY}; recovered")
    try:
        schemas, schema_ids, channel_ids, topics = {}, {}, {}, {}
        orphans = 0
        for record in scan_mcap(src, stats):
            if isinstance(record, Schema):
                schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                if record.id in channel_ids:
                    continue
                schema = schemas.get(record.schema_id)
                if schema is not None and schema.id not in schema_ids:
                    schema_ids[schema.id] = out.add_schema(schema.name, schema.encoding,
                                                           schema.data)
                cid = out.add_channel(record.topic, schema_ids.get(record.schema_id, 0),
                                      record.message_encoding, record.metadata)
                channel_ids[record.id] = cid
                topics[cid] = _topic_info(record, schema, old_topics)
            elif isinstance(record, Message):
                cid = channel_ids.get(record.channel_id)
                if cid is None:
                    orphans += 1  # its channel was never written: nothing can decode it
                    continue
                out.write(cid, record.log_time, record.data, record.publish_time,
                          record.sequence)
        stats["orphans"] = orphans
        metadata = bag_metadata(name or dst.name, topics, out.counts, out.start_time,
                                out.end_time)
        out.close([("rosbag2", {"serialized_metadata": _yaml_text(
            metadata["rosbag2_bagfile_information"]).strip()})])
    except BaseException:
        out.abort()
        dst.unlink(missing_ok=True)
        raise
    stats["messages"] = sum(out.counts.values())
    stats["topics"] = {t.name: out.counts[cid] for cid, t in topics.items()}
    return metadata, stats


def _single_file(state, action):
    if len(state.files) != 1:
        raise BagFormatError(f"'{state.path}' holds {len(state.files)} MCAP files; {action} "
                             f"handles bags of one file (as srb-jump record writes)")
    return state.files[0]


def recover_copy(state, folder):
    """Write a complete copy of the cut-short bag `state` into the new bag folder `folder`."""
    src = _single_file(state, "reading a cut-short bag")
    folder = Path(folder)
    folder.mkdir()
    metadata, stats = rebuild_mcap(src, folder / src.name, state.metadata)
    write_metadata(folder, metadata)
    return stats


def recover_bag(path, log=print):
    """Rewrite a cut-short bag in place into a complete one; return the scan stats.

    All or nothing: the new MCAP file and metadata.yaml are written beside the old ones and
    renamed over them once complete (the .mcap first: a stop between the two renames leaves a
    complete file and a stale metadata.yaml, which a second run repairs). A bag that is
    complete is left untouched; one a live recorder still writes is refused.
    """
    state = inspect_bag(path)
    pid = recorder_alive(state)
    if pid is not None and not state.complete:
        raise BagFormatError(f"'{state.path}' is being recorded (pid {pid}); stop the "
                             f"recorder first")
    if not state.cut_short:
        log(f"{state.path}: complete, nothing to do")
        return {"recovered": False}
    src = _single_file(state, "recover")
    tmp = src.with_name(src.name + ".recovering")
    tmp.unlink(missing_ok=True)   # left by a recovery that was itself stopped
    meta_tmp = src.parent / METADATA_TMP
    try:
        metadata, stats = rebuild_mcap(src, tmp, state.metadata, name=src.name)
        if not state.standalone:
            with open(meta_tmp, "w", encoding="utf-8") as fh:
                fh.write(_yaml_text(metadata))
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, src)
        if not state.standalone:
            os.replace(meta_tmp, src.parent / "metadata.yaml")
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    dropped = stats["size"] - stats["end"] if not state.complete else 0
    log(f"{state.path}: {state.problem}")
    log(f"recovered {stats['messages']} messages on {len(stats['topics'])} topics"
        + (f"; dropped the last {dropped} bytes (an unfinished chunk)" if dropped else "")
        + (f"; skipped {stats['bad_chunks']} chunks that failed their CRC"
           if stats["bad_chunks"] else ""))
    for topic, n in stats["topics"].items():
        log(f"  {topic}: {n}")
    return dict(stats, recovered=True, dropped_bytes=dropped, problem=state.problem)
