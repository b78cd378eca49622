"""Rotations in numpy, in the one convention of the whole package.

ZYX Euler angles α = [φ, θ, ψ] (roll, pitch, yaw): R = Rz(ψ) Ry(θ) Rx(φ) maps body to world;
angular velocities ω are in the world frame; quaternions are (w, x, y, z) as MuJoCo's (ROS
messages order them (x, y, z, w): `quat_xyzw`). The NLP's symbolic versions of R and E(α) are
in `srb_jump_planner.dynamics` (CasADi); these are their numeric twins, vectorised over
leading axes where it helps.
"""

import numpy as np


def rotation_zyx(euler):
    """R = Rz(ψ) Ry(θ) Rx(φ) for each row [φ, θ, ψ] of `euler` (..., 3, 3)."""
    euler = np.asarray(euler, dtype=float)
    cf, ct, cp = np.cos(euler[..., 0]), np.cos(euler[..., 1]), np.cos(euler[..., 2])
    sf, st, sp = np.sin(euler[..., 0]), np.sin(euler[..., 1]), np.sin(euler[..., 2])
    rot = np.empty(euler.shape[:-1] + (3, 3))
    rot[..., 0, 0] = cp * ct
    rot[..., 0, 1] = cp * st * sf - sp * cf
    rot[..., 0, 2] = cp * st * cf + sp * sf
    rot[..., 1, 0] = sp * ct
    rot[..., 1, 1] = sp * st * sf + cp * cf
    rot[..., 1, 2] = sp * st * cf - cp * sf
    rot[..., 2, 0] = -st
    rot[..., 2, 1] = ct * sf
    rot[..., 2, 2] = ct * cf
    return rot


def rot_z(yaw):
    """Rotation about world z by `yaw` [rad] (3 x 3)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_rates(euler, omega):
    """α̇ = E(α) ω of Eq 5 for rows of ZYX angles and world-frame angular velocities."""
    theta, psi = euler[..., 1], euler[..., 2]
    cp, sp = np.cos(psi), np.sin(psi)
    a = cp * omega[..., 0] + sp * omega[..., 1]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.stack([a / np.cos(theta), -sp * omega[..., 0] + cp * omega[..., 1],
                         np.tan(theta) * a + omega[..., 2]], axis=-1)


def quat_to_euler(w, x, y, z):
    """ZYX angles (roll, pitch, yaw) of unit quaternions (scalars or arrays)."""
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def quat_to_euler_zyx(q):
    """ZYX angles [roll, pitch, yaw] of one unit quaternion (w, x, y, z)."""
    return np.array(quat_to_euler(*q), dtype=float)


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


def skew(v):
    """Cross-product matrix of v: its product with b is v x b."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def wrap_angle(a):
    """Angle(s) wrapped to [-π, π)."""
    return (a + np.pi) % (2 * np.pi) - np.pi
