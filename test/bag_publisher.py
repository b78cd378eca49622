"""Publishes one synthetic jump with known numbers, for the record/analyze tests.

The scenario (pure functions, importable without rclpy) is a plan of 21 knots over 1 s and a
"simulator" stream 10.0..12.0 s (header stamps) that starts the jump at 10.5 s:

- planned CoM z = 0.18 + 0.10 sin(pi t), x = 0.2 t, pitch = 0.05 sin(2 pi t);
  push until 0.3 s, flight until 0.6 s; peak Fz 100 N (left), 90 N (right);
- achieved z = 0.18 + 0.08 sin(pi tau), x = 0.15 tau, pitch = 0.1 sin(2 pi tau) for tau in
  [0, 1] after the start; contact lost at tau = 0.30, back at tau = 0.62;
  peak Fz 110 N (left), 100 N (right).

So: rise 0.10 / 0.08 m, forward 0.20 / 0.15 m, max |pitch| 0.05 / 0.10 rad, landing error
|0.15 * 0.62 - 0.2 * 0.6| = 0.027 m, measured flight 0.32 s.

Run as a ROS process: latches the plan at once, waits until every other topic has a
subscriber, publishes the stream (paced), prints "published" and spins until SIGINT.

With `--live` it is a session that never ends, for crash tests: the stream is published over
and over in real time (one sample per 10 ms of wall clock; the jump, trigger and JumpResult in
every cycle) without waiting for subscribers. Sample k of the session (k = 0, 1, ...) is
stamped LIVE_EPOCH + k * 10 ms, LIVE_EPOCH being the wall-clock time [ns] printed in
"live since NS", and is published once the wall clock has passed its stamp; so a reader can
tell a gap from the stamps alone.
"""

import math
import sys
import time

PLAN_ID = "test-plan-1"
CONTACTS = ["left_wheel", "right_wheel"]
T0 = 10.5          # jump start on the stream's time base [s]
START = 10.0       # first stream stamp [s]
RATE = 100         # odom / contact forces [Hz]
SAMPLES = 201      # 10.00 .. 12.00 s
STATUS_EVERY = 5   # one SimStatus per 5 odom samples (20 Hz)
DT = 0.05
KNOTS = 21

RESULT = dict(plan_id=PLAN_ID, success=True, fell=False, planned_apex=0.10, achieved_apex=0.08,
              apex_error=-0.02, landing_error=0.027, yaw_error=0.001, max_abs_pitch=0.1,
              max_abs_roll=0.0, tracking_rms=0.012, settled=True)


def plan_knots():
    """Per knot: t, (x, y, z), pitch, forces [(fx, fy, fz)] * 2, in_contact, phase."""
    out = []
    for k in range(KNOTS):
        t = k * DT
        flight = 0.3 <= t + 1e-9 < 0.6
        bump = math.sin(math.pi * t / 0.3) if t < 0.3 else 0.0
        fz = (0.0, 0.0) if flight else (58.86 + 41.14 * bump, 58.86 + 31.14 * bump)
        phase = 0 if t < 0.3 else (1 if flight else 2)
        out.append(dict(t=t, pos=(0.2 * t, 0.0, 0.18 + 0.10 * math.sin(math.pi * t)),
                        pitch=0.05 * math.sin(2 * math.pi * t),
                        forces=[(1.0, 0.0, fz[0]), (1.0, 0.0, fz[1])],
                        in_contact=[not flight, not flight], phase=phase))
    return out


def stream():
    """Per sample i: stamp [ns], odom (x, z, pitch), contact (in_contact, fz per contact)."""
    out = []
    for i in range(SAMPLES):
        ns = int(START * 1e9) + i * 10_000_000
        j = i - 50                      # samples since the jump start
        tau = j / RATE
        inside = 0 <= j <= 100
        x = 0.15 * min(max(tau, 0.0), 1.0)
        z = 0.18 + (0.08 * math.sin(math.pi * tau) if inside else 0.0)
        pitch = 0.1 * math.sin(2 * math.pi * tau) if inside else 0.0
        air = 30 <= j < 62
        bump = math.sin(math.pi * j / 30) if 0 <= j < 30 else 0.0
        fz = (0.0, 0.0) if air else (58.86 + 51.14 * bump, 58.86 + 41.14 * bump)
        out.append(dict(ns=ns, x=x, z=z, pitch=pitch, in_contact=[not air, not air], fz=fz))
    return out


def status_mode(i):
    """Mode of the simulator at stream sample i."""
    j = i - 50
    if j < 0:
        return "ARMED"
    return "PUSH" if j < 30 else "FLIGHT" if j < 62 else "LANDING" if j < 100 else "STANDING"


