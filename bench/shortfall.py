"""Where does a jump's take-off height go?  Plan vs simulation, per case, with numbers.

High and long jumps of the wheel biped rise less than planned in the MuJoCo simulation. For
each case this tool plans the jump (`JumpPlanner`), runs it in `sim_bridge.simulation.Simulation`
(1 s of standing, trigger, until touchdown; the controller as `run_jump` drives it) and measures,
for the whole-robot CoM (`data.subtree_com[base]`, the point the controller tracks as the plan's
`position`):

Height budget (table 1). The whole-body CoM is ballistic once the wheels/feet leave, so
apex = z + vz^2 / 2g at lift-off, and the loss is split in exact steps, each changing one thing:
  discr.    the plan's take-off (knot k_to: p(k_to) and the flight parabola's vz) -> the plan's
            own forces replayed in continuous time (piecewise-constant, as MuJoCo applies a
            force held over a tick) from rest, released at t[k_to]. The transcription is
            semi-implicit Euler: p(k) = p(k-1) + dt v(k), so a push from rest to v ends
            dt_push/2 * v above where its forces carry the CoM, while the flight parabola leaves
            g dt_flight/2 slower than the push ends. The two partly cancel in the apex.
  release   + the controller's release (`JumpState.start` ends the push early so that vz
            matches the parabola's; z is not corrected), evaluated at the sim's lift-off.
  track     + the ground forces the sim measured instead of the plan's, over the push (in
            brackets the part the force QP already commanded: feedback, the normal-force cap;
            the rest is what the stance controller's torques delivered instead of the QP's
            forces). Closed loop: only the sum is an attribution.
  rest      + ground force after the release, the state at the trigger, and the closure of
            the force integral (sim minus the sum of the steps).
Leg kinematics and mass (table 2), at the plan's take-off knot k_to:
  IK        joint angles that put each contact where the plan has it relative to the CoM, body
            frame (least squares within the joint ranges, `kinematics.leg_kinematics`):
            `rigid` with the CoM fixed in the base at its stand offset (what the SRB assumes),
            `wb` with the whole-body CoM moving with the legs (MuJoCo). Residual [mm] = how far
            outside the reachable set the plan is; margin = closest joint to its stop; reach =
            how much further the contact could go straight down (world z) from there.
  CoM       whole-body CoM of the rigid-IK posture minus that of the stand posture (base
            frame, z): where the real CoM would be if the legs took the plan's take-off pose.
            Base body CoM minus whole-body CoM (world z) in the sim at stand and at lift-off.
  sim legs  the sim's joint margin at lift-off and its contact depth below the CoM vs the plan's.
  push      whole-body IK at every push knot: the largest residual, the closest joint to a stop.
Timing and saturation (table 3): planned take-off time t[k_to], the controller's release and
the physical lift-off (first tick of a >= 30 ms contact-free interval after the crouch), plan
time [ms]; vz at lift-off minus the plan's; ticks of the push with a motor torque at its limit
(per joint kind), ticks with a QP normal force at the cap; wheel/foot slip at the contact in
the push (largest speed, travelled distance); over the last 80 ms of the push the measured
over the QP's normal force, and the base pitch minus the plan's at the release.

    .venv/bin/python bench/shortfall.py            # every case (~15 s)
    .venv/bin/python bench/shortfall.py --quick    # the headline case, the default jump, one
                                                   # quadruped case
    .venv/bin/python bench/shortfall.py --case wheel_biped:0.21:0.25:0.35   # one case

Counterfactuals (each changes one thing; the tables are printed the same way):
    --push-knots 54         plan the push with 54 knots instead of 18 (dt_push / 3)
    --release-at-knot       the controller releases the push at t[k_to], not earlier
    --light-legs 0.1        legs keep 10 % of their mass and armature (the rest in the base)
    --sim-config FILE.yaml  controller settings over config/sim.yaml
"""

import argparse
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_bridge.simulation import Mode, Simulation  # noqa: E402
from srb_jump_planner.kinematics import leg_kinematics  # noqa: E402
from srb_jump_planner.mjcf import Kinematics  # noqa: E402
from srb_jump_planner.planner import JumpPlanner  # noqa: E402
from srb_jump_planner.planner_config import FORMULATIONS, load_planner_config  # noqa: E402
from srb_jump_planner.robot import load_robot  # noqa: E402
from srb_jump_planner.rotation import rotation_zyx  # noqa: E402

