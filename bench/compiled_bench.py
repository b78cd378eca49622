"""Compiled NLP benchmark: the planner with its NLP compiled (srb_jump_planner.compiled_nlp).

In one run, on the wheel biped's default NLP (condensed, fatrop, IPOPT fallback):

* the cold compile into an empty cache folder (the first start on a machine);
* hot solves, compiled and interpreted interleaved, each from the cold guess: the default
  vertical jump and the forward 0.20 m and 0.30 m jumps (median of --repeats);
* the seed formulation built and solved per run (the baseline of a script that builds the
  NLP at every call) against the compiled hot vertical solve;
* a whole `srb-jump plan --height 0.10` process with the cache warm, against
  `python -c "import casadi, numpy, mujoco"` (interleaved);
* planner_node from start to its "ready" line with the cache warm (interpreted beside it).

    .venv/bin/python bench/compiled_bench.py            # about 3 min on 2 cores
    .venv/bin/python bench/compiled_bench.py --write    # also the section of RESULTS.md
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from planner_bench import machine_line, seed_per_run_ms, write_section

ROOT = Path(__file__).resolve().parents[1]
REQUESTS = ({"height": 0.10}, {"height": 0.10, "forward": 0.20},
            {"height": 0.10, "forward": 0.30})
TITLE = "## Compiled NLP"


def planners(cache, progress):
    """(compiled planner, interpreted planner, config, times) of the default NLP."""
    from srb_jump_planner.planner import JumpPlanner
    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.robot import load_robot
    robot, config = load_robot("wheel_biped"), load_planner_config()
    os.environ.update(SRB_JUMP_CACHE_DIR=str(cache), SRB_JUMP_COMPILED_NLP="auto")
    t0 = time.perf_counter()
    JumpPlanner(robot, config, progress=progress)   # the cold compile
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    again = JumpPlanner(robot, config)
    load_s = time.perf_counter() - t0
    assert again.prepare(again.default_spec()).compiled is not None
    os.environ["SRB_JUMP_COMPILED_NLP"] = "off"
    t0 = time.perf_counter()
    interpreted = JumpPlanner(robot, config)
    build_s = time.perf_counter() - t0
    return again, interpreted, config, {"compile_s": compile_s, "load_s": load_s,
                                            "build_s": build_s}


def hot_solves(compiled, interpreted, repeats):
    """Median hot solve [ms] and iterations per request and path, interleaved."""
    rows = []
    for request in REQUESTS:
        times = {"compiled": [], "interpreted": []}
        iterations = {}
        for _ in range(repeats):
            for name, planner in (("compiled", compiled), ("interpreted", interpreted)):
                plan = planner.solve(planner.create_spec(**request), warm_start=False)
                times[name].append(plan.solver.solve_time_s)
                iterations[name] = plan.solver.iterations
        rows.append({"request": request, **{f"{k}_ms": float(np.median(v) * 1e3)
                                            for k, v in times.items()},
                     "iterations": iterations})
    return rows


def processes(cache, repeats):
    """Median wall of a warm `srb-jump plan` process and of the bare imports [s]."""
    env = {**os.environ, "SRB_JUMP_CACHE_DIR": str(cache), "SRB_JUMP_COMPILED_NLP": "auto"}
    out = tempfile.mkdtemp(prefix="compiled-bench-")
    imports = [sys.executable, "-c", "import casadi, numpy, mujoco"]
    walls = {"plan": [], "imports": []}
    for i in range(repeats):
        # The files of a whole plan (JSON, CSV, C header), each run into a new folder.
        plan = [sys.executable, "-m", "srb_jump_apps.cli", "plan", "--height", "0.10",
                "--out", f"{out}/{i}", "--quiet"]
        for name, cmd in (("plan", plan), ("imports", imports)):
            t = time.perf_counter()
            subprocess.run(cmd, cwd=ROOT, env=env, check=True, capture_output=True)
            walls[name].append(time.perf_counter() - t)
    return {k: float(np.median(v)) for k, v in walls.items()}


def node_ready(cache, mode, repeats):
    """Median time from planner_node's start to its "ready" log line [s]."""
    env = {**os.environ, "SRB_JUMP_CACHE_DIR": str(cache), "SRB_JUMP_COMPILED_NLP": mode,
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "47")}
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        proc = subprocess.Popen([sys.executable, str(ROOT / "srb_jump_ros" / "planner_node.py")],
                                cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        for line in proc.stdout:
            if "ready" in line:
                times.append(time.perf_counter() - t)
                break
        proc.terminate()
        proc.wait(timeout=30)
    return float(np.median(times)) if times else float("nan")


def markdown(m, rows, command):
    vertical = rows[0]["compiled_ms"]
    lines = [TITLE, "", machine_line(command), "",
             "The wheel biped's default NLP (condensed, 1152 variables, fatrop with the IPOPT "
             "fallback), compiled by `srb_jump_planner.compiled_nlp` (fatrop's functions at "
             "-Og, the fallback's at -O0, one C file per function, compiled side by side) and "
             "loaded from the cache folder; the interpreted NLP beside it in the same run.", "",
             "| measure | value | floor | met |", "|---|---|---|---|",
             f"| cold compile (empty cache), whole constructor | {m['compile_s']:.0f} s | "
             f"<= 90 s | {'yes' if m['compile_s'] <= 90 else 'no'} |",
             f"| constructor, warm cache (load) | {m['load_s'] * 1e3:.0f} ms | | |",
             f"| constructor, interpreted (build) | {m['build_s'] * 1e3:.0f} ms | | |"]
    for r in rows:
        req = ", ".join(f"{k} {v:g}" for k, v in r["request"].items())
        lines.append(f"| hot solve {req}: compiled / interpreted | {r['compiled_ms']:.1f} / "
                     f"{r['interpreted_ms']:.1f} ms ({r['iterations']['compiled']} / "
                     f"{r['iterations']['interpreted']} it.) | | |")
    ratio = m["seed_ms"] / vertical
    lines += [f"| seed NLP built and solved per run | {m['seed_ms']:.0f} ms | | |",
              f"| seed per run / compiled hot vertical | {ratio:.0f}x | >= 100x | "
              f"{'yes' if ratio >= 100 else 'no'} |"]
    for r in rows[1:]:
        f = r["compiled_ms"] / vertical
        lines.append(f"| {r['request']['forward']:.2f} m forward / vertical hot solve "
                     f"(compiled) | {f:.2f} | <= 1.5 | {'yes' if f <= 1.5 else 'no'} |")
    proc = m["processes"]
    pr = proc["plan"] / proc["imports"]
    lines += [f"| `srb-jump plan --height 0.10` process, warm cache | {proc['plan']:.2f} s | "
              "| |",
              f"| `python -c \"import casadi, numpy, mujoco\"` | {proc['imports']:.2f} s | | |",
              f"| plan process / imports | {pr:.2f} | <= 2 | {'yes' if pr <= 2 else 'no'} |",
              f"| planner_node start to ready, warm cache | {m['node_compiled_s']:.2f} s | "
              f"<= 1 s | {'yes' if m['node_compiled_s'] <= 1 else 'no'} |",
              f"| planner_node start to ready, interpreted | {m['node_interpreted_s']:.2f} s "
              "| | |", ""]
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--write", action="store_true", help="replace the RESULTS.md section")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="compiled-nlp-cache-") as tmp:
        cache = Path(tmp)
        compiled, interpreted, config, m = planners(cache, lambda s: print(s, flush=True))
        print(f"compile {m['compile_s']:.0f} s, load {m['load_s'] * 1e3:.0f} ms, build "
              f"{m['build_s'] * 1e3:.0f} ms", flush=True)
        rows = hot_solves(compiled, interpreted, args.repeats)
        for r in rows:
            print(r, flush=True)
        m["seed_ms"] = seed_per_run_ms(compiled.robot, config, max(3, args.repeats // 3))
        m["processes"] = processes(cache, 5)
        m["node_compiled_s"] = node_ready(cache, "cached", 3)
        m["node_interpreted_s"] = node_ready(cache, "off", 3)
    command = "python bench/compiled_bench.py" + (" --write" if args.write else "")
    text = markdown(m, rows, command)
    print(text)
    if args.write:
        write_section(text, TITLE)


if __name__ == "__main__":
    main()
