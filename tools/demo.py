"""`make demo`: the whole loop in separate processes over DDS on loopback.

planner_node and sim_node start, a recorder writes a rosbag2 MCAP bag, /plan_jump is called for
the default vertical jump, the plan arrives at the simulator, /jump_trigger makes it jump, and
the /jump_result is printed next to the plan; then the bag is analysed into a plot.
"""

import argparse
import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def start(name, args, env, out):
    """Start `python args...` with its output in out/NAME.log."""
    log = open(out / f"{name}.log", "w")
    return subprocess.Popen([sys.executable, *args], env=env, stdout=log,
                            stderr=subprocess.STDOUT, cwd=ROOT)


def stop(proc, timeout=15):
    """Stop a process as Ctrl-C would, so it closes its files."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def main():
    """Run the demo; exit 0 when the jump succeeded."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=float, default=0.10, help="apex rise [m]")
    parser.add_argument("--forward", type=float, default=0.0, help="forward displacement [m]")
    parser.add_argument("--yaw", type=float, default=0.0, help="turn [rad]")
    parser.add_argument("--out", type=Path, help="output folder (default out/demo-<time>)")
    args = parser.parse_args()

    out = args.out or ROOT / "out" / datetime.now().strftime("demo-%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.setdefault("ROS_DOMAIN_ID", "42")
    env.setdefault("MUJOCO_GL", "egl")
    os.environ.update(env)
    bag, plot, video = out / "jump_bag", out / "jump.png", out / "jump.mp4"
    t0 = time.monotonic()
    print(f"[demo] ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, discovery on localhost; output in {out}")

    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from srb_jump_msgs.msg import JumpResult, SimStatus
    from srb_jump_msgs.srv import PlanJump
    from std_msgs.msg import Empty

    procs = {
        "planner_node": start("planner_node", ["-m", "srb_jump_planner.planner_node"], env, out),
        "sim_node": start("sim_node", ["-m", "sim_bridge.sim_node", "--ros-args", "-p",
                                       f"video:={video}"], env, out),
        "recorder": start("recorder", ["-m", "srb_jump_planner.cli", "record", "-o", str(bag)],
                          env, out),
    }
    rclpy.init()
    node = rclpy.create_node("srb_jump_demo")
    status, results = [], []
    node.create_subscription(SimStatus, "/sim/status", status.append, 10)
    node.create_subscription(JumpResult, "/jump_result", results.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.VOLATILE))
    trigger = node.create_publisher(Empty, "/jump_trigger", 10)
    client = node.create_client(PlanJump, "/plan_jump")

    def wait(what, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return
            for name, proc in procs.items():
                if proc.poll() is not None:
                    raise SystemExit(f"[demo] {name} exited; see {out / (name + '.log')}")
            rclpy.spin_once(node, timeout_sec=0.05)
        raise SystemExit(f"[demo] timed out waiting for {what}")

    code = 1
    try:
        wait("/plan_jump", client.service_is_ready, 60)
        wait("the simulator to stand", lambda: status and status[-1].mode == "STANDING", 60)
        wait("the recorder", lambda: any(n == "srb_jump_recorder" for n in
                                         node.get_node_names()), 30)
        print(f"[demo] nodes up after {time.monotonic() - t0:.1f} s; calling /plan_jump "
              f"height={args.height} forward={args.forward} yaw={args.yaw}")
        future = client.call_async(PlanJump.Request(height=args.height, forward=args.forward,
                                                    yaw=args.yaw))
        sent = time.monotonic()
        wait("the plan", future.done, 60)
        response = future.result()
        print(f"[demo] answer in {1e3 * (time.monotonic() - sent):.0f} ms: {response.message}")
        if not response.success:
            raise SystemExit("[demo] planning failed")
        plan_id = response.trajectory.plan_id
        wait("the simulator to arm the plan",
             lambda: status and status[-1].armed_plan_id == plan_id, 30)
        print(f"[demo] sim_node armed {plan_id}; publishing /jump_trigger")
        trigger.publish(Empty())
        wait("/jump_result", lambda: results, 60)
        r = results[-1]
        print(f"[demo] jump result: success={r.success} fell={r.fell}")
        print(f"[demo]   rise planned {r.planned_apex:.3f} m, achieved {r.achieved_apex:.3f} m "
              f"({100 * (r.achieved_apex / r.planned_apex - 1):+.1f} %)")
        print(f"[demo]   landing error {100 * r.landing_error:.1f} cm, tracking rms "
              f"{100 * r.tracking_rms:.1f} cm, max |pitch| {r.max_abs_pitch:.3f} rad")
        print(f"[demo]   planner solve time {1e3 * response.solve_time:.1f} ms "
              f"({response.trajectory.solver}/{response.trajectory.formulation}, "
              f"{response.trajectory.iterations} iterations)")
        time.sleep(1.0)  # let the recorder take the settling phase
        code = 0 if r.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(procs["recorder"])
        stop(procs["sim_node"])
        stop(procs["planner_node"])
    analysis = subprocess.run([sys.executable, "-m", "srb_jump_planner.cli", "analyze", str(bag),
                               "--plot", str(plot)], env=env, cwd=ROOT)
    print(f"[demo] bag:   {bag}")
    print(f"[demo] plot:  {plot}" + ("" if plot.exists() else " (not written)"))
    print(f"[demo] video: {video}" + ("" if video.exists() else " (not written)"))
    print(f"[demo] logs:  {out}/*.log; finished in {time.monotonic() - t0:.1f} s")
    return code or analysis.returncode


if __name__ == "__main__":
    sys.exit(main())
