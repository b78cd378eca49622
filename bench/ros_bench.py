"""ROS numbers: /plan_jump round trips and planner_node's memory from a client process.

    .venv/bin/python bench/ros_bench.py [--grid-repeats 10] [--calls 100] [--random 300]
                                        [--sim-seconds 20] [--write]

planner_node (and, for the last measurement, sim_node) run as their own processes
(`.venv/bin/python -m ...`, loopback discovery, ROS_DOMAIN_ID from the environment or 44); this
process is the client. Measured, in this order:

  * start-up: node process start until /plan_jump is available;
  * the envelope grid of bench/planner_bench.py (the cases of bench/envelope.py), each case
    requested `--grid-repeats` times in one shuffled order (seeded), the node's very first
    request and the first request of each case included: round-trip median / p99 / max [ms],
    in-node solve time, answers by error code and the solver named in the trajectory;
  * the default jump `--calls` times, and `--calls` requests cycling through heights
    0.04-0.14 m (the numbers this script measured before);
  * planner_node's resident memory (VmRSS of /proc/PID/status, and its peak VmHWM) before and
    after `--random` varied requests (heights U[0.05, 0.20] m, forward U[-0.3, 0.3] m, yaw
    U[-1.5, 1.5] rad, stand U[0.16, 0.22] m, seeded), with the failures by error code;
  * sim_node's real-time factor from /clock and its topic rates (skipped with
    --sim-seconds 0).

Prints a Markdown section; --write replaces the '## ROS end to end' section of bench/RESULTS.md.
"""

import argparse
import collections
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from planner_bench import OtherLoad, grid_cases, label, loadavg, machine_line, write_section

from srb_jump_planner.planner_config import load_planner_config

ROOT = Path(__file__).resolve().parents[1]
SECTION = "## ROS end to end"
MEDIAN_FLOOR_MS = 60.0
P99_FLOOR_MS = 120.0
RSS_FLOOR_MB = 300.0
CODES = {0: "OK", 1: "INVALID_REQUEST", 2: "INFEASIBLE", 3: "SOLVER_FAILED", 4: "TIMEOUT"}


def start(args, env, log):
    """Start a node process with its output in `log`."""
    return subprocess.Popen([sys.executable, *args], env=env, stdout=open(log, "w"),
                            stderr=subprocess.STDOUT, cwd=ROOT)


