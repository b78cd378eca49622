"""The physics kernel: each quantity has one definition, used by the planner, gate and QP.

`srb_jump_planner.dynamics`, `rotation` and `contact` are written once for CasADi symbols and
NumPy arrays. Here: both evaluations of every kernel function agree on random inputs; solved
plans satisfy the kernel's dynamics and contact constraints; the planner's rows, the plan
gate's residuals and the force QP's rows are the kernel's expressions.
"""

import casadi as ca
import numpy as np
import pytest
from test_planner_support import (
    DEFAULT,
    FORWARD,
    TURN,
    heading,
    plan,
    robot,
    rot_zyx,
)
from test_planner_support import euler_rates as reference_euler_rates

from sim_bridge.control import kernels, phases, point_stance
from sim_bridge.control.force_qp import FRICTION_ROWS, NORMAL_ROW, ROLLING_ROW, ForceQP
from sim_bridge.plan_gate import seed_residuals
from srb_jump_planner import contact as ct
from srb_jump_planner import dynamics, formulation
from srb_jump_planner import rotation as rt
from srb_jump_planner.dynamics import SEED_ROWS, SrbModel

PLANS = [(DEFAULT, "fatrop", "condensed"), (FORWARD, "fatrop", "condensed"),
         (TURN, "fatrop", "condensed"), (FORWARD, "ipopt", "seed")]
PLAN_IDS = ["vertical", "forward", "turn", "forward-seed"]
N = 40  # random samples per check


def _rng(seed=0):
    return np.random.default_rng(seed)


def _angles(rng, n=N):
    """Random ZYX angles away from the pitch singularity."""
    return rng.uniform(-1.2, 1.2, size=(n, 3)) * [2.0, 1.0, 2.5]


def _symbolic(fn, shapes, **constants):
    """A casadi Function of `fn` on SX inputs of `shapes`, and the names of its outputs.

    Outputs are flattened to columns; names are those of a dict result (else None).
    """
    syms = [ca.SX.sym(f"x{i}", *s) for i, s in enumerate(shapes)]
    out = fn(*syms, **constants)
    outs = list(out.values()) if isinstance(out, dict) else (
        list(out) if isinstance(out, (list, tuple)) else [out])
    f = ca.Function("kernel", syms, [ca.densify(ca.reshape(o, -1, 1)) for o in outs])
    return f, (list(out) if isinstance(out, dict) else None)


def _columns(x):
    """(N, ...) samples as the (size, N) columns a mapped Function takes (row-major)."""
    x = np.asarray(x, dtype=float)
    return x.reshape(x.shape[0], -1).T


def _agree(numeric, symbolic, what=""):
    np.testing.assert_allclose(np.asarray(symbolic), np.asarray(numeric), rtol=1e-12,
                               atol=1e-12, err_msg=what)


# ---- both dialects, one definition ---------------------------------------------------------

@pytest.mark.parametrize("name", ["rotation_zyx", "euler_rate_matrix", "euler_rate_inverse"])
def test_rotation_matrices_agree_in_both_dialects(name):
    fn = getattr(rt, name)
    e = _angles(_rng(1))
    f, _ = _symbolic(lambda a: fn(a).T, [(3, 1)])   # column-major reshape of Rᵀ: rows of R
    _agree(fn(e).reshape(N, 9).T, f.map(N)(_columns(e)))


def test_rotation_is_the_independent_reference():
    e = _angles(_rng(2))
    np.testing.assert_allclose(rt.rotation_zyx(e), [rot_zyx(a) for a in e], atol=1e-15)
    w = _rng(3).normal(size=(N, 3))
    np.testing.assert_allclose(rt.euler_rates(e, w),
                               [reference_euler_rates(a, v) for a, v in zip(e, w)], atol=1e-12)
    # E and T are inverses.
    np.testing.assert_allclose(rt.euler_rate_matrix(e) @ rt.euler_rate_inverse(e),
                               np.broadcast_to(np.eye(3), (N, 3, 3)), atol=1e-12)


