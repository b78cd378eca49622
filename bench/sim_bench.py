"""Simulator benchmark: standing, vertical/forward/turn jumps, robustness sweep, speed.

Runs the real planner's plans when the planner is importable (falls back to the analytic
reference plan of test/reference_plan.py otherwise) and prints a Markdown report that goes
into the "## Simulator" section of bench/RESULTS.md.

    python bench/sim_bench.py                 # everything (~3-4 min on 2 cores)
    python bench/sim_bench.py --only sweep    # one part: stand, jumps, sweep
    python bench/sim_bench.py --write         # also replace the Simulator section of RESULTS.md
"""

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from machine import cpu_model

from sim_bridge.runner import run_jump
from sim_bridge.simulation import Mode, Simulation
from srb_jump_apps.sweep.cli import run_command as run_sweep

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))

from reference_plan import planner_or_reference_plan  # noqa: E402 - a test helper, from test/


def make_plan(height=0.10, forward=0.0, yaw=0.0, stand_height=None):
    """A plan (JSON object) from the real planner if it solves, else the analytic reference."""
    return planner_or_reference_plan(height=height, forward=forward, yaw=yaw,
                                     stand_height=stand_height)


def machine():
    """Nproc and CPU model."""
    return os.cpu_count(), cpu_model()


def bench_stand():
    """10 s standing at 0.16, 0.18, 0.20 m (with sensor noise); pitch after 1 s."""
    rows = []
    for h in (0.16, 0.18, 0.20):
        for pert in ("", "noise=1.0,tilt=0.03,seed=1"):
            sim = Simulation(stand_height=h, perturb=pert)
            worst = 0.0
            t0 = time.perf_counter()
            for _ in range(10000):
                sim.step()
                if sim.time > 1.0:
                    worst = max(worst, abs(sim.true_euler[1]))
            wall = time.perf_counter() - t0
            rows.append({"height": h, "perturb": pert or "none",
                         "fell": sim.mode == Mode.FALLEN,
                         "max_pitch_after_1s_deg": float(np.degrees(worst)),
                         "rtf": 10.0 / wall})
    return rows


def bare_steps(model, qpos, qvel, ctrl, n, restart=100):
    """Wall time [s] of n bare mj_step calls on `model` from a state, restarted every `restart`.

    The controls are held, so the state is put back every `restart` steps (0.1 s at 1 ms):
    the physics stays that of a standing robot.
    """
    d = mujoco.MjData(model)
    t = 0.0
    done = 0
    while done < n:
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
        mujoco.mj_forward(model, d)
        k = min(restart, n - done)
        t0 = time.perf_counter()
        for _ in range(k):
            mujoco.mj_step(model, d)
        t += time.perf_counter() - t0
        done += k
    return t


def bench_speed(rounds=3, seconds=2.0):
    """Real-time factor of the simulator against bare mj_step on the same model, one run.

    Per robot: standing with sensor noise (the balance every tick; the quadruped's force QP
    every tick), and a whole jump (stand 0.3 s, push, flight, landing, 1 s settling). Each is
    timed `rounds` times alternating with bare mj_step on the same model from the same
    standing state, and the best of each kept: other processes on the machine slow a run,
    they never speed one up, so the ratio of the bests is the one least biased by them.
    """
    rows = []
    for robot, jump in (("wheel_biped", dict(height=0.10, forward=0.20)),
                        ("quadruped", dict(height=0.10, forward=0.30))):
        plan, source = planner_or_reference_plan(robot=robot, **jump)
        stand, bare, jumps = [], [], []
        # One jump first, untimed: the process's first use of each code path (imports, the
        # compiled kernels' cache) is not the loop's speed.
        run_jump(plan, stand_time=0.1, settle_time=0.0, keep_log=False)
        n = int(round(seconds * 1000))
        for _ in range(rounds):
            sim = Simulation(robot=robot, perturb="noise=1.0,seed=1")
            sim.step_for(0.3)
            q, v, u = sim.data.qpos.copy(), sim.data.qvel.copy(), sim.data.ctrl.copy()
            steps = int(round(seconds / sim.model.opt.timestep))
            t0 = time.perf_counter()
            sim.step_for(seconds)
            stand.append(seconds / (time.perf_counter() - t0))
            bare.append(seconds / bare_steps(sim.model, q, v, u, steps))
            res = run_jump(plan, perturb="noise=1.0,seed=1", stand_time=0.3, settle_time=1.0,
                           keep_log=False)
            jumps.append(res.real_time_factor)
        rows.append({"robot": robot, "jump": ", ".join(f"{k} {v:g}" for k, v in jump.items()),
                     "plan_source": source, "stand_rtf": max(stand), "jump_rtf": max(jumps),
                     "bare_rtf": max(bare), "n": n})
    return rows


