"""SRB model: the seed's Eqs (1)-(7) as casadi Functions, for any number of contacts.

Quantities per knot k (DESIGN §2): p, ṗ, p̈ (CoM, world), α = [φ, θ, ψ] (ZYX angles),
ω, ω̇ (world frame), f_i (contact force on the robot, world), foot_i (contact point, world).
The inertia in the world frame is I_w = R(α(k-1)) I_body R(α(k-1))ᵀ, evaluated at the same
knot as the gyroscopic term ω(k-1) × I_w ω(k-1) of Eq 2.

Two evaluation forms share the same equations:
* `residual`: the 18 (9 without attitude) equality residuals of the seed's per-knot vector;
* `step`: the transition used by the condensed transcription, explicit in the control
  (F, α̇), with Eq 2 as three residual rows per stage (expressed in body axes, and Eq 5
  solved for ω: exact rewrites with the same solutions).
"""

import casadi as ca


def rotation_zyx(euler):
    """Rotation body -> world for ZYX angles [φ, θ, ψ]: R = Rz(ψ) Ry(θ) Rx(φ)."""
    phi, theta, psi = euler[0], euler[1], euler[2]
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    rz = ca.vertcat(ca.horzcat(cp, -sp, 0), ca.horzcat(sp, cp, 0), ca.horzcat(0, 0, 1))
    ry = ca.vertcat(ca.horzcat(ct, 0, st), ca.horzcat(0, 1, 0), ca.horzcat(-st, 0, ct))
    rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cf, -sf), ca.horzcat(0, sf, cf))
    return rz @ ry @ rx


