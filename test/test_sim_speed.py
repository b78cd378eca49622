"""The simulator's fast per-tick paths against the slow, obvious computations they replace.

Each fast path (contact forces of all contacts at once, the estimator's one noise draw, the
legs' torques of all legs at once, the jump reference from the plan turned once, the rolling
null space, the single-value rotations) is checked on states of real runs against a plain
re-statement of what it computes; the DAQP force QP against OSQP's forces.
"""

import copy

import mujoco
import numpy as np
import pytest
from reference_plan import reference_plan

from sim_bridge.config import load_sim_config
from sim_bridge.control import kernels
from sim_bridge.control.estimator import Estimator
from sim_bridge.control.force_qp import SOLVERS, ForceQP, make_solver
from sim_bridge.control.jump_state import PlanReference
from sim_bridge.control.wheel_stance import null_direction
from sim_bridge.simulation import Mode, Simulation
from srb_jump_planner import rotation as rt
from srb_jump_planner.plan import load_plan
from srb_jump_planner.robot import load_robot
from srb_jump_planner.schedule import Phase

ROBOTS = ("wheel_biped", "quadruped")


def contact_forces_one_by_one(ctx):
    """Every contact's force with mj_contactForce, one MuJoCo contact at a time."""
    rm, data = ctx.rm, ctx.data
    out = np.zeros((len(rm.contact_geoms), 3))
    f6 = np.zeros(6)
    for i in range(data.ncon):
        con = data.contact[i]
        if rm.floor_geom not in (con.geom1, con.geom2):
            continue
        for k, g in enumerate(rm.contact_geoms):
            if g in (con.geom1, con.geom2):
                mujoco.mj_contactForce(ctx.model, data, i, f6)
                f = con.frame.reshape(3, 3).T @ f6[:3]
                out[k] += -f if con.geom1 == g else f
    return out


def runs(robot, ticks=600):
    """A tilted, noisy standing start of `robot`, tick by tick (the simulation after each)."""
    sim = Simulation(robot=robot, perturb="noise=1.0,tilt=0.05,seed=4")
    for _ in range(ticks):
        sim.step()
        yield sim


@pytest.mark.parametrize("robot", ROBOTS)
def test_contact_forces_of_all_contacts_are_mj_contact_force_one_by_one(robot):
    seen = 0
    for sim in runs(robot):
        np.testing.assert_array_equal(sim.ctx.contact_force_array(),
                                      contact_forces_one_by_one(sim.ctx))
        seen += sim.data.ncon > 0
        forces = sim.contact_forces()
        assert list(forces) == sim.contact_names
    assert seen > 500


def estimate_draw_by_draw(rm, noise, rng, data):
    """The estimator's measurement with each noise term drawn on its own, as written first."""
    qpos, qvel = data.qpos.copy(), data.qvel.copy()
    b = rm.base_body
    com, vcom = data.subtree_com[b].copy(), data.subtree_linvel[b].copy()
    angmom = data.subtree_angmom[b].copy()
    n = len(rm.joint_qpos)
    rn = rng.normal
    angmom += rn(0, 0.01 * noise * 0.1, 3)
    qvel[3:6] += rn(0, 0.01 * noise, 3)
    qvel[0:3] += rn(0, 0.005 * noise, 3)
    qpos[rm.joint_qpos] += rn(0, 0.0005 * noise, n)
    qvel[rm.joint_dof] += rn(0, 0.01 * noise, n)
    dq = rn(0, 0.002 * noise, 3)
    quat = qpos[3:7].copy()
    mujoco.mju_quatIntegrate(quat, dq, 1.0)
    qpos[3:7] = quat
    com += rn(0, 0.001 * noise, 3)
    vcom += rn(0, 0.005 * noise, 3)
    return qpos, qvel, com, vcom, angmom, rt.quat_to_euler_zyx(qpos[3:7])


