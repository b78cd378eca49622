"""ROS 2 node: the MuJoCo wheel biped, balancing, jumping on /jump_trigger.

Physics and control run in this node's main loop at the simulation's control rate, paced to
wall time by `real_time_factor` (0 = as fast as possible); ROS callbacks are served between
ticks, so the simulation is never touched from two threads.
"""

import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from srb_jump_msgs.msg import ContactForces, JumpResult, JumpTrajectory, SimStatus
from std_msgs.msg import Empty, Float64
from std_srvs.srv import Trigger

from sim_bridge.simulation import Simulation
from srb_jump_planner.msg_convert import msg_to_plan

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RESULT_FIELDS = ("success", "fell", "planned_apex", "achieved_apex", "apex_error",
                 "landing_error", "yaw_error", "max_abs_pitch", "max_abs_roll", "tracking_rms",
                 "settled")


def _stamp(seconds):
    from builtin_interfaces.msg import Time

    sec = int(seconds)
    return Time(sec=sec, nanosec=int((seconds - sec) * 1e9))


class SimNode(Node):
    """Thin ROS wrapper around sim_bridge.simulation.Simulation."""

    def __init__(self):
        super().__init__("sim_node")
        p = {name: self.declare_parameter(name, default).value for name, default in (
            ("headless", True), ("real_time_factor", 1.0), ("publish_rate", 100.0),
            ("status_rate", 10.0), ("robot", "wheel_biped"), ("stand_height", 0.0),
            ("perturb", ""), ("config", ""), ("video", ""))}
        self.params = p
        self.sim = Simulation(stand_height=p["stand_height"] or None, perturb=p["perturb"],
                              config=p["config"] or None, robot=p["robot"])
        self.video = None
        if p["video"]:
            from sim_bridge.media import JumpVideo

            self.video = JumpVideo(self.sim, p["video"])
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        self.pub_odom = self.create_publisher(Odometry, "odom", 10)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_forces = self.create_publisher(ContactForces, "sim/contact_forces", 10)
        self.pub_status = self.create_publisher(SimStatus, "sim/status", 10)
        self.pub_result = self.create_publisher(JumpResult, "jump_result", 10)
        self.pub_trigger = self.create_publisher(Empty, "jump_trigger", 10)
        self.create_subscription(JumpTrajectory, "jump_trajectory", self.on_trajectory, LATCHED)
        self.create_subscription(Empty, "jump_trigger", self.on_trigger, 10)
        self.create_subscription(Float64, "stand_height", self.on_stand_height, 10)
        self.create_service(Trigger, "sim/reset", self.on_reset)
        self.last_mode = None
        self.get_logger().info(
            f"ready: {p['robot']} standing at {self.sim.stand_height:.3f} m, control "
            f"{self.sim.control_rate_hz:.0f} Hz, real-time factor {p['real_time_factor']:g}")

    # -------------------------------------------------------------- subscriptions
    def on_trajectory(self, msg):
        """Arm a received plan, or log why it is rejected."""
        try:
            plan = msg_to_plan(msg)
            self.sim.arm(plan)
        except ValueError as exc:
            self.get_logger().error(f"plan {msg.plan_id!r} rejected: {exc}")
            return
        self.get_logger().info(f"armed plan {msg.plan_id} ({msg.jump_type or 'jump'}, rise "
                               f"{msg.height:.3f} m); waiting for /jump_trigger")
        self.publish_status()

    def on_trigger(self, _msg):
        """Execute the armed plan; without one, warn and do nothing."""
        if self.sim.trigger():
            self.get_logger().info(f"jump {self.sim.plan.plan_id} triggered")
            if self.video is not None:
                self.video.start()
        else:
            self.get_logger().warning(
                f"/jump_trigger ignored: no armed plan (mode {self.sim.mode.value})")
        self.publish_status()

    def on_stand_height(self, msg):
        """Change the stand height within the robot's range."""
        try:
            self.sim.set_stand_height(msg.data)
        except ValueError as exc:
            self.get_logger().error(f"/stand_height rejected: {exc}")
            return
        self.get_logger().info(f"stand height set to {msg.data:.3f} m")

    def on_reset(self, _request, response):
        """Put the robot back standing at the origin."""
        try:
            self.sim.reset()
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success, response.message = True, "reset: standing at the origin"
        self.publish_status()
        return response

    # ------------------------------------------------------------------- publishing
    def publish_state(self):
        """Clock, odometry, joint states and contact forces at the current sim time."""
        stamp = _stamp(self.sim.time)
        self.pub_clock.publish(Clock(clock=stamp))
        # The single rigid body the planner models: whole-robot CoM, base attitude.
        _, quat = self.sim.base_pose()
        pos, lin = self.sim.com_state()
        _, ang = self.sim.base_twist()
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, "odom", "com"
        o = odom.pose.pose
        o.position.x, o.position.y, o.position.z = map(float, pos)
        o.orientation.w, o.orientation.x, o.orientation.y, o.orientation.z = map(float, quat)
        t = odom.twist.twist
        t.linear.x, t.linear.y, t.linear.z = map(float, lin)
        t.angular.x, t.angular.y, t.angular.z = map(float, ang)
        self.pub_odom.publish(odom)
        joints = JointState(name=list(self.sim.joint_names))
        joints.header.stamp = stamp
        joints.position = [float(x) for x in self.sim.joint_positions()]
        joints.velocity = [float(x) for x in self.sim.joint_velocities()]
        joints.effort = [float(x) for x in self.sim.joint_efforts()]
        self.pub_joints.publish(joints)
        forces = self.sim.contact_forces()
        cf = ContactForces(contact_names=list(forces))
        cf.header.stamp, cf.header.frame_id = stamp, "odom"
        cf.forces = [Vector3(x=float(f[0]), y=float(f[1]), z=float(f[2]))
                     for f in forces.values()]
        cf.in_contact = [bool(np.linalg.norm(f) > 1e-6) for f in forces.values()]
        self.pub_forces.publish(cf)

    def publish_status(self, rtf=0.0):
        """SimStatus: mode, armed plan, stand height."""
        s = self.sim.status()
        msg = SimStatus(mode=s["mode"], armed_plan_id=s["plan_id"] if s["mode"] == "ARMED"
                        else "", stand_height=float(s["stand_height"]), sim_time=self.sim.time,
                        real_time_factor=float(rtf))
        msg.header.stamp = _stamp(self.sim.time)
        self.pub_status.publish(msg)
        self.last_mode = s["mode"]

    def publish_results(self):
        """One JumpResult per finished jump."""
        while self.sim.results:
            r = self.sim.results.popleft()
            msg = JumpResult(plan_id=str(r["plan_id"]))
            msg.header.stamp = _stamp(self.sim.time)
            for name in RESULT_FIELDS:
                setattr(msg, name, type(getattr(msg, name))(r[name]))
            self.pub_result.publish(msg)
            if self.video is not None:
                path = self.video.finish()
                self.get_logger().info(f"video written to {path}")
            self.get_logger().info(
                f"jump {msg.plan_id}: success={msg.success} rise {msg.achieved_apex:.3f} m "
                f"(planned {msg.planned_apex:.3f}), landing error {msg.landing_error:.3f} m")

    # --------------------------------------------------------------------- main loop
    def run(self, executor):
        """Step the simulation paced to wall time; serve callbacks between ticks."""
        rtf = float(self.params["real_time_factor"])
        pub_every = max(1, int(round(self.sim.control_rate_hz / self.params["publish_rate"])))
        status_every = max(1, int(round(self.sim.control_rate_hz / self.params["status_rate"])))
        viewer = None
        if not self.params["headless"]:
            try:
                viewer = self.open_viewer()
            except Exception as exc:  # noqa: BLE001 - no display: keep simulating headless
                self.get_logger().error(f"viewer unavailable ({exc}); running headless")
        wall0, sim0, tick = time.perf_counter(), self.sim.time, 0
        window = (wall0, sim0)
        measured_rtf = 0.0
        while rclpy.ok() and (viewer is None or viewer.is_running()):
            executor.spin_once(timeout_sec=0.0)
            if rtf > 0:
                ahead = (self.sim.time - sim0) / rtf - (time.perf_counter() - wall0)
                if ahead > 0.002:
                    executor.spin_once(timeout_sec=ahead - 0.001)
                    continue
            self.sim.step()
            tick += 1
            if self.video is not None:
                self.video.capture()
            if tick % pub_every == 0:
                self.publish_state()
                self.publish_results()
                if viewer is not None:
                    viewer.sync()
            if tick % status_every == 0 or self.sim.mode.value != self.last_mode:
                now = time.perf_counter()
                if now > window[0]:
                    measured_rtf = (self.sim.time - window[1]) / (now - window[0])
                window = (now, self.sim.time)
                self.publish_status(measured_rtf)

    def open_viewer(self):
        """MuJoCo viewer: space publishes /jump_trigger, up/down stand height, r resets."""
        import mujoco.viewer

        keys = {32: "space", 265: "up", 264: "down", 82: "r"}

        def on_key(code):
            key = keys.get(code)
            if key == "space":
                self.pub_trigger.publish(Empty())
            elif key in ("up", "down"):
                h = self.sim.stand_height + (0.01 if key == "up" else -0.01)
                lo, hi = self.sim.height_range
                self.pub_stand_height_value(min(max(h, lo), hi))
            elif key == "r":
                self.sim.reset()

        return mujoco.viewer.launch_passive(self.sim.model, self.sim.data, key_callback=on_key)

    def pub_stand_height_value(self, h):
        """Apply a stand height chosen in the viewer."""
        self.on_stand_height(Float64(data=float(h)))


def main(args=None):
    """Entry point of `ros2 run srb_jump_planner sim_node`."""
    rclpy.init(args=args)
    try:
        node = SimNode()
    except Exception as exc:  # noqa: BLE001 - report a bad configuration in one line
        print(f"sim_node: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        node.run(executor)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        if node.video is not None:
            node.video.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