def stop(proc):
    """Stop a node as Ctrl-C would."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def memory_mb(pid):
    """(VmRSS, VmHWM) of process `pid` in MB, from /proc/PID/status."""
    values = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, rest = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            values[key] = int(rest.split()[0]) / 1024.0   # kB
    return values["VmRSS"], values["VmHWM"]


def timed_calls(node, client, requests):
    """Call /plan_jump once per request (dict of PlanJump fields) in turn.

    Returns one record per request: the request, round trip [s] (None if unanswered within
    30 s), success, error code, message, in-node solve time and the trajectory's solver.
    """
    import rclpy
    from srb_jump_msgs.srv import PlanJump

    records = []
    for fields in requests:
        request = PlanJump.Request(**fields)
        start_t = time.perf_counter()
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=30)
        elapsed = time.perf_counter() - start_t
        record = {"request": fields, "rtt": None}
        if future.done():
            r = future.result()
            record.update(rtt=elapsed, success=bool(r.success), code=int(r.error_code),
                          message=r.message, solve=r.solve_time,
                          solver=r.trajectory.solver if r.success else "",
                          iterations=int(r.trajectory.iterations) if r.success else -1)
        records.append(record)
    return records


def ms(records, q):
    """Percentile q of the answered round trips in `records`, in ms (nan if none)."""
    rtt = [r["rtt"] for r in records if r["rtt"] is not None]
    return float(np.percentile(np.asarray(rtt) * 1e3, q)) if rtt else float("nan")


def solve_ms(records, q=50):
    """Percentile q of the in-node solve times of the successful records, in ms."""
    values = [r["solve"] for r in records if r.get("success")]
    return float(np.percentile(np.asarray(values) * 1e3, q)) if values else float("nan")


def by_code(records):
    """Counter of answers by error-code name ('unanswered' for timeouts of the client)."""
    return collections.Counter(CODES.get(r.get("code"), str(r.get("code")))
                               if r["rtt"] is not None else "unanswered" for r in records)


def solvers(records):
    """Counter of the solver names in the successful answers."""
    return collections.Counter(r["solver"] for r in records if r.get("success"))


def grid_requests(repeats, seed):
    """The grid cases, each `repeats` times, in one shuffled order."""
    cases = [{"height": c["height"], "forward": c["forward"], "lateral": c["lateral"],
              "yaw": c["yaw"], "stand_height": c["stand_height"]} for c in grid_cases()]
    order = [c for c in cases for _ in range(repeats)]
    random.Random(seed).shuffle(order)
    return order


def random_requests(n, seed):
    """`n` varied requests: heights, forward, yaw and stand heights drawn uniformly."""
    rng = np.random.default_rng(seed)
    return [{"height": float(rng.uniform(0.05, 0.20)), "forward": float(rng.uniform(-0.3, 0.3)),
             "yaw": float(rng.uniform(-1.5, 1.5)), "stand_height": float(rng.uniform(0.16, 0.22))}
            for _ in range(n)]


def bench_sim(node, seconds):
    """Real-time factor of sim_node from /clock against wall time, and topic rates."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    clocks, odom, joints = [], [0], [0]
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(
        (time.perf_counter(), m.clock.sec + 1e-9 * m.clock.nanosec)), 100)
    node.create_subscription(Odometry, "/odom", lambda m: odom.__setitem__(0, odom[0] + 1), 100)
    node.create_subscription(JointState, "/joint_states",
                             lambda m: joints.__setitem__(0, joints[0] + 1), 100)
    # sim_node needs a few seconds to start (MuJoCo model, controllers): time from its first
    # /clock message on.
    deadline = time.perf_counter() + 60.0
    while not clocks and time.perf_counter() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    odom[0] = joints[0] = 0
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    if len(clocks) < 20:
        return {"rtf": float("nan"), "odom_hz": odom[0] / seconds,
                "joint_hz": joints[0] / seconds, "clock_msgs": len(clocks)}
    (w0, s0), (w1, s1) = clocks[len(clocks) // 10], clocks[-1]
    return {"rtf": (s1 - s0) / (w1 - w0), "odom_hz": odom[0] / seconds,
            "joint_hz": joints[0] / seconds, "clock_msgs": len(clocks)}


def _met(ok):
    return "yes" if ok else "**no**"


def _counter(counter):
    return ", ".join(f"{k} {v}" for k, v in sorted(counter.items())) or "-"


def _request_text(fields):
    return ", ".join(f"{k} {v:.3f}" for k, v in fields.items())


def markdown(m, args, command):
    """The '## ROS end to end' section."""
    g, rnd = m["grid"], m["random"]
    g_med, g_p99 = ms(g, 50), ms(g, 99)
    first_of_case = [r for i, r in enumerate(g) if r["request"] not in
                     [x["request"] for x in g[:i]]]
    later = [r for r in g if r not in first_of_case]
    slowest = max((r for r in g if r["rtt"] is not None), key=lambda r: r["rtt"])
    rss0, hwm0 = m["mem_ready"]
    rss1, _ = m["mem_before_random"]
    rss2, hwm2 = m["mem_after_random"]
    load = m["load"]
    lines = [
        SECTION, "",
        machine_line(command) + " planner_node (and sim_node, last) run as their own "
        "processes, this script is the client (`rclpy.spin_until_future_complete` per call, "
        "one call at a time). Load average (1 min) "
        f"{load['start'][0]:.2f} before the run, {load['after_service'][0]:.2f} after the "
        "service measurements (before sim_node starts); during those, processes other than "
        f"this client and planner_node used {load['other_cores']:.2f} of the "
        f"{os.cpu_count()} cores on average (/proc/stat).", "",
        "| quantity | value | floor | met |", "|---|---|---|---|",
        f"| planner_node start until /plan_jump is available | {m['startup_s']:.2f} s | | |",
        f"| grid round trip: median of {len(g)} ({len(grid_cases())} cases x "
        f"{args.grid_repeats}, shuffled, first requests included) | {g_med:.1f} ms | "
        f"<= {MEDIAN_FLOOR_MS:.0f} ms | {_met(g_med <= MEDIAN_FLOOR_MS)} |",
        f"| same, p99 | {g_p99:.1f} ms | <= {P99_FLOOR_MS:.0f} ms | "
        f"{_met(g_p99 <= P99_FLOOR_MS)} |",
        f"| same, p90 / max (max: {label(slowest['request'])}) | "
        f"{ms(g, 90):.1f} / {ms(g, 100):.1f} ms | | |",
        f"| same, first request of each case: median / max | {ms(first_of_case, 50):.1f} / "
        f"{ms(first_of_case, 100):.1f} ms | | |",
        f"| same, later requests: median / max | {ms(later, 50):.1f} / {ms(later, 100):.1f} ms "
        "| | |",
        f"| the node's very first request ({label(g[0]['request'])}) | "
        f"{g[0]['rtt'] * 1e3:.1f} ms | | |",
        f"| grid: solve time inside the node, median / p99 | {solve_ms(g):.1f} / "
        f"{solve_ms(g, 99):.1f} ms | | |",
        f"| grid: answers by code; solver in the plans | {_counter(by_code(g))}; "
        f"{_counter(solvers(g))} | all OK, fatrop | "
        f"{_met(by_code(g) == {'OK': len(g)} and solvers(g) == {'fatrop': len(g)})} |",
        f"| default jump: round trip median / p90 of {len(m['default'])} | "
        f"{ms(m['default'], 50):.1f} / {ms(m['default'], 90):.1f} ms | | |",
        f"| default jump: solve time inside the node, median | {solve_ms(m['default']):.1f} ms "
        "| | |",
        f"| {len(m['heights'])} calls, heights cycling 0.04-0.14 m: round trip median / p90 / "
        f"max | {ms(m['heights'], 50):.1f} / {ms(m['heights'], 90):.1f} / "
        f"{ms(m['heights'], 100):.0f} ms | | |",
        f"| same: answers by code | {_counter(by_code(m['heights']))} | | |",
        f"| planner_node VmRSS when ready (before any request) | {rss0:.0f} MB | | |",
        f"| VmRSS before the {len(rnd)} varied requests (after "
        f"{len(g) + len(m['default']) + len(m['heights'])} others) | {rss1:.0f} MB | | |",
        f"| VmRSS after them; peak VmHWM | {rss2:.0f} MB; {hwm2:.0f} MB | < "
        f"{RSS_FLOOR_MB:.0f} MB | {_met(rss2 < RSS_FLOOR_MB)} |",
        f"| {len(rnd)} varied requests: answers by code | {_counter(by_code(rnd))} | | |",
        f"| same: solver in the successful plans | {_counter(solvers(rnd))} | | |",
        f"| same: round trip median / p99 / max | {ms(rnd, 50):.1f} / {ms(rnd, 99):.1f} / "
        f"{ms(rnd, 100):.0f} ms | | |"]
    fell_back = [r for r in rnd if r.get("success") and r["solver"] != m["solver"]]
    if fell_back:
        lines.append(f"| same: round trips of the {len(fell_back)} answered by the fallback "
                     f"solver (not {m['solver']}) | "
                     + ", ".join(f"{r['rtt'] * 1e3:.0f}" for r in fell_back) + " ms | | |")
    if m.get("sim"):
        r = m["sim"]
        lines += [
            f"| sim_node real-time factor (sim time / wall time, 1 kHz physics, "
            f"{args.sim_seconds:g} s; paced, so 1.0 at best) | {r['rtf']:.3f} | >= 1.0 "
            f"(within 0.5 %) | {_met(r['rtf'] >= 0.995)} |",
            f"| /odom, /joint_states rate | {r['odom_hz']:.0f} Hz, {r['joint_hz']:.0f} Hz | | |"]
    lines += ["", f"Varied requests: heights U[0.05, 0.20] m, forward U[-0.3, 0.3] m, yaw "
              f"U[-1.5, 1.5] rad, stand U[0.16, 0.22] m (seed {args.seed}); lateral 0. "
              f"VmHWM when ready was {hwm0:.0f} MB."]
    failures = [r for r in rnd if r["rtt"] is not None and not r["success"]]
    if failures:
        lines += ["", "Examples of the failures (request: message):", ""]
        seen = collections.Counter()
        for r in failures:
            name = CODES.get(r["code"], str(r["code"]))
            if seen[name] >= 3:
                continue
            seen[name] += 1
            lines.append(f"- {name}, {_request_text(r['request'])}: "
                         f"{' '.join(r['message'].split())[:300]}")
    lines.append("")
    return "\n".join(lines)


def main(argv=None):
    """Run the measurements, print the Markdown section (and write it with --write)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid-repeats", type=int, default=10, help="requests per grid case")
    parser.add_argument("--calls", type=int, default=100,
                        help="default-jump calls, and calls over cycling heights")
    parser.add_argument("--random", type=int, default=300, help="varied requests (memory)")
    parser.add_argument("--sim-seconds", type=float, default=20.0,
                        help="sim_node real-time factor measurement (0 = skip)")
    parser.add_argument("--seed", type=int, default=1, help="shuffle and random requests")
    parser.add_argument("--write", action="store_true",
                        help=f"rewrite the '{SECTION}' section of bench/RESULTS.md")
    args = parser.parse_args(argv)
    # The interpreted NLP, as recorded; bench/compiled_bench.py measures the compiled one.
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               SRB_JUMP_COMPILED_NLP=os.environ.get("SRB_JUMP_COMPILED_NLP", "off"))
    env.setdefault("ROS_DOMAIN_ID", "44")
    os.environ.update(env)
    import rclpy
    from srb_jump_msgs.srv import PlanJump

    m = {"load": {"start": loadavg()}, "solver": load_planner_config().solver}
    print(f"load average {m['load']['start']}, ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']}", flush=True)
    logs = ROOT / "out" / "bench"
    logs.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    planner = start(["-m", "srb_jump_ros.planner_node"], env, logs / "planner_node.log")
    rclpy.init()
    node = rclpy.create_node("ros_bench")
    sim = None
    try:
        client = node.create_client(PlanJump, "/plan_jump")
        if not client.wait_for_service(timeout_sec=60):
            raise SystemExit("planner_node did not come up; see out/bench/planner_node.log")
        m["startup_s"] = time.perf_counter() - t0
        time.sleep(1.0)   # let discovery settle before the first timed call
        m["mem_ready"] = memory_mb(planner.pid)
        others = OtherLoad([planner.pid])
        print(f"ready after {m['startup_s']:.2f} s, VmRSS {m['mem_ready'][0]:.0f} MB",
              flush=True)
        # The service alone first (the simulator would compete for the two cores).
        m["grid"] = timed_calls(node, client, grid_requests(args.grid_repeats, args.seed))
        print(f"grid: median {ms(m['grid'], 50):.1f} ms, p99 {ms(m['grid'], 99):.1f} ms, "
              f"{by_code(m['grid'])}", flush=True)
        m["default"] = timed_calls(node, client, [{"height": 0.10}] * args.calls)
        m["heights"] = timed_calls(node, client, [
            {"height": round(0.04 + 0.10 * (i % 11) / 10, 3)} for i in range(args.calls)])
        m["mem_before_random"] = memory_mb(planner.pid)
        m["random"] = timed_calls(node, client, random_requests(args.random, args.seed))
        m["mem_after_random"] = memory_mb(planner.pid)
        m["load"]["after_service"] = loadavg()
        m["load"]["other_cores"] = others.cores()
        print(f"random: {by_code(m['random'])}, VmRSS {m['mem_before_random'][0]:.0f} -> "
              f"{m['mem_after_random'][0]:.0f} MB", flush=True)
        if planner.poll() is not None:
            raise SystemExit("planner_node exited; see out/bench/planner_node.log")
        if args.sim_seconds > 0:
            sim = start(["-m", "srb_jump_ros.sim_node"], env, logs / "sim_node.log")
            m["sim"] = bench_sim(node, args.sim_seconds)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(planner)
        if sim is not None:
            stop(sim)

    command = ".venv/bin/python bench/ros_bench.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    section = markdown(m, args, command.strip())
    print(section)
    if args.write:
        write_section(section, SECTION)
        print(f"[ros_bench] wrote the '{SECTION}' section of bench/RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
