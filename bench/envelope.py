"""Jump envelope of the wheel biped: plan and simulate a grid of jumps, pass or fail each.

What it measures, per case (a jump request at a stand height):

* planning (config/planner.yaml; each sweep worker keeps one JumpPlanner for its cases): the
  solver that produced the plan (and the one it fell back from), iterations, solve time, the
  plan's largest |pitch| and |roll|, the largest knot-to-knot change of any contact force
  component within a stance phase ("force step", N), and the share of stance knots at which a
  normal force sits on the robot's max_normal_force bound;
* the headless simulation of that plan: success, fall, apex error, landing error, largest
  |pitch|, settle time.

Both run through `srb-jump sweep` (srb_jump_apps.sweep): the cases go to the command as a few
grids (the forward values that share their heights and the other request fields make one
grid), each with --save-plans so the force figures come from the plans themselves.

A case passes when all of these hold:

* planned by fatrop without a fallback to another solver;
* plan max |pitch| <= 10 deg;
* the simulation did not fall;
* |apex error| <= 5 % of the planned rise;
* landing error <= 2 cm (horizontal CoM distance from the plan at touchdown);
* simulated max |pitch| <= 15 deg;
* settled, within 2 s of touchdown.

Grid: forward {0, 0.10, 0.20, 0.30} m x height {0.08, 0.12, 0.16, 0.20} m at stand 0.18 m;
backward 0.20 m, lateral 0.10 m, forward 0.20 m with a 90 deg turn (height 0.12 m, stand
0.18 m); the vertical and the 0.20 m forward jump (height 0.12 m) at stand 0.16 and 0.20 m.

`--perturbed` adds a sweep: 20 forward jumps of 0.20 m at height 0.10 m and 20 at 0.08 m, each
with mass x U(0.9, 1.1), friction U(0.6, 1.2), initial tilt U(-0.035, 0.035) rad, sensor noise
1.0: one `srb-jump sweep` Monte Carlo run (seeded; the same mass, friction and tilt at both
heights, each run with a sensor-noise seed of its own). It reports the simulation's successes
per height; it does not change the exit code.

    .venv/bin/python bench/envelope.py                # grid, prints the Markdown table
    .venv/bin/python bench/envelope.py --quick        # 4 cases (and 2 perturbed per height)
    .venv/bin/python bench/envelope.py --write --perturbed   # also "## Jump envelope" of
                                                      # bench/RESULTS.md and bench/envelope.png

Exit code 0 when every case passes, 1 otherwise.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import describe
from planner_bench import write_section as results_section

from srb_jump_apps.sweep.cli import run_command as run_sweep
from srb_jump_planner.plan import load_plan
from srb_jump_planner.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "RESULTS.md"
FIGURE = ROOT / "bench" / "envelope.png"
SECTION = "## Jump envelope"
COMMAND = ".venv/bin/python bench/envelope.py --write --perturbed"

# Pass criteria (see the module docstring).
MAX_PLAN_PITCH_DEG = 10.0
MAX_SIM_PITCH_DEG = 15.0
MAX_APEX_ERROR_REL = 0.05
MAX_LANDING_ERROR_M = 0.02
MAX_SETTLE_S = 2.0
# A normal force within this share of max_normal_force counts as on the bound: interior-point
# solvers stop a little inside it.
AT_BOUND_TOL = 1e-3

STAND = 0.18
GRID_FORWARD = (0.0, 0.10, 0.20, 0.30)
GRID_HEIGHT = (0.08, 0.12, 0.16, 0.20)
PERTURBED_HEIGHTS = (0.10, 0.08)
PERTURBED_FORWARD = 0.20


def case(forward=0.0, height=0.12, lateral=0.0, yaw=0.0, stand=STAND):
    """One jump request as a plain dict (the keyword names of JumpPlanner.create_spec)."""
    return {"forward": forward, "lateral": lateral, "yaw": yaw, "height": height,
            "stand_height": stand}


def grid_cases(quick=False):
    """The benchmark's cases (4 diverse ones with quick, for checking the script)."""
    if quick:
        return [case(0.0, 0.12), case(0.20, 0.08), case(0.30, 0.20),
                case(0.20, 0.12, yaw=1.5708)]
    cases = [case(f, h) for h in GRID_HEIGHT for f in GRID_FORWARD]
    cases += [case(-0.20), case(0.0, lateral=0.10), case(0.20, yaw=1.5708)]
    cases += [case(f, 0.12, stand=s) for s in (0.16, 0.20) for f in (0.0, 0.20)]
    return cases


