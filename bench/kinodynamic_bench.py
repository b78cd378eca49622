"""Kinodynamic benchmark: hot solve times of the kinodynamic NLP beside the condensed SRB NLP.

Usage:
    .venv/bin/python bench/kinodynamic_bench.py            # both robots, prints a table
    .venv/bin/python bench/kinodynamic_bench.py --quick    # fewer repeats
    .venv/bin/python bench/kinodynamic_bench.py --robot quadruped

No ROS. One JumpPlanner per robot and formulation (fatrop, no fallback, config/planner.yaml
otherwise), each NLP built once. Every request is solved cold `--repeat` times per formulation,
the two formulations interleaved request by request so that both see the same machine load;
the table gives per request the median solver time (plan.solver.solve_times_s), the
iterations and the ratio kinodynamic / condensed, and per robot the median of the ratios.
"""

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from machine import describe  # noqa: E402

from srb_jump_planner.errors import InfeasibleError, SolverError  # noqa: E402
from srb_jump_planner.planner import JumpPlanner  # noqa: E402
from srb_jump_planner.planner_config import load_planner_config  # noqa: E402
from srb_jump_planner.robot import load_robot  # noqa: E402

# The interpreted NLP, as the figures in RESULTS.md were measured: these benchmarks build
# NLPs of many settings, and each would compile once (bench/compiled_bench.py measures
# the compiled one).
os.environ.setdefault("SRB_JUMP_COMPILED_NLP", "off")

FORMULATIONS = ("condensed", "kinodynamic")
FLOOR = 2.0   # kinodynamic / condensed, median hot solve time


def requests(robot):
    """The benchmark's requests: vertical, forward, backward, turns, at the default stand."""
    return [dict(height=0.10), dict(height=0.20), dict(height=0.10, forward=0.30),
            dict(height=0.20, forward=0.15), dict(height=0.05, forward=-0.25),
            dict(height=0.10, yaw=1.57), dict(height=0.10, yaw=3.0)]


def label(request):
    """Short text of a request."""
    return " ".join(f"{k} {v:+.2f}" if k != "height" else f"h {v:.2f}"
                    for k, v in request.items())


def solve(planner, request, repeat):
    """(median solver time [s], iterations) of `repeat` cold solves, or (None, reason)."""
    try:
        plan = planner.solve(planner.create_spec(**request), repeat=repeat)
    except (SolverError, InfeasibleError) as exc:
        return None, type(exc).__name__
    return statistics.median(plan.solver.solve_times_s), plan.solver.iterations


def bench_robot(name, repeat):
    """Rows (request, per formulation (time, iterations), ratio) and the build times."""
    robot = load_robot(name)
    config = load_planner_config().with_(solver="fatrop", fallback_solver=None)
    planners, builds = {}, {}
    for form in FORMULATIONS:
        t0 = time.perf_counter()
        planners[form] = JumpPlanner(robot, config, formulation=form)
        builds[form] = time.perf_counter() - t0
    rows = []
    for request in requests(robot):
        results = {form: solve(planners[form], request, repeat) for form in FORMULATIONS}
        times = [results[f][0] for f in FORMULATIONS]
        ratio = times[1] / times[0] if None not in times else None
        rows.append((request, results, ratio))
    sizes = {form: (planners[form].prepare(planners[form].default_spec()).n_variables,
                    planners[form].prepare(planners[form].default_spec()).n_constraints)
             for form in FORMULATIONS}
    return rows, builds, sizes


GRID_STANDS = {"wheel_biped": (0.16, 0.18, 0.21)}   # others: their stand range (min, default, max)
GRID_HEIGHTS = (0.05, 0.10, 0.15, 0.20, 0.25)
GRID_FORWARD = (-0.25, 0.0, 0.15, 0.30, 0.45)
GRID_SIDE = (dict(lateral=0.10), dict(lateral=-0.10), dict(yaw=1.57), dict(yaw=3.0))


