"""Every code block of the README runs as printed, in order, as a new user would run it.

A block runs in a fresh working folder that looks like the checkout (links to its files, an
empty `out/`), so what it writes stays there. `sh` blocks run in bash with `set -e` and job
control on, as in a terminal (a job started with `&` gets `kill -INT %1` as Ctrl-C); what a
block leaves running (a node it started with `&`) is stopped after it.
`c` blocks are saved as the file their first comment names, which a later `sh` block builds.
A block the test does not run has a comment before it that says why: `<!-- test: not run,
REASON -->`, `<!-- test: run by test/FILE ... -->` (that test runs it), or `<!-- test: needs
ros2 -->` (run when the upstream ros2 command line is in the venv, skipped otherwise).
"""

import os
import re
import subprocess
import time
from pathlib import Path

import pytest
from conftest import ROOT

RUN = ("sh", "c")
BLOCK = re.compile(r"(?:<!-- test: (?P<note>[^>]*?) -->\n)?```(?P<lang>[\w-]*)\n(?P<code>.*?)^```",
                   re.S | re.M)
BLOCK_TIMEOUT_S = 600


def readme_blocks():
    """(index, lang, note, code, first line) of every fenced block of the README."""
    text = (ROOT / "README.md").read_text()
    return [(i, m["lang"], (m["note"] or "").strip(), m["code"]) for i, m in
            enumerate(BLOCK.finditer(text))]


BLOCKS = readme_blocks()


def _id(block):
    i, lang, _note, code = block
    first = code.strip().splitlines()[0] if code.strip() else ""
    return f"{i:02d}-{lang}-{re.sub(r'[^A-Za-z0-9]+', '_', first)[:40]}"


def test_every_code_block_is_run_or_says_why():
    for i, lang, note, _code in BLOCKS:
        if lang in ("", "text"):
            continue  # a diagram or an output, not a command
        assert lang in RUN + ("python",), f"block {i}: unknown language '{lang}'"
        if note:
            assert re.match(r"(not run, \w|run by test/\w|needs ros2$)", note), \
                f"block {i}: '{note}' says neither why it is not run nor which test runs it"
            if note.startswith("run by "):
                test = note.split()[2].rstrip(",")
                assert (ROOT / test).is_file(), f"block {i}: {test} does not exist"
        else:
            assert lang in RUN, f"block {i}: a {lang} block needs a note on how it is run"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder like the checkout: links to its top-level entries, no out/."""
    folder = tmp_path_factory.mktemp("readme")
    for entry in ROOT.iterdir():
        if entry.name not in ("out", ".git", ".pytest_cache", ".ruff_cache"):
            (folder / entry.name).symlink_to(entry)
    return folder


def _env(domain):
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("MUJOCO_GL", "PYOPENGL", "PYTEST", "DISPLAY"))}
    # The user's shell: no venv on PATH until a block sources it. The interpreted NLP, as
    # every test runs (a compile takes a minute per NLP), and this test's own ROS domain.
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if ".venv" not in p)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return env


def _run_sh(code, cwd, env, log):
    proc = subprocess.Popen(["bash", "-e", "-m", "-c", code], cwd=cwd, env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        return proc.wait(timeout=BLOCK_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return "timeout"
    finally:
        # What the block left running (its jobs have process groups of their own, in the
        # session the block started): stopped as Ctrl-C would, then killed.
        for sig, wait in (("INT", 10), ("KILL", 5)):
            subprocess.run(["pkill", f"-{sig}", "-s", str(proc.pid)])
            deadline = time.monotonic() + wait
            while subprocess.run(["pgrep", "-s", str(proc.pid)],
                                 capture_output=True).returncode == 0:
                if time.monotonic() > deadline:
                    break
                time.sleep(0.1)
            else:
                break


@pytest.mark.parametrize("block", [b for b in BLOCKS if b[1] in RUN], ids=_id)
def test_readme_block_runs_as_printed(block, workdir, ros_domain_module):
    i, lang, note, code = block
    if note.startswith(("not run", "run by")):
        pytest.skip(note)
    if note == "needs ros2" and not (ROOT / ".venv" / "bin" / "ros2").exists():
        pytest.skip("the upstream ros2 command line is not in the venv "
                    "(bash ../shared/ros2cli/install.sh .venv)")
    if lang == "c":
        name = re.match(r"/\* (\S+\.c)", code)
        assert name, f"block {i}: a C block starts with a comment naming its file"
        (workdir / name[1]).parent.mkdir(parents=True, exist_ok=True)
        (workdir / name[1]).write_text(code)
        return
    log_path = workdir / f"block-{i:02d}.log"
    with open(log_path, "w") as log:
        status = _run_sh(code, workdir, _env(ros_domain_module), log)
    assert status == 0, f"block {i} ended with {status}:\n{code}\n--- output:\n" + \
        Path(log_path).read_text()[-4000:]
    assert not (workdir / "MUJOCO_LOG.TXT").exists()
