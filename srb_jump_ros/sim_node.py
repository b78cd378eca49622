"""ROS 2 node: the MuJoCo wheel biped, balancing, jumping on /jump_trigger.

Physics and control run in this node's main loop at the simulation's control rate, paced to
wall time by `real_time_factor` (0 = as fast as possible); ROS callbacks are served between
ticks, so the simulation is never touched from two threads.

Frames: /robot_description, /tf_static and /tf (odom -> base_link, com, plan and the joints)
come from srb_jump_ros.frames, at the rate of /odom and /joint_states.

Time: /clock and every stamp are the node's simulated clock, which never runs backwards. MuJoCo's
time restarts at 0 on /sim/reset; the clock continues from where it was (an offset accumulated
over the resets, plus one control step), and the pacer re-anchors, so the simulation goes on at
the requested real-time factor instead of racing to catch up. A stall longer than the pacer's
max_lag is dropped the same way. SimStatus.sim_time is MuJoCo's time since the last reset.

Parameters (see PARAMS): headless, robot, config, perturb and video are read at start-up
(read-only: the perturbation is built into the MuJoCo model, restart the node to change it);
real_time_factor, publish_rate, status_rate, stand_height and rearm are applied at once.

Input: every subscription is raw and decoded in guard.subscribe, so a sample that is not a
message (any bytes can arrive, and a latched one arrives again after a restart) is refused:
logged once per cause and counted in SimStatus.rejected_messages, like an out-of-range
/stand_height. Plans the gate refuses are counted in SimStatus.rejected_plans.
"""

import sys
import time
from pathlib import Path

import rclpy
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from srb_jump_msgs.msg import ContactForces, JumpResult, JumpTrajectory, SimStatus
from std_msgs.msg import Empty, Float64
from std_srvs.srv import Trigger

from sim_bridge.pacing import MAX_FACTOR, SimClock, WallClockPacer
from sim_bridge.simulation import Simulation
from srb_jump_planner.safe_io import shorten
from srb_jump_planner.urdf import robot_description
from srb_jump_ros import guard, sim_msgs
from srb_jump_ros.frames import RobotFrames
from srb_jump_ros.msg_convert import msg_to_plan
from srb_jump_ros.node_main import run_node
from srb_jump_ros.node_params import Param, accept, declare, finalize, refuse

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
UINT32_MAX = 2**32 - 1
# The loop runs the simulation up to AHEAD_S of wall time ahead, then waits for messages (a
# wait set per control tick would cost more than the tick); while it runs ahead it looks for
# them every POLL_S.
AHEAD_S = 0.005  # [s]
POLL_S = 0.002  # [s]
# The last results reach a subscriber that joins late (`ros2 topic echo /jump_result`).
RESULTS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
PARAMS = (
    Param("headless", True, "run without the MuJoCo viewer; read at start-up", read_only=True),
    Param("real_time_factor", 1.0, "simulated seconds per wall second; 0 = as fast as "
          "possible. Applied at once", range=(0.0, MAX_FACTOR)),
    Param("publish_rate", 100.0, "rate of /clock, /odom, /tf, /joint_states, /sim/contact_forces "
          "[Hz] (at most the control rate); applied at once", range=(0.1, 1000.0)),
    Param("status_rate", 10.0, "rate of /sim/status [Hz], also published on every mode "
          "change; applied at once", range=(0.1, 1000.0)),
    Param("robot", "wheel_biped", "robot name (config/robots/NAME/) or robot folder; read at "
          "start-up",
          read_only=True),
    Param("stand_height", 0.0, "commanded CoM height while standing [m], within the robot's "
          "range (0 at start-up: the robot's default); applied at once, like /stand_height, "
          "and follows /stand_height and the stand height of an armed plan"),
    Param("perturb", "", "model perturbation, e.g. mass=1.1,friction=0.7,tilt=0.03,noise=1.0,"
          "seed=3; built into the MuJoCo model at start-up (restart the node to change it)",
          read_only=True),
    Param("config", "", "controller YAML over config/sim.yaml and the robot's sim.yaml (empty: "
          "none); read at start-up",
          read_only=True),
    Param("video", "", "mp4 path: record each jump (empty: no video); read at start-up",
          read_only=True),
    Param("rearm", True, "after landing, arm the same plan again so the next trigger repeats "
          "it; applied at once"),
)


