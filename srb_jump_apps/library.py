"""`srb-jump library`: plan a grid of jumps once and write a jump library for controller code.

A controller that jumps on command needs a table of jumps, not one trajectory. The library is
a folder:

    index.json               {"format": "srb_jump_library/1", robot, stand_height, axes
                              {height, forward, yaw: grid values}, lookup, header,
                              joint_names (of the joint arrays; [] for a robot without an
                              MJCF model), entries: [one per grid point]}
    plans/jump_NNN.json      every planned entry as a plan file (srb_jump_plan/2, with its
                              joint trajectory)
    srb_jump_library.h       C99 header with every planned trajectory and the lookup; the
                              joints as <prefix>_joint_position/_velocity/_effort
                              [entry][knot][joint] and <prefix>_joint_names

Each index entry: index (grid order, height varying slowest, then forward, then yaw), height,
forward, yaw [m, m, rad] (the request), status ("ok", "infeasible", "solver_failed"), error
(the planner's message, or null), file (the plan file, or null), header_index (the entry's
row in the C arrays, or null), plan_id, solver {name, iterations, solve_time_s} and metrics
{rise, flight_time, forward, yaw, max_abs_pitch, peak_force} of the plan.

Lookup (C: `<prefix>_nearest(height, forward, yaw)`; Python: `nearest`): the nearest *planned*
entry by the distance in grid steps, sum over the keys of ((query - key) / step)^2, where step
is the axis's grid spacing (1 for an axis with one value); a tie goes to the entry listed first.
`<prefix>_find(height, forward, yaw, tol)` is the exact match: the first planned entry whose
keys all lie within tol of the query, or -1.

Entries the planner refuses (INFEASIBLE) or fails to solve stay in the index with the reason
and are left out of the header; the command then exits with 1 (the library is still written).
The folder is written all or nothing: built next to the target and renamed into place (for a
symlink, next to the folder it names, which is replaced; the link stays).
"""

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from srb_jump_apps.axes import parse_axis

FORMAT = "srb_jump_library/1"
KEYS = ("height", "forward", "yaw")
DEFAULT_PREFIX = "SRB_JUMP_LIBRARY"


def grid_steps(axes):
    """Lookup scale per key: the smallest spacing of the axis (1.0 for a single value)."""
    steps = []
    for key in KEYS:
        v = np.sort(np.asarray(axes[key], dtype=float))
        steps.append(float(np.diff(v).min()) if v.size > 1 else 1.0)
    return tuple(steps)


def nearest(index, height, forward, yaw):
    """The entry of `index` (the index.json dict) the C lookup returns, or None."""
    steps = index["lookup_steps"]
    best, best_d = None, 0.0
    for entry in index["entries"]:
        if entry["header_index"] is None:
            continue
        d = 0.0
        for q, key, step in zip((height, forward, yaw), KEYS, steps):
            d += ((q - entry[key]) / step) ** 2
        if best is None or d < best_d:
            best, best_d = entry, d
    return best


# The srb-jump sub-commands of this module (setup.py entry points) and their help lines.
COMMANDS = {
    "library": "plan a grid of jumps into a jump library",
}


def add_arguments(parser, name="library"):
    """Options of `srb-jump library`."""
    parser.description = __doc__.splitlines()[0]
    grid = parser.add_argument_group("grid (A:B:N, V1,V2,... or one value)")
    grid.add_argument("--height", default="0.10", help="apex rise over the stand height [m]")
    grid.add_argument("--forward", default="0", help="forward displacement [m]")
    grid.add_argument("--yaw", default="0", help="heading change [rad]")
    grid.add_argument("--stand-height", type=float, default=None,
                      help="CoM height at rest [m], one value (default: the robot's)")
    sol = parser.add_argument_group("planner")
    sol.add_argument("--robot", default=None,
                     help="robot name or YAML path (default: `robot` of the planner YAML)")
    sol.add_argument("--config", default=None, help="planner YAML over config/planner.yaml "
                     "(every key optional)")
    out = parser.add_argument_group("outputs")
    out.add_argument("--out", required=True,
                     help="library folder (created; an existing library there is replaced)")
    out.add_argument("--prefix", default=DEFAULT_PREFIX,
                     help=f"C identifier prefix of the header (default {DEFAULT_PREFIX}); the "
                     "header is <prefix in lower case>.h")
    out.add_argument("--quiet", action="store_true", help="no line per entry")


