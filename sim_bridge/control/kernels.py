"""Compiled inner loops of the control tick: the estimator's noise and the wheel balance.

At 1 kHz the controllers' Python costs more than MuJoCo's physics, in a few hundred small
NumPy operations per tick. These kernels do those operations in one call each, compiled by
numba (LLVM, shipped in its wheel: no system compiler) and cached next to this file. Without
numba, or with SRB_JUMP_COMPILED=0 in the environment, the same functions run as plain
Python (`COMPILED` says which): the results agree to round-off (tests compare both).

MuJoCo's mj_differentiatePos and mju_quatIntegrate are restated here for the joints of these
robots (one free joint, then hinges and slides), as MuJoCo writes them.
"""

import ctypes
import glob
import math
import os

import mujoco
import numpy as np

# MuJoCo's own library (the one the bindings load), for the kernels that call it on a model
# and data by address (`MjModel._address`): a call from a kernel costs no binding overhead.
# Pointers are passed as integers (an array's `.ctypes.data`; 0 for NULL).
_LIB_PATH = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))[-1]
_P, _I = ctypes.c_void_p, ctypes.c_int
_SIGNATURES = {   # MuJoCo function: its argument types (all return void)
    "mj_kinematics": (_P, _P), "mj_comPos": (_P, _P), "mj_crb": (_P, _P),
    "mj_comVel": (_P, _P), "mj_passive": (_P, _P), "mj_subtreeVel": (_P, _P),
    "mj_rne": (_P, _P, _I, _P), "mj_fullM": (_P, _P, _P), "mj_contactForce": (_P, _P, _I, _P),
    "mj_jac": (_P, _P, _P, _P, _P, _I)}


def _ctypes_functions():
    lib = ctypes.CDLL(_LIB_PATH)
    out = {}
    for name, args in _SIGNATURES.items():
        out[name] = fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, None
    return out


try:
    if os.environ.get("SRB_JUMP_COMPILED", "1") == "0":
        raise ImportError("SRB_JUMP_COMPILED=0")
    import llvmlite.binding
    import numba
    from numba import types as _nt

    def _jit(fn):
        return numba.njit(cache=True, nogil=True)(fn)

    # Resolved by name when a kernel is linked, so that the kernels still cache.
    llvmlite.binding.load_library_permanently(_LIB_PATH)
    _NT = {_P: _nt.uintp, _I: _nt.intc}
    _native = {name: _nt.ExternalFunction(name, _nt.void(*(_NT[a] for a in args)))
               for name, args in _SIGNATURES.items()}
    COMPILED = True
except ImportError:
    def _jit(fn):
        return fn

    _native = _ctypes_functions()
    COMPILED = False

mj_kinematics, mj_comPos, mj_crb = (_native[n] for n in ("mj_kinematics", "mj_comPos", "mj_crb"))
mj_comVel, mj_passive, mj_subtreeVel = (_native[n] for n in ("mj_comVel", "mj_passive",
                                                            "mj_subtreeVel"))
mj_rne, mj_fullM = _native["mj_rne"], _native["mj_fullM"]
mj_contactForce, mj_jac = _native["mj_contactForce"], _native["mj_jac"]

MINVAL = 1e-15   # mjMINVAL


_plain = {}


def plain(fn):
    """The interpreted function of a kernel (itself without numba).

    Compiled, a kernel's MuJoCo functions are numba's external functions: its interpreted
    twin calls them through ctypes instead.
    """
    py = getattr(fn, "py_func", fn)
    if not COMPILED or not any(name in py.__code__.co_names for name in _SIGNATURES):
        return py
    if py not in _plain:
        if "ctypes" not in _plain:
            _plain["ctypes"] = _ctypes_functions()
        glob = dict(py.__globals__, **_plain["ctypes"])
        _plain[py] = type(py)(py.__code__, glob, py.__name__, py.__defaults__, py.__closure__)
    return _plain[py]


@_jit
def _normalize3(v):
    """mju_normalize3: v scaled to unit length in place, its norm returned."""
    norm = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if norm < MINVAL:
        v[0] = 1.0
        v[1] = 0.0
        v[2] = 0.0
    else:
        inv = 1.0 / norm
        v[0] *= inv
        v[1] *= inv
        v[2] *= inv
    return norm


@_jit
def _mul_quat(a, b, out):
    """mju_mulQuat: out = a * b (w, x, y, z)."""
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    out[0] = w
    out[1] = x
    out[2] = y
    out[3] = z


@_jit
def quat_integrate(quat, vel):
    """mju_quatIntegrate(quat, vel, 1.0): quat turned by the rotation vector vel, in place."""
    axis = np.empty(3)
    axis[0] = vel[0]
    axis[1] = vel[1]
    axis[2] = vel[2]
    angle = _normalize3(axis)
    # mju_axisAngle2Quat
    qrot = np.empty(4)
    if angle == 0.0:
        qrot[0] = 1.0
        qrot[1] = 0.0
        qrot[2] = 0.0
        qrot[3] = 0.0
    else:
        s = math.sin(angle * 0.5)
        qrot[0] = math.cos(angle * 0.5)
        qrot[1] = axis[0] * s
        qrot[2] = axis[1] * s
        qrot[3] = axis[2] * s
    # mju_normalize4
    norm = math.sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2]
                     + quat[3] * quat[3])
    if norm < MINVAL:
        quat[0] = 1.0
        quat[1] = 0.0
        quat[2] = 0.0
        quat[3] = 0.0
    elif abs(norm - 1.0) > MINVAL:
        inv = 1.0 / norm
        for i in range(4):
            quat[i] *= inv
    _mul_quat(quat, qrot, quat)


