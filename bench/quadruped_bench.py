"""The quadruped's jumps in the real simulator: nominal cases and a perturbed sweep, with floors.

Nominal: pronks (all four feet together) at the default stand height 0.27 m and at 0.22, 0.25
and 0.30 m: vertical 0.15 m, forward 0.30 m, backward 0.20 m, lateral 0.15 m, a 90 deg turn
and a 90 deg turn with 0.20 m forward (height 0.10 m unless given), plus vertical 0.10 and
0.20 m and forward 0.40 m at 0.27 m. Each is planned (config/planner.yaml) and simulated
headless with config/sim.yaml; its row has the result's apex error, touchdown distance from
the plan's (`landing_error`), final heading error (`yaw_error`), largest |pitch| and |roll|
and the settle time after touchdown. A case meets the floors when:

* the result is a `success` (no fall, settled, apex and touchdown within config/sim.yaml's
  `result` tolerances);
* |pitch| and |roll| <= 10 deg, settled within 1 s of touchdown, touchdown within 3 cm of the
  plan's, heading within 5 deg;
* the vertical 0.15 m jumps: apex within 5 % of the planned rise.

Perturbed: 20 vertical 0.15 m and 20 forward 0.30 m (height 0.10 m) jumps at 0.27 m, mass x
U(0.9, 1.1), friction U(0.6, 1.2), initial tilt U(-0.03, 0.03) rad, sensor noise 1.0 (one
seeded `srb-jump sweep` per jump: the same mass, friction and tilt for both jumps, a noise seed
per run). Floor: at least 19 of each succeed (`success`).

Every simulation runs through `srb-jump sweep` (srb_jump_apps.sweep), two worker processes.

    .venv/bin/python bench/quadruped_bench.py            # prints the Markdown section
    .venv/bin/python bench/quadruped_bench.py --quick    # 3 cases and 2 + 2 perturbed runs
    .venv/bin/python bench/quadruped_bench.py --write    # also "## Quadruped" of
                                                         # bench/RESULTS.md

Exit code 0 when every floor is met, 1 otherwise.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from envelope import sweep_blocks
from planner_bench import machine_line
from planner_bench import write_section as results_section

from srb_jump_apps.sweep.cli import run_command as run_sweep

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "RESULTS.md"
SECTION = "## Quadruped"
COMMAND = ".venv/bin/python bench/quadruped_bench.py --write"
ROBOT = "quadruped"

STAND = 0.27
MAX_TILT_DEG = 10.0
MAX_SETTLE_S = 1.0
MAX_LANDING_M = 0.03
MAX_YAW_DEG = 5.0
MAX_APEX_REL = 0.05           # the vertical 0.15 m jumps
APEX_FLOOR_HEIGHT = 0.15
PERTURBED_N = 20
PERTURBED_FLOOR = 19
PERTURBED = (("vertical", {"height": 0.15, "forward": 0.0}),
             ("forward 0.30 m", {"height": 0.10, "forward": 0.30}))
PERTURB_RANGES = ["--mass", "0.9:1.1", "--friction", "0.6:1.2", "--tilt=-0.03:0.03",
                  "--noise", "1.0"]


def case(height, forward=0.0, lateral=0.0, yaw=0.0, stand_height=STAND):
    """One jump request."""
    return {"height": height, "forward": forward, "lateral": lateral, "yaw": yaw,
            "stand_height": stand_height}


def nominal_cases(quick=False):
    """The nominal requests (see the module docstring)."""
    if quick:
        return [case(0.15), case(0.10, forward=0.30), case(0.10, yaw=np.pi / 2)]
    out = [case(0.15), case(0.10), case(0.20), case(0.10, forward=0.30),
           case(0.10, forward=0.40), case(0.10, forward=-0.20), case(0.10, lateral=0.15),
           case(0.10, yaw=np.pi / 2), case(0.10, forward=0.20, yaw=np.pi / 2)]
    for stand in (0.22, 0.25, 0.30):
        out += [case(0.15, stand_height=stand), case(0.10, forward=0.30, stand_height=stand),
                case(0.10, yaw=np.pi / 2, stand_height=stand)]
    return out


def _values(values):
    return ",".join(repr(float(v)) for v in values)


def _key(c):
    return tuple(round(float(c[k]), 6) for k in ("height", "forward", "lateral", "yaw",
                                                 "stand_height"))


def misses(request, row):
    """The floors a nominal case misses, as texts (empty: all met)."""
    if row.get("plan_status") != "ok":
        return [f"not planned ({row.get('plan_status')}: {row.get('plan_error')})"]
    if row.get("sim_status") != "ok":
        return [f"simulation error: {row.get('sim_error')}"]
    out = [] if row["success"] else ["no success: " + "; ".join(row.get("failed") or [])]
    pitch, roll = np.degrees(row["max_abs_pitch"]), np.degrees(row["max_abs_roll"])
    if max(pitch, roll) > MAX_TILT_DEG:
        out.append(f"tilt {max(pitch, roll):.1f} deg")
    settle = row.get("settle_time_s")
    if settle is None or settle > MAX_SETTLE_S:
        out.append("not settled" if settle is None else f"settle {settle:.2f} s")
    land = row.get("landing_error")
    if land is None or not land <= MAX_LANDING_M:
        out.append("no touchdown" if land is None else f"touchdown {100 * land:.1f} cm off")
    if abs(np.degrees(row["yaw_error"])) > MAX_YAW_DEG:
        out.append(f"heading {np.degrees(row['yaw_error']):+.1f} deg off")
    if request["height"] == APEX_FLOOR_HEIGHT and not request["forward"] \
            and not request["lateral"] and not request["yaw"] \
            and not abs(row["apex_error_rel"]) <= MAX_APEX_REL:
        out.append(f"apex {100 * row['apex_error_rel']:+.1f} %")
    return out


def run_nominal(cases, workers, tmp):
    """Rows of the nominal cases (in `cases` order), each with its request and misses."""
    by_key = {}
    for i, (heights, forwards, lateral, yaw, stand) in enumerate(sweep_blocks(cases)):
        options = ["--robot", ROBOT, "--height", _values(heights),
                   f"--forward={_values(forwards)}", f"--lateral={lateral!r}", f"--yaw={yaw!r}",
                   "--stand-height", repr(stand), "--workers", str(workers), "--quiet"]
        for row in run_sweep(options, Path(tmp) / f"nominal{i}"):
            by_key[_key(row)] = row
    rows = []
    for request in cases:
        row = dict(by_key[_key(request)], request=request)
        row["misses"] = misses(request, row)
        rows.append(row)
    return rows


def run_perturbed(n, seed, workers, tmp):
    """[(label, request, rows)] of the perturbed sweep."""
    out = []
    for i, (label, req) in enumerate(PERTURBED):
        options = ["--robot", ROBOT, "--height", repr(req["height"]),
                   f"--forward={req['forward']!r}", "--stand-height", repr(STAND),
                   "--perturb-samples", str(n), *PERTURB_RANGES, "--seed", str(seed),
                   "--workers", str(workers), "--quiet"]
        out.append((label, req, run_sweep(options, Path(tmp) / f"perturbed{i}")))
    return out


def _num(value, scale=1.0, digits=1, sign=False):
    if value is None or not np.isfinite(value):
        return "-"
    return f"{scale * value:{'+' if sign else ''}.{digits}f}"


def _label(q):
    parts = []
    if q["forward"]:
        parts.append(f"{'forward' if q['forward'] > 0 else 'backward'} {abs(q['forward']):.2f}")
    if q["lateral"]:
        parts.append(f"lateral {q['lateral']:.2f}")
    if q["yaw"]:
        parts.append(f"turn {np.degrees(q['yaw']):.0f} deg")
    if not parts:
        parts.append("vertical")
    return " + ".join(parts)


def nominal_table(rows):
    """Markdown table, one row per nominal case."""
    out = ["| jump | height [m] | stand [m] | solver / it | apex err [%] | landing err [cm] "
           "| yaw err [deg] | max pitch / roll [deg] | settle [s] | floors |",
           "|" + "---|" * 10]
    for r in rows:
        q = r["request"]
        verdict = "met" if not r["misses"] else "MISSED: " + "; ".join(r["misses"])
        if r.get("plan_status") != "ok" or r.get("sim_status") != "ok":
            out.append(f"| {_label(q)} | {q['height']:.2f} | {q['stand_height']:.2f} | - | - | "
                       f"- | - | - | - | {verdict} |")
            continue
        out.append(
            f"| {_label(q)} | {q['height']:.2f} | {q['stand_height']:.2f} | "
            f"{r['solver']} / {r['iterations']} | {_num(r['apex_error_rel'], 100, sign=True)} | "
            f"{_num(r['landing_error'], 100, 2)} | "
            f"{_num(r['yaw_error'], 180 / np.pi, 2, sign=True)} | "
            f"{_num(r['max_abs_pitch'], 180 / np.pi)} / {_num(r['max_abs_roll'], 180 / np.pi)} | "
            f"{_num(r.get('settle_time_s'), 1, 2)} | {verdict} |")
    return out


def perturbed_lines(groups):
    """Markdown lines: successes per jump of the perturbed sweep and its spread."""
    out = []
    for label, req, rows in groups:
        sims = [r for r in rows if r.get("sim_status") == "ok"]
        ok = sum(1 for r in sims if r.get("success"))
        if len(rows) == PERTURBED_N:
            floor = f"floor {PERTURBED_FLOOR}/{PERTURBED_N}: " + \
                ("met" if ok >= PERTURBED_FLOOR else "MISSED")
        else:
            floor = f"the floor is for {PERTURBED_N} runs"
        apex = [abs(r["apex_error_rel"]) for r in sims]
        land = [r["landing_error"] for r in sims if r.get("landing_error") is not None]
        tilt = [max(r["max_abs_pitch"], r["max_abs_roll"]) for r in sims]
        settle = [r["settle_time_s"] for r in sims if r.get("settle_time_s") is not None]
        out.append(
            f"- {label}, height {req['height']:.2f} m: **{ok}/{len(rows)} succeeded** "
            f"({floor}); |apex error| median "
            f"{_num(np.median(apex) if apex else None, 100)} %, worst "
            f"{_num(max(apex) if apex else None, 100)} %; landing error worst "
            f"{_num(max(land) if land else None, 100, 2)} cm; max |pitch|/|roll| "
            f"{_num(max(tilt) if tilt else None, 180 / np.pi)} deg; settle worst "
            f"{_num(max(settle) if settle else None, 1, 2)} s")
        for r in rows:
            if not r.get("success"):
                why = "; ".join(r.get("failed") or []) or r.get("sim_error") or \
                    r.get("plan_error") or "no result"
                out.append(f"  - `{r['perturb_text']}`: FAILED; {why}")
    return out


def report(rows, groups, elapsed_s):
    """The '## Quadruped' section."""
    met = sum(1 for r in rows if not r["misses"])
    out = [SECTION, "", machine_line(COMMAND) + f" Run time {elapsed_s:.0f} s.", "",
           "Pronks of the quadruped (config/robots/quadruped), planned with config/planner.yaml "
           "and simulated headless (`srb-jump sweep`, config/sim.yaml). Floors of a case: "
           f"`success`, |pitch| and |roll| <= {MAX_TILT_DEG:.0f} deg, settled within "
           f"{MAX_SETTLE_S:.0f} s of touchdown, touchdown within {100 * MAX_LANDING_M:.0f} cm "
           f"of the plan's, heading within {MAX_YAW_DEG:.0f} deg, and for the vertical "
           f"{APEX_FLOOR_HEIGHT:.2f} m jumps the apex within {100 * MAX_APEX_REL:.0f} %.", "",
           f"**{met}/{len(rows)} nominal cases meet the floors.**", ""]
    out += nominal_table(rows) + [""]
    if groups:
        n = len(groups[0][2])
        out += ["### Perturbed", "",
                f"{n} runs per jump at stand {STAND:.2f} m: mass x U(0.9, 1.1), friction "
                "U(0.6, 1.2), initial tilt U(-0.03, 0.03) rad, sensor noise 1.0 (one seeded "
                "`srb-jump sweep` per jump: the same mass, friction and tilt for both, a noise "
                "seed per run); success as config/sim.yaml's `result` defines it.", ""]
        out += perturbed_lines(groups) + [""]
    return "\n".join(out)


def main(argv=None):
    """Run the benchmark; exit 0 when every floor is met."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true",
                        help=f"replace the '{SECTION}' section of bench/RESULTS.md")
    parser.add_argument("--quick", action="store_true",
                        help="3 nominal cases and 2 perturbed runs per jump, to check the script")
    parser.add_argument("--workers", type=int, default=2, help="simulation processes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the perturbations")
    args = parser.parse_args(argv)
    if args.write and args.quick:
        parser.error("--write records the whole benchmark; run it without --quick")
    t0 = time.monotonic()
    n = 2 if args.quick else PERTURBED_N
    with tempfile.TemporaryDirectory(prefix="quadruped_bench_") as tmp:
        rows = run_nominal(nominal_cases(args.quick), args.workers, tmp)
        groups = run_perturbed(n, args.seed, args.workers, tmp)
    text = report(rows, groups, time.monotonic() - t0)
    print(text)
    if args.write:
        results_section(text, SECTION, RESULTS)
        print(f"[quadruped] wrote {RESULTS.relative_to(ROOT)}")
    nominal_ok = all(not r["misses"] for r in rows)
    perturbed_ok = args.quick or all(
        sum(1 for r in rows_ if r.get("success")) >= PERTURBED_FLOOR for _, _, rows_ in groups)
    return 0 if nominal_ok and perturbed_ok else 1


if __name__ == "__main__":
    sys.exit(main())
