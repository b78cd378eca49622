"""Planner benchmark: solve times of the one jump NLP, over the envelope grid and over N.

Usage:
    .venv/bin/python bench/planner_bench.py                 # full run, prints markdown
    .venv/bin/python bench/planner_bench.py --quick         # fewer repeats, for checking
    .venv/bin/python bench/planner_bench.py --write         # also the '## Planner' section
    .venv/bin/python bench/planner_bench.py --json out.json # raw numbers

No ROS. Measures with config/planner.yaml (one JumpPlanner, its NLP built once):
  * the first request including NLP construction (planner construction + one solve), and the
    same as a fresh `srb-jump plan` process;
  * the default vertical jump solved hot (`planner.solve(spec)` repeatedly, NLP built, the
    config's cold or warm start): median and p90 of the solver time (plan.solver
    ['solve_time_s'], every solver attempt of the request) and of the whole solve() call;
  * the naive baseline: seed formulation with IPOPT, NLP built and solved on every call;
  * the envelope grid (the cases of bench/envelope.py): solver, fallback, iterations and
    solve time per case, on the same planner; `planner.builds` after all of it (one NLP);
and a knot-count study: knots (push, flight, landing) scaled from the config's, one planner per
setting and solver x formulation, with construction time, median / p90 / fastest solve time,
iterations, and the growth exponent of solve time with N.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from machine import describe  # noqa: E402

from srb_jump_planner.planner import JumpPlanner  # noqa: E402
from srb_jump_planner.planner_config import load_planner_config  # noqa: E402
from srb_jump_planner.robot import load_robot  # noqa: E402

# The interpreted NLP, as the figures in RESULTS.md were measured: these benchmarks build
# NLPs of many settings, and each would compile once (bench/compiled_bench.py measures
# the compiled one).
os.environ.setdefault("SRB_JUMP_COMPILED_NLP", "off")

COMBOS = (("fatrop", "condensed"), ("ipopt", "condensed"), ("ipopt", "seed"))
KNOT_SCALES = (0.5, 1.0, 2.0, 4.0)   # of the config's knots: N = 25, 50, 100, 200 by default
RESULTS = ROOT / "bench" / "RESULTS.md"
SECTION = "## Planner"
COMMAND = ".venv/bin/python bench/planner_bench.py --write"
RESOLVE_FLOOR_MS = 15.0      # hot solve of the default jump, median
FIRST_REQUEST_FLOOR_S = 1.5  # construction + first solve

# The grid of bench/envelope.py (kept here too: that script imports the simulator).
STAND = 0.18
GRID_FORWARD = (0.0, 0.10, 0.20, 0.30)
GRID_HEIGHT = (0.08, 0.12, 0.16, 0.20)


def case(forward=0.0, height=0.12, lateral=0.0, yaw=0.0, stand=STAND):
    """One jump request as the keyword arguments of JumpPlanner.create_spec."""
    return {"height": height, "forward": forward, "lateral": lateral, "yaw": yaw,
            "stand_height": stand}


def grid_cases():
    """The envelope grid: forward x height at stand 0.18 m, side cases, other stand heights."""
    cases = [case(f, h) for h in GRID_HEIGHT for f in GRID_FORWARD]
    cases += [case(-0.20), case(0.0, lateral=0.10), case(0.20, yaw=1.5708)]
    cases += [case(f, 0.12, stand=s) for s in (0.16, 0.20) for f in (0.0, 0.20)]
    return cases


def label(request):
    """Short text for a request: 'fwd 0.20 h 0.12 yaw 1.57 stand 0.18'."""
    parts = []
    for key, name in (("forward", "fwd"), ("lateral", "lat"), ("yaw", "yaw")):
        if request.get(key):
            parts.append(f"{name} {request[key]:+.2f}")
    parts.append(f"h {request['height']:.2f}")
    parts.append(f"stand {request['stand_height']:.2f}")
    return " ".join(parts if len(parts) > 2 else ["vertical", *parts])


def loadavg():
    """1-, 5- and 15-minute load averages, rounded."""
    return [round(x, 2) for x in os.getloadavg()]


def machine_busy_s():
    """CPU time the whole machine has been busy since boot, all cores [s] (/proc/stat)."""
    ticks = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    user, nice, system, _idle, _iowait, irq, softirq, steal = ticks
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def process_cpu_s(pid="self"):
    """CPU time of process `pid` and its waited-for children [s] (/proc/PID/stat)."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat.rsplit(")", 1)[1].split()   # after the command name, field 3 is fields[0]
    return sum(int(x) for x in fields[11:15]) / os.sysconf("SC_CLK_TCK")


