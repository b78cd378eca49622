r"""`srb-jump sweep`: plan and simulate a grid of jumps, optionally perturbed, on all cores or Ray.

Examples:
  srb-jump sweep --height 0.08:0.20:4 --forward 0:0.3:4 --out envelope/
  srb-jump sweep --height 0.10 --forward 0,0.2 --perturb-samples 200 --mass 0.9:1.1 \\
      --friction 0.6:1.2 --tilt=-0.035:0.035 --noise 1.0 --seed 1 --out robust/
  srb-jump sweep ... --out robust/ --resume          # finish an interrupted sweep
  srb-jump sweep ... --ray local                     # the same on a local Ray
  srb-jump sweep ... --ray ray://head:10001          # or on a Ray cluster

Grid values are A:B:N (N values from A to B), a list V1,V2,... or one number. Perturbation
ranges are A:B (uniform) or one number (fixed); they need --perturb-samples. A value that
starts with '-' goes after '=' (--tilt=-0.035:0.035, --forward=-0.2:0.2:3). Each case is
planned and then simulated headless; its row is written to OUT/rows.jsonl as soon as it
finishes. At the end OUT holds results.parquet (or .csv), summary.json, envelope.png and
robustness.png. Every failed case prints the command that reproduces it. Ctrl-C stops
dispatching, keeps every finished row and exits 0; --resume then runs only the missing cases.
"""

import json
import os
import sys
import time
from pathlib import Path

from srb_jump_apps.axes import parse_axis
from srb_jump_apps.process import CliError
from srb_jump_apps.sweep import cases as sweep_cases
from srb_jump_apps.sweep.cases import AXES, PERTURB_KEYS, SEED_MAX, SweepDefinition
from srb_jump_apps.sweep.store import ResultStore, StoreError, write_table
from srb_jump_planner.safe_io import write_atomic

MAX_CASES = 1_000_000


# The srb-jump sub-commands of this module (setup.py entry points) and their help lines.
COMMANDS = {
    "sweep": "plan and simulate many jumps (grid, Monte Carlo)",
}


def add_arguments(parser, name="sweep"):
    """Options of `srb-jump sweep`."""
    parser.description = __doc__.splitlines()[0]
    grid = parser.add_argument_group("grid (A:B:N, V1,V2,... or one value; --yaw=-1:1:3 for a "
                                     "value that starts with '-')")
    grid.add_argument("--height", default="0.10", help="apex rise over the stand height [m] "
                      "(default 0.10)")
    grid.add_argument("--forward", default="0", help="forward displacement [m] (default 0)")
    grid.add_argument("--lateral", default="0", help="lateral displacement [m] (default 0)")
    grid.add_argument("--yaw", default="0", help="heading change [rad] (default 0)")
    grid.add_argument("--stand-height", default=None,
                      help="CoM height at rest [m] (default: the robot's)")
    mc = parser.add_argument_group("Monte Carlo (A:B uniform, or one value; --tilt=-0.03:0.03 "
                                   "for a value that starts with '-')")
    mc.add_argument("--perturb-samples", type=int, default=0, metavar="N",
                    help="perturbed runs per grid cell (default 0: one nominal run)")
    mc.add_argument("--mass", help="mass and inertia scale [-], within 0.5..1.5")
    mc.add_argument("--friction", help="wheel/ground friction [-], within 0.2..2.0")
    mc.add_argument("--tilt", help="initial base pitch [rad], within -0.2..0.2")
    mc.add_argument("--noise", help="sensor noise scale [-], within 0..5 (1 = a real IMU)")
    mc.add_argument("--seed", type=int, default=0, help="Monte Carlo seed (default 0)")
    run = parser.add_argument_group("planner and simulator")
    run.add_argument("--robot", default=None,
                     help="robot name or YAML path (default: `robot` of the planner YAML)")
    run.add_argument("--config", default=None, help="planner YAML over config/planner.yaml "
                     "(every key optional)")
    run.add_argument("--sim-config", default=None, help="sim YAML (default config/sim.yaml)")
    run.add_argument("--stand-time", type=float, default=1.0,
                     help="balancing before the trigger [s] (default 1.0)")
    run.add_argument("--settle-time", type=float, default=2.0,
                     help="simulated after the jump [s] (default 2.0)")
    eng = parser.add_argument_group("where it runs")
    eng.add_argument("--workers", type=int, default=None,
                     help=f"worker processes (default: all cores, {os.cpu_count()} here)")
    eng.add_argument("--ray", default=None, metavar="ADDRESS",
                     help="run the cases as Ray tasks on the cluster at ADDRESS, or on a "
                     "local Ray started for the sweep with 'local'")
    out = parser.add_argument_group("outputs")
    out.add_argument("--out", required=True, help="output folder (created)")
    out.add_argument("--resume", action="store_true",
                     help="finish the sweep in --out: run only the cases it does not hold")
    out.add_argument("--table", choices=("parquet", "csv"), default="parquet",
                     help="format of the results table (default parquet)")
    out.add_argument("--figure-axes", default=None, metavar="X,Y",
                     help="grid axes of the envelope heatmaps (default: the two with the most "
                     "values)")
    out.add_argument("--save-plans", action="store_true",
                     help="keep every plan as OUT/plans/<case id>.json")
    out.add_argument("--quiet", action="store_true", help="no progress bar")