def force_figures(plan, max_normal_force):
    """(largest force step within a stance phase [N], share of stance knots at the Fz bound).

    Only steps between two knots of the same stance phase count: the jumps at take-off and
    touchdown are the schedule, not roughness of the solution.
    """
    forces = np.asarray(plan.forces, dtype=float)        # N x C x 3
    phase = np.asarray(plan.phase_index)
    stance = phase != 1
    same = (phase[1:] == phase[:-1]) & stance[1:]
    steps = np.abs(np.diff(forces, axis=0))[same]
    step = float(steps.max()) if steps.size else 0.0
    fz = forces[stance][:, :, 2]
    at_bound = (fz >= (1.0 - AT_BOUND_TOL) * max_normal_force).any(axis=1)
    share = float(at_bound.mean()) if at_bound.size else 0.0
    return step, share


# Planner errors as the rows of a sweep name them (plan_status) and as this report does.
_PLAN_ERRORS = {"infeasible": "InfeasibleError", "invalid": "SpecError",
                "solver_failed": "SolverError", "timeout": "SolverError"}


def envelope_row(row, plans_dir, max_normal_force):
    """A row of `srb-jump sweep` as this benchmark's case row (plan figures, `sim` result)."""
    request = case(row["forward"], row["height"], row["lateral"], row["yaw"],
                   row["stand_height"])
    out = {"request": request}
    if row["plan_status"] != "ok":
        kind = _PLAN_ERRORS.get(row["plan_status"], row["plan_status"])
        out["plan_error"] = f"{kind}: {row['plan_error']}"
        return out
    plan = load_plan(Path(plans_dir) / f"{row['case_id']}.json")
    step, share = force_figures(plan, max_normal_force)
    out.update(plan_id=row["plan_id"], solver=row["solver"],
               fallback_from=row["fallback_from"], iterations=row["iterations"],
               solve_ms=1e3 * row["solve_time_s"], setup_s=row["setup_time_s"],
               plan_pitch_deg=float(np.degrees(np.abs(plan.euler[:, 1]).max())),
               plan_roll_deg=float(np.degrees(np.abs(plan.euler[:, 0]).max())),
               force_step_n=step, at_bound_share=share)
    out["sim"] = sim_result(row)
    return out


def sim_result(row):
    """The simulated result of a sweep row (a crash of the run is a failed result)."""
    if row.get("sim_status") != "ok":
        return {"success": False, "error": row.get("sim_error") or "not simulated"}
    return {k: row.get(k) for k in ("success", "failed", "fell", "fall_reason", "planned_apex",
                                    "achieved_apex", "apex_error", "apex_error_rel",
                                    "landing_error", "max_abs_pitch", "max_abs_roll",
                                    "settled", "settle_time_s", "yaw_error",
                                    "real_time_factor")}


def sweep_blocks(cases):
    """The cases as grids for `srb-jump sweep`: [(heights, forwards, lateral, yaw, stand)].

    Cases that agree in lateral, yaw and stand height, and whose forward values have the same
    set of heights, are one grid; every case is in exactly one.
    """
    groups = {}
    for c in cases:
        key = (c["lateral"], c["yaw"], c["stand_height"])
        groups.setdefault(key, {}).setdefault(c["forward"], []).append(c["height"])
    blocks = []
    for (lateral, yaw, stand), by_forward in groups.items():
        by_heights = {}
        for forward, heights in by_forward.items():
            by_heights.setdefault(tuple(heights), []).append(forward)
        for heights, forwards in by_heights.items():
            blocks.append((heights, tuple(forwards), lateral, yaw, stand))
    return blocks


def _values(values):
    return ",".join(repr(float(v)) for v in values)