def bench_speed_against(baseline, rounds):
    """bench_speed of this tree and of `baseline`, each in processes of its own, alternating.

    Rows of this tree with the baseline's figures under `base_*` keys.
    """
    runs = {"base": [], "this": []}
    with tempfile.TemporaryDirectory(prefix="sim_speed_") as tmp:
        for k in range(rounds):
            for name, path in (("base", baseline), ("this", ROOT)):
                out = Path(tmp) / f"{name}-{k}.json"
                env = dict(os.environ, PYTHONPATH=str(path))
                subprocess.run([sys.executable, str(Path(__file__).resolve()), "--only", "speed",
                                "--rounds", "1", "--json", str(out)], env=env, check=True,
                               cwd=tmp, capture_output=True)
                runs[name].append(json.loads(out.read_text())["speed"])
    rows = []
    for i, row in enumerate(runs["this"][0]):
        best = {key: max(r[i][key] for r in runs["this"]) for key in ("stand_rtf", "jump_rtf",
                                                                     "bare_rtf")}
        base = {f"base_{key}": max(r[i][key] for r in runs["base"])
                for key in ("stand_rtf", "jump_rtf", "bare_rtf")}
        rows.append({**row, **best, **base})
    return rows


def bench_jumps():
    """Vertical, forward and turn jumps (nominal)."""
    cases = [("vertical h=0.10", dict(height=0.10)),
             ("vertical h=0.05", dict(height=0.05)),
             ("vertical h=0.10, stand 0.16", dict(height=0.10, stand_height=0.16)),
             ("vertical h=0.10, stand 0.24", dict(height=0.10, stand_height=0.24)),
             ("vertical h=0.15", dict(height=0.15)),
             ("forward 0.15 m", dict(height=0.10, forward=0.15)),
             ("forward 0.18 m", dict(height=0.10, forward=0.18)),
             ("forward 0.20 m", dict(height=0.10, forward=0.20)),
             ("turn 90 deg", dict(height=0.10, yaw=np.pi / 2))]
    rows = []
    for name, kw in cases:
        plan, source = make_plan(**kw)
        res = run_jump(plan, keep_log=False).to_dict()
        res["case"] = name
        res["plan_source"] = source
        rows.append(res)
    return rows


def bench_sweep(n=20, seed=0, forward=0.0):
    """N jumps with mass +-10 %, friction 0.6-1.2, initial pitch +-2 deg, sensor noise.

    One `srb-jump sweep` Monte Carlo run on all cores; its rows carry every result field and
    the perturbation text (`perturb_text`).
    """
    # Triggered 0.3 s after the tilted start, while the balance is still recovering.
    options = ["--height", "0.10", f"--forward={forward!r}", "--perturb-samples", str(n),
               "--mass", "0.9:1.1", "--friction", "0.6:1.2", "--tilt=-0.035:0.035",
               "--noise", "1.0", "--seed", str(seed), "--stand-time", "0.3", "--quiet"]
    with tempfile.TemporaryDirectory(prefix="sim_bench_") as tmp:
        rows = run_sweep(options, Path(tmp) / "sweep")
    for row in rows:
        row["plan_source"] = f"planner:{row['solver']}" if row["solver"] else "not planned"
    return rows


def _fmt(x, digits=3):
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


SPEED_FLOOR = 0.15   # simulator RTF over bare mj_step's on the same model, same run


