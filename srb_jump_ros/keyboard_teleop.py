"""Keyboard teleop: space jumps, up/down change the stand height, r resets the sim, q quits.

Publishes std_msgs/Empty on /jump_trigger and std_msgs/Float64 on /stand_height (the current
value +/- `step`, starting from the `stand_height` parameter, clamped to the robot's range),
and calls std_srvs/Trigger /sim/reset. Parameters: `robot` (config/robots/<robot>.yaml,
default wheel_biped), `stand_height` [m] (default: the robot's), `step` [m] (default 0.01).

The terminal is put in cbreak mode (keys without Enter, no echo; Ctrl-C still interrupts) and
restored on every exit. Standard input that is not a terminal (a pipe) is read as is.
"""

import contextlib
import os
import select
import sys

HELP = "space: jump   up/down: stand height +/- step   r: reset sim   q: quit"

# Key (as `parse_keys` names it) -> action.
KEYMAP = {" ": "jump", "UP": "up", "DOWN": "down", "r": "reset", "R": "reset",
          "q": "quit", "Q": "quit", "\x03": "quit", "\x04": "quit"}

_ESCAPES = {"\x1b[A": "UP", "\x1b[B": "DOWN", "\x1b[C": "RIGHT", "\x1b[D": "LEFT",
            "\x1bOA": "UP", "\x1bOB": "DOWN", "\x1bOC": "RIGHT", "\x1bOD": "LEFT"}


def parse_keys(text):
    """Split terminal input into keys: (keys, rest).

    Arrow keys (CSI and SS3 sequences) become 'UP', 'DOWN', 'LEFT', 'RIGHT'; other characters
    stay themselves. `rest` is an escape sequence cut off at the end of `text`, to be prefixed
    to the next read.
    """
    keys, i = [], 0
    while i < len(text):
        if text[i] != "\x1b":
            keys.append(text[i])
            i += 1
            continue
        seq = text[i:i + 3]
        if seq in _ESCAPES:
            keys.append(_ESCAPES[seq])
            i += 3
        elif len(seq) < 3 and all(c in "\x1b[O" for c in seq):
            return keys, text[i:]
        else:
            # Another escape sequence (e.g. F-keys): skip ESC [ digits ~ / a lone ESC.
            j = i + 1
            if j < len(text) and text[j] in "[O":
                j += 1
                while j < len(text) and not text[j].isalpha() and text[j] != "~":
                    j += 1
                j += 1
            keys.append("ESC")
            i = j
    return keys, ""


class StandHeight:
    """The commanded stand height: starts at `value`, moves by `step`, stays in [lo, hi]."""

    def __init__(self, value, lo, hi, step=0.01):
        """Check the range and clamp the start value into it."""
        if not lo < hi:
            raise ValueError(f"stand_height range: min {lo} must be < max {hi}")
        if not step > 0:
            raise ValueError(f"step: must be > 0 m, got {step}")
        self.lo, self.hi, self.step = float(lo), float(hi), float(step)
        self.value = self._clamp(float(value))

    def _clamp(self, value):
        return round(min(max(value, self.lo), self.hi), 6)

    def change(self, direction):
        """Move up (+1) or down (-1) by one step; return the new value."""
        self.value = self._clamp(self.value + direction * self.step)
        return self.value


def actions(keys):
    """Actions of a list of keys, unknown keys dropped."""
    return [KEYMAP[k] for k in keys if k in KEYMAP]


@contextlib.contextmanager
def cbreak(fd):
    """Put the terminal `fd` in cbreak mode (no echo, no line buffering); restore on exit."""
    import termios
    import tty

    if not os.isatty(fd):
        yield
        return
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


class Teleop:
    """The ROS side: publishers, the reset client, and what each action does."""

    def __init__(self, node):
        """Create the publishers and client on `node` and read its parameters."""
        from std_msgs.msg import Empty, Float64
        from std_srvs.srv import Trigger

        from srb_jump_planner.robot import load_robot

        self.node = node
        robot = load_robot(node.declare_parameter("robot", "wheel_biped").value)
        rng = robot.stand_height
        start = node.declare_parameter("stand_height", rng.default).value
        step = node.declare_parameter("step", 0.01).value
        if not rng.min <= start <= rng.max:
            node.get_logger().warning(f"stand_height {start} m outside [{rng.min}, {rng.max}] "
                                      f"m of {robot.name}; clamped")
        self.height = StandHeight(start, rng.min, rng.max, step)
        self._empty, self._float, self._trigger = Empty, Float64, Trigger
        self.trigger_pub = node.create_publisher(Empty, "/jump_trigger", 10)
        self.height_pub = node.create_publisher(Float64, "/stand_height", 10)
        self.reset_client = node.create_client(Trigger, "/sim/reset")

    def say(self, text):
        """One status line for the user."""
        print(text, flush=True)

    def do(self, action):
        """Perform one action; False when it was 'quit'."""
        if action == "quit":
            return False
        if action == "jump":
            self.trigger_pub.publish(self._empty())
            n = self.trigger_pub.get_subscription_count()
            self.say("jump trigger sent" + ("" if n else " (warning: nobody subscribes to "
                                                          "/jump_trigger)"))
        elif action in ("up", "down"):
            value = self.height.change(+1 if action == "up" else -1)
            self.height_pub.publish(self._float(data=value))
            self.say(f"stand height {value:.3f} m (range {self.height.lo:.2f}.."
                     f"{self.height.hi:.2f})")
        elif action == "reset":
            if not self.reset_client.service_is_ready():
                self.say("reset: /sim/reset is not available")
            else:
                future = self.reset_client.call_async(self._trigger.Request())
                future.add_done_callback(self._reset_done)
                self.say("reset requested")
        return True

    def _reset_done(self, future):
        res = future.result()
        if res is None:
            self.say("reset: no answer from /sim/reset")
        else:
            self.say(f"reset: {'ok' if res.success else 'FAILED'} {res.message}".rstrip())


def run(teleop, executor, fd):
    """Read keys from `fd` and act on them until 'q', end of input or shutdown."""
    pending = ""
    with cbreak(fd):
        teleop.say(HELP)
        while executor.context.ok():
            # Wait on ROS, not on the keys: requests that keep coming (from anyone in the
            # domain) are served back to back, not one per 50 ms poll; keys are read after each.
            executor.spin_once(timeout_sec=0.05)
            ready, _, _ = select.select([fd], [], [], 0.0)
            if ready:
                data = os.read(fd, 64)
                if not data:
                    teleop.say("end of input: keyboard_teleop reads keys from a terminal")
                    break
                keys, pending = parse_keys(pending + data.decode("utf-8", "ignore"))
                if not all(teleop.do(a) for a in actions(keys)):
                    break
    # Let the last messages and the reset answer go out before the node goes away.
    for _ in range(10):
        if executor.context.ok():
            executor.spin_once(timeout_sec=0.02)


def main(args=None):
    """Entry point (`ros2 run srb_jump_planner keyboard_teleop`); SIGINT/SIGTERM: exit 0."""
    import rclpy

    from srb_jump_planner.errors import ConfigError
    from srb_jump_ros.node_main import run_node

    def drive(node, executor):
        try:
            run(Teleop(node), executor, sys.stdin.fileno())
        except ConfigError as exc:
            print(f"keyboard_teleop: error: {exc}", file=sys.stderr)
            return 2
        return 0

    return run_node("keyboard_teleop", lambda: rclpy.create_node("keyboard_teleop"), run=drive,
                    args=args)


if __name__ == "__main__":
    sys.exit(main())