def _sim_reasons(sim):
    """Failed simulation criteria as (short code, text) pairs."""
    if sim.get("error"):
        return [("sim error", sim["error"])]
    out = []
    if sim.get("fell"):
        out.append(("fell", f"fell ({sim.get('fall_reason') or 'no reason given'})"))
    apex = sim.get("apex_error_rel")
    if apex is None or not abs(apex) <= MAX_APEX_ERROR_REL:
        out.append(("apex", "apex error " + ("-" if apex is None else f"{100 * apex:+.1f} %")))
    land = sim.get("landing_error")
    if land is None or not land <= MAX_LANDING_ERROR_M:
        out.append(("landing", "no touchdown" if land is None
                    else f"landing error {100 * land:.1f} cm"))
    pitch = sim.get("max_abs_pitch")
    if pitch is None or not np.degrees(pitch) <= MAX_SIM_PITCH_DEG:
        out.append(("sim pitch", "sim pitch " + ("-" if pitch is None
                                                  else f"{np.degrees(pitch):.1f} deg")))
    settle = sim.get("settle_time_s")
    if settle is None or settle > MAX_SETTLE_S:
        out.append(("settle", "not settled" if settle is None else f"settle {settle:.2f} s"))
    return out


def evaluate(row):
    """Set row['passed'] and row['reasons'] ((code, text) pairs of every failed criterion)."""
    if "plan_error" in row:
        reasons = [("plan failed", row["plan_error"])]
    else:
        reasons = []
        if row["solver"] != "fatrop" or row["fallback_from"] is not None:
            via = f" (fallback from {row['fallback_from']})" if row["fallback_from"] else ""
            reasons.append(("solver", f"solver {row['solver']}{via}"))
        if not row["plan_pitch_deg"] <= MAX_PLAN_PITCH_DEG:
            reasons.append(("plan pitch", f"plan pitch {row['plan_pitch_deg']:.1f} deg"))
        reasons += _sim_reasons(row.get("sim") or {"error": "not simulated"})
    row["reasons"] = reasons
    row["passed"] = not reasons
    return row


def perturbations(n, seed=0):
    """N perturbation strings (reproducible for a seed)."""
    rng = np.random.default_rng(seed)
    return [f"mass={rng.uniform(0.9, 1.1):.3f},friction={rng.uniform(0.6, 1.2):.3f},"
            f"tilt={rng.uniform(-0.035, 0.035):.4f},noise=1.0,seed={i}" for i in range(n)]


def run(cases, perturbed_n=0, seed=0, workers=2, log=print):
    """Plan and simulate every case with `srb-jump sweep`; returns (rows, perturbed groups)."""
    max_force = load_robot().max_normal_force
    by_key = {}
    with tempfile.TemporaryDirectory(prefix="envelope_") as tmp:
        for i, (heights, forwards, lateral, yaw, stand) in enumerate(sweep_blocks(cases)):
            out = Path(tmp) / f"grid{i}"
            options = ["--height", _values(heights), f"--forward={_values(forwards)}",
                       f"--lateral={lateral!r}", f"--yaw={yaw!r}", "--stand-height",
                       repr(stand), "--workers", str(workers), "--save-plans", "--quiet"]
            for row in run_sweep(options, out):
                r = envelope_row(row, out / "plans", max_force)
                by_key[tuple(r["request"][k] for k in ("forward", "lateral", "yaw", "height",
                                                       "stand_height"))] = r
        rows = []
        for request in cases:
            row = evaluate(by_key[tuple(request[k] for k in ("forward", "lateral", "yaw",
                                                            "height", "stand_height"))])
            rows.append(row)
            head = f"{_label(request)}: "
            if "plan_error" in row:
                log("[plan] " + head + row["plan_error"])
                continue
            log(f"[plan] {head}{row['solver']}/{row['iterations']} it, {row['solve_ms']:.0f} "
                f"ms, pitch {row['plan_pitch_deg']:.1f} deg")
            log("[sim]  " + head + ("pass" if row["passed"] else
                                    "FAIL: " + "; ".join(text for _, text in row["reasons"])))
        groups = []
        if perturbed_n:
            out = Path(tmp) / "perturbed"
            options = ["--height", _values(PERTURBED_HEIGHTS), "--forward",
                       repr(PERTURBED_FORWARD), "--perturb-samples", str(perturbed_n),
                       "--mass", "0.9:1.1", "--friction", "0.6:1.2", "--tilt=-0.035:0.035",
                       "--noise", "1.0", "--seed", str(seed), "--workers", str(workers),
                       "--save-plans", "--quiet"]
            runs = run_sweep(options, out)
            for height in PERTURBED_HEIGHTS:
                mine = [r for r in runs if r["height"] == height]
                plan = envelope_row(mine[0], out / "plans", max_force)
                plan.pop("sim", None)
                groups.append({"request": case(PERTURBED_FORWARD, height), "plan": plan,
                               "perturb": [r["perturb_text"] for r in mine],
                               "runs": [dict(sim_result(r), perturb_text=r["perturb_text"])
                                        for r in mine if r["plan_status"] == "ok"]})
                ok = sum(1 for r in groups[-1]["runs"] if r.get("success"))
                log(f"[perturbed] height {height:.2f}: {ok}/{len(mine)} succeeded")
    return rows, groups


