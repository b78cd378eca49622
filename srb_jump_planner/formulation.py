"""Formulation: costs and constraint families of the jump NLP, one function per family.

Each family takes the symbolic quantities of one knot (a dict with the blocks of the seed's
knot vector: pos, euler, vel, omega, acc, omega_dot, force) plus that knot's parameters and
returns constraint rows. Transcriptions decide only *where* the rows go (decision-vector
order, stage order); which rows a jump has is decided here. The physics of each row (its
expression and bound) is the kernel's: `dynamics`, `contact` and `rotation`.
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import contact as ct
from .contact import Bound
from .rotation import rotation_zyx


@dataclass
class Rows:
    """Constraint rows lb <= expr <= ub of one family at one knot."""

    family: str
    expr: ca.SX
    lb: np.ndarray
    ub: np.ndarray

    @property
    def equality(self):
        """Per-row flag: lb == ub."""
        return list(np.asarray(self.lb) == np.asarray(self.ub))


def _rows(family, expr, lb, ub):
    n = expr.shape[0]
    return Rows(family, expr, np.broadcast_to(np.asarray(lb, float), (n,)).copy(),
                np.broadcast_to(np.asarray(ub, float), (n,)).copy())


# ---- force families (depend on the force of one knot) -------------------------------------

def contact_schedule(robot, force, in_contact):
    """No force in flight: a contact that is not in the schedule carries exactly zero force."""
    idx = [3 * i + a for i in range(robot.n_contacts) if not in_contact[i] for a in range(3)]
    if not idx:
        return []
    return [_rows("contact_schedule", force[idx], 0.0, 0.0)]


def scheduled_force(active, in_contact):
    """Full force vector (3 C) from the forces of the scheduled contacts; zero elsewhere.

    The structural form of the contact schedule, for transcriptions whose controls only
    carry the forces of contacts in stance.
    """
    parts, j = [], 0
    for on in in_contact:
        if on:
            parts.append(active[3 * j:3 * j + 3])
            j += 1
        else:
            parts.append(ca.SX.zeros(3))
    return ca.vertcat(*parts)


def _of_contact(stacked, i):
    """Contact i's 3-vector of a stacked (3 C) vector (forces, contact points)."""
    return stacked[3 * i:3 * i + 3]


def normal_force(robot, force, in_contact, usable=1.0):
    """Unilateral normal force with the motors' upper bound (contact.normal_force).

    usable: the share of max_normal_force the plan may use (the rest is the controller's).
    """
    rows = [ct.normal_force(_of_contact(force, i))
            for i in range(robot.n_contacts) if in_contact[i]]
    if not rows:
        return []
    bound = robot.max_normal_force if usable == 1.0 else usable * robot.max_normal_force
    return [_rows("normal_force", ca.vertcat(*rows), *ct.normal_bound(bound))]


def friction_pyramid(robot, force, in_contact):
    """Friction pyramid of each stance contact (contact.friction_pyramid)."""
    rows = [ct.friction_pyramid(_of_contact(force, i), robot.friction)
            for i in range(robot.n_contacts) if in_contact[i]]
    if not rows:
        return []
    return [_rows("friction", ca.vertcat(*rows), *ct.FRICTION)]


def rolling_force(robot, force, in_contact, heading, usable=1.0):
    """Wheel torque limit on each wheel in stance (contact.rolling_force).

    The rolling direction is the stance heading (a parameter), which keeps the row linear.
    Point feet have no such limit (friction only). usable: as for `normal_force`.
    """
    rows = [ct.rolling_force(_of_contact(force, i), heading)
            for i in robot.rolling_contacts if in_contact[i]]
    if not rows:
        return []
    bound = robot.max_rolling_force if usable == 1.0 else usable * robot.max_rolling_force
    return [_rows("rolling_force", ca.vertcat(*rows), *ct.rolling_force_bound(bound))]


def force_families(robot, force, in_contact, heading, schedule_rows=True, usable=1.0):
    """All constraint families on one knot's forces, in a fixed order.

    schedule_rows=False when the force comes from `scheduled_force` (schedule structural);
    usable: the share of the force limits the plan may use (`normal_force`).
    """
    schedule = contact_schedule(robot, force, in_contact) if schedule_rows else []
    return (schedule + normal_force(robot, force, in_contact, usable)
            + friction_pyramid(robot, force, in_contact)
            + rolling_force(robot, force, in_contact, heading, usable))


# ---- contact points -----------------------------------------------------------------------

def contact_points(robot, feet_param, heading, wheels):
    """All contact points (3 C): wheels rolled along the heading, point feet from params.

    A wheel's variable is how far it has rolled along the stance heading from the stance's
    reference point (the parameter: where the push starts, where the landing ends), so it
    cannot slip sideways and stays on the ground by construction.
    """
    if wheels is None:
        return feet_param
    parts, j = [], 0
    for i, contact in enumerate(robot.contacts):
        point = _of_contact(feet_param, i)
        if contact.rolls:
            point = ct.rolled_point(point, wheels[j], heading)
            j += 1
        parts.append(point)
    return ca.vertcat(*parts)


