"""Any bytes on any input: every node keeps running, keeps answering, and counts what it refused.

Real DDS on loopback. Topics are fuzzed with an ordinary publisher (rclpy publishes bytes as a
serialized message). A service's request topic (`rq/<service>Request`) cannot be named through
rcl (every name is made absolute, `/rq/...`, and so matches nothing), so `RawWriter` creates the
DDS writer through the rmw directly, as any participant in the domain could. Its samples carry no
related sample identity (a client's would): the servers take them and answer into the void.

Samples per input: the 4-byte `00 01 00 00`, a few oversized ones (MBs), random bytes,
truncations and bit flips of a valid sample. Writers refuse samples above the maximum size of a
bounded type (Float64, Empty, Trigger): those are counted as not sent.

The six parameter services whose requests carry sequences (every rclpy node has them) get the
4-byte sample and bytes that are no CDR at all, not the full corpus: the rmw's service take
allocates a sequence at whatever length it reads before it checks the bytes are there (a 25-byte
request cost about 1 GB and 2 s; 100 fuzzed ones stalled a node for minutes), which no node code
can intercept. One such request of modest size (2**20 names, about 60 MB) is sent on purpose,
and well-typed but invalid requests (a parameter type that does not exist) through a client.
"""

import contextlib
import ctypes
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.type_support import check_for_type_support
from ros_helpers import call_service, ros_node, ros_process, spin_until
from srb_jump_msgs.msg import JumpResult, JumpTrajectory, SimStatus
from srb_jump_msgs.srv import PlanJump
from std_msgs.msg import Empty, Float64
from std_srvs.srv import Trigger

from srb_jump_ros.guard import GuardedExecutor, LogLimiter, Refusals

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).with_name("golden") / "default_vertical_plan.json"
SAMPLES = 1000
BAD = b"\x00\x01\x00\x00"  # the sample that used to kill sim_node, latched or not
OVERSIZED = (1 << 20, 5 << 19, 4 << 20)  # bytes; 2.5 MB and 4 MB are above the plan gate's 2 MB
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
STANDING = ("STANDING", "ARMED")  # balancing on its wheels, with or without a plan
NOT_CDR = 50  # samples of bytes that are no CDR, per parameter service with sequences


# ------------------------------------------------------------------------- a raw DDS writer
class _Time(ctypes.Structure):
    _fields_ = [("sec", ctypes.c_uint64), ("nsec", ctypes.c_uint64)]


class _Qos(ctypes.Structure):  # rmw_qos_profile_t (rmw/types.h, Jazzy)
    _fields_ = [("history", ctypes.c_int), ("depth", ctypes.c_size_t),
                ("reliability", ctypes.c_int), ("durability", ctypes.c_int),
                ("deadline", _Time), ("lifespan", _Time), ("liveliness", ctypes.c_int),
                ("liveliness_lease_duration", _Time),
                ("avoid_ros_namespace_conventions", ctypes.c_bool)]


class _PublisherOptions(ctypes.Structure):  # rmw_publisher_options_t
    _fields_ = [("rmw_specific_publisher_payload", ctypes.c_void_p),
                ("require_unique_network_flow_endpoints", ctypes.c_int)]


class _Allocator(ctypes.Structure):  # rcutils_allocator_t
    _fields_ = [(name, ctypes.c_void_p) for name in
                ("allocate", "deallocate", "reallocate", "zero_allocate", "state")]