@_jit
def differentiate_pos(qvel, qpos1, qpos2, hinge_qpos, hinge_dof):
    """mj_differentiatePos(qvel, 1.0, qpos1, qpos2) for a free joint at 0 and hinges/slides."""
    for i in range(3):
        qvel[i] = qpos2[i] - qpos1[i]
    # mju_subQuat(qvel + 3, qpos2 + 3, qpos1 + 3): qpos1 * quat(qvel) = qpos2
    neg = np.empty(4)
    neg[0] = qpos1[3]
    neg[1] = -qpos1[4]
    neg[2] = -qpos1[5]
    neg[3] = -qpos1[6]
    dif = np.empty(4)
    _mul_quat(neg, qpos2[3:7], dif)
    axis = np.empty(3)
    axis[0] = dif[1]
    axis[1] = dif[2]
    axis[2] = dif[3]
    speed = 2.0 * math.atan2(_normalize3(axis), dif[0])   # mju_quat2Vel, dt 1
    if speed > math.pi:
        speed -= 2.0 * math.pi
    for i in range(3):
        qvel[3 + i] = axis[i] * speed
    for j in range(hinge_qpos.shape[0]):
        qvel[hinge_dof[j]] = qpos2[hinge_qpos[j]] - qpos1[hinge_qpos[j]]


@_jit
def add_noise(z, angmom, qpos, qvel, com, vcom, joint_qpos, joint_dof):
    """The estimator's noise (z, scaled) added in its order; the base attitude turned."""
    n = joint_qpos.shape[0]
    for i in range(3):
        angmom[i] += z[i]
    for i in range(3):
        qvel[3 + i] += z[3 + i]
    for i in range(3):
        qvel[i] += z[6 + i]
    for i in range(n):
        qpos[joint_qpos[i]] += z[9 + i]
    for i in range(n):
        qvel[joint_dof[i]] += z[9 + n + i]
    k = 9 + 2 * n
    quat = qpos[3:7].copy()
    quat_integrate(quat, z[k:k + 3])
    qpos[3:7] = quat
    for i in range(3):
        com[i] += z[k + 3 + i]
    for i in range(3):
        vcom[i] += z[k + 6 + i]


@_jit
def wheel_balance(tau, x, q0, com, x_ref, heading, rzt, qpos, qvel, roll, omega, rot,
                  minus_k, wheel_qpos, hinge_qpos, hinge_dof, leg_qpos, leg_dof, leg_act,
                  wheel_act, stand_legs, roll_gain, tau0, roll_kp, roll_kd, kp, kd):
    """WheelStance.balance's numbers: wheel LQR on the posture error, leg PD with roll.

    tau (out, zeroed here) and x (the LQR state, scratch) are filled; the rest is read.
    """
    nv = qvel.shape[0]
    along = heading[0] * (x_ref[0] - com[0]) + heading[1] * (x_ref[1] - com[1])
    qref = q0.copy()
    qref[0] += com[0] + along * heading[0]
    qref[1] += com[1] + along * heading[1]
    for w in wheel_qpos:
        qref[w] = qpos[w]
    dq = x[:nv]
    differentiate_pos(dq, qref, qpos, hinge_qpos, hinge_dof)
    # position and velocity errors in the heading frame
    p0, p1, p2 = dq[0], dq[1], dq[2]
    for i in range(3):
        dq[i] = rzt[i, 0] * p0 + rzt[i, 1] * p1 + rzt[i, 2] * p2
    for i in range(nv):
        x[nv + i] = qvel[i]
    for i in range(3):
        x[nv + i] = rzt[i, 0] * qvel[0] + rzt[i, 1] * qvel[1] + rzt[i, 2] * qvel[2]
    for i in range(tau.shape[0]):
        tau[i] = 0.0
    for r in range(minus_k.shape[0]):
        acc = 0.0
        for c in range(minus_k.shape[1]):
            acc += minus_k[r, c] * x[c]
        tau[wheel_act[r]] = acc
    roll_rate = omega[0] * rot[0, 0] + omega[1] * rot[1, 0] + omega[2] * rot[2, 0]
    dl = roll_kp * roll + roll_kd * roll_rate
    dl = min(0.03, max(-0.03, dl))
    for i in range(leg_act.shape[0]):
        target = stand_legs[i] + roll_gain[i] * dl
        tau[leg_act[i]] = tau0[i] - kp * (qpos[leg_qpos[i]] - target) - kd * qvel[leg_dof[i]]


@_jit
def _euler_of_quat(q, out):
    """quat_to_euler_zyx of one quaternion into out[0:3]."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    sp = 2 * (w * y - z * x)
    out[0] = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    out[1] = math.asin(min(1.0, max(-1.0, sp)))
    out[2] = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def estimate_layout(nq, nv):
    """Slices of `estimate`'s output, by name: the measurement's and the truth's fields."""
    sizes = (("qpos", nq), ("qvel", nv), ("com", 3), ("vcom", 3), ("angmom", 3),
             ("euler", 3), ("omega", 3), ("rot", 9), ("true_com", 3), ("true_vcom", 3),
             ("true_euler", 3), ("true_omega", 3))
    out, start = {}, 0
    for name, n in sizes:
        out[name] = slice(start, start + n)
        start += n
    return out, start


@_jit
def estimate(qpos, qvel, com, vcom, angmom, xmat, z, joint_qpos, joint_dof, size):
    """Estimator.update's numbers in one array (fields: `estimate_layout`).

    The state as MuJoCo has it and as measured with the noise z (scaled; empty: none), with
    the base's ZYX angles and angular velocity of each.
    """
    out = np.empty(size)
    estimate_into(out, qpos, qvel, com, vcom, angmom, xmat, z, joint_qpos, joint_dof)
    return out


@_jit
def estimate_into(out, qpos, qvel, com, vcom, angmom, xmat, z, joint_qpos, joint_dof):
    """`estimate` into out."""
    nq, nv = qpos.shape[0], qvel.shape[0]
    mq = out[0:nq]
    mv = out[nq:nq + nv]
    k = nq + nv
    mcom, mvcom, mmom = out[k:k + 3], out[k + 3:k + 6], out[k + 6:k + 9]
    meuler, momega, rot = out[k + 9:k + 12], out[k + 12:k + 15], out[k + 15:k + 24]
    tcom, tvcom = out[k + 24:k + 27], out[k + 27:k + 30]
    teuler, tomega = out[k + 30:k + 33], out[k + 33:k + 36]
    for i in range(nq):
        mq[i] = qpos[i]
    for i in range(nv):
        mv[i] = qvel[i]
    for i in range(3):
        mcom[i] = com[i]
        mvcom[i] = vcom[i]
        mmom[i] = angmom[i]
        tcom[i] = com[i]
        tvcom[i] = vcom[i]
    for i in range(9):
        rot[i] = xmat[i]
    _euler_of_quat(qpos[3:7], teuler)
    for i in range(3):
        tomega[i] = rot[3 * i] * qvel[3] + rot[3 * i + 1] * qvel[4] + rot[3 * i + 2] * qvel[5]
    if z.shape[0]:
        add_noise(z, mmom, mq, mv, mcom, mvcom, joint_qpos, joint_dof)
        _euler_of_quat(mq[3:7], meuler)
    else:
        for i in range(3):
            meuler[i] = teuler[i]
    for i in range(3):
        momega[i] = rot[3 * i] * mv[3] + rot[3 * i + 1] * mv[4] + rot[3 * i + 2] * mv[5]


@_jit
def qp_matrices(amat, r, w, plan_hessian, b, f_plan, w_plan, moment_rows, moment_cols,
                moment_of, moment_sign):
    """ForceQP.problem's P and q: the lever arms r (C x 3) into the moment rows of amat.

    P = 2 (amat^T W amat + plan_hessian), q = -2 (amat^T W b + w_plan f_plan).
    """
    nv = amat.shape[1]
    p = np.empty((nv, nv))
    q = np.empty(nv)
    qp_matrices_into(p, q, amat, r, w, plan_hessian, b, f_plan, w_plan, moment_rows,
                     moment_cols, moment_of, moment_sign)
    return p, q


@_jit
def qp_matrices_into(p, q, amat, r, w, plan_hessian, b, f_plan, w_plan, moment_rows,
                     moment_cols, moment_of, moment_sign):
    """qp_matrices into p and q."""
    rf = r.ravel()
    for i in range(moment_rows.shape[0]):
        amat[moment_rows[i], moment_cols[i]] = moment_sign[i] * rf[moment_of[i]]
    # Loops, not matmul: BLAS calls cost more than these few products.
    rows, nv = amat.shape
    ff = f_plan.ravel()
    for i in range(nv):
        for j in range(i, nv):
            acc = 0.0
            for k in range(rows):
                acc += amat[k, i] * w[k] * amat[k, j]
            p[i, j] = 2.0 * (acc + plan_hessian[i, j])
            p[j, i] = p[i, j]
        acc = 0.0
        for k in range(rows):
            acc += amat[k, i] * w[k] * b[k]
        q[i] = -2.0 * (acc + w_plan * ff[i])


@_jit
def rolling_leg(tau, jacp, jc, cols, acts, force, heading, target, point, qvel, foot_kp,
                foot_kd, rows_xz):
    """One wheel leg of WheelStance.contact_torques: -J^T f, and the rolling term.

    jacp, jc: the contact point's and the wheel centre's Jacobians (3 x nv); rows_xz: the
    rolling plane (x-z when the heading is mostly along x, else y-z). Returns False (tau
    left with -J^T f only) when the leg's in-plane Jacobian is not 2 x 3 of rank 2: the
    caller takes the general null space then.
    """
    n_cols = cols.shape[0]
    for a in range(n_cols):
        acc = 0.0
        for i in range(3):
            acc += jacp[i, cols[a]] * force[i]
        tau[acts[a]] = -acc
    if n_cols != 3:
        return False
    r0 = 0 if rows_xz else 1
    a0, a1, a2 = jacp[r0, cols[0]], jacp[r0, cols[1]], jacp[r0, cols[2]]
    b0, b1, b2 = jacp[2, cols[0]], jacp[2, cols[1]], jacp[2, cols[2]]
    n = np.empty(3)
    n[0] = a1 * b2 - a2 * b1
    n[1] = a2 * b0 - a0 * b2
    n[2] = a0 * b1 - a1 * b0
    scale = (a0 * a0 + a1 * a1 + a2 * a2) * (b0 * b0 + b1 * b1 + b2 * b2)
    if n[0] * n[0] + n[1] * n[1] + n[2] * n[2] <= 1e-12 * scale:
        return False
    rolling_term(tau, jc, cols, acts, n, heading, target, point, qvel, foot_kp, foot_kd)
    return True


@_jit
def rolling_term(tau, jc, cols, acts, n, heading, target, point, qvel, foot_kp, foot_kd):
    """The rolling term of one wheel leg along its null direction n (any scale and sign)."""
    dx_dn = 0.0
    vel = 0.0
    for i in range(3):
        jn = 0.0
        jv = 0.0
        for a in range(cols.shape[0]):
            jn += jc[i, cols[a]] * n[a]
            jv += jc[i, cols[a]] * qvel[cols[a]]
        dx_dn += heading[i] * jn
        vel += heading[i] * jv
    if abs(dx_dn) < 1e-6:
        return
    nn = 0.0
    for a in range(n.shape[0]):
        nn += (n[a] / dx_dn) * (n[a] / dx_dn)
    err = 0.0
    for i in range(3):
        err += heading[i] * (target[i] - point[i])
    gain = foot_kp * err - foot_kd * vel
    for a in range(n.shape[0]):
        tau[acts[a]] += ((n[a] / dx_dn) * gain) / nn


@_jit
def _quat_of_euler(e):
    """euler_zyx_to_quat of one set of ZYX angles."""
    r, p, y = e[0] / 2, e[1] / 2, e[2] / 2
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    q = np.empty(4)
    q[0] = cr * cp * cy + sr * sp * sy
    q[1] = sr * cp * cy - cr * sp * sy
    q[2] = cr * sp * cy + sr * cp * sy
    q[3] = cr * cp * sy - sr * sp * cy
    return q