def test_euler_rates_agree_in_both_dialects():
    rng = _rng(4)
    e, w = _angles(rng), rng.normal(size=(N, 3))
    f, _ = _symbolic(rt.euler_rates, [(3, 1), (3, 1)])
    _agree(rt.euler_rates(e, w).T, f.map(N)(_columns(e), _columns(w)))


def _knots(rng, c, attitude=True):
    names = ("pos", "vel", "acc") + (("euler", "omega", "omega_dot") if attitude else ())
    knot = {n: rng.normal(size=(N, 3)) for n in names}
    prev = {n: rng.normal(size=(N, 3)) for n in ("pos", "vel") + (
        ("euler", "omega") if attitude else ())}
    for blocks in (knot, prev):
        if attitude:
            blocks["euler"] = _angles(rng)
    forces = rng.normal(size=(N, c, 3)) * 50
    points = rng.normal(size=(N, c, 3)) * 0.2
    dt = rng.uniform(0.005, 0.03, size=N)
    return knot, prev, forces, points, dt


@pytest.mark.parametrize("attitude", [True, False], ids=["srb", "xyz"])
@pytest.mark.parametrize("contacts", [2, 4])
def test_seed_residual_agrees_in_both_dialects(attitude, contacts):
    rng = _rng(5 + contacts)
    r = robot()
    body = dict(mass=r.mass, inertia=r.inertia_matrix, gravity=r.gravity_vector)
    knot, prev, forces, points, dt = _knots(rng, contacts, attitude)
    numeric = dynamics.seed_residual(knot, prev, forces, points, dt, **body)
    kn, pn = list(knot), list(prev)

    def fn(*x, **kw):
        k = dict(zip(kn, x[:len(kn)]))
        p = dict(zip(pn, x[len(kn):len(kn) + len(pn)]))
        return dynamics.seed_residual(k, p, *x[len(kn) + len(pn):], **kw)

    shapes = [(3, 1)] * (len(kn) + len(pn)) + [(3 * contacts, 1)] * 2 + [(1, 1)]
    f, names = _symbolic(fn, shapes, **body)
    args = [_columns(knot[n]) for n in kn] + [_columns(prev[n]) for n in pn] + [
        _columns(forces), _columns(points), dt[None, :]]
    out = f.map(N)(*args)
    out = out if isinstance(out, (list, tuple)) else [out]
    assert set(names) == ({"eq1", "eq2", "eq3", "eq4", "eq5_7", "eq6"} if attitude
                          else {"eq1", "eq3", "eq6"})
    for name, sym in zip(names, out):
        _agree(numeric[name].T, sym, name)


@pytest.mark.parametrize("attitude", [True, False], ids=["srb", "xyz"])
def test_shooting_step_agrees_in_both_dialects_and_with_the_seed_form(attitude):
    rng = _rng(11)
    r = robot()
    body = dict(mass=r.mass, inertia=r.inertia_matrix, gravity=r.gravity_vector)
    names = ("pos", "vel") + (("euler", "omega") if attitude else ())
    state = {n: rng.normal(size=(N, 3)) for n in names}
    if attitude:
        state["euler"] = _angles(rng)
    forces = rng.normal(size=(N, 2, 3)) * 50
    points = rng.normal(size=(N, 2, 3)) * 0.2
    rate = rng.normal(size=(N, 3)) if attitude else None
    dt = rng.uniform(0.005, 0.03, size=N)
    numeric = dynamics.shooting_step(state, forces, rate, points, dt, **body)

    def fn(*x, **kw):
        s = dict(zip(names, x[:len(names)]))
        rest = x[len(names):]
        if not attitude:
            rest = (rest[0], None) + tuple(rest[1:])
        return dynamics.shooting_step(s, *rest, **kw)

    shapes = [(3, 1)] * len(names) + [(6, 1)] + ([(3, 1)] if attitude else []) + [(6, 1),
                                                                                   (1, 1)]
    f, outs = _symbolic(fn, shapes, **body)
    args = [_columns(state[n]) for n in names] + [_columns(forces)] + (
        [_columns(rate)] if attitude else []) + [_columns(points), dt[None, :]]
    sym = f.map(N)(*args)
    for name, value in zip(outs, sym if isinstance(sym, (list, tuple)) else [sym]):
        _agree(numeric[name].T, value, name)

    # The step's next knot satisfies the seed form's Eqs 1, 3-7 exactly, and its implicit rows
    # are Eq 2 in body axes: R(α(k-1))ᵀ times the seed form's eq2 residual.
    knot = {n: numeric[n] for n in ("pos", "vel", "acc") + (
        ("euler", "omega", "omega_dot") if attitude else ())}
    res = dynamics.seed_residual(knot, state, forces, points, dt, **body)
    for eq in ("eq1", "eq3", "eq4", "eq5_7", "eq6"):
        if eq in res:
            np.testing.assert_allclose(res[eq], 0.0, atol=1e-10, err_msg=eq)
    if attitude:
        body_axes = np.einsum("nji,nj->ni", rt.rotation_zyx(state["euler"]), res["eq2"])
        np.testing.assert_allclose(numeric["implicit"], body_axes, atol=1e-9)


