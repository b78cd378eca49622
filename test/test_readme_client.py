"""The README's Python client, run as printed, and a client that outlives planner_node restarts."""

import re
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT
from ros_helpers import ros_node, ros_process
from srb_jump_msgs.srv import PlanJump

from srb_jump_ros.ros_cli import call_plan, plan_client_qos

NODE = ["-m", "srb_jump_ros.planner_node"]


def readme_client():
    """The README's ```python block that calls call_plan, exactly as printed."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    found = [b for b in blocks if "call_plan(" in b]
    assert len(found) == 1, "the README has one Python client example"
    return found[0]


def test_the_readme_client_gets_an_answer_as_printed(ros_env, tmp_path):
    snippet = tmp_path / "client.py"
    snippet.write_text(readme_client())
    with ros_process(NODE, ros_env, tmp_path / "planner_node.log"):
        # Started together with the node: the client waits for the service itself.
        out = subprocess.run([sys.executable, str(snippet)], env=ros_env, capture_output=True,
                             text=True, timeout=90)
    assert out.returncode == 0, out.stderr
    assert "no answer" not in out.stdout
    assert re.search(r"rise 10\.0 cm", out.stdout), out.stdout


@pytest.mark.parametrize("stop", [signal.SIGKILL, signal.SIGINT], ids=["kill-9", "ctrl-c"])
def test_a_long_lived_client_gets_its_first_answer_after_a_restart(ros_env, ros_domain, tmp_path,
                                                                    stop):
    request = PlanJump.Request(height=0.10, dry_run=True)
    with ros_node("long_lived_client", ros_domain) as (node, executor):
        client = node.create_client(PlanJump, "/plan_jump", qos_profile=plan_client_qos())
        with ros_process(NODE, ros_env, tmp_path / "first.log") as proc:
            first = call_plan(node, client, request, 60.0, executor=executor)
            assert first is not None and first.success, "the first server answers"
            proc.send_signal(stop)
            proc.wait(timeout=20)
        with ros_process(NODE, ros_env, tmp_path / "second.log"):
            # Sent at once: the graph still lists the server that is gone.
            start = time.monotonic()
            answer = call_plan(node, client, request, 30.0, executor=executor)
            waited = time.monotonic() - start
    assert answer is not None, f"no answer within 30 s\n{(tmp_path / 'second.log').read_text()}"
    assert answer.success, answer.message
    assert waited < 30.0
