"""`srb-jump sweep`: cases and ids, sampling, the row store, summary, bad input, and real sweeps.

The sweeps run the real planner and simulator with short runs (0.3 s of balancing before the
trigger, no settling after the jump): a tiny sweep on the process pool and the same cases on a
local Ray (the rows must agree), an interrupted sweep finished with --resume, and the
reproduction command of failed cases.
"""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from sim_bridge.model import Perturbation
from srb_jump_apps.cli import main as cli_main
from srb_jump_apps.sweep import cases as sc
from srb_jump_apps.sweep.progress import Progress
from srb_jump_apps.sweep.store import ResultStore, StoreError
from srb_jump_apps.sweep.summary import reasons, wilson
from srb_jump_planner.robot import load_robot
from srb_jump_planner.spec import max_rise

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--stand-time", "0.3", "--settle-time", "0"]
MC = ["--perturb-samples", "2", "--mass", "0.95:1.05", "--noise", "1.0", "--seed", "7"]


def env():
    """Child environment: loopback DDS (no ROS is used, but nothing may leave the machine)."""
    e = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
             RAY_USAGE_STATS_ENABLED="0")
    e["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{e.get('PATH', '')}"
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


def definition(**kw):
    base = dict(robot="wheel_biped", planner_config=None, sim_config=None, stand_time=0.3,
                settle_time=0.0, axes={"height": (0.10,), "forward": (0.0, 0.2),
                                       "lateral": (0.0,), "yaw": (0.0,),
                                       "stand_height": (0.18,)})
    base.update(kw)
    return sc.SweepDefinition(**base)


# ------------------------------------------------------------------ cases, ids, sampling
def test_grid_axis_syntax_and_errors():
    from srb_jump_apps.axes import parse_axis

    assert parse_axis("--height", "0.08:0.20:4") == (0.08, 0.12, 0.16, 0.2)
    assert parse_axis("--forward", "0,0.2") == (0.0, 0.2)
    assert parse_axis("--yaw", "-0") == (0.0,)
    for text, part in (("0.1:0.2", "A:B:N"), ("0.1:0.2:0", ">= 1"), ("0.1:0.2:1", "N >= 2"),
                       ("a", "A:B:N"), ("0.1,0.1", "repeats"), ("nan", "finite")):
        with pytest.raises(ValueError, match=part) as err:
            parse_axis("--height", text)
        assert str(err.value).startswith("--height")


def test_perturbation_ranges_are_checked_against_the_simulator_limits():
    assert sc.parse_range("--mass", "0.9:1.1", "mass") == (0.9, 1.1)
    assert sc.parse_range("--noise", "1.0", "noise") == (1.0, 1.0)
    assert sc.PERTURB_LIMITS == {k: Perturbation.RANGES[k] for k in sc.PERTURB_KEYS}
    with pytest.raises(ValueError, match=r"--mass: .*outside the allowed range 0.5..1.5"):
        sc.parse_range("--mass", "0.4:1.1", "mass")
    with pytest.raises(ValueError, match="lower end above"):
        sc.parse_range("--tilt", "0.1:-0.1", "tilt")


def test_cases_ids_and_reproducible_common_random_samples():
    d = definition(samples=5, ranges={"mass": (0.9, 1.1), "tilt": (-0.03, 0.03)}, seed=3)
    cases = sc.build_cases(d)
    assert len(cases) == d.n_cases == 2 * 5
    assert [c.index for c in cases] == list(range(10))
    # Stable: the same definition gives the same ids and draws; another seed other draws.
    assert [c.case_id for c in sc.build_cases(d)] == [c.case_id for c in cases]
    other = sc.build_cases(definition(samples=5, ranges=d.ranges, seed=4))
    assert not {c.case_id for c in other} & {c.case_id for c in cases}
    by_cell = [[c for c in cases if c.cell == k] for k in (0, 1)]
    # Common random numbers: every cell sees the same mass and tilt per sample ...
    for a, b in zip(*by_cell):
        assert a.perturb["mass"] == b.perturb["mass"] and a.perturb["tilt"] == b.perturb["tilt"]
        assert a.perturb["friction"] is None and a.perturb["noise"] == 0.0
    # ... but each case its own noise seed.
    assert len({c.perturb["seed"] for c in cases}) == len(cases)
    masses = [c.perturb["mass"] for c in by_cell[0]]
    assert all(0.9 <= m <= 1.1 for m in masses) and len(set(masses)) == 5
    # Adding a range leaves the other draws where they were.
    wider = sc.build_cases(definition(samples=5, ranges=dict(d.ranges, noise=(0.0, 2.0)),
                                      seed=3))
    assert [c.perturb["mass"] for c in wider] == [c.perturb["mass"] for c in cases]
    # The perturbation text is what `srb-jump sim --perturb` parses back, exactly.
    for c in cases:
        p = Perturbation.parse(c.perturb_text)
        assert (p.mass, p.tilt, p.seed, p.friction) == (c.perturb["mass"], c.perturb["tilt"],
                                                        c.perturb["seed"], None)
    assert sc.case_id("wheel_biped", cases[0].request, cases[0].perturb) == cases[0].case_id
    assert sc.perturb_text(sc.NOMINAL) == ""


def test_reproduction_command_names_every_setting():
    d = definition(sim_config="/tmp/x y.yaml", planner_config="/tmp/p.yaml")
    case = sc.build_cases(d)[1]
    cmd = case.reproduce()
    assert cmd.startswith("srb-jump plan --robot wheel_biped --config /tmp/p.yaml --height 0.1 "
                          "--forward 0.2 ")
    plan = f"out/case-{case.case_id}.json"
    assert f"--out {plan} && srb-jump sim --plan {plan} --robot wheel_biped " in cmd
    assert cmd.endswith("--stand-time 0.3 --settle-time 0.0 --config '/tmp/x y.yaml'")


def test_wilson_interval():
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson(10, 10)
    assert lo == pytest.approx(0.7225, abs=1e-4) and hi == 1.0
    lo, hi = wilson(50, 100)
    assert (lo, hi) == (pytest.approx(0.4038, abs=1e-4), pytest.approx(0.5962, abs=1e-4))
    assert wilson(0, 0) is None


def test_failure_reasons():
    assert reasons({"success": True}) == []
    assert reasons({"plan_status": "infeasible"}) == ["plan infeasible"]
    assert reasons({"plan_status": "ok", "sim_status": "error"}) == ["simulation error"]
    row = {"plan_status": "ok", "sim_status": "ok", "success": False,
           "failed": ["fell (pitch 0.8 rad)", "apex 0.05 m vs planned 0.10 m: off by",
                      "no touchdown"]}
    assert reasons(row) == ["fell", "apex", "landing"]


# ------------------------------------------------------------------------- the row store
def test_store_ignores_a_partial_last_line_and_never_duplicates(tmp_path):
    manifest = {"definition": {"a": 1}, "digests": {"x": "1"}, "n_cases": 3}
    store = ResultStore(tmp_path / "s")
    assert store.open(manifest, resume=False) == {}
    assert store.append({"case_id": "a", "index": 0, "v": float("nan")})
    assert not store.append({"case_id": "a", "index": 0})
    store.close()
    with open(tmp_path / "s" / "rows.jsonl", "a") as fh:
        fh.write('{"case_id": "b", "index": 1, "v"')   # a write cut short
    with pytest.raises(StoreError, match="--resume"):
        ResultStore(tmp_path / "s").open(manifest, resume=False)
    with pytest.raises(StoreError, match="other settings"):
        ResultStore(tmp_path / "s").open(dict(manifest, definition={"a": 2}), resume=True)
    store = ResultStore(tmp_path / "s")
    existing = store.open(manifest, resume=True)
    assert list(existing) == ["a"] and existing["a"]["v"] is None   # NaN stored as null
    assert store.append({"case_id": "b", "index": 1})
    store.close()
    lines = (tmp_path / "s" / "rows.jsonl").read_text().splitlines()
    assert [json.loads(line)["case_id"] for line in lines] == ["a", "b"]


def test_progress_line_counts_rate_eta_and_failures():
    class Stream(list):
        def write(self, text):
            self.append(text)

        def flush(self):
            pass

    err, out = Stream(), Stream()
    p = Progress(10, done=4, failures=1, stream=err, out=out)
    assert "4/10" in p.line() and "failures 1" in p.line() and "ETA --:--" in p.line()
    p.t0 -= 2.0          # two cases in 2 s: 1 case/s, 4 left
    p.update(True)
    p.update(False)
    assert "6/10" in p.line() and "failures 2" in p.line()
    assert "1.00 cases/s" in p.line() and "ETA 00:04" in p.line()
    p.message("FAILED x")
    p.finish("done")
    assert "".join(out) == "FAILED x\n"
    assert "".join(err).rstrip().endswith("failures 2 done")   # not a terminal: plain lines
    assert "\r" not in "".join(err)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("options, message", [
    (["--height", "0.1:0.2"], "--height: '0.1:0.2' is not A:B:N"),
    (["--mass", "0.4:1.1", "--perturb-samples", "2"], "--mass: '0.4:1.1' is outside the "
                                                      "allowed range 0.5..1.5"),
    (["--mass", "0.9:1.1"], "--mass: a perturbation range needs --perturb-samples"),
    (["--perturb-samples", "3"], "--perturb-samples: give at least one of"),
    (["--perturb-samples", "-1"], "--perturb-samples: -1 must be an integer in 0..1000000"),
    (["--seed", "-2", "--perturb-samples", "1", "--noise", "1"], "--seed: -2 must be"),
    (["--workers", "0"], "--workers: 0 must be an integer >= 1"),
    (["--yaw", "0,4.0"], "--yaw: yaw: 4.0 rad is beyond what wheel_biped can turn"),
    (["--stand-height", "0.30"], "--stand-height: stand_height: 0.3 m outside the allowed "
                                 "range [0.15, 0.24] m"),
    (["--stand-time", "-1"], "--stand-time: -1.0 s is outside 0..60 s"),
    (["--robot", "no_such_robot"], "robot"),
    (["--figure-axes", "yaw"], "--figure-axes: 'yaw' must name one or two of the swept axes"),
])
def test_bad_input_names_the_option_and_exits_2(tmp_path, capsys, options, message):
    code = cli_main(["sweep", *options, "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err
    assert not (tmp_path / "s").exists()   # nothing is written for bad input


# ------------------------------------------------------------------------ real sweeps
@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory):
    """4 feasible perturbed cases and 4 beyond the robot's rise, on the process pool."""
    out = tmp_path_factory.mktemp("pool") / "sweep"
    t0 = time.time()
    proc = run_sweep("--height", "0.10,0.40", "--forward", "0,0.2", *MC, *SHORT,
                     "--workers", "2", "--out", str(out))
    return SimpleNamespace(out=out, proc=proc, rows=rows_of(out), t0=t0)


def test_pool_sweep_rows_hold_request_perturbation_solver_and_result(pool_sweep):
    rows = pool_sweep.rows
    assert len(rows) == 8 and len({r["case_id"] for r in rows}) == 8
    assert sorted(r["index"] for r in rows) == list(range(8))
    for r in rows:
        assert r["case_id"] == sc.case_id(
            "wheel_biped", r, {"mass": r["perturb_mass"], "friction": r["perturb_friction"],
                               "tilt": r["perturb_tilt"], "noise": r["perturb_noise"],
                               "seed": r["perturb_seed"]})
        assert 0.95 <= r["perturb_mass"] <= 1.05 and r["perturb_noise"] == 1.0
    feasible = [r for r in rows if r["height"] == 0.10]
    beyond = [r for r in rows if r["height"] == 0.40]
    assert len(feasible) == len(beyond) == 4
    for r in feasible:
        assert r["plan_status"] == "ok" and r["sim_status"] == "ok"
        assert r["solver"] in ("fatrop", "ipopt") and r["iterations"] > 0
        assert 0 < r["solve_time_s"] < 2.0
        assert r["result_format"] == "srb_jump_result/1"
        # The plan rises by the request and the simulated robot follows it.
        assert r["planned_apex"] == pytest.approx(0.10, abs=1e-6)
        assert r["plan_rise"] == pytest.approx(0.10, abs=1e-6)
        assert abs(r["achieved_apex"] - r["planned_apex"]) <= 0.15 * r["planned_apex"]
        assert r["landing_error"] < 0.05 and not r["fell"]
        assert r["planned_landing"][0] > (0.1 if r["forward"] == 0.2 else -0.01)
        assert r["perturb"]["mass"] == r["perturb_mass"]
        assert r["success"] is True and r["failure"] == "" and r["reproduce"] == ""
        assert r["worker_rss_mb"] > 50 and r["finished_at"] >= r["started_at"] >= pool_sweep.t0
    bound = max_rise(load_robot("wheel_biped"))
    for r in beyond:
        assert r["plan_status"] == "infeasible" and r["sim_status"] is None
        assert "INFEASIBLE" in r["plan_error"] and f"{bound:.3f} m" in r["plan_error"]
        assert r["success"] is False and r.get("achieved_apex") is None
        assert r["reproduce"].startswith("srb-jump plan --robot wheel_biped --height 0.4 ")
    # Each failed case prints its reproduction command.
    for r in beyond:
        assert f"FAILED {r['case_id']}" in pool_sweep.proc.stdout
        assert f"reproduce: {r['reproduce']}" in pool_sweep.proc.stdout
    # Two workers shared the cases and kept their planner between them (built once each).
    pids = {r["worker_pid"] for r in feasible}
    assert 1 <= len(pids) <= 2
    for pid in pids:
        built = [r for r in feasible if r["worker_pid"] == pid and r["setup_time_s"] > 0]
        assert len(built) <= 1
    assert "8/8 100%" in pool_sweep.proc.stderr and "failures 4" in pool_sweep.proc.stderr


def test_pool_sweep_summary_table_and_figures(pool_sweep):
    import pyarrow.parquet as pq

    out = pool_sweep.out
    summary = json.loads((out / "summary.json").read_text())
    ok = sum(1 for r in pool_sweep.rows if r["success"])
    assert summary["format"] == "srb_jump_sweep_summary/1" and summary["complete"]
    o = summary["overall"]
    assert (o["n"], o["successes"], o["plan_failures"]) == (8, ok, 4)
    assert o["ci95"] == pytest.approx(wilson(ok, 8))
    assert summary["grid_axes"] == ["height", "forward"]
    assert summary["reasons"]["plan infeasible"] == 4
    cells = {(c["height"], c["forward"]): c for c in summary["cells"]}
    assert set(cells) == {(0.1, 0.0), (0.1, 0.2), (0.4, 0.0), (0.4, 0.2)}
    assert all(c["n"] == 2 for c in cells.values())
    assert cells[(0.4, 0.2)]["successes"] == 0 and cells[(0.4, 0.2)]["ci95"][1] < 0.85
    sim = [r for r in pool_sweep.rows if r["sim_status"] == "ok"]
    land = sorted(r["landing_error"] for r in sim)
    assert summary["errors"]["landing_error"]["max"] == pytest.approx(land[-1])
    assert summary["errors"]["landing_error"]["median"] == pytest.approx(np.median(land))
    assert {f["case_id"] for f in summary["failures"]} == {
        r["case_id"] for r in pool_sweep.rows if not r["success"]}
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [t["case_id"] for t in table] == [r["case_id"] for r in
                                              sorted(pool_sweep.rows, key=lambda r: r["index"])]
    by_index = sorted(pool_sweep.rows, key=lambda r: r["index"])
    for t, r in zip(table, by_index):   # result columns exist though row 0 was not simulated
        assert t["achieved_apex"] == r.get("achieved_apex")
        assert t["failed"] == r.get("failed")
    for name in ("envelope.png", "robustness.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_local_ray_runs_the_same_cases_to_the_same_rows(pool_sweep, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    proc = run_sweep("--height", "0.10", "--forward", "0,0.2", *MC, *SHORT, "--ray", "local",
                     "--workers", "2", "--out", str(out), "--table", "csv")
    assert "a local Ray" in proc.stderr
    rows = rows_of(out)
    pool = {r["case_id"]: r for r in pool_sweep.rows}
    assert len(rows) == 4 and {r["case_id"] for r in rows} <= set(pool)
    for r in rows:
        p = pool[r["case_id"]]
        # Planned cold and simulated with the same seeds: the same jump on either engine, to
        # the round-off of OSQP, whose adaptive rho steps are timed (not bit for bit).
        assert (r["iterations"], r["success"], r["failed"]) == (p["iterations"], p["success"],
                                                                p["failed"])
        assert r["planned_apex"] == pytest.approx(p["planned_apex"], rel=1e-9)
        for key in ("achieved_apex", "landing_error", "max_abs_pitch"):
            assert r[key] == pytest.approx(p[key], rel=1e-4, abs=1e-6), key
    assert len({r["worker_pid"] for r in rows} & {p["worker_pid"] for p in pool.values()}) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["engine"]["name"] == "ray" and summary["overall"]["n"] == 4
    assert (out / "results.csv").read_text().splitlines()[0].startswith("case_id,")


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/status") as fh:   # a zombie is not alive
        return "zombie" not in fh.read()


def test_sigint_then_resume_runs_every_case_exactly_once(tmp_path):
    out = tmp_path / "resume"
    options = ["--height", "0.10", "--perturb-samples", "8", "--mass", "0.9:1.1", *SHORT,
               "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(sweep_cmd(*options), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env(), cwd=ROOT)
    rows_file = out / "rows.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if rows_file.exists() and len(rows_file.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stopped_at = time.time()
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode in (0, 130), stderr
    assert "Traceback" not in stderr and "--resume" in stderr
    first = rows_of(out)
    assert 2 <= len(first) < 8, stderr
    time.sleep(0.2)
    assert not any(_alive(r["worker_pid"]) for r in first)   # the pool did not outlive it
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and not summary["complete"]
    assert summary["overall"]["n"] == len(first)
    # A crash in the middle of a write leaves a partial line; resume must not trip over it.
    with open(rows_file, "a") as fh:
        fh.write(json.dumps(first[0])[:40])

    proc = subprocess.run(sweep_cmd(*options, "--resume"), capture_output=True, text=True,
                          env=env(), cwd=ROOT, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"{len(first)} done, {8 - len(first)} to run" in proc.stderr
    rows = rows_of(out)   # every line parses: the partial one is gone
    expected = sc.build_cases(definition(
        axes={"height": (0.1,), "forward": (0.0,), "lateral": (0.0,), "yaw": (0.0,),
              "stand_height": (0.18,)}, samples=8, ranges={"mass": (0.9, 1.1)}))
    assert sorted(r["case_id"] for r in rows) == sorted(c.case_id for c in expected)
    assert len(rows) == 8
    # The rows of the first run are untouched, the rest computed by the new run only.
    assert rows[:len(first)] == first
    old_pids = {r["worker_pid"] for r in first}
    for r in rows[len(first):]:
        assert r["started_at"] > stopped_at and r["worker_pid"] not in old_pids
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["overall"]["n"] == 8
    assert summary["timing"]["cases_this_run"] == 8 - len(first)


def test_reproduction_commands_reproduce_the_failures(tmp_path):
    # A tight apex tolerance fails the nominal jump in simulation; 0.40 m cannot be planned.
    tight = tmp_path / "tight.yaml"
    tight.write_text("result:\n  apex_tolerance: 0.0001\n  apex_tolerance_min: 0.00001\n")
    out = tmp_path / "repro"
    proc = run_sweep("--height", "0.10,0.40", *SHORT, "--sim-config", str(tight),
                     "--workers", "2", "--out", str(out))
    rows = {r["height"]: r for r in rows_of(out)}
    sim_fail, plan_fail = rows[0.10], rows[0.40]
    assert sim_fail["plan_status"] == "ok" and not sim_fail["success"]
    assert sim_fail["failed"] and sim_fail["failed"][0].startswith("apex ")
    assert plan_fail["plan_status"] == "infeasible"
    for r in (sim_fail, plan_fail):
        assert f"reproduce: {r['reproduce']}" in proc.stdout
    work = tmp_path / "work"
    work.mkdir()
    done = subprocess.run(["bash", "-c", sim_fail["reproduce"]], capture_output=True,
                          text=True, env=env(), cwd=work, timeout=120)
    assert done.returncode == 1, done.stderr[-2000:]   # `srb-jump sim` exits 1 on a failure
    result = json.loads(done.stdout)
    assert result["success"] is False and result["failed"] == sim_fail["failed"]
    assert result["planned_apex"] == pytest.approx(sim_fail["planned_apex"], rel=1e-9)
    for key in ("achieved_apex", "landing_error", "max_abs_pitch"):   # OSQP round-off
        assert result[key] == pytest.approx(sim_fail[key], rel=1e-4, abs=1e-6), key
    assert (work / "out" / f"case-{sim_fail['case_id']}.json").exists()
    done = subprocess.run(["bash", "-c", plan_fail["reproduce"]], capture_output=True,
                          text=True, env=env(), cwd=work, timeout=120)
    assert done.returncode == 2
    assert plan_fail["plan_error"].split(" = ")[0] in done.stderr
    assert not (work / "out" / f"case-{plan_fail['case_id']}.json").exists()
    assert math.isclose(sim_fail["planned_apex"], 0.10, abs_tol=1e-6)


def test_ray_client_address_without_grpcio_names_the_extra(monkeypatch):
    from srb_jump_apps.process import CliError
    from srb_jump_apps.sweep.cli import _engine

    monkeypatch.setitem(sys.modules, "grpc", None)   # as without ray[client]
    with pytest.raises(CliError, match=r"--ray ray://head:10001: .*grpcio.*ray\[client\]"):
        _engine(SimpleNamespace(workers=None, ray="ray://head:10001"))
    monkeypatch.undo()
    import grpc  # noqa: F401 - the set-up installs the client, so ray:// works
