"""The contact-force QP (OSQP): forces that best produce a desired wrench about the CoM."""

import time

import numpy as np
import osqp
import scipy.sparse as sp

from srb_jump_planner.rotation import skew


class ForceQP:
    """Contact-force QP, built once and re-parameterised every tick.

    min |A f - b|^2_W + w_plan |f - f_plan|^2 over the C contact forces f (world frame),
    s.t. friction pyramid |f_x|, |f_y| <= mu f_z, f_min <= f_z <= f_max (0 in swing), and the
    force along each contact's rolling direction bounded by f_roll[i] (a wheel's torque /
    radius; infinite for a point foot).
    """

    def __init__(self, n_contacts, mu, f_max, f_roll, w_force, w_torque, w_plan):
        self.c = n_contacts
        self.mu, self.f_max = mu, f_max
        self.f_roll = np.broadcast_to(np.asarray(f_roll, dtype=float), (n_contacts,)).copy()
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
            amat[3:6, 3 * i:3 * i + 3] = skew(r)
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
                lo[o + 5], up[o + 5] = -self.f_roll[i], self.f_roll[i]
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
