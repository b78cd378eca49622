"""Compile the simulator's numba kernels once, at set-up (tools/setup_env.sh).

numba compiles each kernel of sim_bridge/control/kernels.py on its first call (about 15 s in
all) and caches it beside the source. Without this step every process of a first run that
simulates before the cache is written compiles them again: the test suite's parallel workers
and nodes did, several minutes of CPU in all. One short jump per robot, with sensor noise,
calls every kernel.
"""

import os

os.environ.setdefault("SRB_JUMP_COMPILED_NLP", "off")   # a set-up compiles no NLP

from sim_bridge.runner import run_jump  # noqa: E402
from srb_jump_planner.planner import JumpPlanner  # noqa: E402
from srb_jump_planner.planner_config import load_planner_config  # noqa: E402
from srb_jump_planner.robot import load_robot  # noqa: E402


def main():
    """One jump per robot, simulated headless."""
    for name in ("wheel_biped", "quadruped"):
        planner = JumpPlanner(load_robot(name), load_planner_config())
        plan = planner.solve(planner.create_spec(height=0.10, forward=0.10))
        run_jump(plan, perturb="noise=1.0,seed=1", stand_time=0.2, settle_time=0.2,
                 keep_log=False)


if __name__ == "__main__":
    main()