@pytest.mark.parametrize("robot", ROBOTS)
def test_estimator_draws_the_same_noise_in_one_call(robot):
    sims = runs(robot, 200)
    first = next(sims)
    fast = Estimator(first.rm, 1.0, np.random.default_rng(7))
    slow_rng = np.random.default_rng(7)
    for sim in sims:
        meas, truth = fast.update(sim.model, sim.data)
        qpos, qvel, com, vcom, angmom, euler = estimate_draw_by_draw(sim.rm, 1.0, slow_rng,
                                                                     sim.data)
        # The same draws; the attitude's turn restated from MuJoCo's agrees to round-off.
        for got, want in ((meas.qvel, qvel), (meas.com, com), (meas.vcom, vcom),
                          (meas.angmom, angmom)):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(np.delete(meas.qpos, np.s_[3:7]),
                                      np.delete(qpos, np.s_[3:7]))
        np.testing.assert_allclose(meas.qpos[3:7], qpos[3:7], rtol=0, atol=1e-15)
        np.testing.assert_allclose(meas.euler, euler, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(truth.euler, rt.quat_to_euler_zyx(sim.data.qpos[3:7]))
        np.testing.assert_array_equal(truth.com, sim.data.subtree_com[sim.rm.base_body])


def test_single_value_rotations_are_the_array_functions():
    rng = np.random.default_rng(3)
    for _ in range(2000):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        np.testing.assert_array_equal(rt.quat_to_euler_zyx_single(q), rt.quat_to_euler_zyx(q))
        e1 = rng.uniform(-3.0, 3.0, 3)
        e2 = e1 + rng.normal(size=3) * rng.choice([1e-3, 0.1, 2.0])
        np.testing.assert_array_equal(rt.attitude_error_single(e1, e2),
                                      rt.attitude_error(e1, e2))


def leg_torques_leg_by_leg(stance, tick, forces, damping):
    """PointStance's leg torques computed leg by leg, as written first."""
    d = stance.data
    tau = np.zeros(stance.ctx.model.nu)
    jacp = np.zeros((3, stance.model.nv))
    for f, leg, down in zip(forces, stance.rm.legs, stance.down):
        point = d.xpos[leg.body] - [0.0, 0.0, leg.radius]
        mujoco.mj_jac(stance.model, d, jacp, None, point, leg.body)
        tau[leg.actuators] = -(jacp[:, leg.dof].T @ f) + stance._bias[leg.dof] \
            - damping * tick.meas.qvel[leg.dof]
        if down:
            tau[leg.actuators] += stance._mass_matrix[leg.dof] @ stance._qacc
    return tau


def test_point_stance_leg_torques_of_all_legs_are_leg_by_leg():
    rng = np.random.default_rng(5)
    lifted = 0
    for n, sim in enumerate(runs("quadruped", 400)):
        tick = sim._tick()
        stance = sim.stance
        stance._observe(tick)
        if n % 50 == 0:  # a lifted foot leaves out its inertia torques
            stance.down = rng.random(len(stance.down)) < 0.5
            lifted += 1
        forces = rng.normal(size=(4, 3)) * 30.0
        for damping in (0.0, 0.3):
            np.testing.assert_allclose(stance._leg_torques(tick, forces, damping),
                                       leg_torques_leg_by_leg(stance, tick, forces, damping),
                                       rtol=1e-12, atol=1e-12)
    assert lifted >= 8


def reference_from_knots(jump, tp):
    """The plan reference at tp from the plan's own knot interpolation, turned per call."""
    plan, rz = jump.plan, jump.rz
    p, e, v, w = plan.knot_state(tp)
    k = plan.knot_index(tp)
    return PlanReference(
        p=jump.origin + rz @ p, v=rz @ v, w=rz @ w,
        euler=np.array([e[0], e[1], e[2] + jump.yaw0]),
        a=rz @ plan.acceleration[k], wd=rz @ plan.omega_dot[k],
        f=plan.forces[k] @ rz.T, contact=plan.in_contact[k],
        feet=(plan.foot_positions[k] @ rz.T) + jump.origin * [1, 1, 0],
        phase=Phase(int(plan.phase_index[k])))


def test_jump_reference_is_the_plan_turned_into_the_trigger_frame():
    plan = load_plan(reference_plan(height=0.10, yaw=0.8))
    sim = Simulation(stand_height=plan.stand_height, perturb="tilt=0.02,seed=1")
    sim.arm(plan)
    sim.step_for(0.3)
    assert sim.trigger()
    jump = sim.jump
    for tp in np.concatenate([np.linspace(-0.01, plan.duration + 0.02, 701), plan.t]):
        got, want = jump.reference(tp), reference_from_knots(jump, tp)
        assert jump.reference(tp) is got   # kept for the tick
        for name in ("p", "v", "w", "euler", "a", "wd", "f", "feet"):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-12,
                                       atol=1e-12, err_msg=name)
        np.testing.assert_array_equal(got.contact, want.contact)
        assert got.phase == want.phase


def test_rolling_null_direction_spans_the_svd_null_space():
    rng = np.random.default_rng(9)
    for _ in range(500):
        rows = rng.normal(size=(2, 3))
        n = null_direction(rows)
        svd = np.linalg.svd(rows)[2][-1]
        np.testing.assert_allclose(rows @ n, 0.0, atol=1e-12 * np.linalg.norm(n))
        unit = n / np.linalg.norm(n)
        assert abs(abs(unit @ svd) - 1.0) < 1e-12
    # Parallel rows and other shapes: the SVD's vector.
    parallel = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]])
    np.testing.assert_allclose(parallel @ null_direction(parallel), 0.0, atol=1e-12)
    wide = rng.normal(size=(2, 4))
    np.testing.assert_allclose(wide @ null_direction(wide), 0.0, atol=1e-12)