def run(args):
    """Plan the grid and write the library; 0 when every entry was planned, 1 otherwise."""
    import re
    import sys

    from srb_jump_apps.process import CliError
    from srb_jump_planner.errors import ConfigError, InfeasibleError, SolverError, SpecError
    from srb_jump_planner.joint_plan import attach_joints
    from srb_jump_planner.planner import JumpPlanner
    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.robot import load_robot
    from srb_jump_planner.service import shorten_message

    try:
        axes = {key: parse_axis(f"--{key}", getattr(args, key)) for key in KEYS}
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", args.prefix):
        raise CliError(f"--prefix: {args.prefix!r} is not a C identifier")
    target = Path(args.out)
    _check_target(target, CliError)
    try:
        config = load_planner_config(args.config)
        robot = load_robot(config.robot if args.robot is None else args.robot)
        planner = JumpPlanner(robot, config, build_default=False)
    except (ConfigError, FileNotFoundError) as exc:
        raise CliError(shorten_message(exc)) from None
    stand = robot.stand_height.default if args.stand_height is None else args.stand_height

    # Every request is checked before any is solved: a value outside the allowed range is bad
    # input (exit 2); a request beyond the robot's capability is an entry that is not planned.
    entries, specs = [], []
    for h in axes["height"]:
        for f in axes["forward"]:
            for y in axes["yaw"]:
                entry = {"index": len(entries), "height": h, "forward": f, "yaw": y,
                         "stand_height": float(stand), "status": "ok", "error": None,
                         "file": None, "header_index": None, "plan_id": None}
                try:
                    specs.append(planner.create_spec(height=h, forward=f, yaw=y,
                                                     stand_height=stand))
                except InfeasibleError as exc:
                    entry.update(status="infeasible", error=shorten_message(exc))
                    specs.append(None)
                except SpecError as exc:
                    option = "--stand-height" if exc.field == "stand_height" else \
                        f"--{exc.field}" if exc.field in KEYS else "--height/--forward/--yaw"
                    raise CliError(f"{option}: {shorten_message(exc)}") from None
                entries.append(entry)

    plans = []
    for entry, spec in zip(entries, specs):
        if spec is not None:
            try:
                # The joints come with the plan; filled in here if the planner has none.
                plan = attach_joints(planner.solve(spec, warm_start=False), robot)
            except SolverError as exc:
                entry.update(status="solver_failed", error=shorten_message(exc))
            else:
                name = f"jump_{entry['index']:03d}"
                entry.update(file=f"plans/{name}.json", header_index=len(plans),
                             plan_id=plan.plan_id,
                             solver={k: getattr(plan.solver, k) for k in
                                     ("name", "iterations", "solve_time_s")},
                             metrics={k: getattr(plan.metrics, k) for k in
                                      ("rise", "flight_time", "forward", "yaw",
                                       "max_abs_pitch", "peak_force")})
                plans.append(plan)
        if not args.quiet:
            what = (f"{entry['solver']['name']}/{entry['solver']['iterations']} it, "
                    f"{1e3 * entry['solver']['solve_time_s']:.0f} ms" if entry["status"] == "ok"
                    else f"{entry['status']}: {entry['error']}")
            print(f"[{entry['index'] + 1}/{len(entries)}] height {entry['height']:.3f} m, "
                  f"forward {entry['forward']:+.3f} m, yaw {entry['yaw']:+.3f} rad: {what}",
                  file=sys.stderr)
    if not plans:
        raise CliError("no entry of the grid could be planned: "
                       + "; ".join(sorted({e["error"] for e in entries}))[:400])
    header = f"{args.prefix.lower()}.h"
    index = {"format": FORMAT, "robot": robot.name, "stand_height": float(stand),
             "axes": {k: list(v) for k, v in axes.items()}, "lookup": "nearest",
             "lookup_steps": list(grid_steps(axes)), "header": header,
             "prefix": args.prefix, "n_knots": plans[0].n_knots,
             "n_contacts": plans[0].n_contacts, "joint_names": plans[0].joint_names,
             "entries": entries}
    try:
        write_library(target, index, plans, args.prefix)
    except OSError as exc:
        raise CliError(f"--out: cannot write {target}: {exc.strerror or exc}; nothing was "
                       "written") from None
    except ValueError as exc:
        raise CliError(f"--out: cannot write {target}: {exc}") from None
    missing = [e for e in entries if e["header_index"] is None]
    print(f"library {target}: {len(plans)} of {len(entries)} jumps planned; index.json, "
          f"plans/, {header}" + (f"; not planned: {len(missing)} (see index.json)"
                                 if missing else ""))
    return 1 if missing else 0


def _check_target(target, error):
    """The library folder may be new, empty, or hold a library (which is replaced).

    Its parent (through a symlink, the link target's) must take the staging folder: it is
    probed with a real file (a read-only mount fails for root too) and must have space.
    """
    from srb_jump_planner.export import OutputError, probe_folder

    if target.exists():
        if not target.is_dir():
            raise error(f"--out: {target} is not a folder")
        if any(target.iterdir()) and not _is_library(target):
            raise error(f"--out: {target} exists, is not empty and holds no jump library; "
                        "choose a new folder")
    try:
        probe_folder("--out", target, Path(os.path.realpath(target)).parent)
    except OutputError as exc:
        raise error(str(exc)) from None


def _is_library(folder):
    from srb_jump_planner.plan import MAX_FILE_BYTES
    from srb_jump_planner.safe_io import load_json

    try:
        return load_json(folder / "index.json", "library", MAX_FILE_BYTES).get("format") == \
            FORMAT
    except (ValueError, AttributeError):
        return False


def write_library(target, index, plans, prefix=DEFAULT_PREFIX):
    """Write index.json, plans/ and the C header into a new folder, then move it to `target`.

    A symlink to a library folder stays a link: the folder it names is replaced.
    """
    from srb_jump_planner.export import write_c_library_header

    target = Path(os.path.realpath(target))
    parent = target.resolve().parent
    staging = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}."))
    try:
        (staging / "plans").mkdir()
        by_row = {e["header_index"]: e for e in index["entries"] if e["header_index"] is not None}
        for row, plan in enumerate(plans):
            plan.save_json(staging / by_row[row]["file"])
        keys = [[by_row[row][k] for k in KEYS] for row in range(len(plans))]
        write_c_library_header(plans, keys, index["lookup_steps"], staging / index["header"],
                               prefix=prefix)
        with open(staging / "index.json", "w", encoding="utf-8") as fh:
            json.dump(index, fh, indent=1)
            fh.write("\n")
        os.chmod(staging, 0o777 & ~_umask())
        old = None
        if target.exists():
            old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.old."))
            os.rmdir(old)
            os.replace(target, old)
        os.replace(staging, target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    return target


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask
