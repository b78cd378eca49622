"""srb-jump record killed with SIGKILL: what is left on disk is a bag, and little is lost.

A live jump session (test/bag_publisher.py --live: 100 Hz /odom and /sim/contact_forces, 20 Hz
/sim/status, a jump every 2.01 s, header stamps on a 10 ms grid of wall-clock time) is recorded
by several recorders at once, each killed at its own random moment. Every cut bag must be read
by `srb-jump analyze` (which says it was cut short) and, after `srb-jump bag recover`, by the
mcap library's seeking reader and by rosbags; every message published more than LOSS_BOUND_S
before the kill must be in it. bench/record_crash_bench.py runs the same check at 20 moments.

The file-level tests cut complete bags at many offsets and feed the recovery bad input,
without DDS.
"""

import contextlib
import os
import random
import re
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from srb_jump_apps import cli
from srb_jump_ros.bag import analysis as bag_analysis
from srb_jump_ros.bag import recorder as bag_recorder

ROOT = Path(__file__).resolve().parents[1]
PUBLISHER = str(Path(__file__).with_name("bag_publisher.py"))
SRB_JUMP = ["-c", f"import sys; sys.path.insert(0, {str(ROOT)!r}); "
            "from srb_jump_apps.cli import main; sys.exit(main())"]
LOSS_BOUND_S = 1.0          # the floor: nothing published longer ago than this is lost
PERIOD_NS = 10_000_000      # the live session's sample grid
SAMPLES = 201               # samples per jump cycle (bag_publisher.SAMPLES)
STAMPED = ("/odom", "/sim/contact_forces", "/sim/status")
KILLS_IN_TEST = 5
SEED = int(os.environ.get("SRB_CRASH_SEED", "20240611"))


# --- a live session and recorders killed in it ----------------------------------------------

def wait_for(path, pattern, timeout, proc=None):
    """The first match of regex `pattern` in the text file `path` (None on timeout/exit)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            found = re.search(pattern, path.read_text())
            if found:
                return found
        if proc is not None and proc.poll() is not None:
            return None
        time.sleep(0.02)
    return None


def ros_env(domain):
    """A child's environment: loopback discovery in ROS domain `domain`."""
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")


@contextlib.contextmanager
def live_session(env, log_path):
    """Run bag_publisher.py --live; yield its epoch [ns] (the stamp of sample 0)."""
    with open(log_path, "w") as log:
        proc = subprocess.Popen([sys.executable, PUBLISHER, "--live"], env=env, stdout=log,
                                stderr=subprocess.STDOUT)
    try:
        found = wait_for(log_path, r"live since (\d+)", 60, proc)
        assert found, log_path.read_text()
        yield int(found.group(1))
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def start_recorder(env, bag, log_path):
    with open(log_path, "w") as log:
        return subprocess.Popen([sys.executable, *SRB_JUMP, "record", "-o", str(bag)], env=env,
                                stdout=log, stderr=subprocess.STDOUT)


def odom_on_disk(bag):
    """True once metadata.yaml counts /odom messages: their first chunk has been written."""
    try:
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, TypeError, KeyError, yaml.YAMLError):
        return False
    return any(t["topic_metadata"]["name"] == "/odom" and t["message_count"] > 0
               for t in meta["topics_with_message_count"])


def kill_recorders(env, folder, delays, ready=odom_on_disk, name="bag"):
    """Start one recorder per delay [s] at once; SIGKILL each `delay` after it is `ready`.

    `ready`: a regex its log must match, or a function of its bag folder. Returns
    [{bag (folder/NAME<n>), log, delay, ready_s (after start), kill_ns (wall clock, ns)}].
    """
    runs = []
    for n, delay in enumerate(delays):
        bag, log = folder / f"{name}{n}", folder / f"{name}{n}.log"
        runs.append(dict(bag=bag, log=log, delay=delay, proc=start_recorder(env, bag, log),
                         started=time.monotonic(), due=None, ready_s=None, kill_ns=None))
    deadline = time.monotonic() + 90
    try:
        while any(r["kill_ns"] is None for r in runs):
            assert time.monotonic() < deadline, [r["log"].read_text() for r in runs]
            for r in runs:
                if r["kill_ns"] is not None:
                    continue
                assert r["proc"].poll() is None, r["log"].read_text()
                if r["due"] is None and (ready(r["bag"]) if callable(ready)
                                         else re.search(ready, r["log"].read_text())):
                    r["ready_s"] = time.monotonic() - r["started"]
                    r["due"] = time.monotonic() + r["delay"]
                if r["due"] is not None and time.monotonic() >= r["due"]:
                    r["kill_ns"] = time.time_ns()
                    os.kill(r["proc"].pid, signal.SIGKILL)
                    r["proc"].wait()
            time.sleep(0.005)
    finally:
        for r in runs:
            if r["proc"].poll() is None:
                r["proc"].kill()
                r["proc"].wait()
    return [{k: r[k] for k in ("bag", "log", "delay", "ready_s", "kill_ns")} for r in runs]