def floors(stand, jumps, sweep, speed=()):
    """Summary table: each floor against what was measured."""
    rows = []
    for r in speed:
        worst = min(r["stand_rtf"], r["jump_rtf"]) / r["bare_rtf"]
        rows.append((f"{r['robot']}: real-time factor >= {SPEED_FLOOR}x bare mj_step's "
                     f"(same model, same run), standing and jumping",
                     f"{r['stand_rtf']:.1f} / {r['jump_rtf']:.1f} vs {r['bare_rtf']:.0f}: "
                     f"{r['stand_rtf'] / r['bare_rtf']:.3f}x / "
                     f"{r['jump_rtf'] / r['bare_rtf']:.3f}x",
                     worst >= SPEED_FLOOR))
    if stand:
        worst = max(r["max_pitch_after_1s_deg"] for r in stand)
        fell = any(r["fell"] for r in stand)
        rows.append(("Stands 10 s at 0.16/0.18/0.20 m, pitch within 2 deg after 1 s",
                     f"{'fell' if fell else 'no fall'}, worst {worst:.2f} deg",
                     not fell and worst < 2.0))
    by_case = {r["case"]: r for r in jumps}
    v = by_case.get("vertical h=0.10")
    if v:
        rows.append(("Vertical jump: rise within +-15 %, no fall, settles in 2 s, pitch < 20 deg",
                     f"apex {v['achieved_apex']:.3f} / {v['planned_apex']:.3f} m "
                     f"({100 * v['apex_error_rel']:+.1f} %), settle "
                     f"{v.get('settle_time_s') or 0:.2f} s, "
                     f"pitch {np.degrees(v['max_abs_pitch']):.1f} deg",
                     v["success"] and abs(v["apex_error_rel"]) <= 0.15
                     and np.degrees(v["max_abs_pitch"]) < 20))
    for name in ("forward 0.15 m", "forward 0.18 m", "forward 0.20 m"):
        f = by_case.get(name)
        if f:
            rows.append((f"Forward jump ({name[8:]}): lands within 5 cm, settles",
                         f"landing error {f.get('landing_error') or float('nan'):.3f} m, "
                         f"settled {_fmt(f.get('settled'))}",
                         f["success"] and (f.get("landing_error") or 1) < 0.05))
    t = by_case.get("turn 90 deg")
    if t:
        rows.append(("Turn jump 90 deg: yaw error under 15 deg",
                     f"{np.degrees(abs(t['yaw_error_touchdown'])):.1f} deg at touchdown, "
                     f"{np.degrees(abs(t['yaw_error'])):.1f} deg settled",
                     t["success"] and np.degrees(abs(t["yaw_error_touchdown"])) < 15))
    if sweep:
        ok = sum(1 for r in sweep if r["success"])
        rows.append(("Robustness: >= 18 of 20 perturbed vertical jumps succeed",
                     f"{ok}/{len(sweep)}", ok >= 18))
    if jumps:
        rate = min(r["control_rate_hz"] for r in jumps)
        rtf = [r["real_time_factor"] for r in jumps]
        rows.append(("Control >= 500 Hz with the QP every tick; headless RTF >= 5",
                     f"{rate:.0f} Hz, QP every push tick; RTF median {np.median(rtf):.1f}, "
                     f"min {min(rtf):.1f}", rate >= 500 and np.median(rtf) >= 5))
    if not rows:
        return []
    out = ["| floor | measured | met |", "|---|---|---|"]
    out += [f"| {a} | {b} | {'yes' if c else 'NO'} |" for a, b, c in rows]
    return out + [""]


