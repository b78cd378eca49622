"""The envelope out to the robot's edge: where plans are refused, where they fail, where they hold.

Per robot and formulation, a grid of jump requests goes through `srb-jump sweep` (plan, then
simulate headless). Each case ends in one of three classes:

* **pass**: planned by fatrop without a fallback, and in simulation no fall, apex within
  +-5 % of the planned rise (+-5 mm for jumps below 0.10 m), landing within 2 cm of the planned
  point, |pitch| and |roll| <= 15 deg, settled within 2 s;
* **refused**: the planner answered INFEASIBLE and named the bound (a refusal is a promise
  kept: the request is never planned and then missed);
* **failed**: anything else (planned and missed, a solver failure, a fallback, a fall).

Grid (wheel biped): stand {0.16, 0.18, 0.21} m x height {0.05, 0.10, 0.15, 0.20, 0.25} m x
forward {-0.25, 0, 0.15, 0.30, 0.45} m, plus lateral +-0.10 / +-0.15 m and turns of 1.57 and
3.0 rad at 0.10 m (stand 0.18 m). Other robots: the same heights and distances at three stand
heights of their own range (the lowest plus 0.01 m, the default, the highest minus 0.01 m);
side jumps and turns at the default stand.

    .venv/bin/python bench/wide_envelope.py                          # wheel biped, condensed
    .venv/bin/python bench/wide_envelope.py --robot quadruped
    .venv/bin/python bench/wide_envelope.py --formulation kinodynamic --write
    .venv/bin/python bench/wide_envelope.py --quick                  # 6 cases, to check it

--write replaces the section "## Widened envelope: <robot>, <formulation>" of bench/RESULTS.md
and writes bench/wide_envelope_<robot>_<formulation>.png. Exit code 0 when no case failed.
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from envelope import case, envelope_row, machine_line, sweep_blocks
from planner_bench import write_section

from srb_jump_apps.sweep.cli import run_command as run_sweep
from srb_jump_planner.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "RESULTS.md"

HEIGHTS = (0.05, 0.10, 0.15, 0.20, 0.25)
FORWARDS = (-0.25, 0.0, 0.15, 0.30, 0.45)
BIPED_STANDS = (0.16, 0.18, 0.21)
SIDE = (-0.15, -0.10, 0.10, 0.15)
TURNS = (1.57, 3.0)
SIDE_HEIGHT = 0.10

MAX_APEX_ERROR_REL = 0.05
MAX_APEX_ERROR_LOW_M = 0.005     # below LOW_JUMP_M the apex bound is absolute
LOW_JUMP_M = 0.10
MAX_LANDING_ERROR_M = 0.02
MAX_TILT_DEG = 15.0
MAX_SETTLE_S = 2.0
PLANNED_SHARE_FLOOR = 0.85       # of the cases at the middle stand height


def stands_of(robot):
    """Three stand heights across the robot's range (the biped's are the issue's)."""
    if robot.name == "wheel_biped":
        return BIPED_STANDS
    rng = robot.stand_height
    return (round(rng.min + 0.01, 3), round(rng.default, 3), round(rng.max - 0.01, 3))


def grid(robot, quick=False):
    """The cases: (stands, heights, forwards) grid, then side jumps and turns."""
    stands = stands_of(robot)
    middle = stands[1]
    if quick:
        return [case(0.0, 0.10, stand=middle), case(0.30, 0.20, stand=stands[2]),
                case(0.45, 0.15, stand=stands[0]), case(-0.25, 0.05, stand=middle),
                case(0.0, SIDE_HEIGHT, lateral=0.10, stand=middle),
                case(0.0, SIDE_HEIGHT, yaw=TURNS[0], stand=middle)]
    cases = [case(f, h, stand=s) for s in stands for h in HEIGHTS for f in FORWARDS]
    cases += [case(0.0, SIDE_HEIGHT, lateral=y, stand=middle) for y in SIDE]
    cases += [case(0.0, SIDE_HEIGHT, yaw=t, stand=middle) for t in TURNS]
    return cases