class SimNode(Node):
    """Thin ROS wrapper around sim_bridge.simulation.Simulation."""

    def __init__(self):
        super().__init__("sim_node")
        self.refusals = guard.Refusals(self.get_logger())  # run_node's executor counts here too
        p = declare(self, PARAMS)
        if p["config"] and not Path(p["config"]).is_file():
            raise ValueError(f"config: {p['config']!r} is not a file")
        # config/sim.yaml, the robot's own sim.yaml, then the user's file over both
        self.sim = Simulation(stand_height=p["stand_height"] or None, perturb=p["perturb"],
                              config=p["config"] or None, robot=p["robot"])
        p["stand_height"] = self.sim.stand_height
        finalize(self, PARAMS, p, ranges={"stand_height": self.sim.height_range})
        self.params = p
        self.sim_clock = SimClock(1.0 / self.sim.control_rate_hz)  # /clock, stamps
        self.pacer = WallClockPacer(self.sim_time(), p["real_time_factor"])
        self.pub_every = self.status_every = 1
        self.set_rates(p["publish_rate"], p["status_rate"])
        self.video = None
        if p["video"]:
            from sim_bridge.media import JumpVideo

            self.video = JumpVideo(self.sim, p["video"])
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        self.pub_odom = self.create_publisher(Odometry, "odom", 10)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_forces = self.create_publisher(ContactForces, "sim/contact_forces", 10)
        self.pub_status = self.create_publisher(SimStatus, "sim/status", 10)
        # /robot_description, /tf_static (latched) and /tf (with the state, below)
        self.frames = RobotFrames(self, self.sim, robot_description(self.sim.robot),
                                  sim_msgs.stamp(self.sim_time()))
        if self.frames.source.missing:
            self.get_logger().warning(
                f"the robot's URDF has moving joints the MuJoCo model lacks (shown at 0 on "
                f"/tf, not on /joint_states): {shorten(', '.join(self.frames.source.missing))}")
        self.pub_result = self.create_publisher(JumpResult, "jump_result", RESULTS)
        self.pub_trigger = self.create_publisher(Empty, "jump_trigger", 10)
        # Raw: the gate sizes a trajectory before it is deserialized (see on_trajectory).
        self.traj_sub = guard.subscribe(self, JumpTrajectory, "jump_trajectory",
                                        self.on_trajectory, LATCHED, self.refusals, raw=True)
        guard.subscribe(self, Empty, "jump_trigger", self.on_trigger, 10, self.refusals)
        self.height_sub = guard.subscribe(self, Float64, "stand_height", self.on_stand_height,
                                          10, self.refusals)
        self.create_service(Trigger, "sim/reset", self.on_reset)
        self.last_mode = None
        # Like the space bar of the workflow this replaces: after a landing the same jump
        # is armed again (the simulator's queue policy).
        self.sim.repeat = p["rearm"]
        self.rtf = 0.0
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.get_logger().info(
            f"ready: {p['robot']} standing at {self.sim.stand_height:.3f} m, control "
            f"{self.sim.control_rate_hz:.0f} Hz, real-time factor {p['real_time_factor']:g}")

    # -------------------------------------------------------------- subscriptions
    def on_trajectory(self, msg):
        """Gate a received plan and arm it; a refused one is logged and shown on /sim/status.

        The size comes first, before any conversion: from a raw subscription (serialized
        bytes) the byte count before deserializing, from a message its point count, then its
        serialized size. rclpy deserializes a message at ~50 us per point before the callback
        runs, so only the raw form keeps a 100 000-point trajectory from stalling the loop.
        Bytes that do not decode are a refused message (rejected_messages), not a plan.
        """
        gate = self.sim.gate
        plan_id = "(not deserialized)"
        try:
            size = None
            if isinstance(msg, (bytes, bytearray, memoryview)):
                size = len(msg)
                gate.check_message_size(plan_id, 0, size)
                msg = guard.decode(msg, JumpTrajectory)
            plan_id = shorten(msg.plan_id, 64)
            gate.check_message_size(msg.plan_id, len(msg.points),
                                    size or (lambda: len(serialize_message(msg))))
            try:
                plan = msg_to_plan(msg)
            except ValueError as exc:
                raise gate.reject(msg.plan_id, str(exc)) from None
            # Checked now; mid-jump it is armed once the running jump has landed.
            if self.sim.queue(plan) == "queued":
                self.get_logger().info(f"plan {plan_id} queued until the jump has landed")
        except guard.Undecodable as exc:
            self.refusals.refuse(self.traj_sub.topic_name, str(exc), "undecodable")
            self.publish_status()
            return
        except ValueError as exc:
            # Each refused plan is news to whoever sent it; a flood of them is not.
            self.refusals.log(("plan", "rejected"), f"plan {plan_id!r} rejected: {exc}",
                              level="error", burst=5)
            self.publish_status()
            return
        self.get_logger().info(f"armed plan {plan_id} ({shorten(msg.jump_type or 'jump', 40)}, "
                               f"rise {msg.height:.3f} m); waiting for /jump_trigger")
        self.publish_status()

    def on_trigger(self, _msg):
        """Execute the armed plan; without one, warn and do nothing."""
        if self.sim.trigger():
            self.get_logger().info(f"jump {self.sim.plan.plan_id} triggered")
            if self.video is not None:
                self.video.start()
        else:
            self.refusals.log(("trigger", "ignored"), "/jump_trigger ignored: no armed plan "
                              f"(mode {self.sim.mode.value})", burst=3)
        self.publish_status()

    def on_stand_height(self, msg):
        """Change the stand height within the robot's range."""
        try:
            self.sim.set_stand_height(msg.data)
        except ValueError as exc:
            self.refusals.refuse(self.height_sub.topic_name, str(exc), "out of range")
            return
        self.sync_stand_height()
        self.get_logger().info(f"stand height set to {msg.data:.3f} m")

    def on_reset(self, _request, response):
        """Put the robot back standing at the origin."""
        before = self.sim.time
        try:
            self.sim.reset()
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        # MuJoCo's time restarts at 0; the published clock goes on, one control step later.
        self.sim_clock.reset(before, self.sim.time)
        self.pacer.restart(self.sim_time())
        response.success, response.message = True, "reset: standing at the origin"
        self.publish_status()
        return response

    # ------------------------------------------------------------------- publishing
    def publish_state(self):
        """Clock, odometry, /tf, joint states and contact forces at the current sim time."""
        when = sim_msgs.stamp(self.sim_time())
        self.pub_clock.publish(Clock(clock=when))
        self.pub_odom.publish(sim_msgs.odometry(self.sim, when))
        self.frames.publish(when)
        self.pub_joints.publish(sim_msgs.joint_state(self.sim, when, self.frames.source))
        self.pub_forces.publish(sim_msgs.contact_forces(self.sim, when))

    def publish_status(self, rtf=None):
        """SimStatus: mode, armed plan, stand height, last measured real-time factor."""
        self.rtf = self.rtf if rtf is None else rtf
        msg = sim_msgs.status(self.sim, self.rtf, sim_msgs.stamp(self.sim_time()))
        gate = self.sim.gate  # the last refused plan and why
        msg.last_rejected_plan_id, msg.last_rejection = (gate.last_rejected_plan_id,
                                                         gate.last_rejection)
        msg.rejected_plans = min(gate.rejected, UINT32_MAX)
        # Messages refused on any input (bytes that decode to nothing, values out of range).
        msg.rejected_messages = min(self.refusals.count, UINT32_MAX)
        msg.last_rejected_message = self.refusals.last
        self.pub_status.publish(msg)
        self.last_mode = msg.mode

    def publish_results(self):
        """One JumpResult per finished jump."""
        while self.sim.results:
            msg = sim_msgs.jump_result(self.sim.results.popleft(),
                                       sim_msgs.stamp(self.sim_time()))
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
        viewer, keys = None, []
        if not self.params["headless"]:
            try:
                import mujoco.viewer

                viewer = mujoco.viewer.launch_passive(self.sim.model, self.sim.data,
                                                      key_callback=keys.append)
            except Exception as exc:  # noqa: BLE001 - no display: keep simulating headless
                self.get_logger().error(f"viewer unavailable ({exc}); running headless")
        pacer = self.pacer
        pacer.restart(self.sim_time())
        stalls, tick = pacer.stalls, 0
        polled = 0.0
        while rclpy.ok() and (viewer is None or viewer.is_running()):
            now = time.monotonic()
            if now - polled >= POLL_S:
                executor.spin_once(timeout_sec=0.0)
                polled = now
            while keys:  # the viewer calls back from its own thread
                self.on_key(keys.pop(0))
            wait = pacer.wait_time(self.sim_time())
            if pacer.stalls != stalls:
                stalls = pacer.stalls
                self.get_logger().warning(
                    f"simulation stalled or slower than real_time_factor {pacer.rtf:g}: "
                    f"{pacer.dropped:.2f} s of wall time dropped so far (not caught up)",
                    throttle_duration_sec=10.0)
            if wait > AHEAD_S:
                executor.spin_once(timeout_sec=wait - 0.001)
                polled = time.monotonic()
                continue
            self.sim.step()
            tick += 1
            if self.video is not None:
                self.video.capture()
            if tick % self.pub_every == 0:
                self.publish_state()
                self.publish_results()
                if viewer is not None:
                    viewer.sync()
            if tick % self.status_every == 0 or self.sim.mode.value != self.last_mode:
                self.publish_status(pacer.measure(self.sim_time()))
                self.sync_stand_height()

    # ------------------------------------------------------------------- parameters
    def sim_time(self):
        """The published simulated time [s]: MuJoCo's time plus the offset of the resets."""
        return self.sim_clock.time(self.sim.time)

    def set_rates(self, publish_rate, status_rate):
        """Publish state and status every so many control ticks."""
        hz = self.sim.control_rate_hz
        self.pub_every = max(1, int(round(hz / publish_rate)))
        self.status_every = max(1, int(round(hz / status_rate)))

    def sync_stand_height(self):
        """Keep the stand_height parameter at the height the controller uses."""
        if self.get_parameter("stand_height").value != self.sim.stand_height:
            self.set_parameters([Parameter("stand_height", value=float(self.sim.stand_height))])

    def on_set_parameters(self, params):
        """Apply real_time_factor, rates, stand height and rearm, or refuse with the reason."""
        new = {p.name: p.value for p in params}
        if "stand_height" in new and new["stand_height"] != self.sim.stand_height:
            try:
                self.sim.set_stand_height(new["stand_height"])
            except ValueError as exc:
                return refuse(f"stand_height: {exc}")
        if "real_time_factor" in new:
            self.pacer.set_rate(new["real_time_factor"], self.sim_time())
        if "publish_rate" in new or "status_rate" in new:
            self.set_rates(new.get("publish_rate", self.params["publish_rate"]),
                           new.get("status_rate", self.params["status_rate"]))
        if "rearm" in new:
            self.sim.repeat = bool(new["rearm"])
            if not new["rearm"] and self.sim.queued_plan is self.sim.last_plan:
                self.sim.queued_plan = None  # the repeat armed by a landing, not a new plan
        self.params.update({k: v for k, v in new.items() if k in self.params})
        return accept()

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
