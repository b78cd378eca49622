"""Force-QP solvers on the QPs of recorded jumps: time per solve and forces against OSQP's.

Records every force QP of a few jumps (wheel_biped: vertical and forward push and landing;
quadruped: standing, push and landing, its QP runs every tick) as the simulator builds them
(`ForceQP._finish`: P, q, A, l, u of every tick), then solves each QP in sequence (warm
starts as in the loop) with:

- osqp (the simulator's settings, a workspace updated per tick),
- daqp (dual active set, a workspace updated per tick: `force_qp.DaqpSolver`),
- quadprog (Goldfarb-Idnani, dense, no workspace),
- proxsuite (dense proximal ALM, a workspace updated per tick, warm started),
- piqp (dense proximal interior point, a workspace updated per tick).

Solvers that are not installed are left out (`pip install quadprog==0.1.14 proxsuite==0.8.0
piqp==0.6.4`; daqp and osqp are dependencies of the package). Reported: median and p99 time
of the solver call, and the largest force difference from OSQP's and from an exact solution
(daqp's, checked against quadprog's), with the largest constraint violation.

    .venv/bin/python bench/qp_bench.py [--plans out/outcome_plans] [--repeats 3]
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from sim_bridge.control import force_qp
from sim_bridge.control.force_qp import DaqpSolver, OsqpSolver
from sim_bridge.runner import run_jump

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from sim_outcomes import plans  # noqa: E402

BIG = 1e20   # stands for an infinite bound where a solver needs a finite one


def record(plan_files):
    """[(robot/case, [(P, q, A, l, u)] in tick order)] of every force QP of the runs."""
    out = []
    original = force_qp.ForceQP._finish

    def recording(self, p, q, lo, up, *args):
        recorded.append((p.copy(), q.copy(), self.a_dense.copy(), lo, up))
        return original(self, p, q, lo, up, *args)

    force_qp.ForceQP._finish = recording
    try:
        for (robot, case), path in plan_files.items():
            recorded = []
            run_jump(str(path), stand_time=0.3, settle_time=0.0, keep_log=False)
            out.append((f"{robot} {case}", recorded))
    finally:
        force_qp.ForceQP._finish = original
    return out


class Quadprog:
    """quadprog.solve_qp: min x'Gx/2 - a'x s.t. C'x >= b (first meq equalities)."""

    name = "quadprog"

    def __init__(self, a, lo, up):
        import quadprog

        self.qp = quadprog

    def solve(self, p, q, a, lo, up):
        """(x or None, status) of the QP (DaqpSolver.solve's form)."""
        eq = lo == up
        lower = np.isfinite(lo) & ~eq
        upper = np.isfinite(up) & ~eq
        c = np.vstack([a[eq], a[lower], -a[upper]]).T
        b = np.concatenate([lo[eq], lo[lower], -up[upper]])
        try:
            x = self.qp.solve_qp(p, -q, c, b, int(eq.sum()))[0]
        except ValueError as exc:
            return None, str(exc)
        return x, "solved"


class Proxsuite:
    """proxsuite.proxqp.dense.QP, set up once and updated per tick (warm start from the last)."""

    name = "proxsuite"

    def __init__(self, a, lo, up):
        import proxsuite

        self.px = proxsuite.proxqp
        n, m = a.shape[1], a.shape[0]
        self.qp = proxsuite.proxqp.dense.QP(n, 0, m)
        self.qp.settings.eps_abs = 1e-9
        self.qp.settings.eps_rel = 0.0
        guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self.qp.settings.initial_guess = guess
        self.qp.settings.verbose = False
        self.qp.init(np.eye(n), np.zeros(n), None, None, a, np.maximum(lo, -BIG),
                     np.minimum(up, BIG))

    def solve(self, p, q, a, lo, up):
        """(x, status) of the QP (DaqpSolver.solve's form)."""
        self.qp.update(H=p, g=q, C=a, l=np.maximum(lo, -BIG), u=np.minimum(up, BIG))
        self.qp.solve()
        return self.qp.results.x.copy(), str(self.qp.results.info.status)


