"""`srb-jump record` and `srb-jump analyze`: rosbag2 MCAP bags without the ros2 CLI.

Also runnable as `python -m srb_jump_planner.bag.cli record|analyze ...` (same options).
Outputs appear only complete: `record` writes the bag into a hidden folder next to BAG and
renames it to BAG when the recording has ended; `analyze` writes its plot and JSON to temp
files and moves both into place once both are written.
"""

import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from srb_jump_planner.cli import CliError


def add_arguments(parser, name):
    """Add the options of `srb-jump record` or `srb-jump analyze` (chosen by `name`)."""
    if name == "record":
        parser.add_argument("topics", nargs="*", metavar="TOPIC",
                            help="topics to record (default: the public topics of the "
                                 "package except /clock)")
        parser.add_argument("-o", "--output", metavar="BAG",
                            help="bag folder to create (default: srb_jump_YYYYmmdd_HHMMSS)")
        parser.add_argument("-a", "--all", action="store_true",
                            help="record every topic that appears")
        parser.add_argument("-d", "--duration", type=float, metavar="S",
                            help="stop after S seconds (default: until SIGINT/SIGTERM)")
    elif name == "analyze":
        parser.add_argument("bag", metavar="BAG", help="rosbag2 bag folder (or its .mcap file)")
        parser.add_argument("--plot", metavar="PNG", help="write the planned vs achieved plot")
        parser.add_argument("--json", metavar="PATH", help="write the numbers as JSON")
        parser.add_argument("--plan-id", metavar="ID",
                            help="plan to analyse (default: the one of the last /jump_result)")
    else:
        raise ValueError(f"bag_cli: unknown sub-command '{name}' (record, analyze)")


def run(args):
    """Run `srb-jump record` or `srb-jump analyze`; return the exit code."""
    return _record(args) if args.command == "record" else _analyze(args)


def _record(args):
    from srb_jump_planner.bag import recorder as bag_recorder

    if args.all and args.topics:
        raise CliError("give either --all or a list of topics, not both")
    if args.duration is not None and args.duration <= 0:
        raise CliError(f"--duration: must be > 0 s, got {args.duration}")
    output = Path(args.output or time.strftime("srb_jump_%Y%m%d_%H%M%S"))
    if output.exists():
        raise CliError(f"-o: '{output}' exists already; rosbag2 bags are never overwritten")
    if not output.parent.is_dir():
        raise CliError(f"-o: folder '{output.parent}' does not exist")
    if not os.access(output.parent, os.W_OK | os.X_OK):
        raise CliError(f"-o: folder '{output.parent}' is not writable")
    # The bag is recorded under a hidden folder in the same directory and renamed when it is
    # closed, so BAG is never seen half-written.
    stage = Path(tempfile.mkdtemp(dir=output.parent, prefix=f".{output.name}.recording-"))
    staged = stage / output.name

    def log(text):
        print(str(text).replace(str(staged), str(output)), flush=True)

    try:
        bag_recorder.record(staged, topics=args.topics or None, all_topics=args.all,
                            duration=args.duration, log=log)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    try:
        if output.exists():
            raise OSError(f"'{output}' appeared while recording")
        os.rename(staged, output)
    except OSError as exc:
        raise CliError(f"-o: cannot move the bag into place: {exc}; the recording is in "
                       f"'{staged}'") from None
    stage.rmdir()
    return 0


def _analyze(args):
    from srb_jump_planner import export
    from srb_jump_planner.bag import analysis as bag_analysis

    outputs = export.OutputSet()
    jump = None
    try:
        outputs.add("--plot", args.plot, lambda p: bag_analysis.plot(jump, p))
        outputs.add("--json", args.json, lambda p: Path(p).write_text(
            json.dumps(jump.report, indent=2) + "\n"))
    except export.OutputError as exc:
        raise CliError(str(exc)) from None
    try:
        jump = bag_analysis.analyze_jump(args.bag, plan_id=args.plan_id)
    except bag_analysis.BagError as exc:
        raise CliError(str(exc)) from None
    print(bag_analysis.format_report(jump.report))
    try:
        outputs.commit()
    except export.OutputError as exc:
        raise CliError(str(exc)) from None
    if args.plot:
        print(f"plot: {args.plot}")
    if args.json:
        print(f"json: {args.json}")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    from srb_jump_planner import cli

    sys.exit(cli.main(sys.argv[1:]))
