"""The contact-force QP (OSQP): forces that best produce a desired wrench about the CoM."""

import time

import numpy as np
import osqp
import scipy.sparse as sp

from srb_jump_planner import contact as ct
from srb_jump_planner.rotation import skew

# Constraint rows of contact i start at ROWS_PER_CONTACT i: friction pyramid, normal force,
# rolling force.
FRICTION_ROWS, NORMAL_ROW, ROLLING_ROW, ROWS_PER_CONTACT = slice(0, 4), 4, 5, 6


class ForceQP:
    """Contact-force QP, built once and re-parameterised every tick.

    min |A f - b|^2_W + w_plan |f - f_plan|^2 over the C contact forces f (world frame),
    s.t. the planner's contact constraints (`srb_jump_planner.contact`): friction pyramid,
    f_min <= f_z <= f_max (0 in swing), and the force along each contact's rolling direction
    bounded by f_roll[i] (a wheel's torque / radius; infinite for a point foot).

    The constraint rows are the kernel's expressions evaluated on unit forces: each is linear
    in f, so its value on the j-th unit force is its coefficient of f_j.
    """

    def __init__(self, n_contacts, mu, f_max, f_roll, w_force, w_torque, w_plan):
        self.c = n_contacts
        self.mu, self.f_max = mu, f_max
        self.f_roll = np.broadcast_to(np.asarray(f_roll, dtype=float), (n_contacts,)).copy()
        self.w = np.array([w_force] * 3 + [w_torque] * 3)
        self.w_plan = w_plan
        nv = 3 * n_contacts
        # Wrench of the forces: their sum (constant here) and their moments (set per tick).
        self.wrench_map = np.zeros((6, nv))
        self.wrench_map[0:3] = np.tile(np.eye(3), n_contacts)
        self.plan_hessian = w_plan * np.eye(nv)
        # unit[i, a, j]: component a of contact i's force when f is the j-th unit vector.
        unit = np.eye(nv).reshape(n_contacts, 3, nv)
        self.unit = [unit[:, a] for a in range(3)]                      # components (C, nv)
        rows = np.zeros((n_contacts, ROWS_PER_CONTACT, nv))
        rows[:, FRICTION_ROWS] = np.moveaxis(ct.friction_pyramid(self.unit, mu), -1, 1)
        rows[:, NORMAL_ROW] = ct.normal_force(self.unit)
        rows[:, ROLLING_ROW] = ct.rolling_force(self.unit, (1.0, 1.0))  # pattern; set per tick
        self.a_dense = rows.reshape(ROWS_PER_CONTACT * n_contacts, nv)
        self.a_mat = sp.csc_matrix(self.a_dense)
        self.rolling_rows = self.a_dense[ROLLING_ROW::ROWS_PER_CONTACT]  # a view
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
        n_rows = self.a_dense.shape[0]
        self.no_bounds = (np.full(n_rows, -np.inf), np.zeros(n_rows))
        self._bounds = {}
        self.solver = osqp.OSQP()
        self.solver.setup(P=p0, q=np.zeros(nv), A=self.a_mat, l=self.no_bounds[0],
                          u=self.no_bounds[1],
                          verbose=False, eps_abs=1e-5, eps_rel=1e-5, polishing=False,
                          warm_starting=True, max_iter=400, adaptive_rho=True)
        self.last_us = 0.0
        self.last_status = ""

    def solve(self, r_list, b, f_plan, in_contact, psi, f_min):
        """Forces (C x 3) that best produce the wrench b = [force; torque about the CoM]."""
        amat = self.wrench_map.copy()
        for i, r in enumerate(r_list):
            amat[3:6, 3 * i:3 * i + 3] = skew(r)
        aw = amat.T * self.w
        p = 2.0 * (aw @ amat + self.plan_hessian)
        q = -2.0 * (aw @ b + self.w_plan * f_plan.reshape(-1))
        # The rolling direction is the measured heading: its row is set per tick.
        self.rolling_rows[:] = ct.rolling_force(self.unit, ct.heading(psi))
        lo, up = self.bounds(in_contact, f_min)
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

    def bounds(self, in_contact, f_min):
        """Row bounds (l, u) for the contacts in stance, from the kernel's bounds.

        Made once per contact pattern and f_min: a jump uses a handful of them.
        """
        key = (tuple(bool(on) for on in in_contact), f_min)
        cached = self._bounds.get(key)
        if cached is not None:
            return cached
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
        self._bounds[key] = (lo, up)
        return lo, up
