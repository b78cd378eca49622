"""Translate between plans (`srb_jump_planner.plan.JumpPlan`) and srb_jump_msgs messages.

A JumpTrajectory carries the knot arrays, the robot's mass, inertia, friction and contact
names, the phase times, the request's numbers and the joint trajectory (joint_names, per
point joint_positions/_velocities/_efforts; empty without one); `msg_to_plan` turns one back
into the JumpPlan the simulator checks and runs (records the message does not carry are None).
`joint_trajectory_msg` gives the plan's joints as a standard trajectory_msgs/JointTrajectory.

Frame: a plan's coordinates are those of its take-off stance (origin on the ground below the
start CoM, x along the start heading, z up), the frame `plan` of the tree sim_node publishes
(odom -> plan: where the armed or running plan is placed). Every plan message is stamped in it.
"""

import math

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Vector3
from srb_jump_msgs.msg import JumpTrajectory, JumpTrajectoryPoint

from srb_jump_planner.dynamics import INTEGRATIONS, SEMI_IMPLICIT
from srb_jump_planner.plan import (
    MAX_JOINTS,
    JointTrajectory,
    JumpPlan,
    JumpRequest,
    PhaseSpan,
    PlanRobot,
    SolverInfo,
    load_plan,
)
from srb_jump_planner.rotation import quat_xyzw
from srb_jump_planner.schedule import PHASES, Phase

PLAN_FRAME = "plan"  # the frame of every plan message (see the module docstring)