def random_qps(contacts, count, seed):
    """Force QPs of the kind the controllers pose: lever arms, wrenches, contact patterns."""
    rng = np.random.default_rng(seed)
    r = load_robot("wheel_biped" if contacts == 2 else "quadruped")
    weight = r.mass * r.g
    for _ in range(count):
        points = rng.normal(size=(contacts, 3)) * [0.15, 0.15, 0.05] - [0.0, 0.0, 0.2]
        on = rng.random(contacts) < 0.85
        if not on.any():
            on[0] = True
        b = np.concatenate([[rng.normal() * 20, rng.normal() * 20, weight * rng.uniform(0.3, 3)],
                            rng.normal(size=3) * 3.0])
        share = np.tile([0.0, 0.0, weight / contacts], (contacts, 1)) * on[:, None]
        yield points, b, share, on, rng.uniform(-np.pi, np.pi)


def osqp_to_convergence(p, q, a, lo, up):
    """The QP solved by a fresh OSQP to 1e-10, polished: a slow reference to compare with."""
    import osqp
    import scipy.sparse as sparse

    solver = osqp.OSQP()
    solver.setup(P=sparse.csc_matrix(np.triu(p)), q=q, A=sparse.csc_matrix(a), l=lo, u=up,
                 verbose=False, eps_abs=1e-10, eps_rel=1e-10, polishing=True,
                 max_iter=200000)
    res = solver.solve(raise_error=False)
    assert res.info.status == "solved", res.info.status
    return res.x


@pytest.mark.parametrize("contacts", [2, 4])
def test_daqp_forces_are_the_exact_solution(contacts):
    r = load_robot("wheel_biped" if contacts == 2 else "quadruped")
    f_roll = r.max_rolling_force if contacts == 2 else np.inf
    qp = ForceQP(contacts, r.friction, r.max_normal_force, f_roll, 1.0, 20.0, 0.002,
                 solver="daqp")
    for points, b, share, on, psi in random_qps(contacts, 200, contacts):
        f = qp.solve(points, b, share, on, psi, 2.0)
        assert qp.last_status == "solved"
        p, q, a, lo, up = qp.problem(points, b, share, on, psi, 2.0)
        rows = a @ f.ravel()
        assert np.all(rows >= lo - 1e-6) and np.all(rows <= up + 1e-6)
        assert np.all(np.abs(f[~on]) < 1e-9)   # no force in swing
        # OSQP's 1e-10 is on its scaled problem: its forces come within a few mN, and DAQP's
        # cost is never above its.
        exact = osqp_to_convergence(p, q, a, lo, up)
        np.testing.assert_allclose(f.ravel(), exact, atol=5e-3)
        cost = [0.5 * x @ p @ x + q @ x for x in (f.ravel(), exact)]
        assert cost[0] <= cost[1] + 1e-10 * abs(cost[1])


@pytest.mark.parametrize("robot", ROBOTS)
def test_daqp_forces_are_the_simulators_osqp_forces_in_a_run(robot, monkeypatch):
    """The QPs of a real run, solved in order by both (OSQP warm started, as in the loop).

    The wheel biped's push (its QP runs in the push and landing), the quadruped's tilted
    start (its QP runs every tick).
    """
    recorded = []
    finish = ForceQP._finish

    def record(self, p, q, lo, up, *args):
        recorded.append(tuple(x.copy() for x in (p, q, self.a_dense, lo, up)))
        return finish(self, p, q, lo, up, *args)

    monkeypatch.setattr(ForceQP, "_finish", record)
    if robot == "wheel_biped":
        plan = reference_plan(height=0.10, forward=0.10)
        sim = Simulation(robot=robot, stand_height=plan["stand_height"])
        sim.arm(plan)
        sim.step_for(0.2)
        sim.trigger()
        while sim.mode == Mode.PUSH:
            sim.step()
    else:
        Simulation(robot=robot, perturb="tilt=0.05,noise=1.0,seed=2").step_for(0.4)
    monkeypatch.setattr(ForceQP, "_finish", finish)
    assert len(recorded) > 100
    a0, lo0, up0 = recorded[0][2], recorded[0][3], recorded[0][4]
    solvers = {name: make_solver(name, a0, lo0, up0) for name in SOLVERS}
    worst, scale = 0.0, 0.0
    for p, q, a, lo, up in recorded:
        x = {name: s.solve(p, q, a, lo, up)[0] for name, s in solvers.items()}
        worst = max(worst, float(np.max(np.abs(x["daqp"] - x["osqp"]))))
        scale = max(scale, float(np.max(np.abs(x["daqp"]))))
    # OSQP stops at 1e-5 (scaled): within a fraction of a percent of the largest force.
    assert worst < 2e-3 * scale