def definition_from_args(args):
    """The SweepDefinition the options describe; CliError names a bad option."""
    from srb_jump_apps.sweep import tasks

    try:
        axes = {name: parse_axis(option, getattr(args, name))
                for name, option in AXES.items() if name != "stand_height"}
        ranges = {key: sweep_cases.parse_range(f"--{key}", getattr(args, key), key)
                  for key in PERTURB_KEYS if getattr(args, key) is not None}
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if not 0 <= args.perturb_samples <= MAX_CASES:
        raise CliError(f"--perturb-samples: {args.perturb_samples} must be an integer in "
                       f"0..{MAX_CASES}")
    if ranges and args.perturb_samples == 0:
        raise CliError(f"--{next(iter(ranges))}: a perturbation range needs --perturb-samples N "
                       "(perturbed runs per grid cell, N >= 1)")
    if args.perturb_samples and not ranges:
        raise CliError("--perturb-samples: give at least one of --mass, --friction, --tilt, "
                       "--noise to sample")
    if not 0 <= args.seed <= SEED_MAX:
        raise CliError(f"--seed: {args.seed} must be an integer in 0..{SEED_MAX}")
    for option, value in (("--stand-time", args.stand_time),
                          ("--settle-time", args.settle_time)):
        if not 0.0 <= value <= 60.0:
            raise CliError(f"{option}: {value} s is outside 0..60 s")
    for option, path in (("--config", args.config), ("--sim-config", args.sim_config)):
        if path is not None and not Path(path).is_file():
            raise CliError(f"{option}: no such file '{path}'")
    robot_arg = args.robot
    if robot_arg is not None and (robot_arg.endswith((".yaml", ".yml")) or os.sep in robot_arg):
        robot_arg = str(Path(robot_arg).resolve())
    planner_config = str(Path(args.config).resolve()) if args.config else None
    try:
        robot, stand_default = tasks.robot_defaults(robot_arg, planner_config)
        axes["stand_height"] = (parse_axis("--stand-height", args.stand_height)
                                if args.stand_height is not None else (stand_default,))
    except ValueError as exc:  # ConfigError, a bad --stand-height
        raise CliError(str(exc)) from None
    except FileNotFoundError as exc:
        raise CliError(f"--robot: {exc}") from None
    definition = SweepDefinition(
        robot=robot, planner_config=planner_config,
        sim_config=str(Path(args.sim_config).resolve()) if args.sim_config else None,
        stand_time=float(args.stand_time), settle_time=float(args.settle_time),
        axes={name: axes[name] for name in AXES}, samples=int(args.perturb_samples),
        ranges=ranges, seed=int(args.seed))
    if definition.n_cases > MAX_CASES:
        raise CliError(f"the sweep has {definition.n_cases} cases, more than {MAX_CASES}; "
                       "split it")
    return definition