@_jit
def attitude_error(euler_des, euler):
    """rotation.attitude_error of one pair of ZYX angle sets."""
    a = _quat_of_euler(euler_des)
    b = _quat_of_euler(euler)
    b[1] = -b[1]
    b[2] = -b[2]
    b[3] = -b[3]
    e = np.empty(4)
    _mul_quat(a, b, e)
    out = np.empty(3)
    sign = -2.0 if e[0] < 0 else 2.0
    for i in range(3):
        out[i] = sign * e[1 + i]
    return out


@_jit
def tracking_wrench(mass, gravity, a_ref, p_ref, v_ref, euler_ref, w_ref, wd_ref, com, vcom,
                    euler, rot, angmom, inertia, kp_pos, kd_pos, kp_att, kd_att):
    """track_plan's desired wrench b = [force; torque] on the CoM (6,).

    m (a_ref + kp (p_ref - com) + kd (v_ref - vcom) - g), and I_w (wd_ref + kp e_att + kd
    (w_ref - I_w^-1 L)) with the world inertia I_w = R I R^T and the centroidal momentum L.
    """
    b = np.empty(6)
    for i in range(3):
        b[i] = mass * (a_ref[i] + kp_pos[i] * (p_ref[i] - com[i])
                       + kd_pos[i] * (v_ref[i] - vcom[i]) - gravity[i])
    e = attitude_error(euler_ref, euler)
    iw = _world_inertia(rot, inertia)
    w_eff = _solve3(iw, angmom)
    wd = np.empty(3)
    for i in range(3):
        wd[i] = wd_ref[i] + kp_att[i] * e[i] + kd_att[i] * (w_ref[i] - w_eff[i])
    for i in range(3):
        b[3 + i] = iw[i, 0] * wd[0] + iw[i, 1] * wd[1] + iw[i, 2] * wd[2]
    return b


@_jit
def _world_inertia(rot, inertia):
    """R I R^T (3 x 3), in loops."""
    ri = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            ri[i, j] = rot[i, 0] * inertia[0, j] + rot[i, 1] * inertia[1, j] \
                + rot[i, 2] * inertia[2, j]
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = ri[i, 0] * rot[j, 0] + ri[i, 1] * rot[j, 1] + ri[i, 2] * rot[j, 2]
    return out


@_jit
def _solve3(a, y):
    """The solution of a x = y (3 x 3), Gaussian elimination with partial pivoting."""
    m = a.copy()
    x = y.copy()
    for c in range(3):
        piv = c
        for r in range(c + 1, 3):
            if abs(m[r, c]) > abs(m[piv, c]):
                piv = r
        if piv != c:
            for k in range(3):
                m[c, k], m[piv, k] = m[piv, k], m[c, k]
            x[c], x[piv] = x[piv], x[c]
        for r in range(c + 1, 3):
            f = m[r, c] / m[c, c]
            for k in range(c, 3):
                m[r, k] -= f * m[c, k]
            x[r] -= f * x[c]
    for c in range(2, -1, -1):
        acc = x[c]
        for k in range(c + 1, 3):
            acc -= m[c, k] * x[k]
        x[c] = acc / m[c, c]
    return x


@_jit
def standing_wrench(mass, gravity, p_ref, com, vcom, euler_ref, euler, rot, omega, inertia,
                    kp_pos, kd_pos, kp_att, kd_att):
    """PointStance.balance's desired wrench b (6,): a PD on the CoM and the attitude.

    m (kp (p_ref - com) - kd vcom - g), and I_w (kp e_att - kd omega), I_w = R I R^T.
    """
    b = np.empty(6)
    for i in range(3):
        b[i] = mass * (kp_pos[i] * (p_ref[i] - com[i]) - kd_pos[i] * vcom[i] - gravity[i])
    e = attitude_error(euler_ref, euler)
    iw = _world_inertia(rot, inertia)
    wd = np.empty(3)
    for i in range(3):
        wd[i] = kp_att[i] * e[i] - kd_att[i] * omega[i]
    for i in range(3):
        b[3 + i] = iw[i, 0] * wd[0] + iw[i, 1] * wd[1] + iw[i, 2] * wd[2]
    return b


@_jit
def point_leg_torques(tau, jacs, forces, leg_dof, leg_of_dof, leg_act, bias, qvel, damping,
                      mass_matrix, qacc, down):
    """PointStance's leg torques: -J^T f + bias - damping qd (+ M qdd on a foot that is down).

    jacs: each foot's Jacobian (C x 3 x nv); leg_dof, leg_of_dof, leg_act: per leg joint its
    dof, its leg and its motor. tau (out) is zeroed first.
    """
    for i in range(tau.shape[0]):
        tau[i] = 0.0
    for k in range(leg_dof.shape[0]):
        dof = leg_dof[k]
        leg = leg_of_dof[k]
        jtf = 0.0
        for r in range(3):
            jtf += jacs[leg, r, dof] * forces[leg, r]
        t = -jtf + bias[dof] - damping * qvel[dof]
        if down[leg]:
            acc = 0.0
            for c in range(qacc.shape[0]):
                acc += mass_matrix[dof, c] * qacc[c]
            t = t + acc
        tau[leg_act[k]] = t


@_jit
def filter_acceleration(qacc, qvel, qvel_prev, dt, share, restart):
    """The low-passed finite difference of the velocities (zero on a restart); keeps qvel."""
    for i in range(qacc.shape[0]):
        if restart:
            qacc[i] = 0.0
        else:
            qacc[i] += share * ((qvel[i] - qvel_prev[i]) / dt - qacc[i])
        qvel_prev[i] = qvel[i]


