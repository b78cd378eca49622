"""`make demo`: the whole loop in separate processes over DDS on loopback.

planner_node and sim_node start and a recorder writes a rosbag2 MCAP bag per jump. By
default two jumps run in the same session: a vertical jump (height 0.10 m), then a front jump
(forward 0.20 m, height 0.08 m). For each, /plan_jump is called, the plan arrives at the
simulator, /jump_trigger makes it jump, and the /jump_result of that plan is printed next to
the plan.
Between the two, the demo waits until the simulator stands again (sim_node re-arms the last
plan after a landing) and calls /sim/reset so that the second jump starts from the origin.
Each jump gets its own bag (jump_bag, jump_2_bag; a reset restarts the simulated clock, and a
bag whose stamps go back in time can only be analysed on receive times, which do not follow
simulated time while the video slows the simulation down), video (jump.mp4, jump_2.mp4) and
plot of the bag's analysis (jump.png, jump_2.png).

    .venv/bin/python tools/demo.py                        # vertical, then front jump
    .venv/bin/python tools/demo.py --height 0.12          # only this one jump
    .venv/bin/python tools/demo.py --forward 0.15 --height 0.10 --yaw 0.5
    .venv/bin/python tools/demo.py --robot quadruped      # the same session on another robot

Giving any of --height, --forward or --yaw runs only that one jump (height default 0.10 m).
Exit code 0 only when every jump succeeded (and the bag could be analysed).
"""

import argparse
import math
import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# (label, height [m], forward [m], yaw [rad]) of the default session.
DEFAULT_JUMPS = (("vertical", 0.10, 0.0, 0.0), ("front", 0.08, 0.20, 0.0))
BUSY = ("PUSH", "FLIGHT", "LANDING")


class DemoError(RuntimeError):
    """A step of the demo did not happen (timeout, a node died, a service refused)."""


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


def jumps_from_args(args):
    """The jumps to run: the one given on the command line, else the default session."""
    if args.height is None and args.forward is None and args.yaw is None:
        return DEFAULT_JUMPS
    height = 0.10 if args.height is None else args.height
    forward, yaw = args.forward or 0.0, args.yaw or 0.0
    label = "turn" if yaw else ("forward" if forward else "vertical")
    return ((label, height, forward, yaw),)


def summary_line(i, outcome):
    """One line per jump for the end of the demo."""
    label, height, forward, yaw = outcome["jump"]
    head = f"[demo] jump {i} {label} (height {height:.2f} m, forward {forward:.2f} m" + (
        f", yaw {yaw:.2f} rad)" if yaw else ")")
    r = outcome.get("result")
    if r is None:
        return f"{head}: FAILED - {outcome.get('error', 'no result')}"
    verdict = "OK" if r.success else "FAILED - " + (
        "fell" if r.fell else "not settled" if not r.settled else "no touchdown")
    return (f"{head}: {verdict}; rise {r.achieved_apex:.3f} / {r.planned_apex:.3f} m, landing "
            f"error {100 * r.landing_error:.1f} cm, max |pitch| "
            f"{math.degrees(r.max_abs_pitch):.1f} deg, solve {outcome['solve_ms']:.0f} ms "
            f"({outcome['solver']}, {outcome['iterations']} it)")


