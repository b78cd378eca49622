"""ROS 2 node: the MuJoCo wheel biped, balancing, jumping on /jump_trigger.

Physics and control run in this node's main loop at the simulation's control rate, paced to
wall time by `real_time_factor` (0 = as fast as possible); ROS callbacks are served between
ticks, so the simulation is never touched from two threads.
"""

import sys

import rclpy
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from srb_jump_msgs.msg import ContactForces, JumpResult, JumpTrajectory, SimStatus
from std_msgs.msg import Empty, Float64
from std_srvs.srv import Trigger

from sim_bridge import sim_msgs
from sim_bridge.pacing import WallClockPacer
from sim_bridge.plan_io import load_plan
from sim_bridge.simulation import Simulation
from srb_jump_planner.msg_convert import msg_to_plan
from srb_jump_planner.node_main import run_node

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
BUSY = ("PUSH", "FLIGHT", "LANDING")


class SimNode(Node):
    """Thin ROS wrapper around sim_bridge.simulation.Simulation."""

    def __init__(self):
        super().__init__("sim_node")
        p = {name: self.declare_parameter(name, default).value for name, default in (
            ("headless", True), ("real_time_factor", 1.0), ("publish_rate", 100.0),
            ("status_rate", 10.0), ("robot", "wheel_biped"), ("stand_height", 0.0),
            ("perturb", ""), ("config", ""), ("video", ""), ("rearm", True))}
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
        self.pending_plan = None
        self.rearm = False
        self.rtf = 0.0
        self.get_logger().info(
            f"ready: {p['robot']} standing at {self.sim.stand_height:.3f} m, control "
            f"{self.sim.control_rate_hz:.0f} Hz, real-time factor {p['real_time_factor']:g}")

    # -------------------------------------------------------------- subscriptions
    def on_trajectory(self, msg):
        """Arm a received plan, or log why it is rejected."""
        try:
            plan = msg_to_plan(msg)
            if self.sim.mode.value in BUSY:
                # Checked now, armed once the running jump has landed.
                load_plan(plan, robot=self.sim.robot)
                self.pending_plan = plan
                self.get_logger().info(f"plan {msg.plan_id} queued until the jump has landed")
                return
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
        when = sim_msgs.stamp(self.sim.time)
        self.pub_clock.publish(Clock(clock=when))
        self.pub_odom.publish(sim_msgs.odometry(self.sim, when))
        self.pub_joints.publish(sim_msgs.joint_state(self.sim, when))
        self.pub_forces.publish(sim_msgs.contact_forces(self.sim, when))

    def publish_status(self, rtf=None):
        """SimStatus: mode, armed plan, stand height, last measured real-time factor."""
        self.rtf = self.rtf if rtf is None else rtf
        msg = sim_msgs.status(self.sim, self.rtf)
        self.pub_status.publish(msg)
        self.last_mode = msg.mode

    def publish_results(self):
        """One JumpResult per finished jump."""
        while self.sim.results:
            msg = sim_msgs.jump_result(self.sim.results.popleft(), sim_msgs.stamp(self.sim.time))
            self.pub_result.publish(msg)
            self.rearm = self.params["rearm"] and not msg.fell
            if self.video is not None:
                path = self.video.finish()
                self.get_logger().info(f"video written to {path}")
            self.get_logger().info(
                f"jump {msg.plan_id}: success={msg.success} rise {msg.achieved_apex:.3f} m "
                f"(planned {msg.planned_apex:.3f}), landing error {msg.landing_error:.3f} m")

    # --------------------------------------------------------------------- main loop
    def run(self, executor):
        """Step the simulation paced to wall time; serve callbacks between ticks."""
        pub_every = max(1, int(round(self.sim.control_rate_hz / self.params["publish_rate"])))
        status_every = max(1, int(round(self.sim.control_rate_hz / self.params["status_rate"])))
        viewer, keys = None, []
        if not self.params["headless"]:
            try:
                import mujoco.viewer

                viewer = mujoco.viewer.launch_passive(self.sim.model, self.sim.data,
                                                      key_callback=keys.append)
            except Exception as exc:  # noqa: BLE001 - no display: keep simulating headless
                self.get_logger().error(f"viewer unavailable ({exc}); running headless")
        pacer = WallClockPacer(self.sim.time, self.params["real_time_factor"])
        tick = 0
        while rclpy.ok() and (viewer is None or viewer.is_running()):
            executor.spin_once(timeout_sec=0.0)
            while keys:  # the viewer calls back from its own thread
                self.on_key(keys.pop(0))
            if self.sim.time < pacer.sim0:
                pacer.restart(self.sim.time)
            wait = pacer.wait_time(self.sim.time)
            if wait > 0.002:
                executor.spin_once(timeout_sec=wait - 0.001)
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
            if self.rearm and self.pending_plan is None and self.sim.mode.value == "STANDING":
                # Like the space bar of the workflow this replaces: the same jump again.
                self.rearm = False
                self.pending_plan = self.sim.last_plan
            if self.pending_plan is not None and self.sim.mode.value not in BUSY:
                plan, self.pending_plan = self.pending_plan, None
                try:
                    data = self.sim.arm(plan)
                    self.get_logger().info(f"armed plan {data.plan_id} again / from the queue")
                except ValueError as exc:
                    self.get_logger().error(f"queued plan rejected: {exc}")
            if tick % status_every == 0 or self.sim.mode.value != self.last_mode:
                self.publish_status(pacer.measure(self.sim.time))

    def close(self):
        """Finish a video in progress."""
        if self.video is not None:
            self.video.close()

    def on_key(self, code):
        """Viewer keys: space publishes /jump_trigger, up/down stand height, r resets."""
        if code == 32:
            self.pub_trigger.publish(Empty())
        elif code in (265, 264):
            lo, hi = self.sim.height_range
            h = self.sim.stand_height + (0.01 if code == 265 else -0.01)
            self.on_stand_height(Float64(data=float(min(max(h, lo), hi))))
        elif code in (82, 114):
            self.on_reset(None, Trigger.Response())


def main(args=None):
    """Entry point of `ros2 run srb_jump_planner sim_node`."""
    return run_node("sim_node", SimNode, run=SimNode.run, args=args)


if __name__ == "__main__":
    sys.exit(main())
