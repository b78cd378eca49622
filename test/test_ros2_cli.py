"""The package as a ROS install has it, driven by the upstream `ros2` command line.

ros2cli, launch and launch_ros have no wheels: `/work/shared/ros2cli/install.sh .venv` installs
them from source into the venv (`.ci/run` does when the script is there); without them the tests
that need `ros2` are skipped. Every command runs with the environment of a fresh login
(PATH=/usr/bin:/bin, no AMENT_PREFIX_PATH) plus this test's ROS_DOMAIN_ID and loopback
discovery: the README's set-up alone must make them work. Commands that can use the ros2 daemon
get `--no-daemon`, so no daemon outlives a test. The set-up's environment and the clean stop of
every node on SIGINT/SIGTERM are tested without `ros2`.
"""

import contextlib
import importlib.util
import os
import pty
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent  # the venv's bin/ (not resolved: that would leave the venv)
ROS2 = BIN / "ros2"
CLI_MODULES = ("ros2cli", "ros2pkg", "ros2run", "ros2launch", "launch_ros", "ros2service",
               "ros2topic", "ros2param", "ros2interface")
MISSING = [m for m in CLI_MODULES if importlib.util.find_spec(m) is None]
if not ROS2.exists():
    MISSING.append(str(ROS2))
needs_ros2 = pytest.mark.skipif(
    bool(MISSING), reason=f"the upstream ros2 command line is not in this venv (missing "
    f"{', '.join(MISSING)}): /work/shared/ros2cli/install.sh .venv installs it")

DISCOVERY = ("--no-daemon", "--spin-time", "2")  # graph look-ups without a daemon
PLAN_CALL = ("service", "call", "/plan_jump", "srb_jump_msgs/srv/PlanJump", "{height: 0.1}")
NODES = ("planner_node", "sim_node", "keyboard_teleop")
READY = {"planner_node": "[planner_node]: ready", "sim_node": "[sim_node]: ready",
         "keyboard_teleop": "space: jump"}


@pytest.fixture
def cli_env(ros_env, tmp_path):
    """A fresh shell's environment: nothing of ROS but this test's domain and loopback."""
    # SRB_JUMP_COMPILED_NLP: the tests' interpreted NLP (test/conftest.py), not a compile.
    keep = ("HOME", "LANG", "ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "PYTHONUNBUFFERED",
            "SRB_JUMP_COMPILED_NLP")
    env = {k: ros_env[k] for k in keep if k in ros_env}
    env.update(PATH="/usr/bin:/bin", ROS_LOG_DIR=str(tmp_path / "ros_log"))
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    return env


def ros2(env, *args, timeout=60):
    """Run `.venv/bin/ros2 args...` to completion: the CompletedProcess (text, stderr merged)."""
    return subprocess.run([str(ROS2), *args], env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=timeout)


@contextlib.contextmanager
def running(args, env, log_path, cwd=None):
    """`ros2 args...` in a session of its own (so Ctrl-C can reach its process group)."""
    with open(log_path, "w") as log:
        proc = subprocess.Popen([str(ROS2), *args], env=env, stdout=log, cwd=cwd,
                                stderr=subprocess.STDOUT, start_new_session=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            with contextlib.suppress(AssertionError):
                ctrl_c(proc)


def ctrl_c(proc, timeout=20):
    """Ctrl-C as a terminal sends it (SIGINT to the whole process group); the exit status."""
    os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise AssertionError(f"{proc.args} still running {timeout} s after Ctrl-C") from None


def group_gone(pgid, timeout=5.0):
    """True once no process of the group `pgid` is left."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def wait_for_log(path, needles, timeout, proc):
    """True once every string of `needles` is in the file `path`; False on timeout or exit."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        text = path.read_text()
        if all(n in text for n in needles):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.2)
    return False


def plan_jump(env):
    """`ros2 service call /plan_jump ... "{height: 0.1}"`: the plan id of a successful answer."""
    call = ros2(env, *PLAN_CALL, timeout=60)
    assert call.returncode == 0 and "success=True" in call.stdout, call.stdout[-3000:]
    return re.search(r"plan_id='([^']+)'", call.stdout).group(1)


@needs_ros2
def test_package_is_found_with_no_environment(cli_env):
    listed = ros2(cli_env, "pkg", "executables", "srb_jump_planner")
    assert listed.returncode == 0, listed.stdout
    assert set(NODES) <= {line.split()[-1] for line in listed.stdout.splitlines() if line}
    prefix = ros2(cli_env, "pkg", "prefix", "srb_jump_planner")
    assert Path(prefix.stdout.strip()) == Path(sys.prefix), prefix.stdout
    name = ros2(cli_env, "pkg", "xml", "srb_jump_planner", "--tag", "name")
    assert name.stdout.strip() == "srb_jump_planner", name.stdout
    show = ros2(cli_env, "interface", "show", "srb_jump_msgs/srv/PlanJump")
    assert show.returncode == 0, show.stdout
    assert "float64 height" in show.stdout and "---" in show.stdout
    assert "JumpTrajectory trajectory" in show.stdout