# The interpreted NLP, as the figures in RESULTS.md were measured: these benchmarks build
# NLPs of many settings, and each would compile once (bench/compiled_bench.py measures
# the compiled one).
os.environ.setdefault("SRB_JUMP_COMPILED_NLP", "off")

# (robot, stand height [m] or None for the robot's default, height [m], forward [m])
CASES = [
    ("wheel_biped", 0.21, 0.25, 0.35),
    ("wheel_biped", 0.21, 0.20, 0.30),
    ("wheel_biped", 0.21, 0.15, 0.00),
    ("wheel_biped", 0.21, 0.25, 0.00),
    ("wheel_biped", 0.21, 0.10, 0.20),
    ("wheel_biped", 0.18, 0.10, 0.20),
    ("wheel_biped", 0.18, 0.20, 0.30),
    ("wheel_biped", 0.16, 0.20, 0.30),
    ("quadruped", None, 0.20, 0.30),
    ("quadruped", None, 0.25, 0.00),
]
QUICK = [CASES[0], CASES[5], CASES[8]]

STAND_TIME = 1.0        # [s] balancing before the trigger
NO_CONTACT_N = 1.0      # [N] total normal force below which the robot is in the air
AIRBORNE_S = 0.030      # [s] contact-free time that marks the lift-off
END_S = 0.080           # [s] "end of the push": this long before the release


# ---- the whole-body CoM and the legs' reach -----------------------------------------------

class Body:
    """Leg kinematics of a robot and its whole-body CoM in the base frame, per leg posture."""

    def __init__(self, robot):
        self.robot = robot
        self.legs = leg_kinematics(robot)
        self.model = robot.compiled_copy()
        self.data = mujoco.MjData(self.model)
        self.kin = Kinematics(self.model, robot.contacts, robot.base, robot.keyframe)
        self.base = self.kin.base_body
        self.spans = np.cumsum([0] + [leg.n_joints for leg in self.legs])
        self.lower = np.concatenate([leg.lower for leg in self.legs])
        self.upper = np.concatenate([leg.upper for leg in self.legs])
        self.names = sum((leg.joint_names for leg in self.legs), ())

    def leg_q(self, q, i):
        """Leg i's part of the stacked joint vector."""
        return q[self.spans[i]:self.spans[i + 1]]

    def com(self, q):
        """Whole-body CoM in the base frame (base at the origin, level) for legs at q."""
        d = self.data
        d.qpos[:] = self.kin.seed
        d.qpos[0:7] = [0, 0, 0, 1, 0, 0, 0]
        d.qpos[self.kin.leg_qpos] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        return d.subtree_com[self.base].copy()

    def stand(self, height):
        """Leg joints of the stand posture at `height`."""
        return self.kin.stand(height)[0]

    def contacts(self, q, rot):
        """Contact points (C x 3) in the base frame from the base origin."""
        return np.array([leg.contact_point(self.leg_q(q, i), rot)
                         for i, leg in enumerate(self.legs)])

    def ik(self, offsets, rot, seed, com=None):
        """Joints that put each contact at `offsets` (C x 3, base frame) from the CoM.

        com: a fixed CoM in the base frame (the rigid body's view), or None for the whole-body
        CoM of the posture itself. Returns (q, residual per contact [m]).
        """
        def residual(q):
            c = self.com(q) if com is None else com
            return (self.contacts(q, rot) - c - offsets).ravel()

        lo, hi = self.lower, self.upper
        x0 = np.clip(seed, lo + 1e-6, hi - 1e-6)
        sol = least_squares(residual, x0, bounds=(lo, hi), xtol=1e-12, ftol=1e-12, gtol=1e-12)
        return sol.x, np.linalg.norm(residual(sol.x).reshape(-1, 3), axis=1)

    def margin(self, q):
        """(smallest distance of a joint to its stop [rad], that joint's name)."""
        gaps = np.minimum(q - self.lower, self.upper - q)
        i = int(np.argmin(gaps))
        return float(gaps[i]), self.names[i]

    def reach_down(self, offsets, rot, seed):
        """How much further [m] the contacts can go straight down (world z) from `offsets`.

        The smallest over the contacts of the depth the whole-body IK reaches towards a target
        0.2 m further down.
        """
        down = rot.T @ np.array([0.0, 0.0, -0.2])
        q, _ = self.ik(offsets + down, rot, seed)
        got = (self.contacts(q, rot) - self.com(q)) @ rot.T   # world axes
        want = offsets @ rot.T
        return float(np.min(want[:, 2] - got[:, 2]))