def check_requests(definition):
    """Every grid cell's request inside the allowed ranges (CliError names the option)."""
    from srb_jump_apps.sweep import tasks
    from srb_jump_planner.errors import SpecError

    try:
        tasks.check_requests(definition.robot, definition.planner_config,
                             sweep_cases.cells(definition))
    except SpecError as exc:
        option = AXES.get(exc.field, "--height/--forward/--lateral/--yaw")
        raise CliError(f"{option}: {exc}") from None


def check_out_folder(out):
    """Refuse --out before any work: not a folder, or where no file can be created.

    The folder (or, if it is new, the nearest folder above it that exists) is probed with a
    real file and must have space (srb_jump_planner.export.probe_folder).
    """
    from srb_jump_planner import export

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CliError(f"--out: {out} is not a folder")
    folder = out.absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        export.probe_folder("--out", out, folder)
    except export.OutputError as exc:
        raise CliError(str(exc)) from None


def _figure_axes(args, definition):
    if args.figure_axes is None:
        return None
    names = [a.strip().replace("-", "_") for a in args.figure_axes.split(",") if a.strip()]
    if not 1 <= len(names) <= 2 or len(set(names)) != len(names) \
            or any(n not in definition.grid_axes for n in names):
        raise CliError(f"--figure-axes: {args.figure_axes!r} must name one or two of the swept "
                       f"axes ({', '.join(definition.grid_axes) or 'none is swept'})")
    return names


def _engine(args):
    from srb_jump_apps.sweep.engine import ProcessEngine, RayEngine

    workers = args.workers
    if workers is not None and workers < 1:
        raise CliError(f"--workers: {workers} must be an integer >= 1")
    if args.ray is None:
        return ProcessEngine(workers or os.cpu_count() or 1)
    try:
        import ray  # noqa: F401
    except ImportError:
        raise CliError("--ray: Ray is not installed in this Python (pip install ray)") from None
    if args.ray.startswith("ray://"):
        try:
            import grpc  # noqa: F401
        except ImportError:
            raise CliError(f"--ray {args.ray}: Ray's client (ray://) needs grpcio, which is "
                           "not installed (pip install 'ray[client]')") from None
    return RayEngine(args.ray, workers)