def _label(request):
    parts = [f"fwd {request['forward']:+.2f}", f"h {request['height']:.2f}"]
    if request["lateral"]:
        parts.append(f"lat {request['lateral']:+.2f}")
    if request["yaw"]:
        parts.append(f"yaw {np.degrees(request['yaw']):.0f} deg")
    parts.append(f"stand {request['stand_height']:.2f}")
    return " ".join(parts)


def _num(value, scale=1.0, digits=1):
    if value is None or not np.isfinite(value):
        return "-"
    return f"{scale * value:.{digits}f}"


def _cell(text, limit=90):
    """Table-safe text: no pipes or newlines, long messages cut (the full ones follow)."""
    text = " ".join(str(text).replace("|", "/").split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


def table(rows):
    """Markdown table, one row per case."""
    out = ["| forward [m] | lateral [m] | yaw [deg] | height [m] | stand [m] | solver / it "
           "| solve [ms] | plan pitch / roll [deg] | force step [N] | Fz at bound [%] "
           "| apex err [%] | landing err [cm] | sim pitch [deg] | settle [s] | result |",
           "|" + "---|" * 15]
    for r in rows:
        q = r["request"]
        head = (f"| {q['forward']:.2f} | {q['lateral']:.2f} | {np.degrees(q['yaw']):.0f} | "
                f"{q['height']:.2f} | {q['stand_height']:.2f} | ")
        verdict = "pass" if r["passed"] else "FAIL: " + "; ".join(t for _, t in r["reasons"])
        if "plan_error" in r:
            # Cut here; the full message follows the table.
            out.append(head + "- | - | - | - | - | - | - | - | - | " + _cell(verdict) + " |")
            continue
        s = r.get("sim") or {}
        solver = f"{r['solver']} / {r['iterations']}"
        if r["fallback_from"]:
            solver = f"{r['fallback_from']}→{solver}"
        out.append(
            head + f"{solver} | {r['solve_ms']:.0f} | {r['plan_pitch_deg']:.1f} / "
            f"{r['plan_roll_deg']:.1f} | {r['force_step_n']:.1f} | "
            f"{100 * r['at_bound_share']:.0f} | {_num(s.get('apex_error_rel'), 100)} | "
            f"{_num(s.get('landing_error'), 100)} | "
            f"{_num(s.get('max_abs_pitch'), 180 / np.pi)} | "
            f"{_num(s.get('settle_time_s'), 1, 2)} | {_cell(verdict, 300)} |")
    return out


def perturbed_summary(groups):
    """Markdown lines: successes per height of the perturbed sweep, and its failures."""
    out = []
    for g in groups:
        q, runs = g["request"], g["runs"]
        head = f"- forward {q['forward']:.2f} m, height {q['height']:.2f} m: "
        if "plan_error" in g["plan"]:
            out.append(head + f"not planned ({_cell(g['plan']['plan_error'], 200)})")
            continue
        ok = sum(1 for r in runs if r.get("success"))
        strict = sum(1 for r in runs if not _sim_reasons(r))
        apex = [abs(r["apex_error_rel"]) for r in runs if r.get("apex_error_rel") is not None]
        land = [r["landing_error"] for r in runs if r.get("landing_error") is not None]
        pitch = [r["max_abs_pitch"] for r in runs if r.get("max_abs_pitch") is not None]
        p = g["plan"]
        out.append(
            head + f"**{ok}/{len(runs)} succeeded** (no fall, landed, settled); "
            f"{strict}/{len(runs)} within the simulation criteria above; "
            f"|apex error| median {_num(np.median(apex) if apex else None, 100)} %, "
            f"landing error worst {_num(max(land) if land else None, 100)} cm, "
            f"max pitch {_num(max(pitch) if pitch else None, 180 / np.pi)} deg "
            f"(plan: {p['solver']}/{p['iterations']} it, pitch {p['plan_pitch_deg']:.1f} deg)")
        for r in runs:
            misses = "; ".join(t for _, t in _sim_reasons(r))
            if misses or not r.get("success"):
                head = "succeeded" if r.get("success") else "FAILED"
                out.append(f"  - `{r['perturb_text']}`: {head}; {_cell(misses, 200)}")
    return out


def machine_line(command=COMMAND):
    """The command, date, commit and machine, as the sections of RESULTS.md record them."""
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip() or "unknown"
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                           capture_output=True, text=True).stdout.strip()
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    return (f"`{command}`, {when}, commit {commit}{' (with local changes)' if dirty else ''}. "
            f"Machine: {describe()}.")


