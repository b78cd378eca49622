"""The contact-force QP: forces that best produce a desired wrench about the CoM.

Two solvers: DAQP (the default, a dual active-set method: exact on these few variables, about
10x faster than OSQP here; a tick whose unconstrained minimiser is feasible, as standing mostly
is, takes that instead, `kernels.unconstrained_qp`) and OSQP (operator splitting, to its
tolerance). Both keep one workspace for the run and get new numbers every tick.
bench/qp_bench.py compares them and other dense solvers on the QPs of recorded jumps.
"""

import math
import time

import numpy as np
import scipy.sparse as sp

from sim_bridge.control import kernels
from srb_jump_planner import contact as ct

# Constraint rows of contact i start at ROWS_PER_CONTACT i: friction pyramid, normal force,
# rolling force.
FRICTION_ROWS, NORMAL_ROW, ROLLING_ROW, ROWS_PER_CONTACT = slice(0, 4), 4, 5, 6
SOLVERS = ("daqp", "osqp")


class OsqpSolver:
    """OSQP with a fixed sparsity pattern: only the values of P, q, A, l, u change."""

    name = "osqp"

    def __init__(self, a_dense, lo, up):
        import osqp

        nv = a_dense.shape[1]
        # CSC order of the upper triangle of P (column-major) and of A's non-zeros.
        cols, rws = [], []
        for j in range(nv):
            for i in range(j + 1):
                rws.append(i)
                cols.append(j)
        self.p_order = (np.array(rws), np.array(cols))
        a_mat = sp.csc_matrix(a_dense)
        a_coo = a_mat.tocoo()
        order = np.lexsort((a_coo.row, a_coo.col))
        self.a_order = (a_coo.row[order], a_coo.col[order])
        self.solver = osqp.OSQP()
        self.solver.setup(P=sp.csc_matrix(np.triu(np.ones((nv, nv)))), q=np.zeros(nv),
                          A=a_mat, l=lo, u=up, verbose=False, eps_abs=1e-5, eps_rel=1e-5,
                          polishing=False, warm_starting=True, max_iter=400,
                          adaptive_rho=True)

    def solve(self, p, q, a, lo, up):
        """(x or None, status text) of the QP min x'Px/2 + q'x, lo <= A x <= up."""
        self.solver.update(Px=p[self.p_order], q=q, Ax=a[self.a_order], l=lo, u=up)
        res = self.solver.solve(raise_error=False)
        return res.x, res.info.status


class DaqpSolver:
    """DAQP on the dense problem; rows with equal bounds are equalities (a swing contact)."""

    name = "daqp"
    STATUS = {1: "solved", 2: "solved (soft constraints violated)", -1: "infeasible",
              -2: "cycling", -3: "unbounded", -4: "iteration limit", -5: "not convex",
              -6: "initial working set overdetermined"}

    def __init__(self, a_dense, lo, up):
        import daqp

        nv = a_dense.shape[1]
        self.model = daqp.Model()
        self.model.setup(np.eye(nv), np.zeros(nv), a_dense.copy(), up.copy(), lo.copy(),
                         self._sense(lo, up))
        self._bounds = (lo, up)

    @staticmethod
    def _sense(lo, up):
        return np.where(lo == up, 5, 0).astype(np.int32)

    def solve(self, p, q, a, lo, up):
        """(x or None, status text) of the QP min x'Px/2 + q'x, lo <= A x <= up."""
        if lo is not self._bounds[0] or up is not self._bounds[1]:
            # The bounds are cached per contact pattern (ForceQP.bounds): an identity check
            # tells a new pattern, and its equality rows.
            self._bounds = (lo, up)
            self.model.update(H=p, f=q, A=a, bupper=up, blower=lo, sense=self._sense(lo, up))
        else:
            self.model.update(H=p, f=q, A=a)
        x, _, flag, _ = self.model.solve()
        return (x if flag > 0 else None), self.STATUS.get(flag, f"exit flag {flag}")


def make_solver(name, a_dense, lo, up):
    """The QP solver `name` (one of SOLVERS) set up on the constraint rows' pattern."""
    if name == "daqp":
        return DaqpSolver(a_dense, lo, up)
    if name == "osqp":
        return OsqpSolver(a_dense, lo, up)
    raise ValueError(f"force QP: solver '{name}' is not one of {', '.join(SOLVERS)}")