def run(args):
    """Run the sweep; 0 when it finished or was stopped, 1 when it could not go on."""
    from srb_jump_apps.sweep import figures, summary, tasks
    from srb_jump_apps.sweep.engine import SweepError
    from srb_jump_apps.sweep.progress import Progress

    check_out_folder(args.out)
    definition = definition_from_args(args)
    fig_axes = _figure_axes(args, definition)
    if args.table == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise CliError("--table parquet: pyarrow is not installed; use --table csv") \
                from None
    engine = _engine(args)
    check_requests(definition)
    out = Path(args.out)
    plans_dir = str((out / "plans").resolve()) if args.save_plans else None
    try:
        all_cases = sweep_cases.build_cases(definition, plans_dir=plans_dir)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    manifest = {"definition": definition.to_dict(),
                "digests": tasks.config_digests(definition.robot, definition.planner_config,
                                                definition.sim_config),
                "n_cases": len(all_cases)}
    store = ResultStore(out)
    try:
        existing = store.open(manifest, args.resume)
    except StoreError as exc:
        raise CliError(str(exc)) from None
    if plans_dir:
        os.makedirs(plans_dir, exist_ok=True)
    wanted = {c.case_id for c in all_cases}
    done = {k: v for k, v in existing.items() if k in wanted}
    todo = [c for c in all_cases if c.case_id not in done]
    progress = Progress(len(all_cases), done=len(done),
                        failures=sum(1 for r in done.values() if not r.get("success")),
                        enabled=not args.quiet)
    shape = " x ".join(f"{len(definition.axes[a])} {a}" for a in definition.grid_axes) or "1"
    samples = f" x {definition.samples} perturbed" if definition.samples else ""
    print(f"sweep {out}: {len(all_cases)} cases ({shape}{samples}); {len(done)} done, "
          f"{len(todo)} to run on {engine.describe()}", file=sys.stderr, flush=True)

    def on_row(row):
        if store.append(row):
            progress.update(row["success"])
            if not row["success"]:
                progress.message(f"FAILED {row['case_id']} [{summary.row_label(row)}]: "
                                 f"{row['failure']}\n  reproduce: {row['reproduce']}")

    interrupted = False
    error = None
    t_run = time.perf_counter()
    startup = 0.0
    try:
        if todo:
            with engine:
                startup = engine.startup_s
                progress.t0 = time.monotonic()
                t_run = time.perf_counter()
                engine.run(todo, on_row)
    except KeyboardInterrupt:
        interrupted = True
    except SweepError as exc:
        error = str(exc)
    except Exception as exc:
        if args.ray is not None and type(exc).__module__.startswith("ray"):
            raise CliError(f"--ray {args.ray}: {type(exc).__name__}: {exc}") from None
        raise
    finally:
        store.close()
    wall = time.perf_counter() - t_run
    ran = progress.done - progress.start_done
    note = "stopped" if interrupted else ("halted" if error else "done")
    progress.finish(note)

    rows = [r for r in store.rows().values() if r["case_id"] in wanted]
    rows.sort(key=lambda r: r["index"])
    timing = {"startup_s": startup, "wall_s": wall, "cases_this_run": ran,
              "cases_per_s": ran / wall if ran and wall > 0 else None}
    engine_info = {"name": engine.name, "workers": engine.workers,
                   "ray": args.ray}
    doc = summary.summarize(rows, definition, len(all_cases), interrupted or bool(error),
                            engine_info, timing)
    written = [str(store.rows_path)]
    try:
        if rows:
            written.append(str(write_table(rows, out, args.table)))
            if figures.write_envelope(rows, definition, out / "envelope.png", fig_axes):
                written.append(str(out / "envelope.png"))
            if figures.write_robustness(rows, definition, out / "robustness.png"):
                written.append(str(out / "robustness.png"))
        write_atomic(out / "summary.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
    except OSError as exc:  # e.g. the disk filled during the sweep
        raise CliError(f"--out: cannot write the results in {out}: {exc.strerror or exc}; the "
                       f"finished rows are in {store.rows_path}: free space and run the same "
                       "command with --resume") from None
    written.append(str(out / "summary.json"))
    for line in summary.text_lines(doc):
        print(line)
    print(f"wrote {', '.join(written)}")
    if interrupted or error:
        missing = len(all_cases) - len(rows)
        print(f"{'stopped' if interrupted else 'halted'} with {missing} of {len(all_cases)} "
              f"cases missing; run the same command with --resume to finish", file=sys.stderr)
    if error:
        print(f"srb-jump sweep: error: {error}", file=sys.stderr)
        return 1
    return 0


def run_command(options, out, env=None, timeout=None):
    """Run `srb-jump sweep OPTIONS --out OUT` in a new process; returns its rows in case order.

    For scripts (the benchmarks) that want the command's own behaviour, process pool and
    files included. Raises RuntimeError with the command's stderr when it fails.
    """
    import subprocess

    cmd = [sys.executable, "-m", "srb_jump_apps.cli", "sweep", *map(str, options),
           "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {proc.returncode}:\n"
                           f"{proc.stderr[-3000:]}")
    rows = list(ResultStore(out).rows().values())
    rows.sort(key=lambda r: r["index"])
    return rows