@pytest.mark.parametrize("contacts", [2, 4])
def test_a_feasible_unconstrained_minimiser_is_daqps_solution(contacts):
    """The QPs whose unconstrained minimiser is feasible skip DAQP: its forces to round-off."""
    r = load_robot("wheel_biped" if contacts == 2 else "quadruped")
    f_roll = r.max_rolling_force if contacts == 2 else np.inf
    qp = ForceQP(contacts, r.friction, r.max_normal_force, f_roll, 1.0, 20.0, 0.002)
    taken = 0
    for points, b, share, on, psi in random_qps(contacts, 300, 10 + contacts):
        p, q, a, lo, up = (x.copy() for x in qp.problem(points, b, share, on, psi, 2.0))
        x = np.empty(len(q))
        if not kernels.unconstrained_qp(p, q, a, lo, up, x):
            continue
        taken += 1
        daqp_only = make_solver("daqp", a, lo, up)
        daqp_only.model.update(H=p, f=q, A=a)
        want, _, flag, _ = daqp_only.model.solve()
        assert flag > 0
        np.testing.assert_allclose(x, want, rtol=0, atol=1e-9 * np.abs(want).max())
        np.testing.assert_allclose(qp.solve(points, b, share, on, psi, 2.0).ravel(), x,
                                   rtol=0, atol=0)
    assert taken > 20


def test_qp_solver_is_a_checked_config_choice():
    cfg = load_sim_config()
    assert cfg.push.qp_solver == "daqp"
    assert cfg.with_("push", qp_solver="osqp").push.qp_solver == "osqp"
    with pytest.raises(ValueError, match="push.qp_solver.*daqp, osqp"):
        cfg.with_("push", qp_solver="cvxopt")
    with pytest.raises(ValueError, match="not one of daqp, osqp"):
        ForceQP(2, 0.8, 100.0, 10.0, 1.0, 1.0, 1e-3, solver="cvxopt")


def test_a_jump_on_osqp_and_on_daqp_lands_alike():
    plan = reference_plan(height=0.10, forward=0.10)
    results = {}
    for name in SOLVERS:
        cfg = load_sim_config().with_("push", qp_solver=name)
        sim = Simulation(stand_height=plan["stand_height"], config=cfg)
        sim.arm(copy.deepcopy(plan))
        sim.step_for(0.3)
        sim.trigger()
        for _ in range(3000):
            sim.step()
            if sim.results:
                break
        assert sim.mode == Mode.STANDING
        results[name] = sim.results.popleft()
    a, b = results["daqp"], results["osqp"]
    assert a.success and b.success
    assert a.achieved_apex == pytest.approx(b.achieved_apex, rel=2e-3)
    assert a.landing_error == pytest.approx(b.landing_error, abs=1e-3)


# ---- the compiled kernels and their interpreted path ----------------------------------------