def report(rows, groups, figure=None, elapsed_s=None):
    """The '## Jump envelope' section."""
    passed = sum(1 for r in rows if r["passed"])
    out = [SECTION, "", machine_line() + (f" Run time {elapsed_s:.0f} s." if elapsed_s else ""),
           "", "Each case is planned by the planner with config/planner.yaml and simulated "
           "headless. It passes when planned by fatrop with no fallback, plan |pitch| <= "
           f"{MAX_PLAN_PITCH_DEG:.0f} deg, no fall, |apex error| <= "
           f"{100 * MAX_APEX_ERROR_REL:.0f} %, landing error <= "
           f"{100 * MAX_LANDING_ERROR_M:.0f} cm, simulated |pitch| <= "
           f"{MAX_SIM_PITCH_DEG:.0f} deg and settled within {MAX_SETTLE_S:.0f} s. Force step = "
           "largest knot-to-knot change of a contact force component within a stance phase; "
           "Fz at bound = share of stance knots with a normal force at max_normal_force.", "",
           f"**{passed}/{len(rows)} cases pass.**", ""]
    out += table(rows) + [""]
    failed_plans = [r for r in rows if "plan_error" in r]
    if failed_plans:
        out += ["Planning failures in full:", ""]
        out += [f"- {_label(r['request'])}: {' '.join(r['plan_error'].split())}"
                for r in failed_plans]
        out.append("")
    if figure is not None:
        out += [f"![jump envelope at stand {STAND:.2f} m]({figure.name})", ""]
    if groups:
        out += ["### Perturbed forward jumps", "",
                f"{len(groups[0]['perturb'])} runs per height: mass x U(0.9, 1.1), friction "
                "U(0.6, 1.2), initial tilt U(-0.035, 0.035) rad, sensor noise 1.0 (one seeded "
                "`srb-jump sweep`: the same mass, friction and tilt at each height, a noise "
                "seed per run).", ""]
        out += perturbed_summary(groups) + [""]
    return "\n".join(out)


def write_section(text, path=RESULTS):
    """Replace (or append) the '## Jump envelope' section of RESULTS.md, leaving others alone."""
    results_section(text, SECTION, path)


