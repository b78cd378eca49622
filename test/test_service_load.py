"""500 mixed requests from 8 concurrent clients to a running planner_node: every one answered.

Each client is a node of its own (own context, own DDS participant) in a thread of this process,
uses the product's client QoS (`ros_cli.plan_client_qos`) and sends its share of the requests
at once, in bursts of 25; one client spins only after a pause, so its answers wait in its
response queue. The node runs with its configured time limit: no answer's server-side time
(the response's solve_time, the whole request in the service) may exceed it by more than 10 %,
a TIMEOUT must really have used the time, and messages stay short whatever the request held.
The round trip (queueing behind the other clients' requests included) is printed.
"""

import math
import re
import statistics
import threading
import time

import numpy as np
import pytest
from ros_helpers import ros_node, ros_process, spin_until
from srb_jump_msgs.srv import PlanJump

from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.service import MAX_MESSAGE
from srb_jump_ros.ros_cli import plan_client_qos

R = PlanJump.Response
# The configured time limit [s] (2 s). An answer may exceed it by the solver step under way when
# the deadline passes: fatrop has no clock and stalls for up to ~0.35 s before the fallback,
# and IPOPT stops at the first iteration that ends past the deadline; near the height bound one
# iteration takes 20-100 ms, and more on a loaded machine (a 1 s limit was once exceeded by
# 26 % under load), so tighter limits do not meet the 10 % bound reliably.
LIMIT_S = load_planner_config().time_limit_s
N_REQUESTS, N_CLIENTS, BURST = 500, 8, 25
HUGE = "x" * 10240


def mixed_requests(n, seed=9):
    """`n` requests, each with the error codes it may get: valid, hard, invalid, infeasible."""
    rng = np.random.default_rng(seed)
    ok, hard = {R.OK}, {R.OK, R.TIMEOUT}
    invalid, infeasible = {R.INVALID_REQUEST}, {R.INFEASIBLE}
    u = rng.uniform
    makers = [
        # valid: vertical, forward, turn, other stand heights (fatrop solves them in ms)
        lambda: (dict(height=u(0.03, 0.22)), ok),
        lambda: (dict(height=u(0.06, 0.12), forward=u(0.05, 0.30)), ok),
        lambda: (dict(height=u(0.08, 0.12), yaw=float(rng.choice([-1, 1])) * u(0.3, 1.5)), ok),
        lambda: (dict(height=u(0.05, 0.12), stand_height=u(0.16, 0.22)), ok),
        lambda: (dict(height=0.10, jump_type="Vertical "), ok),
        # hard: fatrop stalls, the fallback gets what is left of the limit
        lambda: (dict(height=u(0.08, 0.15), forward=float(rng.choice([-1, 1])) * u(0.55, 0.8)),
                 hard),
        lambda: (dict(height=u(0.265, 0.275)), hard),
        # invalid: non-finite, out of range, unknown or contradicting types, huge strings
        lambda: (dict(height=math.nan), invalid),
        lambda: (dict(height=0.1, forward=math.inf), invalid),
        lambda: (dict(height=0.1, yaw=-math.inf), invalid),
        lambda: (dict(height=-0.1), invalid),
        lambda: (dict(height=0.005), invalid),
        lambda: (dict(height=0.1, stand_height=0.40), invalid),
        lambda: (dict(height=0.1, yaw=5.0), invalid),
        lambda: (dict(height=0.1, jump_type="backflip"), invalid),
        lambda: (dict(height=0.1, jump_type=HUGE), invalid),
        lambda: (dict(height=0.1, forward=0.2, jump_type="vertical"), invalid),
        # infeasible: beyond the robot's bounds, 1e308 included
        lambda: (dict(height=u(0.3, 3.0)), infeasible),
        lambda: (dict(height=1e308), infeasible),
        lambda: (dict(height=0.1, forward=-1e308), infeasible),
        lambda: (dict(height=0.08, forward=5.0), infeasible),
    ]
    # Weights: about half valid, one in ten hard, the rest invalid or infeasible.
    weights = np.array([12, 12, 10, 8, 3, 6, 4] + [2] * 10 + [3, 2, 2, 2], dtype=float)
    picks = rng.choice(len(makers), size=n, p=weights / weights.sum())
    out = []
    for i, k in enumerate(picks):
        fields, codes = makers[k]()
        fields = {name: float(v) if name != "jump_type" else v for name, v in fields.items()}
        out.append((PlanJump.Request(dry_run=bool(i % 7), **fields), codes))
    return out