def test_kernels_restate_mujocos_position_difference_and_quaternion_integration():
    model = load_robot("wheel_biped").mj_model
    hinges = range(1, model.njnt)
    hinge_qpos = np.array([model.jnt_qposadr[j] for j in hinges])
    hinge_dof = np.array([model.jnt_dofadr[j] for j in hinges])
    rng = np.random.default_rng(11)
    for fn in (kernels.differentiate_pos, kernels.plain(kernels.differentiate_pos)):
        for _ in range(300):
            q1 = rng.normal(size=model.nq)
            q2 = q1 + rng.normal(size=model.nq) * rng.choice([1e-6, 0.1, 1.0])
            for q in (q1, q2):
                q[3:7] /= np.linalg.norm(q[3:7])
            want, got = np.zeros(model.nv), np.zeros(model.nv)
            mujoco.mj_differentiatePos(model, want, 1.0, q1, q2)
            fn(got, q1, q2, hinge_qpos, hinge_dof)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    for fn in (kernels.quat_integrate, kernels.plain(kernels.quat_integrate)):
        for _ in range(300):
            quat = rng.normal(size=4)
            quat /= np.linalg.norm(quat)
            vel = rng.normal(size=3) * rng.choice([0.0, 1e-4, 0.5])
            want, got = quat.copy(), quat.copy()
            mujoco.mju_quatIntegrate(want, vel, 1.0)
            fn(got, vel)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def kernel_cases(rng):
    """(kernel, arguments) of every compiled kernel, on inputs of a real tick's shapes."""
    nv, c = 12, 4
    ints = np.arange
    r3 = lambda: rng.normal(size=3)   # noqa: E731
    rot = rt.rotation_zyx(rng.uniform(-0.3, 0.3, 3))
    inertia = np.diag(rng.uniform(0.01, 0.1, 3))
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    qpos = np.concatenate([r3(), quat, rng.normal(size=6)])
    qvel = rng.normal(size=nv)
    yield kernels.estimate, (qpos, qvel, r3(), r3(), r3(), rot.ravel().copy(),
                             rng.normal(size=30) * 0.01, ints(7, 13), ints(6, 12),
                             kernels.estimate_layout(13, 12)[1])
    yield kernels.wheel_balance, (
        np.zeros(6), np.zeros(2 * nv), qpos + rng.normal(size=13) * 0.01, r3(), r3()[:2],
        np.array([1.0, 0.0]), rot.T.copy(), qpos, qvel, 0.01, r3(), rot,
        rng.normal(size=(2, 2 * nv)), np.array([9, 12]), ints(7, 13), ints(6, 12),
        np.array([7, 8, 10, 11]), np.array([6, 7, 9, 10]), np.array([0, 1, 3, 4]),
        np.array([2, 5]), rng.normal(size=4), rng.normal(size=4), rng.normal(size=4),
        0.5, 0.05, 30.0, 1.0)
    amat = np.zeros((6, 3 * c))
    amat[0:3] = np.tile(np.eye(3), c)
    qp = ForceQP(c, 0.8, 200.0, np.inf, 1.0, 20.0, 0.002)
    yield kernels.qp_matrices, (amat, rng.normal(size=(c, 3)), qp.w, qp.plan_hessian,
                                rng.normal(size=6), rng.normal(size=(c, 3)), 0.002,
                                *qp._moment_at, qp._moment_of, qp._moment_sign)
    jacp, jc = rng.normal(size=(3, nv)), rng.normal(size=(3, nv))
    yield kernels.rolling_leg, (np.zeros(6), jacp, jc, np.array([6, 7, 8]), np.array([0, 1, 2]),
                                r3(), np.array([0.8, 0.6, 0.0]), r3(), r3(), qvel, 2e4, 200.0,
                                True)
    yield kernels.tracking_wrench, (12.0, np.array([0, 0, -9.81]), r3(), r3(), r3(),
                                    r3() * 0.1, r3(), r3(), r3(), r3(), r3() * 0.1, rot, r3(),
                                    inertia, r3(), r3(), r3(), r3())
    yield kernels.standing_wrench, (12.0, np.array([0, 0, -9.81]), r3(), r3(), r3(),
                                    r3() * 0.1, r3() * 0.1, rot, r3(), inertia, r3(), r3(),
                                    r3(), r3())
    yield kernels.point_leg_torques, (
        np.zeros(c * 3), rng.normal(size=(c, 3, nv + 6)), rng.normal(size=(c, 3)),
        ints(6, 18), np.repeat(ints(c), 3), ints(12), rng.normal(size=nv + 6),
        rng.normal(size=nv + 6), 0.3, rng.normal(size=(nv + 6, nv + 6)),
        rng.normal(size=nv + 6), np.array([True, False, True, True]))
    a_dense = rng.normal(size=(6 * c, 3 * c))
    yield kernels.qp_problem, (amat.copy(), rng.normal(size=(c, 3)), qp.w, qp.plan_hessian,
                               rng.normal(size=6), rng.normal(size=(c, 3)), 0.002,
                               *qp._moment_at, qp._moment_of, qp._moment_sign, a_dense,
                               *qp._rolling_x, 0.6, 0.8)
    yield kernels.wheel_flight, (np.zeros(6), rng.normal(size=4), qpos, qvel,
                                 np.array([0, 1, 3, 4]), np.array([7, 8, 10, 11]),
                                 np.array([6, 7, 9, 10]), 30.0, 1.0, 0.02, 0.01, r3(), rot,
                                 r3(), 0.3, r3(), np.array([8, 11]), np.array([2, 5]),
                                 np.array([0.05, 0.05]), 0.1, 2.0, 0.2, 1.5)
    lo, up = qp.bounds(np.ones(c, dtype=bool), 2.0)
    geom_xpos = rng.normal(size=(9, 3)) * 0.2
    feet = (np.array([1, 3, 5, 7]), np.tile([0.0, 0.0, 0.02], (c, 1)))
    wrench = (12.0, np.array([0, 0, -9.81]))
    gains = (r3(), r3(), r3(), r3())
    for shortcut in (True, False):
        yield kernels.standing_force_qp, (
            *wrench, r3()[:2], 0.2, 0.01, 0.3, r3(), r3(), r3() * 0.1, rot, r3(), inertia,
            *gains, geom_xpos, *feet, np.zeros((c, 3)), rng.normal(size=(c, 3)) + [0, 0, 30],
            *copy.deepcopy(qp._kernel_args), 0.6, 0.8, lo, up, np.zeros((3 * c, 3 * c)),
            np.zeros(3 * c), np.zeros(3 * c), shortcut)
        yield kernels.tracking_force_qp, (
            *wrench, r3(), r3(), r3(), r3() * 0.1, r3(), r3(), r3(), r3(), r3() * 0.1, rot,
            r3(), inertia, *gains, geom_xpos, *feet, np.zeros((c, 3)),
            rng.normal(size=(c, 3)) + [0, 0, 30], *copy.deepcopy(qp._kernel_args), 0.6, 0.8,
            lo, up, np.zeros((3 * c, 3 * c)), np.zeros(3 * c), np.zeros(3 * c), shortcut)
    spd = rng.normal(size=(12, 12))
    spd = spd @ spd.T + np.eye(12)
    rows = rng.normal(size=(24, 12))
    bound = np.full(24, 1e3) * rng.choice([1.0, 1e-3])   # feasible, or not
    yield kernels.unconstrained_qp, (spd, rng.normal(size=12), rows, -bound, bound,
                                     np.zeros(12))
    for lift in (0.4, np.nan):
        yield kernels.swing_torques, (np.zeros(12), rng.normal(size=12), rng.normal(size=12),
                                      rng.normal(size=12), 0.3, lift, rng.normal(size=19),
                                      rng.normal(size=18), np.arange(7, 19), ints(6, 18),
                                      ints(12), 30.0, 1.0)
    is_base = np.zeros(9, dtype=bool)
    is_base[[2, 3]] = True
    for pairs in ([[0, 4], [5, 0]], [[0, 4], [3, 0]], [[2, 0]], np.zeros((0, 2))):
        yield kernels.base_contact, (np.array(pairs, dtype=np.int32).reshape(-1, 2), 0,
                                     is_base)
    yield kernels.reference_qpos, (np.zeros(13), qpos, 0.7, 0.05, r3()[:2], 0.21,
                                   rng.normal(size=4), np.array([7, 8, 10, 11]))
    yield kernels.interpolate, (np.zeros(12), rng.normal(size=12), rng.normal(size=12), 0.3)
    yield kernels.filter_acceleration, (rng.normal(size=nv), rng.normal(size=nv),
                                        rng.normal(size=nv), 0.001, 0.3, False)
    yield kernels.attitude_error, (r3(), r3())