class ForceQP:
    """Contact-force QP, built once and re-parameterised every tick.

    min |A f - b|^2_W + w_plan |f - f_plan|^2 over the C contact forces f (world frame),
    s.t. the planner's contact constraints (`srb_jump_planner.contact`): friction pyramid,
    f_min <= f_z <= f_max (0 in swing), and the force along each contact's rolling direction
    bounded by f_roll[i] (a wheel's torque / radius; infinite for a point foot).

    The constraint rows are the kernel's expressions evaluated on unit forces: each is linear
    in f, so its value on the j-th unit force is its coefficient of f_j.
    solver: "daqp" or "osqp" (`SOLVERS`).
    """

    def __init__(self, n_contacts, mu, f_max, f_roll, w_force, w_torque, w_plan, solver="daqp"):
        if solver not in SOLVERS:
            raise ValueError(f"force QP: solver '{solver}' is not one of {', '.join(SOLVERS)}")
        self.c = n_contacts
        self.mu, self.f_max = mu, f_max
        self.f_roll = np.broadcast_to(np.asarray(f_roll, dtype=float), (n_contacts,)).copy()
        self.w = np.array([w_force] * 3 + [w_torque] * 3)
        self.w_plan = w_plan
        nv = 3 * n_contacts
        # Wrench of the forces: their sum (constant here) and their moments (set per tick).
        self.wrench_map = np.zeros((6, nv))
        self.wrench_map[0:3] = np.tile(np.eye(3), n_contacts)
        # The moment rows are the skew matrices of the lever arms r_i, side by side:
        # wrench_map[3 + a, 3 i + b] = sign * r_i[component].
        rows, cols, comp, sign = [], [], [], []
        for i in range(n_contacts):
            for a, b, k, s in ((0, 1, 2, -1.0), (0, 2, 1, 1.0), (1, 0, 2, 1.0),
                               (1, 2, 0, -1.0), (2, 0, 1, -1.0), (2, 1, 0, 1.0)):
                rows.append(3 + a)
                cols.append(3 * i + b)
                comp.append(3 * i + k)
                sign.append(s)
        self._moment_at = (np.array(rows), np.array(cols))
        self._moment_of = np.array(comp)
        self._moment_sign = np.array(sign)
        self.plan_hessian = w_plan * np.eye(nv)
        # unit[i, a, j]: component a of contact i's force when f is the j-th unit vector.
        unit = np.eye(nv).reshape(n_contacts, 3, nv)
        self.unit = [unit[:, a] for a in range(3)]                      # components (C, nv)
        rows = np.zeros((n_contacts, ROWS_PER_CONTACT, nv))
        rows[:, FRICTION_ROWS] = np.moveaxis(ct.friction_pyramid(self.unit, mu), -1, 1)
        rows[:, NORMAL_ROW] = ct.normal_force(self.unit)
        rows[:, ROLLING_ROW] = ct.rolling_force(self.unit, (1.0, 1.0))  # pattern; set per tick
        self.a_dense = rows.reshape(ROWS_PER_CONTACT * n_contacts, nv)
        self.rolling_rows = self.a_dense[ROLLING_ROW::ROWS_PER_CONTACT]  # a view
        # Where the rolling rows hold the heading's x and y components.
        c = np.arange(n_contacts)
        self._rolling_x = (ROLLING_ROW + ROWS_PER_CONTACT * c, 3 * c)   # y: the next column
        n_rows = self.a_dense.shape[0]
        self.no_bounds = (np.full(n_rows, -np.inf), np.zeros(n_rows))
        self._bounds = {}
        self._amat = self.wrench_map.copy()
        self.solver = make_solver(solver, self.a_dense, *self.no_bounds)
        # A tick whose unconstrained minimiser is feasible takes it (its solution, which DAQP
        # gives to round-off; OSQP's tolerance would not).
        self.shortcut = solver == "daqp"
        self._pq = (np.zeros((nv, nv)), np.zeros(nv))
        self._kernel_args = (self._amat, self.w, self.plan_hessian, float(self.w_plan),
                             *self._moment_at, self._moment_of, self._moment_sign, self.a_dense,
                             *self._rolling_x)
        self.last_us = 0.0
        self.last_status = ""

    def problem(self, r_list, b, f_plan, in_contact, psi, f_min):
        """(P, q, A, l, u) of the tick: min f'Pf/2 + q'f, l <= A f <= u (dense, P symmetric).

        A is this object's `a_dense` (its rolling rows set to the heading psi); l and u are
        shared per contact pattern (`bounds`): read them, do not change them.
        """
        # The rolling direction is the measured heading: its row is set per tick
        # (ct.heading(psi)).
        psi = float(psi)
        p, q = kernels.qp_problem(self._amat, np.asarray(r_list, dtype=float), self.w,
                                  self.plan_hessian, np.asarray(b, dtype=float),
                                  np.asarray(f_plan, dtype=float), float(self.w_plan),
                                  *self._moment_at, self._moment_of, self._moment_sign,
                                  self.a_dense, *self._rolling_x, math.cos(psi), math.sin(psi))
        lo, up = self.bounds(in_contact, f_min)
        return p, q, self.a_dense, lo, up

    def solve(self, r_list, b, f_plan, in_contact, psi, f_min):
        """Forces (C x 3) that best produce the wrench b = [force; torque about the CoM]."""
        p, q, a, lo, up = self.problem(r_list, b, f_plan, in_contact, psi, f_min)
        t0 = time.perf_counter()
        x = np.empty(3 * self.c)
        ok = self.shortcut and kernels.unconstrained_qp(p, q, a, lo, up, x)
        return self._finish(p, q, lo, up, x, ok, f_plan, t0)

    def solve_fused(self, kernel, args, points, f_plan, in_contact, psi, f_min):
        """`solve` with the wrench, contact points and P, q made by one kernel call.

        kernel: kernels.standing_force_qp or kernels.tracking_force_qp; args: its arguments
        up to its geom_xpos, geoms and drop; points: filled with the contact points.
        `last_us` counts the kernel too.
        """
        lo, up = self.bounds(in_contact, f_min)
        psi = float(psi)
        x = np.empty(3 * self.c)
        p, q = self._pq   # filled here, copied by the solvers' updates
        t0 = time.perf_counter()
        ok = kernel(*args, points, f_plan, *self._kernel_args, math.cos(psi), math.sin(psi),
                    lo, up, p, q, x, self.shortcut)
        return self._finish(p, q, lo, up, x, ok, f_plan, t0)

    def _finish(self, p, q, lo, up, x, ok, f_plan, t0):
        if ok:   # the unconstrained minimiser, feasible: the solution
            self.last_status = "solved"
        else:
            x, self.last_status = self.solver.solve(p, q, self.a_dense, lo, up)
            if x is None or not math.isfinite(float(x.sum())):  # a NaN or inf anywhere
                x = f_plan.reshape(-1)
        self.last_us = (time.perf_counter() - t0) * 1e6
        return np.asarray(x).reshape(self.c, 3)

    def bounds(self, in_contact, f_min):
        """Row bounds (l, u) for the contacts in stance, from the kernel's bounds.

        Made once per contact pattern and f_min: a jump uses a handful of them.
        """
        if isinstance(in_contact, np.ndarray) and in_contact.dtype == bool:
            flags = in_contact.tobytes()
        else:
            flags = bytes(bool(on) for on in in_contact)
        cached = self._bounds.get((flags, f_min))
        if cached is not None:
            return cached
        key = (tuple(bool(on) for on in in_contact), f_min)
        lo = self.no_bounds[0].reshape(self.c, ROWS_PER_CONTACT).copy()
        up = self.no_bounds[1].reshape(self.c, ROWS_PER_CONTACT).copy()
        normal = ct.normal_bound(self.f_max, f_min)
        for i, on in enumerate(key[0]):
            lo[i, FRICTION_ROWS], up[i, FRICTION_ROWS] = ct.FRICTION
            if on:
                lo[i, NORMAL_ROW], up[i, NORMAL_ROW] = normal
                lo[i, ROLLING_ROW], up[i, ROLLING_ROW] = ct.rolling_force_bound(self.f_roll[i])
            else:  # swing: no force (the contact schedule)
                lo[i, NORMAL_ROW] = up[i, NORMAL_ROW] = 0.0
                lo[i, ROLLING_ROW] = up[i, ROLLING_ROW] = 0.0
        lo, up = lo.ravel(), up.ravel()
        if len(self._bounds) >= 64:  # f_min varies: keep the cache small
            self._bounds.clear()
        self._bounds[(flags, f_min)] = (lo, up)
        return lo, up
