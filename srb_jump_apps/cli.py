"""The `srb-jump` command: one entry point, one sub-command module per job.

Sub-command modules are imported only when chosen, so `srb-jump plan` never loads MuJoCo or
rclpy. They are found as entry points (COMMAND_GROUP), registered by the package that holds
them: the ROS verbs (call, trigger, record, analyze, bag) live in srb_jump_ros.
"""

import argparse
import importlib
import sys

from srb_jump_apps.process import CliError

# Sub-commands are entry points of this group (setup.py): each floor's package registers its
# own, so this front door names no module of a floor above it. Each module has a COMMANDS dict
# (name -> one-line help), add_arguments(parser, name) and run(args) -> int.
COMMAND_GROUP = "srb_jump.commands"
# Sub-commands that never draw with MuJoCo: their MuJoCo import skips OpenGL.
NEVER_RENDER = frozenset({"plan", "library", "call", "trigger", "record", "analyze", "bag"})


def _commands():
    """{name: entry point} of every registered sub-command, in registration order."""
    from importlib.metadata import entry_points

    return {ep.name: ep for ep in entry_points(group=COMMAND_GROUP)}


def _parser(argv):
    parser = argparse.ArgumentParser(prog="srb-jump", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    commands = _commands()
    chosen = argv[0] if argv else None
    # Help lines are read from every sub-command module only when the list is shown.
    listing = chosen not in commands
    for name, ep in commands.items():
        module = importlib.import_module(ep.value) if listing or name == chosen else None
        p = sub.add_parser(name, help=module.COMMANDS[name] if listing else None)
        if name == chosen:
            module.add_arguments(p, name)
            p.set_defaults(_run=module.run)
    return parser


def main(argv=None):
    """Entry point of the `srb-jump` console script."""
    from srb_jump_apps.process import choose_gl_backend, stop_on_signals

    argv = list(sys.argv[1:] if argv is None else argv)
    choose_gl_backend(renders=not argv or argv[0] not in NEVER_RENDER)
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
    from srb_jump_apps.cli import main as package_main

    sys.exit(package_main())