def test_contact_expressions_agree_in_both_dialects():
    rng = _rng(12)
    f = rng.normal(size=(N, 3)) * 40
    h = np.stack(ct.heading(rng.uniform(-np.pi, np.pi, N)), axis=-1)
    p, q = rng.normal(size=(N, 3)), rng.normal(size=(N, 3))
    e = _angles(rng)
    roll, dt = rng.normal(size=N), rng.uniform(0.005, 0.03, size=N)
    cases = {  # name: (function, input shapes of one sample, N samples of each input)
        "friction_pyramid": (lambda x: ct.friction_pyramid(x, 0.8), [(3, 1)], [f]),
        "normal_force": (ct.normal_force, [(3, 1)], [f]),
        "rolling_force": (ct.rolling_force, [(3, 1), (2, 1)], [f, h]),
        "body_offset": (lambda x, y, a: ct.body_offset(x, y, rt.rotation_zyx(a)),
                        [(3, 1)] * 3, [p, q, e]),
        "body_offset_xyz": (ct.body_offset, [(3, 1)] * 2, [p, q]),
        "rolled_point": (ct.rolled_point, [(3, 1), (1, 1), (2, 1)], [p, roll, h]),
        "roll_and_slip": (ct.roll_and_slip, [(3, 1), (2, 1)], [p, h]),
        "rolling_speed": (ct.rolling_speed, [(1, 1), (1, 1)], [roll, dt]),
        "ground_height": (ct.ground_height, [(3, 1)], [p]),
    }
    for name, (fn, shapes, values) in cases.items():
        f_sym, _ = _symbolic(fn, shapes)
        sym = f_sym.map(N)(*[_columns(v) if v.ndim > 1 else v[None, :] for v in values])
        numeric = fn(*values)
        if isinstance(numeric, tuple):  # several outputs
            for x, y in zip(numeric, sym):
                _agree(np.reshape(x, (N, -1)).T, y, name)
        else:
            _agree(np.reshape(numeric, (N, -1)).T, sym, name)


def test_quaternion_helpers():
    rng = _rng(13)
    e = _angles(rng)
    q = np.array([rt.euler_zyx_to_quat(a) for a in e])
    np.testing.assert_allclose(rt.quat_to_euler_zyx(q), e, atol=1e-12)
    np.testing.assert_allclose(rt.quat_to_euler_zyx(q[0]), e[0], atol=1e-12)
    # attitude_error: the rotation vector of R_des R_curᵀ for small errors.
    for a in e[:10]:
        d = rng.normal(size=3) * 1e-3
        small = rt.attitude_error(a + d, a)
        rot = rt.rotation_zyx(a + d) @ rt.rotation_zyx(a).T
        axis = 0.5 * np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0],
                               rot[1, 0] - rot[0, 1]])
        np.testing.assert_allclose(small, axis, atol=1e-8)
    # The controllers use the one definition, in its forms for one value: the same numbers
    # (compiled: to round-off).
    assert phases.kernels is point_stance.kernels
    for a in e:
        d = rng.normal(size=3) * 0.1
        want = rt.attitude_error(a + d, a)
        np.testing.assert_array_equal(rt.attitude_error_single(a + d, a), want)
        np.testing.assert_array_equal(kernels.plain(kernels.attitude_error)(a + d, a), want)
        np.testing.assert_allclose(kernels.attitude_error(a + d, a), want, rtol=0, atol=1e-15)


