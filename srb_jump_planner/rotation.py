"""Rotations in the one convention of the whole package, on CasADi symbols and NumPy arrays.

ZYX Euler angles α = [φ, θ, ψ] (roll, pitch, yaw): R = Rz(ψ) Ry(θ) Rx(φ) maps body to world;
angular velocities ω are in the world frame; quaternions are (w, x, y, z) as MuJoCo's (ROS
messages order them (x, y, z, w): `quat_xyzw`).

`rotation_zyx`, `euler_rate_matrix`, `euler_rate_inverse` and `euler_rates` are each written
once and evaluated both ways: on a CasADi column (3 x 1 SX/MX/DM) they build the NLP's
expressions, on NumPy arrays (..., 3) they compute numbers vectorised over the leading axes.
They are written on *components* (a vector is a list of 3 scalars or arrays, a matrix a list
of rows) with `+ - * /` only, so one text serves both: `parts` and `vector`/`matrix` convert
at the edges. The quaternion helpers are numeric only (MuJoCo state and messages).
"""

import math

import casadi as ca
import numpy as np

_CASADI = (ca.SX, ca.MX, ca.DM)


# ---- components: one text for CasADi and NumPy --------------------------------------------

def is_symbolic(*values):
    """True if any value (or component of a list of them) is a CasADi matrix."""
    for v in values:
        if isinstance(v, _CASADI) or (isinstance(v, (list, tuple)) and is_symbolic(*v)):
            return True
    return False


def math_of(*values):
    """The module whose sin, cos, tan, sqrt fit the values: casadi or numpy."""
    return ca if is_symbolic(*values) else np


def parts(v, n=3):
    """The n components of a vector: rows of a CasADi column, the last axis of an array.

    A list or tuple is taken as components already.
    """
    if isinstance(v, (list, tuple)):
        return list(v)
    if isinstance(v, _CASADI):
        return [v[i] for i in range(n)]
    v = np.asarray(v)
    if v.ndim == 1:  # numpy scalars: much faster than 0-d arrays for one vector
        return [v[i] for i in range(n)]
    return [v[..., i] for i in range(n)]


def matrix_parts(m, n=3):
    """The n x n components of a matrix: a CasADi matrix, or the last two axes of an array."""
    if isinstance(m, _CASADI):
        return [[m[i, j] for j in range(n)] for i in range(n)]
    m = np.asarray(m)
    if m.ndim == 2:
        return [[m[i, j] for j in range(n)] for i in range(n)]
    return [[m[..., i, j] for j in range(n)] for i in range(n)]