@_jit
def contact_forces(model, data, out, geom, frame, floor, which, f6):
    """ContactForce array's numbers: each wheel's or foot's floor contacts, world frame.

    model, data: addresses; geom (ncon x 2), frame (ncon x 9): the contacts' geoms and
    frames; which: contact index per geom (-1: none). out (C x 3) is zeroed first.
    """
    for k in range(out.shape[0]):
        for a in range(3):
            out[k, a] = 0.0
    for i in range(geom.shape[0]):
        g1, g2 = geom[i, 0], geom[i, 1]
        if g1 == floor:
            k, sign = which[g2], 1.0
        elif g2 == floor:   # the force is on geom2 from geom1: on the wheel, opposite
            k, sign = which[g1], -1.0
        else:
            continue
        if k < 0:
            continue
        mj_contactForce(model, data, i, f6.ctypes.data)
        f0, f1, f2 = f6[0], f6[1], f6[2]
        # frame.reshape(3, 3).T @ f, component by component in matmul's order
        out[k, 0] += sign * (frame[i, 0] * f0 + frame[i, 3] * f1 + frame[i, 6] * f2)
        out[k, 1] += sign * (frame[i, 1] * f0 + frame[i, 4] * f1 + frame[i, 7] * f2)
        out[k, 2] += sign * (frame[i, 2] * f0 + frame[i, 5] * f1 + frame[i, 8] * f2)


@_jit
def point_observe(model, data, qpos, qvel, s_qpos, s_qvel, bias, qfrc_passive, mass_matrix,
                  subtree_com, subtree_linvel, com, vcom):
    """PointStance's model at the measured state: kinematics, bias less passive forces, M.

    model, data: addresses of the controller's model and data; qpos, qvel, qfrc_passive,
    subtree_com, subtree_linvel (the base's rows): that data's arrays. bias (nv,),
    mass_matrix (nv x nv), com and vcom (the base subtree's) are filled.
    """
    for i in range(qpos.shape[0]):
        qpos[i] = s_qpos[i]
    for i in range(qvel.shape[0]):
        qvel[i] = s_qvel[i]
    mj_kinematics(model, data)
    mj_comPos(model, data)
    mj_crb(model, data)
    mj_comVel(model, data)
    mj_rne(model, data, 0, bias.ctypes.data)
    mj_passive(model, data)
    for i in range(bias.shape[0]):
        bias[i] -= qfrc_passive[i]
    mj_fullM(model, data, mass_matrix.ctypes.data)
    mj_subtreeVel(model, data)
    for a in range(3):
        com[a] = subtree_com[a]
        vcom[a] = subtree_linvel[a]


@_jit
def point_leg_torques_at(model, data, tau, jacs, points, geom_xpos, geoms, drop, bodies,
                         forces, leg_dof, leg_of_dof, leg_act, bias, qvel, damping,
                         mass_matrix, qacc, down):
    """point_leg_torques with each foot's point (sphere centre less radius) and Jacobian.

    model, data: addresses of the controller's model and data (its geom_xpos); points
    (C x 3) and jacs (C x 3 x nv) are filled.
    """
    for i in range(geoms.shape[0]):
        for a in range(3):
            points[i, a] = geom_xpos[geoms[i], a] - drop[i, a]
        mj_jac(model, data, jacs[i].ctypes.data, 0, points[i].ctypes.data, bodies[i])
    point_leg_torques(tau, jacs, forces, leg_dof, leg_of_dof, leg_act, bias, qvel, damping,
                      mass_matrix, qacc, down)


@_jit
def qp_problem(amat, r, w, plan_hessian, b, f_plan, w_plan, moment_rows, moment_cols,
               moment_of, moment_sign, a_dense, rolling_rows, rolling_cols, cos_psi, sin_psi):
    """qp_matrices, and the rolling rows of a_dense set to the heading (cos, sin)."""
    for i in range(rolling_rows.shape[0]):
        a_dense[rolling_rows[i], rolling_cols[i]] = cos_psi
        a_dense[rolling_rows[i], rolling_cols[i] + 1] = sin_psi
    return qp_matrices(amat, r, w, plan_hessian, b, f_plan, w_plan, moment_rows, moment_cols,
                       moment_of, moment_sign)


@_jit
def estimate_state(model, data, out, qpos, qvel, com, vcom, angmom, xmat, z, sigma,
                   joint_qpos, joint_dof):
    """mj_subtreeVel, the noise z scaled by sigma, `estimate` into out (model, data: addresses)."""
    mj_subtreeVel(model, data)
    for i in range(z.shape[0]):
        z[i] *= sigma[i]
    estimate_into(out, qpos, qvel, com, vcom, angmom, xmat, z, joint_qpos, joint_dof)


@_jit
def stand_residuals(model, data, qpos, seed, leg_qpos, x, quat, height, nominal, geoms, drop,
                    base_body, subtree_com, geom_xpos, out):
    """Kinematics._residual at x (row 0) and at x + 1e-6 e_i (row 1 + i), in `out`.

    model, data: addresses (qpos, subtree_com, geom_xpos: that data's arrays); x = [base
    height, leg joints]; quat: the base's (cos(pitch/2), 0, sin(pitch/2), 0).
    """
    n = x.shape[0]
    xi = np.empty(n)
    for row in range(n + 1):
        for j in range(n):
            xi[j] = x[j]
        if row > 0:
            xi[row - 1] += 1e-6
        for j in range(qpos.shape[0]):
            qpos[j] = seed[j]
        qpos[0] = 0.0
        qpos[1] = 0.0
        qpos[2] = xi[0]
        for j in range(4):
            qpos[3 + j] = quat[j]
        for j in range(leg_qpos.shape[0]):
            qpos[leg_qpos[j]] = xi[1 + j]
        mj_kinematics(model, data)
        mj_comPos(model, data)
        c0, c1, c2 = subtree_com[base_body, 0], subtree_com[base_body, 1], \
            subtree_com[base_body, 2]
        out[row, 0] = c2 - height
        for k in range(geoms.shape[0]):
            g = geoms[k]
            out[row, 1 + 3 * k] = (geom_xpos[g, 0] - drop[k, 0]) - c0 - nominal[k, 0]
            out[row, 2 + 3 * k] = (geom_xpos[g, 1] - drop[k, 1]) - c1 - nominal[k, 1]
            out[row, 3 + 3 * k] = geom_xpos[g, 2] - drop[k, 2]