def _stamp_ns(data):
    """Header stamp of a CDR message whose first field is a std_msgs/Header (little endian)."""
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    return sec * 10**9 + nanosec


def read_recovered(bag):
    """A recovered bag through mcap's seeking reader, checked against metadata.yaml and rosbags.

    Returns {topic: [(log_time, publish_time, data), ...]}.
    """
    from mcap.reader import make_reader

    mcap_path = next(bag.glob("*.mcap"))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert not (meta.get("custom_data") or {}).get(bag_recorder.RECORDING_KEY), meta
    by_topic = {}
    with open(mcap_path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, mcap_path
        assert reader.get_header().profile == "ros2", reader.get_header()
        for schema, channel, message in reader.iter_messages():
            assert (schema.encoding, channel.message_encoding) == ("ros2msg", "cdr"), channel
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_"), channel
            by_topic.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, message.data))
    counts = {t: len(v) for t, v in by_topic.items()}
    assert summary.statistics.message_count == sum(counts.values()) == meta["message_count"], \
        (summary.statistics, counts, meta["message_count"])
    listed = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert {t: n for t, n in listed.items() if n} == counts, (listed, counts)
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections if c.msgcount} == counts, \
            "rosbags counts differ"
        assert sum(1 for _ in reader.messages()) == sum(counts.values()), "rosbags messages"
    return by_topic


def sent_times(publisher_log):
    """{sample k: wall clock [ns] when the live publisher sent it} from its log."""
    return {int(k): int(ns) for k, ns in
            re.findall(r"^sent (\d+) (\d+)$", publisher_log.read_text(), re.M)}


