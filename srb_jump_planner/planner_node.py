"""ROS 2 node: serves /plan_jump and publishes the plan on /jump_trajectory.

The NLP is built once at start-up; each request only re-parameterises and re-solves it. Requests
are served one at a time in arrival order (the service queue is deep enough that a burst is
queued, not dropped). Every failure is answered with success=false, an error code and a reason.
"""

import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from srb_jump_msgs.msg import JumpTrajectory
from srb_jump_msgs.srv import PlanJump
from visualization_msgs.msg import MarkerArray

from srb_jump_planner.msg_convert import plan_markers, plan_to_msg
from srb_jump_planner.node_main import run_node
from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.resources import config_path
from srb_jump_planner.robot import load_robot
from srb_jump_planner.service import PlanRequest, PlanService

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
REQUEST_QUEUE = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                           reliability=ReliabilityPolicy.RELIABLE)


class PlannerNode(Node):
    """Thin ROS wrapper around PlanService."""

    def __init__(self):
        super().__init__("planner_node")
        config_file = self.declare_parameter("config", str(config_path("planner.yaml"))).value
        config = load_planner_config(config_file)
        overrides = {name: self.declare_parameter(name, "").value
                     for name in ("robot", "solver", "formulation")}
        robot = load_robot(overrides["robot"] or config.robot)
        solver = overrides["solver"] or config.solver
        formulation = overrides["formulation"] or config.formulation
        config = config.with_(solver=solver, formulation=formulation)
        self.planner = JumpPlanner(robot, config, solver=solver, formulation=formulation)
        self.service = PlanService(self.planner, robot, config)
        self.traj_pub = self.create_publisher(JumpTrajectory, "jump_trajectory", LATCHED)
        self.marker_pub = self.create_publisher(MarkerArray, "jump_markers", LATCHED)
        self.create_service(PlanJump, "plan_jump", self.on_plan_jump, qos_profile=REQUEST_QUEUE)
        # Markers are for people: built after the answer has gone out, not before.
        self.pending_markers = None
        self.marker_timer = self.create_timer(0.0, self.publish_markers)
        self.marker_timer.cancel()
        self.get_logger().info(
            f"ready: robot {robot.name}, {solver}/{formulation}, NLP built in "
            f"{self.planner.setup_time_s():.2f} s")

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
            msg = plan_to_msg(outcome.plan, stamp=self.get_clock().now().to_msg())
        except Exception as exc:  # noqa: BLE001 - answer, never crash the node
            response.success, response.error_code = False, PlanJump.Response.SOLVER_FAILED
            response.message = f"solver failed: plan could not be converted: {exc}"
            self.get_logger().error(response.message)
            return response
        response.trajectory = msg
        if not request.dry_run:
            self.traj_pub.publish(msg)
            self.pending_markers = (outcome.plan, msg.header.stamp)
            self.marker_timer.reset()
        self.get_logger().info(outcome.message + (" (dry run)" if request.dry_run else ""))
        return response


    def publish_markers(self):
        """Publish the markers of the last published plan (one-shot)."""
        self.marker_timer.cancel()
        if self.pending_markers is not None:
            plan, stamp = self.pending_markers
            self.pending_markers = None
            self.marker_pub.publish(plan_markers(plan, stamp=stamp))


def main(args=None):
    """Entry point of `ros2 run srb_jump_planner planner_node`."""
    return run_node("planner_node", PlannerNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
