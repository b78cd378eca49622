"""Planner benchmark: solve times of the jump NLP (default jump, and a table over N).

Usage:
    .venv/bin/python bench/planner_bench.py                 # full run, prints markdown
    .venv/bin/python bench/planner_bench.py --quick         # fewer repeats
    .venv/bin/python bench/planner_bench.py --json out.json --update-results

Measures, for the default vertical jump (dt <= 10 ms):
  * first request including NLP construction (planner construction + one solve);
  * re-solve from the cold initial guess with the NLP already built (median, p90);
  * the naive baseline: seed formulation with IPOPT, NLP built and solved on every call;
and a table over N (about 50, 100, 200 knots) x solver x formulation with setup time, median
and p90 solve time, iterations, and the growth exponent of solve time with N.
"""

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from machine import cpu_model  # noqa: E402

from srb_jump_planner.planner import JumpPlanner  # noqa: E402
from srb_jump_planner.planner_config import load_planner_config  # noqa: E402
from srb_jump_planner.robot import load_robot  # noqa: E402

COMBOS = (("ipopt", "seed"), ("ipopt", "condensed"), ("fatrop", "condensed"))
RESULTS = ROOT / "bench" / "RESULTS.md"


def machine():
    """nproc, CPU model and load average of this machine."""
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {"nproc": os.cpu_count(), "cpu": cpu_model(), "python": platform.python_version(),
            "loadavg": [round(x, 2) for x in load]}


def stats(times):
    """Median and p90 of a list of seconds, in ms."""
    ms = np.asarray(times) * 1e3
    return float(np.median(ms)), float(np.percentile(ms, 90))


def fastest(times):
    """Minimum of a list of seconds, in ms: the least disturbed by other jobs."""
    return float(np.min(times) * 1e3)


def default_jump(robot, config, repeats, naive_repeats):
    """Numbers for the default vertical jump with the configured solver and formulation."""
    t0 = time.perf_counter()
    planner = JumpPlanner(robot, config, build_default=False)
    spec = planner.create_spec(height=0.10)
    plan = planner.solve(spec, warm_start=False)
    first = time.perf_counter() - t0
    # Cold re-solves with the built NLP: solver time and the whole solve() call (which adds
    # building the reference, guess and parameter vector, and unpacking the plan).
    solver_times, walls, iterations = [], [], []
    for _ in range(repeats):
        t = time.perf_counter()
        result = planner.solve(spec, warm_start=False)
        walls.append(time.perf_counter() - t)
        solver_times.append(result.solver["solve_time_s"])
        iterations.append(result.solver["iterations"])
    med, p90 = stats(solver_times)
    out = {"solver": config.solver, "formulation": config.formulation, "N": spec.n_knots,
           "takeoff_lift_m": spec.takeoff_lift, "rise_m": plan.metrics["rise"],
           "dt_ms": spec.dt * 1e3, "first_request_s": first,
           "setup_s": plan.solver["nlp_setup_time_s"], "resolve_median_ms": med,
           "resolve_p90_ms": p90, "resolve_min_ms": fastest(solver_times),
           "solve_call_median_ms": stats(walls)[0],
           "iterations": int(np.median(iterations)), "repeats": repeats}
    # Baseline: what a script does that builds the seed NLP and solves it with IPOPT on each
    # call (same SX expansion and options, so the ratio isolates build-once + solver choice).
    cfg = config.with_(solver="ipopt", formulation="seed")
    times = []
    for _ in range(naive_repeats):
        t = time.perf_counter()
        p = JumpPlanner(robot, cfg, build_default=False)
        p.solve(p.create_spec(height=0.10), warm_start=False)
        times.append(time.perf_counter() - t)
    # The same first request as a user sees it: a fresh `srb-jump plan` process (Python start,
    # imports, construction, one solve, no outputs).
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "srb_jump_planner.cli", "plan", "--height", "0.10",
                    "--quiet"], cwd=ROOT, check=True, capture_output=True)
    out["cli_process_s"] = time.perf_counter() - t
    out["naive_median_ms"] = stats(times)[0]
    out["naive_vs_resolve"] = stats(times)[0] / med
    out["naive_vs_first_request"] = stats(times)[0] / (first * 1e3)
    return out


