"""The `srb-jump` command: one entry point, one sub-command module per job.

Sub-command modules are imported only when chosen, so `srb-jump plan` never loads MuJoCo or
rclpy. Each module provides `add_arguments(parser)` and `run(args) -> int`.
"""

import argparse
import importlib
import sys

# name -> (module, one-line help)
SUBCOMMANDS = {
    "plan": ("srb_jump_planner.plan_cli", "solve a jump NLP offline and write the plan"),
    "sim": ("sim_bridge.sim_cli", "run a plan in the headless MuJoCo simulation"),
    "call": ("srb_jump_planner.ros.ros_cli", "call the /plan_jump service"),
    "trigger": ("srb_jump_planner.ros.ros_cli", "publish one /jump_trigger"),
    "record": ("srb_jump_planner.bag.cli", "record topics to a rosbag2 MCAP bag"),
    "analyze": ("srb_jump_planner.bag.cli", "plot planned vs achieved from a recorded bag"),
    "bag": ("srb_jump_planner.bag.cli", "repair a bag whose recording was cut short (recover)"),
    "sweep": ("sim_bridge.sweep.cli", "plan and simulate many jumps (grid, Monte Carlo)"),
    "library": ("srb_jump_planner.library", "plan a grid of jumps into a jump library"),
}


class CliError(Exception):
    """A user-facing error: printed without a traceback, exit code 2."""


def _parser(argv):
    parser = argparse.ArgumentParser(prog="srb-jump", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    chosen = argv[0] if argv else None
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        if name == chosen:
            module = importlib.import_module(module_name)
            module.add_arguments(p, name)
            p.set_defaults(_run=module.run)
    return parser


def main(argv=None):
    """Entry point of the `srb-jump` console script."""
    from srb_jump_planner.ros.node_main import stop_on_signals

    argv = list(sys.argv[1:] if argv is None else argv)
    # SIGINT and SIGTERM end every sub-command with status 0 and no traceback.
    with stop_on_signals() as received:
        try:
            args = _parser(argv).parse_args(argv)
            return int(args._run(args) or 0)
        except CliError as exc:
            if received:
                return 0
            print(f"srb-jump {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            return 0
        except Exception:
            if not received:
                raise
            return 0  # an error from a call the signal cut short


if __name__ == "__main__":
    # Run as `python -m`, this file is __main__; sub-commands raise the CliError of the
    # imported module, so dispatch through that one.
    from srb_jump_planner.cli import main as package_main

    sys.exit(package_main())
