"""What a node takes in is refused when it cannot be used, never fatal: bytes, values, handlers.

Any participant in the ROS domain can write any bytes to a topic or a service's request topic.
How rclpy 7.1 (Jazzy) with rmw_fastrtps surfaces a sample that does not decode:

- typed subscription, service request, client response: the rmw's take fails to deserialize
  it, drops it and reports "nothing taken". rclpy never sees it: nothing raises, and it cannot
  be counted. (The rmw leaves its error message set; rcutils prints it to stderr once another
  error overwrites it.)
- raw subscription: the bytes reach Python and `deserialize_message` raises RMWError, a
  RuntimeError (not a ValueError).
- client response: the rmw also drops every response that does not answer this client's own
  request, so a writer without that request's sample identity cannot reach a client.

Requests that do decode can still end a plain node: rclpy's own set_parameters handlers raise
ValueError for a parameter type that does not exist, and a request whose conversion to Python
runs out of memory makes the take raise (SystemError). Whatever a take or a callback raises
escapes `Executor.spin_once`, out of the node's main loop. Catching it there is not enough for a
take: it fails before rclpy's bookkeeping is undone, so the entity stays marked as taken and its
callback group (the node's default group: every subscription, service and timer) stays held,
and the node, alive, hears nothing more.

One failure no node code can catch: a service request's take (unlike a subscription's take
and `deserialize_message`) allocates a sequence at the length the sample claims before it checks
that the bytes are there, about 60 bytes per string element. A 25-byte request to a parameter
service (`names`, `parameters`) costs about 1 GB and 2 s of the executor; a claimed length of
2**28 would need about 15 GB. Some short requests even reach rclpy with sequences of millions of
elements. Only the rmw can fix that; keep untrusted participants out of the domain (discovery
on localhost, DDS security).

So `GuardedExecutor` runs each take and each callback of subscriptions, services and clients in
a guard: a failure is refused (logged once per cause, counted) and the entity is released as
after any callback. `subscribe` makes the node's own subscriptions raw and decodes the bytes
here, so a sample that does not decode is counted too, and guards the callback under any
executor.
"""

import contextlib
import time
import traceback
from pathlib import Path

from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message

from srb_jump_planner.safe_io import shorten

TEXT_LIMIT = 400  # characters of a refusal kept for a status message


def describe(exc):
    """'Type: first line of the message (at file:line)' of an exception."""
    lines = str(exc).strip().splitlines()
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(exc).__name__}: {lines[0] if lines else ''}{where}"


class LogLimiter:
    """At most `burst` lines per cause in an `interval` [s]; the lines held back are counted."""

    MAX_CAUSES = 256  # causes are (source, kind) pairs; a cap keeps odd keys from piling up

    def __init__(self, interval=10.0, burst=1, clock=time.monotonic):
        self.interval, self.burst, self.clock = float(interval), int(burst), clock
        self._causes = {}  # cause -> [window start, lines let through in it, lines held back]

    def __call__(self, cause, burst=None):
        """None: hold this line of `cause` back; else the lines held back since the last one."""
        burst = self.burst if burst is None else burst
        now = self.clock()
        state = self._causes.get(cause)
        if state is None or now - state[0] >= self.interval:
            if state is None and len(self._causes) >= self.MAX_CAUSES:
                del self._causes[min(self._causes, key=lambda c: self._causes[c][0])]
            held = state[2] if state else 0
            self._causes[cause] = [now, 1, 0]
            return held
        if state[1] < burst:
            state[1] += 1
            held, state[2] = state[2], 0
            return held
        state[2] += 1
        return None


class Refusals:
    """Messages a node refused: how many, the last one, and their log (rate-limited)."""

    def __init__(self, logger, limiter=None):
        self.logger = logger
        self.limiter = limiter or LogLimiter()
        self.count = 0
        self.last = ""  # "source: reason" of the last refusal

    def refuse(self, source, reason, kind):
        """Count one refused message from `source` (topic or service); log it once per kind."""
        self.count += 1
        self.last = shorten(f"{source}: {reason}", TEXT_LIMIT, one_line=True, count=False)
        self.log((source, kind), f"{source} rejected: {reason}")

    def log(self, cause, text, level="warning", burst=None):
        """Log `text` unless `cause` has had its share of lines; True if it was logged."""
        held = self.limiter(cause, burst)
        if held is None:
            return False
        if held:
            text = f"{text} ({held} more like it not logged)"
        text = shorten(text, 4 * TEXT_LIMIT, one_line=True, count=False)
        # One call per severity: rclpy refuses two severities from the same line of code.
        if level == "error":
            self.logger.error(text)
        elif level == "info":
            self.logger.info(text)
        else:
            self.logger.warning(text)
        return True


class Undecodable(Exception):
    """Serialized bytes that are not a message of the expected type."""

    def __init__(self, size, msg_type, cause):
        super().__init__(f"a {size}-byte sample that is not a {msg_type.__name__} "
                         f"({describe(cause)})")


def decode(data, msg_type):
    """The `msg_type` message of serialized `data`; Undecodable if it is none."""
    try:
        return deserialize_message(bytes(data), msg_type)
    except Exception as exc:  # noqa: BLE001 - RMWError and whatever the conversion raises
        raise Undecodable(len(data), msg_type, exc) from None


@contextlib.contextmanager
def refusing(refusals, source):
    """Refuse (count and log) whatever the block raises, as a message from `source`."""
    try:
        yield
    except Undecodable as exc:
        refusals.refuse(source, str(exc), "undecodable")
    except Exception as exc:  # noqa: BLE001 - one message must not take the node down
        refusals.refuse(source, f"its handler failed: {describe(exc)}", type(exc).__name__)


def subscribe(node, msg_type, topic, callback, qos, refusals, *, raw=False):
    """Subscribe raw: decode here (a sample that is no message is refused) and guard `callback`.

    `callback` gets the message, or with raw=True the serialized bytes (to size them before
    decoding, with `decode`). Whatever it raises is refused as a message from the topic.
    """
    def on_sample(data):
        with refusing(refusals, sub.topic_name):
            callback(data if raw else decode(data, msg_type))

    sub = node.create_subscription(msg_type, topic, on_sample, qos, raw=True)
    return sub


class GuardedExecutor(SingleThreadedExecutor):
    """A single-threaded executor whose takes and callbacks cannot end the loop.

    Guards the takes and callbacks of subscriptions, services and clients, rclpy's own
    included (parameter services, ~/get_type_description, /clock). A failure is refused in
    `refusals`; the entity and its callback group are released as after a normal callback.
    Timers and guard conditions take nothing in and are left as they are.
    """

    def __init__(self, refusals, *, context=None):
        super().__init__(context=context)
        self.refusals = refusals

    def _take_subscription(self, sub):
        return self._guarded(super()._take_subscription, sub, sub.topic_name)

    def _take_service(self, srv):
        return self._guarded(super()._take_service, srv, srv.srv_name)

    def _take_client(self, client):
        return self._guarded(super()._take_client, client, client.srv_name)

    def _guarded(self, take, entity, source):
        refusals = self.refusals
        try:
            execute = take(entity)
        except Exception as exc:  # noqa: BLE001 - refused; returning None releases the entity
            # A take that failed before taking leaves the sample: it is tried again next spin.
            refusals.refuse(source, f"a sample could not be taken: {describe(exc)}",
                            "take " + type(exc).__name__)
            return None
        if execute is None:
            return None

        async def guarded():
            with refusing(refusals, source):
                await execute()

        return guarded