# ---- the plan in continuous time ------------------------------------------------------------

def replay(plan, t_release, t_eval):
    """CoM height and vz at t_eval [plan time] under the plan's accelerations in continuous time.

    Knot k's acceleration acts on (t[k-1], t[k]] (as MuJoCo applies a force held over a tick);
    after t_release only gravity. Starts from the plan's first knot at rest.
    """
    g = float(plan.gravity[2])
    z, v, t = float(plan.position[0, 2]), 0.0, float(plan.t[0])
    for k in range(1, len(plan.t)):
        for a, end in ((float(plan.acceleration[k - 1, 2]), min(plan.t[k], t_release)),
                       (g, plan.t[k])):
            end = min(end, t_eval)
            if end > t:
                h = end - t
                z, v, t = z + v * h + 0.5 * a * h * h, v + a * h, end
    if t_eval > t:
        h = t_eval - t
        z, v = z + v * h + 0.5 * g * h * h, v + g * h
    return z, v


def apex(z, vz, g):
    """Ballistic apex of a CoM at height z rising at vz."""
    return z + max(vz, 0.0) ** 2 / (2 * g)


# ---- one simulated jump ---------------------------------------------------------------------

@dataclass
class Trace:
    """Per control tick from the trigger to touchdown (plan time, world frame)."""

    t: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    com: list = field(default_factory=list)         # whole-body CoM
    vcom: list = field(default_factory=list)
    base_com: list = field(default_factory=list)    # base body CoM
    rot: list = field(default_factory=list)         # base rotation
    q: list = field(default_factory=list)           # leg joints, contact order
    points: list = field(default_factory=list)      # contact points
    f_meas: list = field(default_factory=list)      # ground forces on the contacts (C x 3)
    f_qp: list = field(default_factory=list)        # forces the QP commanded
    f_plan: list = field(default_factory=list)      # the plan's forces
    tau: list = field(default_factory=list)         # applied motor torques (clipped)
    slip: list = field(default_factory=list)        # contact point speed on the wheel/foot

    def arrays(self):
        """The lists as arrays (one row per tick)."""
        return {k: np.asarray(v) if k != "mode" else v for k, v in self.__dict__.items()}


def simulate(plan, robot, sim_config=None, release_at_knot=False):
    """Run `plan` on `robot` (a RobotConfig); returns (gated plan, JumpState, Trace, Simulation).

    sim_config: a YAML over config/sim.yaml (None: the defaults). release_at_knot: end the
    push at the plan's take-off knot time instead of the controller's earlier release.
    """
    sim = Simulation(stand_height=plan.stand_height, robot=robot, config=sim_config)
    plan = sim.arm(plan)
    sim.step_for(STAND_TIME)
    sim.trigger()
    j = sim.jump
    if release_at_knot:
        j.t_push_end = plan.takeoff_state.time
    m, d, rm = sim.model, sim.data, sim.rm
    jacp = np.zeros((3, m.nv))
    dt = 1.0 / sim.control_rate_hz
    tr = Trace()
    t_end = j.t0 + plan.duration + 0.5
    while sim.jump is not None and sim.time < t_end:
        sim.step()
        mode = sim.mode  # the mode that drove this tick (the release tick is FLIGHT)
        tp = sim.time - j.t0
        points = rm.contact_points(d)
        slip = []
        for p, leg in zip(points, rm.legs):
            mujoco.mj_jac(m, d, jacp, None, p, leg.body)
            slip.append(np.linalg.norm((jacp @ d.qvel)[:2]))
        mujoco.mj_subtreeVel(m, d)
        tr.t.append(tp)
        tr.mode.append(mode)
        tr.com.append(d.subtree_com[rm.base_body].copy())
        tr.vcom.append(d.subtree_linvel[rm.base_body].copy())
        tr.base_com.append(d.xipos[rm.base_body].copy())
        tr.rot.append(d.xmat[rm.base_body].reshape(3, 3).copy())
        tr.q.append(d.qpos[rm.leg_qpos].copy())
        tr.points.append(points)
        tr.f_meas.append(np.array(list(sim.contact_forces().values())))
        tr.f_qp.append(np.array(sim.last_forces) if mode == Mode.PUSH
                       else np.zeros_like(points))
        # the plan's force over this tick, (tp - dt, tp]
        tr.f_plan.append(j.reference(tp - 0.5 * dt).f.copy() if mode == Mode.PUSH
                         else np.zeros_like(points))
        tr.tau.append(sim.tau.copy())
        tr.slip.append(slip)
        if sim.mode in (Mode.LANDING, Mode.FALLEN):
            break
    return plan, j, tr, sim


