"""SRB model: the seed's Eqs (1)-(7), written once, for any number of contacts.

Quantities per knot k (DESIGN §2): p, ṗ, p̈ (CoM, world), α = [φ, θ, ψ] (ZYX angles),
ω, ω̇ (world frame), f_i (contact force on the robot, world), foot_i (contact point, world).
The inertia in the world frame is I_w = R(α(k-1)) I_body R(α(k-1))ᵀ, evaluated at the same
knot as the gyroscopic term ω(k-1) × I_w ω(k-1) of Eq 2.

The functions here are the one definition of the equations and work in both dialects (see
`rotation`): on CasADi columns (a vector 3 x 1, the forces and contact points 3 C x 1) they
build the NLP's expressions, on NumPy arrays (a vector (..., 3), forces and points
(..., C, 3)) they evaluate a whole plan at once. Knots are dicts of blocks named like the
formulation's: pos, euler, vel, omega, acc, omega_dot (no euler/omega/omega_dot without
attitude, the seed's xyz variant).

Two evaluation forms share the same equations:
* `seed_residual`: the equality residuals of the seed's per-knot vector, per equation;
* `shooting_step`: the transition used by the condensed transcription, explicit in the
  control (F, α̇), with Eq 2 as three residual rows per stage (expressed in body axes, and
  Eq 5 solved for ω: exact rewrites with the same solutions).
`SrbModel` wraps both as casadi Functions for one robot.

Two integrations of the position (Eq 6), named in a plan's `integration`:
* `SEMI_IMPLICIT` (the seed's): p(k) = p(k-1) + dt ṗ(k). A knot's velocity is then the mean
  over its interval, and a push that ends at speed v leaves about dt v / 2 higher than its
  forces carry the CoM in continuous time;
* `ZERO_ORDER_HOLD`: p(k) = p(k-1) + dt (ṗ(k-1) + ṗ(k)) / 2, exact for forces held over each
  step as a controller applies them, so knot states are the instantaneous ones. The
  kinodynamic formulation uses it (`attitude_step`).
Eqs 1-5 and 7 are the same in both.
"""

import casadi as ca
import numpy as np

from . import rotation as rt

# Order of the equations in the seed's residual rows (with attitude / without).
SEED_ROWS = ("eq1", "eq2", "eq3", "eq4", "eq6", "eq5_7")
SEED_ROWS_XYZ = ("eq1", "eq3", "eq6")

SEMI_IMPLICIT = "semi_implicit_euler"
ZERO_ORDER_HOLD = "zero_order_hold"
INTEGRATIONS = (SEMI_IMPLICIT, ZERO_ORDER_HOLD)


def _hold_share(integration):
    """Share of dt² p̈(k) in p(k) - p(k-1) - dt ṗ(k-1): 1 semi-implicit, 1/2 held forces."""
    if integration == SEMI_IMPLICIT:
        return 1.0
    if integration == ZERO_ORDER_HOLD:
        return 0.5
    raise ValueError(f"integration must be one of {', '.join(INTEGRATIONS)}, "
                     f"not {str(integration)[:40]!r}")


def force_sum(forces):
    """Σ_i f_i over the contacts (components)."""
    total = forces[0]
    for f in forces[1:]:
        total = rt.add(total, f)
    return total


def net_acceleration(forces, mass, gravity):
    """Eq 1: p̈ = Σ_i f_i / m + g (components; `gravity` numeric)."""
    return [s / mass + g for s, g in zip(force_sum(forces), gravity)]


def contact_moment(forces, points, about=None):
    """Moment of the contact forces about a point p: Σ_i (foot_i − p) × f_i (components).

    about=None: about the world origin, Σ_i foot_i × f_i.
    """
    total = None
    for f, point in zip(forces, points):
        m = rt.cross(point if about is None else rt.sub(point, about), f)
        total = m if total is None else rt.add(total, m)
    return total


def world_inertia(rot, inertia_body):
    """I_w = R I_body Rᵀ (components; `inertia_body` numeric rows)."""
    return rt.matmul(rt.matmul(rot, inertia_body), rt.transpose(rot))


def _blocks(knot, names):
    return {name: rt.parts(knot[name]) for name in names if name in knot}


