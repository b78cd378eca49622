"""How much `srb-jump record` loses when it is killed with SIGKILL in the middle of a session.

    .venv/bin/python bench/record_crash_bench.py [--kills 20] [--parallel 1] [--seed N]
                                                 [--min-delay 1.2] [--max-delay 7.0]

A live jump session (test/bag_publisher.py --live: 100 Hz /odom and /sim/contact_forces,
20 Hz /sim/status, a jump every 2.01 s; loopback discovery, ROS_DOMAIN_ID from the environment
or 45) is recorded by `--kills` recorders, `--parallel` at a time, each killed with SIGKILL a
random time U[min, max] s after its first /odom chunk reached the disk (metadata.yaml counts
/odom). Each bag is checked as
test/test_bag_crash.py checks it: no hidden file left, `srb-jump analyze` reads it and says it
was cut short, `srb-jump bag recover` makes it complete for the mcap library's seeking reader
and for rosbags, no message missing between the first and the last recorded one. Printed per
kill and in total: how long before the kill the first message missing from the bag went out
(the publisher logs when it really sent each sample), i.e. the span of messages lost.
"""

import argparse
import os
import random
import statistics
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
sys.path.insert(0, str(ROOT))

from test_bag_crash import (  # noqa: E402 - the checks of the test, from test/
    LOSS_BOUND_S,
    check_cut_bag,
    kill_recorders,
    live_session,
    ros_env,
    sent_times,
)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--parallel", type=int, default=1, help="recorders running at once")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--min-delay", type=float, default=1.0)
    parser.add_argument("--max-delay", type=float, default=7.0)
    args = parser.parse_args()
    if args.kills < 1 or args.parallel < 1:
        parser.error("--kills and --parallel: must be >= 1")
    if not 1.0 <= args.min_delay <= args.max_delay:
        parser.error("--min-delay: must be >= 1 s (the bound) and <= --max-delay")
    env = ros_env(int(os.environ.get("ROS_DOMAIN_ID", "45")))
    rng = random.Random(args.seed)
    delays = [rng.uniform(args.min_delay, args.max_delay) for _ in range(args.kills)]
    print(f"# srb-jump record, SIGKILL at {args.kills} random moments (seed {args.seed}, "
          f"U[{args.min_delay:g}, {args.max_delay:g}] s after the first /odom chunk, "
          f"{args.parallel} at a time, loadavg {os.getloadavg()[0]:.2f})")
    print(f"{'kill':>4} {'ready [s]':>9} {'after [s]':>9} {'lost <= [s]':>11} {'messages':>8} "
          f"{'dropped [B]':>11} {'whole jump':>10} {'check [s]':>9}")
    lost, failures = [], []
    with tempfile.TemporaryDirectory(prefix="record_crash_bench-") as tmp:
        tmp = Path(tmp)
        with live_session(env, tmp / "publisher.log") as epoch:
            for first in range(0, args.kills, args.parallel):
                batch = delays[first:first + args.parallel]
                folder = tmp / f"round{first}"
                folder.mkdir()
                runs = kill_recorders(env, folder, batch)
                for n, run in enumerate(runs, start=first):
                    t = time.monotonic()
                    try:
                        numbers = check_cut_bag(run["bag"], run["kill_ns"], epoch,
                                                recover_with_cli=True,
                                                sent=sent_times(tmp / "publisher.log"))
                    except Exception as exc:  # noqa: BLE001 - a failed floor, reported, go on
                        where = traceback.extract_tb(exc.__traceback__)[-1]
                        failures.append((n, f"{type(exc).__name__} at {Path(where.filename).name}:"
                                            f"{where.lineno}: {exc}".splitlines()[0]))
                        print(f"{n:4d} {run['delay']:9.2f} FAILED: {failures[-1][1]}")
                        print("  recorder log:\n    " + "\n    ".join(
                            run["log"].read_text().splitlines()), flush=True)
                        continue
                    lost.append(numbers["lost_s"])
                    print(f"{n:4d} {run['ready_s']:9.2f} {run['delay']:9.2f} "
                          f"{numbers['lost_s']:11.3f} "
                          f"{numbers['messages']:8d} {numbers['dropped_bytes']:11d} "
                          f"{'yes' if numbers['whole_jump'] else 'no':>10} "
                          f"{time.monotonic() - t:9.2f}", flush=True)
    if lost:
        print(f"lost <= [s]: median {statistics.median(lost):.3f}, max {max(lost):.3f}, "
              f"min {min(lost):.3f} over {len(lost)} kills (bound {LOSS_BOUND_S:g} s)")
    print(f"kills checked: {args.kills - len(failures)} met every floor, {len(failures)} did not")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
