"""A second ROS process for the transport round-trip test.

It answers /plan_jump by echoing the request into a one-point trajectory and latches that
trajectory on /jump_trajectory (transient_local), so the test checks what crosses DDS field by
field without depending on the planner.
"""

import sys

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from srb_jump_msgs.msg import JumpTrajectory, JumpTrajectoryPoint
from srb_jump_msgs.srv import PlanJump

from srb_jump_ros.node_main import run_node


def make_peer():
    """The peer node: /plan_jump echoing into a latched /jump_trajectory."""
    node = rclpy.create_node("ros_peer")
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = node.create_publisher(JumpTrajectory, "/jump_trajectory", qos)
    count = [0]

    def serve(request, response):
        count[0] += 1
        traj = JumpTrajectory(plan_id=f"echo-{count[0]}", robot="wheel_biped",
                              contact_names=["left_wheel", "right_wheel"],
                              jump_type=request.jump_type, height=request.height,
                              forward=request.forward, yaw=request.yaw)
        point = JumpTrajectoryPoint(in_contact=[True, False],
                                    phase=JumpTrajectoryPoint.PHASE_FLIGHT)
        point.pose.position.z = request.stand_height + request.height
        traj.points = [point]
        response.success = True
        response.error_code = PlanJump.Response.OK
        response.message = f"echo of request {count[0]}"
        response.trajectory = traj
        if not request.dry_run:
            pub.publish(traj)
        return response

    node.create_service(PlanJump, "/plan_jump", serve)
    print("ros_peer ready", flush=True)
    return node


def main():
    return run_node("ros_peer", make_peer)


if __name__ == "__main__":
    sys.exit(main())