def table(robot, config, repeats, targets=(50, 100, 200)):
    """Rows of the N x solver x formulation table."""
    # Duration of the default jump (the flight follows the flight rise over the take-off).
    base = JumpPlanner(robot, config, build_default=False).create_spec(height=0.10)
    total = base.push_duration + base.flight_duration + base.landing_duration
    rows = []
    for target in targets:
        dt_max = total / (target - 0.5)
        for solver, formulation in COMBOS:
            cfg = config.with_(solver=solver, formulation=formulation, fallback_solver=None)
            planner = JumpPlanner(robot, cfg, build_default=False)
            spec = planner.create_spec(height=0.10, dt_max=dt_max)
            t = time.perf_counter()
            planner.prepare(spec)
            setup = time.perf_counter() - t
            row = {"N_target": target, "N": spec.n_knots, "dt_ms": spec.dt * 1e3,
                   "solver": solver, "formulation": formulation, "setup_s": setup}
            try:
                plan = planner.solve(spec, repeat=repeats)
                med, p90 = stats(plan.solver["solve_times_s"])
                row.update(median_ms=med, p90_ms=p90, iterations=plan.solver["iterations"],
                           min_ms=fastest(plan.solver["solve_times_s"]), ok=True)
            except Exception as exc:  # a failed combination is a result, not a crash
                row.update(median_ms=float("nan"), p90_ms=float("nan"), iterations=-1,
                           min_ms=float("nan"),
                           ok=False, error=str(exc)[:120])
            rows.append(row)
            print(f"  N={row['N']:4d} {solver:6s} {formulation:9s} setup {setup:6.2f} s  "
                  f"median {row['median_ms']:8.1f} ms  p90 {row['p90_ms']:8.1f} ms  "
                  f"it {row['iterations']}", flush=True)
    growth = {}
    for solver, formulation in COMBOS:
        sel = [r for r in rows if r["solver"] == solver and r["formulation"] == formulation
               and r["ok"]]
        if len(sel) >= 2:
            # The fastest solve is the least disturbed by other jobs on the machine.
            slope = np.polyfit(np.log([r["N"] for r in sel]),
                               np.log([r["min_ms"] for r in sel]), 1)[0]
            growth[f"{solver}/{formulation}"] = float(slope)
    return rows, growth


def markdown(info, default, rows, growth):
    """The '## Planner' section of bench/RESULTS.md."""
    d = default
    lines = [
        "## Planner", "",
        f"`bench/planner_bench.py`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. "
        f"Machine: nproc {info['nproc']}, {info['cpu']}, Python {info['python']}, load average "
        f"{info['loadavg'][0]} at the end of the run (other jobs share the machine, so "
        "timings carry their noise).", "",
        f"Default vertical jump (apex 0.10 m above the stand height, take-off "
        f"{d['takeoff_lift_m'] * 100:.1f} cm above it, N = {d['N']}, dt = {d['dt_ms']:.2f} ms), "
        f"{d['solver']} / {d['formulation']} (config/planner.yaml):", "",
        "| quantity | value | floor |", "|---|---|---|",
        f"| re-solve from cold guess, NLP built: median | {d['resolve_median_ms']:.1f} ms | "
        "<= 25 ms |",
        f"| re-solve: p90 | {d['resolve_p90_ms']:.1f} ms | |",
        f"| re-solve: fastest of {d['repeats']} | {d['resolve_min_ms']:.1f} ms | |",
        f"| whole `solve()` call (adds guess and parameters): median | "
        f"{d['solve_call_median_ms']:.1f} ms | |",
        f"| iterations | {d['iterations']} | |",
        f"| first request incl. NLP construction | {d['first_request_s']:.2f} s | <= 1.5 s |",
        f"| same, as a fresh `srb-jump plan` process (Python start and imports too) | "
        f"{d['cli_process_s']:.2f} s | |",
        f"| naive baseline (seed, IPOPT, built + solved per call): median | "
        f"{d['naive_median_ms']:.0f} ms | |",
        f"| ratio naive / re-solve | {d['naive_vs_resolve']:.1f}x | |",
        f"| ratio naive / first request | {d['naive_vs_first_request']:.2f}x | |", "",
        "Solve time over N (default jump, cold start each solve; setup = NLP construction):",
        "", "| N | dt [ms] | solver | formulation | setup [s] | median [ms] | p90 [ms] | "
        "min [ms] | iterations |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        med = f"{r['median_ms']:.1f}" if r["ok"] else "failed"
        p90 = f"{r['p90_ms']:.1f}" if r["ok"] else "-"
        low = f"{r['min_ms']:.1f}" if r["ok"] else "-"
        lines.append(f"| {r['N']} | {r['dt_ms']:.2f} | {r['solver']} | {r['formulation']} | "
                     f"{r['setup_s']:.2f} | {med} | {p90} | {low} | {r['iterations']} |")
    lines += ["", "Growth of the fastest solve time with N (exponent of a power-law fit, "
              "1 = linear): " + ", ".join(f"{k} {v:.2f}" for k, v in growth.items()) + ".", ""]
    return "\n".join(lines)


def update_results(section):
    """Replace (or add) the '## Planner' section of bench/RESULTS.md, leaving others alone."""
    text = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n\n"
    pattern = re.compile(r"^## Planner\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text)
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    RESULTS.write_text(text)


def main(argv=None):
    """Run the benchmark and print the markdown section."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--repeats", type=int, default=None, help="cold re-solves per case")
    parser.add_argument("--json", default=None, help="write raw numbers to this file")
    parser.add_argument("--update-results", action="store_true",
                        help="rewrite the '## Planner' section of bench/RESULTS.md")
    args = parser.parse_args(argv)
    repeats = args.repeats or (5 if args.quick else 21)
    robot, config = load_robot(), load_planner_config()
    print("default jump ...", flush=True)
    default = default_jump(robot, config, repeats, 3 if args.quick else 5)
    print(json.dumps(default, indent=1), flush=True)
    print("table over N ...", flush=True)
    rows, growth = table(robot, config, max(3, repeats // 2))
    info = machine()
    section = markdown(info, default, rows, growth)
    print(section)
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": info, "default": default,
                                               "table": rows, "growth": growth}, indent=1))
    if args.update_results:
        update_results(section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