def grid_requests(robot):
    """The envelope grid per stand: height x forward, then lateral and turns at 0.10 m."""
    sh = robot.stand_height
    stands = GRID_STANDS.get(robot.name, (sh.min, sh.default, sh.max))
    out = []
    for stand in stands:
        out += [dict(stand_height=stand, height=h, forward=f)
                for h in GRID_HEIGHTS for f in GRID_FORWARD]
        out += [dict(stand_height=stand, height=0.10, **side) for side in GRID_SIDE]
    return out


def run_grid(name, formulation="kinodynamic"):
    """Per stand: solved / refused (InfeasibleError, with reason) / failed (SolverError)."""
    robot = load_robot(name)
    config = load_planner_config().with_(solver="fatrop", fallback_solver=None)
    planner = JumpPlanner(robot, config, formulation=formulation)
    counts, notes, times = {}, [], []
    for request in grid_requests(robot):
        stand = request["stand_height"]
        c = counts.setdefault(stand, {"solved": 0, "refused": 0, "failed": 0})
        try:
            plan = planner.solve(planner.create_spec(**request))
            c["solved"] += 1
            times.append(plan.solver.solve_time_s)
        except InfeasibleError as exc:
            c["refused"] += 1
            notes.append(f"refused {label(request)}: {exc}")
        except SolverError as exc:
            c["failed"] += 1
            notes.append(f"failed  {label(request)}: {str(exc)[:140]}")
    return counts, notes, times


def main(argv=None):
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", action="append", choices=("wheel_biped", "quadruped"))
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--quick", action="store_true", help="5 repeats")
    parser.add_argument("--grid", action="store_true",
                        help="the envelope grid: solved / refused / failed per stand height")
    parser.add_argument("--formulation", default="kinodynamic", choices=FORMULATIONS,
                        help="formulation of --grid")
    args = parser.parse_args(argv)
    repeat = 5 if args.quick else args.repeat
    if args.grid:
        print(f"machine: {describe()}; fatrop without fallback, {args.formulation}")
        for name in args.robot or ("wheel_biped", "quadruped"):
            counts, notes, times = run_grid(name, args.formulation)
            print(f"\n### {name}\n\n| stand [m] | solved | refused | failed |\n|---|---|---|---|")
            for stand, c in counts.items():
                total = sum(c.values())
                print(f"| {stand:.2f} | {c['solved']}/{total} ({100 * c['solved'] / total:.0f} %)"
                      f" | {c['refused']} | {c['failed']} |")
            if times:
                med = 1e3 * statistics.median(times)
                print(f"\nsolve time of the solved: median {med:.0f} ms, "
                      f"max {1e3 * max(times):.0f} ms")
            for note in notes:
                print("- " + note)
        return 0
    print(f"machine: {describe()}; {repeat} cold solves per request and formulation")
    ok = True
    for name in args.robot or ("wheel_biped", "quadruped"):
        rows, builds, sizes = bench_robot(name, repeat)
        print(f"\n### {name}\n")
        print("NLP: " + "; ".join(f"{f} {sizes[f][0]} variables, {sizes[f][1]} rows, built in "
                                  f"{builds[f]:.2f} s" for f in FORMULATIONS))
        print("\n| request | condensed [ms] (it) | kinodynamic [ms] (it) | ratio |")
        print("|---|---|---|---|")
        ratios = []
        for request, results, ratio in rows:
            cells = []
            for form in FORMULATIONS:
                t, info = results[form]
                cells.append(f"{t * 1e3:.1f} ({info})" if t is not None else f"failed ({info})")
            if ratio is not None:
                ratios.append(ratio)
            print(f"| {label(request)} | {cells[0]} | {cells[1]} | "
                  f"{'-' if ratio is None else f'{ratio:.2f}'} |")
        median = statistics.median(ratios) if ratios else float("nan")
        ok &= median <= FLOOR
        print(f"\nmedian ratio kinodynamic / condensed: {median:.2f} (floor {FLOOR})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