def seed_residual(knot, prev, forces, points, dt, mass, inertia, gravity,
                  integration=SEMI_IMPLICIT):
    """Residuals of Eqs 1-7 of knot k given knot k-1 (`prev`): {eq1, ..., eq6} -> vectors.

    knot: pos, vel, acc (+ euler, omega, omega_dot with attitude) of knot k; prev: pos, vel
    (+ euler, omega) of knot k-1; forces, points: the contact forces and points of knot k;
    dt: its time step; mass [kg], inertia (3 x 3, body frame) and gravity (3) are numbers.
    eq5_7 is Eqs 5 and 7 combined: α(k) − α(k-1) − dt E(α(k)) ω(k). integration: how Eq 6
    integrates the position (SEMI_IMPLICIT, the seed's, or ZERO_ORDER_HOLD).
    """
    symbolic = rt.is_symbolic(*knot.values(), *prev.values(), forces, points, dt)
    x = _blocks(knot, ("pos", "vel", "acc", "euler", "omega", "omega_dot"))
    xp = _blocks(prev, ("pos", "vel", "euler", "omega"))
    f, feet = rt.contact_parts(forces), rt.contact_parts(points)
    g = [float(v) for v in np.asarray(gravity, dtype=float)]
    # Eq 6 as p(k) - p(k-1) - dt (s ṗ(k) + (1 - s) ṗ(k-1)), s the hold share.
    share = _hold_share(integration)
    moved = x["vel"] if share == 1.0 else rt.scale(0.5, rt.add(x["vel"], xp["vel"]))
    res = {
        "eq1": rt.sub(x["acc"], net_acceleration(f, mass, g)),
        "eq3": rt.sub(rt.sub(x["vel"], xp["vel"]), rt.scale(dt, x["acc"])),
        "eq6": rt.sub(rt.sub(x["pos"], xp["pos"]), rt.scale(dt, moved)),
    }
    if "euler" in x:
        inertia_w = world_inertia(rt.rotation_parts(xp["euler"]), rt.constant_matrix(inertia))
        w_p = xp["omega"]
        res["eq2"] = rt.sub(rt.add(rt.matvec(inertia_w, x["omega_dot"]),
                                   rt.cross(w_p, rt.matvec(inertia_w, w_p))),
                            contact_moment(f, feet, x["pos"]))
        res["eq4"] = rt.sub(rt.sub(x["omega"], w_p), rt.scale(dt, x["omega_dot"]))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            rates = rt.matvec(rt.euler_rate_parts(x["euler"]), x["omega"])
        res["eq5_7"] = rt.sub(rt.sub(x["euler"], xp["euler"]), rt.scale(dt, rates))
    return {name: rt.vector(r, symbolic) for name, r in res.items()}


def euler_step(euler, euler_rate, dt):
    """Eq 7 in the shooting form: α(k) = α(k-1) + dt α̇(k) (components)."""
    return rt.add(rt.parts(euler), rt.scale(dt, rt.parts(euler_rate)))


def shooting_step(state, forces, euler_rate, points, dt, mass, inertia, gravity):
    """The condensed transition from knot k-1 (`state`) to knot k, and Eq 2's residual.

    state: pos, vel (+ euler, omega) of knot k-1; forces, points: of knot k; euler_rate: the
    control α̇(k) (None without attitude). Returns pos, vel, acc (+ euler, omega, omega_dot,
    implicit) of knot k, where `implicit` is Eq 2 in body axes (three rows that must vanish).
    """
    symbolic = rt.is_symbolic(*state.values(), forces, euler_rate, points, dt)
    xp = _blocks(state, ("pos", "vel", "euler", "omega"))
    f, feet = rt.contact_parts(forces), rt.contact_parts(points)
    g = [float(v) for v in np.asarray(gravity, dtype=float)]
    acc = net_acceleration(f, mass, g)                                           # Eq 1
    vel = rt.add(xp["vel"], rt.scale(dt, acc))                                   # Eq 3
    out = {"acc": acc, "vel": vel, "pos": rt.add(xp["pos"], rt.scale(dt, vel))}  # Eq 6
    if "euler" in xp:
        # Eq 5 is used as ω(k) = T(α(k)) α̇(k) with T = E⁻¹ (exact while cos θ ≠ 0), so α(k),
        # ω(k) and, by Eq 4, ω̇(k) follow from the control; only Eq 2 (moment balance)
        # remains as three residual rows. Fewer controls and rows per stage than keeping ω̇
        # a control: faster fatrop.
        rate = rt.parts(euler_rate)
        euler = euler_step(xp["euler"], rate, dt)                                # Eq 7
        omega = rt.matvec(rt.euler_rate_inverse_parts(euler), rate)              # Eq 5
        omega_dot = [(w - w_p) / dt for w, w_p in zip(omega, xp["omega"])]       # Eq 4
        # Eq 2 premultiplied by R(α(k-1))ᵀ: the same equation in body axes, where I_w
        # becomes the constant I_body (cross products commute with rotations). The moment
        # uses p(k) × ΣF = (p(k-1) + dt ṗ(k-1) + dt² g) × ΣF, since the ΣF/m part of p(k) is
        # parallel to ΣF. Both rewrites are exact and shorten the Hessian graphs.
        implicit, _ = _body_moment_residual(xp, f, feet, omega_dot, dt, g, inertia,
                                            1.0)                                 # Eq 2
        out.update(euler=euler, omega=omega, omega_dot=omega_dot, implicit=implicit)
    return {name: rt.vector(v, symbolic) for name, v in out.items()}


