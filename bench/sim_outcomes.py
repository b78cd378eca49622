"""Jump outcomes of the simulator on fixed plans: record them, and compare a later run.

The plans are planned once (both robots: vertical, forward and turn jumps) and kept in a
folder, so that a comparison sees only the simulator change. Each plan runs nominal and
perturbed (mass, friction, initial tilt, sensor noise); each robot also stands for 3 s.

    .venv/bin/python bench/sim_outcomes.py --plans out/outcome_plans --out before.json
    .venv/bin/python bench/sim_outcomes.py --plans out/outcome_plans --out after.json \
        --compare before.json            # side by side, with the largest relative change

Exit code 1 when a success differs, or apex or landing differ by more than --tolerance
(relative) and 1e-6 m absolute.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from sim_bridge.runner import run_jump
from sim_bridge.simulation import Simulation

JUMPS = {
    "wheel_biped": (("vertical 0.10", {"height": 0.10}),
                    ("forward 0.20", {"height": 0.10, "forward": 0.20}),
                    ("turn 90 deg", {"height": 0.10, "yaw": float(np.pi / 2)})),
    "quadruped": (("vertical 0.15", {"height": 0.15}),
                  ("forward 0.30", {"height": 0.10, "forward": 0.30}),
                  ("turn 90 deg", {"height": 0.10, "yaw": float(np.pi / 2)})),
}
PERTURBATIONS = ("", "mass=1.06,friction=0.75,tilt=0.02,noise=1.0,seed=3")
FIELDS = ("success", "achieved_apex", "apex_error_rel", "landing_error", "max_abs_pitch",
          "max_abs_roll", "yaw_error", "settle_time_s", "final_position_error")
COMPARED = ("achieved_apex", "landing_error", "max_abs_pitch")


def plans(folder):
    """{(robot, case): plan file}, planned into `folder` the first time."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for robot_name, cases in JUMPS.items():
        planner = None
        for case, kw in cases:
            path = folder / f"{robot_name}_{case.replace(' ', '_')}.json"
            if not path.exists():
                if planner is None:
                    from srb_jump_planner.planner import JumpPlanner
                    from srb_jump_planner.planner_config import load_planner_config
                    from srb_jump_planner.robot import load_robot

                    planner = JumpPlanner(load_robot(robot_name), load_planner_config())
                planner.solve(planner.create_spec(**kw)).save_json(path)
            out[(robot_name, case)] = path
    return out


def stand(robot, seconds=3.0):
    """Final base state after standing `seconds` with noise and tilt (deterministic)."""
    sim = Simulation(robot=robot, perturb="noise=1.0,tilt=0.03,seed=1")
    t0 = time.perf_counter()
    sim.step_for(seconds)
    wall = time.perf_counter() - t0
    return {"qpos": sim.data.qpos.tolist(), "rtf": seconds / wall}


def record(folder):
    """Every outcome, keyed 'robot | case | perturbation'."""
    rows = {}
    for (robot, case), path in plans(folder).items():
        for pert in PERTURBATIONS:
            res = run_jump(str(path), perturb=pert, stand_time=0.5, settle_time=1.0,
                           keep_log=False).to_dict()
            key = f"{robot} | {case} | {'perturbed' if pert else 'nominal'}"
            rows[key] = {f: res.get(f) for f in FIELDS}
            rows[key]["rtf"] = res["real_time_factor"]
            rows[key]["qp_us"] = res["qp_solve_us_median"]
            print(f"{key}: {rows[key]}", file=sys.stderr)
    for robot in JUMPS:
        rows[f"{robot} | stand 3 s | perturbed"] = stand(robot)
    return rows


def _rel(a, b):
    if a is None or b is None:
        return 0.0 if a is b else float("inf")
    return abs(a - b) / max(abs(a), 1e-12)


def compare(before, after, tolerance):
    """Markdown table side by side; (text, ok)."""
    lines = ["| case | success | apex before / after [m] | landing before / after [mm] | "
             "max pitch before / after [deg] | largest relative change | RTF before / after |",
             "|---|---|---|---|---|---|---|"]
    ok = True
    for key, b in before.items():
        a = after.get(key)
        if a is None:
            lines.append(f"| {key} | missing | | | | | |")
            ok = False
            continue
        if "qpos" in b:
            dq = float(np.max(np.abs(np.subtract(a["qpos"], b["qpos"]))))
            lines.append(f"| {key} | - | final qpos max abs difference {dq:.2e} | | | | "
                         f"{b['rtf']:.1f} / {a['rtf']:.1f} |")
            continue
        worst = max(_rel(b[f], a[f]) for f in COMPARED)
        same = b["success"] == a["success"] and all(
            _rel(b[f], a[f]) <= tolerance or abs(b[f] - a[f]) <= 1e-6
            for f in ("achieved_apex", "landing_error"))
        ok = ok and same
        lines.append(
            f"| {key} | {b['success']} / {a['success']} | {b['achieved_apex']:.6f} / "
            f"{a['achieved_apex']:.6f} | {1e3 * b['landing_error']:.3f} / "
            f"{1e3 * a['landing_error']:.3f} | {np.degrees(b['max_abs_pitch']):.3f} / "
            f"{np.degrees(a['max_abs_pitch']):.3f} | {worst:.1e}{'' if same else ' (!)'} | "
            f"{b['rtf']:.1f} / {a['rtf']:.1f} |")
    return "\n".join(lines), ok


def main(argv=None):
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=Path, default=Path("out/outcome_plans"))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--compare", type=Path, help="outcomes of an earlier run")
    parser.add_argument("--tolerance", type=float, default=1e-6,
                        help="allowed relative change of apex and landing (default 1e-6)")
    args = parser.parse_args(argv)
    rows = record(args.plans)
    args.out.write_text(json.dumps(rows, indent=1))
    if args.compare:
        text, ok = compare(json.loads(args.compare.read_text()), rows, args.tolerance)
        print(text)
        return 0 if ok else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
