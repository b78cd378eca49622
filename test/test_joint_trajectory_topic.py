"""planner_node publishes each plan's joints on /jump_joint_trajectory (latched), over DDS."""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import call_service, ros_node, ros_process, spin_until
from srb_jump_msgs.srv import PlanJump
from trajectory_msgs.msg import JointTrajectory

from srb_jump_planner.joint_plan import joint_names
from srb_jump_planner.robot import load_robot

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_a_planned_jump_publishes_its_joint_trajectory(ros_env, ros_domain, tmp_path):
    log = tmp_path / "planner_node.log"
    names = list(joint_names(load_robot("wheel_biped")))
    with ros_process(["-m", "srb_jump_ros.planner_node"], ros_env, log) as proc, \
            ros_node("joint_trajectory_client", ros_domain) as (node, executor):
        client = node.create_client(PlanJump, "/plan_jump")
        try:
            response = call_service(executor, client, PlanJump.Request(height=0.10, forward=0.1),
                                    timeout=60, proc=proc)
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n{log.read_text()}") from None
        assert response.success, response.message
        traj = response.trajectory
        assert list(traj.joint_names) == names == ["left_hip", "left_knee", "right_hip",
                                                   "right_knee", "left_wheel", "right_wheel"]
        assert all(len(p.joint_positions) == len(p.joint_efforts) == 6 for p in traj.points)

        # Subscribed after the publication: transient_local still delivers it.
        got = []
        node.create_subscription(JointTrajectory, "/jump_joint_trajectory", got.append, LATCHED)
        assert spin_until(executor, lambda: got, timeout=15, proc=proc), log.read_text()
        joints = got[0]
        assert list(joints.joint_names) == names
        assert len(joints.points) == len(traj.points) > 3   # one per knot time
        assert joints.header.stamp == traj.header.stamp
        for mine, theirs in zip(joints.points, traj.points):
            assert mine.time_from_start == theirs.time_from_start
            assert list(mine.positions) == list(theirs.joint_positions)
            assert list(mine.velocities) == list(theirs.joint_velocities)
            assert list(mine.effort) == list(theirs.joint_efforts)
        # Stance knots carry torques, the flight none (the legs are massless).
        assert max(abs(x) for x in joints.points[5].effort) > 1.0
        flight = [p for p in traj.points[1:] if p.phase == 1]
        assert flight and all(not any(p.joint_efforts) for p in flight)

        # A dry run does not replace the latched joint trajectory.
        dry = call_service(executor, client, PlanJump.Request(height=0.05, dry_run=True),
                           timeout=60, proc=proc)
        assert dry.success and len(dry.trajectory.joint_names) == 6
        spin_until(executor, lambda: len(got) > 1, timeout=1.0)
        assert len(got) == 1
