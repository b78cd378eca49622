"""keyboard_teleop: key parsing and stand-height logic, then real keys through a pty."""

import os
import pty
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest
from ros_helpers import ros_node, spin_until, stop_process

from srb_jump_ros.keyboard_teleop import StandHeight, actions, parse_keys

ROOT = Path(__file__).resolve().parents[1]


def test_parse_keys_arrows_and_plain_keys():
    keys, rest = parse_keys(" \x1b[Ar\x1b[B\x1bOAq")
    assert keys == [" ", "UP", "r", "DOWN", "UP", "q"] and rest == ""
    assert actions(keys) == ["jump", "up", "reset", "down", "up", "quit"]


def test_parse_keys_keeps_a_cut_off_escape_for_the_next_read():
    keys, rest = parse_keys(" \x1b[")
    assert keys == [" "] and rest == "\x1b["
    keys, rest = parse_keys(rest + "A")
    assert keys == ["UP"] and rest == ""


def test_parse_keys_skips_other_escape_sequences():
    keys, _ = parse_keys("\x1b[15~ x")
    assert keys == ["ESC", " ", "x"]
    assert actions(keys) == ["jump"]


def test_stand_height_steps_and_clamps_to_robot_range():
    h = StandHeight(0.18, 0.15, 0.24)
    assert [h.change(+1) for _ in range(8)] == [0.19, 0.2, 0.21, 0.22, 0.23, 0.24, 0.24, 0.24]
    assert [h.change(-1) for _ in range(10)][-1] == 0.15
    assert StandHeight(0.30, 0.15, 0.24).value == 0.24
    with pytest.raises(ValueError, match="step"):
        StandHeight(0.18, 0.15, 0.24, step=0.0)
    with pytest.raises(ValueError, match="min"):
        StandHeight(0.18, 0.24, 0.15)


def _wait_log(path, text, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return True
        time.sleep(0.05)
    return False


def test_keys_through_a_terminal_reach_another_process(ros_env, ros_domain, tmp_path):
    from std_msgs.msg import Empty, Float64
    from std_srvs.srv import Trigger

    master, slave = pty.openpty()
    log_path = tmp_path / "teleop.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen([sys.executable, "-m", "srb_jump_ros.keyboard_teleop"],
                                stdin=slave, stdout=log, stderr=subprocess.STDOUT,
                                env=ros_env, cwd=ROOT)
    try:
        with ros_node("teleop_peer", ros_domain) as (node, executor):
            triggers, heights, resets = [], [], []
            node.create_subscription(Empty, "/jump_trigger", triggers.append, 10)
            node.create_subscription(Float64, "/stand_height",
                                     lambda m: heights.append(m.data), 10)

            def reset(request, response):
                resets.append(request)
                response.success, response.message = True, "reset done"
                return response

            node.create_service(Trigger, "/sim/reset", reset)

            def both_ways():
                return (node.count_publishers("/jump_trigger") >= 1
                        and node.count_publishers("/stand_height") >= 1)

            assert spin_until(executor, both_ways, 30, proc), log_path.read_text()
            assert _wait_log(log_path, "space: jump", 10), log_path.read_text()
            spin_until(executor, lambda: False, 1.5)
            # While running, the teleop's terminal has no echo and no line buffering.
            mode = termios.tcgetattr(slave)[3]
            assert not mode & termios.ECHO and not mode & termios.ICANON

            os.write(master, b"\x1b[A")
            assert spin_until(executor, lambda: heights, 10, proc), log_path.read_text()
            assert heights == [0.19]

            os.write(master, b" ")
            assert spin_until(executor, lambda: triggers, 10, proc), log_path.read_text()
            spin_until(executor, lambda: len(triggers) > 1, 1.0)
            assert len(triggers) == 1

            os.write(master, b"\x1b[B\x1b[B")
            assert spin_until(executor, lambda: len(heights) == 3, 10, proc)
            assert heights == [0.19, 0.18, 0.17]

            for _ in range(5):  # the teleop may need a moment to discover the service
                os.write(master, b"r")
                if spin_until(executor, lambda: resets, 2.0, proc):
                    break
            assert len(resets) == 1, log_path.read_text()
            assert _wait_log(log_path, "reset: ok reset done", 10), log_path.read_text()

            os.write(master, b"q")
            assert proc.wait(timeout=15) == 0, log_path.read_text()
        mode = termios.tcgetattr(slave)[3]
        assert mode & termios.ECHO and mode & termios.ICANON, "terminal not restored"
        text = log_path.read_text()
        assert "jump trigger sent" in text and "stand height 0.170 m" in text
    finally:
        stop_process(proc)
        os.close(master)
        os.close(slave)