def test_compiled_kernels_are_their_plain_python():
    rng = np.random.default_rng(12)
    seen = set()
    for _ in range(20):
        for fn, args in kernel_cases(rng):
            outs = []
            for f in (fn, kernels.plain(fn)):
                copies = [copy.deepcopy(a) for a in args]
                res = f(*copies)
                outs.append((res, copies))
            (res_c, args_c), (res_p, args_p) = outs
            for a, b in zip(args_c, args_p):   # the arrays a kernel fills
                if isinstance(a, np.ndarray):
                    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
            for a, b in zip(res_c if isinstance(res_c, tuple) else (res_c,),
                            res_p if isinstance(res_p, tuple) else (res_p,)):
                if a is None or isinstance(a, bool):   # the kernels that fill arrays
                    assert a == b
                else:
                    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
            seen.add(fn)
    names = {name for name in dir(kernels) if hasattr(getattr(kernels, name), "py_func")
             and not name.startswith("_")}
    if kernels.COMPILED:
        # Those on a MuJoCo model and data: test_kernels_on_mujoco_are_their_plain_python.
        assert {getattr(kernels, n) for n in names} - {kernels.quat_integrate,
                                                       kernels.differentiate_pos,
                                                       kernels.add_noise, kernels.estimate_into,
                                                       kernels.qp_matrices_into,
                                                       kernels.rolling_term,
                                                       *MUJOCO_KERNELS} <= seen


MUJOCO_KERNELS = (kernels.contact_forces, kernels.point_observe, kernels.point_leg_torques_at,
                  kernels.estimate_state, kernels.stand_residuals,
                  kernels.wheel_contact_torques, kernels.leg_poses, kernels.point_sense,
                  kernels.stand_newton, kernels.feet_newton, kernels.point_sense_observe)


