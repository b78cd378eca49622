"""ROS numbers: /plan_jump round trip from a separate process, and sim_node's real-time factor.

    .venv/bin/python bench/ros_bench.py [--calls 100] [--sim-seconds 20]

planner_node and sim_node run as their own processes (loopback discovery, ROS_DOMAIN_ID from the
environment or 44); this process is the client. Results are printed as a Markdown section for
bench/RESULTS.md.
"""

import argparse
import os
import platform
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def machine():
    """CPU model and core count, for the results table."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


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


def bench_service(node, client, calls):
    """Time `calls` sequential default-type calls with heights 0.04..0.14 m."""
    import rclpy
    from srb_jump_msgs.srv import PlanJump

    times, solve, answered, succeeded = [], [], 0, 0
    for i in range(calls + 1):
        height = 0.04 + 0.10 * (i % 11) / 10
        start_t = time.perf_counter()
        future = client.call_async(PlanJump.Request(height=height))
        rclpy.spin_until_future_complete(node, future, timeout_sec=30)
        elapsed = time.perf_counter() - start_t
        if not future.done():
            continue
        answered += 1
        response = future.result()
        succeeded += bool(response.success)
        if i > 0:  # the first call is reported apart
            times.append(elapsed)
            solve.append(response.solve_time)
        else:
            first = elapsed
    return dict(first=first, times=times, solve=solve, answered=answered,
                succeeded=succeeded, sent=calls + 1)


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
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    (w0, s0), (w1, s1) = clocks[len(clocks) // 10], clocks[-1]
    span = w1 - w0
    return dict(rtf=(s1 - s0) / span, odom_hz=odom[0] / seconds, joint_hz=joints[0] / seconds,
                clock_msgs=len(clocks))


def main():
    """Run both benchmarks and print the Markdown results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100)
    parser.add_argument("--sim-seconds", type=float, default=20.0)
    args = parser.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", "44")
    os.environ.update(env)
    import rclpy
    from srb_jump_msgs.srv import PlanJump

    logs = ROOT / "out" / "bench"
    logs.mkdir(parents=True, exist_ok=True)
    planner = start(["-m", "srb_jump_planner.planner_node"], env, logs / "planner_node.log")
    sim = start(["-m", "sim_bridge.sim_node"], env, logs / "sim_node.log")
    rclpy.init()
    node = rclpy.create_node("ros_bench")
    try:
        client = node.create_client(PlanJump, "/plan_jump")
        if not client.wait_for_service(timeout_sec=60):
            raise SystemExit("planner_node did not come up; see out/bench/planner_node.log")
        s = bench_service(node, client, args.calls)
        r = bench_sim(node, args.sim_seconds)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(planner)
        stop(sim)
    t = sorted(s["times"])
    p90 = t[int(0.9 * (len(t) - 1))]
    print("## ROS end to end\n")
    print(f"Machine: {machine()}. Command: `.venv/bin/python bench/ros_bench.py "
          f"--calls {args.calls} --sim-seconds {args.sim_seconds:g}`.\n")
    print("| quantity | value | floor |\n|---|---|---|")
    print(f"| /plan_jump first call (client process) | {1e3 * s['first']:.1f} ms | — |")
    print(f"| /plan_jump round trip, median of {len(t)} | {1e3 * statistics.median(t):.1f} ms "
          f"| ≤ 50 ms |")
    print(f"| /plan_jump round trip, p90 | {1e3 * p90:.1f} ms | — |")
    print(f"| solve time inside the node, median | {1e3 * statistics.median(s['solve']):.1f} ms "
          f"| — |")
    print(f"| calls answered / sent (successful) | {s['answered']} / {s['sent']} "
          f"({s['succeeded']}) | all |")
    print(f"| sim_node real-time factor (sim time / wall time, 1 kHz physics) | {r['rtf']:.3f} "
          f"| ≥ 1.0 |")
    print(f"| /odom, /joint_states rate | {r['odom_hz']:.0f} Hz, {r['joint_hz']:.0f} Hz | — |")


if __name__ == "__main__":
    main()
