"""Robots as the ecosystem ships them: the Unitree Go2 from MuJoCo Menagerie and from a URDF.

Robots (each planned with config/planner.yaml, simulated headless with config/sim.yaml and the
robot folder's own sim.yaml, when it has one):

* `menagerie_go2 (scene.xml)`: test/robots/menagerie_go2, Menagerie's scene that includes the
  robot, visual meshes removed, with the folder's sim.yaml (the vertical push gain doubled);
* `menagerie_go2 (go2.xml)`: the same robot file without its scene (the loader adds a floor);
* `menagerie_go2, default gains`: the scene without the folder's sim.yaml: how close the
  default controller gets;
* `go2_urdf`: config/robots/go2_urdf, the URDF of the `example-robot-data` package read in
  place (skipped with a line when the package is absent).

Jumps: vertical 0.10 m and forward 0.30 m (0.10 m high) at the default stand height 0.27 m.
Floors: touchdown within 2 cm of the plan's, apex within 5 % of the planned rise, `success`
(the default-gains rows are recorded, not held to them). Plan time is the hot solve of the
request (the NLP built once per robot beforehand, interpreted, not compiled).

    .venv/bin/python bench/stock_robots.py            # prints the Markdown section
    .venv/bin/python bench/stock_robots.py --write    # also "## Stock robots" of RESULTS.md

Exit code 0 when every held floor is met, 1 otherwise.
"""

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SRB_JUMP_COMPILED_NLP", "off")

import yaml  # noqa: E402
from planner_bench import machine_line  # noqa: E402
from planner_bench import write_section as results_section  # noqa: E402

from sim_bridge.runner import run_jump  # noqa: E402
from srb_jump_planner.errors import ConfigError  # noqa: E402
from srb_jump_planner.planner import JumpPlanner  # noqa: E402
from srb_jump_planner.planner_config import load_planner_config  # noqa: E402
from srb_jump_planner.robot import load_robot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "RESULTS.md"
SECTION = "## Stock robots"
COMMAND = ".venv/bin/python bench/stock_robots.py --write"
GO2 = ROOT / "test" / "robots" / "menagerie_go2"
JUMPS = (("vertical 0.10", dict(height=0.10)),
         ("forward 0.30", dict(height=0.10, forward=0.30)))
MAX_LANDING_M = 0.02
MAX_APEX_REL = 0.05


def folders(tmp):
    """(label, robot folder or name, held to the floors) of every robot."""
    xml = tmp / "go2_xml"
    shutil.copytree(GO2, xml)
    raw = yaml.safe_load((xml / "robot.yaml").read_text())
    raw["model"] = "go2.xml"
    (xml / "robot.yaml").write_text(yaml.safe_dump(raw))
    bare = tmp / "go2_default_gains"
    shutil.copytree(GO2, bare)
    (bare / "sim.yaml").unlink()
    return [("menagerie_go2 (scene.xml)", str(GO2), True),
            ("menagerie_go2 (go2.xml)", str(xml), True),
            ("menagerie_go2, default gains", str(bare), False),
            ("go2_urdf", "go2_urdf", True)]


def run_robot(label, where, held):
    """Rows of one robot's jumps (or one row saying why it was skipped)."""
    try:
        robot = load_robot(where)
    except ConfigError as exc:
        if "not installed" in str(exc):
            return [dict(robot=label, jump="-", skipped=str(exc))]
        raise
    t0 = time.perf_counter()
    planner = JumpPlanner(robot, load_planner_config())
    build = time.perf_counter() - t0
    rows = []
    for jump, request in JUMPS:
        t = time.perf_counter()
        plan = planner.solve(planner.create_spec(**request))
        solve = time.perf_counter() - t
        result = run_jump(plan, keep_log=False, robot=robot, settle_time=1.0)
        misses = []
        if not result.success:
            misses.append("no success: " + "; ".join(result.failed))
        if result.landing_error is None or result.landing_error > MAX_LANDING_M:
            misses.append("touchdown")
        if abs(result.apex_error_rel) > MAX_APEX_REL:
            misses.append("apex")
        rows.append(dict(robot=label, jump=jump, held=held, build_s=build, solve_ms=solve * 1e3,
                         solver=f"{plan.solver.name} / {plan.solver.iterations}",
                         apex=100 * result.apex_error_rel, landing=100 * result.landing_error,
                         pitch=float(abs(result.max_abs_pitch)) * 57.29578,
                         rtf=result.real_time_factor, misses=misses))
    return rows


def section(rows, wall):
    """The Markdown section of RESULTS.md."""
    held = [r for r in rows if r.get("held") and "skipped" not in r]
    met = sum(1 for r in held if not r["misses"])
    lines = [SECTION, "", f"{machine_line(COMMAND)} Run time {wall:.0f} s.", "",
             "The Unitree Go2 as MuJoCo Menagerie ships it (test/robots/menagerie_go2: "
             "`go2.xml` and `scene.xml`, visual meshes removed, a robot.yaml naming the foot "
             "geoms and a sim.yaml doubling the vertical push gain) and as the "
             "`example-robot-data` URDF (config/robots/go2_urdf, read in place). Planned with "
             "config/planner.yaml (interpreted NLP: plan = the hot solve of the request, the NLP "
             "built once per robot), simulated headless. Floors: `success`, touchdown within "
             "2 cm of the plan's, apex within 5 %; the default-gains rows are recorded only.",
             "", f"**{met}/{len(held)} held cases meet the floors.**", "",
             "| robot | jump | plan [ms] | solver / it | apex err [%] | landing err [cm] | "
             "max pitch [deg] | real-time factor | floors |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "skipped" in r:
            lines.append(f"| {r['robot']} | - | - | - | - | - | - | - | skipped: "
                         f"{r['skipped'][:120]} |")
            continue
        floors = ("met" if not r["misses"] else "missed: " + ", ".join(r["misses"])) \
            if r["held"] else "recorded"
        lines.append(f"| {r['robot']} | {r['jump']} | {r['solve_ms']:.0f} | {r['solver']} | "
                     f"{r['apex']:+.1f} | {r['landing']:.2f} | {r['pitch']:.1f} | "
                     f"{r['rtf']:.2f} | {floors} |")
    builds = {r["robot"]: r["build_s"] for r in rows if "build_s" in r}
    lines += ["", "NLP build per robot: " + ", ".join(f"{k} {v:.1f} s"
                                                     for k, v in builds.items()) + "."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"write '{SECTION}' of RESULTS.md")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, where, held in folders(Path(tmp)):
            rows += run_robot(label, where, held)
    text = section(rows, time.perf_counter() - t0)
    print(text)
    if args.write:
        results_section(text, SECTION, RESULTS)
    return 0 if all(not r["misses"] for r in rows if r.get("held") and "skipped" not in r) \
        else 1


if __name__ == "__main__":
    sys.exit(main())
