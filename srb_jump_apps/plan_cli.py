"""`srb-jump plan`: solve one jump offline and write the plan (JSON, CSV, C header, PNG).

Examples:
  srb-jump plan --height 0.10 --out plan.json --plot plan.png --export-c plan.h --csv plan.csv
  srb-jump plan --forward 0.20 --height 0.08
  srb-jump plan --yaw 1.57 --height 0.10 --solver ipopt --formulation seed
  srb-jump plan --height 0.10 --knots 24,20,24
"""

import time

from srb_jump_planner.errors import ConfigError, InfeasibleError, SolverError, SpecError
from srb_jump_planner.planner_config import FORMULATIONS, MODELS, SOLVERS

# The srb-jump sub-commands of this module (setup.py entry points) and their help lines.
COMMANDS = {
    "plan": "solve a jump NLP offline and write the plan",
}


def add_arguments(parser, name="plan"):
    """Register the options of `srb-jump plan` on `parser`."""
    parser.description = __doc__.splitlines()[0]
    req = parser.add_argument_group("jump request")
    req.add_argument("--type", dest="jump_type", default=None,
                     help="vertical | forward | turn (default: inferred)")
    req.add_argument("--height", type=float, default=0.10,
                     help="apex rise of the CoM above its start (stand) height [m] "
                     "(default 0.10)")
    req.add_argument("--forward", type=float, default=0.0, help="forward displacement [m]")
    req.add_argument("--lateral", type=float, default=0.0, help="lateral displacement [m]")
    req.add_argument("--yaw", type=float, default=0.0, help="heading change [rad]")
    req.add_argument("--stand-height", type=float, default=None,
                     help="CoM height at rest [m] (default: the robot's)")
    req.add_argument("--push-duration", type=float, default=None, help="[s]")
    req.add_argument("--flight-duration", type=float, default=None,
                     help="[s] (default: from the flight rise over the take-off "
                     "height, 2 sqrt(2 h_f / g))")
    req.add_argument("--landing-duration", type=float, default=None, help="[s]")
    sol = parser.add_argument_group("planner")
    sol.add_argument("--robot", default=None,
                     help="robot name (config/robots/NAME/), robot folder or robot.yaml "
                          "(default: `robot` of the planner YAML)")
    sol.add_argument("--config", default=None, help="planner YAML over config/planner.yaml "
                     "(every key optional)")
    sol.add_argument("--solver", choices=SOLVERS, default=None)
    sol.add_argument("--formulation", choices=FORMULATIONS, default=None)
    sol.add_argument("--model", choices=MODELS, default=None)
    sol.add_argument("--knots", default=None, metavar="P,F,L",
                     help="knots of push, flight and landing (default: `knots` of the planner "
                     "YAML); each phase's time step is its duration over its knots")
    sol.add_argument("--time-limit", type=float, default=None, help="solver time limit [s]")
    sol.add_argument("--repeat", type=int, default=1,
                     help="solve K times from the cold guess with the built NLP (timing)")
    out = parser.add_argument_group("outputs")
    out.description = ("Each is checked before the solve and written all or nothing after it; "
                       "a device, FIFO or /dev/stdout is written through, a symlink's target "
                       "gets the content.")
    out.add_argument("--out", default=None, help="plan JSON (srb_jump_plan/1)")
    out.add_argument("--csv", default=None, help="CSV, one row per knot")
    out.add_argument("--export-c", default=None, help="C header with the plan arrays")
    out.add_argument("--plot", default=None,
                     help="figure; the extension picks the format: .png, .svg, .pdf or .jpg "
                     "(PNG to a device or pipe)")
    out.add_argument("--quiet", action="store_true", help="no summary line")


def _knots(text):
    """The --knots value "P,F,L" as a tuple of three integers (CliError otherwise)."""
    from srb_jump_apps.process import CliError

    parts = [part.strip() for part in str(text).split(",")]
    try:
        knots = tuple(int(part) for part in parts)
    except ValueError:
        knots = ()
    if len(knots) != 3:
        raise CliError(f"--knots: {text!r} must be three integers P,F,L (knots of push, "
                       "flight and landing), e.g. 18,14,18")
    return knots


