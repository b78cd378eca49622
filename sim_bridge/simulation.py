"""The simulated robot and its controller: a state machine driven at the control rate.

STANDING (LQR balance on the wheels, legs hold height and roll) -> ARMED (a plan is loaded)
-> PUSH (contact-force QP tracking the plan, every tick) -> FLIGHT (legs to the landing
posture) -> LANDING (touchdown, leg impedance, balance) -> STANDING; FALLEN on excess tilt or
base contact, left only by `reset()`.

`Simulation` is what a ROS node or the headless runner drives: `step()`, `step_for(s)`,
`arm(plan)`, `trigger()`, `set_stand_height(h)`, `reset()`, `mode`, state accessors, and the
`results` queue / `on_result` callback that yield one result dict per completed jump.
"""

import collections
import enum
import time

import mujoco
import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp

from sim_bridge.config import load_sim_config
from sim_bridge.model import JOINT_NAMES, Perturbation, RobotModel
from sim_bridge.plan_gate import PlanGate
from srb_jump_planner.robot import robot_from_dict

GRAVITY = np.array([0.0, 0.0, -9.81])


class Mode(str, enum.Enum):
    """Controller state."""

    STANDING = "STANDING"
    ARMED = "ARMED"
    PUSH = "PUSH"
    FLIGHT = "FLIGHT"
    LANDING = "LANDING"
    FALLEN = "FALLEN"


def quat_to_euler_zyx(q):
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(min(1.0, max(-1.0, 2 * (w * y - z * x))))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def euler_zyx_to_quat(e):
    """Unit quaternion (w, x, y, z) of ZYX Euler angles (roll, pitch, yaw)."""
    cr, sr = np.cos(e[0] / 2), np.sin(e[0] / 2)
    cp, sp_ = np.cos(e[1] / 2), np.sin(e[1] / 2)
    cy, sy = np.cos(e[2] / 2), np.sin(e[2] / 2)
    return np.array([cr * cp * cy + sr * sp_ * sy, sr * cp * cy - cr * sp_ * sy,
                     cr * sp_ * cy + sr * cp * sy, cr * cp * sy - sr * sp_ * cy])


def _rz(psi):
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


class ForceQP:
    """Contact-force QP, built once and re-parameterised every tick.

    min |A f - b|^2_W + w_plan |f - f_plan|^2 over the C contact forces f (world frame),
    s.t. friction pyramid |f_x|, |f_y| <= mu f_z, f_min <= f_z <= f_max (0 in swing), and the
    force along each wheel's rolling direction bounded by wheel torque / radius.
    """

    def __init__(self, n_contacts, mu, f_max, f_wheel, w_force, w_torque, w_plan):
        self.c = n_contacts
        self.mu, self.f_max, self.f_wheel = mu, f_max, f_wheel
        self.w = np.array([w_force] * 3 + [w_torque] * 3)
        self.w_plan = w_plan
        nv = 3 * n_contacts
        rows = []
        for i in range(n_contacts):
            o = 3 * i
            for axis in (0, 1):
                for sign in (1.0, -1.0):
                    r = np.zeros(nv)
                    r[o + axis] = sign
                    r[o + 2] = -mu
                    rows.append(r)
            r = np.zeros(nv)
            r[o + 2] = 1.0
            rows.append(r)
            r = np.zeros(nv)
            r[o:o + 2] = 1.0  # rolling direction (cos psi, sin psi, 0), set per tick
            rows.append(r)
        self.a_dense = np.array(rows)
        self.a_mat = sp.csc_matrix(self.a_dense)
        self.roll_rows = [6 * i + 5 for i in range(n_contacts)]
        p0 = sp.csc_matrix(np.triu(np.ones((nv, nv))))
        self.p_triu_idx = np.triu_indices(nv)
        # CSC order of the upper triangle: column-major.
        cols, rws = [], []
        for j in range(nv):
            for i in range(j + 1):
                rws.append(i)
                cols.append(j)
        self.p_order = (np.array(rws), np.array(cols))
        # CSC order of A's non-zeros.
        a_coo = self.a_mat.tocoo()
        order = np.lexsort((a_coo.row, a_coo.col))
        self.a_order = (a_coo.row[order], a_coo.col[order])
        self.l = np.full(len(rows), -np.inf)
        self.u = np.zeros(len(rows))
        self.solver = osqp.OSQP()
        self.solver.setup(P=p0, q=np.zeros(nv), A=self.a_mat, l=self.l, u=self.u,
                          verbose=False, eps_abs=1e-5, eps_rel=1e-5, polishing=False,
                          warm_starting=True, max_iter=400, adaptive_rho=True)
        self.last_us = 0.0
        self.last_status = ""

    def solve(self, r_list, b, f_plan, in_contact, psi, f_min):
        """Forces (C x 3) that best produce the wrench b = [force; torque about the CoM]."""
        nv = 3 * self.c
        amat = np.zeros((6, nv))
        for i, r in enumerate(r_list):
            amat[0:3, 3 * i:3 * i + 3] = np.eye(3)
            amat[3:6, 3 * i:3 * i + 3] = _skew(r)
        aw = amat.T * self.w
        p = 2.0 * (aw @ amat + self.w_plan * np.eye(nv))
        q = -2.0 * (aw @ b + self.w_plan * f_plan.reshape(-1))
        c, s = np.cos(psi), np.sin(psi)
        for i, row in enumerate(self.roll_rows):
            self.a_dense[row, 3 * i:3 * i + 2] = [c, s]
        lo, up = self.l, self.u
        for i in range(self.c):
            o = 6 * i
            lo[o:o + 4] = -np.inf
            up[o:o + 4] = 0.0
            if in_contact[i]:
                lo[o + 4], up[o + 4] = f_min, self.f_max
                lo[o + 5], up[o + 5] = -self.f_wheel, self.f_wheel
            else:
                lo[o + 4] = up[o + 4] = 0.0
                lo[o + 5] = up[o + 5] = 0.0
        t0 = time.perf_counter()
        self.solver.update(Px=p[self.p_order], q=q,
                           Ax=self.a_dense[self.a_order], l=lo, u=up)
        res = self.solver.solve(raise_error=False)
        self.last_us = (time.perf_counter() - t0) * 1e6
        self.last_status = res.info.status
        x = res.x
        if x is None or not np.all(np.isfinite(x)):
            x = f_plan.reshape(-1)
        return np.asarray(x).reshape(self.c, 3)