def wheel_modes(robot, stance_before, stance_after):
    """How each wheel moves from one knot to the next: roll, touchdown, or carried.

    roll: in stance at both knots, so it rolls along the heading; touchdown: lands at the
    later knot (where along the landing heading is free); carried: in the air.
    """
    modes = []
    for i in robot.rolling_contacts:
        if stance_before[i] and stance_after[i]:
            modes.append("roll")
        elif stance_after[i]:
            modes.append("touchdown")
        else:
            modes.append("carried")
    return modes


def wheel_motion(robot, before, after, dt, modes):
    """Seed form: rows tying the wheels' roll of consecutive knots, and the rolling speeds.

    A rolling wheel moves at most at the wheel speed limit; a wheel in the air keeps its
    value; a touchdown is free.
    """
    bound = ct.rolling_speed_bound(robot.max_rolling_speed)
    rows, speeds = [], []
    for j, mode in enumerate(modes):
        d = after[j] - before[j]
        if mode == "roll":
            speed = ct.rolling_speed(d, dt)
            speeds.append(speed)
            rows.append(_rows("rolling_speed", speed, *bound))
        elif mode == "carried":
            rows.append(_rows("wheel_in_air", d, 0.0, 0.0))
    return rows, speeds


def wheel_step(wheels, dt, speeds, jumps, modes):
    """Condensed form: the wheels' roll at the next knot from this knot's and the controls."""
    parts, r, t = [], 0, 0
    for j, mode in enumerate(modes):
        if mode == "roll":
            parts.append(wheels[j] + dt * speeds[r])
            r += 1
        elif mode == "touchdown":
            parts.append(wheels[j] + jumps[t])
            t += 1
        else:
            parts.append(wheels[j])
    return ca.vertcat(*parts)


def rolling_speed_bound(robot, speeds):
    """Wheel speed limit on the rolling speeds of one stage (condensed form)."""
    if speeds.shape[0] == 0:
        return []
    return [_rows("rolling_speed", speeds, *ct.rolling_speed_bound(robot.max_rolling_speed))]


def rolling_cost(speeds, weight):
    """Small cost on rolling: the wheels move where the forces need them, not back and forth."""
    if not weight or speeds.shape[0] == 0:
        return 0
    return weight * ca.sumsqr(speeds)


def final_wheels(wheels):
    """The wheels end the landing at the goal stance (under the CoM at rest)."""
    return [_rows("final_wheels", wheels, 0.0, 0.0)]


# ---- wheels that roll where they point (kinodynamic form) ---------------------------------

def ground_step(point, dt, speed, jump, mode, direction):
    """A ground point (x, y) at the next knot from this knot's: roll, touchdown or carried.

    roll: `dt speed` along `direction` (contact.rolling_direction of the step's yaw), so a
    wheel never slips sideways to where it points; touchdown: anywhere on the ground (an
    (x, y) step `jump`); carried: kept in the air.
    """
    if mode == "roll":
        return ct.rolled_point(ca.vertcat(point, 0), dt * speed, direction)[:2]
    if mode == "touchdown":
        return point + jump
    return point


def ground_points(robot, feet_param, wheel_points):
    """All contact points (3 C): wheels at their ground points, point feet from params.

    wheel_points: {contact: (x, y)}, on the parameter's ground height.
    """
    parts = []
    for i in range(robot.n_contacts):
        point = _of_contact(feet_param, i)
        if i in wheel_points:
            point = ca.vertcat(wheel_points[i], point[2])
        parts.append(point)
    return ca.vertcat(*parts)


def axle_rolling_speed(robot, speed, dt, offsets, yaw_before, yaw_after):
    """Wheel speed limit on each wheel of an axle whose point rolls at `speed` [m/s]."""
    speeds = [ct.rolling_speed(ct.axle_roll(dt * speed, o, yaw_before, yaw_after), dt)
              for o in offsets]
    return [_rows("rolling_speed", ca.vertcat(*speeds),
                  *ct.rolling_speed_bound(robot.max_rolling_speed))]


def final_ground_points(points, goals, heading):
    """The wheels (or the axle) end the landing at the goal stance along the heading.

    Across the heading the legs' kinematics place them (a leg without abduction holds its
    wheel in its leg plane), so only the rolled distance is fixed: one row per point.
    """
    rows = [ct.roll_and_slip([p[0] - g[0], p[1] - g[1]], heading)[0]
            for p, g in zip(points, goals)]
    if not rows:
        return []
    return [_rows("final_wheels", ca.vertcat(*rows), 0.0, 0.0)]