def main():
    """Run the demo; exit 0 when every jump succeeded."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=float, help="apex rise [m] (one jump only)")
    parser.add_argument("--forward", type=float, help="forward displacement [m] (one jump only)")
    parser.add_argument("--yaw", type=float, help="turn [rad] (one jump only)")
    parser.add_argument("--robot", default="wheel_biped",
                        help="robot name or folder (config/robots/NAME/; default wheel_biped)")
    parser.add_argument("--out", type=Path, help="output folder (default out/demo-<time>)")
    args = parser.parse_args()
    jumps = jumps_from_args(args)

    out = args.out or ROOT / "out" / datetime.now().strftime("demo-%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.setdefault("ROS_DOMAIN_ID", "42")
    env.setdefault("MUJOCO_GL", "egl")
    os.environ.update(env)
    video = out / "jump.mp4"
    t0 = time.monotonic()
    print(f"[demo] ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, discovery on localhost; output in {out}")

    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from srb_jump_msgs.msg import JumpResult, SimStatus
    from srb_jump_msgs.srv import PlanJump
    from std_msgs.msg import Empty
    from std_srvs.srv import Trigger

    procs = {
        "planner_node": start("planner_node", ["-m", "srb_jump_ros.planner_node",
                                               "--ros-args", "-p", f"robot:={args.robot}"],
                              env, out),
        "sim_node": start("sim_node", ["-m", "srb_jump_ros.sim_node", "--ros-args", "-p",
                                       f"video:={video}", "-p", f"robot:={args.robot}"],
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
    reset = node.create_client(Trigger, "/sim/reset")

    def wait(what, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return
            for name, proc in procs.items():
                if proc.poll() is not None:
                    raise DemoError(f"{name} exited; see {out / (name + '.log')}")
            rclpy.spin_once(node, timeout_sec=0.05)
        raise DemoError(f"timed out after {timeout:.0f} s waiting for {what}")

    def start_recorder(i):
        """Record the i-th jump's bag; returns once it subscribes to the topics that matter."""
        bag = out / ("jump_bag" if i == 1 else f"jump_{i}_bag")
        name = "recorder" if i == 1 else f"recorder_{i}"
        procs[name] = start(name, ["-m", "srb_jump_apps.cli", "record", "-o", str(bag)],
                            env, out)
        # The recorder is the only /odom subscriber; /jump_trigger has sim_node's too.
        wait("the recorder", lambda: node.count_subscribers("/odom") >= 1
             and node.count_subscribers("/jump_trigger") >= 2, 30)
        return bag, name

    def stop_recorder(name):
        stop(procs.pop(name))
        wait("the recorder to leave", lambda: node.count_subscribers("/odom") == 0, 10)

    def mode():
        return status[-1].mode if status else ""

    def result_of(plan_id):
        return next((r for r in results if r.plan_id == plan_id), None)

    def run_one(jump, outcome):
        """Plan, arm, trigger, and wait for this plan's /jump_result; fills `outcome`."""
        label, height, forward, yaw = jump
        print(f"[demo] {label} jump: calling /plan_jump height={height} forward={forward} "
              f"yaw={yaw}")
        future = client.call_async(PlanJump.Request(height=height, forward=forward, yaw=yaw))
        sent = time.monotonic()
        wait("the plan", future.done, 60)
        response = future.result()
        print(f"[demo] answer in {1e3 * (time.monotonic() - sent):.0f} ms: {response.message}")
        if not response.success:
            outcome["error"] = f"planning failed: {response.message}"
            return
        traj = response.trajectory
        plan_id = traj.plan_id
        outcome.update(plan_id=plan_id, solve_ms=1e3 * response.solve_time,
                       solver=f"{traj.solver}/{traj.formulation}", iterations=traj.iterations)
        wait(f"the simulator to arm {plan_id}",
             lambda: status and status[-1].armed_plan_id == plan_id, 30)
        print(f"[demo] sim_node armed {plan_id}; publishing /jump_trigger")
        trigger.publish(Empty())
        # Match the plan id: a result of an earlier jump must not be taken for this one.
        wait(f"/jump_result of {plan_id}", lambda: result_of(plan_id) is not None, 60)
        r = outcome["result"] = result_of(plan_id)
        rel = (100 * (r.achieved_apex / r.planned_apex - 1)) if r.planned_apex else 0.0
        print(f"[demo] {label} jump result: success={r.success} fell={r.fell} "
              f"settled={r.settled}")
        print(f"[demo]   rise planned {r.planned_apex:.3f} m, achieved {r.achieved_apex:.3f} m "
              f"({rel:+.1f} %)")
        print(f"[demo]   landing error {100 * r.landing_error:.1f} cm, tracking rms "
              f"{100 * r.tracking_rms:.1f} cm, max |pitch| {r.max_abs_pitch:.3f} rad")
        print(f"[demo]   planner solve time {outcome['solve_ms']:.1f} ms "
              f"({outcome['solver']}, {outcome['iterations']} iterations)")

    def back_to_origin(previous):
        """Wait until the sim stands (and has re-armed the last plan), then /sim/reset."""
        status.clear()  # judge by statuses sent after the result, not older ones
        wait("the simulator to stand again", lambda: status and mode() not in BUSY, 30)
        r = previous.get("result")
        if r is not None and not r.fell and mode() != "FALLEN":
            # sim_node re-arms the landed plan once it stands; let that happen before the
            # reset, so that it cannot re-arm the old plan over the next one.
            try:
                wait("sim_node to re-arm the last plan", lambda: mode() == "ARMED"
                     and status[-1].armed_plan_id == previous["plan_id"], 5)
            except DemoError as exc:
                print(f"[demo] note: {exc}; resetting anyway")
        wait("/sim/reset", reset.service_is_ready, 10)
        future = reset.call_async(Trigger.Request())
        wait("the /sim/reset answer", future.done, 10)
        answer = future.result()
        if not answer.success:
            raise DemoError(f"/sim/reset refused: {answer.message}")
        print(f"[demo] /sim/reset: {answer.message}")

    outcomes, recorder = [], None
    try:
        wait("/plan_jump", client.service_is_ready, 60)
        wait("the simulator to stand", lambda: mode() == "STANDING", 60)
        for i, jump in enumerate(jumps, 1):
            outcome = {"jump": jump}
            outcomes.append(outcome)
            if i > 1:
                back_to_origin(outcomes[-2])
            outcome["bag"], recorder = start_recorder(i)
            if i == 1:
                print(f"[demo] nodes up after {time.monotonic() - t0:.1f} s")
            run_one(jump, outcome)
            time.sleep(1.0)  # let the recorder take the settling phase
            stop_recorder(recorder)
            recorder = None
    except DemoError as exc:
        print(f"[demo] {exc}")
        if outcomes and "result" not in outcomes[-1]:
            outcomes[-1].setdefault("error", str(exc))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if recorder is not None:
            stop(procs[recorder])
        stop(procs["sim_node"])
        stop(procs["planner_node"])

    analysis_ok, plots = True, []
    for i, outcome in enumerate(outcomes, 1):
        if "result" not in outcome:
            continue
        plot = out / ("jump.png" if i == 1 else f"jump_{i}.png")
        print(f"[demo] analysis of the {outcome['jump'][0]} jump ({outcome['bag'].name}):")
        sys.stdout.flush()
        analysis = subprocess.run([sys.executable, "-m", "srb_jump_apps.cli", "analyze",
                                   str(outcome["bag"]), "--plan-id", outcome["plan_id"],
                                   "--plot", str(plot)], env=env, cwd=ROOT)
        analysis_ok = analysis_ok and analysis.returncode == 0
        plots.append(plot)
    for i, outcome in enumerate(outcomes, 1):
        print(summary_line(i, outcome))
    for outcome in outcomes:
        if "bag" in outcome:
            print(f"[demo] bag:   {outcome['bag']}")
    for plot in plots:
        print(f"[demo] plot:  {plot}" + ("" if plot.exists() else " (not written)"))
    # sim_node numbers the videos by trigger: jump.mp4, jump_2.mp4, ...
    for path in sorted(out.glob("jump*.mp4")) or [video]:
        print(f"[demo] video: {path}" + ("" if path.exists() else " (not written)"))
    print(f"[demo] logs:  {out}/*.log; finished in {time.monotonic() - t0:.1f} s")
    ok = len(outcomes) == len(jumps) and all(
        o.get("result") is not None and o["result"].success for o in outcomes)
    return 0 if ok and analysis_ok else 1


if __name__ == "__main__":
    sys.exit(main())