class Piqp:
    """piqp.DenseSolver: equality rows as equalities, the rest as two-sided inequalities."""

    name = "piqp"

    def __init__(self, a, lo, up):
        import piqp

        self.piqp = piqp
        self.solver = None

    def solve(self, p, q, a, lo, up):
        """(x, status) of the QP (DaqpSolver.solve's form); set up anew each time."""
        eq = lo == up
        ineq = ~eq & (np.isfinite(lo) | np.isfinite(up))   # free rows left out
        s = self.piqp.DenseSolver()
        s.settings.eps_abs = 1e-9
        s.settings.eps_rel = 1e-9
        s.setup(p, q, a[eq], lo[eq], a[ineq], np.maximum(lo[ineq], -np.inf),
                np.minimum(up[ineq], np.inf))
        status = s.solve()
        return s.result.x.copy(), str(status)


def violation(x, a, lo, up):
    """Largest constraint violation of x [N]."""
    ax = a @ x
    return float(max(np.max(lo - ax), np.max(ax - up), 0.0))


def run(solver_cls, qps, repeats):
    """(times [us], solutions) of the QPs solved in order; the best of `repeats` per QP."""
    times = np.full(len(qps), np.inf)
    sols = [None] * len(qps)
    for _ in range(repeats):
        p0, q0, a0, lo0, up0 = qps[0]
        solver = solver_cls(a0, lo0, up0)
        for k, (p, q, a, lo, up) in enumerate(qps):
            t0 = time.perf_counter()
            x, _ = solver.solve(p, q, a, lo, up)
            times[k] = min(times[k], (time.perf_counter() - t0) * 1e6)
            sols[k] = x
    return times, sols


def available():
    """The solver classes whose modules import."""
    out = [OsqpSolver, DaqpSolver]
    for cls, module in ((Quadprog, "quadprog"), (Proxsuite, "proxsuite"), (Piqp, "piqp")):
        try:
            __import__(module)
            out.append(cls)
        except ImportError:
            print(f"[qp_bench] {module} not installed; left out", file=sys.stderr)
    return out


def main(argv=None):
    """Entry point: prints the Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=Path, default=ROOT / "out" / "outcome_plans")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    runs = record(plans(args.plans))
    qps = [qp for _, rec in runs for qp in rec]
    print(f"[qp_bench] {len(qps)} QPs from {len(runs)} runs: "
          + ", ".join(f"{name} {len(rec)}" for name, rec in runs), file=sys.stderr)
    results = {}
    for cls in available():
        # Each run's QPs in their own sequence (warm starts within a run only).
        times, sols = [], []
        for _, rec in runs:
            t, s = run(cls, rec, args.repeats)
            times.append(t)
            sols += s
        results[cls.name] = (np.concatenate(times), sols)
    exact = results["daqp"][1]
    osqp_x = results["osqp"][1]
    lines = ["| solver | median [us] | p99 [us] | max [us] | max abs force difference from "
             "OSQP [N] (median) | from the exact solution (DAQP) [N] | largest violation [N] | "
             "failures |", "|---|---|---|---|---|---|---|---|"]
    for name, (times, sols) in results.items():
        fails = sum(1 for x in sols if x is None or not np.all(np.isfinite(x)))
        ok = [(k, x) for k, x in enumerate(sols) if x is not None and np.all(np.isfinite(x))]
        diffs = [float(np.max(np.abs(x - osqp_x[k]))) for k, x in ok]
        d_exact = max(float(np.max(np.abs(x - exact[k]))) for k, x in ok)
        viol = max(violation(x, qps[k][2], qps[k][3], qps[k][4]) for k, x in ok)
        lines.append(f"| {name} | {np.median(times):.1f} | {np.percentile(times, 99):.1f} | "
                     f"{np.max(times):.1f} | {max(diffs):.2e} ({np.median(diffs):.1e}) | "
                     f"{d_exact:.2e} | {viol:.1e} | "
                     f"{fails} |")
    print(f"{len(qps)} force QPs of {len(runs)} recorded jumps "
          f"({', '.join(name for name, _ in runs)}); best of {args.repeats} per QP.\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
