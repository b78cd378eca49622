"""`srb-jump sim`: run a plan in the headless MuJoCo simulation (or the interactive viewer)."""

import json

from srb_jump_apps.process import CliError

# The srb-jump sub-commands of this module (setup.py entry points) and their help lines.
COMMANDS = {
    "sim": "run a plan in the headless MuJoCo simulation",
}


def add_arguments(parser, name="sim"):
    """Options of `srb-jump sim`."""
    parser.add_argument("--plan", required=True, help="plan JSON (srb_jump_plan/1)")
    parser.add_argument("--out", help="write the result JSON (srb_jump_result/1) here")
    parser.add_argument("--video", help="write an MP4 of the run (offscreen, Mesa; the "
                        "extension picks the container: .mp4, .mkv or .mov)")
    parser.add_argument("--plot", help="write a figure, planned vs achieved: .png, .svg, .pdf "
                        "or .jpg (PNG to a device or pipe)")
    parser.add_argument("--viewer", action="store_true",
                        help="interactive MuJoCo viewer: space = jump, up/down = stand height "
                             "+-1 cm, r = reset")
    parser.add_argument("--perturb", default="",
                        help="e.g. mass=1.1,friction=0.7,tilt=0.03,noise=1.0,seed=3")
    parser.add_argument("--stand-time", type=float, default=1.0,
                        help="balancing time before the trigger [s] (default 1.0)")
    parser.add_argument("--settle-time", type=float, default=2.0,
                        help="extra simulated time after the jump [s] (default 2.0)")
    parser.add_argument("--config", help="sim config YAML over config/sim.yaml and the robot's "
                             "own sim.yaml (every key optional)")
    parser.add_argument("--robot", help="robot to run the plan on: a name, robot folder or "
                             "robot.yaml (default: the plan's robot)")


VIDEO_FORMATS = (".mp4", ".mkv", ".mov")


def run(args):
    """Execute the sub-command."""
    from sim_bridge import runner
    from sim_bridge.config import load_sim_config
    from sim_bridge.model import Perturbation
    from sim_bridge.simulation import Simulation
    from srb_jump_planner import export
    from srb_jump_planner.plan import load_plan
    from srb_jump_planner.robot import load_robot

    try:
        perturb = Perturbation.parse(args.perturb)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if not 0.0 <= args.stand_time <= 60.0:
        raise CliError(f"--stand-time {args.stand_time} outside 0..60 s")
    if not 0.0 <= args.settle_time <= 60.0:
        raise CliError(f"--settle-time {args.settle_time} outside 0..60 s")
    # Output paths are checked before the model is built and the run is simulated, and the
    # result files are written all or nothing after it (see export.OutputSet).
    outputs = export.OutputSet()
    done = {}
    try:
        outputs.add("--out", args.out, lambda p: runner.write_result(done["result"], p))
        outputs.add("--plot", args.plot, lambda p: runner.write_plot(done["result"], p),
                    formats=export.IMAGE_FORMATS)
        if args.video:
            # ffmpeg writes the video itself and picks the container from the extension.
            export.check_output_path("--video", args.video, VIDEO_FORMATS,
                                     stream_default=False)
    except export.OutputError as exc:
        raise CliError(str(exc)) from None
    try:
        config = args.config
        # The robot (its MJCF compiled once, here) is the plan's unless --robot names one.
        # Read under the simulator's own size limit, the robot's sim.yaml aside.
        limit = load_sim_config(config).plan_gate.max_file_bytes
        robot = load_robot(args.robot or load_plan(args.plan, max_file_bytes=limit).robot_name)
        # The plan gate of the robot that will run it, before anything is simulated or
        # written: the file's size limit, then every field against the robot's limits.
        probe = Simulation(perturb=perturb, config=config, robot=robot)
        plan = probe.gate.check(args.plan)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if args.viewer:
        from sim_bridge.viewer import run_viewer

        return run_viewer(plan, perturb, config=config, robot=robot)
    video = None
    try:
        if args.video:
            try:
                video = runner.VideoWriter(args.video, probe.model)
            except RuntimeError as exc:
                raise CliError(str(exc)) from None
        result = runner.run_jump(plan, perturb=perturb, stand_time=args.stand_time,
                                 settle_time=args.settle_time, config=config,
                                 frame_callback=video, robot=robot)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    finally:
        if video is not None:
            video.close()
    done["result"] = result
    try:
        outputs.commit()
    except export.OutputError as exc:
        raise CliError(str(exc)) from None
    summary = result.to_dict()
    keys = ("plan_id", "success", "fell", "planned_apex", "achieved_apex", "apex_error",
            "landing_error", "yaw_error", "max_abs_pitch", "settled", "real_time_factor",
            "qp_solve_us_median", "failed")
    print(json.dumps({k: summary.get(k) for k in keys}, indent=1))
    return 0 if result.success else 1