def classify(row):
    """Set row['verdict'] ('pass' | 'refused' | 'failed') and row['reasons'] (texts)."""
    q = row["request"]
    if "plan_error" in row:
        refused = row["plan_error"].startswith("InfeasibleError")
        row["verdict"] = "refused" if refused else "failed"
        row["reasons"] = [row["plan_error"]]
        return row
    reasons = []
    if row["solver"] != "fatrop" or row["fallback_from"] is not None:
        reasons.append(f"solver {row['solver']}"
                       + (f" (fallback from {row['fallback_from']})" if row["fallback_from"]
                          else ""))
    s = row.get("sim") or {}
    if s.get("error"):
        reasons.append(f"sim error: {s['error']}")
    else:
        if s.get("fell"):
            reasons.append(f"fell ({s.get('fall_reason') or '?'})")
        err, planned = s.get("apex_error"), s.get("planned_apex")
        if err is None:
            reasons.append("no apex")
        elif q["height"] < LOW_JUMP_M:
            if abs(err) > MAX_APEX_ERROR_LOW_M:
                reasons.append(f"apex {1e3 * err:+.1f} mm")
        elif planned is None or abs(s.get("apex_error_rel") or np.inf) > MAX_APEX_ERROR_REL:
            reasons.append(f"apex {100 * (s.get('apex_error_rel') or np.nan):+.1f} %")
        land = s.get("landing_error")
        if land is None or land > MAX_LANDING_ERROR_M:
            reasons.append("no touchdown" if land is None else f"landing {100 * land:.1f} cm")
        for key, name in (("max_abs_pitch", "pitch"), ("max_abs_roll", "roll")):
            v = s.get(key)
            if v is None or np.degrees(v) > MAX_TILT_DEG:
                reasons.append(f"{name} " + ("-" if v is None else f"{np.degrees(v):.1f} deg"))
        settle = s.get("settle_time_s")
        if settle is None or settle > MAX_SETTLE_S:
            reasons.append("not settled" if settle is None else f"settle {settle:.2f} s")
    row["verdict"] = "failed" if reasons else "pass"
    row["reasons"] = reasons
    return row


def run(robot_name, formulation, cases, workers=2, log=print):
    """Plan and simulate the cases with `srb-jump sweep`; rows in case order, classified."""
    robot = load_robot(robot_name)
    by_key = {}
    with tempfile.TemporaryDirectory(prefix="wide_envelope_") as tmp:
        config = Path(tmp) / "planner.yaml"
        config.write_text(yaml.safe_dump({"formulation": formulation, "robot": robot_name}))
        for i, (heights, forwards, lateral, yaw, stand) in enumerate(sweep_blocks(cases)):
            out = Path(tmp) / f"grid{i}"
            options = ["--height", ",".join(map(repr, heights)),
                       "--forward=" + ",".join(map(repr, forwards)), f"--lateral={lateral!r}",
                       f"--yaw={yaw!r}", "--stand-height", repr(stand), "--robot", robot_name,
                       "--config", str(config), "--workers", str(workers), "--save-plans",
                       "--quiet"]
            for row in run_sweep(options, out):
                r = envelope_row(row, out / "plans", robot.max_normal_force)
                by_key[key_of(r["request"])] = r
    rows = [classify(by_key[key_of(q)]) for q in cases]
    for r in rows:
        log(f"[{r['verdict']}] {label(r['request'])}"
            + (": " + "; ".join(r["reasons"]) if r["reasons"] else ""))
    return rows


def key_of(q):
    """A request as a dictionary key."""
    return tuple(round(q[k], 6) for k in ("forward", "lateral", "yaw", "height", "stand_height"))


def label(q):
    parts = [f"stand {q['stand_height']:.2f}", f"h {q['height']:.2f}", f"fwd {q['forward']:+.2f}"]
    if q["lateral"]:
        parts.append(f"lat {q['lateral']:+.2f}")
    if q["yaw"]:
        parts.append(f"yaw {q['yaw']:.2f}")
    return " ".join(parts)


