"""Translate between plans (srb_jump_plan/1 dicts) and srb_jump_msgs messages.

Works on the plan's dict form so that the simulator side can turn a received JumpTrajectory
back into exactly the structure its runner reads from a plan file.
"""

import math

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Vector3
from srb_jump_msgs.msg import JumpTrajectory, JumpTrajectoryPoint

from srb_jump_planner.rotation import quat_xyzw

PHASE_NAMES = ("push", "flight", "landing")


def _duration(seconds):
    sec = math.floor(seconds)
    nanosec = int(round((seconds - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Duration(sec=int(sec), nanosec=nanosec)


def _vec(v):
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _plan_fields(plan):
    """The plan's fields by JSON key; a JumpPlan's arrays are used as they are (no copies)."""
    if isinstance(plan, dict):
        return plan
    return {key: getattr(plan, key) for key in (
        "plan_id", "robot", "gravity", "dt", "stand_height", "t", "position", "euler",
        "velocity", "omega", "acceleration", "omega_dot", "forces", "in_contact",
        "foot_positions", "phase_index", "phases", "solver", "request")}


def plan_to_msg(plan, stamp=None):
    """JumpTrajectory of a plan (a JumpPlan or its dict); knot 0 carries zero force."""
    d = _plan_fields(plan)
    n_contacts = len(d["robot"]["contact_names"])
    t = np.asarray(d["t"], float)
    pos, eul = np.asarray(d["position"], float), np.asarray(d["euler"], float)
    vel, omg = np.asarray(d["velocity"], float), np.asarray(d["omega"], float)
    acc, omd = np.asarray(d["acceleration"], float), np.asarray(d["omega_dot"], float)
    forces = np.asarray(d["forces"], float).reshape(-1, n_contacts, 3)
    feet = np.asarray(d["foot_positions"], float).reshape(-1, n_contacts, 3)
    contact = np.asarray(d["in_contact"], bool).reshape(-1, n_contacts)
    phase = np.asarray(d["phase_index"], int)

    msg = JumpTrajectory(plan_id=str(d["plan_id"]), robot=str(d["robot"]["name"]),
                         mass=float(d["robot"]["mass"]), friction=float(d["robot"]["friction"]),
                         contact_names=list(d["robot"]["contact_names"]), dt=float(d["dt"]),
                         stand_height=float(d["stand_height"]))
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = "world"
    msg.inertia = [float(x) for x in np.asarray(d["robot"]["inertia"], float).ravel()]
    msg.gravity = _vec(d["gravity"])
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
        msg.points.append(point)
    by_name = {ph["name"]: ph for ph in d["phases"]}
    msg.t_liftoff = float(by_name.get("push", {}).get("t_end", 0.0))
    msg.t_touchdown = float(by_name.get("flight", {}).get("t_end", 0.0))
    msg.t_end = float(t[-1])
    request = d.get("request", {})
    msg.jump_type = str(request.get("jump_type") or "")
    for name in ("height", "forward", "lateral", "yaw"):
        setattr(msg, name, float(request.get(name) or 0.0))
    solver = d["solver"]
    msg.solver = str(solver.get("name", ""))
    msg.formulation = str(solver.get("formulation", ""))
    msg.solver_status = str(solver.get("status", ""))
    msg.solver_success = bool(solver.get("success", False))
    msg.iterations = int(solver.get("iterations", 0))
    msg.solve_time = float(solver.get("solve_time_s", 0.0))
    return msg


def msg_to_plan(msg):
    """The srb_jump_plan/1 dict of a JumpTrajectory (inverse of plan_to_msg)."""
    pts = list(msg.points)
    if len(pts) < 2:
        raise ValueError(f"trajectory {msg.plan_id!r} has {len(pts)} points, needs at least 2")
    n_contacts = len(msg.contact_names)
    for i, p in enumerate(pts):
        if len(p.forces) != n_contacts or len(p.feet) != n_contacts \
                or len(p.in_contact) != n_contacts:
            raise ValueError(f"trajectory {msg.plan_id!r}: point {i} does not have one force, "
                             f"foot and contact flag per contact ({n_contacts} contacts)")

    def v3(v):
        return [v.x, v.y, v.z]

    t = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts]
    knots = pts[1:]
    phases = []
    for index, name in enumerate(PHASE_NAMES):
        times = [t[k + 1] for k, p in enumerate(knots) if p.phase == index]
        if times:
            start = t[next(k for k, p in enumerate(knots) if p.phase == index)]
            phases.append({"name": name, "t_start": start, "t_end": max(times),
                           "dt": (max(times) - start) / len(times), "knots": len(times)})
    return {
        "format": "srb_jump_plan/1",
        "plan_id": msg.plan_id,
        "robot": {"name": msg.robot, "mass": msg.mass,
                  "inertia": np.asarray(msg.inertia, float).reshape(3, 3).tolist(),
                  "contact_names": list(msg.contact_names), "friction": msg.friction},
        "gravity": v3(msg.gravity),
        "dt": msg.dt,
        "stand_height": msg.stand_height,
        "t": t,
        "position": [v3(p.pose.position) for p in pts],
        "euler": [v3(p.euler) for p in pts],
        "velocity": [v3(p.twist.linear) for p in pts],
        "omega": [v3(p.twist.angular) for p in pts],
        "acceleration": [v3(p.accel.linear) for p in knots],
        "omega_dot": [v3(p.accel.angular) for p in knots],
        "forces": [[v3(f) for f in p.forces] for p in knots],
        "in_contact": [[bool(c) for c in p.in_contact] for p in knots],
        "foot_positions": [[v3(f) for f in p.feet] for p in knots],
        "phase_index": [int(p.phase) for p in knots],
        "phases": phases,
        "solver": {"name": msg.solver, "formulation": msg.formulation,
                   "status": msg.solver_status, "success": msg.solver_success,
                   "iterations": msg.iterations, "solve_time_s": msg.solve_time},
        "request": {"jump_type": msg.jump_type, "height": msg.height, "forward": msg.forward,
                    "lateral": msg.lateral, "yaw": msg.yaw, "stand_height": msg.stand_height},
    }


# RGBA per phase: push orange, flight blue, landing green.
PHASE_COLOURS = ((1.0, 0.55, 0.0, 1.0), (0.2, 0.45, 1.0, 1.0), (0.1, 0.75, 0.3, 1.0))


def plan_markers(plan, stamp=None, frame_id="world", force_scale=0.002, every=3):
    """MarkerArray of a plan: CoM path coloured by phase, contact-force arrows, feet."""
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    d = _plan_fields(plan)
    n_contacts = len(d["robot"]["contact_names"])
    pos = np.asarray(d["position"], float)
    forces = np.asarray(d["forces"], float).reshape(-1, n_contacts, 3)
    feet = np.asarray(d["foot_positions"], float).reshape(-1, n_contacts, 3)
    phase = np.asarray(d["phase_index"], int)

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
            arrow = marker(f"force_{d['robot']['contact_names'][c]}", mid, Marker.ARROW)
            mid += 1
            start, end = feet[k, c], feet[k, c] + force_scale * f
            arrow.points = [Point(x=float(start[0]), y=float(start[1]), z=float(start[2])),
                            Point(x=float(end[0]), y=float(end[1]), z=float(end[2]))]
            arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.005, 0.01, 0.015
            r, g, b, a = PHASE_COLOURS[phase[k]]
            arrow.color = ColorRGBA(r=r, g=g, b=b, a=0.8)
            out.markers.append(arrow)
    return out