def report(stand, jumps, sweep, sweep_fwd=(), speed=()):
    """Markdown report."""
    nproc, cpu = machine()
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    out = ["## Simulator", "",
           f"`python bench/sim_bench.py` on {nproc} cores, {cpu}; commit {commit}; "
           f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. MuJoCo 1 ms step, control "
           "and contact-force QP (DAQP, `push.qp_solver`) every tick at 1 kHz. Plans from the "
           "planner (`planner:<solver>`). Real-time factors are wall-clock and drop when other "
           "processes share the two cores. Tests: `python -m pytest test/test_sim*.py` "
           "(about 30 s).", ""]
    out += floors(stand, jumps, sweep, speed)
    if speed:
        out += ["### Speed against bare MuJoCo", "",
                "Real-time factor (simulated over wall time) of the simulator (estimator, "
                "controller, force QP every tick where the robot uses it, physics) and of bare "
                "`mj_step` on the same model from the same standing state (controls held, the "
                "state put back every 0.1 s), timed alternately in one run, best of 3 each. "
                "Standing 2 s with sensor noise; the jump is a whole `run_jump` (0.3 s stand, "
                "push, flight, landing, 1 s settling, with the simulator's set-up: model, "
                "plan gate, LQR gains), after one untimed jump in the same process (its first "
                "use of the code). With a baseline (`--baseline`) its rows are the same "
                "parts of that tree, timed alternately with this one, each in a process of "
                "its own.", "",
                "| robot | jump | code | bare mj_step RTF | standing RTF (ratio) | "
                "jump RTF (ratio) |", "|---|---|---|---|---|---|"]
        for r in speed:
            codes = [("this", "")] + ([(r["baseline_label"], "base_")]
                                      if "base_bare_rtf" in r else [])
            for code, k in codes:
                out.append(f"| {r['robot']} | {r['jump']} ({r['plan_source']}) | {code} | "
                           f"{r[k + 'bare_rtf']:.0f} | {r[k + 'stand_rtf']:.1f} "
                           f"({r[k + 'stand_rtf'] / r[k + 'bare_rtf']:.3f}) | "
                           f"{r[k + 'jump_rtf']:.1f} "
                           f"({r[k + 'jump_rtf'] / r[k + 'bare_rtf']:.3f}) |")
        out.append("")
    if stand:
        out += ["### Standing 10 s", "",
                "| stand height [m] | perturbation | fell | max abs pitch after 1 s [deg] | RTF |",
                "|---|---|---|---|---|"]
        for r in stand:
            out.append(f"| {r['height']:.2f} | {r['perturb']} | {_fmt(r['fell'])} | "
                       f"{r['max_pitch_after_1s_deg']:.2f} | {r['rtf']:.1f} |")
        out.append("")
    if jumps:
        out += ["### Jumps (nominal)", "",
                "Apex = CoM rise above the start height (the request's `height`); flight rise = "
                "apex above the take-off CoM height. Landing error = horizontal CoM distance "
                "from the plan at touchdown. Yaw error at touchdown and after settling.", "",
                "| case | plan | success | apex plan / sim [m] | apex error (rel.) | flight rise "
                "plan / sim [m] | landing error [m] | yaw error td / end [deg] | "
                "max abs pitch [deg] | tracking RMS [m] | settle [s] | RTF | QP median [us] |",
                "|" + "---|" * 13]
        for r in jumps:
            yaw_td = r.get("yaw_error_touchdown")
            yaw_end = r.get("yaw_error")
            out.append(
                f"| {r['case']} | {r['plan_source']} | {_fmt(r['success'])} | "
                f"{_fmt(r.get('planned_apex'))} / {_fmt(r.get('achieved_apex'))} | "
                f"{_fmt(r.get('apex_error_rel'))} | {_fmt(r.get('planned_flight_rise'))} / "
                f"{_fmt(r.get('achieved_flight_rise'))} | {_fmt(r.get('landing_error'))} | "
                f"{_fmt(np.degrees(abs(yaw_td)) if yaw_td is not None else None, 1)} / "
                f"{_fmt(np.degrees(abs(yaw_end)) if yaw_end is not None else None, 1)} | "
                f"{_fmt(np.degrees(r.get('max_abs_pitch', 0)), 1)} | "
                f"{_fmt(r.get('tracking_rms'))} | {_fmt(r.get('settle_time_s'), 2)} | "
                f"{_fmt(r.get('real_time_factor'), 1)} | {_fmt(r.get('qp_solve_us_median'), 0)} |")
        out.append("")
    if sweep:
        ok = sum(1 for r in sweep if r["success"])
        errs = [abs(r["apex_error_rel"]) for r in sweep if r.get("apex_error_rel") is not None]
        within = sum(1 for r in sweep
                     if r["success"] and abs(r.get("apex_error_rel") or 1) <= 0.15)
        out += [f"### Robustness sweep: {len(sweep)} vertical jumps", "",
                "mass x U(0.9, 1.1) against the planner's model, friction U(0.6, 1.2), "
                "initial pitch U(-2, 2) deg, sensor noise 1.0 (seeded); the jump is triggered "
                "0.3 s after the tilted start.", "",
                f"**{ok}/{len(sweep)} succeeded** (no fall, landed, settled within 2 s); "
                f"{within}/{len(sweep)} also within +-15 % apex; median |apex error| "
                f"{np.median(errs):.3f}, worst {np.max(errs):.3f}; max abs pitch "
                f"{np.degrees(max(r.get('max_abs_pitch') or 0 for r in sweep)):.1f} deg.", "",
                "| perturbation | success | apex error (rel.) | landing error [m] | "
                "max pitch [deg] |",
                "|---|---|---|---|---|"]
        for r in sweep:
            # Rounded for the table; the row's perturb_text has the exact values.
            text = (f"mass={r['perturb_mass']:.3f},friction={r['perturb_friction']:.3f},"
                    f"tilt={r['perturb_tilt']:.4f},noise={r['perturb_noise']:g},"
                    f"seed={r['perturb_seed']}")
            out.append(f"| {text} | {_fmt(r['success'])} | "
                       f"{_fmt(r.get('apex_error_rel'))} | {_fmt(r.get('landing_error'))} | "
                       f"{_fmt(np.degrees(r.get('max_abs_pitch') or 0), 1)} |")
        out.append("")
    if sweep_fwd:
        ok = sum(1 for r in sweep_fwd if r["success"])
        land = [r["landing_error"] for r in sweep_fwd if r.get("landing_error") is not None]
        within = sum(1 for r in sweep_fwd
                     if r["success"] and r.get("landing_error") is not None
                     and r["landing_error"] < 0.05)
        out += [f"### Robustness sweep: {len(sweep_fwd)} forward jumps of 0.18 m", "",
                "Same perturbation ranges as above.", "",
                f"**{ok}/{len(sweep_fwd)} succeeded**; {within}/{len(sweep_fwd)} also landed "
                f"within 5 cm; landing error median {np.median(land):.3f} m, worst "
                f"{np.max(land):.3f} m; max abs pitch "
                f"{np.degrees(max(r.get('max_abs_pitch') or 0 for r in sweep_fwd)):.1f} deg.", ""]
    return "\n".join(out) + "\n"