def _short(text, limit=110):
    text = " ".join(str(text).replace("|", "/").split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


def summary(rows, stands):
    """Counts per stand height, and the planned share at the middle one."""
    out = ["| stand [m] | cases | pass | refused | failed | planned |", "|---|---|---|---|---|---|"]
    for s in stands:
        mine = [r for r in rows if np.isclose(r["request"]["stand_height"], s)]
        n = {v: sum(r["verdict"] == v for r in mine) for v in ("pass", "refused", "failed")}
        planned = sum("plan_error" not in r for r in mine)
        out.append(f"| {s:.2f} | {len(mine)} | {n['pass']} | {n['refused']} | {n['failed']} | "
                   f"{planned}/{len(mine)} |")
    return out


def table(rows):
    out = ["| stand | height | forward | lateral | yaw | verdict | solver / it | apex err | "
           "landing [cm] | pitch / roll [deg] | reasons |", "|" + "---|" * 11]
    for r in rows:
        q, s = r["request"], r.get("sim") or {}
        solver = "-" if "plan_error" in r else f"{r['solver']} / {r['iterations']}"
        err = s.get("apex_error")
        apex = "-" if err is None else (f"{1e3 * err:+.1f} mm" if q["height"] < LOW_JUMP_M
                                        else f"{100 * (s.get('apex_error_rel') or 0):+.1f} %")
        land = "-" if s.get("landing_error") is None else f"{100 * s['landing_error']:.1f}"
        tilt = "-" if s.get("max_abs_pitch") is None else (
            f"{np.degrees(s['max_abs_pitch']):.1f} / {np.degrees(s.get('max_abs_roll') or 0):.1f}")
        out.append(f"| {q['stand_height']:.2f} | {q['height']:.2f} | {q['forward']:+.2f} | "
                   f"{q['lateral']:+.2f} | {q['yaw']:.2f} | {r['verdict']} | {solver} | {apex} | "
                   f"{land} | {tilt} | {_short('; '.join(r['reasons']))} |")
    return out


COLOURS = {"pass": "#4caf50", "refused": "#9e9e9e", "failed": "#e53935"}


def write_figure(rows, stands, path, title):
    """One panel per stand height over forward x height: pass, refused (grey), failed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgb

    fig, axes = plt.subplots(1, len(stands), figsize=(5.2 * len(stands), 4.4))
    for ax, s in zip(np.atleast_1d(axes), stands):
        img = np.ones((len(HEIGHTS), len(FORWARDS), 3))
        for r in rows:
            q = r["request"]
            if q["lateral"] or q["yaw"] or not np.isclose(q["stand_height"], s):
                continue
            i, j = HEIGHTS.index(round(q["height"], 3)), FORWARDS.index(round(q["forward"], 3))
            img[i, j] = to_rgb(COLOURS[r["verdict"]])
            note = r["verdict"] if r["verdict"] == "pass" else (
                "refused" if r["verdict"] == "refused" else
                "\n".join(t.split(" ")[0] for t in r["reasons"][:2]))
            ax.text(j, i, note, ha="center", va="center", fontsize=7)
        ax.imshow(img, origin="lower", aspect="auto")
        ax.set_xticks(range(len(FORWARDS)), [f"{f:.2f}" for f in FORWARDS])
        ax.set_yticks(range(len(HEIGHTS)), [f"{h:.2f}" for h in HEIGHTS])
        ax.set_xlabel("forward [m]")
        ax.set_ylabel("height [m]")
        ax.set_title(f"stand {s:.2f} m")
    fig.suptitle(title + "  (green: pass, grey: refused INFEASIBLE, red: failed)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="wheel_biped")
    parser.add_argument("--formulation", default="condensed",
                        help="planner formulation (condensed, kinodynamic, seed)")
    parser.add_argument("--quick", action="store_true", help="6 cases, to check the script")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--write", action="store_true",
                        help="write the section of bench/RESULTS.md and the figure")
    parser.add_argument("--json", type=Path, help="also dump the rows to this file")
    args = parser.parse_args(argv)
    if args.write and args.quick:
        parser.error("--write records the whole grid; run it without --quick")
    robot = load_robot(args.robot)
    stands = stands_of(robot)
    t0 = time.monotonic()
    rows = run(args.robot, args.formulation, grid(robot, args.quick), args.workers)
    elapsed = time.monotonic() - t0
    middle = [r for r in rows if np.isclose(r["request"]["stand_height"], stands[1])]
    planned = sum("plan_error" not in r for r in middle) / max(1, len(middle))
    title = f"## Widened envelope: {robot.name}, {args.formulation}"
    text = "\n".join(
        [title, "", machine_line(f".venv/bin/python bench/wide_envelope.py --robot "
                                 f"{robot.name} --formulation {args.formulation} --write")
         + f" Run time {elapsed:.0f} s.", "",
         "pass: fatrop without fallback; no fall; apex within 5 % (5 mm below 0.10 m); landing "
         "within 2 cm; |pitch|, |roll| <= 15 deg; settled within 2 s. refused: INFEASIBLE with "
         "the bound named. failed: anything else.", "",
         f"**{sum(r['verdict'] == 'pass' for r in rows)} pass, "
         f"{sum(r['verdict'] == 'refused' for r in rows)} refused, "
         f"{sum(r['verdict'] == 'failed' for r in rows)} failed of {len(rows)}; planned at "
         f"stand {stands[1]:.2f} m: {100 * planned:.0f} % (floor "
         f"{100 * PLANNED_SHARE_FLOOR:.0f} %).**", ""]
        + summary(rows, stands) + [""] + table(rows) + [""])
    if args.write:
        figure = ROOT / "bench" / f"wide_envelope_{robot.name}_{args.formulation}.png"
        write_figure(rows, stands, figure, f"{robot.name}, {args.formulation}")
        text += f"\n![widened envelope]({figure.name})\n"
        write_section(text, title, RESULTS)
    print(text)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=float))
    return 0 if not any(r["verdict"] == "failed" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