# ---- real plans obey the kernel, and the consumers are the kernel --------------------------

@pytest.fixture(scope="module", params=PLANS, ids=PLAN_IDS)
def solved(request):
    req, solver, form = request.param
    return plan(req, solver, form)


def test_plans_satisfy_the_kernel_dynamics(solved):
    res = seed_residuals(solved)
    assert np.abs(res["eq2"]).max() < 1e-6
    for eq in ("eq1", "eq3", "eq4", "eq5_7", "eq6"):
        assert np.abs(res[eq]).max() < 1e-7, eq


def test_gate_residuals_are_the_kernel_residual(solved):
    # The gate's vectorised residuals equal the planner's CasADi residual Function at every
    # knot: one definition, two dialects.
    p, r = solved, robot()
    model = SrbModel(r)
    n = p.n_knots
    args = [p.acceleration, p.omega_dot, p.velocity[1:], p.omega[1:], p.position[1:],
            p.euler[1:], p.forces, p.velocity[:-1], p.omega[:-1], p.position[:-1],
            p.euler[:-1], p.foot_positions]
    sym = np.asarray(model.residual.map(n)(*[_columns(a) for a in args],
                                           np.diff(p.t)[None, :]))
    gate = seed_residuals(p, mass=r.mass, inertia=r.inertia_matrix, gravity=r.gravity_vector)
    numeric = np.concatenate([gate[eq] for eq in SEED_ROWS], axis=1).T
    np.testing.assert_allclose(numeric, sym, rtol=1e-12, atol=1e-12)


def test_plans_satisfy_the_kernel_contact_constraints(solved):
    p, r = solved, robot()
    on = p.in_contact
    tol = 1e-6
    f = p.forces[on]
    assert ct.friction_pyramid(f, r.friction).max() <= ct.FRICTION.upper + tol
    lo, hi = ct.normal_bound(r.max_normal_force)
    assert lo - tol <= ct.normal_force(f).min() and ct.normal_force(f).max() <= hi + tol
    heads = np.array([heading(p, k) for k in range(1, p.n_knots + 1)])
    along = ct.rolling_force(p.forces, heads[:, None, :])[on]
    lo, hi = ct.rolling_force_bound(r.max_rolling_force)
    assert lo - tol <= along.min() and along.max() <= hi + tol
    # Reach in body axes of each knot, and contact points on the ground.
    rel = ct.body_offset(p.foot_positions, p.position[1:, None, :],
                         rt.rotation_zyx(p.euler[1:])[:, None])
    for i, c in enumerate(r.contacts):
        lo, hi = ct.reach_bound(c)
        assert np.all(rel[on[:, i], i] >= lo - tol) and np.all(rel[on[:, i], i] <= hi + tol)
    assert np.abs(ct.ground_height(p.foot_positions)).max() < tol
    # Wheels roll along the heading without slipping, no faster than the wheel allows.
    step = np.diff(p.foot_positions, axis=0)
    stance = (on[1:] & on[:-1]) & (p.phase_index[1:] == p.phase_index[:-1])[:, None]
    roll, side = ct.roll_and_slip(step, heads[1:, None, :])
    assert np.abs(side[stance]).max() < tol
    speed = ct.rolling_speed(roll, np.diff(p.t)[1:, None])[stance]
    lo, hi = ct.rolling_speed_bound(r.max_rolling_speed)
    assert lo - tol <= speed.min() and speed.max() <= hi + tol