def main(argv=None):
    """Publish the scenario on the real topics (`--live`: as an endless session)."""
    live = "--live" in (sys.argv[1:] if argv is None else argv)
    import rclpy
    from builtin_interfaces.msg import Duration, Time
    from geometry_msgs.msg import Point, Vector3
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from srb_jump_msgs.msg import (
        ContactForces,
        JumpResult,
        JumpTrajectory,
        JumpTrajectoryPoint,
        SimStatus,
    )
    from std_msgs.msg import Empty, Float64

    rclpy.init()
    node = rclpy.create_node("bag_publisher")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE)
    if live:
        # Keep-last, as sim_node publishes: a reliable keep-all writer stalls on the reader
        # of a killed recorder until DDS declares it gone (its lease, 20 s).
        keep_all = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                              reliability=ReliabilityPolicy.RELIABLE)
    plan_pub = node.create_publisher(JumpTrajectory, "/jump_trajectory", latched)
    pubs = {
        "/odom": node.create_publisher(Odometry, "/odom", keep_all),
        "/sim/contact_forces": node.create_publisher(ContactForces, "/sim/contact_forces",
                                                     keep_all),
        "/sim/status": node.create_publisher(SimStatus, "/sim/status", keep_all),
        "/jump_trigger": node.create_publisher(Empty, "/jump_trigger", keep_all),
        "/jump_result": node.create_publisher(JumpResult, "/jump_result", keep_all),
        "/joint_states": node.create_publisher(JointState, "/joint_states", keep_all),
        "/stand_height": node.create_publisher(Float64, "/stand_height", keep_all),
    }
    clock_pub = node.create_publisher(Clock, "/clock", keep_all)

    plan = JumpTrajectory(plan_id=PLAN_ID, robot="wheel_biped", mass=12.0,
                          inertia=[0.12, 0.0, 0.0, 0.0, 0.08, 0.0, 0.0, 0.0, 0.11],
                          friction=0.8, gravity=Vector3(z=-9.81), contact_names=CONTACTS,
                          dt=DT, stand_height=0.18, t_liftoff=0.3, t_touchdown=0.6, t_end=1.0,
                          jump_type="forward", height=0.1, forward=0.2, solver="ipopt",
                          formulation="seed", solver_status="Solve_Succeeded",
                          solver_success=True, iterations=42, solve_time=0.5)
    plan.header.frame_id = "odom"
    for knot in plan_knots():
        p = JumpTrajectoryPoint(phase=knot["phase"], in_contact=knot["in_contact"])
        ns = round(knot["t"] * 1e9)
        p.time_from_start = Duration(sec=ns // 10**9, nanosec=ns % 10**9)
        p.pose.position.x, p.pose.position.y, p.pose.position.z = knot["pos"]
        p.pose.orientation.w = math.cos(knot["pitch"] / 2)
        p.pose.orientation.y = math.sin(knot["pitch"] / 2)
        p.euler.y = knot["pitch"]
        p.forces = [Vector3(x=f[0], y=f[1], z=f[2]) for f in knot["forces"]]
        p.feet = [Point(y=0.15), Point(y=-0.15)]
        plan.points.append(p)
    plan_pub.publish(plan)
    print("plan latched", flush=True)

    def publish_sample(i, s, stamp):
        """Publish stream sample `i` (`s`, one of stream()) with header stamps `stamp`."""
        clock_pub.publish(Clock(clock=stamp))
        odom = Odometry(child_frame_id="base_link")
        odom.header.stamp, odom.header.frame_id = stamp, "odom"
        odom.pose.pose.position.x, odom.pose.pose.position.z = s["x"], s["z"]
        odom.pose.pose.orientation.w = math.cos(s["pitch"] / 2)
        odom.pose.pose.orientation.y = math.sin(s["pitch"] / 2)
        odom.twist.twist.linear.x = 0.15
        pubs["/odom"].publish(odom)
        cf = ContactForces(contact_names=CONTACTS, in_contact=s["in_contact"],
                           forces=[Vector3(z=f) for f in s["fz"]])
        cf.header.stamp = stamp
        pubs["/sim/contact_forces"].publish(cf)
        if i % STATUS_EVERY == 0:
            status = SimStatus(mode=status_mode(i), armed_plan_id=PLAN_ID, stand_height=0.18,
                               sim_time=s["ns"] * 1e-9, real_time_factor=1.0)
            status.header.stamp = stamp
            pubs["/sim/status"].publish(status)
            js = JointState(name=["left_hip", "left_knee"], position=[0.1 * i, -0.2 * i])
            js.header.stamp = stamp
            pubs["/joint_states"].publish(js)
            if i == 55:  # after the PUSH status: alignment stays on the PUSH (10.5 s)
                pubs["/jump_trigger"].publish(Empty())
        if i == 0:
            pubs["/stand_height"].publish(Float64(data=0.18))
        if i == 180:
            result = JumpResult(**RESULT)
            result.header.stamp = stamp
            pubs["/jump_result"].publish(result)

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)

    if live:
        return _live(node, publish_sample, Time)

    deadline = time.monotonic() + 60
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("no subscribers", flush=True)
            return 1
        spin_for(0.1)
    spin_for(1.0)

    for i, s in enumerate(stream()):
        publish_sample(i, s, Time(sec=s["ns"] // 10**9, nanosec=s["ns"] % 10**9))
        spin_for(0.002)
    print("published", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _live(node, publish_sample, time_cls):
    """Publish the stream cyclically in real time until SIGINT (see the module doc)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    samples = stream()
    period_ns = 10**9 // RATE
    epoch = (time.time_ns() // period_ns + 10) * period_ns
    print(f"live since {epoch}", flush=True)
    k = 0
    try:
        while True:
            ns = epoch + k * period_ns
            wait = (ns - time.time_ns()) * 1e-9
            if wait > 0:
                rclpy.spin_once(node, timeout_sec=wait)
                continue
            publish_sample(k % SAMPLES, samples[k % SAMPLES],
                           time_cls(sec=ns // 10**9, nanosec=ns % 10**9))
            # When each sample really went out: a starved publisher sends late, in a burst.
            print(f"sent {k} {time.time_ns()}", flush=True)
            k += 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