class OtherLoad:
    """CPU used by processes other than ours between start() and stop(), in cores."""

    def __init__(self, pids=()):
        self.pids = list(pids)
        self.start()

    def _ours(self):
        total = process_cpu_s()
        for pid in self.pids:
            try:
                total += process_cpu_s(pid)
            except OSError:
                pass
        return total

    def start(self):
        """Begin a measurement window."""
        self._t, self._busy, self._own = time.perf_counter(), machine_busy_s(), self._ours()

    def cores(self):
        """Average number of cores the other processes kept busy since start()."""
        wall = time.perf_counter() - self._t
        others = (machine_busy_s() - self._busy) - (self._ours() - self._own)
        return max(0.0, others / wall) if wall > 0 else float("nan")


def machine_line(command):
    """Command, date, commit and machine, as the other sections of RESULTS.md record them."""
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip() or "unknown"
    # RESULTS.md itself does not count: the benchmarks write it.
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                            ":!bench/RESULTS.md"], cwd=ROOT, capture_output=True,
                           text=True).stdout.strip()
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    return (f"`{command}`, {when}, commit {commit}{' (with local changes)' if dirty else ''}. "
            f"Machine: {describe()}.")


def write_section(section, title, path=RESULTS):
    """Replace (or append) the section `title` of RESULTS.md, leaving the others alone."""
    old = path.read_text(encoding="utf-8") if path.exists() else "# Benchmark results\n\n"
    pattern = re.compile(rf"^{re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    text = section.rstrip("\n") + "\n"
    if pattern.search(old):
        new = pattern.sub(lambda _m: text + "\n", old, count=1).rstrip("\n") + "\n"
    else:
        new = old.rstrip("\n") + "\n\n" + text
    path.write_text(new, encoding="utf-8")


def pct(values_s, q):
    """Percentile q of a list of seconds, in ms."""
    return float(np.percentile(np.asarray(values_s) * 1e3, q))


def seed_per_run_ms(robot, config, repeats):
    """Median [ms] of building the seed NLP and solving the default jump with IPOPT, per run."""
    cfg = config.with_(solver="ipopt", formulation="seed", fallback_solver=None)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        p = JumpPlanner(robot, cfg, build_default=False)
        p.solve(p.default_spec())
        times.append(time.perf_counter() - t)
    return pct(times, 50)


def default_jump(robot, config, repeats, naive_repeats):
    """Numbers for the default vertical jump; returns (planner, numbers)."""
    t0 = time.perf_counter()
    planner = JumpPlanner(robot, config)
    spec = planner.default_spec()
    plan = planner.solve(spec)
    first = time.perf_counter() - t0
    solver_times, walls, iterations, names = [], [], [], set()
    for _ in range(repeats):
        t = time.perf_counter()
        result = planner.solve(spec)
        walls.append(time.perf_counter() - t)
        solver_times.append(result.solver.solve_time_s)
        iterations.append(result.solver.iterations)
        names.add((result.solver.name, result.solver.fallback_from))
    out = {"solver": config.solver, "formulation": config.formulation,
           "N": spec.schedule.n_knots,
           "knots": list(spec.schedule.shape), "height_m": spec.height,
           "stand_m": spec.stand_height, "takeoff_lift_m": spec.takeoff_lift,
           "rise_m": plan.metrics.rise, "dt_ms": [dt * 1e3 for dt in spec.schedule.steps],
           "warm_start": config.warm_start, "first_request_s": first,
           "setup_s": plan.solver.nlp_setup_time_s,
           "first_solve_ms": plan.solver.solve_time_s * 1e3,
           "solve_median_ms": pct(solver_times, 50), "solve_p90_ms": pct(solver_times, 90),
           "solve_min_ms": pct(solver_times, 0), "call_median_ms": pct(walls, 50),
           "call_p90_ms": pct(walls, 90), "iterations": int(np.median(iterations)),
           "solvers": sorted(f"{n}" + (f" (from {f})" if f else "") for n, f in names),
           "repeats": repeats}
    # Baseline: a script that builds the seed NLP and solves it with IPOPT on every call (same
    # SX expansion and options, so the ratio isolates build-once + solver choice).
    out["naive_median_ms"] = seed_per_run_ms(robot, config, naive_repeats)
    out["naive_vs_solve"] = out["naive_median_ms"] / out["solve_median_ms"]
    out["naive_vs_first_request"] = out["naive_median_ms"] / (first * 1e3)
    # The first request as a user sees it: a fresh `srb-jump plan` process (Python start,
    # imports, construction, one solve, no outputs).
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "srb_jump_apps.cli", "plan", "--height", "0.10",
                    "--quiet"], cwd=ROOT, check=True, capture_output=True)
    out["cli_process_s"] = time.perf_counter() - t
    return planner, out