def _body_moment_residual(xp, f, feet, omega_dot, dt, g, inertia, share):
    """Eq 2 premultiplied by R(α(k-1))ᵀ, and the lever p(k-1) + dt ṗ(k-1) + s dt² g it uses.

    In body axes I_w becomes the constant I_body; p(k) × ΣF = lever × ΣF because the
    s dt² ΣF/m part of p(k) is parallel to ΣF (s: the integration's hold share).
    """
    lever = rt.add(rt.add(xp["pos"], rt.scale(dt, xp["vel"])), rt.scale(share * dt**2, g))
    moment = rt.sub(contact_moment(f, feet), rt.cross(lever, force_sum(f)))
    rot_t = rt.transpose(rt.rotation_parts(xp["euler"]))
    inertia_b = rt.constant_matrix(inertia)
    omega_b = rt.matvec(rot_t, xp["omega"])
    implicit = rt.sub(rt.add(rt.matvec(inertia_b, rt.matvec(rot_t, omega_dot)),
                             rt.cross(omega_b, rt.matvec(inertia_b, omega_b))),
                      rt.matvec(rot_t, moment))
    return implicit, lever


def attitude_step(state, forces, euler_next, points, dt, mass, inertia, gravity,
                  integration=SEMI_IMPLICIT):
    """The condensed transition with α(k) as the control, and what the legs read.

    The same equations as `shooting_step` with α(k) (`euler_next`) as the control instead of
    α̇(k) = (α(k) - α(k-1)) / dt (Eq 7): a knot's rotation then reads three controls only,
    which keeps the derivatives of the rows on it short. Also returns, for the legs' rows of
    knot k, the contact forces in its body axes (`forces_body`, R(α(k))ᵀ f_i) and the
    contact offsets from the CoM in its body axes (`offsets`, R(α(k))ᵀ (foot_i - p(k)),
    written R(α(k))ᵀ (foot_i - lever - s dt² Σ_j f_j / m) with lever = p(k-1) + dt ṗ(k-1)
    + s dt² g, s the hold share of `integration`: linear in the forces). Returns pos, euler,
    vel, omega, acc, omega_dot, implicit (3), forces_body and offsets (3 C each) of knot k.
    """
    symbolic = rt.is_symbolic(*state.values(), forces, euler_next, points, dt)
    xp = _blocks(state, ("pos", "vel", "euler", "omega"))
    f, feet = rt.contact_parts(forces), rt.contact_parts(points)
    g = [float(v) for v in np.asarray(gravity, dtype=float)]
    euler = rt.parts(euler_next)
    rot_t = rt.transpose(rt.rotation_parts(euler))
    share = _hold_share(integration)
    acc = net_acceleration(f, mass, g)                                           # Eq 1
    vel = rt.add(xp["vel"], rt.scale(dt, acc))                                   # Eq 3
    pos = rt.add(rt.add(xp["pos"], rt.scale(dt, xp["vel"])),
                 rt.scale(share * dt**2, acc))                                   # Eq 6
    rate = [(a - a_p) / dt for a, a_p in zip(euler, xp["euler"])]                # Eq 7
    omega = rt.matvec(rt.euler_rate_inverse_parts(euler), rate)                  # Eq 5
    omega_dot = [(w - w_p) / dt for w, w_p in zip(omega, xp["omega"])]           # Eq 4
    # Eq 2 in the body axes of knot k-1 with p(k) × ΣF = lever × ΣF, as in shooting_step.
    implicit, lever = _body_moment_residual(xp, f, feet, omega_dot, dt, g, inertia, share)
    com = rt.add(lever, rt.scale(share * dt**2 / mass, force_sum(f)))            # p(k)
    offsets = [c for foot in feet for c in rt.matvec(rot_t, rt.sub(foot, com))]
    forces_body = [c for fi in f for c in rt.matvec(rot_t, fi)]
    out = dict(pos=pos, euler=euler, vel=vel, omega=omega, acc=acc, omega_dot=omega_dot,
               implicit=implicit, forces_body=forces_body, offsets=offsets)
    return {name: rt.vector(v, symbolic) for name, v in out.items()}