def test_formulation_rows_are_the_kernel():
    r = robot()
    rng = _rng(14)
    force, head = ca.SX.sym("f", 6), ca.SX.sym("h", 2)
    pos, euler, feet = ca.SX.sym("p", 3), ca.SX.sym("e", 3), ca.SX.sym("c", 6)
    on = [True, True]
    fams = {rows.family: rows for rows in formulation.force_families(r, force, on, head)}
    fams.update({rows.family: rows for rows in formulation.reach_box(r, pos, euler, feet, on)})
    f = ca.Function("rows", [force, head, pos, euler, feet],
                    [fams[k].expr for k in ("friction", "normal_force", "rolling_force",
                                            "reach")])
    for _ in range(20):
        fv, yaw = rng.normal(size=(2, 3)) * 40, rng.uniform(-np.pi, np.pi)
        h = np.array(ct.heading(yaw))
        pv, ev, cv = rng.normal(size=3), _angles(rng, 1)[0], rng.normal(size=(2, 3))
        fric, normal, rolling, reach = (np.asarray(x).ravel() for x in f(
            fv.ravel(), h, pv, ev, cv.ravel()))
        _agree(ct.friction_pyramid(fv, r.friction).ravel(), fric)
        _agree(ct.normal_force(fv), normal)
        _agree(ct.rolling_force(fv, h), rolling)
        _agree(ct.body_offset(cv, pv, rt.rotation_zyx(ev)).ravel(), reach)
    np.testing.assert_array_equal(fams["friction"].lb, [ct.FRICTION.lower] * 8)
    np.testing.assert_array_equal(fams["friction"].ub, [ct.FRICTION.upper] * 8)
    np.testing.assert_array_equal(fams["normal_force"].ub,
                                  [ct.normal_bound(r.max_normal_force).upper] * 2)
    np.testing.assert_array_equal(fams["rolling_force"].lb,
                                  [ct.rolling_force_bound(r.max_rolling_force).lower] * 2)
    np.testing.assert_array_equal(fams["reach"].ub,
                                  np.concatenate([ct.reach_bound(c).upper for c in r.contacts]))


@pytest.mark.parametrize("contacts", [2, 4])
def test_force_qp_rows_are_the_kernel(contacts):
    r = robot()
    rng = _rng(15 + contacts)
    f_roll = rng.uniform(50, 100, size=contacts)
    qp = ForceQP(contacts, r.friction, r.max_normal_force, f_roll, 1.0, 10.0, 1e-3)
    on = np.ones(contacts, bool)
    on[0] = False
    points = [rng.normal(size=3) * 0.2 for _ in range(contacts)]
    share = np.tile([0.0, 0.0, r.mass * r.g / contacts], (contacts, 1))
    psi = 0.7
    qp.solve(points, np.concatenate([share.sum(0), np.zeros(3)]), share, on, psi, 2.0)
    a = qp.a_dense.reshape(contacts, -1, 3 * contacts)
    for _ in range(N):
        f = rng.normal(size=(contacts, 3)) * 40
        rows = a @ f.ravel()
        _agree(ct.friction_pyramid(f, r.friction), rows[:, FRICTION_ROWS])
        _agree(ct.normal_force(f), rows[:, NORMAL_ROW])
        _agree(ct.rolling_force(f, ct.heading(psi)), rows[:, ROLLING_ROW])
    lo, up = (x.reshape(contacts, -1) for x in qp.bounds(on, 2.0))
    assert np.all(lo[:, FRICTION_ROWS] == ct.FRICTION.lower)
    assert np.all(up[:, FRICTION_ROWS] == ct.FRICTION.upper)
    assert (lo[1:, NORMAL_ROW] == 2.0).all() and (up[1:, NORMAL_ROW] == r.max_normal_force).all()
    np.testing.assert_array_equal(up[1:, ROLLING_ROW], f_roll[1:])
    np.testing.assert_array_equal(lo[1:, ROLLING_ROW], -f_roll[1:])
    # A contact in swing carries no force.
    assert lo[0, NORMAL_ROW] == up[0, NORMAL_ROW] == 0.0
    assert lo[0, ROLLING_ROW] == up[0, ROLLING_ROW] == 0.0
