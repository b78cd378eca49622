"""ROS 2 node: serves /plan_jump and publishes the plan on /jump_trajectory.

The plan's joints go out on /jump_joint_trajectory too (trajectory_msgs/JointTrajectory, latched
like /jump_trajectory; nothing is published there for a robot without an MJCF model), and the
planned robot is drawn in /jump_markers. Stamps are the node's clock: simulated time under
`use_sim_time` (the simulator's /clock; 0 before its first message), else wall time.

The NLP is built once at start-up; each request only re-parameterises and re-solves it. Requests
are served one at a time in arrival order (the service queue is deep enough that a burst is
queued, not dropped). Every failure is answered with success=false, an error code and a reason.

Parameters (see PARAMS): `config` and `robot` are read at start-up (read-only); `solver`,
`formulation` and `time_limit_s` may change at run time. A change is checked at once (a bad
value or combination is refused with the reason) and then applied by building a new planner on
the executor thread (about 1 s) and swapping it in; requests are served by the old planner until
the swap, and queued (not lost) while the new NLP is being built.
"""

import sys

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from srb_jump_msgs.msg import JumpTrajectory
from srb_jump_msgs.srv import PlanJump
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from srb_jump_apps.process import choose_gl_backend
from srb_jump_planner.errors import ConfigError
from srb_jump_planner.joint_plan import attach_joints, prepare_joints
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import FORMULATIONS, SOLVERS, load_planner_config
from srb_jump_planner.resources import config_path
from srb_jump_planner.robot import load_robot
from srb_jump_planner.service import PlanRequest, PlanService, shorten_message
from srb_jump_planner.urdf import UrdfTree, robot_description
from srb_jump_ros import msg_convert
from srb_jump_ros.msg_convert import joint_trajectory_msg, plan_markers, plan_to_msg
from srb_jump_ros.node_main import run_node
from srb_jump_ros.node_params import Param, accept, declare, finalize, refuse

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Keep all: a burst is queued, never dropped (keep-last 1000 lost 569 of 1600; ros_cli.py).
REQUEST_QUEUE = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL,
                           reliability=ReliabilityPolicy.RELIABLE)
PARAMS = (
    Param("config", str(config_path("planner.yaml")), "planner YAML (solver, knots, weights, "
          "time limit; the keys it sets over config/planner.yaml); read at start-up",
          read_only=True),
    Param("robot", "", "robot name (config/robots/NAME/), robot folder or robot.yaml; empty: the "
          "config's robot. Read at start-up", read_only=True),
    Param("solver", "", f"NLP solver: {' | '.join(SOLVERS)} (fatrop needs formulation "
          "condensed); empty at start-up: the config's. A change rebuilds the NLP (about 1 s)"),
    Param("formulation", "", f"transcription: {' | '.join(FORMULATIONS)}; empty at start-up: "
          "the config's. A change rebuilds the NLP (about 1 s)"),
    Param("time_limit_s", 0.0, "wall-clock limit of one request, fallback solver included [s]; "
          "0 at start-up: the config's. A change rebuilds the NLP (about 1 s)",
          range=(0.0, 3600.0)),
)
LIVE = ("solver", "formulation", "time_limit_s")  # parameters applied by a new planner