def axle_level(euler):
    """An axle on the ground keeps the body level about its heading: roll φ = 0.

    Its wheels lie in their legs' parallel planes a fixed distance apart and cannot slip
    sideways, so a roll would spread them (distance / cos φ). This row states it; the
    difference of the wheels' lateral leg rows would state it only to second order (a
    rank-deficient Jacobian row, which stalls fatrop).
    """
    return [_rows("axle_level", euler[0], 0.0, 0.0)]


# ---- legs (kinodynamic form) ----------------------------------------------------------------

def leg_contact(legs, spans, base, offsets, rot, joints, in_contact, axle=(), lateral=True):
    """Contact point = the leg's forward kinematics, 3 rows per stance contact.

    The contact's offset from the CoM in body axes (`offsets`, 3 C: contact.body_offset of
    the contact points, as the reach box reads it) equals its leg's
    (kinematics.offset_from_com: FK(q) + base offset from the CoM - Rᵀ[0, 0, radius]). For a
    leg without abduction the lateral row holds the contact in the
    leg's plane. The wheels of an `axle` (contact indices) give their x and z rows and one
    lateral row, their mean: the others differ from it by the axle's roll (`axle_level`).
    lateral=False leaves out the lateral rows of legs without abduction (where the knot's
    pose repeats the previous knot's, they would repeat its rows).
    """
    rows, axle_lateral = [], []
    for i, leg in enumerate(legs):
        if not in_contact[i]:
            continue
        res = _of_contact(offsets, i) - leg.offset_from_com(joints[spans[i]], rot, base)
        if i in axle:
            rows.append(res[[0, 2]])
            axle_lateral.append(res[1])
        elif not lateral and leg.in_plane:
            rows.append(res[[0, 2]])
        else:
            rows.append(res)
    if axle_lateral and lateral:
        rows.append(sum(axle_lateral) / len(axle_lateral))
    if not rows:
        return []
    return [_rows("leg_contact", ca.vertcat(*rows), 0.0, 0.0)]


def joint_range_bound(legs, margin):
    """Joint angles inside the MJCF ranges, `margin` [rad] off each stop.

    (lower, upper) of all legs' joints, ±inf for an unlimited hinge.
    """
    return Bound(np.concatenate([leg.lower for leg in legs]) + margin,
                 np.concatenate([leg.upper for leg in legs]) - margin)


def joint_torque(legs, spans, joints, force_body, rot, in_contact, usable=1.0):
    """Motor torques within their limits: |τ_j(q, Rᵀ f)| <= usable limit_j, per stance contact.

    force_body: the stance contacts' forces Rᵀ f in the body frame, stacked (3 per stance
    contact). Rows are τ_j / limit_j in [-usable, usable] (kinematics.joint_torques of the
    ground force at the contact point), on the scale of the other rows.
    """
    ratios = joint_torque_ratios(legs, spans, joints, force_body, rot, in_contact)
    if ratios is None:
        return []
    return [_rows("joint_torque", ratios, -usable, usable)]


def joint_torque_ratios(legs, spans, joints, force_body, rot, in_contact):
    """τ_j / limit_j of the stance contacts' joints, stacked (None: no contact in stance)."""
    stance = [i for i in range(len(legs)) if in_contact[i]]
    rows = [legs[i].joint_torques(joints[spans[i]], force_body[3 * j:3 * j + 3], rot)
            / ca.DM(legs[i].torque_limits) for j, i in enumerate(stance)]
    return ca.vertcat(*rows) if rows else None


def joint_speed(legs, rates):
    """Joint speeds within the hinges' speed limits (hinges that have one)."""
    limits = np.array([h.speed_limit if h.speed_limit is not None else np.inf
                       for leg in legs for h in leg.joints])
    idx = list(np.flatnonzero(np.isfinite(limits)))
    if not idx:
        return []
    return [_rows("joint_speed", rates[idx], -limits[idx], limits[idx])]


def ground_clearance(legs, spans, base, pos, rot, joints):
    """In the air each contact point stays above the ground (world z >= 0)."""
    rows = [pos[2] + (rot @ leg.offset_from_com(joints[spans[i]], rot, base))[2]
            for i, leg in enumerate(legs)]
    return [_rows("clearance", ca.vertcat(*rows), 0.0, np.inf)]


def joint_rate_cost(rates, weight):
    """Smoothness of the legs' motion where the contacts leave it free (in the air)."""
    if not weight:
        return 0
    return weight * ca.sumsqr(rates)


# ---- state families -----------------------------------------------------------------------

def tilt_bound(euler, max_tilt):
    """Attitude bound of the plan: |roll| and |pitch| at most max_tilt [rad]."""
    return [_rows("tilt", euler[0:2], -max_tilt, max_tilt)]