@_jit
def wheel_contact_torques(model, data, tau, jacp, jc, points, forces, xpos, bodies, cols,
                          acts, n_cols, qvel, com, mid, ref_p, foot_relative, yaw, pitch,
                          ref_pitch,
                          omega, rot, ref_w, foot_pitch_kp, foot_pitch_kd, foot_pitch_max,
                          foot_kp, foot_kd, hips, hip_kp, hip_kd, target, general):
    """WheelStance.contact_torques's numbers (model, data: addresses; xpos, qvel: its arrays).

    -J^T f and the rolling term per leg (rolling_leg; its joints and motors: the first
    n_cols of its row of cols, acts) on the legs' Jacobians (filled into jacp, jc:
    C x 3 x nv), the wheel target (filled) and the hips' pitch term. A leg whose
    in-plane Jacobian is not 2 x 3 of rank 2 is flagged in `general` for the caller's general
    null space; then the hips' term is left to the caller too. Returns (the hips' term,
    whether any leg is flagged).
    """
    heading = np.empty(3)
    heading[0] = math.cos(yaw)
    heading[1] = math.sin(yaw)
    heading[2] = 0.0
    mx, my, mz = mid[0], mid[1], mid[2]
    if foot_relative:
        mx = com[0] + (mid[0] - ref_p[0])
        my = com[1] + (mid[1] - ref_p[1])
        mz = com[2] + (mid[2] - ref_p[2])
    ref_pitch_rate = ref_w[0] * rot[0, 1] + ref_w[1] * rot[1, 1] + ref_w[2] * rot[2, 1]
    pitch_rate = omega[0] * rot[0, 1] + omega[1] * rot[1, 1] + omega[2] * rot[2, 1]
    lean = foot_pitch_kp * (pitch - ref_pitch) + foot_pitch_kd * (pitch_rate - ref_pitch_rate)
    lean = min(foot_pitch_max, max(-foot_pitch_max, lean))
    target[0] = mx + lean * heading[0]
    target[1] = my + lean * heading[1]
    target[2] = mz + lean * heading[2]
    rows_xz = abs(heading[0]) > 0.7
    for i in range(tau.shape[0]):
        tau[i] = 0.0
    any_general = False
    for i in range(bodies.shape[0]):
        mj_jac(model, data, jacp[i].ctypes.data, 0, points[i].ctypes.data, bodies[i])
        mj_jac(model, data, jc[i].ctypes.data, 0, xpos[bodies[i]].ctypes.data, bodies[i])
        nc = n_cols[i]
        general[i] = not rolling_leg(tau, jacp[i], jc[i], cols[i, :nc], acts[i, :nc],
                                     forces[i], heading, target, points[i], qvel, foot_kp,
                                     foot_kd, rows_xz)
        any_general = any_general or general[i]
    hip = hip_kp * (pitch - ref_pitch) + hip_kd * (pitch_rate - ref_pitch_rate)
    if not any_general:
        for h in hips:
            tau[h] += hip
    return hip, any_general


@_jit
def wheel_flight(tau, target, qpos, qvel, leg_act, leg_qpos, leg_dof, leg_kp, leg_kd, pitch,
                 ref_pitch, omega, rot, ref_w, yaw, vcom, wheel_dof, wheel_act, radius,
                 wheel_speed_kd, wheel_pitch_kp, wheel_pitch_kd, wheel_torque):
    """WheelStance.flight's torques (tau, filled): leg PD to target, wheels spun and pitching."""
    for i in range(tau.shape[0]):
        tau[i] = 0.0
    for i in range(leg_act.shape[0]):
        tau[leg_act[i]] = -leg_kp * (qpos[leg_qpos[i]] - target[i]) - leg_kd * qvel[leg_dof[i]]
    pitch_rate = omega[0] * rot[0, 1] + omega[1] * rot[1, 1] + omega[2] * rot[2, 1]
    ref_rate = ref_w[0] * rot[0, 1] + ref_w[1] * rot[1, 1] + ref_w[2] * rot[2, 1]
    attitude = wheel_pitch_kp * (pitch - ref_pitch) + wheel_pitch_kd * (pitch_rate - ref_rate)
    forward = math.cos(yaw) * vcom[0] + math.sin(yaw) * vcom[1] + 0.0 * vcom[2]
    for k in range(wheel_act.shape[0]):
        w_target = forward / radius[k]
        spin = wheel_speed_kd * (w_target - (qvel[wheel_dof[k]] + pitch_rate))
        tau[wheel_act[k]] = min(wheel_torque, max(-wheel_torque, spin + attitude))


@_jit
def leg_poses(model, data, qpos, seed, leg_qpos, xs, base_body, subtree_com, geom_xpos,
              geoms, drop, coms, points):
    """Kinematics._pose(x, 0, 0) for each row x of xs: CoM and contact points, filled.

    model, data: addresses (qpos, subtree_com, geom_xpos: that data's arrays).
    """
    for row in range(xs.shape[0]):
        for j in range(qpos.shape[0]):
            qpos[j] = seed[j]
        qpos[0] = 0.0
        qpos[1] = 0.0
        qpos[2] = 0.0
        qpos[3] = 1.0   # (cos 0, 0, sin 0, 0)
        qpos[4] = 0.0
        qpos[5] = 0.0
        qpos[6] = 0.0
        for j in range(leg_qpos.shape[0]):
            qpos[leg_qpos[j]] = xs[row, j]
        mj_kinematics(model, data)
        mj_comPos(model, data)
        for a in range(3):
            coms[row, a] = subtree_com[base_body, a]
        for k in range(geoms.shape[0]):
            for a in range(3):
                points[row, k, a] = geom_xpos[geoms[k], a] - drop[k, a]