def liftoff_index(a, dt):
    """First tick of the first contact-free stretch of >= AIRBORNE_S after the crouch."""
    fz = a["f_meas"][:, :, 2].sum(axis=1)
    push = [i for i, mode in enumerate(a["mode"]) if mode == Mode.PUSH]
    bottom = int(np.argmin(a["com"][push, 2]))
    need = max(1, int(round(AIRBORNE_S / dt)))
    air = fz < NO_CONTACT_N
    for i in range(bottom, len(fz) - need):
        if air[i:i + need].all():
            return i
    return None


def force_terms(a, i_lo, mass, dt):
    """Height and vz at tick i_lo [m, m/s] contributed by force differences before lift-off.

    Each tick's force acts over the tick that ends at its time stamp. Returns (dz, dvz) for
    "cmd" (QP minus plan, push ticks), "legs" (measured minus QP, push ticks: what the
    torques of the stance controller deliver) and "kick" (measured ground force after the
    release, before lift-off).
    """
    t = a["t"][: i_lo + 1]
    pushed = np.array([mode == Mode.PUSH for mode in a["mode"][: i_lo + 1]])
    f_meas, f_qp, f_plan = (a[k][: i_lo + 1, :, 2].sum(axis=1) for k in
                            ("f_meas", "f_qp", "f_plan"))
    # Acting over (t_i - dt, t_i]: dv = a dt, dz at t_lo = a dt (t_lo - t_i + dt/2).
    lever = t[-1] - t + 0.5 * dt
    out = {}
    for name, diff in (("cmd", np.where(pushed, f_qp - f_plan, 0.0)),
                       ("legs", np.where(pushed, f_meas - f_qp, 0.0)),
                       ("kick", np.where(pushed, 0.0, f_meas))):
        acc = diff / mass
        out[name] = (float(np.sum(acc * dt * lever)), float(np.sum(acc * dt)))
    return out


# ---- one case -------------------------------------------------------------------------------