def check_cut_bag(bag, kill_ns, epoch, recover_with_cli=True, sent=None):
    """Check one bag left by a killed recorder; return its numbers (see the module doc).

    sent: the publisher's send times (sent_times); without them a sample counts as sent at
    its stamp.
    """
    left = sorted(p.name for p in bag.parent.iterdir() if p.name.startswith("."))
    assert not left, f"hidden files left behind: {left}"
    assert set(os.listdir(bag)) <= {f"{bag.name}.mcap", "metadata.yaml",
                                    bag_recorder.METADATA_TMP}, os.listdir(bag)
    state = bag_recorder.inspect_bag(bag)
    assert state.cut_short and not state.complete, state

    # Analysed as it is, and said to be cut short.
    jump = bag_analysis.analyze_jump(bag)
    report = jump.report
    assert report["cut_short"] is True and "cut short" in report["cut_short_reason"], report
    assert "cut short: " in bag_analysis.format_report(report), "no cut-short line"

    if recover_with_cli:
        proc = subprocess.run([sys.executable, *SRB_JUMP, "bag", "recover", str(bag)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert "recovered " in proc.stdout, proc.stdout
    else:
        bag_recorder.recover_bag(bag, log=lambda text: None)
    assert not bag_recorder.inspect_bag(bag).cut_short, bag_recorder.inspect_bag(bag)
    assert sorted(os.listdir(bag)) == sorted([f"{bag.name}.mcap", "metadata.yaml"]), \
        os.listdir(bag)
    messages = read_recovered(bag)

    # No gap in any stamped stream, and the last message is recent: nothing published before
    # the last recorded one is missing.
    last = {}
    for topic in STAMPED:
        stamps = sorted(_stamp_ns(data) for _, _, data in messages.get(topic, []))
        assert stamps, f"{topic}: no message in the bag"
        ks = [(s - epoch) // PERIOD_NS for s in stamps]
        assert all((s - epoch) % PERIOD_NS == 0 for s in stamps), f"{topic}: off the grid"
        every = 1 if topic != "/sim/status" else 5
        want = [k for k in range(ks[0], ks[-1] + 1) if (k % SAMPLES) % every == 0]
        assert ks == want, f"{topic}: {len(set(want) - set(ks))} messages missing in between"
        last[topic] = stamps[-1]
        for log_time, publish_time, data in messages[topic]:
            # The sender's timestamp: after the stamp it was published for, before receipt.
            assert _stamp_ns(data) <= publish_time <= log_time, \
                (topic, _stamp_ns(data), publish_time, log_time)
        # publish_time is the sender's (DDS source timestamp), not a copy of the receipt time.
        assert any(p < t for t, p, _ in messages[topic]), f"{topic}: publish_time = log_time"
    results = messages.get("/jump_result", [])
    whole_jump = False
    if results:
        # The jump of the last JumpResult (sample 180 of its cycle), if the bag holds the
        # status before its PUSH (sample 45), gives the scenario's numbers.
        cycle = (_stamp_ns(results[-1][2]) - epoch) // PERIOD_NS - 180
        statuses = {(_stamp_ns(d) - epoch) // PERIOD_NS for *_, d in messages["/sim/status"]}
        whole_jump = cycle + 45 in statuses
    if whole_jump:
        assert report["planned"]["rise"] == pytest.approx(0.10, abs=1e-6)
        assert report["achieved"]["rise"] == pytest.approx(0.08, abs=1e-6)
        assert report["landing_error"] == pytest.approx(0.027, abs=1e-6)
    newest = max(last["/odom"], last["/sim/contact_forces"])
    # Lost: the samples after the newest recorded one that went out before the kill; the
    # loss is how long before the kill the first of them went out (the stamp would blame the
    # recorder for a publisher that was starved and sent late).
    first_missing = (newest - epoch) // PERIOD_NS + 1
    sent_ns = sent.get(first_missing) if sent is not None else epoch + first_missing * PERIOD_NS
    lost_s = max(0.0, (kill_ns - sent_ns) * 1e-9) if sent_ns is not None else 0.0
    assert lost_s <= LOSS_BOUND_S, f"lost the last {lost_s:.3f} s before the kill"
    plans = len(messages.get("/jump_trajectory", []))
    assert plans == 1, f"/jump_trajectory: {plans} messages, not the one latched plan"
    return {"lost_s": lost_s, "messages": sum(len(v) for v in messages.values()),
            "analysed": report["recovered"]["messages"], "whole_jump": whole_jump,
            "dropped_bytes": report["recovered"]["dropped_bytes"]}


@pytest.fixture(scope="module")
def session(ros_domain_module, tmp_path_factory):
    # A domain held for this module's tests.
    env = ros_env(ros_domain_module)
    tmp = tmp_path_factory.mktemp("crash")
    with live_session(env, tmp / "publisher.log") as epoch:
        yield env, epoch, tmp


@pytest.mark.timing
def test_kill_at_random_moments_loses_at_most_the_last_second(session):
    env, epoch, tmp = session
    rng = random.Random(SEED)
    # Random moments after the recording has begun (the first /odom chunk is on disk).
    delays = [rng.uniform(1.0, 5.0) for _ in range(KILLS_IN_TEST)]
    folder = tmp / "random"
    folder.mkdir()
    runs = kill_recorders(env, folder, delays)
    for n, run in enumerate(runs):
        numbers = check_cut_bag(run["bag"], run["kill_ns"], epoch, recover_with_cli=n == 0,
                                sent=sent_times(tmp / "publisher.log"))
        assert numbers["messages"] >= numbers["analysed"] > 0, (SEED, run, numbers)


def test_early_kill_leaves_header_channels_and_metadata(session, capsys):
    env, _, tmp = session
    folder = tmp / "early"
    folder.mkdir()
    # 0 s after the bag is open (no topic yet, perhaps) and 0.5 s after /odom is subscribed.
    first = kill_recorders(env, folder, [0.0], ready=r"writing \S+ ", name="open")[0]
    second = kill_recorders(env, folder, [0.5], ready=r"recording /odom ", name="odom")[0]
    for run in (first, second):
        bag, log = run["bag"], run["log"].read_text()
        data = (bag / f"{bag.name}.mcap").read_bytes()
        assert data[:8] == bag_recorder.MAGIC and data[8] == 0x01, data[:16]
        stats = {}
        records = list(bag_recorder.scan_mcap(bag / f"{bag.name}.mcap", stats))
        channels = {r.topic for r in records if type(r).__name__ == "Channel"}
        logged = set(re.findall(r"recording (\S+) \[", log))
        assert logged <= channels, (logged, channels)
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert logged <= {t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]}
        assert meta["custom_data"][bag_recorder.RECORDING_KEY].startswith("pid ")
        assert bag_recorder.inspect_bag(bag).cut_short
    assert "/odom" in re.findall(r"recording (\S+) \[", second["log"].read_text())

    # analyze names the cut; an early bag may hold too little to analyse, and says why.
    code = cli.main(["analyze", str(first["bag"])])
    out, err = capsys.readouterr()
    assert "cut short" in (out + err) and "Traceback" not in err
    assert code in (0, 2)
    for run in (first, second):
        assert cli.main(["bag", "recover", str(run["bag"])]) == 0, capsys.readouterr().err
        read_recovered(run["bag"])
    assert cli.main(["bag", "recover", str(first["bag"])]) == 0
    assert "complete, nothing to do" in capsys.readouterr().out


# --- files cut at known places (no DDS) -----------------------------------------------------

FLOAT64 = "std_msgs/msg/Float64"


def write_bag(path, messages=900, flush_every=100, close=True):
    """A bag with two topics and `messages` Float64 messages, a chunk per `flush_every`."""
    store = bag_recorder.project_typestore()
    writer = bag_recorder.BagWriter(path)
    msgdef, digest = bag_recorder.message_definition(FLOAT64, store)
    qos = [{"history": "keep_last", "depth": 10, "reliability": "reliable",
            "durability": "transient_local", "deadline": {"sec": 0, "nsec": 0},
            "lifespan": {"sec": 0, "nsec": 0}, "liveliness": "automatic",
            "liveliness_lease_duration": {"sec": 0, "nsec": 0},
            "avoid_ros_namespace_conventions": False}]
    ids = [writer.add_topic(t, FLOAT64, msgdef, digest, qos) for t in ("/a", "/b")]
    cls = store.types[FLOAT64]
    for i in range(messages):
        writer.write(ids[i % 2], 10**18 + i * 10**6,
                     store.serialize_cdr(cls(data=float(i)), FLOAT64))
        if (i + 1) % flush_every == 0:
            writer.flush()
    if close:
        writer.close()
    return writer


def _not_recording(bag):
    """Mark a bag's recorder as gone (the bags here are written by this very process)."""
    meta = bag / "metadata.yaml"
    meta.write_text(re.sub(r"pid \d+ on", "pid 99999999 on", meta.read_text()))


def frames(data):
    """(opcode, offset, length) of each top-level record of complete MCAP bytes."""
    pos = 8
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        yield opcode, pos, length
        pos += 9 + length


def test_a_bag_cut_anywhere_keeps_every_complete_chunk(tmp_path):
    from mcap.reader import make_reader

    full = tmp_path / "full"
    write_bag(full)
    data = (full / "full.mcap").read_bytes()
    with open(full / "full.mcap", "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert len(chunks) == 9
    ends = [c.chunk_start_offset + c.chunk_length for c in chunks]
    summary_start = struct.unpack_from("<Q", data, len(data) - 37 + 9)[0]
    rng = random.Random(1)
    cuts = sorted({0, 8, 30, ends[0] - 1, ends[0], summary_start, len(data) - 1,
                   *(rng.randrange(9, len(data)) for _ in range(40))})
    for cut in cuts:
        bag = tmp_path / f"cut{cut}"
        shutil.copytree(full, bag)
        (bag / "full.mcap").write_bytes(data[:cut])
        if cut < 8:
            with pytest.raises(bag_recorder.BagFormatError, match="full.mcap"):
                bag_recorder.inspect_bag(bag)
            continue
        assert bag_recorder.inspect_bag(bag).cut_short
        want = 100 * sum(end <= cut for end in ends)
        stats = bag_recorder.recover_bag(bag, log=lambda text: None)
        assert stats["messages"] == want, (cut, stats)
        got = read_recovered(bag)
        assert sum(len(v) for v in got.values()) == want
        values = sorted(struct.unpack_from("<d", d, 4)[0] for v in got.values() for *_, d in v)
        assert values == [float(i) for i in range(want)]


def test_analyze_reads_a_cut_bag_as_it_is(tmp_path, capsys):
    from test_bag import check_report, write_scenario

    bag = write_scenario(tmp_path / "bag")
    with AnyReader([bag]) as reader:
        total = sum(c.msgcount for c in reader.connections)
    mcap_path = bag / "bag.mcap"
    data = mcap_path.read_bytes()
    summary_start = struct.unpack_from("<Q", data, len(data) - 37 + 9)[0]
    mcap_path.write_bytes(data[:summary_start - 9])  # the DataEnd record and all after it
    (bag / "metadata.yaml").unlink()
    before = sorted(os.listdir(bag))
    report = bag_analysis.analyze(bag)
    check_report(report)
    assert report["cut_short"] is True and report["recovered"]["messages"] == total
    assert sorted(os.listdir(bag)) == before  # analysis leaves the bag as it is
    out = tmp_path / "r.json"
    assert cli.main(["analyze", str(bag), "--json", str(out)]) == 0
    text, err = capsys.readouterr()
    assert "cut short: " in text and "srb-jump analyze: note: " in err
    assert '"cut_short": true' in out.read_text()
    # A complete bag says it was not cut short.
    assert bag_analysis.analyze(write_scenario(tmp_path / "whole"))["cut_short"] is False


def test_complete_bag_is_left_untouched_and_stale_metadata_is_rewritten(tmp_path, capsys):
    bag = tmp_path / "bag"
    write_bag(bag)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    assert cli.main(["bag", "recover", str(bag)]) == 0
    assert "complete, nothing to do" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    (bag / "metadata.yaml").unlink()
    state = bag_recorder.inspect_bag(bag)
    assert state.complete and state.problem == "metadata.yaml is missing"
    assert cli.main(["bag", "recover", str(bag)]) == 0
    assert len(sum(read_recovered(bag).values(), [])) == 900


def test_recovery_is_all_or_nothing(tmp_path, monkeypatch):
    bag = tmp_path / "bag"
    write_bag(bag, close=False).mcap.abort()
    _not_recording(bag)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}

    def fail(self, metadata=()):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(bag_recorder.McapFile, "close", fail)
    with pytest.raises(OSError, match="No space"):
        bag_recorder.recover_bag(bag)
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    monkeypatch.undo()
    bag_recorder.recover_bag(bag, log=lambda text: None)
    assert len(sum(read_recovered(bag).values(), [])) == 900


def test_a_chunk_failing_its_crc_is_skipped(tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, close=False).mcap.abort()
    _not_recording(bag)
    path = bag / "bag.mcap"
    data = bytearray(path.read_bytes())
    first_chunk = next(pos for opcode, pos, _ in frames(data) if opcode == 0x06)
    data[first_chunk + 200] ^= 0xFF  # inside its first message
    path.write_bytes(bytes(data))
    stats = bag_recorder.recover_bag(bag, log=lambda text: None)
    assert stats["bad_chunks"] == 1 and stats["messages"] == 800


def test_a_live_recorder_is_not_recovered_under_its_feet(tmp_path, capsys):
    bag = tmp_path / "bag"
    writer = write_bag(bag, close=False)  # its recorder (this process) is alive
    assert cli.main(["bag", "recover", str(bag)]) == 2
    err = capsys.readouterr().err
    assert f"is being recorded (pid {os.getpid()})" in err and str(bag) in err
    writer.close()


@pytest.mark.parametrize("name, content, message", [
    ("missing", None, "no such bag '{p}/missing'"),
    ("", None, "'{p}' is not a rosbag2 bag (no metadata.yaml and no .mcap file)"),
    ("e.mcap", b"", "'{p}/e.mcap' is empty (0 bytes): not an MCAP file"),
    ("t.mcap", b"rosbag2 bag\n", "'{p}/t.mcap' is not an MCAP file"),
    ("bag/bag.mcap", b"", "'{p}/bag/bag.mcap' is empty (0 bytes): not an MCAP file"),
    ("notes.txt", b"x", "'{p}/notes.txt' is not a rosbag2 bag"),
])
def test_recover_bad_input_is_one_line_naming_the_path(tmp_path, capsys, name, content,
                                                       message):
    path = tmp_path / name if name else tmp_path
    if content is not None:
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(content)
    if name == "bag/bag.mcap":  # what a kill used to leave: a bag folder, an empty file
        path = path.parent
    assert cli.main(["bag", "recover", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("srb-jump bag: error: BAG: " + message.format(p=tmp_path)), err
    assert err.count("\n") == 1 and "Traceback" not in err