@_jit
def unconstrained_qp(p, q, a, lo, up, x):
    """The unconstrained minimiser x = -P^-1 q (Cholesky): whether it meets lo <= A x <= up.

    A strictly convex QP whose unconstrained minimiser is feasible has it as its solution:
    then no active-set solve is needed. False (x undefined) where it is not, or P is not
    positive definite to working precision.
    """
    n = q.shape[0]
    chol = np.zeros((n, n))
    for j in range(n):
        s = p[j, j]
        for k in range(j):
            s -= chol[j, k] * chol[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        chol[j, j] = d
        for i in range(j + 1, n):
            s = p[i, j]
            for k in range(j):
                s -= chol[i, k] * chol[j, k]
            chol[i, j] = s / d
    for i in range(n):   # L y = -q
        s = -q[i]
        for k in range(i):
            s -= chol[i, k] * x[k]
        x[i] = s / chol[i, i]
    for i in range(n - 1, -1, -1):   # L^T x = y
        s = x[i]
        for k in range(i + 1, n):
            s -= chol[k, i] * x[k]
        x[i] = s / chol[i, i]
    for r in range(a.shape[0]):
        v = 0.0
        for j in range(n):
            v += a[r, j] * x[j]
        if not (lo[r] <= v <= up[r]):
            return False
    return True


@_jit
def _contact_points(points, geom_xpos, geoms, drop):
    """RobotModel.contact_points into points: each sphere's centre less its radius."""
    for k in range(geoms.shape[0]):
        for a in range(3):
            points[k, a] = geom_xpos[geoms[k], a] - drop[k, a]


@_jit
def _force_qp(b, com, points, f_plan, amat, w, plan_hessian, w_plan, moment_rows, moment_cols,
              moment_of, moment_sign, a_dense, rolling_rows, rolling_cols, cos_psi, sin_psi,
              lo, up, p, q, x, shortcut):
    r = np.empty(points.shape)
    for k in range(points.shape[0]):
        for a in range(3):
            r[k, a] = points[k, a] - com[a]
    for i in range(rolling_rows.shape[0]):
        a_dense[rolling_rows[i], rolling_cols[i]] = cos_psi
        a_dense[rolling_rows[i], rolling_cols[i] + 1] = sin_psi
    qp_matrices_into(p, q, amat, r, w, plan_hessian, b, f_plan, w_plan, moment_rows,
                     moment_cols, moment_of, moment_sign)
    return shortcut and unconstrained_qp(p, q, a_dense, lo, up, x)


@_jit
def standing_force_qp(mass, gravity, x_ref, height, pitch_ref, yaw_ref, com, vcom, euler, rot,
                      omega, inertia, kp_pos, kd_pos, kp_att, kd_att, geom_xpos, geoms, drop,
                      points, f_plan, amat, w, plan_hessian, w_plan, moment_rows, moment_cols,
                      moment_of, moment_sign, a_dense, rolling_rows, rolling_cols, cos_psi,
                      sin_psi, lo, up, p, q, x, shortcut):
    """PointStance.balance's force QP: whether x is the solution (P, q filled).

    The contact points (filled), the CoM at x_ref and `height` above their mean,
    standing_wrench, the QP's P and q (qp_problem), and unconstrained_qp into x where
    `shortcut`.
    """
    _contact_points(points, geom_xpos, geoms, drop)
    n = points.shape[0]
    z = 0.0
    for k in range(n):
        z += points[k, 2]
    p_ref = np.empty(3)
    p_ref[0] = x_ref[0]
    p_ref[1] = x_ref[1]
    p_ref[2] = z / n + height
    euler_ref = np.empty(3)
    euler_ref[0] = 0.0
    euler_ref[1] = pitch_ref
    euler_ref[2] = yaw_ref
    b = standing_wrench(mass, gravity, p_ref, com, vcom, euler_ref, euler, rot, omega, inertia,
                        kp_pos, kd_pos, kp_att, kd_att)
    return _force_qp(b, com, points, f_plan, amat, w, plan_hessian, w_plan, moment_rows,
                     moment_cols, moment_of, moment_sign, a_dense, rolling_rows, rolling_cols,
                     cos_psi, sin_psi, lo, up, p, q, x, shortcut)


@_jit
def tracking_force_qp(mass, gravity, a_ref, p_ref, v_ref, euler_ref, w_ref, wd_ref, com, vcom,
                      euler, rot, angmom, inertia, kp_pos, kd_pos, kp_att, kd_att, geom_xpos,
                      geoms, drop, points, f_plan, amat, w, plan_hessian, w_plan, moment_rows,
                      moment_cols, moment_of, moment_sign, a_dense, rolling_rows, rolling_cols,
                      cos_psi, sin_psi, lo, up, p, q, x, shortcut):
    """track_plan's force QP: the contact points (filled), tracking_wrench, as standing's."""
    _contact_points(points, geom_xpos, geoms, drop)
    b = tracking_wrench(mass, gravity, a_ref, p_ref, v_ref, euler_ref, w_ref, wd_ref, com, vcom,
                        euler, rot, angmom, inertia, kp_pos, kd_pos, kp_att, kd_att)
    return _force_qp(b, com, points, f_plan, amat, w, plan_hessian, w_plan, moment_rows,
                     moment_cols, moment_of, moment_sign, a_dense, rolling_rows, rolling_cols,
                     cos_psi, sin_psi, lo, up, p, q, x, shortcut)


@_jit
def interpolate(out, s0, s1, a):
    """The interpolation (1 - a) s0 + a s1, into out."""
    for i in range(out.shape[0]):
        out[i] = (1 - a) * s0[i] + a * s1[i]


@_jit
def point_sense(model, data, geom, frame, floor, which, f6, forces, down, qacc, qvel,
                qvel_prev, dt, share, restart):
    """PointStance's feet on the ground (down) and its filtered acceleration, per tick.

    contact_forces (into forces) gives the feet on the ground; filter_acceleration the rest.
    """
    contact_forces(model, data, forces, geom, frame, floor, which, f6)
    for k in range(down.shape[0]):
        down[k] = forces[k, 2] > 0.0
    filter_acceleration(qacc, qvel, qvel_prev, dt, share, restart)


@_jit
def swing_torques(tau, q_takeoff, q_touchdown, q_lift, blend, lift, qpos, qvel, leg_qpos,
                  leg_dof, leg_act, kp, kd):
    """PointStance.flight's torques (tau, filled): the flight PD towards the swing's posture.

    q_des = q_takeoff + blend (q_touchdown - q_takeoff), plus lift q_lift where `lift` is
    finite (in the swing; nan after it).
    """
    for i in range(tau.shape[0]):
        tau[i] = 0.0
    for i in range(leg_act.shape[0]):
        q_des = q_takeoff[i] + blend * (q_touchdown[i] - q_takeoff[i])
        if math.isfinite(lift):
            q_des = q_des + lift * q_lift[i]
        tau[leg_act[i]] = kp * (q_des - qpos[leg_qpos[i]]) - kd * qvel[leg_dof[i]]


@_jit
def base_contact(geom, floor, is_base):
    """Whether a contact (geom: ncon x 2) pairs the floor with a geom flagged in is_base."""
    for i in range(geom.shape[0]):
        a, b = geom[i, 0], geom[i, 1]
        if (a == floor and is_base[b]) or (b == floor and is_base[a]):
            return True
    return False


@_jit
def reference_qpos(q, seed, yaw, pitch, com_xy, base_z, q_legs, leg_qpos):
    """WheelStance's reference posture, into q.

    The seed, the base placing the stand's CoM at the origin, turned by yaw and pitched, and
    the stand's legs.
    """
    for i in range(q.shape[0]):
        q[i] = seed[i]
    cy, sy = math.cos(yaw), math.sin(yaw)
    c0, c1 = com_xy[0], com_xy[1]
    q[0] = 0.0 - (cy * c0 - sy * c1)
    q[1] = 0.0 - (sy * c0 + cy * c1)
    q[2] = base_z - 0.0005
    # (cos yaw/2, 0, 0, sin yaw/2) * (cos pitch/2, 0, sin pitch/2, 0), as mju_mulQuat
    a0, a3 = math.cos(yaw / 2), math.sin(yaw / 2)
    b0, b2 = math.cos(pitch / 2), math.sin(pitch / 2)
    q[3] = a0 * b0
    q[4] = -(a3 * b2)
    q[5] = a0 * b2
    q[6] = a3 * b0
    for i in range(leg_qpos.shape[0]):
        q[leg_qpos[i]] = q_legs[i]


@_jit
def stand_newton(model, data, qpos, seed, leg_qpos, x, quat, height, nominal, geoms, drop,
                 base_body, subtree_com, geom_xpos, lo, hi, limited):
    """Kinematics._solve_stand in one call: Gauss-Newton on stand_residuals (x updated)."""
    n = x.shape[0]
    out = np.empty((n + 1, 1 + 3 * geoms.shape[0]))
    for _ in range(60):
        stand_residuals(model, data, qpos, seed, leg_qpos, x, quat, height, nominal, geoms,
                        drop, base_body, subtree_com, geom_xpos, out)
        res = out[0].copy()
        jac = np.empty((out.shape[1], n))
        for i in range(n):
            for r in range(out.shape[1]):
                jac[r, i] = (out[1 + i, r] - res[r]) / 1e-6
        step = np.linalg.lstsq(jac, -res, rcond=1e-8)[0]
        big = 0.0
        for i in range(n):
            x[i] = x[i] + min(max(step[i], -0.3), 0.3)
            big = max(big, abs(step[i]))
        for j in range(n - 1):
            if limited[j]:
                x[1 + j] = min(max(x[1 + j], lo[j]), hi[j])
        if big < 1e-10:
            break


@_jit
def feet_newton(model, data, qpos, seed, leg_qpos, x, offsets, spans, base_body, subtree_com,
                geom_xpos, geoms, drop, lo, hi, limited, iterations):
    """Kinematics._solve_feet in one call: per-leg least squares on leg_poses (x updated)."""
    n = x.shape[0]
    c = geoms.shape[0]
    xs = np.empty((n + 1, n))
    coms = np.empty((n + 1, 3))
    points = np.empty((n + 1, c, 3))
    res = np.empty((c, 3))
    step = np.empty(n)
    for _ in range(iterations):
        for r in range(n + 1):
            for j in range(n):
                xs[r, j] = x[j]
        for j in range(n):
            xs[1 + j, j] += 1e-6
        leg_poses(model, data, qpos, seed, leg_qpos, xs, base_body, subtree_com, geom_xpos,
                  geoms, drop, coms, points)
        big = 0.0
        for k in range(c):
            for a in range(3):
                res[k, a] = points[0, k, a] - coms[0, a] - offsets[k, a]
                big = max(big, abs(res[k, a]))
        if big < 1e-6:
            break
        for i in range(c):
            m = spans[i + 1] - spans[i]
            jac = np.empty((3, m))
            for col in range(m):
                j = spans[i] + col
                for a in range(3):
                    jac[a, col] = ((points[1 + j, i, a] - coms[1 + j, a])
                                   - (points[0, i, a] - coms[0, a])) / 1e-6
            rhs = np.empty(3)
            for a in range(3):
                rhs[a] = -res[i, a]
            sol = np.linalg.lstsq(jac, rhs, rcond=1e-6)[0]
            for col in range(m):
                step[spans[i] + col] = sol[col]
        for j in range(n):
            x[j] = x[j] + min(max(step[j], -0.3), 0.3)
            if limited[j]:
                x[j] = min(max(x[j], lo[j]), hi[j])


@_jit
def point_sense_observe(model, data, geom, frame, floor, which, f6, forces, down, qacc, qvel,
                        qvel_prev, dt, share, restart, c_model, c_data, c_qpos, c_qvel, s_qpos,
                        bias, qfrc_passive, mass_matrix, subtree_com, subtree_linvel, com,
                        vcom):
    """point_sense, then point_observe on the controller's model (c_model, c_data)."""
    point_observe(c_model, c_data, c_qpos, c_qvel, s_qpos, qvel, bias, qfrc_passive,
                  mass_matrix, subtree_com, subtree_linvel, com, vcom)
    point_sense(model, data, geom, frame, floor, which, f6, forces, down, qacc, qvel,
                qvel_prev, dt, share, restart)