def run_client(index, domain, requests, results, errors, pause):
    """One client node: send all its requests in bursts, then spin until every answer is in."""
    try:
        with ros_node(f"load_client_{index}", domain) as (node, executor):
            client = node.create_client(PlanJump, "/plan_jump", qos_profile=plan_client_qos())
            if not spin_until(executor, client.service_is_ready, 60):
                raise AssertionError(f"client {index}: /plan_jump not available")
            pending = []
            for start in range(0, len(requests), BURST):
                for request, codes in requests[start:start + BURST]:
                    sent = time.perf_counter()
                    future = client.call_async(request)
                    entry = {"client": index, "request": request, "codes": codes, "sent": sent}
                    pending.append((future, entry))
            time.sleep(pause)  # answers meanwhile wait in this client's response queue
            waiting, deadline = list(pending), time.monotonic() + 240
            while waiting and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
                now = time.perf_counter()
                for future, entry in waiting:
                    if future.done():
                        entry["answered"] = now
                waiting = [(f, e) for f, e in waiting if not f.done()]
            for future, entry in pending:
                entry["response"] = future.result() if future.done() else None
                results.append(entry)
    except Exception as exc:  # noqa: BLE001 - reported by the test
        errors.append(f"client {index}: {type(exc).__name__}: {exc}")


@pytest.fixture
def planner_node(ros_env, tmp_path):
    log = tmp_path / "planner_node.log"
    with ros_process(["-m", "srb_jump_ros.planner_node"], ros_env, log) as proc:
        yield proc, log


@pytest.mark.timing
def test_500_mixed_requests_from_8_clients_are_all_answered_within_the_limit(
        planner_node, ros_domain):
    proc, log = planner_node
    requests = mixed_requests(N_REQUESTS)
    shares = [requests[i::N_CLIENTS] for i in range(N_CLIENTS)]
    results, errors = [], []
    threads = [threading.Thread(target=run_client, args=(i, ros_domain, share, results, errors,
                                                         3.0 if i == 0 else 0.0))
               for i, share in enumerate(shares)]
    t0 = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=300)
    wall = time.perf_counter() - t0
    assert not errors, errors
    assert proc.poll() is None, log.read_text()[-3000:]

    unanswered = [e for e in results if e["response"] is None]
    assert len(results) == N_REQUESTS and not unanswered, \
        f"{N_REQUESTS - len(results) + len(unanswered)} of {N_REQUESTS} not answered"

    server = np.array([e["response"].solve_time for e in results])
    round_trip = np.array([e["answered"] - e["sent"] for e in results])
    codes = [e["response"].error_code for e in results]
    counts = {name: codes.count(getattr(R, name)) for name in
              ("OK", "INVALID_REQUEST", "INFEASIBLE", "SOLVER_FAILED", "TIMEOUT")}
    print(f"\n{N_REQUESTS} requests, {N_CLIENTS} clients, time limit {LIMIT_S} s, "
          f"{wall:.1f} s in all: {counts}")
    print(f"server-side: median {1e3 * statistics.median(server):.1f} ms, p95 "
          f"{1e3 * np.percentile(server, 95):.1f} ms, max {1e3 * server.max():.1f} ms "
          f"({server.max() / LIMIT_S:.2f} x the limit)")
    print(f"round trip: median {statistics.median(round_trip):.2f} s, p95 "
          f"{np.percentile(round_trip, 95):.2f} s, max {round_trip.max():.2f} s")

    for e in results:
        r = e["response"]
        fields = {k: getattr(e["request"], k) for k in ("height", "forward", "yaw",
                                                        "stand_height")}
        fields["jump_type"] = e["request"].jump_type[:20]
        assert r.error_code in e["codes"], (fields, r.error_code, r.message)
        assert r.success == (r.error_code == R.OK), r.message
        # The time limit bounds the whole request, the fallback included.
        assert r.solve_time <= 1.1 * LIMIT_S, (fields, r.solve_time, r.message)
        if r.error_code == R.TIMEOUT:
            # Only a request that used up its time is a timeout; a success never is one.
            assert r.solve_time >= LIMIT_S and "time limit" in r.message, r.message
        # Short messages: no 300-digit number, no 10 kB string.
        assert len(r.message) <= MAX_MESSAGE and not re.search(r"\d{20}", r.message), r.message
        if e["request"].jump_type == HUGE:
            assert "(10240 characters)" in r.message and HUGE[:100] not in r.message
        if r.success:
            assert r.trajectory.plan_id and len(r.trajectory.points) > 1
    assert counts["OK"] > N_REQUESTS // 3 and counts["INVALID_REQUEST"] and counts["INFEASIBLE"]
    # The node's log carries the shortened messages too.
    text = log.read_text()
    assert HUGE[:100] not in text and not re.search(r"\d{40}", text)
    assert max(len(line) for line in text.splitlines()) <= MAX_MESSAGE + 200


def test_answers_wait_in_the_client_queue_until_it_spins(planner_node, ros_domain):
    # 25 requests at once, answered in about a millisecond each while the client does not
    # spin: with the default client QoS (keep last 10) only 10 answers were left.
    proc, log = planner_node
    with ros_node("late_client", ros_domain) as (node, executor):
        client = node.create_client(PlanJump, "/plan_jump", qos_profile=plan_client_qos())
        assert spin_until(executor, client.service_is_ready, 60, proc), log.read_text()
        futures = [client.call_async(PlanJump.Request(height=float(h)))
                   for h in np.linspace(2.0, 3.0, BURST)]
        time.sleep(2.0)
        assert spin_until(executor, lambda: all(f.done() for f in futures), 30, proc), \
            f"{sum(f.done() for f in futures)} of {BURST} answered"
    assert all(f.result().error_code == R.INFEASIBLE for f in futures)