def run(args):
    """Solve the request in `args`; returns the exit code (CliError on bad input)."""
    from srb_jump_apps.process import CliError
    from srb_jump_planner import export
    from srb_jump_planner.joint_plan import attach_joints
    from srb_jump_planner.planner import JumpPlanner
    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.robot import load_robot
    from srb_jump_planner.service import shorten_message

    if args.repeat < 1:
        raise CliError(f"--repeat: {args.repeat} must be an integer >= 1")
    # Outputs are checked before the solve and written all or nothing after it: a bad path
    # fails at once and leaves every existing file untouched.
    outputs = export.OutputSet()
    plan = None
    try:
        for option, path, writer in (
                ("--out", args.out, lambda p: plan.save_json(p)),
                ("--csv", args.csv, lambda p: export.write_csv(plan, p)),
                ("--export-c", args.export_c, lambda p: export.write_c_header(plan, p)),
                ("--plot", args.plot, lambda p: export.write_plot(plan, p))):
            outputs.add(option, path, writer,
                        formats=export.IMAGE_FORMATS if option == "--plot" else None)
    except export.OutputError as exc:
        raise CliError(str(exc)) from None
    try:
        config = load_planner_config(args.config)
        robot = load_robot(config.robot if args.robot is None else args.robot)
        if args.time_limit is not None:
            config = config.with_(time_limit_s=args.time_limit)
        if args.knots is not None:
            config = config.with_(knots=_knots(args.knots))
        solver = args.solver
        formulation = args.formulation
        # fatrop needs the condensed stage structure: pick the matching default.
        if solver == "fatrop" and formulation is None:
            formulation = "condensed"
        if formulation == "seed" and solver is None and config.solver == "fatrop":
            solver = "ipopt"
        t0 = time.perf_counter()
        planner = JumpPlanner(robot, config, solver=solver, formulation=formulation,
                              model=args.model, build_default=False)
        spec = planner.create_spec(
            jump_type=args.jump_type, height=args.height, forward=args.forward,
            lateral=args.lateral, yaw=args.yaw, stand_height=args.stand_height,
            push_duration=args.push_duration, flight_duration=args.flight_duration,
            landing_duration=args.landing_duration)
        # The first plan of its kind on this machine compiles its NLP (compiled_nlp).
        planner.prepare(spec)
        plan = planner.solve(spec, repeat=args.repeat)
        plan = attach_joints(plan, robot)   # the files carry the joints
        first_request = time.perf_counter() - t0
    except (SpecError, InfeasibleError, ConfigError) as exc:
        typed = args.jump_type or ""
        raise CliError(shorten_message(exc, [typed, typed.lower()])) from None
    except FileNotFoundError as exc:
        raise CliError(shorten_message(exc)) from None
    except SolverError as exc:
        raise CliError(shorten_message(f"solver failed: {exc}")) from None

    try:
        written = outputs.commit()
    except export.OutputError as exc:
        raise CliError(str(exc)) from None
    if not args.quiet:
        line = plan.summary()
        if args.repeat > 1:
            times = sorted(plan.solver.solve_times_s)
            line += f", median of {args.repeat}: {times[len(times) // 2] * 1e3:.1f} ms"
        print(line)
        knots = "+".join(str(ph.knots) for ph in plan.phases)
        steps = "/".join(f"{ph.dt * 1e3:.2f}" for ph in plan.phases)
        names = "/".join(ph.name for ph in plan.phases)
        print(f"setup {plan.solver.nlp_setup_time_s:.2f} s, first request "
              f"{first_request:.2f} s, N={plan.n_knots} ({knots}), dt {names} "
              f"{steps} ms" + (f"; wrote {', '.join(written)}" if written else ""))
    return 0