def analyse(case, config, cache, sim_config=None, release_at_knot=False):
    """Plan, simulate and measure one case; returns a dict of the table's numbers.

    case: (robot name or folder, stand height or None, height, forward); config: the
    PlannerConfig; cache: {robot: (RobotConfig, JumpPlanner, Body)}, filled on first use;
    sim_config: a YAML over config/sim.yaml for the controller; release_at_knot: see
    `simulate`.
    """
    robot_id, stand, height, forward = case
    if robot_id not in cache:
        robot = load_robot(robot_id)
        cache[robot_id] = (robot, JumpPlanner(robot, config, build_default=False), Body(robot))
    robot, planner, body = cache[robot_id]
    stand = robot.stand_height.default if stand is None else stand
    plan = planner.solve(planner.create_spec(height=height, forward=forward,
                                             stand_height=stand))
    plan, j, tr, sim = simulate(plan, robot, sim_config, release_at_knot)
    a = tr.arrays()
    g = float(np.linalg.norm(plan.gravity))
    dt = 1.0 / sim.control_rate_hz
    mass = float(np.sum(sim.model.body_mass))
    row = {"case": f"{robot.name[:5]} s{stand:.2f} h{height:.2f} f{forward:.2f}",
           "fell": sim.mode == Mode.FALLEN}

    # -- height budget
    to = plan.takeoff_state
    z0 = float(plan.position[0, 2])
    z_to, vz_to = to.position[2], to.velocity[2]
    apex_plan = apex(z_to, vz_to, g)
    i_lo = liftoff_index(a, dt)
    if i_lo is None:
        row["no_liftoff"] = True
        return row
    t_lo = float(a["t"][i_lo])
    # the controller's release: the start of the first tick not pushed
    t_release = float(a["t"][a["mode"].index(Mode.FLIGHT)] - dt)
    start = float(j.start_com[2])                     # the CoM at the trigger
    z_lo = float(a["com"][i_lo, 2] - start + z0)     # in plan coordinates
    vz_lo = float(a["vcom"][i_lo, 2])
    air = [i for i, mode in enumerate(a["mode"]) if mode in (Mode.PUSH, Mode.FLIGHT)]
    apex_sim = float(np.max(a["com"][air, 2]) - start + z0)
    zk, vk = replay(plan, to.time, to.time)       # the plan's forces, released at t[k_to]
    zc, vc = replay(plan, t_release, t_lo)
    terms = force_terms(a, i_lo, mass, dt)
    z1, v1 = zc + terms["cmd"][0], vc + terms["cmd"][1]
    z2, v2 = z1 + terms["legs"][0], v1 + terms["legs"][1]
    z3, v3 = z2 + terms["kick"][0], v2 + terms["kick"][1]
    row.update(
        apex_plan=apex_plan - z0, apex_sim=apex_sim - z0,
        z_to=z_to - z0, z_lo=z_lo - z0, z_replay=zc - z0, vz_to=vz_to, vz_lo=vz_lo,
        d_discr=apex(zk, vk, g) - apex_plan, d_release=apex(zc, vc, g) - apex(zk, vk, g),
        z_knot=zk - z0, vz_knot=vk, d_cmd=apex(z1, v1, g) - apex(zc, vc, g),
        d_legs=apex(z2, v2, g) - apex(z1, v1, g), d_kick=apex(z3, v3, g) - apex(z2, v2, g),
        d_rest=apex(z_lo, vz_lo, g) - apex(z3, v3, g),
        dt_push=float(plan.phases[0].dt))

    # -- leg kinematics at the planned take-off knot (arrays hold knots 1..N at index k-1)
    k = to.knot
    rot = rotation_zyx(plan.euler[k])
    offsets = (plan.foot_positions[k - 1] - plan.position[k]) @ rot  # R^T (foot - p), rows
    q_stand = body.stand(stand)
    c_stand = body.com(q_stand)
    q_rigid, res_rigid = body.ik(offsets, rot, q_stand, com=c_stand)
    q_wb, res_wb = body.ik(offsets, rot, q_stand)
    # every push knot (whole-body IK): the largest residual, the closest approach to a stop
    worst_res, worst_margin, q = 0.0, (np.inf, ""), q_stand
    for kk in range(1, k + 1):
        rk = rotation_zyx(plan.euler[kk])
        q, res = body.ik((plan.foot_positions[kk - 1] - plan.position[kk]) @ rk, rk, q)
        worst_res = max(worst_res, float(res.max()))
        mg = body.margin(q)
        if mg[0] < worst_margin[0]:
            worst_margin = (mg[0], f"{mg[1]} t={1000 * plan.t[kk]:.0f}ms")
    row.update(ik_push=worst_res, margin_push=worst_margin)
    row.update(
        ik_rigid=float(res_rigid.max()), ik_wb=float(res_wb.max()),
        margin=body.margin(q_wb), reach=body.reach_down(offsets, rot, q_wb),
        com_shift=float((body.com(q_rigid) - c_stand)[2]),
        box_zmin=float(min(c.reach[2][0] for c in robot.contacts)))
    # sim: base CoM minus whole-body CoM (world z) at the trigger and at lift-off
    row["base_off_stand"] = float(a["base_com"][0, 2] - a["com"][0, 2])
    row["base_off_lo"] = float(a["base_com"][i_lo, 2] - a["com"][i_lo, 2])
    # the sim's legs at lift-off: joint margin, contact depth below the CoM vs the plan's
    i_c = i_lo - 1  # last tick on the ground
    row["sim_margin"] = body.margin(a["q"][i_c])
    depth_sim = float(np.mean(a["com"][i_c, 2] - a["points"][i_c][:, 2]))
    row["depth"] = (float(-(offsets @ rot.T)[:, 2].mean()), depth_sim)

    # -- timing and saturation over the push (trigger to lift-off)
    push = slice(0, i_lo)
    limit = sim.rm.ctrl_limit
    sat = np.abs(a["tau"][push]) >= limit * (1 - 1e-9)
    kinds = {}
    for n, name in enumerate(sim.rm.joint_names):
        kind = name.split("_")[-1]
        kinds[kind] = kinds.get(kind, 0) + int(sat[:, n].sum())
    f_max = float(robot.max_normal_force)
    in_push = [i for i in range(i_lo) if a["mode"][i] == Mode.PUSH]
    qp_cap = int(np.sum(np.any(a["f_qp"][in_push, :, 2] >= f_max - 0.5, axis=1)))
    loaded = a["f_meas"][push, :, 2] > 5.0
    slip = np.where(loaded, a["slip"][push], 0.0)
    # the end of the push: ground vs QP normal force, base pitch off the plan at the release
    end = [i for i in in_push if a["t"][i] > t_release - END_S]
    ground_qp = float(a["f_meas"][end, :, 2].sum() / a["f_qp"][end, :, 2].sum())
    i_r = in_push[-1]
    pitch = float(np.arcsin(-a["rot"][i_r][2, 0]))
    pitch_err = pitch - float(j.reference(a["t"][i_r]).euler[1])
    row.update(ground_qp=ground_qp, pitch_err=pitch_err)
    row.update(t_to=to.time, t_release=t_release, t_lo=t_lo, sat=kinds, qp_cap=qp_cap,
               push_ticks=len(in_push), slip_max=float(slip.max()),
               slip_dist=float(slip.sum(axis=0).max() * dt))
    return row