def reach_box(robot, pos, euler, feet, in_contact):
    """Kinematic reach: each stance contact inside its box relative to the CoM, body frame."""
    rot = rotation_zyx(euler) if euler is not None else None
    offsets = ca.vertcat(*[ct.body_offset(_of_contact(feet, i), pos, rot)
                           for i in range(robot.n_contacts)])
    return reach_box_of_offsets(robot, offsets, in_contact)


def reach_box_of_offsets(robot, offsets, in_contact, widen=0.0):
    """The reach box on the contacts' offsets from the CoM in body axes (3 C, stacked).

    widen [m]: each face moved out by that much (a coarser bound).
    """
    rows, lb, ub = [], [], []
    for i, contact in enumerate(robot.contacts):
        if in_contact[i]:
            rows.append(_of_contact(offsets, i))
            bound = ct.reach_bound(contact)
            lb.extend(bound.lower - widen)
            ub.extend(bound.upper + widen)
    if not rows:
        return []
    return [Rows("reach", ca.vertcat(*rows), np.array(lb), np.array(ub))]


def takeoff_state(pos, vel, takeoff_z, takeoff_vz):
    """Take-off: height and vertical velocity of the last push knot k_to give the apex.

    The take-off state is p(k_to) with velocity ṗ(k_to) + g dt / 2 (knot velocities are
    interval means, so the speed at the take-off instant is half a step of gravity below the
    last push knot's velocity). Rows: p_z(k_to) = takeoff_z = stand_height + lift and
    ṗ_z(k_to) = takeoff_vz = sqrt(2 g flight_rise) + g dt / 2, so the ballistic apex is
    takeoff_z + flight_rise = stand_height + height.
    """
    return [_rows("takeoff", ca.vertcat(pos[2] - takeoff_z, vel[2] - takeoff_vz), 0.0, 0.0)]


def initial_state(knot, init):
    """Boundary at t = 0: the given state (condensed form; the seed form uses it as knot 0)."""
    return [_rows("initial", ca.vertcat(*[knot[k] - init[k] for k in init]), 0.0, 0.0)]


def final_rest_state(knot, goal_pos, goal_euler):
    """End pose at rest: goal position and attitude, zero velocity and angular velocity."""
    parts = [knot["pos"] - goal_pos, knot["vel"]]
    if "euler" in knot:
        parts += [knot["euler"] - goal_euler, knot["omega"]]
    return [_rows("final_state", ca.vertcat(*parts), 0.0, 0.0)]


def final_rest_accel(knot):
    """End at rest: the last knot's CoM acceleration vanishes, so the forces carry the weight.

    ω̇(N) = 0 is not imposed: with contacts on one line (two wheels) the moment about that
    line is fixed by the CoM position, so the row would duplicate the final state rows and
    make the constraint Jacobian rank deficient.
    """
    return [_rows("final_accel", knot["acc"], 0.0, 0.0)]


def final_rest_accel_on_axle(knot, heading):
    """End at rest on an axle: no CoM acceleration along the heading and vertically.

    The lateral component is left out: an axle cannot move the CoM sideways, so with it the
    last three knots would share one position, and the axle's lateral leg rows at N-2 and
    N-1 would repeat each other while the body does not yaw (rank deficient).
    """
    acc = knot["acc"]
    return [_rows("final_accel", ca.vertcat(heading[0] * acc[0] + heading[1] * acc[1],
                                            acc[2]), 0.0, 0.0)]


# ---- costs --------------------------------------------------------------------------------

_TRACKED = (("pos", "ref_pos", "position"), ("euler", "ref_euler", "euler"),
            ("vel", "ref_vel", "velocity"), ("omega", "ref_omega", "omega"),
            ("acc", "ref_acc", "acceleration"), ("omega_dot", "ref_omega_dot", "omega_dot"))


def tracking_cost(knot, kparam, weights, blocks):
    """Seed tracking cost: Σ w (q - q_d)^2 over the given blocks of one knot.

    `weights` has the fields of planner_config.Weights, as numbers or as NLP parameters.
    """
    cost = 0
    for block, ref, wname in _TRACKED:
        if block in blocks and block in knot:
            w = _weight(getattr(weights, wname))
            cost += ca.sum1(w * (knot[block] - kparam[ref]) ** 2)
    return cost


def force_cost(force, weights, n_contacts):
    """Force regularisation F' W_f F with a per-axis diagonal W_f."""
    return ca.sum1(ca.repmat(_weight(weights.force), n_contacts, 1) * force**2)


def _weight(value):
    """A weight vector as casadi: numbers become constants, symbols (parameters) stay."""
    return value if isinstance(value, (ca.SX, ca.MX)) else ca.DM(value)


STATE_BLOCKS = ("pos", "euler", "vel", "omega")
ACCEL_BLOCKS = ("acc", "omega_dot")