def euler_rate_matrix(euler):
    """E(α) of Eq 5: α̇ = E(α) ω with ω in the world frame (singular at θ = ±90°)."""
    theta, psi = euler[1], euler[2]
    ct, tt = ca.cos(theta), ca.tan(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(ca.horzcat(cp / ct, sp / ct, 0),
                      ca.horzcat(-sp, cp, 0),
                      ca.horzcat(cp * tt, sp * tt, 1))


def euler_rate_inverse(euler):
    """T(α) = E(α)⁻¹: ω = T(α) α̇ for ZYX angles, ω in the world frame."""
    theta, psi = euler[1], euler[2]
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(ca.horzcat(cp * ct, -sp, 0),
                      ca.horzcat(sp * ct, cp, 0),
                      ca.horzcat(-st, 0, 1))


class SrbModel:
    """The seed's discrete SRB dynamics for one robot, as casadi Functions.

    Functions (all SX, so they expand into the NLP):
      net_acc(force) -> p̈                                        Eq 1
      residual(acc, omega_dot, vel, omega, pos, euler, force,
               vel_prev, omega_prev, pos_prev, euler_prev, feet, dt) -> r (18)
                                                                  Eqs 1-7 (seed form)
      step(pos, euler, vel, omega, force, euler_rate, feet, dt)
           -> (pos+, euler+, vel+, omega+, acc+, omega_dot+, implicit (3))   shooting form
    Without attitude (`attitude=False`, the seed's xyz variant) Eqs 2, 4, 5, 7 are dropped,
    `residual` has 9 rows and `step` maps (pos, vel, force, feet, dt) -> (pos+, vel+, acc+).
    """

    def __init__(self, robot, attitude=True):
        """Build the Functions for `robot` (a RobotConfig)."""
        self.robot = robot
        self.attitude = bool(attitude)
        self.n_contacts = c = robot.n_contacts
        self.mass = m = robot.mass
        g = ca.DM(robot.gravity_vector)
        inertia_body = ca.DM(robot.inertia_matrix)

        force = ca.SX.sym("force", 3 * c)
        feet = ca.SX.sym("feet", 3 * c)
        dt = ca.SX.sym("dt")
        f = ca.reshape(force, 3, c)
        acc_expr = ca.sum2(f) / m + g                                        # Eq 1
        self.net_acc = ca.Function("srb_net_acc", [force], [acc_expr], ["force"], ["acc"])

        def moment(pos):
            r = ca.reshape(feet, 3, c) - ca.repmat(pos, 1, c)
            return ca.sum2(ca.cross(r, f))

        pos, vel, acc = ca.SX.sym("pos", 3), ca.SX.sym("vel", 3), ca.SX.sym("acc", 3)
        pos_p, vel_p = ca.SX.sym("pos_prev", 3), ca.SX.sym("vel_prev", 3)
        if not self.attitude:
            res = ca.vertcat(acc - acc_expr,                                  # Eq 1
                             vel - vel_p - dt * acc,                          # Eq 3
                             pos - pos_p - dt * vel)                          # Eq 6
            self.residual = ca.Function(
                "srb_xyz_residual", [acc, vel, pos, force, vel_p, pos_p, feet, dt], [res],
                ["acc", "vel", "pos", "force", "vel_prev", "pos_prev", "feet", "dt"], ["r"])
            vel_n = vel_p + dt * acc_expr
            pos_n = pos_p + dt * vel_n
            self.step = ca.Function(
                "srb_xyz_step", [pos_p, vel_p, force, feet, dt], [pos_n, vel_n, acc_expr],
                ["pos", "vel", "force", "feet", "dt"], ["pos_next", "vel_next", "acc_next"])
            return

        omega, omega_dot, euler = (ca.SX.sym("omega", 3), ca.SX.sym("omega_dot", 3),
                                   ca.SX.sym("euler", 3))
        omega_p, euler_p = ca.SX.sym("omega_prev", 3), ca.SX.sym("euler_prev", 3)
        rot_p = rotation_zyx(euler_p)
        inertia_w = rot_p @ inertia_body @ rot_p.T
        res = ca.vertcat(
            acc - acc_expr,                                                           # Eq 1
            inertia_w @ omega_dot + ca.cross(omega_p, inertia_w @ omega_p) - moment(pos),  # 2
            vel - vel_p - dt * acc,                                                   # Eq 3
            omega - omega_p - dt * omega_dot,                                         # Eq 4
            pos - pos_p - dt * vel,                                                   # Eq 6
            euler - euler_p - dt * (euler_rate_matrix(euler) @ omega))                # Eq 5, 7
        self.residual = ca.Function(
            "srb_residual",
            [acc, omega_dot, vel, omega, pos, euler, force, vel_p, omega_p, pos_p, euler_p, feet,
             dt], [res],
            ["acc", "omega_dot", "vel", "omega", "pos", "euler", "force", "vel_prev",
             "omega_prev", "pos_prev", "euler_prev", "feet", "dt"], ["r"])

        # Shooting form: the transition is explicit in the control (F, α̇). Eq 5 is used as
        # ω(k) = T(α(k)) α̇(k) with T = E⁻¹ (exact while cos θ ≠ 0), so α(k), ω(k) and, by Eq 4,
        # ω̇(k) follow from the control; only Eq 2 (moment balance) remains as three residual
        # rows. Fewer controls and rows per stage than keeping ω̇ a control: faster fatrop.
        euler_rate = ca.SX.sym("euler_rate", 3)
        vel_n = vel_p + dt * acc_expr                                                 # Eq 3
        pos_n = pos_p + dt * vel_n                                                    # Eq 6
        euler_n = euler_p + dt * euler_rate                                           # Eq 7
        omega_n = euler_rate_inverse(euler_n) @ euler_rate                            # Eq 5
        omega_dot_n = (omega_n - omega_p) / dt                                        # Eq 4
        # Eq 2 premultiplied by R(α(k-1))ᵀ: the same equation in body axes, where I_w becomes
        # the constant I_body (cross products commute with rotations). The moment uses
        # p(k) × ΣF = (p(k-1) + dt ṗ(k-1) + dt² g) × ΣF, since the ΣF/m part of p(k) is
        # parallel to ΣF. Both rewrites are exact and shorten the Hessian graphs.
        f_sum = ca.sum2(f)
        moment_n = (ca.sum2(ca.cross(ca.reshape(feet, 3, c), f))
                    - ca.cross(pos_p + dt * vel_p + dt**2 * g, f_sum))
        omega_b = rot_p.T @ omega_p
        implicit = (inertia_body @ (rot_p.T @ omega_dot_n)
                    + ca.cross(omega_b, inertia_body @ omega_b) - rot_p.T @ moment_n)  # Eq 2
        self.step = ca.Function(
            "srb_step", [pos_p, euler_p, vel_p, omega_p, force, euler_rate, feet, dt],
            [pos_n, euler_n, vel_n, omega_n, acc_expr, omega_dot_n, implicit],
            ["pos", "euler", "vel", "omega", "force", "euler_rate", "feet", "dt"],
            ["pos_next", "euler_next", "vel_next", "omega_next", "acc_next", "omega_dot_next",
             "implicit"])