def grid(planner, repeats):
    """Solve every grid case on `planner`: first solve's solver and iterations, times."""
    rows = []
    for request in grid_cases():
        row = {"request": request, "label": label(request)}
        try:
            spec = planner.create_spec(**request)
            plans = [planner.solve(spec) for _ in range(repeats)]
        except Exception as exc:  # noqa: BLE001 - a failed case is a result, not a crash
            row.update(ok=False, error=f"{type(exc).__name__}: {' '.join(str(exc).split())}")
            rows.append(row)
            print(f"  {row['label']:34s} FAILED {row['error'][:150]}", flush=True)
            continue
        first = plans[0].solver
        times = [p.solver.solve_time_s for p in plans]
        row.update(ok=True, solver=first.name, fallback_from=first.fallback_from,
                   iterations=first.iterations, first_ms=first.solve_time_s * 1e3,
                   median_ms=pct(times, 50),
                   all_fatrop=all(p.solver.name == "fatrop" and p.solver.fallback_from
                                  is None for p in plans),
                   pitch_deg=float(np.degrees(plans[0].metrics.max_abs_pitch)))
        rows.append(row)
        print(f"  {row['label']:34s} {row['solver']:6s} from {row['fallback_from']!s:6s} "
              f"it {row['iterations']:3d}  first {row['first_ms']:6.1f} ms  median "
              f"{row['median_ms']:6.1f} ms", flush=True)
    return rows


def knot_settings(config, scales=KNOT_SCALES):
    """Knot counts (push, flight, landing) at the given scales of the config's."""
    return [tuple(max(2, int(round(s * k))) for k in config.knots) for s in scales]


def knot_study(robot, config, repeats, scales=KNOT_SCALES):
    """Rows of the knots x solver x formulation study (default jump, no fallback solver)."""
    rows = []
    for knots in knot_settings(config, scales):
        for solver, formulation in COMBOS:
            cfg = config.with_(knots=knots, solver=solver, formulation=formulation,
                               fallback_solver=None)
            t = time.perf_counter()
            planner = JumpPlanner(robot, cfg)
            setup = time.perf_counter() - t
            spec = planner.default_spec()
            row = {"knots": list(knots), "N": spec.schedule.n_knots, "solver": solver,
                   "formulation": formulation, "setup_s": setup, "builds": planner.builds}
            try:
                plan = planner.solve(spec, repeat=repeats)
                times = plan.solver.solve_times_s
                row.update(median_ms=pct(times, 50), p90_ms=pct(times, 90),
                           min_ms=pct(times, 0), iterations=plan.solver.iterations, ok=True)
            except Exception as exc:  # noqa: BLE001 - a failed combination is a result
                row.update(median_ms=float("nan"), p90_ms=float("nan"), min_ms=float("nan"),
                           iterations=-1, ok=False, error=" ".join(str(exc).split())[:160])
            rows.append(row)
            print(f"  N={row['N']:4d} {solver:6s} {formulation:9s} setup {setup:6.2f} s  "
                  f"median {row['median_ms']:8.1f} ms  p90 {row['p90_ms']:8.1f} ms  "
                  f"it {row['iterations']}", flush=True)
            del planner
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


