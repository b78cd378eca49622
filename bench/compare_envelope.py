"""Two runs of bench/envelope.py --perturbed --json side by side, outcome by outcome.

    .venv/bin/python bench/compare_envelope.py BEFORE.json AFTER.json [--apex-rel 0.002]
        [--landing-m 0.001]

Per grid case and per perturbed run: success and pass, achieved apex and landing error of
each; the counts of successes must be equal and apex and landing agree within the
tolerances (relative to the apex, metres for the landing). Exit code 1 otherwise. Prints
Markdown.
"""

import argparse
import json
import sys
from pathlib import Path


def rows(data):
    """{key: (success, apex [m], landing [m])} of every case and perturbed run."""
    out = {}
    for case in data["cases"]:
        r = case["request"]
        key = (f"f {r['forward']:+.2f} l {r['lateral']:+.2f} y {r['yaw']:.2f} "
               f"h {r['height']:.2f} s {r['stand_height']:.2f}")
        sim = case.get("sim") or {}
        out[key] = (bool(case.get("passed")), sim.get("achieved_apex"), sim.get("landing_error"))
    for block in data.get("perturbed", ()):
        r = block["request"]
        for n, run in enumerate(block["runs"]):
            key = f"perturbed f {r['forward']:.2f} h {r['height']:.2f} #{n:02d}"
            out[key] = (bool(run.get("success")), run.get("achieved_apex"),
                        run.get("landing_error"))
    return out


def main(argv=None):
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--apex-rel", type=float, default=0.002)
    parser.add_argument("--landing-m", type=float, default=0.001)
    args = parser.parse_args(argv)
    before = rows(json.loads(args.before.read_text()))
    after = rows(json.loads(args.after.read_text()))
    lines = ["| case | pass/success before / after | apex before / after [m] | "
             "landing before / after [mm] | apex change [%] |", "|---|---|---|---|---|"]
    ok, worst_apex, worst_land = True, 0.0, 0.0
    for key, (s0, a0, l0) in before.items():
        s1, a1, l1 = after.get(key, (None, None, None))
        d_apex = abs(a1 - a0) / abs(a0) if a0 and a1 is not None else 0.0
        d_land = abs(l1 - l0) if l0 is not None and l1 is not None else 0.0
        worst_apex, worst_land = max(worst_apex, d_apex), max(worst_land, d_land)
        same = s0 == s1 and d_apex <= args.apex_rel and d_land <= args.landing_m
        ok = ok and same
        lines.append(f"| {key} | {s0} / {s1} | {a0:.5f} / {a1:.5f} | {1e3 * l0:.2f} / "
                     f"{1e3 * l1:.2f} | {100 * d_apex:.4f}{'' if same else ' (!)'} |")
    n0 = sum(v[0] for v in before.values())
    n1 = sum(v[0] for v in after.values())
    print("\n".join(lines))
    print(f"\n{len(before)} cases and runs: {n0} / {n1} passed or succeeded; largest apex change "
          f"{100 * worst_apex:.2g} %, largest landing change {1e3 * worst_land:.2g} mm")
    return 0 if ok and n0 == n1 else 1


if __name__ == "__main__":
    sys.exit(main())