@pytest.mark.parametrize("robot", ROBOTS)
def test_kernels_on_mujoco_are_their_plain_python(robot):
    """The kernels that call MuJoCo by address, compiled and plain, on states of a run."""
    rng = np.random.default_rng(13)
    checked = 0
    for n, sim in enumerate(runs(robot, 300)):
        if n % 25:
            continue
        m, d = sim.model, sim.data
        outs = []
        for fn in (kernels.contact_forces, kernels.plain(kernels.contact_forces)):
            out = np.full((len(sim.rm.contact_geoms), 3), np.nan)
            con = d.contact
            fn(m._address, d._address, out, con.geom, con.frame, sim.rm.floor_geom,
               sim.rm.contact_of_geom, np.zeros(6))
            outs.append(out)
        np.testing.assert_array_equal(outs[0], outs[1])
        e = sim.estimator
        z = rng.standard_normal(e._n_noise)
        got = [np.full(e._size, np.nan), np.full(e._size, np.nan)]
        for out, fn in zip(got, (kernels.estimate_state, kernels.plain(kernels.estimate_state))):
            fn(m._address, d._address, out, *e._views, z.copy(), e._sigma, e._joint_qpos_i,
               e._joint_dof_i)
        np.testing.assert_allclose(got[0], got[1], rtol=1e-12, atol=1e-12)
        if robot == "wheel_biped":
            st = sim.stance
            points = sim.rm.contact_points(d)
            forces = rng.normal(size=(2, 3)) * 20.0
            ref_w = rng.normal(size=3)
            res = []
            for fn in (kernels.wheel_contact_torques, kernels.plain(kernels.wheel_contact_torques)):
                tau, jacp, jc = np.empty(m.nu), np.empty_like(st._jacp), np.empty_like(st._jc)
                target, general = np.empty(3), np.ones(2, dtype=bool)
                s = sim.meas
                hip, flagged = fn(m._address, d._address, tau, jacp, jc, points, forces, d.xpos,
                         st._bodies, st._cols, st._acts, st._n_cols, d.qvel, s.com,
                         points.mean(axis=0), s.com + 0.01, True, float(s.euler[2]),
                         float(s.euler[1]), 0.01, s.omega, s.rot, ref_w,
                         300.0, 30.0, 0.05, 2e4, 200.0, st._hips_i, 20.0, 1.0, target, general)
                res.append((tau, jacp, jc, target, general, hip))
                assert flagged == general.any()
            for a, b in zip(*res):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
            assert not res[0][4].any()
            want = np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, want, None, points[1], st._bodies[1])
            np.testing.assert_array_equal(res[0][1][1], want)
        if robot == "quadruped":
            st = sim.stance
            cm, cd = st.model, st.data
            v = st._views
            res = []
            for observe, torques in ((kernels.point_observe, kernels.point_leg_torques_at),
                                     (kernels.plain(kernels.point_observe),
                                      kernels.plain(kernels.point_leg_torques_at))):
                bias, mass = np.full(cm.nv, np.nan), np.full((cm.nv, cm.nv), np.nan)
                com, vcom = np.full(3, np.nan), np.full(3, np.nan)
                observe(cm._address, cd._address, v[0], v[1], sim.meas.qpos, sim.meas.qvel,
                        bias, v[2], mass, v[3], v[4], com, vcom)
                np.testing.assert_array_equal(com, v[3])
                np.testing.assert_array_equal(vcom, v[4])
                tau, jacs, points = np.empty(m.nu), np.empty_like(st._jacs), np.empty((4, 3))
                forces = rng.normal(size=(4, 3)) * 0.0 + 30.0
                torques(cm._address, cd._address, tau, jacs, points, v[5], st._foot_geoms,
                        st._foot_drop, st._foot_bodies, forces, st._ints_dof, st._leg_of_dof,
                        st._ints_act, bias, sim.meas.qvel, 0.3, mass, st._qacc, st.down)
                res.append((bias, mass, v[3].copy(), tau, jacs, points))
            for a, b in zip(*res):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
            # and what the bindings give
            cd.qpos[:], cd.qvel[:] = sim.meas.qpos, sim.meas.qvel
            for f in (mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_crb, mujoco.mj_comVel):
                f(cm, cd)
            bias = np.zeros(cm.nv)
            mujoco.mj_rne(cm, cd, 0, bias)
            mujoco.mj_passive(cm, cd)
            mass = np.zeros((cm.nv, cm.nv))
            mujoco.mj_fullM(cm, cd, mass)
            np.testing.assert_array_equal(res[0][0], bias - cd.qfrc_passive)
            np.testing.assert_array_equal(res[0][1], mass)
        checked += 1
    assert checked == 12