def _grid_values(rows):
    """Forward x height arrays at the stand height of the grid (NaN where no case ran)."""
    shape = (len(GRID_HEIGHT), len(GRID_FORWARD))
    vals = {k: np.full(shape, np.nan) for k in ("pass", "apex", "landing", "pitch")}
    notes = np.full(shape, "", dtype=object)
    for r in rows:
        q = r["request"]
        if q["lateral"] or q["yaw"] or not np.isclose(q["stand_height"], STAND):
            continue
        try:
            i = [round(h, 3) for h in GRID_HEIGHT].index(round(q["height"], 3))
            j = [round(f, 3) for f in GRID_FORWARD].index(round(q["forward"], 3))
        except ValueError:
            continue
        s = r.get("sim") or {}
        vals["pass"][i, j] = 1.0 if r["passed"] else 0.0
        notes[i, j] = "pass" if r["passed"] else "\n".join(
            ["FAIL"] + [c for c, _ in r["reasons"][:3]])
        for key, field, scale in (("apex", "apex_error_rel", 100), ("landing", "landing_error",
                                  100), ("pitch", "max_abs_pitch", 180 / np.pi)):
            if s.get(field) is not None:
                vals[key][i, j] = scale * s[field]
    return vals, notes


def write_heatmap(rows, path=FIGURE):
    """Four panels over forward x height at the grid's stand height, cells annotated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vals, notes = _grid_values(rows)
    # Colour ranges span twice each limit, so the middle colour is the pass limit; the pass
    # panel's range is widened so that the annotations stay readable on it.
    apex, land = 100 * MAX_APEX_ERROR_REL, 100 * MAX_LANDING_ERROR_M
    panels = (("pass", "passes the criteria", "RdYlGn", (-0.6, 1.6), None),
              ("apex", f"apex error [%] (limit ±{apex:.0f})", "coolwarm",
               (-2 * apex, 2 * apex), "{:+.1f}"),
              ("landing", f"landing error [cm] (limit {land:.0f})", "YlOrRd", (0, 2 * land),
               "{:.1f}"),
              ("pitch", f"max sim |pitch| [deg] (limit {MAX_SIM_PITCH_DEG:.0f})", "YlOrRd",
               (0, 2 * MAX_SIM_PITCH_DEG), "{:.1f}"))
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.6))
    for ax, (key, title, cmap, (lo, hi), fmt) in zip(axes, panels):
        data = np.ma.masked_invalid(vals[key])
        ax.imshow(data, origin="lower", cmap=cmap, vmin=lo, vmax=hi, aspect="auto")
        for i in range(len(GRID_HEIGHT)):
            for j in range(len(GRID_FORWARD)):
                value = vals[key][i, j]
                text = notes[i, j] if key == "pass" else ("-" if np.isnan(value)
                                                          else fmt.format(value))
                ax.text(j, i, text or "-", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(GRID_FORWARD)), [f"{f:.2f}" for f in GRID_FORWARD])
        ax.set_yticks(range(len(GRID_HEIGHT)), [f"{h:.2f}" for h in GRID_HEIGHT])
        ax.set_xlabel("forward [m]")
        ax.set_ylabel("height [m]")
        ax.set_title(title)
    fig.suptitle(f"Jump envelope, wheel biped at stand {STAND:.2f} m")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv=None):
    """Run the envelope; exit 0 when every case passes."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true",
                        help=f"replace the '{SECTION}' section of bench/RESULTS.md and write "
                        "bench/envelope.png")
    parser.add_argument("--perturbed", action="store_true", help="add the perturbed sweep")
    parser.add_argument("--quick", action="store_true",
                        help="4 cases (2 perturbed runs per height), to check the script")
    parser.add_argument("--workers", type=int, default=2, help="simulation processes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the perturbations")
    parser.add_argument("--json", type=Path, help="also dump the raw rows to this file")
    args = parser.parse_args(argv)
    if args.write and args.quick:
        parser.error("--write records the whole grid; run it without --quick")
    t0 = time.monotonic()
    n_perturbed = (2 if args.quick else 20) if args.perturbed else 0
    rows, groups = run(grid_cases(args.quick), n_perturbed, args.seed, args.workers)
    figure = write_heatmap(rows) if args.write else None
    text = report(rows, groups, figure, time.monotonic() - t0)
    print(text)
    if args.json:
        args.json.write_text(json.dumps({"cases": rows, "perturbed": groups}, indent=1,
                                        default=float))
    if args.write:
        write_section(text)
        print(f"[envelope] wrote {RESULTS.relative_to(ROOT)} and {figure.relative_to(ROOT)}")
    return 0 if all(r["passed"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