def _duration(seconds):
    sec = math.floor(seconds)
    nanosec = int(round((seconds - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Duration(sec=int(sec), nanosec=nanosec)


def _vec(v):
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def plan_to_msg(plan, stamp=None):
    """JumpTrajectory of a JumpPlan (or of a plan file's JSON object); knot 0 has no force."""
    plan = load_plan(plan)
    n_contacts = plan.n_contacts
    t = np.asarray(plan.t, float)
    pos, eul, vel, omg = plan.position, plan.euler, plan.velocity, plan.omega
    acc, omd, forces, feet = plan.acceleration, plan.omega_dot, plan.forces, plan.foot_positions
    contact, phase = plan.in_contact, plan.phase_index
    msg = JumpTrajectory(plan_id=str(plan.plan_id), robot=str(plan.robot_name),
                         mass=plan.mass, friction=plan.friction,
                         contact_names=list(plan.contact_names), dt=float(plan.dt),
                         stand_height=float(plan.stand_height))
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = PLAN_FRAME
    msg.inertia = [float(x) for x in plan.inertia.ravel()]
    msg.gravity = _vec(plan.gravity)
    joints = plan.joints
    msg.joint_names = plan.joint_names
    for k in range(len(t)):
        # Knot 0 is the given initial state: no force or acceleration is decided there.
        j = max(k - 1, 0)
        point = JumpTrajectoryPoint(time_from_start=_duration(t[k]), euler=_vec(eul[k]),
                                    phase=int(phase[j]))
        point.pose.position = Point(x=float(pos[k, 0]), y=float(pos[k, 1]), z=float(pos[k, 2]))
        qx, qy, qz, qw = quat_xyzw(eul[k])
        point.pose.orientation.x, point.pose.orientation.y = qx, qy
        point.pose.orientation.z, point.pose.orientation.w = qz, qw
        point.twist.linear, point.twist.angular = _vec(vel[k]), _vec(omg[k])
        if k > 0:
            point.accel.linear, point.accel.angular = _vec(acc[j]), _vec(omd[j])
            point.forces = [_vec(f) for f in forces[j]]
        else:
            point.forces = [Vector3() for _ in range(n_contacts)]
        point.feet = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in feet[j]]
        point.in_contact = [bool(c) for c in contact[j]]
        if joints is not None:
            point.joint_positions = joints.position[k].tolist()
            point.joint_velocities = joints.velocity[k].tolist()
            point.joint_efforts = joints.effort[k].tolist()
        msg.points.append(point)
    spans = {span.phase: span for span in plan.phases}
    msg.t_liftoff = float(spans[Phase.PUSH].t_end) if Phase.PUSH in spans else 0.0
    msg.t_touchdown = float(spans[Phase.FLIGHT].t_end) if Phase.FLIGHT in spans else 0.0
    msg.t_end = float(t[-1])
    request = plan.request
    msg.jump_type = str(request.jump_type or "")
    for name in ("height", "forward", "lateral", "yaw"):
        setattr(msg, name, float(getattr(request, name) or 0.0))
    solver = plan.solver
    msg.integration = str(plan.integration)
    msg.solver = str(solver.name or "")
    msg.formulation = str(solver.formulation or "")
    msg.solver_status = str(solver.status or "")
    msg.solver_success = bool(solver.success)
    msg.iterations = int(solver.iterations or 0)
    msg.solve_time = float(solver.solve_time_s or 0.0)
    return msg


def without_points(msg):
    """A copy of a JumpTrajectory with every field but its points (a short service answer)."""
    brief = JumpTrajectory()
    for name in msg.get_fields_and_field_types():
        if name != "points":
            setattr(brief, name, getattr(msg, name))
    return brief


def msg_to_plan(msg):
    """The JumpPlan of a JumpTrajectory (inverse of plan_to_msg); ValueError names the point.

    The plan is made of the message's numbers only; the plan gate checks whether they are
    safe to execute.
    """
    pts = list(msg.points)
    if len(pts) < 3:
        raise ValueError(f"trajectory {msg.plan_id!r} has {len(pts)} points, needs at least 3")
    n_contacts = len(msg.contact_names)
    if not 1 <= n_contacts <= 64:
        raise ValueError(f"trajectory {msg.plan_id!r} has {n_contacts} contact names, "
                         "needs 1..64")
    for i, p in enumerate(pts):
        if len(p.forces) != n_contacts or len(p.feet) != n_contacts \
                or len(p.in_contact) != n_contacts:
            raise ValueError(f"trajectory {msg.plan_id!r}: point {i} does not have one force, "
                             f"foot and contact flag per contact ({n_contacts} contacts)")
    if len(msg.inertia) != 9:
        raise ValueError(f"trajectory {msg.plan_id!r}: inertia has {len(msg.inertia)} "
                         "values, expected 9 (3 x 3, row-major)")
    joints = _joints_of(msg, pts)

    def v3(v):
        return [v.x, v.y, v.z]

    def arr(rows):
        return np.array(rows, dtype=float)

    t = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts]
    knots = pts[1:]
    phase_index = np.array([int(p.phase) for p in knots], dtype=int)
    phases = []
    for phase in PHASES:
        times = [t[k + 1] for k, p in enumerate(knots) if p.phase == phase]
        if times:
            start = t[next(k for k, p in enumerate(knots) if p.phase == phase)]
            phases.append(PhaseSpan(phase=phase, t_start=start, t_end=max(times),
                                    dt=(max(times) - start) / len(times), knots=len(times)))
    inertia = np.asarray(msg.inertia, float).reshape(3, 3)
    return JumpPlan(
        plan_id=str(msg.plan_id),
        robot=PlanRobot(name=str(msg.robot), mass=float(msg.mass),
                        inertia=tuple(tuple(float(v) for v in row) for row in inertia),
                        contact_names=tuple(str(c) for c in msg.contact_names),
                        friction=float(msg.friction)),
        gravity=arr(v3(msg.gravity)),
        dt=float(msg.dt),
        stand_height=float(msg.stand_height),
        t=arr(t),
        position=arr([v3(p.pose.position) for p in pts]),
        euler=arr([v3(p.euler) for p in pts]),
        velocity=arr([v3(p.twist.linear) for p in pts]),
        omega=arr([v3(p.twist.angular) for p in pts]),
        acceleration=arr([v3(p.accel.linear) for p in knots]),
        omega_dot=arr([v3(p.accel.angular) for p in knots]),
        forces=arr([[v3(f) for f in p.forces] for p in knots]),
        in_contact=np.array([[bool(c) for c in p.in_contact] for p in knots], dtype=bool),
        foot_positions=arr([[v3(f) for f in p.feet] for p in knots]),
        phase_index=phase_index,
        phases=tuple(phases),
        solver=SolverInfo(name=msg.solver, formulation=msg.formulation,
                          status=msg.solver_status, success=bool(msg.solver_success),
                          iterations=int(msg.iterations), solve_time_s=float(msg.solve_time)),
        request=JumpRequest(jump_type=msg.jump_type, height=float(msg.height),
                            forward=float(msg.forward), lateral=float(msg.lateral),
                            yaw=float(msg.yaw), stand_height=float(msg.stand_height)),
        joints=joints,
        integration=_integration_of(msg),
    )


def _integration_of(msg):
    value = str(msg.integration) or SEMI_IMPLICIT
    if value not in INTEGRATIONS:
        raise ValueError(f"trajectory {msg.plan_id!r}: integration {value[:40]!r} is not one "
                         f"of {', '.join(INTEGRATIONS)}")
    return value


def _joints_of(msg, pts):
    """The JointTrajectory of a message's joint fields (None when joint_names is empty)."""
    names = [str(j) for j in msg.joint_names]
    fields = ("joint_positions", "joint_velocities", "joint_efforts")
    if not names:
        for i, p in enumerate(pts):
            if any(len(getattr(p, f)) for f in fields):
                raise ValueError(f"trajectory {msg.plan_id!r}: point {i} has joint values but "
                                 "joint_names is empty")
        return None
    if len(names) > MAX_JOINTS or len(set(names)) != len(names):
        raise ValueError(f"trajectory {msg.plan_id!r}: joint_names must be 1..{MAX_JOINTS} "
                         f"distinct names, got {len(names)}")
    for i, p in enumerate(pts):
        for f in fields:
            if len(getattr(p, f)) != len(names):
                raise ValueError(f"trajectory {msg.plan_id!r}: point {i} has "
                                 f"{len(getattr(p, f))} {f}, expected one per joint "
                                 f"({len(names)} joint_names)")
    position, velocity, effort = (np.array([np.asarray(getattr(p, f), dtype=float) for p in pts])
                                  for f in fields)
    return JointTrajectory(names=tuple(names), position=position, velocity=velocity,
                           effort=effort)


def joint_trajectory_msg(plan, stamp=None):
    """trajectory_msgs/JointTrajectory of a plan's joints (None without a joint trajectory).

    One point per knot: positions [rad], velocities [rad/s], effort (feed-forward motor
    torques [N m]) and time_from_start = the knot time; no accelerations.
    """
    from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
    from trajectory_msgs.msg import JointTrajectoryPoint

    plan = load_plan(plan)
    joints = plan.joints
    if joints is None:
        return None
    msg = JointTrajectoryMsg(joint_names=list(joints.names))
    msg.header.frame_id = PLAN_FRAME
    if stamp is not None:
        msg.header.stamp = stamp
    for k, t in enumerate(np.asarray(plan.t, float)):
        msg.points.append(JointTrajectoryPoint(
            positions=joints.position[k].tolist(), velocities=joints.velocity[k].tolist(),
            effort=joints.effort[k].tolist(), time_from_start=_duration(t)))
    return msg


# RGBA per phase (by Phase or its index): push orange, flight blue, landing green.
PHASE_COLOURS = {Phase.PUSH: (1.0, 0.55, 0.0, 1.0), Phase.FLIGHT: (0.2, 0.45, 1.0, 1.0),
                 Phase.LANDING: (0.1, 0.75, 0.3, 1.0)}


def plan_markers(plan, stamp=None, frame_id=PLAN_FRAME, force_scale=0.002, every=3, tree=None,
                 poses=8):
    """MarkerArray of a plan: CoM path coloured by phase, contact-force arrows, feet.

    With `tree` (a `srb_jump_planner.urdf.UrdfTree` of the robot) and a plan with joints, the
    planned robot too, at `poses` knots spread over the jump: a stick figure (parent link origin
    to child link origin per URDF joint) with its CoM on the plan's and its root in the plan's
    attitude (namespace planned_robot).
    """
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    plan = load_plan(plan)
    n_contacts = plan.n_contacts
    pos, forces, feet, phase = plan.position, plan.forces, plan.foot_positions, plan.phase_index

    def marker(ns, mid, kind):
        m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD)
        m.header.frame_id = frame_id
        if stamp is not None:
            m.header.stamp = stamp
        m.pose.orientation.w = 1.0
        return m

    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = frame_id
    if stamp is not None:
        clear.header.stamp = stamp
    out.markers.append(clear)
    path = marker("com_path", 0, Marker.LINE_STRIP)
    path.scale.x = 0.01
    for k, p in enumerate(pos):
        path.points.append(Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
        r, g, b, a = PHASE_COLOURS[phase[max(k - 1, 0)]]
        path.colors.append(ColorRGBA(r=r, g=g, b=b, a=a))
    out.markers.append(path)
    mid = 0
    for k in range(0, len(forces), every):
        for c in range(n_contacts):
            f = forces[k, c]
            if np.linalg.norm(f) < 1e-3:
                continue
            arrow = marker(f"force_{plan.contact_names[c]}", mid, Marker.ARROW)
            mid += 1
            start, end = feet[k, c], feet[k, c] + force_scale * f
            arrow.points = [Point(x=float(start[0]), y=float(start[1]), z=float(start[2])),
                            Point(x=float(end[0]), y=float(end[1]), z=float(end[2]))]
            arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.005, 0.01, 0.015
            r, g, b, a = PHASE_COLOURS[phase[k]]
            arrow.color = ColorRGBA(r=r, g=g, b=b, a=0.8)
            out.markers.append(arrow)
    if tree is not None and plan.joints is not None:
        out.markers.extend(_planned_robot(plan, tree, marker, poses))
    return out


def _planned_robot(plan, tree, marker, poses):
    """LINE_LIST markers of the planned robot at `poses` knots (see plan_markers)."""
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker

    from srb_jump_planner.rotation import rotation_zyx

    joints = plan.joints
    column = {name: i for i, name in enumerate(joints.names)}
    # URDF joints the plan does not move (none for the shipped robots) stay at 0
    pick = [column.get(name, -1) for name in tree.moving_names]
    knots = np.unique(np.linspace(0, len(plan.t) - 1, max(int(poses), 2)).round().astype(int))
    out = []
    for n, k in enumerate(knots):
        q = np.array([joints.position[k][i] if i >= 0 else 0.0 for i in pick])
        segments = tree.skeleton(q, plan.position[k], rotation_zyx(plan.euler[k]))
        m = marker("planned_robot", n, Marker.LINE_LIST)
        m.scale.x = 0.006
        r, g, b, _ = PHASE_COLOURS[plan.phase_index[max(k - 1, 0)]]
        m.color = ColorRGBA(r=r, g=g, b=b, a=0.6)
        m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                    for p in segments.reshape(-1, 3)]
        out.append(m)
    return out