# ---- output ---------------------------------------------------------------------------------

def cm(x):
    return f"{100 * x:+.1f}"


def print_tables(rows):
    """The three Markdown tables."""
    ok = [r for r in rows if "apex_plan" in r]
    print("\n### 1. Height budget (cm; z over the stand height, whole-body CoM; apex loss "
          "= discr. + release + track + rest)\n")
    print("| case | apex plan / sim | loss | z take-off: plan / replay at t_to / replay at "
          "lift-off / sim | vz take-off: plan / replay at t_to / sim [m/s] | discr. | release "
          "| track (of it QP-plan) | rest | dt_push [ms] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in ok:
        track = r["d_cmd"] + r["d_legs"]
        print(f"| {r['case']} | {100 * r['apex_plan']:.1f} / {100 * r['apex_sim']:.1f} | "
              f"{cm(r['apex_sim'] - r['apex_plan'])} | {100 * r['z_to']:.1f} / "
              f"{100 * r['z_knot']:.1f} / {100 * r['z_replay']:.1f} / {100 * r['z_lo']:.1f} | "
              f"{r['vz_to']:.3f} / {r['vz_knot']:.3f} / {r['vz_lo']:.3f} | "
              f"{cm(r['d_discr'])} | {cm(r['d_release'])} | {cm(track)} ({cm(r['d_cmd'])}) | "
              f"{cm(r['d_kick'] + r['d_rest'])} | {1000 * r['dt_push']:.1f} |")
    print("\n### 2. Leg kinematics and mass at the planned take-off knot\n")
    print("| case | IK residual rigid / wb [mm] | joint margin wb [rad] | reach left [cm] | "
          "contact depth plan / sim [cm] (box z_min) | CoM of IK pose - stand, z [mm] | "
          "base - wb CoM z, stand / lift-off [mm] | sim margin at lift-off [rad] | "
          "push knots: max IK residual [mm], min margin [rad] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in ok:
        mg, sm = r["margin"], r["sim_margin"]
        print(f"| {r['case']} | {1000 * r['ik_rigid']:.1f} / {1000 * r['ik_wb']:.1f} | "
              f"{mg[0]:.2f} ({mg[1]}) | {100 * r['reach']:.1f} | "
              f"{100 * r['depth'][0]:.1f} / {100 * r['depth'][1]:.1f} "
              f"({100 * -r['box_zmin']:.0f}) | {1000 * r['com_shift']:+.1f} | "
              f"{1000 * r['base_off_stand']:.1f} / {1000 * r['base_off_lo']:.1f} | "
              f"{sm[0]:.2f} ({sm[1]}) | {1000 * r['ik_push']:.1f}, "
              f"{r['margin_push'][0]:.2f} ({r['margin_push'][1]}) |")
    print("\n### 3. Timing (plan time, ms) and saturation in the push\n")
    print("| case | t_to plan | release | lift-off | lift-off - t_to | vz err [m/s] | "
          "torque at limit [ticks] | QP normal at cap [ticks/push] | last 80 ms: ground / QP "
          "fz | pitch - plan at release [deg] | slip max [m/s] / dist [mm] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in ok:
        sat = " ".join(f"{k}:{v}" for k, v in r["sat"].items())
        print(f"| {r['case']} | {1000 * r['t_to']:.0f} | {1000 * r['t_release']:.0f} | "
              f"{1000 * r['t_lo']:.0f} | {1000 * (r['t_lo'] - r['t_to']):+.0f} | "
              f"{r['vz_lo'] - r['vz_to']:+.3f} | {sat} | {r['qp_cap']}/{r['push_ticks']} | "
              f"{100 * r['ground_qp']:.0f} % | {np.degrees(r['pitch_err']):+.1f} | "
              f"{r['slip_max']:.2f} / {1000 * r['slip_dist']:.1f} |")
    for r in rows:
        if "apex_plan" not in r:
            print(f"\n{r['case']}: no lift-off detected (fell: {r['fell']})")


def light_legs_robot(robot_id, fraction, folder):
    """A copy of a robot whose leg bodies keep `fraction` of their mass (the rest in the base).

    Written to `folder` (robot.yaml and model.xml; leg inertias scaled alike, joint armature
    too): the counterfactual of legs without mass, where tau = -J^T f is exact. Returns the
    folder to load it from.
    """
    import shutil
    import xml.etree.ElementTree as ET
    robot = load_robot(robot_id)
    src = Path(robot.model_path)
    dst = Path(folder) / robot.name
    dst.mkdir(parents=True, exist_ok=True)
    shutil.copy(Path(robot.source), dst / "robot.yaml")
    tree = ET.parse(src)
    base = tree.getroot().find(".//body[@name='base']")
    moved = 0.0
    for body in base.iter("body"):
        inertial = body.find("inertial")
        if body is base or inertial is None:
            continue
        mass = float(inertial.get("mass"))
        moved += mass * (1.0 - fraction)
        inertial.set("mass", repr(mass * fraction))
        for key in ("diaginertia", "fullinertia"):
            if inertial.get(key):
                inertial.set(key, " ".join(repr(float(v) * fraction)
                                           for v in inertial.get(key).split()))
    inertial = base.find("inertial")
    inertial.set("mass", repr(float(inertial.get("mass")) + moved))
    for joint in tree.getroot().iter("joint"):
        if joint.get("armature"):
            joint.set("armature", repr(float(joint.get("armature")) * fraction))
    tree.write(dst / "model.xml")
    return str(dst)


def parse_case(text):
    """ROBOT:STAND:HEIGHT:FORWARD (STAND 'default' for the robot's default)."""
    robot, stand, height, forward = text.split(":")
    return robot, None if stand in ("", "default") else float(stand), float(height), \
        float(forward)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="three cases only")
    ap.add_argument("--case", action="append", type=parse_case, metavar="ROBOT:STAND:H:FWD",
                    help="run this case (repeatable; STAND 'default' for the robot's)")
    ap.add_argument("--push-knots", type=int, metavar="N",
                    help="counterfactual: plan the push with N knots (config: 18)")
    ap.add_argument("--light-legs", type=float, metavar="FRACTION",
                    help="counterfactual: leg bodies (and armature) keep this share of their "
                         "mass, the rest moves into the base (e.g. 0.02)")
    ap.add_argument("--sim-config", metavar="YAML",
                    help="controller settings over config/sim.yaml (e.g. push.foot_kp: 0)")
    ap.add_argument("--formulation", choices=FORMULATIONS,
                    help="plan with this formulation (config: planner.yaml's)")
    ap.add_argument("--release-at-knot", action="store_true",
                    help="counterfactual: end the push at the plan's take-off knot time")
    args = ap.parse_args(argv)
    cases = args.case or (QUICK if args.quick else CASES)
    config = load_planner_config()
    if args.push_knots:
        config = config.with_(knots=(args.push_knots,) + tuple(config.knots[1:]))
    if args.formulation:
        config = config.with_(formulation=args.formulation)
    rows, cache = [], {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        if args.light_legs is not None:
            light = {}
            for robot_id in {c[0] for c in cases}:
                light[robot_id] = light_legs_robot(robot_id, args.light_legs,
                                                   Path(folder) / robot_id)
            cases = [(light[c[0]],) + tuple(c[1:]) for c in cases]
        for case in cases:
            rows.append(analyse(case, config, cache, args.sim_config, args.release_at_knot))
            print(f"  {rows[-1]['case']}: done ({time.perf_counter() - t0:.0f} s)",
                  file=sys.stderr)
    print(f"{config.formulation}, push knots {config.knots[0]}"
          + (f", leg mass x{args.light_legs:g}" if args.light_legs is not None else "")
          + (f", sim config {args.sim_config}" if args.sim_config else "")
          + (", released at the take-off knot" if args.release_at_knot else ""))
    print_tables(rows)


if __name__ == "__main__":
    main()