@needs_ros2
def test_ros2_run_planner_node_serves_ros2_service_call_and_param_get(cli_env, tmp_path):
    log = tmp_path / "planner.log"
    with running(["run", "srb_jump_planner", "planner_node"], cli_env, log) as proc:
        assert wait_for_log(log, ["[planner_node]: ready"], 60, proc), log.read_text()
        plan_jump(cli_env)
        for _ in range(3):  # "Node not found" while discovery is still under way
            got = ros2(cli_env, "param", "get", *DISCOVERY, "/planner_node", "solver")
            if got.returncode == 0:
                break
        assert got.returncode == 0, got.stdout
        # The solver the node runs (the config's when the parameter was left empty).
        assert re.fullmatch(r"String value is: (ipopt|fatrop)", got.stdout.strip()), got.stdout
        rc = ctrl_c(proc)
    text = log.read_text()
    assert rc == 0, text
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text
    assert group_gone(proc.pid)


@pytest.mark.timing
@needs_ros2
def test_ros2_launch_plans_jumps_records_and_stops_cleanly_on_ctrl_c(cli_env, tmp_path):
    log, bag = tmp_path / "launch.log", tmp_path / "jump_bag"
    launch = ["launch", "srb_jump_planner", "jump_demo.launch.py", "record:=true", f"bag:={bag}"]
    with running(launch, cli_env, log) as proc:
        assert wait_for_log(log, ["[planner_node]: ready", "[sim_node]: ready"], 60, proc), \
            log.read_text()
        plan_id = plan_jump(cli_env)

        # The latched plan reaches sim_node, which arms it.
        for _ in range(5):
            status = ros2(cli_env, "topic", "echo", "--once", *DISCOVERY, "/sim/status",
                          "srb_jump_msgs/msg/SimStatus", timeout=30)
            if "mode: ARMED" in status.stdout and plan_id in status.stdout:
                break
        else:
            pytest.fail(f"plan {plan_id} not armed:\n{status.stdout}\n{log.read_text()}")

        # `--once` publishes as soon as N subscriptions match: sim_node's and the recorder's.
        pub = ros2(cli_env, "topic", "pub", "--once", "-w", "2", "/jump_trigger",
                   "std_msgs/msg/Empty", timeout=30)
        assert pub.returncode == 0, pub.stdout
        # Asked for after the trigger: /jump_result keeps the last results for a late echo.
        # The QoS is named: echo's own choice follows the publishers it has discovered by
        # then, and falls back to volatile when sim_node's is not among them yet.
        result = ros2(cli_env, "topic", "echo", "--once", *DISCOVERY, "--qos-durability",
                      "transient_local", "--qos-reliability", "reliable", "/jump_result",
                      "srb_jump_msgs/msg/JumpResult", timeout=30)
        assert result.returncode == 0, result.stdout
        assert f"plan_id: {plan_id}" in result.stdout, result.stdout
        assert "fell: false" in result.stdout, result.stdout

        hz = subprocess.Popen([str(ROS2), "topic", "hz", "/odom"], env=cli_env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        # It prints the average rate about once a second; stopped after the second print.
        lines, deadline = [], time.monotonic() + 20.0
        while time.monotonic() < deadline and hz.poll() is None:
            ready, _, _ = select.select([hz.stdout], [], [], 0.5)
            if ready:
                lines.append(hz.stdout.readline())
                if sum("average rate" in line for line in lines) >= 2:
                    break
        hz.send_signal(signal.SIGINT)
        rest, _ = hz.communicate(timeout=15)
        out = "".join(lines) + rest
        rates = [float(r) for r in re.findall(r"average rate: ([0-9.]+)", out)]
        # sim_node's publish_rate is 100 Hz at a real-time factor of 1 (loaded CI: lower).
        assert rates and 20.0 < rates[-1] < 150.0, out

        rc = ctrl_c(proc)
    text = log.read_text()
    assert rc == 0, text
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text
    for name in ("planner_node", "sim_node", "recorder"):
        assert re.search(rf"\[{name}-\d+\]: process has finished cleanly", text), text
    assert group_gone(proc.pid)
    # No rosbag2 in the venv: the launch file records with `srb-jump record` instead.
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap")), text
    if importlib.util.find_spec("ros2bag") is None:
        assert "with srb-jump record" in text, text
        assert re.search(r"/jump_result: [1-9]", text), text


# ------------------------------------------------------------------ without the ros2 command line
def test_setup_bash_and_the_venv_environment(cli_env):
    setup = Path(sys.prefix, "setup.bash")
    assert setup.is_file(), "tools/setup_env.sh writes .venv/setup.bash"
    script = (f"source {setup}; source {setup}; "  # twice: no entry is added twice
              "for v in PATH AMENT_PREFIX_PATH CMAKE_PREFIX_PATH ROS_DISTRO "
              "ROS_AUTOMATIC_DISCOVERY_RANGE; do echo \"$v=${!v}\"; done; "
              "command -v planner_node")
    env = {k: v for k, v in cli_env.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    out = subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 0, out.stderr
    got = dict(line.split("=", 1) for line in out.stdout.splitlines() if "=" in line)
    assert got["PATH"] == f"{BIN}:/usr/bin:/bin"
    assert got["AMENT_PREFIX_PATH"] == got["CMAKE_PREFIX_PATH"] == sys.prefix
    assert got["ROS_DISTRO"] == "jazzy"
    assert got["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert out.stdout.splitlines()[-1] == str(BIN / "planner_node")
    # A choice of the shell is kept.
    out = subprocess.run(["bash", "-c", f"source {setup}; echo $ROS_AUTOMATIC_DISCOVERY_RANGE"],
                         env=dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET"),
                         capture_output=True, text=True, timeout=30)
    assert out.stdout.strip() == "SUBNET"


def test_the_venv_python_finds_the_package_in_the_ament_index(cli_env):
    code = ("import os; from ament_index_python.packages import get_package_prefix, "
            "get_package_share_directory as share; "
            "print(os.environ['AMENT_PREFIX_PATH']); "
            "print(get_package_prefix('srb_jump_planner')); print(share('srb_jump_planner'))")
    out = subprocess.run([sys.executable, "-c", code], env=cli_env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    ament_prefix, prefix, share = out.stdout.split()
    assert Path(ament_prefix) == Path(prefix) == Path(sys.prefix)
    for name in ("package.xml", "launch/jump_demo.launch.py", "config/planner.yaml",
                 "config/sim.yaml", "config/robots/wheel_biped/robot.yaml",
                 "config/robots/quadruped/model.xml"):
        assert Path(share, name).is_file(), name
    for node in NODES:
        assert os.access(Path(prefix, "lib", "srb_jump_planner", node), os.X_OK), node


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("node", NODES)
def test_every_node_stops_on_sigint_and_sigterm_with_status_0(node, signum, cli_env, tmp_path):
    """As `ros2 run` starts it (lib/srb_jump_planner/NODE), stopped once it is up."""
    log_path = tmp_path / f"{node}.log"
    master, slave = pty.openpty()  # keyboard_teleop reads keys from a terminal
    try:
        with open(log_path, "w") as log:
            proc = subprocess.Popen([str(Path(sys.prefix, "lib", "srb_jump_planner", node))],
                                    env=cli_env, stdin=slave, stdout=log,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        try:
            assert wait_for_log(log_path, [READY[node]], 60, proc), log_path.read_text()
            proc.send_signal(signum)
            rc = proc.wait(timeout=20)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    finally:
        os.close(master)
        os.close(slave)
    text = log_path.read_text()
    assert rc == 0, text
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("command", [["call", "--height", "0.1"], ["trigger"]],
                         ids=["call", "trigger"])
def test_srb_jump_commands_stop_on_sigint_and_sigterm_with_status_0(command, signum, cli_env):
    """Stopped while they wait for a planner / simulator that is not there."""
    proc = subprocess.Popen([str(BIN / "srb-jump"), *command], env=cli_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(3.0)
        assert proc.poll() is None, proc.communicate()[0]
        proc.send_signal(signum)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out
    assert "Traceback" not in out, out


@needs_ros2
def test_a_second_launch_with_recording_gets_a_bag_of_its_own(cli_env, tmp_path):
    launch = ["launch", "srb_jump_planner", "jump_demo.launch.py", "record:=true"]
    for run in (1, 2):
        log = tmp_path / f"launch{run}.log"
        with running(launch, cli_env, log, cwd=tmp_path) as proc:
            assert wait_for_log(log, ["[sim_node]: ready", "recording"], 60, proc), \
                log.read_text()
            time.sleep(1.5)  # the bag's name has the second in it
            assert ctrl_c(proc) == 0, log.read_text()
    bags = sorted((tmp_path / "out").glob("jump_bag_*"))
    assert len(bags) == 2 and all((b / "metadata.yaml").is_file() for b in bags), bags


@needs_ros2
def test_a_recorder_that_cannot_start_stops_the_launch_with_its_reason(cli_env, tmp_path):
    (tmp_path / "taken").mkdir()
    log = tmp_path / "launch.log"
    launch = ["launch", "srb_jump_planner", "jump_demo.launch.py", "record:=true",
              f"bag:={tmp_path / 'taken'}"]
    with running(launch, cli_env, log, cwd=tmp_path) as proc:
        try:
            rc = proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail("the nodes kept running without their recorder:\n" + log.read_text())
    text = log.read_text()
    assert "exists already" in text and "shutting down launched system" in text, text
    assert group_gone(proc.pid), text
    assert rc is not None
