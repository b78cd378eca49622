"""`srb-jump sweep` leaves no process behind, however it ends, and --resume then completes it.

`kill -9` of the sweep (the process pool mid-case; a local Ray while its workers start, when
Ray's own clean-up leaves them running for up to a minute): no process the sweep started is
alive 5 s later, nothing is written to rows.jsonl after the kill, and --resume runs the
missing cases to the rows of an uninterrupted run, each case once. SIGTERM stops a sweep as
SIGINT does (test_sweep): exit 0, the table and a summary with complete false, no process
left. The sweep's processes are found by a token in the environment it starts with, which its
children inherit, and by their parent pids (Ray's agents overwrite the environment that /proc
shows when they set their process title). Short runs, as in test_sweep.
"""

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from srb_jump_apps.sweep import cases as sc

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--stand-time", "0.3", "--settle-time", "0"]
# Six cases on two workers: ~2.5 s to the first row (imports and NLP build), ~0.6 s a case.
GRID = ["--height", "0.08,0.10,0.12", "--forward", "0,0.2", *SHORT, "--workers", "2",
        "--quiet", "--table", "csv"]
N_CASES = 6
GONE_S = 5.0
TOKEN_VAR = "SRB_SWEEP_TEST_TOKEN"


def env(token=None):
    """Child environment: loopback DDS, no Ray usage reports, the token that marks the sweep."""
    e = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
             RAY_USAGE_STATS_ENABLED="0")
    e["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{e.get('PATH', '')}"
    if token:
        e[TOKEN_VAR] = token
    return e


def sweep_cmd(*options):
    return [sys.executable, "-m", "srb_jump_apps.cli", "sweep", *options]


def run_sweep(*options, timeout=180):
    proc = subprocess.run(sweep_cmd(*options), capture_output=True, text=True, env=env(),
                          cwd=ROOT, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return proc


def rows_of(folder):
    lines = (Path(folder) / "rows.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines]


def n_rows(folder):
    path = Path(folder) / "rows.jsonl"
    return path.read_bytes().count(b"\n") if path.exists() else 0


def process_table():
    """{pid: (parent pid, start time, state)} from /proc."""
    table = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                data = Path(f"/proc/{name}/stat").read_bytes()
            except OSError:
                continue
            fields = data[data.rindex(b")") + 2:].split()
            table[int(name)] = (int(fields[1]), int(fields[19]), fields[0].decode())
    return table


def cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:150]
    except OSError:
        return "?"


class SweepProcesses:
    """Every process of one sweep: the token in its environment, or a parent that is one."""

    def __init__(self, token):
        self.entry = f"{TOKEN_VAR}={token}".encode()
        self.known = {}   # pid -> start time

    def _has_token(self, pid):
        try:
            return self.entry in Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
        except OSError:
            return False

    def alive(self):
        """Look again (new processes included); the pids of the live ones."""
        table = process_table()

        def known(pid):
            return pid in table and self.known.get(pid) == table[pid][1]

        grew = True
        while grew:
            grew = False
            for pid, (ppid, start, _) in table.items():
                if not known(pid) and (known(ppid) or self._has_token(pid)):
                    self.known[pid] = start
                    grew = True
        return [pid for pid in self.known if known(pid) and table[pid][2] not in "ZXx"]

    def wait_gone(self, timeout=GONE_S):
        """Seconds until none is alive; (None, the live ones) after `timeout`."""
        t0 = time.monotonic()
        while True:
            left = self.alive()
            if not left:
                return time.monotonic() - t0, []
            if time.monotonic() - t0 > timeout:
                return None, left
            time.sleep(0.05)

    def kill_left(self):
        for pid in self.alive():
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def start_sweep(out, *options):
    """The sweep in a session of its own (as from a shell), stdout and stderr to files."""
    token = uuid.uuid4().hex
    log = open(Path(out).parent / f"{Path(out).name}.log", "w")
    proc = subprocess.Popen(sweep_cmd(*GRID, *options, "--out", str(out)), stdout=log,
                            stderr=subprocess.STDOUT, env=env(token), cwd=ROOT,
                            start_new_session=True)
    log.close()
    proc.log = Path(log.name)
    return proc, SweepProcesses(token)


def wait_for(proc, procs, condition, what, timeout=120):
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"the sweep exited before {what}:\n" \
                                    f"{proc.log.read_text()[-3000:]}"
        assert time.monotonic() < deadline, f"no {what} after {timeout} s"
        procs.alive()
        time.sleep(0.05)
    return procs.alive()


def kill_9_and_check_gone(proc, procs, out):
    """SIGKILL the sweep; every process of it gone within GONE_S, rows.jsonl untouched."""
    before = [pid for pid in procs.alive() if pid != proc.pid]
    names = {pid: cmdline(pid) for pid in before}
    proc.kill()
    proc.wait()
    rows_file = Path(out) / "rows.jsonl"
    rows_then = rows_file.read_bytes() if rows_file.exists() else b""
    try:
        seconds, left = procs.wait_gone()
        assert not left, f"alive {GONE_S} s after kill -9: " + "; ".join(
            f"{pid} {names.get(pid) or cmdline(pid)}" for pid in left)
    finally:
        procs.kill_left()
    # Only the sweep writes rows, and it is gone.
    assert (rows_file.read_bytes() if rows_file.exists() else b"") == rows_then
    return before, names, rows_then


def check_resumed(out, reference, rows_then):
    """--resume after the kill: the reference's cases, each once; the old rows untouched."""
    proc = run_sweep(*GRID, "--out", str(out), "--resume")
    kept = rows_then.count(b"\n")
    assert f"{kept} done, {N_CASES - kept} to run" in proc.stderr
    rows = rows_of(out)
    ids = [r["case_id"] for r in rows]
    assert len(ids) == len(set(ids)) == N_CASES
    assert set(ids) == set(reference)
    assert rows[:kept] == [json.loads(line) for line in rows_then.splitlines()[:kept]]
    for r in rows:
        ref = reference[r["case_id"]]
        # Cold plans and seeded simulations: the same jump, to OSQP's round-off (test_sweep).
        assert (r["plan_status"], r["iterations"], r["success"], r["failed"]) == \
            (ref["plan_status"], ref["iterations"], ref["success"], ref["failed"])
        assert r["planned_apex"] == pytest.approx(ref["planned_apex"], rel=1e-9)
        for key in ("achieved_apex", "landing_error", "max_abs_pitch"):
            assert r[key] == pytest.approx(ref[key], rel=1e-4, abs=1e-6), key
    summary = json.loads((Path(out) / "summary.json").read_text())
    assert summary["complete"] and summary["overall"]["n"] == N_CASES


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The rows of the sweep run without a stop, by case id."""
    out = tmp_path_factory.mktemp("reference") / "sweep"
    run_sweep(*GRID, "--out", str(out))
    rows = {r["case_id"]: r for r in rows_of(out)}
    expected = {c.case_id for c in sc.build_cases(sc.SweepDefinition(
        robot="wheel_biped", planner_config=None, sim_config=None, stand_time=0.3,
        settle_time=0.0, axes={"height": (0.08, 0.10, 0.12), "forward": (0.0, 0.2),
                               "lateral": (0.0,), "yaw": (0.0,), "stand_height": (0.18,)}))}
    assert set(rows) == expected
    return rows


def test_kill_9_of_a_pool_sweep_leaves_no_process_and_resume_completes_it(tmp_path,
                                                                          reference):
    out = tmp_path / "sweep"
    proc, procs = start_sweep(out)
    try:
        wait_for(proc, procs, lambda: n_rows(out) >= 1, "first row")
        before, names, rows_then = kill_9_and_check_gone(proc, procs, out)
    finally:
        proc.kill()
        procs.kill_left()
    # Two workers and the multiprocessing resource tracker were there, cases in flight.
    assert len(before) >= 3, names
    assert sum("spawn_main" in n for n in names.values()) == 2, names
    assert any("resource_tracker" in n for n in names.values()), names
    assert 1 <= rows_then.count(b"\n") < N_CASES
    check_resumed(out, reference, rows_then)


def test_sigterm_stops_a_pool_sweep_like_sigint_and_leaves_no_process(tmp_path):
    out = tmp_path / "sweep"
    proc, procs = start_sweep(out)
    try:
        wait_for(proc, procs, lambda: n_rows(out) >= 1, "first row")
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0, proc.log.read_text()[-3000:]
        seconds, left = procs.wait_gone()
        assert not left, [cmdline(pid) for pid in left]
    finally:
        proc.kill()
        procs.kill_left()
    text = proc.log.read_text()
    assert "Traceback" not in text and "--resume" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and not summary["complete"]
    assert 1 <= summary["overall"]["n"] < N_CASES
    assert (out / "results.csv").read_text().count("\n") == summary["overall"]["n"] + 1


def _ray_workers_starting(procs):
    # Ray's worker processes, before and after they take their "ray::" titles.
    names = [cmdline(pid) for pid in procs.alive()]
    return sum("default_worker.py" in n or n.startswith("ray::IDLE") for n in names) >= 2


def test_kill_9_of_a_local_ray_sweep_leaves_no_process(tmp_path, reference):
    # ~10 s: Ray's start-up on two shared cores, then the rest of the sweep on the pool.
    pytest.importorskip("ray")
    out = tmp_path / "sweep"
    proc, procs = start_sweep(out, "--ray", "local")
    try:
        wait_for(proc, procs, lambda: _ray_workers_starting(procs), "Ray workers")
        before, names, rows_then = kill_9_and_check_gone(proc, procs, out)
    finally:
        proc.kill()
        procs.kill_left()
    assert any("raylet" in n for n in names.values()), names
    assert any("gcs_server" in n for n in names.values()), names
    # A sweep killed in Ray's start-up has no rows; the pool may finish a Ray sweep.
    check_resumed(out, reference, rows_then)


def test_sigterm_stops_a_local_ray_sweep_like_sigint(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "sweep"
    proc, procs = start_sweep(out, "--ray", "local")
    try:
        wait_for(proc, procs, lambda: n_rows(out) >= 1, "first row")
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0, proc.log.read_text()[-3000:]
        seconds, left = procs.wait_gone()
        assert not left, [cmdline(pid) for pid in left]
    finally:
        proc.kill()
        procs.kill_left()
    assert "SIGTERM received" not in proc.log.read_text()   # Ray's handler did not run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and not summary["complete"]
    assert summary["engine"]["name"] == "ray" and 1 <= summary["overall"]["n"] < N_CASES
