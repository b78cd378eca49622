"""How long the plan gate takes: real plans across the envelope, and refusals of bad ones.

Run: `.venv/bin/python bench/gate_bench.py [--repeat N]`. Prints the median, 95th percentile
and maximum of `PlanGate.check` per plan (a valid plan runs every check; a refused one stops
at the first that fails) and of sizing a 100 000-point raw message before it is decoded.
Target: a valid plan well under 10 ms, so that sim_node arms a plan within a control tick or
ten while it keeps balancing.
"""

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_bridge.plan_gate import PlanRejected  # noqa: E402
from sim_bridge.simulation import Simulation  # noqa: E402
from srb_jump_planner.planner import JumpPlanner  # noqa: E402
from srb_jump_planner.planner_config import load_planner_config  # noqa: E402
from srb_jump_planner.robot import load_robot  # noqa: E402

# The interpreted NLP, as the figures in RESULTS.md were measured: these benchmarks build
# NLPs of many settings, and each would compile once (bench/compiled_bench.py measures
# the compiled one).
os.environ.setdefault("SRB_JUMP_COMPILED_NLP", "off")

REQUESTS = [dict(height=h, forward=f) for h in (0.08, 0.14, 0.20) for f in (0.0, 0.15, 0.30)] + [
    dict(height=0.10, yaw=1.57), dict(height=0.08, lateral=0.10), dict(height=0.10, forward=-0.2)]


def stats(seconds):
    ms = np.asarray(seconds) * 1e3
    return f"median {np.median(ms):.2f} ms, p95 {np.percentile(ms, 95):.2f} ms, " \
           f"max {ms.max():.2f} ms (n={ms.size})"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="checks per plan")
    args = parser.parse_args()
    print(f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, load {os.getloadavg()[0]:.2f}")
    sim = Simulation()
    planner = JumpPlanner(load_robot("wheel_biped"), load_planner_config())
    plans = [planner.solve(planner.create_spec(**r)).to_dict() for r in REQUESTS]
    valid, refused = [], []
    for plan in plans:
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            sim.gate.check(plan)
            valid.append(time.perf_counter() - t0)
        bad = json.loads(json.dumps(plan))
        bad["foot_positions"][len(bad["t"]) // 2][0][0] += 1.5  # a wheel far out of reach
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            try:
                sim.gate.check(bad)
            except PlanRejected:
                pass
            refused.append(time.perf_counter() - t0)
    print(f"valid plans ({len(plans)} of the envelope): {stats(valid)}")
    print(f"refused plans (a contact out of reach): {stats(refused)}")
    sizes = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        try:
            sim.gate.check_message_size("huge", 0, 31_000_000)
        except PlanRejected:
            pass
        sizes.append(time.perf_counter() - t0)
    print(f"a 31 MB raw message sized before decoding: {stats(sizes)}")


if __name__ == "__main__":
    main()