def write_section(text, path=ROOT / "bench" / "RESULTS.md"):
    """Replace (or append) the '## Simulator' section of RESULTS.md, leaving others alone."""
    old = path.read_text(encoding="utf-8") if path.exists() else "# Benchmark results\n\n"
    pattern = re.compile(r"^## Simulator\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(old):
        new = pattern.sub(lambda _m: text + "\n", old, count=1)
    else:
        new = old.rstrip("\n") + "\n\n" + text
    path.write_text(new, encoding="utf-8")


def main(argv=None):
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("stand", "jumps", "sweep", "speed"))
    parser.add_argument("--rounds", type=int, default=3, help="speed: best of this many")
    parser.add_argument("--baseline", type=Path,
                        help="speed: also time the simulator of this source tree (e.g. a "
                             "`git archive` of an earlier commit), alternating with this one")
    parser.add_argument("--baseline-label", default="baseline",
                        help="what to call the baseline in the report (e.g. its commit)")
    parser.add_argument("--sweep-n", type=int, default=20)
    parser.add_argument("--write", action="store_true", help="update bench/RESULTS.md")
    parser.add_argument("--json", help="also dump the raw rows to this file")
    args = parser.parse_args(argv)
    speed = []
    if args.only in (None, "speed"):
        speed = (bench_speed_against(args.baseline, args.rounds) if args.baseline
                 else bench_speed(args.rounds))
    stand = bench_stand() if args.only in (None, "stand") else []
    jumps = bench_jumps() if args.only in (None, "jumps") else []
    sweep = bench_sweep(args.sweep_n) if args.only in (None, "sweep") else []
    sweep_fwd = bench_sweep(10, seed=1, forward=0.18) if args.only in (None, "sweep") else []
    for row in speed:
        row["baseline_label"] = args.baseline_label
    text = report(stand, jumps, sweep, sweep_fwd, speed)
    print(text)
    if args.json:
        rows = {"speed": speed, "stand": stand, "jumps": jumps, "sweep": sweep,
                "sweep_forward": sweep_fwd}
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))
    if args.write:
        write_section(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
