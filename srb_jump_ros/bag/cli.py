"""`srb-jump record`, `analyze` and `bag recover`: rosbag2 MCAP bags without the ros2 CLI.

Also runnable as `python -m srb_jump_ros.bag.cli record|analyze|bag ...` (same options).
`record` writes straight into BAG, which is a readable bag at every moment: a recorder that is
killed leaves BAG cut short by at most its last second (bag/recorder.py), which `analyze` reads
as it is and `bag recover` rewrites into a complete bag (all or nothing). `analyze` writes its
plot and JSON to temp files and moves both into place once both are written.
"""

import json
import sys
import time
from pathlib import Path

from srb_jump_apps.process import CliError

# The srb-jump sub-commands of this module (setup.py entry points) and their help lines.
COMMANDS = {
    "record": "record topics to a rosbag2 MCAP bag",
    "analyze": "plot planned vs achieved from a recorded bag",
    "bag": "repair a bag whose recording was cut short (recover)",
}


def add_arguments(parser, name):
    """Add the options of `srb-jump record`, `analyze` or `bag` (chosen by `name`)."""
    if name == "record":
        parser.add_argument("topics", nargs="*", metavar="TOPIC",
                            help="topics to record (default: the public topics of the "
                                 "package except /clock)")
        parser.add_argument("-o", "--output", metavar="BAG",
                            help="bag folder to create (default: out/srb_jump_YYYYmmdd_HHMMSS)")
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
    elif name == "bag":
        sub = parser.add_subparsers(dest="bag_command", metavar="ACTION")
        sub.required = True
        recover = sub.add_parser(
            "recover", help="rewrite a bag whose recording was cut short into a complete one",
            description="Rewrite a bag whose recorder died (no MCAP summary or footer, "
                        "metadata.yaml stale or missing) into a complete bag in place: "
                        "summary, indexes, statistics and metadata.yaml with the message "
                        "counts. A complete bag is left untouched.")
        recover.add_argument("bag", metavar="BAG", help="rosbag2 bag folder (or its .mcap file)")
    else:
        raise ValueError(f"bag_cli: unknown sub-command '{name}' (record, analyze, bag)")


def run(args):
    """Run `srb-jump record`, `analyze` or `bag recover`; return the exit code."""
    return {"record": _record, "analyze": _analyze, "bag": _recover}[args.command](args)


def _record(args):
    from srb_jump_planner import export
    from srb_jump_ros.bag import recorder as bag_recorder

    if args.all and args.topics:
        raise CliError("give either --all or a list of topics, not both")
    if args.duration is not None and args.duration <= 0:
        raise CliError(f"--duration: must be > 0 s, got {args.duration}")
    output = Path(args.output or time.strftime(f"{export.OUTPUT_ROOT}/srb_jump_%Y%m%d_%H%M%S"))
    if output.exists():
        raise CliError(f"-o: '{output}' exists already; rosbag2 bags are never overwritten")
    try:  # a real probe: os.access says yes to root on a read-only mount
        export.probe_folder("-o", output, output.parent)
    except export.OutputError as exc:
        raise CliError(str(exc)) from None
    # Straight into BAG, as rosbag2 does: a recording cut short is usable where it is.
    try:
        bag_recorder.record(output, topics=args.topics or None, all_topics=args.all,
                            duration=args.duration, log=lambda text: print(text, flush=True))
    except FileExistsError as exc:
        raise CliError(f"-o: {exc}") from None
    return 0


def _recover(args):
    from srb_jump_ros.bag import recorder as bag_recorder

    try:
        bag_recorder.recover_bag(args.bag, log=lambda text: print(text, flush=True))
    except bag_recorder.BagFormatError as exc:
        raise CliError(f"BAG: {exc}") from None
    except OSError as exc:
        raise CliError(f"BAG '{args.bag}': {exc}") from None
    return 0


def _analyze(args):
    from srb_jump_planner import export
    from srb_jump_ros.bag import analysis as bag_analysis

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
    if jump.report["cut_short"]:
        print(f"srb-jump analyze: note: {bag_analysis.cut_short_line(jump.report)}",
              file=sys.stderr, flush=True)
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
    from srb_jump_apps import cli

    sys.exit(cli.main(sys.argv[1:]))
