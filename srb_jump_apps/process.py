"""What every srb-jump command and node shares as a process: errors, signals, GL back end.

A CliError is printed without a traceback (exit status 2). SIGINT (Ctrl-C) and SIGTERM raise
StopRequested in the main thread within `stop_on_signals`; see srb_jump_ros/node_main.py for
why signals within a second of the first are ignored (launch forwards Ctrl-C once more).
"""

import contextlib
import os
import signal
import time


class CliError(Exception):
    """A user-facing error: printed without a traceback, exit code 2."""


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
ECHO_WINDOW_S = 1.0  # signals this soon after the first are the same Ctrl-C, forwarded


class StopRequested(KeyboardInterrupt):
    """Raised in the main thread by SIGINT or SIGTERM.

    A KeyboardInterrupt, so code that ends on Ctrl-C ends on SIGTERM the same way.
    """

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def stop_on_signals(signals=STOP_SIGNALS):
    """Within the block SIGINT and SIGTERM raise StopRequested (echoes of the first ignored).

    Yields the list of signal numbers received so far. Outside the main thread (where Python
    cannot install handlers) it changes nothing. The previous handlers are restored on exit.
    """
    received = []
    first = []

    def handler(signum, frame):
        received.append(signum)
        now = time.monotonic()
        if not first:
            first.append(now)
        elif now - first[0] < ECHO_WINDOW_S:
            return
        raise StopRequested(signum)

    previous = {}
    try:
        for sig in signals:
            previous[sig] = signal.signal(sig, handler)
    except ValueError:  # not the main thread
        pass
    try:
        yield received
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def choose_gl_backend(environ=None, renders=True):
    """Set MUJOCO_GL before MuJoCo is imported, unless the user chose a back end.

    MuJoCo picks its OpenGL back end once, when it is imported, and its default (GLFW) needs a
    display: offscreen videos on a headless machine need EGL (or OSMesa) chosen before that
    import. So every command and node calls this first. With a display GLFW stays, since it
    serves the interactive viewer and offscreen rendering both. A process that never renders
    (renders=False: the planner) gets "disable", which skips loading OpenGL (about 0.1 s of
    its start-up).
    """
    environ = os.environ if environ is None else environ
    if "MUJOCO_GL" in environ:
        return
    if not renders:
        environ["MUJOCO_GL"] = "disable"
    elif not (environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")):
        environ["MUJOCO_GL"] = "egl"
