"""ROS numbers: /plan_jump round trip from a separate process, and sim_node's real-time factor.

    .venv/bin/python bench/ros_bench.py [--calls 100] [--sim-seconds 20]

planner_node and sim_node run as their own processes (loopback discovery, ROS_DOMAIN_ID from the
environment or 44); this process is the client. Results are printed as a Markdown section for
bench/RESULTS.md.
"""

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from machine import describe

ROOT = Path(__file__).resolve().parents[1]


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


def timed_calls(node, client, heights):
    """Call /plan_jump once per height in turn; round-trip and in-node solve times."""
    import rclpy
    from srb_jump_msgs.srv import PlanJump

    times, solve, answered, succeeded = [], [], 0, 0
    for height in heights:
        start_t = time.perf_counter()
        future = client.call_async(PlanJump.Request(height=height))
        rclpy.spin_until_future_complete(node, future, timeout_sec=30)
        elapsed = time.perf_counter() - start_t
        if not future.done():
            continue
        answered += 1
        response = future.result()
        succeeded += bool(response.success)
        times.append(elapsed)
        solve.append(response.solve_time)
    return dict(times=times, solve=solve, answered=answered, succeeded=succeeded,
                sent=len(heights))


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
    rclpy.init()
    node = rclpy.create_node("ros_bench")
    sim = None
    try:
        client = node.create_client(PlanJump, "/plan_jump")
        if not client.wait_for_service(timeout_sec=60):
            raise SystemExit("planner_node did not come up; see out/bench/planner_node.log")
        # The service alone first (the simulator would compete for the two cores).
        first = timed_calls(node, client, [0.10])
        default = timed_calls(node, client, [0.10] * args.calls)
        heights = [round(0.04 + 0.10 * (i % 11) / 10, 3) for i in range(args.calls)]
        varying = timed_calls(node, client, heights)
        sim = start(["-m", "sim_bridge.sim_node"], env, logs / "sim_node.log")
        r = bench_sim(node, args.sim_seconds)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(planner)
        if sim is not None:
            stop(sim)

    def ms(values, q=0.5):
        v = sorted(values)
        return 1e3 * v[int(q * (len(v) - 1))]

    print("## ROS end to end\n")
    print(f"Machine: {describe()}. Command: `.venv/bin/python bench/ros_bench.py "
          f"--calls {args.calls} --sim-seconds {args.sim_seconds:g}`. planner_node and sim_node "
          "run as their own processes, this script is the client; the service is measured "
          "before sim_node starts.\n")
    print("| quantity | value | floor |\n|---|---|---|")
    print(f"| /plan_jump first call (client process) | {ms(first['times']):.1f} ms | — |")
    print(f"| /plan_jump round trip, default jump, median of {len(default['times'])} | "
          f"{ms(default['times']):.1f} ms | ≤ 50 ms |")
    print(f"| same, p90 | {ms(default['times'], 0.9):.1f} ms | — |")
    print(f"| solve time inside the node, default jump, median | {ms(default['solve']):.1f} ms "
          "| — |")
    print(f"| {len(heights)} calls in a row, heights 0.04-0.14 m: answered / sent (successful) | "
          f"{varying['answered']} / {varying['sent']} ({varying['succeeded']}) | all answered |")
    print(f"| same, round trip median / p90 / max | {ms(varying['times']):.1f} / "
          f"{ms(varying['times'], 0.9):.1f} / {ms(varying['times'], 1.0):.0f} ms | — |")
    print(f"| sim_node real-time factor (sim time / wall time, 1 kHz physics) | {r['rtf']:.3f} "
          f"| ≥ 1.0 |")
    print(f"| /odom, /joint_states rate | {r['odom_hz']:.0f} Hz, {r['joint_hz']:.0f} Hz | — |")


if __name__ == "__main__":
    main()