class PlannerNode(Node):
    """Thin ROS wrapper around PlanService."""

    def __init__(self):
        super().__init__("planner_node")
        p = declare(self, PARAMS)
        config = load_planner_config(p["config"])
        # Empty / 0 means "from the config": resolved here, so `ros2 param get` tells the truth.
        used = {"robot": p["robot"] or config.robot, "solver": p["solver"] or config.solver,
                "formulation": p["formulation"] or config.formulation,
                "time_limit_s": p["time_limit_s"] or config.time_limit_s}
        config = config.with_(**{name: used[name] for name in LIVE})
        robot = self.robot = load_robot(used["robot"])
        finalize(self, PARAMS, used)
        # The first start on a machine compiles the NLP (compiled_nlp), with progress here.
        self.planner = JumpPlanner(robot, config, progress=self.get_logger().info)
        prepare_joints(robot)   # the first answer's joint trajectory is not slower
        # The robot's frame tree, for the planned robot in /jump_markers (None: no model).
        self.tree = UrdfTree(robot_description(robot)) if robot.mj_model is not None \
            or getattr(robot, "urdf_path", None) else None
        self.service = self.make_service(self.planner, config)
        self.config = config  # the config the planner in service was built with
        self.wanted = config  # the config the parameters ask for (built on the next tick)
        self.rebuild_timer = self.create_timer(0.0, self.rebuild)
        self.rebuild_timer.cancel()
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.traj_pub = self.create_publisher(JumpTrajectory, "jump_trajectory", LATCHED)
        self.joint_pub = self.create_publisher(JointTrajectory, "jump_joint_trajectory", LATCHED)
        self.marker_pub = self.create_publisher(MarkerArray, "jump_markers", LATCHED)
        self.create_service(PlanJump, "plan_jump", self.on_plan_jump, qos_profile=REQUEST_QUEUE)
        # Markers are for people: built after the answer has gone out, not before.
        self.pending_markers = None
        self.marker_timer = self.create_timer(0.0, self.publish_markers)
        self.marker_timer.cancel()
        self.get_logger().info(
            f"ready: robot {robot.name}, {config.solver}/{config.formulation}, time limit "
            f"{config.time_limit_s:g} s, NLP built in {self.planner.setup_time_s():.2f} s")

    def make_service(self, planner, config):
        """The ROS-free service that answers requests with `planner`."""
        return PlanService(planner, self.robot, config)

    # ---------------------------------------------------------------- parameters
    def on_set_parameters(self, params):
        """Check solver / formulation / time limit; a valid change is built on the next tick."""
        changes = {p.name: p.value for p in params if p.name in LIVE}
        if not changes:
            return accept()
        try:
            # The config's own check: choices, ranges and the fatrop + seed combination.
            wanted = self.wanted.with_(**changes)
        except ConfigError as exc:
            asked = ", ".join(f"{name} {value!r}" for name, value in changes.items())
            return refuse(f"{asked} refused: {exc}")
        self.wanted = wanted
        self.rebuild_timer.reset()
        return accept()

    def rebuild(self):
        """Build a planner for the wanted settings and swap it in (one-shot timer)."""
        self.rebuild_timer.cancel()
        wanted, config = self.wanted, self.config
        if all(getattr(wanted, n) == getattr(config, n) for n in LIVE):
            return
        try:
            # No compile while serving: an NLP the cache lacks runs interpreted.
            planner = JumpPlanner(self.robot, wanted, compile=False)
        except Exception as exc:  # noqa: BLE001 - keep serving with the old planner
            self.get_logger().error(f"{wanted.solver}/{wanted.formulation} could not be built "
                                    f"({exc}); keeping {config.solver}/{config.formulation}")
            self.wanted = config
            self.set_parameters([Parameter(n, value=getattr(config, n)) for n in LIVE])
            return
        self.planner, self.service = planner, self.make_service(planner, wanted)
        self.config = wanted
        self.get_logger().info(
            f"now planning with {wanted.solver}/{wanted.formulation}, time limit "
            f"{wanted.time_limit_s:g} s (NLP built in {planner.setup_time_s():.2f} s)")

    def on_plan_jump(self, request, response):
        """Solve one request; publish the plan unless it is a dry run."""
        outcome = self.service.handle(PlanRequest(
            jump_type=request.jump_type, height=request.height, forward=request.forward,
            lateral=request.lateral, yaw=request.yaw, stand_height=request.stand_height,
            dry_run=request.dry_run))
        response.success, response.error_code = outcome.success, outcome.error_code
        response.message, response.solve_time = outcome.message, float(outcome.solve_time)
        if not outcome.success:
            self.get_logger().warning(outcome.message)
            return response
        try:
            # The NLP's joints (kinodynamic), else inverse kinematics of the plan (about 20 ms).
            plan = attach_joints(outcome.plan, self.robot)
            msg = plan_to_msg(plan, stamp=self.get_clock().now().to_msg())
            joints = joint_trajectory_msg(plan, stamp=msg.header.stamp)
        except Exception as exc:  # noqa: BLE001 - answer, never crash the node
            response.success, response.error_code = False, PlanJump.Response.SOLVER_FAILED
            response.message = shorten_message(
                f"solver failed: plan could not be converted: {exc}")
            self.get_logger().error(response.message)
            return response
        response.trajectory = msg if request.return_trajectory else msg_convert.without_points(msg)
        if not request.dry_run:
            self.traj_pub.publish(msg)
            if joints is not None:
                self.joint_pub.publish(joints)
            self.pending_markers = (plan, msg.header.stamp)
            self.marker_timer.reset()
        self.get_logger().info(outcome.message + (" (dry run)" if request.dry_run else ""))
        return response


    def publish_markers(self):
        """Publish the markers of the last published plan (one-shot)."""
        self.marker_timer.cancel()
        if self.pending_markers is not None:
            plan, stamp = self.pending_markers
            self.pending_markers = None
            self.marker_pub.publish(plan_markers(plan, stamp=stamp, tree=self.tree))


def main(args=None):
    """Entry point of `ros2 run srb_jump_planner planner_node`."""
    choose_gl_backend(renders=False)   # run as a script: before load_robot imports MuJoCo
    return run_node("planner_node", PlannerNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