class _Bytes(ctypes.Structure):  # rmw_serialized_message_t (rcutils_uint8_array_t)
    _fields_ = [("buffer", ctypes.c_void_p), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


def _loaded_library(name):
    """A shared library this process has loaded (rclpy's wheels load them by path)."""
    with open("/proc/self/maps") as maps:
        for line in maps:
            path = line.split()[-1]
            if path.endswith("/" + name):
                return ctypes.CDLL(path)
    raise RuntimeError(f"{name} is not loaded")


class RawWriter:
    """A DDS writer on the exact DDS topic `dds_topic` (no ROS prefix) that writes any bytes."""

    def __init__(self, node, msg_type, dds_topic, depth=100, latched=False):
        check_for_type_support(msg_type)
        capsule = msg_type._TYPE_SUPPORT
        api = ctypes.pythonapi
        api.PyCapsule_GetName.restype, api.PyCapsule_GetName.argtypes = (
            ctypes.c_char_p, [ctypes.py_object])
        api.PyCapsule_GetPointer.restype, api.PyCapsule_GetPointer.argtypes = (
            ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p])
        type_support = api.PyCapsule_GetPointer(capsule, api.PyCapsule_GetName(capsule))
        rcl = _loaded_library("librcl.so")
        rcl.rcl_node_get_rmw_handle.restype = ctypes.c_void_p
        rcl.rcl_node_get_rmw_handle.argtypes = [ctypes.c_void_p]
        self.rmw = rmw = _loaded_library("librmw_fastrtps_cpp.so")
        rmw.rmw_create_publisher.restype = ctypes.c_void_p
        rmw.rmw_create_publisher.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_char_p,
                                             ctypes.POINTER(_Qos),
                                             ctypes.POINTER(_PublisherOptions)]
        rmw.rmw_publish_serialized_message.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Bytes),
                                                       ctypes.c_void_p]
        rmw.rmw_destroy_publisher.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        rmw.rmw_publisher_count_matched_subscriptions.argtypes = [
            ctypes.c_void_p, ctypes.POINTER(ctypes.c_size_t)]
        self.rmw_node = rcl.rcl_node_get_rmw_handle(node.handle.pointer)
        # keep last, reliable, volatile (transient_local if latched), automatic liveliness;
        # avoid: the topic name as given
        qos = _Qos(history=1, depth=depth, reliability=1, durability=1 if latched else 2,
                   liveliness=1, avoid_ros_namespace_conventions=True)
        self.handle = rmw.rmw_create_publisher(self.rmw_node, type_support, dds_topic.encode(),
                                               ctypes.byref(qos),
                                               ctypes.byref(_PublisherOptions()))
        if not self.handle:
            raise RuntimeError(f"rmw_create_publisher failed for {dds_topic}")

    def publish(self, data):
        """Write `data` as one serialized sample; RuntimeError if the writer refuses it."""
        buffer = ctypes.create_string_buffer(bytes(data), len(data))
        sample = _Bytes(ctypes.cast(buffer, ctypes.c_void_p), len(data), len(data))
        if self.rmw.rmw_publish_serialized_message(self.handle, ctypes.byref(sample), None):
            raise RuntimeError(f"the writer refused a {len(data)}-byte sample")

    def matched(self):
        """Number of DDS readers this writer has matched."""
        count = ctypes.c_size_t(0)
        if self.rmw.rmw_publisher_count_matched_subscriptions(self.handle, ctypes.byref(count)):
            raise RuntimeError("rmw_publisher_count_matched_subscriptions failed")
        return count.value

    def wait_matched(self, settle=0.1, timeout=10.0):
        """Wait until the writer has matched a reader (the server's), then `settle` seconds.

        The writer is not in the rcl graph to wait for. The reader matches the writer about
        when the writer matches the reader; `settle` is the margin for that (a sample a
        volatile reader gets before it has matched the writer is lost). Where one sample must
        arrive, the margin is the 0.5 s the whole wait used to be.
        """
        deadline = time.monotonic() + timeout
        while not self.matched():
            if time.monotonic() > deadline:
                raise AssertionError(f"no reader matched the raw writer in {timeout} s")
            time.sleep(0.01)
        time.sleep(settle)

    def close(self):
        """Destroy the writer (before its node)."""
        if self.handle:
            self.rmw.rmw_destroy_publisher(self.rmw_node, self.handle)
            self.handle = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def request_writer(node, srv_type, service):
    """A RawWriter on the request topic of `service` (absolute name, e.g. /sim/reset)."""
    return RawWriter(node, srv_type.Request, f"rq{service}Request")