class Simulation:
    """MuJoCo wheel biped with its jump controller; see the module docstring."""

    def __init__(self, stand_height=None, perturb=None, config=None, robot="wheel_biped"):
        if isinstance(perturb, str):
            perturb = Perturbation.parse(perturb)
        self.perturb = perturb or Perturbation()
        self.cfg = config if isinstance(config, dict) else load_sim_config(config)
        self.rm = RobotModel(self.perturb, robot=robot)
        self.model, self.data = self.rm.model, self.rm.data
        self.robot = self.rm.robot
        rng = self.robot["stand_height"]
        self.height_range = (float(rng["min"]), float(rng["max"]))
        self.default_height = float(rng["default"]) if stand_height is None else stand_height
        self.ctrl_mass = float(self.robot["mass"])  # what the controller believes
        self.ctrl_inertia = np.asarray(self.robot["inertia"], dtype=float)
        self.joint_names = list(JOINT_NAMES)
        self.contact_names = [c["name"] for c in self.robot["contacts"]]
        self.n_sub = max(1, int(round(self.cfg["control_dt"] / self.model.opt.timestep)))
        self.control_rate_hz = 1.0 / (self.n_sub * self.model.opt.timestep)
        pc = self.cfg["push"]
        self.qp = ForceQP(2, float(self.robot["friction"]), float(self.robot["max_normal_force"]),
                          float(self.robot["wheel_torque_limit"]) / self.rm.wheel_radius,
                          pc["w_force"], pc["w_torque"], pc["w_plan"])
        self._gain_cache = {}
        self._ref_cache = (None, None, None, None)
        self._wheel_qpos = self.rm.joint_qpos[[2, 5]]
        self._jacp = np.zeros((3, self.model.nv))
        self.results = collections.deque()
        self.last_plan = None
        self.on_result = None
        self.log_enabled = True
        self.rng = np.random.default_rng(self.perturb.seed)
        self.reset(self.default_height)

    # ------------------------------------------------------------------------ public API
    def reset(self, stand_height=None):
        """Put the robot back standing at rest at the origin (mode STANDING, plan disarmed)."""
        h = self.stand_height if stand_height is None and hasattr(self, "stand_height") \
            else (self.default_height if stand_height is None else stand_height)
        self._check_height(h)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.rm.stand_qpos(h, pitch=self.perturb.tilt)
        mujoco.mj_forward(self.model, self.data)
        self.stand_height = h
        self.height_cmd = h
        self.x_ref = np.zeros(2)
        self.yaw_ref = 0.0
        self.mode = Mode.STANDING
        self.plan = None
        self.jump = None
        self.fall_reason = ""
        self.tau = np.zeros(6)
        self.qp_times = []
        self._settle_count = 0
        self._weigh_ticks = self._weight_samples = 0
        self._weight = 0.0
        self._estimate()

    def set_stand_height(self, h):
        """Command a new stand height [m] (within the robot's range); reached at a rate limit."""
        self._check_height(h)
        self.stand_height = float(h)

    @property
    def gate(self):
        """The plan gate for this robot and this simulation's gravity (built on first use)."""
        gate = self.__dict__.get("_gate")
        if gate is None:
            gate = self._gate = PlanGate(robot_from_dict(self.robot),
                                         self.model.opt.gravity.copy(), self.cfg["plan_gate"])
        return gate

    def arm(self, plan):
        """Load a plan for the next trigger; ValueError names what is wrong with it.

        The plan gate checks it first (`sim_bridge.plan_gate`): a refused plan raises
        `PlanRejected` and changes nothing (the robot keeps balancing, a plan armed before
        stays armed).
        """
        data = self.gate.check(plan)
        if self.mode in (Mode.PUSH, Mode.FLIGHT, Mode.LANDING):
            raise ValueError(f"arm: cannot arm while in {self.mode.value}")
        if self.mode == Mode.FALLEN:
            raise ValueError("arm: the robot has fallen; reset first")
        self.plan = data
        self.last_plan = data  # kept after the jump, so that a driver can re-arm it
        self.set_stand_height(data.stand_height)
        self.mode = Mode.ARMED
        return data

    def disarm(self):
        """Forget the armed plan."""
        if self.mode == Mode.ARMED:
            self.mode = Mode.STANDING
        self.plan = None

    def trigger(self):
        """Start the armed jump now; returns False (nothing happens) unless ARMED."""
        if self.mode != Mode.ARMED or self.plan is None:
            return False
        s = self.meas
        plan = self.plan
        yaw0 = s["euler"][2]
        g = float(np.linalg.norm(plan.gravity))
        # The weighed mass once the stance has been measured for a while (0.2 s), else the model's.
        mass = self._weight / g if self._weight_samples >= 20 else self.ctrl_mass
        self.jump = {
            "mass": mass,
            "plan": plan, "t0": self.time, "yaw0": yaw0, "rz": _rz(yaw0),
            "origin": np.array([s["com"][0], s["com"][1], s["com"][2] - plan.position[0, 2]]),
            "t_push_end": plan.phase_time("push", "t_end"),
            "t_td_plan": plan.phase_time("landing", "t_start"),
            "start_com": self.truth["com"].copy(), "log": [], "touchdown": None, "liftoff": None,
            "max_z": self.truth["com"][2], "max_pitch": 0.0, "max_roll": 0.0, "err2": [],
            "settle_time": None, "wall0": time.perf_counter(), "qp_us": [],
        }
        # The plan's flight is the parabola through its knots (semi-implicit Euler), which
        # leaves the last push knot slower by g dt/2 than the end-of-interval velocity that
        # continuous physics reaches under the same force. Releasing the push early by tau,
        # with (F_z/m) tau = g dt/2, lifts off onto that parabola.
        k_last = plan.knot_index(self.jump["t_push_end"] - 0.5 * plan.dt)
        a_push = float(plan.forces[k_last, :, 2].sum()) / plan.mass
        if a_push > 0:
            tau = min(0.5 * plan.dt, 0.5 * plan.dt * float(np.linalg.norm(plan.gravity)) / a_push)
            self.jump["t_push_end"] -= tau
        # Landing posture: the plan's CoM height at touchdown (legs long, little motion in
        # flight, so the base keeps its attitude), plus the configured extension.
        z_td = plan.knot_state(self.jump["t_td_plan"])[0][2]
        self.jump["h_land"] = float(np.clip(z_td + self.cfg["flight"]["landing_extension"],
                                            self.height_range[0], 0.28))
        self.mode = Mode.PUSH
        return True

    @property
    def time(self):
        """Simulation time [s]."""
        return float(self.data.time)

    def step(self):
        """One control tick: estimate, control, then physics for control_dt."""
        self._estimate()
        self._control()
        self.data.ctrl[self.rm.act] = self.tau
        for _ in range(self.n_sub):
            mujoco.mj_step(self.model, self.data)

    def step_for(self, seconds):
        """Advance `seconds` of simulated time."""
        n = int(round(seconds * self.control_rate_hz))
        for _ in range(n):
            self.step()

    def base_pose(self):
        """Base position (world, m) and orientation quaternion (w, x, y, z)."""
        return self.data.qpos[0:3].copy(), self.data.qpos[3:7].copy()

    def base_twist(self):
        """Base linear velocity (world) and angular velocity (world) [m/s, rad/s]."""
        rot = self.data.xmat[self.rm.base_body].reshape(3, 3)
        return self.data.qvel[0:3].copy(), rot @ self.data.qvel[3:6]

    def com_state(self):
        """Whole-robot CoM position and velocity (world)."""
        return self.meas["com"].copy(), self.meas["vcom"].copy()

    def euler(self):
        """Base ZYX Euler angles (roll, pitch, yaw) [rad]."""
        return quat_to_euler_zyx(self.data.qpos[3:7])

    def joint_positions(self):
        """Joint positions in `joint_names` order [rad]."""
        return self.data.qpos[self.rm.joint_qpos].copy()

    def joint_velocities(self):
        """Joint velocities in `joint_names` order [rad/s]."""
        return self.data.qvel[self.rm.joint_dof].copy()

    def joint_efforts(self):
        """Applied joint torques in `joint_names` order [N m]."""
        return self.data.actuator_force[self.rm.act].copy()

    def contact_forces(self):
        """Ground reaction force on each wheel (world frame, N), keyed by contact name."""
        out = {name: np.zeros(3) for name in self.contact_names}
        f6 = np.zeros(6)
        for i in range(self.data.ncon):
            con = self.data.contact[i]
            geoms = (con.geom1, con.geom2)
            for k, g in enumerate(self.rm.wheel_geoms):
                if g in geoms and self.rm.floor_geom in geoms:
                    mujoco.mj_contactForce(self.model, self.data, i, f6)
                    frame = con.frame.reshape(3, 3)
                    f = frame.T @ f6[:3]
                    if con.geom1 == g:  # force is on geom2 from geom1; we want on the wheel
                        f = -f
                    out[self.contact_names[k]] += f
        return out

    def status(self):
        """Small dict for status messages."""
        return {"mode": self.mode.value, "plan_id": self.plan.plan_id if self.plan else "",
                "stand_height": self.stand_height, "time": self.time}

    # ----------------------------------------------------------------------- internals
    def _check_height(self, h):
        lo, hi = self.height_range
        if not (lo <= float(h) <= hi):
            raise ValueError(f"stand height {h} m outside the allowed range {lo}..{hi} m")

    def _estimate(self):
        """Measured state (with sensor noise when perturbed)."""
        m, d = self.model, self.data
        mujoco.mj_subtreeVel(m, d)
        noise = self.perturb.noise
        qpos = d.qpos.copy()
        qvel = d.qvel.copy()
        com = d.subtree_com[self.rm.base_body].copy()
        vcom = d.subtree_linvel[self.rm.base_body].copy()
        angmom = d.subtree_angmom[self.rm.base_body].copy()
        if noise > 0:
            angmom += self.rng.normal(0, 0.01 * noise * 0.1, 3)
            rn = self.rng.normal
            qvel[3:6] += rn(0, 0.01 * noise, 3)
            qvel[0:3] += rn(0, 0.005 * noise, 3)
            qpos[self.rm.joint_qpos] += rn(0, 0.0005 * noise, 6)
            qvel[self.rm.joint_dof] += rn(0, 0.01 * noise, 6)
            dq = rn(0, 0.002 * noise, 3)
            quat = qpos[3:7].copy()
            mujoco.mju_quatIntegrate(quat, dq, 1.0)
            qpos[3:7] = quat
            com += rn(0, 0.001 * noise, 3)
            vcom += rn(0, 0.005 * noise, 3)
        rot = d.xmat[self.rm.base_body].reshape(3, 3)
        self.true_euler = quat_to_euler_zyx(d.qpos[3:7])
        # Ground truth for the evaluation (results, settling); the controller sees `meas`.
        self.truth = {"com": d.subtree_com[self.rm.base_body].copy(),
                      "vcom": d.subtree_linvel[self.rm.base_body].copy(),
                      "euler": self.true_euler, "omega": rot @ d.qvel[3:6]}
        self.meas = {"qpos": qpos, "qvel": qvel, "com": com, "vcom": vcom, "angmom": angmom,
                     "euler": quat_to_euler_zyx(qpos[3:7]) if noise > 0 else self.true_euler,
                     "omega": rot @ qvel[3:6], "rot": rot}

    # ---- balance (LQR) -----------------------------------------------------------------
    def _leg_static_torque(self, qpos):
        """Hip/knee torques that hold the weight at posture `qpos` (gravity compensation)."""
        m = self.model
        d = mujoco.MjData(m)
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        tau = d.qfrc_bias[self.rm.leg_dof].copy()
        jacp = np.zeros((3, m.nv))
        weight = np.array([0, 0, self.ctrl_mass * 9.81 / 2])
        for side in range(2):
            point = d.xpos[self.rm.wheel_bodies[side]] - np.array([0, 0, self.rm.wheel_radius])
            mujoco.mj_jac(m, d, jacp, None, point, self.rm.wheel_bodies[side])
            tau -= (jacp.T @ weight)[self.rm.leg_dof]
        return tau

    def _gains(self, h):
        """LQR gain on the wheels (and the stand posture) for stand height h, cached per cm."""
        key = round(h * 100) / 100
        key = min(max(key, self.height_range[0]), self.height_range[1])
        if key in self._gain_cache:
            return self._gain_cache[key]
        bc = self.cfg["balance"]
        m = self.model
        d = mujoco.MjData(m)
        q0 = self.rm.stand_qpos(key)
        d.qpos[:] = q0
        tau0 = self._leg_static_torque(q0)
        d.ctrl[self.rm.leg_act] = tau0
        mujoco.mj_forward(m, d)
        nv = m.nv
        a = np.zeros((2 * nv, 2 * nv))
        b = np.zeros((2 * nv, m.nu))
        mujoco.mjd_transitionFD(m, d, 1e-6, True, a, b, None, None)
        # Fold the leg PD (u_leg = tau0 - kp dq - kd dv) into the dynamics.
        kleg = np.zeros((4, 2 * nv))
        for i, dof in enumerate(self.rm.leg_dof):
            kleg[i, dof] = bc["leg_kp"]
            kleg[i, nv + dof] = bc["leg_kd"]
        a_cl = a - b[:, self.rm.leg_act] @ kleg
        bw = b[:, self.rm.wheel_act]
        # Drop states that do not influence the rest: lateral position and wheel angles.
        drop = {1} | set(int(x) for x in self.rm.wheel_dof)
        keep = [i for i in range(2 * nv) if i not in drop]
        qd = np.zeros(2 * nv)
        qd[0] = bc["q_x"]
        qd[4] = bc["q_pitch"]
        qd[5] = bc["q_yaw"]
        qd[nv + 0] = bc["q_vx"]
        qd[nv + 4] = bc["q_pitch_rate"]
        qd[nv + 5] = bc["q_yaw_rate"]
        qd = qd + 1e-4
        ar, br = a_cl[np.ix_(keep, keep)], bw[keep]
        qm = np.diag(qd[keep])
        rm_ = np.eye(2) * bc["r_wheel"]
        p = scipy.linalg.solve_discrete_are(ar, br, qm, rm_)
        k = np.linalg.solve(rm_ + br.T @ p @ br, br.T @ p @ ar)
        kfull = np.zeros((2, 2 * nv))
        kfull[:, keep] = k
        hip, knee, _, _ = self.rm.stand_joints(key)
        # d q_leg / d h for the roll correction
        hip2, knee2, _, _ = self.rm.stand_joints(min(key + 0.01, 0.29))
        dqdh = np.array([hip2 - hip, knee2 - knee]) / (min(key + 0.01, 0.29) - key)
        out = {"K": kfull, "tau0": tau0, "q0": q0, "dqdh": dqdh,
               "eig": float(np.max(np.abs(np.linalg.eigvals(ar - br @ k))))}
        self._gain_cache[key] = out
        return out

    def _balance(self, leg_kp=None, leg_kd=None, height=None, pitch_ref=0.0):
        """Wheel LQR for pitch, position, yaw; leg PD for height and roll.

        pitch_ref: base pitch to hold [rad] with the legs re-solved so that the CoM stays over
        the wheels (used to bring a pitched landing back to level gradually).
        """
        bc = self.cfg["balance"]
        s = self.meas
        m = self.model
        nv = m.nv
        h = self.height_cmd if height is None else height
        g = self._gains(h)
        # Regulate the position along the heading only; the wheels cannot move sideways.
        key = (h, pitch_ref, self.yaw_ref)
        if self._ref_cache[0] != key:
            # reference posture at the origin, and the CoM's offset from the base origin
            q0 = self.rm.stand_qpos(h, yaw=self.yaw_ref, pitch=pitch_ref, balanced=True)
            self._ref_cache = (key, q0, _rz(self.yaw_ref).T,
                               np.array([np.cos(self.yaw_ref), np.sin(self.yaw_ref)]))
        _, q0, rzt, heading = self._ref_cache
        along = float(heading @ (self.x_ref - s["com"][:2]))
        target_xy = s["com"][:2] + along * heading
        qref = q0.copy()
        qref[0:2] += target_xy
        # keep the wheel angles as measured (no cost on them)
        qref[self._wheel_qpos] = s["qpos"][self._wheel_qpos]
        dq = np.zeros(nv)
        mujoco.mj_differentiatePos(m, dq, 1.0, qref, s["qpos"])
        # Position error from the CoM (the reference places the CoM at x_ref).
        dq[0:3] = rzt @ dq[0:3]
        dv = s["qvel"].copy()
        dv[0:3] = rzt @ dv[0:3]
        x = np.concatenate([dq, dv])
        u_w = -g["K"] @ x
        # legs
        roll, roll_rate = s["euler"][0], s["omega"] @ s["rot"][:, 0]
        dl = bc["roll_kp"] * roll + bc["roll_kd"] * roll_rate
        dl = min(0.03, max(-0.03, float(dl)))
        qleg = s["qpos"][self.rm.leg_qpos]
        vleg = s["qvel"][self.rm.leg_dof]
        hip, knee, _, _ = self.rm.stand_joints(h, pitch_ref)
        target = np.array([hip, knee, hip, knee])
        target[0:2] -= g["dqdh"] * dl
        target[2:4] += g["dqdh"] * dl
        kp = bc["leg_kp"] if leg_kp is None else leg_kp
        kd = bc["leg_kd"] if leg_kd is None else leg_kd
        tau_leg = g["tau0"] - kp * (qleg - target) - kd * vleg
        tau = np.zeros(6)
        tau[[0, 1, 3, 4]] = tau_leg
        tau[[2, 5]] = u_w
        return tau

    # ---- the state machine ------------------------------------------------------------
    def _control(self):
        s = self.meas
        if self.mode != Mode.FALLEN and self._fallen():
            self.mode = Mode.FALLEN
            if self.jump is not None:
                self._finish_jump()
        if self.mode == Mode.FALLEN:
            self.tau = np.zeros(6)
            return
        # rate-limited stand height
        step = self.cfg["balance"]["height_rate"] * self.n_sub * self.model.opt.timestep
        self.height_cmd += min(step, max(-step, self.stand_height - self.height_cmd))
        if self.mode in (Mode.STANDING, Mode.ARMED):
            self.tau = self._balance()
            self._weigh()
        elif self.mode == Mode.PUSH:
            self._push()
        elif self.mode == Mode.FLIGHT:
            self._flight()
        elif self.mode == Mode.LANDING:
            self._landing()
        if self.jump is not None:
            self._record(s)
        self.tau = np.clip(self.tau, -self.rm.ctrl_limit[self.rm.act],
                           self.rm.ctrl_limit[self.rm.act])

    def _weigh(self):
        """Running estimate of the robot's weight from the wheels' normal forces at rest.

        The jump's force feed-forward uses it, so a robot heavier or lighter than its model
        still pushes off with the planned acceleration.
        """
        self._weigh_ticks += 1
        if self._weigh_ticks % 10 or np.linalg.norm(self.meas["vcom"]) > 0.05:
            return
        fz = sum(f[2] for f in self.contact_forces().values())
        if self.perturb.noise > 0:
            fz += self.rng.normal(0.0, 2.0 * self.perturb.noise)
        self._weight_samples += 1
        rate = max(0.05, 1.0 / self._weight_samples)
        self._weight += rate * (fz - self._weight)

    def _fallen(self):
        # In the air a pitched base is no fall yet: only a larger tilt counts there.
        tilt = self.cfg["fall"]["max_tilt_flight" if self.mode == Mode.FLIGHT else "max_tilt"]
        e = self.true_euler
        if abs(e[0]) > tilt or abs(e[1]) > tilt:
            self.fall_reason = f"tilt roll={e[0]:.2f} pitch={e[1]:.2f} rad"
            return True
        for i in range(self.data.ncon):
            con = self.data.contact[i]
            if self.rm.base_geom in (con.geom1, con.geom2):
                self.fall_reason = "base touched the ground"
                return True
        return False

    def _plan_ref(self, tp):
        """Plan reference at plan time tp in the world frame of the trigger."""
        j = self.jump
        plan = j["plan"]
        rz = j["rz"]
        p, e, v, w = plan.knot_state(tp)
        k = plan.knot_index(tp)
        ref = {
            "p": j["origin"] + rz @ p, "v": rz @ v, "w": rz @ w,
            "euler": np.array([e[0], e[1], e[2] + j["yaw0"]]),
            "a": rz @ plan.acceleration[k], "wd": rz @ plan.omega_dot[k],
            "f": plan.forces[k] @ rz.T, "contact": plan.in_contact[k],
            "feet": (plan.foot_positions[k] @ rz.T) + j["origin"] * [1, 1, 0],
            "phase": int(plan.phase_index[k]),
        }
        return ref

    def _contact_points(self):
        d = self.data
        pts = []
        for side in range(2):
            pts.append(d.xpos[self.rm.wheel_bodies[side]] - [0, 0, self.rm.wheel_radius])
        return pts

    def _push(self):
        j = self.jump
        tp = self.time - j["t0"]
        if tp >= j["t_push_end"]:
            self.mode = Mode.FLIGHT
            j["liftoff"] = self.time
            j["liftoff_z"] = float(self.truth["com"][2])
            self._flight()
            return
        self._track(tp)

    def _track(self, tp):
        """Contact-force QP on the plan at plan time tp: push, and the landing's stance."""
        j = self.jump
        pc = self.cfg["push"]
        s = self.meas
        ref = self._plan_ref(tp)
        # desired CoM acceleration and angular acceleration
        a_des = ref["a"] + np.multiply(pc["kp_pos"], ref["p"] - s["com"]) \
            + np.multiply(pc["kd_pos"], ref["v"] - s["vcom"])
        q_des = euler_zyx_to_quat(ref["euler"])
        q_cur = euler_zyx_to_quat(s["euler"])
        q_err = np.zeros(4)
        q_conj = np.array([q_cur[0], -q_cur[1], -q_cur[2], -q_cur[3]])
        mujoco.mju_mulQuat(q_err, q_des, q_conj)
        if q_err[0] < 0:
            q_err = -q_err
        e_rot = 2.0 * q_err[1:4]  # world-frame rotation error (small-angle)
        rot = s["rot"]
        iw = rot @ self.ctrl_inertia @ rot.T
        # Damp the centroidal angular momentum (legs included), so that the robot leaves the
        # ground with the planned spin and not the legs' extension momentum.
        w_eff = np.linalg.solve(iw, s["angmom"])
        wd_des = ref["wd"] + np.multiply(pc["kp_att"], e_rot) \
            + np.multiply(pc["kd_att"], ref["w"] - w_eff)
        b = np.concatenate([j["mass"] * (a_des - GRAVITY), iw @ wd_des])
        pts = self._contact_points()
        r_list = [p - s["com"] for p in pts]
        f = self.qp.solve(r_list, b, ref["f"], ref["contact"], s["euler"][2],
                          pc["min_normal_force"])
        j["qp_us"].append(self.qp.last_us)
        self.last_forces = f
        self.tau = self._force_torques(f, pts, ref)
        # Base pitch held by the hips as well: the legs' own motion rotates the base away from
        # the rigid-body attitude the contact forces control.
        pitch_rate = s["omega"] @ rot[:, 1]
        hip = pc["hip_pitch_kp"] * (s["euler"][1] - ref["euler"][1]) \
            + pc["hip_pitch_kd"] * (pitch_rate - ref["w"] @ rot[:, 1])
        self.tau[[0, 3]] += hip

    def _force_torques(self, f, pts, ref):
        """Tau = -J^T f per leg, plus a null-space term that rolls the wheel to the plan's foot."""
        m, d = self.model, self.data
        pc = self.cfg["push"]
        tau = np.zeros(6)
        jacp = self._jacp
        heading = np.array([np.cos(self.meas["euler"][2]), np.sin(self.meas["euler"][2]), 0])
        # Wheel targets along the heading: the plan's feet midpoint. The wheels sit side by
        # side on the body's axle line (they cannot slide sideways), so a turning base rolls
        # them around the midpoint instead of holding them where the plan's point feet are.
        mid = ref["feet"].mean(axis=0)
        if pc["foot_relative"]:
            # keep the plan's foot offset from the CoM (its lever arm), not its world position
            mid = self.meas["com"] + (mid - ref["p"])
        # Pitch through the lever arm: a base pitched back beyond the plan (nose up) puts the
        # wheels further behind the CoM, so that the normal force pitches it forward again.
        s = self.meas
        pitch_rate = s["omega"] @ s["rot"][:, 1]
        lean = pc["foot_pitch_kp"] * (s["euler"][1] - ref["euler"][1]) \
            + pc["foot_pitch_kd"] * (pitch_rate - ref["w"] @ s["rot"][:, 1])
        lean = min(pc["foot_pitch_max"], max(-pc["foot_pitch_max"], float(lean)))
        mid = mid + lean * heading
        targets = [mid, mid]
        for side in range(2):
            mujoco.mj_jac(m, d, jacp, None, pts[side], self.rm.wheel_bodies[side])
            cols = self.rm.joint_dof[3 * side:3 * side + 3]
            jl = jacp[:, cols]
            tau[3 * side:3 * side + 3] = -(jl.T @ f[side])
            # Rolling null space of the leg's in-plane contact Jacobian.
            jp = jl[[0, 2]] if abs(heading[0]) > 0.7 else jl[[1, 2]]
            _, _, vt = np.linalg.svd(jp)
            n = vt[-1]
            # wheel-centre displacement per unit motion along n (relative to the base)
            jc = np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, jc, None, d.xpos[self.rm.wheel_bodies[side]],
                          self.rm.wheel_bodies[side])
            dx_dn = heading @ (jc[:, cols] @ n)
            if abs(dx_dn) < 1e-6:
                continue
            n = n / dx_dn  # unit forward wheel-centre displacement
            err = heading @ (targets[side] - pts[side])
            vel = heading @ (jc[:, cols] @ d.qvel[cols])
            tau[3 * side:3 * side + 3] += n * (pc["foot_kp"] * err - pc["foot_kd"] * vel) \
                / (n @ n)
        return tau

    def _flight(self):
        j = self.jump
        fc = self.cfg["flight"]
        s = self.meas
        if self._touchdown():
            self.mode = Mode.LANDING
            j["touchdown"] = self.time
            j["td_com"] = self.truth["com"].copy()
            j["td_yaw"] = self.truth["euler"][2]
            # come to rest at the plan's final CoM position, facing its final heading
            self.x_ref = (j["origin"] + j["rz"] @ j["plan"].position[-1])[:2]
            # land facing the plan's final heading
            self.yaw_ref = float(j["plan"].euler[-1, 2] + j["yaw0"])
            j["td_pitch"] = float(s["euler"][1])
            self._landing()
            return
        # Legs placed for a touchdown with the wheels under the CoM at the current base pitch.
        pitch = min(fc["max_pitch_comp"], max(-fc["max_pitch_comp"], float(s["euler"][1])))
        hip, knee, _, _ = self.rm.stand_joints(j["h_land"], pitch)
        target = np.array([hip, knee, hip, knee])
        qleg = s["qpos"][self.rm.leg_qpos]
        vleg = s["qvel"][self.rm.leg_dof]
        tau = np.zeros(6)
        tau[[0, 1, 3, 4]] = -fc["leg_kp"] * (qleg - target) - fc["leg_kd"] * vleg
        # spin the wheels to the forward speed so that they roll on touchdown
        heading = np.array([np.cos(s["euler"][2]), np.sin(s["euler"][2]), 0])
        w_target = heading @ s["vcom"] / self.rm.wheel_radius
        pitch_rate = s["omega"] @ s["rot"][:, 1]
        # The wheels double as reaction wheels: their torque's reaction pitches the base
        # towards the plan's attitude (the momentum they pick up is small at touchdown).
        ref = self._plan_ref(self.time - j["t0"])
        attitude = fc["wheel_pitch_kp"] * (s["euler"][1] - ref["euler"][1]) \
            + fc["wheel_pitch_kd"] * (pitch_rate - ref["w"] @ s["rot"][:, 1])
        for k, dof in enumerate(self.rm.wheel_dof):
            spin = fc["wheel_speed_kd"] * (w_target - (s["qvel"][dof] + pitch_rate))
            tau[[2, 5][k]] = min(fc["wheel_torque"], max(-fc["wheel_torque"],
                                                         spin + attitude))
        self.tau = tau

    def _touchdown(self):
        j = self.jump
        if self.time - j["liftoff"] < 0.03:
            return False
        fz = sum(f[2] for f in self.contact_forces().values())
        return fz > self.cfg["landing"]["touchdown_force"]

    def _landing(self):
        j = self.jump
        lc = self.cfg["landing"]
        t_since = self.time - j["touchdown"]
        h = self.stand_height
        self.height_cmd = h
        # The plan's landing stance (wheels rolling, forces braking the forward speed) is
        # tracked like the push; the balance takes over before its end, where it is at rest.
        t_track = lc["track_fraction"] * (j["plan"].duration - j["t_td_plan"])
        if t_since < t_track and "handover_pitch" not in j:
            # A pitch far off the plan (a heavier robot than planned, a hard touchdown) is
            # better caught by the wheel balance than tracked further.
            ref_pitch = self._plan_ref(j["t_td_plan"] + t_since)["euler"][1]
            if abs(self.meas["euler"][1] - ref_pitch) > lc["max_pitch_error"]:
                j["handover_pitch"] = float(self.meas["euler"][1])
        if t_since < t_track and "handover_pitch" not in j:
            self._track(j["t_td_plan"] + t_since)
            j["td_pitch"] = float(self.meas["euler"][1])
            j["handover"] = self.time
            j["tau_track"] = self.tau.copy()
            return
        t_since_handover = self.time - j.get("handover", j["touchdown"])
        # Fade from the last tracking torques to the balance: a step in leg torque at the
        # hand-over makes the robot hop.
        blend = 1.0
        if "tau_track" in j and lc["handover_time"] > 0:
            blend = min(1.0, t_since_handover / lc["handover_time"])
        # Hold the pitch at the hand-over and bring it back to level over `pitch_recover_time`.
        t_rec = lc["pitch_recover_time"]
        fade = max(0.0, 1.0 - t_since_handover / t_rec) if t_rec > 0 else 0.0
        pitch_ref = j["td_pitch"] * fade
        pitch_ref = min(0.5, max(-0.5, pitch_ref))
        if t_since_handover < lc["duration"]:
            self.tau = self._balance(leg_kp=lc["leg_kp"], leg_kd=lc["leg_kd"],
                                     pitch_ref=pitch_ref)
        else:
            self.tau = self._balance(pitch_ref=pitch_ref)
        if blend < 1.0:
            self.tau = blend * self.tau + (1.0 - blend) * j["tau_track"]
        if self._is_settled():
            self._settle_count += 1
        else:
            self._settle_count = 0
        hold = self.cfg["settle"]["hold"] * self.control_rate_hz
        window = self.cfg["settle"]["window"]
        if self._settle_count >= hold and j["settle_time"] is None:
            j["settle_time"] = self.time - self.cfg["settle"]["hold"]
        if (j["settle_time"] is not None and t_since >= max(lc["duration"], 0.5)) \
                or t_since > window + 0.2:
            self._finish_jump()
            self.mode = Mode.STANDING

    def _is_settled(self):
        """Balanced again (ground truth): level in pitch, slow, not rotating in pitch."""
        sc = self.cfg["settle"]
        s = self.truth
        pitch_rate = s["omega"] @ self.data.xmat[self.rm.base_body].reshape(3, 3)[:, 1]
        return (abs(s["euler"][1]) < sc["pitch"] and np.linalg.norm(s["vcom"][:2]) < sc["speed"]
                and abs(s["vcom"][2]) < sc["speed"] and abs(pitch_rate) < sc["rate"])

    def _record(self, s):
        j = self.jump
        tp = self.time - j["t0"]
        plan = j["plan"]
        ref = self._plan_ref(tp)
        e = self.truth["euler"]
        j["max_pitch"] = max(j["max_pitch"], abs(e[1]))
        j["max_roll"] = max(j["max_roll"], abs(e[0]))
        if self.mode in (Mode.PUSH, Mode.FLIGHT):
            j["max_z"] = max(j["max_z"], float(self.data.subtree_com[self.rm.base_body][2]))
        true_com = self.data.subtree_com[self.rm.base_body].copy()
        if tp <= plan.duration and self.mode in (Mode.PUSH, Mode.FLIGHT):
            j["err2"].append(float(np.sum((true_com - ref["p"]) ** 2)))
        if self.log_enabled:
            cf = self.contact_forces()
            j["log"].append((tp, self.mode.value, *true_com, *ref["p"], e[1], ref["euler"][1],
                             e[2], ref["euler"][2], cf[self.contact_names[0]][2],
                             cf[self.contact_names[1]][2], *(ref["f"][:, 2]),
                             cf[self.contact_names[0]][0] + cf[self.contact_names[1]][0],
                             ref["f"][0, 0] + ref["f"][1, 0]))

    LOG_COLUMNS = ("t", "mode", "com_x", "com_y", "com_z", "ref_x", "ref_y", "ref_z", "pitch",
                   "ref_pitch", "yaw", "ref_yaw", "fz_left", "fz_right", "ref_fz_left",
                   "ref_fz_right", "fx_total", "ref_fx_total")

    def _finish_jump(self):
        j = self.jump
        if j is None:
            return
        plan = j["plan"]
        fell = self.mode == Mode.FALLEN
        planned_apex = float(np.max(plan.position[:, 2]) - plan.position[0, 2])
        achieved = float(j["max_z"] - j["start_com"][2])
        td_plan = j["origin"] + j["rz"] @ plan.knot_state(j["t_td_plan"])[0]
        if j["touchdown"] is not None:
            landing_error = float(np.linalg.norm(j["td_com"][:2] - td_plan[:2]))
            yaw_final = self.truth["euler"][2]
        else:
            landing_error = float("nan")
            yaw_final = self.truth["euler"][2]
        yaw_plan = plan.euler[-1, 2] + j["yaw0"]
        # signed, achieved minus planned (as in the JumpResult message)
        yaw_error = float(_wrap(yaw_final - yaw_plan))
        yaw_td_plan = plan.knot_state(j["t_td_plan"])[1][2] + j["yaw0"]
        yaw_error_td = (float(_wrap(j["td_yaw"] - yaw_td_plan))
                        if j["touchdown"] is not None else float("nan"))
        z_to_plan = plan.knot_state(j["t_push_end"])[0][2] + j["origin"][2]
        planned_flight_rise = float(np.max(plan.position[:, 2]) + j["origin"][2] - z_to_plan)
        achieved_flight_rise = (float(j["max_z"] - j["liftoff_z"]) if j["liftoff"] is not None
                                else 0.0)
        settled = (not fell and j["settle_time"] is not None and j["touchdown"] is not None
                   and j["settle_time"] - j["touchdown"] <= self.cfg["settle"]["window"])
        apex_error = achieved - planned_apex  # [m], as in the JumpResult message
        apex_error_rel = apex_error / planned_apex if planned_apex > 1e-6 else 0.0
        qp = np.asarray(j["qp_us"]) if j["qp_us"] else np.zeros(1)
        final_com = self.data.subtree_com[self.rm.base_body].copy()
        planned_end = j["origin"] + j["rz"] @ plan.position[-1]
        # success: no fall, settled, apex and touchdown where the plan put them (config
        # `result`); `failed` names every criterion that was missed, with the bound.
        rc = self.cfg["result"]
        apex_tol = max(rc["apex_tolerance"] * abs(planned_apex), rc["apex_tolerance_min"])
        failed = []
        if fell:
            failed.append(f"fell ({self.fall_reason})")
        elif not settled:
            failed.append(f"not settled within {self.cfg['settle']['window']:g} s of touchdown")
        if not abs(apex_error) <= apex_tol:
            failed.append(f"apex {achieved:.3f} m vs planned {planned_apex:.3f} m: off by "
                          f"{abs(apex_error):.3f} m, above {apex_tol:.3f} m "
                          f"(result.apex_tolerance {rc['apex_tolerance']:.0%})")
        if not landing_error <= rc["landing_tolerance"]:
            failed.append("no touchdown" if j["touchdown"] is None else
                          f"touchdown {landing_error:.3f} m from the plan's, above "
                          f"{rc['landing_tolerance']:.3f} m (result.landing_tolerance)")
        result = {
            "format": "srb_jump_result/1",
            "plan_id": plan.plan_id,
            "success": not failed,
            "failed": failed,
            "fell": bool(fell),
            "fall_reason": self.fall_reason if fell else "",
            "planned_apex": planned_apex,
            "achieved_apex": achieved,
            "apex_error": float(apex_error),
            "apex_error_rel": float(apex_error_rel),
            "landing_error": landing_error,
            "final_position_error": float(np.linalg.norm(final_com[:2] - planned_end[:2])),
            "planned_landing": td_plan[:2].tolist(),
            "achieved_landing": (j["td_com"][:2].tolist() if j["touchdown"] is not None
                                 else None),
            "planned_yaw": float(plan.euler[-1, 2]),
            "achieved_yaw": float(_wrap(yaw_final - j["yaw0"])),
            "yaw_error": yaw_error,
            "yaw_error_touchdown": yaw_error_td,
            "planned_flight_rise": planned_flight_rise,
            "achieved_flight_rise": achieved_flight_rise,
            "max_abs_pitch": float(j["max_pitch"]),
            "max_abs_roll": float(j["max_roll"]),
            "tracking_rms": float(np.sqrt(np.mean(j["err2"]))) if j["err2"] else float("nan"),
            "settled": bool(settled),
            "settle_time_s": (float(j["settle_time"] - j["touchdown"])
                              if settled else None),
            "flight_time_s": (float(j["touchdown"] - j["liftoff"])
                              if j["touchdown"] and j["liftoff"] else None),
            "planned_flight_time_s": float(j["t_td_plan"] - j["t_push_end"]),
            "jump_start_s": float(j["t0"]),
            "control_rate_hz": float(self.control_rate_hz),
            "qp_solve_us_median": float(np.median(qp)),
            "qp_solve_us_max": float(np.max(qp)),
            "qp_solves": len(j["qp_us"]),
            "perturb": self.perturb.as_dict(),
        }
        self.last_log = j["log"]
        self.jump = None
        self.plan = None
        self.results.append(result)
        if self.on_result is not None:
            self.on_result(result)