class SrbModel:
    """The seed's discrete SRB dynamics for one robot, as casadi Functions.

    Functions (all SX, so they expand into the NLP), built from `seed_residual` and
    `shooting_step`:
      net_acc(force) -> p̈                                        Eq 1
      residual(acc, omega_dot, vel, omega, pos, euler, force,
               vel_prev, omega_prev, pos_prev, euler_prev, feet, dt) -> r (18)
                                                                  Eqs 1-7 (seed form)
      step(pos, euler, vel, omega, force, euler_rate, feet, dt)
           -> (pos+, euler+, vel+, omega+, acc+, omega_dot+, implicit (3))   shooting form
      attitude_step(pos, euler, vel, omega, force, euler_to, feet, dt) -> the same with
           α(k) the control and ZERO_ORDER_HOLD positions, and knot k's body-frame forces
           and contact offsets (the kinodynamic form)
    Without attitude (`attitude=False`, the seed's xyz variant) Eqs 2, 4, 5, 7 are dropped,
    `residual` has 9 rows and `step` maps (pos, vel, force, feet, dt) -> (pos+, vel+, acc+).
    """

    def __init__(self, robot, attitude=True):
        """The model of `robot` (a RobotConfig); its Functions are built on first use."""
        self.robot = robot
        self.attitude = bool(attitude)
        self.n_contacts = robot.n_contacts
        self.mass = robot.mass
        # The body's numbers, as the kernel functions take them.
        self.body = dict(mass=robot.mass, inertia=robot.inertia_matrix,
                         gravity=robot.gravity_vector)
        self._functions = None

    # Only an NLP build needs them: a planner that loads its compiled NLP never does.
    net_acc = property(lambda self: self._function("net_acc"))
    residual = property(lambda self: self._function("residual"))
    step = property(lambda self: self._function("step"))
    attitude_step = property(lambda self: self._function("attitude_step"))

    def _function(self, name):
        if self._functions is None:
            self._functions = self._build()
        if name not in self._functions:
            raise AttributeError(f"the {'srb' if self.attitude else 'xyz'} model has no {name}")
        return self._functions[name]

    def _build(self):
        """{name: Function} of the model."""
        robot, body, c = self.robot, self.body, self.n_contacts
        functions = {}
        force = ca.SX.sym("force", 3 * c)
        feet = ca.SX.sym("feet", 3 * c)
        dt = ca.SX.sym("dt")
        acc_expr = rt.vector(net_acceleration(rt.contact_parts(force), robot.mass,
                                              robot.gravity_vector), True)
        functions["net_acc"] = ca.Function("srb_net_acc", [force], [acc_expr], ["force"],
                                           ["acc"])

        if self.attitude:
            blocks = ("acc", "omega_dot", "vel", "omega", "pos", "euler")
            prev_blocks = ("vel", "omega", "pos", "euler")
            state_blocks = ("pos", "euler", "vel", "omega")
            outs = ("pos", "euler", "vel", "omega", "acc", "omega_dot", "implicit")
            rows, name = SEED_ROWS, "srb"
        else:
            blocks, prev_blocks = ("acc", "vel", "pos"), ("vel", "pos")
            state_blocks, outs = ("pos", "vel"), ("pos", "vel", "acc")
            rows, name = SEED_ROWS_XYZ, "srb_xyz"
        knot = {b: ca.SX.sym(b, 3) for b in blocks}
        prev = {b: ca.SX.sym(f"{b}_prev", 3) for b in prev_blocks}
        res = seed_residual(knot, prev, force, feet, dt, **body)
        args = {**knot, "force": force, **{f"{b}_prev": v for b, v in prev.items()},
                "feet": feet, "dt": dt}
        functions["residual"] = ca.Function(
            f"{name}_residual", list(args.values()), [ca.vertcat(*[res[e] for e in rows])],
            list(args), ["r"])

        # Shooting form: knot k-1's state and knot k's controls in, knot k's state out.
        state = {b: prev[b] for b in state_blocks}
        rate = ca.SX.sym("euler_rate", 3) if self.attitude else None
        nxt = shooting_step(state, force, rate, feet, dt, **body)
        inputs = {**state, "force": force, **({"euler_rate": rate} if self.attitude else {}),
                  "feet": feet, "dt": dt}
        functions["step"] = ca.Function(
            f"{name}_step", list(inputs.values()), [nxt[b] for b in outs], list(inputs),
            [b if b == "implicit" else f"{b}_next" for b in outs])
        if self.attitude:
            # The kinodynamic form's step (attitude_step).
            euler_to = ca.SX.sym("euler_to", 3)
            nxt = attitude_step(state, force, euler_to, feet, dt, **body,
                                integration=ZERO_ORDER_HOLD)
            outs = outs + ("forces_body", "offsets")
            inputs = {**state, "force": force, "euler_to": euler_to, "feet": feet, "dt": dt}
            functions["attitude_step"] = ca.Function(
                f"{name}_attitude_step", list(inputs.values()), [nxt[b] for b in outs],
                list(inputs), [b if b in ("implicit", "forces_body", "offsets")
                               else f"{b}_next" for b in outs])
        return functions
