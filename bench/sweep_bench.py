"""Sweep benchmark: `srb-jump sweep` at scale, its scaling, Ray against the pool, stop/resume.

    .venv/bin/python bench/sweep_bench.py            # everything (~15 min on 2 cores)
    .venv/bin/python bench/sweep_bench.py --quick    # small sizes, to check the script
    .venv/bin/python bench/sweep_bench.py --write    # also the '## Sweeps' section of
                                                     # bench/RESULTS.md and bench/sweep_memory.png

Every sweep is the command itself (`python -m srb_jump_apps.cli sweep ...`, a process of
its own), on Monte Carlo cases of a vertical and a 0.20 m forward jump (height 0.10 m, stand
0.18 m): mass x U(0.9, 1.1), friction U(0.6, 1.2), initial pitch U(-0.035, 0.035) rad, sensor
noise 1.0; triggered 0.3 s after the tilted start, 2 s simulated after the jump.

1. Scaling: the same 60 cases with 1 and then 2 pool workers (alternating runs, the best of
   each kept: `--repeats`, default 3). Throughput = cases over the time from the first case's
   start to the last case's end, read from the rows (each worker's imports and NLP build are
   inside: a case's clock starts before them); the rate from the first dispatch and the
   command's whole run time are shown too.
2. Ray: the same 60 cases on a local Ray with 2 CPUs; Ray's own start-up is reported apart.
3. 1000 cases on 2 workers, SIGINT after about half of them, then --resume: every case id
   exactly once, the rows of the first run untouched and none computed again (the resumed
   run's rows start after the stop, in other processes). Memory: each worker's resident set
   after every case (rows' worker_rss_mb), plotted over the cases it ran.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner_bench import OtherLoad, loadavg, machine_line  # noqa: E402
from planner_bench import write_section as results_section  # noqa: E402

from srb_jump_apps.sweep import cases as sweep_cases  # noqa: E402

RESULTS = ROOT / "bench" / "RESULTS.md"
FIGURE = ROOT / "bench" / "sweep_memory.png"
SECTION = "## Sweeps"
SECTION_THROUGHPUT = "## Sweep throughput per worker against"
COMMAND = ".venv/bin/python bench/sweep_bench.py --write"
MC = ["--height", "0.10", "--forward", "0,0.20", "--mass", "0.9:1.1", "--friction", "0.6:1.2",
      "--tilt=-0.035:0.035", "--noise", "1.0", "--stand-time", "0.3", "--settle-time", "2.0"]
SPEEDUP_FLOOR = 1.8
RAY_TOLERANCE = 0.15
# Bounded memory: the largest resident set over the second half of a worker's cases is at
# most this share above the largest over its first half (a leak shows as steady growth).
MEMORY_GROWTH_FLOOR = 0.05
# Cases per second of one worker against the baseline tree's (--baseline), same run.
THROUGHPUT_FLOOR = 2.5
BASELINE_LABEL = "baseline"


def env():
    """Environment of the sweep processes: loopback DDS, no Ray usage reporting."""
    e = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
             RAY_USAGE_STATS_ENABLED="0")
    return e


def sweep_cmd(options, out):
    return [sys.executable, "-m", "srb_jump_apps.cli", "sweep", *options, "--out", str(out),
            "--quiet"]


BASELINE = None   # a source tree whose sweeps run beside this one's (--baseline)


def tree_env(tree):
    """env() for a sweep of the source tree `tree` (None: this one), and its folder."""
    if tree is None:
        return env(), ROOT
    return dict(env(), PYTHONPATH=str(tree)), Path(tree)


def read_rows(out):
    rows = []
    for line in (Path(out) / "rows.jsonl").read_text().splitlines():
        rows.append(json.loads(line))
    return rows


def run_sweep(options, out, log, tree=None):
    """Run one sweep to its end; (rows, summary, whole run time [s]).

    tree: the source tree to run it from (default this one).
    """
    t0 = time.perf_counter()
    run_env, cwd = tree_env(tree)
    proc = subprocess.run(sweep_cmd(options, out), capture_output=True, text=True, env=run_env,
                          cwd=cwd)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"sweep failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    summary = json.loads((Path(out) / "summary.json").read_text())
    log(f"  {out.name}: {summary['overall']['n']} cases in {wall:.1f} s, "
        f"{running_throughput(read_rows(out)):.3f} cases/s running, "
        f"{summary['timing']['cases_per_s']:.3f} from the first dispatch, engine start-up "
        f"{summary['timing']['startup_s']:.1f} s")
    return read_rows(out), summary, wall


def scaling(work, samples, log, repeats=1, ray=True):
    """The same cases with 1 and 2 pool workers and (ray) on a local Ray with 2 CPUs.

    With repeats > 1 the variants alternate and each keeps its best run (other processes on
    a 2-core machine slow a run down; they never speed one up).
    """
    options = [*MC, "--perturb-samples", str(samples), "--seed", "1"]
    runs = {}
    variants = [("pool-1", ["--workers", "1"], None), ("pool-2", ["--workers", "2"], None)]
    if ray:
        variants.append(("ray-2", ["--ray", "local", "--workers", "2"], None))
    if BASELINE is not None:
        variants += [("baseline-pool-1", ["--workers", "1"], BASELINE),
                     ("baseline-pool-2", ["--workers", "2"], BASELINE)]
    for k in range(repeats):
        for name, extra, tree in variants:
            load = OtherLoad()
            start_load = loadavg()
            rows, summary, wall = run_sweep(options + extra, work / f"{name}-{k}", log, tree)
            runs.setdefault(name, []).append({
                "rows": rows, "summary": summary, "wall_s": wall,
                "throughput": running_throughput(rows),
                "dispatch_throughput": summary["timing"]["cases_per_s"],
                "startup_s": summary["timing"]["startup_s"], "load_start": start_load,
                "other_cores": load.cores(), "successes": summary["overall"]["successes"],
                "n": summary["overall"]["n"]})
    out = {}
    for name, tries in runs.items():
        best = dict(max(tries, key=lambda t: t["throughput"]))
        best["all_throughputs"] = [t["throughput"] for t in tries]
        best["all_other_cores"] = [t["other_cores"] for t in tries]
        best["tries"] = [{k: v for k, v in t.items() if k != "rows"} for t in tries]
        out[name] = best
    return out


def running_throughput(rows):
    """Cases per second from the first case's start to the last case's end (from the rows).

    The same measure for every engine: the workers' imports and NLP builds are inside it (a
    case's clock starts before them), the engine's dispatch start-up is not.
    """
    span = max(r["finished_at"] for r in rows) - min(r["started_at"] for r in rows)
    return len(rows) / span if span > 0 else float("nan")


def stop_and_resume(work, samples, stop_after, log):
    """The big sweep: SIGINT after `stop_after` rows, then --resume; checks and numbers."""
    out = work / "big"
    options = [*MC, "--perturb-samples", str(samples), "--seed", "11", "--workers", "2"]
    load = OtherLoad()
    start_load = loadavg()
    t0 = time.perf_counter()
    proc = subprocess.Popen(sweep_cmd(options, out), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env(), cwd=ROOT)
    rows_file = out / "rows.jsonl"
    while proc.poll() is None:
        if rows_file.exists() and rows_file.read_bytes().count(b"\n") >= stop_after:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stopped_at = time.time()
    _, err = proc.communicate(timeout=120)
    first_wall = time.perf_counter() - t0
    first_code = proc.returncode
    first_bytes = rows_file.read_bytes()
    first = read_rows(out)
    log(f"  stopped after {len(first)} rows (exit {first_code}, {first_wall:.0f} s)")
    t1 = time.perf_counter()
    done = subprocess.run(sweep_cmd(options + ["--resume"], out), capture_output=True,
                          text=True, env=env(), cwd=ROOT)
    second_wall = time.perf_counter() - t1
    if done.returncode != 0:
        raise RuntimeError(f"resume failed ({done.returncode}):\n{done.stderr[-3000:]}")
    rows = read_rows(out)
    summary = json.loads((out / "summary.json").read_text())
    definition = sweep_cases.SweepDefinition(
        robot="wheel_biped", planner_config=None, sim_config=None, stand_time=0.3,
        settle_time=2.0, axes={"height": (0.1,), "forward": (0.0, 0.2), "lateral": (0.0,),
                               "yaw": (0.0,), "stand_height": (0.18,)},
        samples=samples, ranges={"mass": (0.9, 1.1), "friction": (0.6, 1.2),
                                 "tilt": (-0.035, 0.035), "noise": (1.0, 1.0)}, seed=11)
    expected = {c.case_id for c in sweep_cases.build_cases(definition)}
    ids = [r["case_id"] for r in rows]
    first_pids = {r["worker_pid"] for r in first}
    later = rows[len(first):]
    checks = {
        "exit_after_sigint": first_code,
        "traceback_after_sigint": "Traceback" in err,
        "cases": len(expected), "rows": len(rows), "unique_ids": len(set(ids)),
        "ids_match": set(ids) == expected,
        "first_rows_untouched": rows_file.read_bytes().startswith(first_bytes),
        "resumed_rows": len(later),
        "resumed_all_after_stop": all(r["started_at"] > stopped_at for r in later),
        "resumed_in_new_processes": not ({r["worker_pid"] for r in later} & first_pids),
        "resume_ran": summary["timing"]["cases_this_run"],
    }
    log(f"  resumed {len(later)} rows in {second_wall:.0f} s; checks {checks}")
    return {"rows": rows, "first": len(first), "summary": summary, "checks": checks,
            "first_wall_s": first_wall, "second_wall_s": second_wall,
            "load_start": start_load, "load_end": loadavg(), "other_cores": load.cores(),
            "memory": memory(rows, first_pids)}


def memory(rows, first_pids=()):
    """Per worker: resident set [MB] after its first case, largest over each half, last."""
    by_pid = {}
    for r in sorted(rows, key=lambda r: r["finished_at"]):
        by_pid.setdefault(r["worker_pid"], []).append(r["worker_rss_mb"])
    out = []
    for pid, rss in by_pid.items():
        half = max(1, len(rss) // 2)
        first, second = max(rss[:half]), max(rss[half:] or rss[-1:])
        tail = rss[half:]
        slope = (np.polyfit(np.arange(len(tail)), tail, 1)[0] * 100 if len(tail) > 2 else 0.0)
        out.append({"pid": pid, "run": "first run" if pid in first_pids else "resumed run",
                    "cases": len(rss), "first_mb": rss[0], "max_first_half_mb": first,
                    "max_second_half_mb": second, "last_mb": rss[-1],
                    "growth": (second - first) / first if first else 0.0,
                    "slope_mb_per_100": float(slope), "series": rss})
    return out


def write_memory_figure(big, path=FIGURE):
    """Resident set of each worker over the cases it ran (both runs of the big sweep)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, w in enumerate(big["memory"]):
        ax.plot(np.arange(1, w["cases"] + 1), w["series"],
                label=f"worker {i + 1} ({w['run']}, pid {w['pid']})")
    ax.set_xlabel("cases run by the worker")
    ax.set_ylabel("resident set [MB]")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Memory per worker over {len(big['rows'])} cases (stopped at "
                 f"{big['first']}, resumed)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _list(values):
    return "/".join(f"{v:.3f}" for v in values)


def _rate(summary):
    o = summary["overall"]
    lo, hi = o["ci95"]
    return (f"{o['successes']}/{o['n']} ({100 * o['rate']:.1f} %, 95 % CI {100 * lo:.1f}-"
            f"{100 * hi:.1f} %)")


def report(scale, big, figure, command, elapsed_s):
    """The '## Sweeps' section."""
    p1, p2, r2 = scale["pool-1"], scale["pool-2"], scale["ray-2"]
    speedup = p2["throughput"] / p1["throughput"]
    whole = p1["wall_s"] / p2["wall_s"]
    ray_ratio = r2["throughput"] / p2["throughput"]
    c = big["checks"]
    resume_ok = (c["ids_match"] and c["rows"] == c["cases"] == c["unique_ids"]
                 and c["first_rows_untouched"] and c["resumed_all_after_stop"]
                 and c["resumed_in_new_processes"] and c["resume_ran"] == c["resumed_rows"]
                 and c["exit_after_sigint"] in (0, 130) and not c["traceback_after_sigint"])
    mem = big["memory"]
    worst_growth = max(w["growth"] for w in mem)
    s = big["summary"]
    floors = [
        (f"A {c['cases']}-case Monte Carlo sweep completes on this machine",
         f"{c['rows']} rows, {_rate(s)} succeeded", c["rows"] == c["cases"]),
        (f"2 workers >= {SPEEDUP_FLOOR}x the throughput of 1 (same {p1['n']} cases, one run)",
         f"{p1['throughput']:.3f} -> {p2['throughput']:.3f} cases/s = {speedup:.2f}x "
         f"(from the first dispatch {p2['dispatch_throughput'] / p1['dispatch_throughput']:.2f}x"
         f", whole command {p1['wall_s']:.0f} s -> {p2['wall_s']:.0f} s = {whole:.2f}x)",
         speedup >= SPEEDUP_FLOOR),
        (f"Ray local within {100 * RAY_TOLERANCE:.0f} % of the process pool",
         f"{r2['throughput']:.3f} vs {p2['throughput']:.3f} cases/s = {100 * ray_ratio:.0f} % "
         f"(from the first dispatch: {r2['dispatch_throughput']:.3f} vs "
         f"{p2['dispatch_throughput']:.3f} = "
         f"{100 * r2['dispatch_throughput'] / p2['dispatch_throughput']:.0f} %; Ray's start-up "
         f"{r2['startup_s']:.1f} s apart)", ray_ratio >= 1 - RAY_TOLERANCE),
        ("SIGINT in the middle, then --resume: every case once, none recomputed",
         f"stopped at {big['first']} rows (exit {c['exit_after_sigint']}), resumed "
         f"{c['resumed_rows']}; {c['unique_ids']} unique ids of {c['cases']}, first rows "
         f"byte-identical, resumed rows all started after the stop in new workers",
         resume_ok),
        ("Memory per worker bounded (largest resident set over the second half of its cases "
         f"<= {100 * MEMORY_GROWTH_FLOOR:.0f} % above the first half's)",
         "; ".join(f"{w['cases']} cases: {w['first_mb']:.0f} MB after the first, largest "
                   f"{w['max_first_half_mb']:.0f} / {w['max_second_half_mb']:.0f} MB over the "
                   f"halves, trend {w['slope_mb_per_100']:+.1f} MB per 100 over the second"
                   for w in mem) + f"; worst {100 * worst_growth:+.1f} %",
         worst_growth <= MEMORY_GROWTH_FLOOR),
    ]
    tries = len(p1["all_throughputs"])
    best = (f"Scaling runs: best of {tries} alternating runs each (cases/s: 1 worker "
            f"{_list(p1['all_throughputs'])}, 2 workers {_list(p2['all_throughputs'])}, Ray "
            f"{_list(r2['all_throughputs'])}). " if tries > 1 else "")
    loads = best + (f"Load average (1 min) at the start of each part: 1 worker "
             f"{p1['load_start'][0]:.2f}, 2 workers {p2['load_start'][0]:.2f}, Ray "
             f"{r2['load_start'][0]:.2f}, {c['cases']} cases {big['load_start'][0]:.2f}; "
             f"other processes kept {p1['other_cores']:.2f} / {p2['other_cores']:.2f} / "
             f"{r2['other_cores']:.2f} / {big['other_cores']:.2f} cores busy meanwhile.")
    e = s["errors"]
    per_worker = ["| code | workers | cases/s | cases/s per worker | successes |",
                  "|---|---|---|---|---|"]
    for name, code, workers in (("pool-1", "this", 1), ("pool-2", "this", 2),
                                ("baseline-pool-1", BASELINE_LABEL, 1),
                                ("baseline-pool-2", BASELINE_LABEL, 2)):
        if name in scale:
            r = scale[name]
            per_worker.append(f"| {code} | {workers} | {r['throughput']:.3f} | "
                              f"{r['throughput'] / workers:.3f} | {r['successes']}/{r['n']} |")
    if "baseline-pool-1" in scale:
        b1 = scale["baseline-pool-1"]["throughput"]
        floors.insert(0, (f"Cases per second per worker >= {THROUGHPUT_FLOOR}x the baseline's "
                          f"({BASELINE_LABEL}, same cases, same run, 1 worker)",
                          f"{b1:.3f} -> {p1['throughput']:.3f} cases/s = "
                          f"{p1['throughput'] / b1:.2f}x",
                          p1["throughput"] >= THROUGHPUT_FLOOR * b1))
    out = [SECTION, "", machine_line(command) + f" Run time {elapsed_s / 60:.1f} min.", "",
           "Every sweep is `srb-jump sweep` run as its own process on Monte Carlo cases of a "
           "vertical and a 0.20 m forward jump (height 0.10 m, stand 0.18 m): mass x U(0.9, "
           "1.1), friction U(0.6, 1.2), initial pitch U(-0.035, 0.035) rad, sensor noise 1.0, "
           "triggered 0.3 s after the tilted start, 2 s simulated after the jump. Throughput "
           "= cases over the time from the first case's start to the last case's end, from the "
           "rows' clocks (each worker's imports and NLP build included, the engine's own "
           "start-up not); the rate from the first dispatch is given too.", "", loads, "",
           "| floor | measured | met |", "|---|---|---|"]
    out += [f"| {a} | {b} | {'yes' if ok else 'NO'} |" for a, b, ok in floors]
    out += ["", "Throughput per worker (the scaling runs' cases, best of each):", "",
            *per_worker]
    out += ["", f"### {c['cases']} perturbed jumps", "",
            f"**{_rate(s)} succeeded** (no fall, settled, apex within 15 %, touchdown within "
            f"5 cm). |apex error| median {100 * e['apex_error_rel_abs']['median']:.1f} %, "
            f"p95 {100 * e['apex_error_rel_abs']['p95']:.1f} %; landing error median "
            f"{100 * e['landing_error']['median']:.1f} cm, p95 "
            f"{100 * e['landing_error']['p95']:.1f} cm; max |pitch| median "
            f"{np.degrees(e['max_abs_pitch']['median']):.1f} deg, worst "
            f"{np.degrees(e['max_abs_pitch']['max']):.1f} deg. Failed criteria: "
            + (", ".join(f"{k} {v}" for k, v in s["reasons"].items()) or "none") + ".", "",
            "| jump | cases | succeeded | 95 % CI | median landing error [cm] | max pitch "
            "[deg] |", "|---|---|---|---|---|---|"]
    for cell in s["cells"]:
        lo, hi = cell["ci95"]
        out.append(f"| forward {cell['forward']:.2f} m | {cell['n']} | {cell['successes']} | "
                   f"{100 * lo:.1f}-{100 * hi:.1f} % | "
                   f"{100 * (cell['landing_error_median'] or 0):.2f} | "
                   f"{np.degrees(cell['max_abs_pitch_max'] or 0):.1f} |")
    out += ["", f"First run {big['first_wall_s']:.0f} s until the stop, resumed run "
            f"{big['second_wall_s']:.0f} s.", ""]
    if figure is not None:
        out += [f"![memory per worker]({figure.name})", ""]
    return "\n".join(out)


def throughput_report(scale, command):
    """The '## Sweep throughput per worker against <baseline>' section (--throughput-only)."""
    rows = ["| run | load average at start | this tree, 1 worker [cases/s] | "
            f"{BASELINE_LABEL}, 1 worker [cases/s] | ratio | this tree, 2 workers | "
            f"{BASELINE_LABEL}, 2 workers |", "|---|---|---|---|---|---|---|"]
    tries = scale["pool-1"]["tries"]
    for k in range(len(tries)):
        this, base = tries[k], scale["baseline-pool-1"]["tries"][k]
        two, base_two = scale["pool-2"]["tries"][k], scale["baseline-pool-2"]["tries"][k]
        rows.append(f"| {k + 1} | {this['load_start'][0]:.2f} | {this['throughput']:.3f} | "
                    f"{base['throughput']:.3f} | {this['throughput'] / base['throughput']:.2f}x"
                    f" | {two['throughput']:.3f} | {base_two['throughput']:.3f} |")
    best, best_base = scale["pool-1"]["throughput"], scale["baseline-pool-1"]["throughput"]
    ok = best >= THROUGHPUT_FLOOR * best_base
    return "\n".join([
        f"{SECTION_THROUGHPUT} {BASELINE_LABEL}", "", machine_line(command), "",
        f"Each line is the same {scale['pool-1']['n']} Monte Carlo cases (the \"## Sweeps\" "
        "definition) as "
        f"`srb-jump sweep` processes, this tree and {BASELINE_LABEL} alternating; cases per "
        "second from the rows' clocks (each worker's imports and NLP build included).", "",
        *rows, "", f"**Best of each, 1 worker: {best_base:.3f} -> {best:.3f} cases/s = "
        f"{best / best_base:.2f}x per worker** (floor {THROUGHPUT_FLOOR}x: "
        f"{'met' if ok else 'NOT met'}).", ""])


def main(argv=None):
    """Run the benchmark; print the section (and write it with --write)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, to check the script")
    parser.add_argument("--write", action="store_true",
                        help=f"replace the '{SECTION}' section of bench/RESULTS.md")
    parser.add_argument("--work", type=Path, default=None,
                        help="folder for the sweeps' outputs (default: a new temp folder)")
    parser.add_argument("--json", type=Path, help="also dump the raw numbers here")
    parser.add_argument("--repeats", type=int, default=3,
                        help="alternating runs of each scaling case, the best kept (default 3)")
    parser.add_argument("--baseline", type=Path,
                        help="a source tree (e.g. `git archive` of an earlier commit) whose "
                             "1- and 2-worker sweeps run alternating with this one's")
    parser.add_argument("--baseline-label", default="baseline",
                        help="what to call the baseline in the report (e.g. its commit)")
    parser.add_argument("--throughput-only", action="store_true",
                        help="only the per-worker throughput against --baseline (its own "
                             f"section, '{SECTION_THROUGHPUT} <label>')")
    args = parser.parse_args(argv)
    global BASELINE, BASELINE_LABEL
    BASELINE, BASELINE_LABEL = args.baseline, args.baseline_label
    if args.write and args.quick:
        parser.error("--write records the full run; run it without --quick")
    if args.throughput_only and args.baseline is None:
        parser.error("--throughput-only compares against a --baseline tree")
    import tempfile

    work = args.work or Path(tempfile.mkdtemp(prefix="sweep_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    log = print
    log(f"[sweep_bench] load average {loadavg()}, outputs in {work}")
    scale_samples = 4 if args.quick else 30
    big_samples, stop_after = (10, 8) if args.quick else (500, 500)
    log(f"[sweep_bench] scaling on {2 * scale_samples} cases")
    scale = scaling(work, scale_samples, log, 1 if args.quick else args.repeats,
                    ray=not args.throughput_only)
    if args.throughput_only:
        command = "python bench/sweep_bench.py " + " ".join(
            argv if argv is not None else sys.argv[1:])
        text = throughput_report(scale, command)
        print(text)
        if args.write:
            results_section(text, f"{SECTION_THROUGHPUT} {BASELINE_LABEL}", RESULTS)
        return 0
    log(f"[sweep_bench] {2 * big_samples} cases, SIGINT after {stop_after}, --resume")
    big = stop_and_resume(work, big_samples, stop_after, log)
    figure = write_memory_figure(big, FIGURE if args.write else work / "sweep_memory.png")
    command = COMMAND if args.write else "python bench/sweep_bench.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    text = report(scale, big, figure if args.write else None, command.strip(),
                  time.monotonic() - t0)
    print(text)
    if args.json:
        raw = {"scaling": {k: {kk: vv for kk, vv in v.items() if kk != "rows"}
                           for k, v in scale.items()},
               "big": {k: v for k, v in big.items() if k != "rows"}}
        args.json.write_text(json.dumps(raw, indent=1, default=float))
    if args.write:
        results_section(text, SECTION, RESULTS)
        log(f"[sweep_bench] wrote {RESULTS.relative_to(ROOT)} and {FIGURE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