def _met(ok):
    return "yes" if ok else "**no**"


def markdown(d, rows, builds, knots, growth, load, command):
    """The '## Planner' section of bench/RESULTS.md."""
    ok_rows = [r for r in rows if r["ok"]]
    fatrop = [r for r in ok_rows if r["solver"] == "fatrop" and r["fallback_from"] is None]
    all_fatrop = len(fatrop) == len(rows) and all(r["all_fatrop"] for r in ok_rows)
    lines = [
        SECTION, "",
        machine_line(command) + f" Load average (1 min) {load['start'][0]:.2f} before the "
        f"run, {load['end'][0]:.2f} after it (the benchmark itself keeps one core busy); other "
        f"processes used {load['other_cores']:.2f} of the {os.cpu_count()} cores on average "
        "during the run (/proc/stat less this process), and their noise is in the timings.", "",
        f"Default vertical jump (height {d['height_m']:.2f} m above the stand height "
        f"{d['stand_m']:.2f} m, take-off {d['takeoff_lift_m'] * 100:.1f} cm above it; knots "
        f"push/flight/landing {'/'.join(map(str, d['knots']))}, N = {d['N']}, dt "
        f"{'/'.join(f'{x:.1f}' for x in d['dt_ms'])} ms), {d['solver']} / {d['formulation']}, "
        f"warm start {'on' if d['warm_start'] else 'off'} (config/planner.yaml):", "",
        "| quantity | value | floor | met |", "|---|---|---|---|",
        f"| hot solve, NLP built (`plan.solver.solve_time_s`): median of {d['repeats']} | "
        f"{d['solve_median_ms']:.1f} ms | <= {RESOLVE_FLOOR_MS:.0f} ms | "
        f"{_met(d['solve_median_ms'] <= RESOLVE_FLOOR_MS)} |",
        f"| same, p90 / fastest | {d['solve_p90_ms']:.1f} / {d['solve_min_ms']:.1f} ms | | |",
        f"| whole `solve()` call (adds reference, guess, parameters, plan): median / p90 | "
        f"{d['call_median_ms']:.1f} / {d['call_p90_ms']:.1f} ms | | |",
        f"| iterations; solver | {d['iterations']}; {', '.join(d['solvers'])} | | |",
        f"| first request: planner construction (NLP {d['setup_s']:.2f} s) + first solve "
        f"({d['first_solve_ms']:.0f} ms) | {d['first_request_s']:.2f} s | "
        f"<= {FIRST_REQUEST_FLOOR_S} s | {_met(d['first_request_s'] <= FIRST_REQUEST_FLOOR_S)} |",
        f"| same, as a fresh `srb-jump plan` process (Python start and imports too) | "
        f"{d['cli_process_s']:.2f} s | | |",
        f"| naive baseline (seed, IPOPT, built + solved per call): median | "
        f"{d['naive_median_ms']:.0f} ms | | |",
        f"| ratio naive / hot solve; naive / first request | {d['naive_vs_solve']:.0f}x; "
        f"{d['naive_vs_first_request']:.2f}x | | |", "",
        f"Envelope grid (the cases of bench/envelope.py) on the same planner, "
        f"{len(ok_rows)}/{len(rows)} planned, {len(fatrop)}/{len(rows)} by fatrop without a "
        f"fallback (floor: all; {_met(all_fatrop)}); solver and iterations of the first solve "
        "of each case, solve time of the first and median of all its solves:", "",
        "| case | solver | fallback from | iterations | first [ms] | median [ms] | "
        "plan max pitch [deg] |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["ok"]:
            lines.append(f"| {r['label']} | {r['solver']} | {r['fallback_from'] or '-'} | "
                         f"{r['iterations']} | {r['first_ms']:.1f} | {r['median_ms']:.1f} | "
                         f"{r['pitch_deg']:.1f} |")
        else:
            lines.append(f"| {r['label']} | failed: {r['error'][:160]} | | | | | |")
    if ok_rows:
        med = [r["median_ms"] for r in ok_rows]
        its = [r["iterations"] for r in ok_rows]
        lines += ["", f"Grid: solve time median of the case medians {np.median(med):.1f} ms, "
                  f"slowest case {max(med):.1f} ms; iterations {min(its)}-{max(its)}."]
    lines += ["", f"`planner.builds` after the default jump and the whole grid: **{builds}** "
              f"(floor: 1; {_met(builds == 1)}).", "",
              "Knot-count study: default jump, knots push/flight/landing scaled from the "
              "config's, one JumpPlanner per setting (`load_planner_config().with_(knots=...)`) "
              "and solver/formulation, no fallback solver; cold start each solve; setup = "
              "planner construction (the NLP build).", "",
              "| knots | N | solver | formulation | setup [s] | median [ms] | p90 [ms] | "
              "min [ms] | iterations |", "|---|---|---|---|---|---|---|---|---|"]
    for r in knots:
        if r["ok"]:
            tail = (f"{r['median_ms']:.1f} | {r['p90_ms']:.1f} | {r['min_ms']:.1f} | "
                    f"{r['iterations']}")
        else:
            tail = f"failed: {r['error'][:100]} | - | - | -"
        lines.append(f"| {'/'.join(map(str, r['knots']))} | {r['N']} | {r['solver']} | "
                     f"{r['formulation']} | {r['setup_s']:.2f} | {tail} |")
    lines += ["", "Growth of the fastest solve time with N (exponent of a power-law fit, "
              "1 = linear): " + ", ".join(f"{k} {v:.2f}" for k, v in growth.items()) + ".", ""]
    return "\n".join(lines)


def main(argv=None):
    """Run the benchmark and print the markdown section (and write it with --write)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, for checking")
    parser.add_argument("--repeats", type=int, default=None,
                        help="hot solves of the default jump (default 101, quick 10)")
    parser.add_argument("--json", default=None, help="write raw numbers to this file")
    parser.add_argument("--write", "--update-results", dest="write", action="store_true",
                        help=f"rewrite the '{SECTION}' section of bench/RESULTS.md")
    args = parser.parse_args(argv)
    if args.write and args.quick:
        parser.error("--write records the full run; run it without --quick")
    repeats = args.repeats or (10 if args.quick else 101)
    load = {"start": loadavg()}
    others = OtherLoad()
    print(f"load average {load['start']}", flush=True)
    robot, config = load_robot(), load_planner_config()
    print("default jump ...", flush=True)
    planner, default = default_jump(robot, config, repeats, 2 if args.quick else 5)
    print(json.dumps(default, indent=1), flush=True)
    print("envelope grid ...", flush=True)
    rows = grid(planner, 2 if args.quick else 5)
    builds = planner.builds
    print(f"planner.builds = {builds}", flush=True)
    del planner
    print("knot-count study ...", flush=True)
    knots, growth = knot_study(robot, config, 3 if args.quick else 15,
                               KNOT_SCALES[:2] if args.quick else KNOT_SCALES)
    load["end"] = loadavg()
    load["other_cores"] = others.cores()
    command = COMMAND if args.write else "python bench/planner_bench.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    section = markdown(default, rows, builds, knots, growth, load, command.strip())
    print(section)
    if args.json:
        Path(args.json).write_text(json.dumps(
            {"machine": describe(), "load": load, "default": default, "grid": rows,
             "builds": builds, "knots": knots, "growth": growth}, indent=1))
    if args.write:
        write_section(section, SECTION)
        print(f"[planner_bench] wrote the '{SECTION}' section of {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
