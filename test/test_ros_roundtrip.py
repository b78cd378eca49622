"""Transport round trip across two processes with the project's own interfaces over DDS."""

from pathlib import Path

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import call_service, ros_node, ros_process, spin_until
from srb_jump_msgs.msg import JumpTrajectory, JumpTrajectoryPoint
from srb_jump_msgs.srv import PlanJump

PEER = str(Path(__file__).with_name("ros_peer.py"))
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_service_call_and_late_subscriber(ros_env, ros_domain, tmp_path):
    with ros_process([PEER], ros_env, tmp_path / "peer.log") as peer, \
            ros_node("roundtrip_client", ros_domain) as (node, executor):
        client = node.create_client(PlanJump, "/plan_jump")
        request = PlanJump.Request(jump_type="turn", height=0.1, forward=0.05, yaw=1.57,
                                   stand_height=0.18)
        response = call_service(executor, client, request, timeout=30, proc=peer)
        assert response.success and response.error_code == PlanJump.Response.OK
        traj = response.trajectory
        assert (traj.plan_id, traj.jump_type, traj.yaw) == ("echo-1", "turn", 1.57)
        assert traj.contact_names == ["left_wheel", "right_wheel"]
        assert abs(traj.points[0].pose.position.z - 0.28) < 1e-12
        assert list(traj.points[0].in_contact) == [True, False]
        assert traj.points[0].phase == JumpTrajectoryPoint.PHASE_FLIGHT

        # Subscribes only after the publication: transient_local must still deliver it.
        received = []
        node.create_subscription(JumpTrajectory, "/jump_trajectory", received.append, LATCHED)
        assert spin_until(executor, lambda: received, timeout=15, proc=peer), \
            (tmp_path / "peer.log").read_text()
        assert received[0].plan_id == "echo-1"
        assert received[0].points[0].pose.position.z == traj.points[0].pose.position.z

        # A dry run answers without replacing the latched plan.
        dry = call_service(executor, client, PlanJump.Request(height=0.05, dry_run=True),
                           timeout=30, proc=peer)
        assert dry.success and dry.trajectory.plan_id == "echo-2"
        spin_until(executor, lambda: len(received) > 1, timeout=1.0)
        assert [m.plan_id for m in received] == ["echo-1"]