INTERPRETED_RUN = """
import json, sys
sys.path.insert(0, {test!r})
from reference_plan import reference_plan
from sim_bridge.control import kernels
from sim_bridge.simulation import Simulation
from sim_bridge.runner import run_jump
assert kernels.COMPILED is {compiled}
r = run_jump(reference_plan(height=0.10, forward=0.10), perturb="noise=1.0,tilt=0.02,seed=5",
             stand_time=0.3, settle_time=0.2, keep_log=False)
sim = Simulation(robot="quadruped", perturb="noise=1.0,tilt=0.03,seed=5")
sim.step_for(0.3)
print(json.dumps({{"apex": r.achieved_apex, "landing": r.landing_error, "success": r.success,
                  "pitch": r.max_abs_pitch, "quadruped": sim.data.qpos.tolist()}}))
"""


def test_the_interpreted_path_gives_the_compiled_results():
    """SRB_JUMP_COMPILED=0 runs the kernels as plain Python: the same jump to round-off."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    test_dir = str(Path(__file__).resolve().parent)
    out = {}
    for flag in ("0", "1"):
        code = INTERPRETED_RUN.format(test=test_dir,
                                      compiled=(flag == "1") and kernels.COMPILED)
        env = dict(os.environ, SRB_JUMP_COMPILED=flag)
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        out[flag] = json.loads(done.stdout.strip().splitlines()[-1])
    a, b = out["0"], out["1"]
    assert a["success"] and a["success"] == b["success"]
    for key in ("apex", "landing", "pitch"):
        assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-12), key
    np.testing.assert_allclose(a["quadruped"], b["quadruped"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
def test_stand_solve_in_one_kernel_call_is_the_plain_one(robot, monkeypatch):
    """SimKinematics (one kernel call per iteration) solves the stand and feet as Kinematics."""
    from sim_bridge.model import SimKinematics
    from srb_jump_planner.mjcf import Kinematics

    r = load_robot(robot)
    args = (r.mj_model, r.contacts, r.base, r.keyframe)
    fast, slow = SimKinematics(*args), Kinematics(*args)
    lo, hi = r.stand_height.min, r.stand_height.max
    for h in np.linspace(lo, hi, 4):
        for pitch in (0.0, 0.031, -0.052, *np.random.default_rng(4).uniform(-0.2, 0.2, 8)):
            for got, want in zip(fast.stand(h, pitch), slow.stand(h, pitch)):
                np.testing.assert_array_equal(got, want)
    rng = np.random.default_rng(3)
    seed = slow.seed[slow.leg_qpos]
    for _ in range(5):
        offsets = np.array([[c.nominal[0], c.nominal[1], -0.2] for c in r.contacts])
        offsets += rng.normal(size=offsets.shape) * 0.02
        want = slow.feet_ik(offsets, seed)
        for fn in (kernels.feet_newton, kernels.plain(kernels.feet_newton)):
            monkeypatch.setattr(kernels, "feet_newton", fn)
            np.testing.assert_array_equal(fast.feet_ik(offsets, seed), want)
        for fn in (kernels.leg_poses, kernels.plain(kernels.leg_poses)):   # its poses
            monkeypatch.setattr(kernels, "leg_poses", fn)
            np.testing.assert_array_equal(
                Kinematics._solve_feet(fast, np.array(seed, dtype=float), offsets, 30), want)
    x = np.concatenate([[0.2], seed])
    want = slow._residual_jacobian(x, 0.2, 0.01)
    for fn in (kernels.stand_residuals, kernels.plain(kernels.stand_residuals)):
        monkeypatch.setattr(kernels, "stand_residuals", fn)
        res, jac = fast._residual_jacobian(x, 0.2, 0.01)
        np.testing.assert_array_equal(res, want[0])
        np.testing.assert_array_equal(jac, want[1])


def test_wheel_reference_posture_is_the_balanced_stand_qpos():
    sim = Simulation(robot="wheel_biped")
    st, rm = sim.stance, sim.rm
    for h in (0.16, 0.2):
        for pitch in (0.0, 0.013, -0.04):
            for yaw in (0.0, 0.9, -2.5):
                got = st._reference_posture(h, pitch, yaw)[0]
                np.testing.assert_allclose(got, rm.stand_qpos(h, yaw=yaw, pitch=pitch,
                                                              balanced=True),
                                           rtol=0, atol=1e-15)


def test_normal_stream_gives_the_generators_normals_in_order():
    """Drawn a block at a time, the normals are those of call-by-call draws (and of normal())."""
    from sim_bridge.control.estimator import NormalStream

    want_rng, stream = np.random.default_rng(5), NormalStream(np.random.default_rng(5), 50)
    sizes = np.random.default_rng(1)
    for _ in range(2000):
        n = int(sizes.integers(1, 40))
        if sizes.random() < 0.8:
            want = want_rng.standard_normal(n)
        else:
            want = np.array([want_rng.normal(0.0, 1.0) for _ in range(n)])
        np.testing.assert_array_equal(stream.take(n), want)
