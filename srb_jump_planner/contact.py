"""Contact constraints of the SRB model: each an expression and its bound, written once.

The planner's constraint rows (`formulation`), the plan gate's checks and the controller's
force QP all use these. Like `rotation` and `dynamics`, every expression works in both
dialects: on CasADi columns (a force or point 3 x 1, a heading 2 x 1) it builds the NLP's
rows, on NumPy arrays (..., 3) it evaluates many knots and contacts at once. A list or tuple
of components is accepted too. A bound is a `Bound(lower, upper)`: lower <= expr <= upper.

Forces (one contact's force f on the robot, world frame):
  friction_pyramid(f, mu)         |f_x| <= mu f_z, |f_y| <= mu f_z as 4 rows     FRICTION
  normal_force(f)                 f_z, unilateral and below the motors' limit    normal_bound
  rolling_force(f, heading)       force along a wheel's rolling direction        rolling_force_bound
Kinematics (contact points on flat ground z = 0):
  body_offset(point, pos, rot)    contact point from the CoM in body axes        reach_bound
  rolled_point(ref, roll, heading) a wheel's point after rolling along the heading
  roll_and_slip(step, heading)    a point's step split into rolling and sideways slip
  rolling_speed(roll, dt)         a wheel's rolling speed                        rolling_speed_bound
  ground_height(point)            height over the ground                         GROUND
  rolling_direction(ψ0, ψ1)       where a wheel rolls between knots of yaw ψ0 and ψ1
  axle_wheel(point, offset, yaw)  a wheel's ground point on an axle through `point`
  axle_roll(roll, offset, ψ0, ψ1) how far that wheel rolls when the axle point rolls `roll`
The rolling direction of a stance is its heading (cos ψ, sin ψ): `heading(yaw)`. A wheel
whose body turns rolls along the heading of the step's mean yaw: the chord of its arc.
"""

from typing import NamedTuple

import numpy as np

from . import rotation as rt


class Bound(NamedTuple):
    """lower <= expression <= upper (floats or arrays, per row)."""

    lower: object
    upper: object


# ---- forces --------------------------------------------------------------------------------

def friction_pyramid(force, mu):
    """Friction pyramid in the world frame as 4 rows, each <= 0 (`FRICTION`).

    [f_x - mu f_z, -f_x - mu f_z, f_y - mu f_z, -f_y - mu f_z]: a linear inner
    approximation of the friction cone |f_t| <= mu f_z.
    """
    fx, fy, fz = rt.parts(force)
    rows = [fx - mu * fz, -fx - mu * fz, fy - mu * fz, -fy - mu * fz]
    return rt.vector(rows, rt.is_symbolic(force, mu))


FRICTION = Bound(-np.inf, 0.0)


def normal_force(force):
    """The normal force f_z of a contact on flat ground (`normal_bound`)."""
    return rt.parts(force)[2]


def normal_bound(f_max, f_min=0.0):
    """A contact only pushes (f_z >= f_min, 0 for the plan) and at most with f_max [N]."""
    return Bound(f_min, f_max)


def rolling_force(force, heading):
    """Force along the rolling direction (cos ψ, sin ψ): what the wheel torque carries."""
    fx, fy = rt.parts(force)[:2]
    hx, hy = rt.parts(heading, 2)
    return hx * fx + hy * fy


def rolling_force_bound(limit):
    """A wheel's force along its rolling direction is at most torque / radius [N]."""
    return Bound(-limit, limit)


# ---- kinematics ----------------------------------------------------------------------------

def heading(yaw):
    """Rolling direction (cos ψ, sin ψ) of a stance with yaw ψ, as components."""
    xp = rt.math_of(yaw)
    return [xp.cos(yaw), xp.sin(yaw)]


def body_offset(point, pos, rot=None):
    """Contact point relative to the CoM in body axes: R(α)ᵀ (point − p) (`reach_bound`).

    rot: R(α) (`rotation.rotation_zyx`), or None for a body that does not rotate (the xyz
    model). Arrays broadcast: points (..., C, 3) with pos (..., 1, 3) and rot (..., 1, 3, 3).
    """
    d = rt.sub(rt.parts(point), rt.parts(pos))
    if rot is not None:
        d = rt.matvec(rt.transpose(rt.matrix_parts(rot)), d)
    return rt.vector(d, rt.is_symbolic(point, pos, rot))


def reach_bound(contact):
    """A contact's kinematic reach box in body axes [m] (a robot contact's reach limits)."""
    return Bound(np.asarray(contact.reach_lower, float), np.asarray(contact.reach_upper, float))


def rolled_point(reference, roll, heading):
    """A wheel's contact point after rolling `roll` [m] along the heading from `reference`.

    It rolls on the ground along the heading only: no sideways slip by construction.
    """
    hx, hy = rt.parts(heading, 2)
    px, py, pz = rt.parts(reference)
    return rt.vector([px + roll * hx, py + roll * hy, pz],
                     rt.is_symbolic(reference, roll, heading))


def roll_and_slip(step, heading):
    """A contact point's step split into (along the heading, sideways) [m].

    A wheel in stance may roll (along) but not slip (sideways); a point foot may do neither.
    """
    sx, sy = rt.parts(step)[:2]
    hx, hy = rt.parts(heading, 2)
    return hx * sx + hy * sy, hx * sy - hy * sx


def rolling_speed(roll, dt):
    """Rolling speed [m/s] of a wheel that rolls `roll` [m] in `dt` [s]."""
    return roll / dt


def rolling_speed_bound(limit):
    """A wheel rolls at most at wheel speed limit x radius [m/s]."""
    return Bound(-limit, limit)


def ground_height(point):
    """Height of a contact point over the flat ground z = 0 (`GROUND`)."""
    return rt.parts(point)[2]


GROUND = Bound(0.0, 0.0)


def rolling_direction(yaw_before, yaw_after):
    """Where a wheel without hip yaw rolls from a knot of yaw ψ0 to one of yaw ψ1.

    The heading of the mean yaw (ψ0 + ψ1) / 2: the chord of the arc a wheel of a turning
    body rolls along, so that two wheels on one axle both roll without slipping sideways.
    """
    return heading(0.5 * (yaw_before + yaw_after))


def axle_wheel(point, offset, yaw):
    """Ground point (x, y) of a wheel `offset` [m] to the left of an axle's `point` (x, y).

    The axle runs along the body's lateral axis (-sin ψ, cos ψ) of yaw ψ (a level body).
    """
    xp = rt.math_of(point, yaw)
    px, py = rt.parts(point, 2)
    return rt.vector([px - offset * xp.sin(yaw), py + offset * xp.cos(yaw)],
                     rt.is_symbolic(point, yaw))


def axle_roll(roll, offset, yaw_before, yaw_after):
    """How far [m] a wheel on an axle rolls along the rolling direction.

    The wheel sits `offset` to the left of the axle's point, which rolls `roll` while the
    yaw turns from ψ0 to ψ1.
    The axle's turn moves the wheel by -2 offset sin(Δψ/2) along the same chord, so every
    wheel of the axle rolls exactly along `rolling_direction` (no sideways slip).
    """
    xp = rt.math_of(roll, yaw_before, yaw_after)
    return roll - 2.0 * offset * xp.sin(0.5 * (yaw_after - yaw_before))