# ------------------------------------------------------------------------------ the samples
def corpus(valid, n=SAMPLES, seed=0, oversized=OVERSIZED):
    """`n` samples: the 4-byte one, oversized ones, random bytes, truncations and bit flips."""
    rnd = random.Random(seed)
    samples = [BAD] + [rnd.randbytes(size) for size in oversized]
    rest = n - len(samples)
    for i in range(rest):
        kind = i % 3
        if kind == 0:  # random bytes, mostly short, some with a valid CDR header
            data = rnd.randbytes(rnd.choice((rnd.randint(0, 16), rnd.randint(0, 256),
                                             rnd.randint(0, 8192))))
            if data and rnd.random() < 0.5:
                data = b"\x00\x01\x00\x00" + data
        elif kind == 1:  # a valid sample cut short
            data = valid[:rnd.randrange(len(valid))]
        else:  # a valid sample with 1 to 3 bits flipped
            data = bytearray(valid)
            for _ in range(rnd.randint(1, 3)):
                bit = rnd.randrange(8 * len(data))
                data[bit // 8] ^= 1 << (bit % 8)
            data = bytes(data)
        samples.append(data)
    return samples


def undecodable(samples, msg_type):
    """The samples that are no `msg_type` message (what a raw subscriber must refuse)."""
    bad = []
    with c_stderr():  # the typesupport's complaints: not this test's output
        for data in samples:
            try:
                deserialize_message(data, msg_type)
            except Exception:  # noqa: BLE001
                bad.append(data)
    return bad


@contextlib.contextmanager
def c_stderr():
    """Capture what C code writes to file descriptor 2; yields a function: the text so far."""
    with tempfile.TemporaryFile() as capture:
        saved = os.dup(2)
        os.dup2(capture.fileno(), 2)
        try:
            def text():
                capture.seek(0)
                return capture.read().decode(errors="replace")
            yield text
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def send(publish, samples, burst=10, pause=0.01, pace=None):
    """Publish `samples` in bursts; (sent, refused by the writer, seconds).

    pace(sample): seconds to wait after that sample instead (bursts of 1).

    Empty samples go last: after one, Fast DDS delivers nothing more from that writer to that
    reader (the reader still hears every other writer).
    """
    sent, unsendable, start = [], [], time.monotonic()
    samples = [d for d in samples if d] + [d for d in samples if not d]
    for i, data in enumerate(samples):
        try:
            publish(data)
        except Exception:  # noqa: BLE001 - too big for a bounded type, or empty
            unsendable.append(data)
        else:
            sent.append(data)
        if pace is not None:
            time.sleep(pace(data))
        elif (i + 1) % burst == 0:
            time.sleep(pause)  # lets the reader take them: its history is only so deep
    return sent, unsendable, time.monotonic() - start


def wait(executor, seconds):
    """Spin the test node for `seconds`."""
    end = time.monotonic() + seconds
    spin_until(executor, lambda: time.monotonic() > end, seconds + 1.0)


def alive(proc, log):
    assert proc.poll() is None, f"exit {proc.returncode}\n{log.read_text()[-4000:]}"


def report(rows, title):
    """Print a table of what was sent (shown with pytest -s).

    'to refuse': sent samples that do not decode, and on /stand_height values out of range.
    """
    print(f"\n{title}")
    print(f"  {'input':56s} {'samples':>7s} {'sent':>5s} {'not sent':>8s} {'to refuse':>11s}"
          f" {'seconds':>7s}")
    for name, n, sent, unsendable, bad, seconds in rows:
        print(f"  {name:56s} {n:7d} {sent:5d} {unsendable:8d} {bad:11d} {seconds:7.2f}")


def golden_msg(plan_id):
    from srb_jump_planner.plan import load_plan
    from srb_jump_ros.msg_convert import plan_to_msg

    msg = plan_to_msg(load_plan(str(GOLDEN)))
    msg.plan_id = plan_id
    return msg


def parameter_services(node_name):
    """(service name, srv type, a valid request) of the services every rclpy node serves."""
    import rcl_interfaces.srv as srv
    from rcl_interfaces.msg import Parameter, ParameterValue
    from type_description_interfaces.srv import GetTypeDescription

    names = ["use_sim_time"]
    # An undeclared name: a bit flip of it is undeclared too, so no fuzzed request sets anything.
    undeclared = [Parameter(name="fuzz_undeclared", value=ParameterValue(type=3, double_value=1.0))]
    requests = [(srv.DescribeParameters, dict(names=names)), (srv.GetParameters, dict(names=names)),
                (srv.GetParameterTypes, dict(names=names)), (srv.ListParameters, dict(depth=1)),
                (srv.SetParameters, dict(parameters=undeclared)),
                (srv.SetParametersAtomically, dict(parameters=undeclared)),
                (GetTypeDescription, dict(type_name="std_msgs/msg/Float64"))]
    return [(f"/{node_name}/{_snake(t.__name__)}", t, t.Request(**fields))
            for t, fields in requests]


def _snake(name):
    """GetParameterTypes -> get_parameter_types."""
    return "".join("_" + c.lower() if c.isupper() else c for c in name).lstrip("_")


def fuzz_services(node, services, rows, n=SAMPLES, seed=0):
    """Send `n` samples to the request topic of each (name, type, valid request)."""
    for i, (name, srv_type, request) in enumerate(services):
        with request_writer(node, srv_type, name) as writer:
            writer.wait_matched()
            samples = corpus(serialize_message(request), n, seed=seed + i)
            sent, unsendable, seconds = send(writer.publish, samples)
            bad = len(undecodable(sent, srv_type.Request))
            rows.append((name + " (request)", len(samples), len(sent), len(unsendable), bad,
                         seconds))
            time.sleep(0.2)  # taken before the writer goes


def not_cdr(rnd):
    """Random bytes whose first two (the encapsulation) name no CDR flavour: refused at once."""
    return bytes([rnd.randint(1, 255)]) + rnd.randbytes(rnd.randint(1, 256))


def fuzz_parameter_services(node, node_name, rows, seed=0):
    """The parameter services: ~/get_type_description the whole corpus, the rest no CDR."""
    services = parameter_services(node_name)
    fuzz_services(node, services[-1:], rows, seed=seed)
    rnd = random.Random(seed)
    for name, srv_type, _ in services[:-1]:
        with request_writer(node, srv_type, name) as writer:
            writer.wait_matched()
            samples = [BAD] + [not_cdr(rnd) for _ in range(NOT_CDR)]
            sent, unsendable, seconds = send(writer.publish, samples)
            rows.append((name + " (request, no CDR)", len(samples), len(sent), len(unsendable),
                         len(undecodable(sent, srv_type.Request)), seconds))
            time.sleep(0.2)


def invalid_parameter_requests(executor, node, node_name, proc, log):
    """Well-typed requests rclpy's own handlers fail on: the node refuses them and goes on."""
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import SetParameters, SetParametersAtomically

    no_such_type = [Parameter(name="rearm", value=ParameterValue(type=35))]
    for srv_type, name in ((SetParameters, "set_parameters"),
                           (SetParametersAtomically, "set_parameters_atomically")):
        client = node.create_client(srv_type, f"/{node_name}/{name}")
        assert spin_until(executor, client.service_is_ready, 20, proc)
        future = client.call_async(srv_type.Request(parameters=no_such_type))
        # No answer comes: rclpy's handler raised ValueError, and the node logs the refusal.
        assert spin_until(executor, lambda name=name: f"{name} rejected: its handler failed: "
                          "ValueError" in log.read_text(), 30, proc), log.read_text()[-3000:]
        assert not future.done()
        node.destroy_client(client)


def get_parameter(executor, node, node_name, name, proc, timeout=20):
    from rcl_interfaces.srv import GetParameters

    client = node.create_client(GetParameters, f"/{node_name}/get_parameters")
    answer = call_service(executor, client, GetParameters.Request(names=[name]), timeout, proc)
    node.destroy_client(client)
    return answer.values[0]


# --------------------------------------------------------------------- the guard, in process
def test_log_limiter_lets_one_line_per_cause_through_and_counts_the_rest():
    now = [0.0]
    limit = LogLimiter(interval=10.0, burst=1, clock=lambda: now[0])
    assert limit(("a", "x")) == 0
    assert limit(("a", "x")) is None and limit(("a", "x")) is None
    assert limit(("b", "x")) == 0  # another cause has its own line
    assert limit(("a", "x"), burst=3) == 2  # a bigger share: let through, with the count
    now[0] = 10.0
    assert limit(("a", "x")) == 0
    assert limit(("a", "x")) is None
    now[0] = 25.0
    assert limit(("a", "x")) == 1  # the next window reports what the last one held back


class _Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(text)

    error = info = warning


def test_refusals_log_to_an_rclpy_logger_at_every_level():
    """Two severities from one line of code are refused by rclpy: one call per level."""
    from rclpy.logging import get_logger

    refusals = Refusals(get_logger("guard_test"))
    refusals.refuse("/topic", "a 4-byte sample that is not a Float64", "undecodable")
    assert refusals.log(("plan", "rejected"), "plan 'x' rejected: why", level="error")
    assert refusals.log(("trigger", "ignored"), "ignored", level="info")
    assert refusals.log(("other", "cause"), "warned")
    assert refusals.count == 1 and refusals.last == "/topic: a 4-byte sample that is not a Float64"


def test_a_failing_take_ends_a_plain_loop_and_deafens_the_node_but_not_a_guarded_one(ros_domain):
    """What rclpy does with a take that raises, and what GuardedExecutor makes of it.

    A message class rclpy cannot take makes the take raise, as a deserialisation error of an
    rmw that reports one would. With SingleThreadedExecutor the exception leaves spin_once and
    the node, still alive, hears nothing more: the subscription stays marked as taken and holds
    the default callback group. With GuardedExecutor it is refused and the node goes on.
    """
    for guarded in (False, True):
        _take_failure_case(ros_domain, guarded)


class NotAMessage:  # no type support: taking a sample as this raises
    pass


def _take_failure_case(ros_domain, guarded):
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = rclpy.create_node("guard_test", context=context)
    logger = _Logger()
    refusals = Refusals(logger)
    executor = (GuardedExecutor(refusals, context=context) if guarded
                else SingleThreadedExecutor(context=context))
    executor.add_node(node)
    got, escaped = [], []

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                executor.spin_once(timeout_sec=0.02)
            except Exception as exc:  # noqa: BLE001 - what a plain loop would die of
                escaped.append(exc)

    try:
        sub = node.create_subscription(Float64, "/guard_test", lambda m: got.append(m.data),
                                       RELIABLE)
        # A callback that fails on one value: a handler bug the guard must survive too.
        node.create_subscription(Float64, "/guard_test", lambda m: 1 / (m.data - 3.0), RELIABLE)
        node.create_service(Trigger, "/guard_test_srv",
                            lambda rq, rs: setattr(rs, "success", True) or rs)
        pub = node.create_publisher(Float64, "/guard_test", RELIABLE)
        client = node.create_client(Trigger, "/guard_test_srv")
        assert spin_until(executor, lambda: pub.get_subscription_count() == 2, 10)
        sub.msg_type = NotAMessage
        pub.publish(Float64(data=1.0))
        spin(0.3)
        sub.msg_type = Float64
        pub.publish(Float64(data=3.0))  # the second callback divides by zero
        pub.publish(Float64(data=2.0))
        spin(0.5)
        future = client.call_async(Trigger.Request())
        spin(0.5)
        if not guarded:
            assert escaped and isinstance(escaped[0], AttributeError)
            assert got == [] and not future.done(), "rclpy releases a failed take now"
        else:
            assert not escaped
            assert got == [1.0, 3.0, 2.0]  # the failed take left the sample; taken later
            assert future.done() and future.result().success
            assert refusals.count >= 2
            assert any("could not be taken: AttributeError" in line for line in logger.lines)
            assert any("handler failed: ZeroDivisionError" in line for line in logger.lines)
            assert refusals.last.startswith("/guard_test: ")
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


# ------------------------------------------------------------------------------- sim_node
@pytest.fixture
def sim(ros_env, ros_domain, tmp_path):
    log = tmp_path / "sim.log"
    with ros_process(["-m", "srb_jump_ros.sim_node"], ros_env, log) as proc, \
            ros_node("fuzz_client", ros_domain) as (node, executor):
        status, results = [], []
        node.create_subscription(SimStatus, "/sim/status", status.append, 50)
        node.create_subscription(JumpResult, "/jump_result", results.append, RELIABLE)
        assert spin_until(executor, lambda: status, 60, proc), log.read_text()
        yield dict(node=node, executor=executor, status=status, results=results, proc=proc,
                   log=log)


def fresh_status(sim, timeout=5.0):
    """The first /sim/status published from now on."""
    status, n = sim["status"], len(sim["status"])
    assert spin_until(sim["executor"], lambda: len(status) > n, timeout, sim["proc"]), \
        sim["log"].read_text()[-4000:]
    return status[-1]


def test_sim_node_survives_any_bytes_on_every_input_and_still_jumps(sim):
    from srb_jump_planner.robot import load_robot

    node, ex, proc, log = sim["node"], sim["executor"], sim["proc"], sim["log"]
    start = time.monotonic()
    rows = []
    triggers = node.create_publisher(Empty, "/jump_trigger", RELIABLE)
    heights = node.create_publisher(Float64, "/stand_height", RELIABLE)
    plans = node.create_publisher(JumpTrajectory, "/jump_trajectory", LATCHED)
    assert spin_until(ex, lambda: min(p.get_subscription_count()
                                      for p in (triggers, heights, plans)) > 0, 20, proc)
    before = fresh_status(sim)
    lo, hi = load_robot("wheel_biped").stand_height.min, load_robot("wheel_biped").stand_height.max
    refusable = 0  # what sim_node must refuse and count: undecodable, or a height out of range
    counted = []  # (topic, refusals counted by sim_node, refusable samples sent)

    # Triggers first: nothing is armed, so none of them starts a jump.
    for name, pub, msg_type, valid in (
            ("/jump_trigger", triggers, Empty, Empty()),
            ("/stand_height", heights, Float64, Float64(data=0.18)),
            ("/jump_trajectory", plans, JumpTrajectory, golden_msg("fuzz"))):
        samples = corpus(serialize_message(valid))
        counted_before = fresh_status(sim).rejected_messages
        pace = None
        if msg_type is JumpTrajectory:
            # Depth 1 (latched): one at a time, and time for the gate to check a plan that
            # decodes (~10 ms), or the reader keeps only the last of those that come meanwhile.
            bad_ids = {id(d) for d in undecodable(samples, msg_type)}
            pace = lambda d, bad_ids=bad_ids: 0.003 if id(d) in bad_ids else 0.03  # noqa: E731
        sent, unsendable, seconds = send(pub.publish, samples, pace=pace)
        failing = undecodable(sent, msg_type)
        ids = {id(d) for d in failing}
        decodable = [d for d in sent if id(d) not in ids]
        bad = len(failing)
        if msg_type is JumpTrajectory:  # above the gate's size limit: a refused plan instead
            bad = sum(len(d) <= 2_000_000 for d in failing)
        if msg_type is Float64:
            values = [deserialize_message(d, Float64).data for d in decodable]
            bad += sum(not lo <= v <= hi for v in values)
        refusable += bad
        rows.append((name, len(samples), len(sent), len(unsendable), bad, seconds))
        wait(ex, 0.5)
        counted.append((name, fresh_status(sim).rejected_messages - counted_before, bad))
        alive(proc, log)
        # The reader keeps the last 10 samples (keep-last): on a loaded machine some of a
        # burst are overwritten before sim_node takes them, and those are never seen. The
        # count is exact where nothing is overwritten (the latched test).
        assert (bad == 0 or 1 <= counted[-1][1]) and counted[-1][1] <= bad, counted[-1]
    # The fuzzing writers sent an empty sample last: the commands below come from new writers.
    node.destroy_publisher(heights)
    node.destroy_publisher(triggers)
    heights = node.create_publisher(Float64, "/stand_height", RELIABLE)
    triggers = node.create_publisher(Empty, "/jump_trigger", RELIABLE)
    assert spin_until(ex, lambda: min(p.get_subscription_count() for p in (triggers, heights)),
                      20, proc)
    heights.publish(Float64(data=0.18))  # back at the default height for the jump below

    # Services: /sim/reset and the parameter services. First, that the raw writer reaches a
    # server at all: a valid request through it resets the simulation.
    with request_writer(node, Trigger, "/sim/reset") as writer:
        writer.wait_matched(settle=0.5)
        assert spin_until(ex, lambda: fresh_status(sim).sim_time > 0.5, 10, proc)
        writer.publish(serialize_message(Trigger.Request()))
        assert spin_until(ex, lambda: sim["status"][-1].sim_time < 0.5, 5, proc), \
            "a request from the raw writer did not reach /sim/reset"
    fuzz_services(node, [("/sim/reset", Trigger, Trigger.Request())], rows)
    fuzz_parameter_services(node, "sim_node", rows)
    report(rows, "sim_node")
    for name, n, bad in counted:
        print(f"  {name}: sim_node counted {n} refusals of {bad} refusable samples sent")
    from rcl_interfaces.srv import GetParameters

    with request_writer(node, GetParameters, "/sim_node/get_parameters") as writer:
        writer.wait_matched()
        writer.publish(BAD + (1 << 20).to_bytes(4, "little"))  # 2**20 names, no bytes for them
        wait(ex, 1.0)
    invalid_parameter_requests(ex, node, "sim_node", proc, log)
    refusable += 2  # the two requests rclpy's handlers failed on
    # Everything sent has been served once a request sent now is answered.
    assert get_parameter(ex, node, "sim_node", "rearm", proc, timeout=60).bool_value is True

    # Alive, answering, standing, and counting.
    alive(proc, log)
    wait(ex, 1.0)
    after = fresh_status(sim)
    assert after.mode in STANDING, after.mode
    counted = after.rejected_messages - before.rejected_messages
    print(f"  refusals counted on /sim/status: {counted} of {refusable} refusable samples sent "
          f"(the rest overwritten in a reader's history before the node took them)")
    assert 0 < counted <= refusable
    assert after.last_rejected_message
    reset = node.create_client(Trigger, "/sim/reset")
    assert call_service(ex, reset, Trigger.Request(), 20, proc).success
    log_text = log.read_text()
    assert "Traceback" not in log_text
    assert log_text.count("/jump_trajectory rejected: a ") < 10, "refusals are rate-limited"

    # And it still jumps: a valid plan, armed, triggered, landed.
    plans.publish(golden_msg("after-fuzz"))
    assert spin_until(ex, lambda: sim["status"][-1].armed_plan_id == "after-fuzz", 20, proc), \
        log.read_text()[-4000:]
    n_results = len(sim["results"])
    triggers.publish(Empty())
    assert spin_until(ex, lambda: len(sim["results"]) > n_results, 60, proc), \
        log.read_text()[-4000:]
    result = sim["results"][-1]
    assert result.plan_id == "after-fuzz" and result.success and not result.fell
    alive(proc, log)
    print(f"  sim_node fuzz test: {time.monotonic() - start:.1f} s")


def test_a_latched_bad_sample_does_not_crash_loop_sim_node(ros_env, ros_domain, tmp_path):
    """The 4-byte sample latched before sim_node starts: it comes up, counts it, and goes on."""
    log = tmp_path / "sim.log"
    with ros_node("latching_peer", ros_domain) as (node, ex):
        status = []
        node.create_subscription(SimStatus, "/sim/status", status.append, 50)
        plans = node.create_publisher(JumpTrajectory, "/jump_trajectory", LATCHED)
        plans.publish(BAD)
        with ros_process(["-m", "srb_jump_ros.sim_node"], ros_env, log) as proc:
            assert spin_until(ex, lambda: status and status[-1].rejected_messages >= 1, 60,
                              proc), log.read_text()
            assert status[-1].rejected_messages == 1
            assert status[-1].last_rejected_message.startswith("/jump_trajectory: a 4-byte ")
            assert status[-1].mode in STANDING
            wait(ex, 2.0)
            alive(proc, log)
            # Each refusal is counted, logged or not.
            for count in range(2, 7):
                plans.publish(BAD + bytes(count - 2))
                assert spin_until(ex, lambda n=count: status[-1].rejected_messages == n, 10,
                                  proc)
            heights = node.create_publisher(Float64, "/stand_height", RELIABLE)
            assert spin_until(ex, lambda: heights.get_subscription_count() > 0, 10, proc)
            heights.publish(Float64(data=float("nan")))
            assert spin_until(ex, lambda: status[-1].rejected_messages == 7, 10, proc)
            assert status[-1].last_rejected_message.startswith("/stand_height: ")
            assert status[-1].rejected_plans == 0 and status[-1].mode in STANDING
        text = log.read_text()
        assert text.count("/jump_trajectory rejected: a ") == 1, text  # once per cause
        assert "Traceback" not in text


# ---------------------------------------------------------------------------- planner_node
def test_planner_node_survives_any_bytes_on_its_services_and_still_plans(ros_env, ros_domain,
                                                                         tmp_path):
    log = tmp_path / "planner.log"
    start = time.monotonic()
    with ros_process(["-m", "srb_jump_ros.planner_node"], ros_env, log) as proc, \
            ros_node("fuzz_client", ros_domain) as (node, ex):
        published = []
        node.create_subscription(JumpTrajectory, "/jump_trajectory", published.append, LATCHED)
        client = node.create_client(PlanJump, "/plan_jump")
        assert spin_until(ex, client.service_is_ready, 120, proc), log.read_text()
        # The raw writer reaches the server: a valid request from it is planned and published.
        with request_writer(node, PlanJump, "/plan_jump") as writer:
            writer.wait_matched(settle=0.5)
            writer.publish(serialize_message(PlanJump.Request(height=0.05)))
            assert spin_until(ex, lambda: published, 60, proc), log.read_text()
        # An unknown jump type: a request that decodes is refused at once, not solved.
        valid = PlanJump.Request(jump_type="fuzz", height=0.1, dry_run=True)
        rows = []
        fuzz_services(node, [("/plan_jump", PlanJump, valid)], rows)
        fuzz_parameter_services(node, "planner_node", rows, seed=1)
        report(rows, "planner_node")
        invalid_parameter_requests(ex, node, "planner_node", proc, log)
        alive(proc, log)
        answer = call_service(ex, client, PlanJump.Request(height=0.10), 120, proc)
        assert answer.success, answer.message
        assert get_parameter(ex, node, "planner_node", "solver", proc).string_value
        alive(proc, log)
    assert "Traceback" not in log.read_text()
    print(f"  planner_node fuzz test: {time.monotonic() - start:.1f} s")


# ------------------------------------------------------------------------- keyboard_teleop
def test_keyboard_teleop_survives_any_bytes_on_its_services(ros_env, ros_domain, tmp_path):
    """Its parameter services: its other input, the answers from /sim/reset, takes only answers.

    The rmw drops every response that does not answer this client's own request.
    """
    log = tmp_path / "teleop.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "srb_jump_ros.keyboard_teleop"],
                                stdin=subprocess.PIPE, stdout=out, stderr=subprocess.STDOUT,
                                env=ros_env, cwd=ROOT)
    try:
        with ros_node("fuzz_client", ros_domain) as (node, ex):
            assert spin_until(ex, lambda: "keyboard_teleop" in node.get_node_names(), 30,
                              proc), log.read_text()
            rows = []
            fuzz_parameter_services(node, "keyboard_teleop", rows, seed=2)
            report(rows, "keyboard_teleop")
            invalid_parameter_requests(ex, node, "keyboard_teleop", proc, log)
            alive(proc, log)
            assert get_parameter(ex, node, "keyboard_teleop", "step", proc).double_value == 0.01
    finally:
        if proc.poll() is None:
            proc.stdin.write(b"q")
            proc.stdin.close()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0, log.read_text()
    assert "Traceback" not in log.read_text()


def test_the_guard_still_overrides_rclpy_takes():
    """GuardedExecutor overrides private methods of rclpy's Executor: they must still exist."""
    from rclpy.executors import Executor

    for name in ("_take_subscription", "_take_service", "_take_client"):
        assert callable(getattr(Executor, name, None)), name
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
