"""Messages of the simulator's state: the translation sim_node publishes (ROS side).

Stamps (`when`) are the node's simulated clock, the time it publishes on /clock: it starts at 0
and never runs backwards (a reset continues it; MuJoCo's own time restarts at 0, and that is
what SimStatus.sim_time reports).
"""

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from srb_jump_msgs.msg import ContactForces, JumpResult, SimStatus

RESULT_FIELDS = ("success", "fell", "planned_apex", "achieved_apex", "apex_error",
                 "landing_error", "yaw_error", "max_abs_pitch", "max_abs_roll", "tracking_rms",
                 "settled")


def stamp(seconds):
    """builtin_interfaces/Time of a simulated time [s]."""
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def odometry(sim, when):
    """Odometry odom -> base_link (REP 105): the base's pose, its twist in base_link axes.

    The pose is /tf's odom -> base_link (the MJCF's root body). The whole-robot CoM that the
    plan is about is /tf's odom -> com (3-9 mm below the wheel biped's base origin); bags
    recorded before the frame tree had the CoM here, with child_frame_id "com".
    """
    pos, quat = sim.base_pose()
    lin, ang = sim.base_twist()
    rot = sim.data.xmat[sim.rm.base_body].reshape(3, 3)
    lin, ang = rot.T @ lin, rot.T @ ang  # world -> base_link axes (nav_msgs/Odometry)
    odom = Odometry()
    odom.header.stamp, odom.header.frame_id, odom.child_frame_id = when, "odom", "base_link"
    o = odom.pose.pose
    o.position.x, o.position.y, o.position.z = pos.tolist()
    o.orientation.w, o.orientation.x, o.orientation.y, o.orientation.z = quat.tolist()
    t = odom.twist.twist
    t.linear.x, t.linear.y, t.linear.z = lin.tolist()
    t.angular.x, t.angular.y, t.angular.z = ang.tolist()
    return odom


def joint_state(sim, when, extra=None):
    """Every moving joint: the motors' (position, velocity, applied torque), then `extra`'s.

    `extra` (a sim_bridge.frames.FrameSource) adds the URDF's moving joints that have no
    motor, with effort 0.
    """
    d = sim.data
    names, position = list(sim.joint_names), sim.joint_positions().tolist()
    velocity, effort = sim.joint_velocities().tolist(), sim.joint_efforts().tolist()
    if extra is not None and extra.extra_names:
        names += extra.extra_names
        position += d.qpos[extra.extra_qpos].tolist()
        velocity += d.qvel[extra.extra_dof].tolist()
        effort += [0.0] * len(extra.extra_names)
    joints = JointState(name=names, position=position, velocity=velocity, effort=effort)
    joints.header.stamp = when
    return joints


def contact_forces(sim, when):
    """Measured ground reaction force on each contact (wheel or foot), world frame."""
    forces = sim.contact_forces()
    msg = ContactForces(contact_names=list(forces))
    msg.header.stamp, msg.header.frame_id = when, "odom"
    msg.forces = [Vector3(x=float(f[0]), y=float(f[1]), z=float(f[2])) for f in forces.values()]
    msg.in_contact = [bool(np.linalg.norm(f) > 1e-6) for f in forces.values()]
    return msg


def status(sim, real_time_factor, when=None):
    """SimStatus: mode, armed plan, stand height, simulated time since the last reset."""
    s = sim.status()
    mode = s.mode.value
    msg = SimStatus(mode=mode, armed_plan_id=s.plan_id if mode == "ARMED" else "",
                    stand_height=float(s.stand_height), sim_time=s.time,
                    real_time_factor=float(real_time_factor))
    msg.header.stamp = stamp(s.time) if when is None else when
    return msg


def jump_result(result, when):
    """JumpResult message of one `sim_bridge.result.JumpResult` (a missing number is NaN)."""
    msg = JumpResult(plan_id=str(result.plan_id))
    msg.header.stamp = when
    for name in RESULT_FIELDS:
        value = getattr(result, name)
        kind = type(getattr(msg, name))
        setattr(msg, name, kind(value if value is not None
                                else (float("nan") if kind is float else False)))
    return msg