def contact_parts(v):
    """Per contact, the components of a stack of 3-vectors: (3 C) column or (..., C, 3)."""
    if isinstance(v, _CASADI):
        return [parts(v[3 * i:3 * i + 3]) for i in range(v.shape[0] // 3)]
    v = np.asarray(v)
    return [parts(v[..., i, :]) for i in range(v.shape[-2])]


def vector(components, symbolic):
    """A CasADi column (symbolic) or an array with the components on its last axis."""
    if symbolic:
        return ca.vertcat(*components)
    if not any(type(c) is np.ndarray for c in components):  # one vector
        return np.array(components, dtype=float)
    out = np.empty(np.broadcast(*components).shape + (len(components),))
    for i, c in enumerate(components):
        out[..., i] = c
    return out


def matrix(rows, symbolic):
    """A CasADi matrix (symbolic) or an array with the rows and columns on its last axes."""
    if symbolic:
        return ca.vertcat(*[ca.horzcat(*row) for row in rows])
    if not any(type(c) is np.ndarray for row in rows for c in row):  # one matrix
        return np.array(rows, dtype=float)
    out = np.empty(np.broadcast(*[c for row in rows for c in row]).shape
                   + (len(rows), len(rows[0])))
    for i, row in enumerate(rows):
        for j, c in enumerate(row):
            out[..., i, j] = c
    return out


# Literal numbers (not arrays or symbols): their zeros and ones are left out of products.
_NUMBER = {int, float, np.float64, np.float32, np.int64, np.int32}


def _term(x, y):
    """The product x y; None for a literal zero factor, the other factor for a literal one."""
    if type(x) in _NUMBER:
        return None if x == 0 else (y if x == 1 else x * y)
    if type(y) in _NUMBER:
        return None if y == 0 else (x if y == 1 else x * y)
    return x * y


def dot(a, b):
    """Σ a_i b_i over components, left to right, as CasADi simplifies literal zeros and ones.

    Leaving those terms out keeps the NLP's graphs short and the numbers of both dialects
    the same.
    """
    total = None
    for x, y in zip(a, b):
        term = _term(x, y)
        if term is not None:
            total = term if total is None else total + term
    return 0.0 if total is None else total


def cross(a, b):
    """Cross product a × b on components."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def add(a, b):
    """Sum a + b on components."""
    return [x + y for x, y in zip(a, b)]


def sub(a, b):
    """Difference a - b on components."""
    return [x - y for x, y in zip(a, b)]


def scale(s, a):
    """Product s a of a scalar and a vector on components."""
    return [s * x for x in a]


def matvec(m, v):
    """M v on components."""
    return [dot(row, v) for row in m]


def transpose(m):
    """Mᵀ on components."""
    return [list(col) for col in zip(*m)]


def matmul(a, b):
    """A B on components."""
    bt = transpose(b)
    return [[dot(row, col) for col in bt] for row in a]


def constant_matrix(m):
    """A numeric matrix as rows of floats, for products with symbols or arrays."""
    return [[float(x) for x in row] for row in np.asarray(m, dtype=float)]


# ---- rotations and Euler rates (both dialects) --------------------------------------------

def rotation_parts(euler):
    """R = Rz(ψ) Ry(θ) Rx(φ) as components, from the components [φ, θ, ψ]."""
    xp = math_of(*euler)
    cf, ct, cp = xp.cos(euler[0]), xp.cos(euler[1]), xp.cos(euler[2])
    sf, st, sp = xp.sin(euler[0]), xp.sin(euler[1]), xp.sin(euler[2])
    return [[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf]]


def rotation_zyx(euler):
    """Rotation body -> world of ZYX angles [φ, θ, ψ]: 3 x 3, or (..., 3, 3) for rows."""
    return matrix(rotation_parts(parts(euler)), is_symbolic(euler))


def euler_rate_parts(euler):
    """E(α) of Eq 5 as components: α̇ = E(α) ω, ω in the world frame (singular at θ = ±90°)."""
    xp = math_of(*euler)
    theta, psi = euler[1], euler[2]
    ct, tt = xp.cos(theta), xp.tan(theta)
    cp, sp = xp.cos(psi), xp.sin(psi)
    return [[cp / ct, sp / ct, 0], [-sp, cp, 0], [cp * tt, sp * tt, 1]]


def euler_rate_inverse_parts(euler):
    """T(α) = E(α)⁻¹ as components: ω = T(α) α̇."""
    xp = math_of(*euler)
    theta, psi = euler[1], euler[2]
    ct, st = xp.cos(theta), xp.sin(theta)
    cp, sp = xp.cos(psi), xp.sin(psi)
    return [[cp * ct, -sp, 0], [sp * ct, cp, 0], [-st, 0, 1]]


def euler_rate_matrix(euler):
    """E(α) of Eq 5: α̇ = E(α) ω with ω in the world frame (singular at θ = ±90°)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return matrix(euler_rate_parts(parts(euler)), is_symbolic(euler))


def euler_rate_inverse(euler):
    """T(α) = E(α)⁻¹: ω = T(α) α̇ for ZYX angles, ω in the world frame."""
    return matrix(euler_rate_inverse_parts(parts(euler)), is_symbolic(euler))


def euler_rates(euler, omega):
    """α̇ = E(α) ω of Eq 5 (for rows of ZYX angles and world-frame angular velocities)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        rates = matvec(euler_rate_parts(parts(euler)), parts(omega))
        return vector(rates, is_symbolic(euler, omega))


# ---- numeric helpers: quaternions (MuJoCo, messages), the controllers' frames --------------

def rot_z(yaw):
    """Rotation about world z by `yaw` [rad] (3 x 3)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_to_euler_zyx(q):
    """ZYX angles [roll, pitch, yaw] of unit quaternions (w, x, y, z) (..., 4) -> (..., 3)."""
    w, x, y, z = parts(np.asarray(q, dtype=float), 4)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return vector([roll, pitch, yaw], symbolic=False)


def euler_zyx_to_quat(e):
    """Unit quaternion (w, x, y, z) of ZYX angles [roll, pitch, yaw]."""
    cr, sr = np.cos(e[0] / 2), np.sin(e[0] / 2)
    cp, sp = np.cos(e[1] / 2), np.sin(e[1] / 2)
    cy, sy = np.cos(e[2] / 2), np.sin(e[2] / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def quat_xyzw(euler):
    """The quaternion of ZYX angles in ROS message order (x, y, z, w), as floats."""
    w, x, y, z = (float(v) for v in euler_zyx_to_quat(euler))
    return x, y, z, w


def quat_multiply(a, b):
    """Hamilton product a ⊗ b of quaternions (w, x, y, z)."""
    return np.array([a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                     a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                     a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                     a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]])


def attitude_error(euler_des, euler):
    """World-frame rotation vector from the attitude `euler` to `euler_des` (small angles).

    Twice the vector part of q_des ⊗ q⁻¹, on the short way round (w >= 0).
    """
    q_des = euler_zyx_to_quat(euler_des)
    q_cur = euler_zyx_to_quat(euler)
    q_err = quat_multiply(q_des, np.array([q_cur[0], -q_cur[1], -q_cur[2], -q_cur[3]]))
    if q_err[0] < 0:
        q_err = -q_err
    return 2.0 * q_err[1:4]


def skew(v):
    """Cross-product matrix of v: its product with b is v x b (numeric, per control tick)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def wrap_angle(a):
    """Angle(s) wrapped to [-π, π)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


# ---- one value at a time, per control tick ------------------------------------------------
# The functions above on one vector, with the math module on floats: the same numbers, without
# the per-call cost of NumPy's scalar machinery (a few microseconds each at 1 kHz).

def quat_to_euler_zyx_single(q):
    """`quat_to_euler_zyx` of one unit quaternion (w, x, y, z) -> array (3,)."""
    w, x, y, z = q.tolist() if isinstance(q, np.ndarray) else (float(c) for c in q)
    sp = 2 * (w * y - z * x)
    return np.array([math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                     math.asin(min(1.0, max(-1.0, sp))),
                     math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))])


def _quat_single(e):
    """`euler_zyx_to_quat` of one set of ZYX angles, as a tuple of floats."""
    r, p, y = (float(a) / 2 for a in e)
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def attitude_error_single(euler_des, euler):
    """`attitude_error` of one pair of ZYX angle sets -> array (3,)."""
    a = _quat_single(euler_des)
    w, x, y, z = _quat_single(euler)
    b = (w, -x, -y, -z)
    e = (a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
         a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
         a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
         a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0])
    if e[0] < 0:
        return np.array([-2.0 * e[1], -2.0 * e[2], -2.0 * e[3]])
    return np.array([2.0 * e[1], 2.0 * e[2], 2.0 * e[3]])
