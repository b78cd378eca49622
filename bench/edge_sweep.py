"""A perturbed sweep at the envelope's new edge, graded by the widened envelope's criteria.

One request (default: height 0.20 m, forward 0.40 m, stand 0.18 m, the wheel biped) is planned
once and simulated N times (default 50) with `srb-jump sweep`, each run perturbed: mass and
inertia x U(0.9, 1.1), friction U(0.6, 1.2), initial pitch U(-2, 2) deg, sensor noise 1.0. A run
passes by `bench/wide_envelope.py`'s criteria: fatrop without fallback, no fall, apex within
5 % (5 mm below 0.10 m), landing within 2 cm, |pitch| and |roll| <= 15 deg, settled within 2 s.

    .venv/bin/python bench/edge_sweep.py --formulation kinodynamic            # print
    .venv/bin/python bench/edge_sweep.py --formulation kinodynamic --write    # and RESULTS.md
    .venv/bin/python bench/edge_sweep.py --samples 4                         # check the script

--write replaces the section "## Perturbed sweep at the edge: ROBOT, FORMULATION" of
bench/RESULTS.md (added at the end the first time).
"""

import argparse
import tempfile
import time
from pathlib import Path

import yaml
from envelope import envelope_row, machine_line, sim_result
from planner_bench import write_section
from wide_envelope import RESULTS, classify

from srb_jump_apps.sweep.cli import run_command as run_sweep
from srb_jump_planner.robot import load_robot

FLOOR = 47      # passes of 50 (issue floor), scaled to the sample count
FLOOR_OF = 50


def run(robot_name, formulation, height, forward, stand, samples, seed=0, workers=2,
        sim_config=None):
    """The classified rows (one per perturbed run), each with its perturbation.

    sim_config: a controller YAML over config/sim.yaml (None: the shipped settings).
    """
    robot = load_robot(robot_name)
    with tempfile.TemporaryDirectory(prefix="edge_sweep_") as tmp:
        config = Path(tmp) / "planner.yaml"
        config.write_text(yaml.safe_dump({"formulation": formulation, "robot": robot_name}))
        out = Path(tmp) / "sweep"
        options = ["--height", repr(height), f"--forward={forward!r}", "--stand-height",
                   repr(stand), "--robot", robot_name, "--config", str(config),
                   "--perturb-samples", str(samples), "--mass", "0.9:1.1", "--friction",
                   "0.6:1.2", "--tilt=-0.035:0.035", "--noise", "1.0", "--seed", str(seed),
                   "--workers", str(workers), "--save-plans", "--quiet"]
        if sim_config:
            options += ["--sim-config", str(sim_config)]
        rows = []
        for row in run_sweep(options, out):
            r = envelope_row(row, out / "plans", robot.max_normal_force)
            if "plan_error" not in r:
                r["sim"] = sim_result(row)
            r["perturb_text"] = row.get("perturb_text", "")
            rows.append(classify(r))
    return rows


def section(rows, args, elapsed):
    """The Markdown section of RESULTS.md."""
    passed = sum(r["verdict"] == "pass" for r in rows)
    floor = -(-FLOOR * len(rows) // FLOOR_OF)
    command = (f".venv/bin/python bench/edge_sweep.py --robot {args.robot} --formulation "
               f"{args.formulation} --write")
    lines = [f"## Perturbed sweep at the edge: {args.robot}, {args.formulation}", "",
             f"{machine_line(command)} Run time {elapsed:.0f} s.", "",
             f"Height {args.height} m, forward {args.forward} m, stand {args.stand} m; "
             f"{len(rows)} runs: mass x U(0.9, 1.1), friction U(0.6, 1.2), tilt U(-2, 2) deg, "
             "noise 1.0. Criteria as in the widened envelope.", "",
             f"**{passed} of {len(rows)} pass (floor {floor}): "
             f"{'met' if passed >= floor else 'not met'}.**", ""]
    failed = [r for r in rows if r["verdict"] != "pass"]
    if failed:
        lines.append("Failed runs:")
        lines += [f"- `{r['perturb_text']}`: {'; '.join(r['reasons'])}" for r in failed]
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default="wheel_biped")
    ap.add_argument("--formulation", default="kinodynamic")
    ap.add_argument("--height", type=float, default=0.20)
    ap.add_argument("--forward", type=float, default=0.40)
    ap.add_argument("--stand", type=float, default=0.18)
    ap.add_argument("--samples", type=int, default=FLOOR_OF)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--sim-config", metavar="YAML", help="controller settings over "
                    "config/sim.yaml (not with --write: the section records the shipped ones)")
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args(argv)
    if args.write and args.sim_config:
        ap.error("--write records the shipped controller settings: drop --sim-config")
    t0 = time.perf_counter()
    rows = run(args.robot, args.formulation, args.height, args.forward, args.stand,
               args.samples, args.seed, args.workers, args.sim_config)
    text = section(rows, args, time.perf_counter() - t0)
    print(text)
    if args.write:
        write_section(text, f"## Perturbed sweep at the edge: {args.robot}, {args.formulation}",
                      RESULTS)


if __name__ == "__main__":
    main()
