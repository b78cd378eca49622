"""The life cycle every node of this package shares: init, build, run until stopped, clean up.

A node stops on SIGINT (Ctrl-C) or SIGTERM with exit status 0 and no traceback, also under
`ros2 launch`. There Ctrl-C in a terminal reaches launch and its nodes, launch forwards SIGINT
once more, and it sends SIGTERM when a node has not ended 5 s later. So: the first signal stops
the node wherever it is (importing, building the NLP, serving a request, stepping the
simulation); signals in the second after it are echoes of the same Ctrl-C and are ignored so that
clean-up (closing a video, destroying the node) finishes; a signal after that stops whatever
clean-up step is running and the rest goes on.

rclpy's own handlers are not installed (`SignalHandlerOptions.NO`): they shut the context down
from another thread, which races with the node's own loop (a publish after that shutdown raises),
and they end in Python's SIGINT handler anyway. Without them a signal does not wake a blocking
wait, so the default run spins in short slices and a custom run must wait in short slices too
(`executor.spin_once(timeout_sec=...)`, as sim_node's loop does).

The executor is guard.GuardedExecutor: a sample, request or callback that fails is refused
(logged once per cause and counted in the node's `refusals`, when it has one) and the node goes
on: a bad sample, even one latched on a topic, cannot end it or make it deaf.
"""

import gc
import importlib
import sys

from srb_jump_apps.process import choose_gl_backend, stop_on_signals

# rclpy is imported when a node starts, not with this module: the console scripts below install
# the handlers first, so a Ctrl-C while the slow imports run is a clean stop too.

SPIN_SLICE_S = 0.1   # longest the default run takes to notice a stop


def run_node(name, make_node, run=None, args=None):
    """Run the node `make_node()` returns; 0 on a clean stop (signals included), 1 on a bad build.

    run(node, executor) drives it (default: spin the executor); an int it returns is the exit
    status. A node with a close() method has it called before it is destroyed, however the run
    ends. The executor counts refusals in the node's `refusals` (a guard.Refusals) if it has
    one, else in its own.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from srb_jump_ros.guard import GuardedExecutor, Refusals

    status = 0
    with stop_on_signals() as received:
        node = executor = None
        try:
            try:
                rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
                try:
                    node = make_node()
                except Exception as exc:  # noqa: BLE001 - a bad configuration is one line
                    if not received:  # (a stop while building may surface as any error)
                        print(f"{name}: error: {exc}", file=sys.stderr)
                        status = 1
                else:
                    # The start-up's objects (MuJoCo, numba, CasADi, about 150 000) out of the
                    # collector: a full collection over them pauses the process for about
                    # 110 ms, which sim_node's pacer counts as a stall and drops.
                    gc.freeze()
                    refusals = getattr(node, "refusals", None)
                    executor = GuardedExecutor(refusals if refusals is not None
                                               else Refusals(node.get_logger()))
                    executor.add_node(node)
                    if run is None:
                        # Serve callbacks until stopped. A signal during a solve may be
                        # swallowed by the solver (casadi prints "KeyboardInterrupt" and goes
                        # on): `received` still ends the loop.
                        while executor.context.ok() and not received:
                            executor.spin_once(timeout_sec=SPIN_SLICE_S)
                    else:
                        status = run(node, executor) or 0
            finally:
                _clean_up(name, node, executor, received)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception:
            if not received:
                raise
            # Stopping: an error on the way out (say, from an interrupted call) is no news.
    return status


def _clean_up(name, node, executor, received):
    """close(), destroy and shut down; each step runs even if a signal cut the one before."""
    import rclpy

    steps = []
    if node is not None and hasattr(node, "close"):
        steps.append(node.close)
    if executor is not None:
        steps.append(executor.shutdown)
    if node is not None:
        steps.append(node.destroy_node)
    steps.append(rclpy.try_shutdown)
    for step in steps:
        try:
            step()
        except KeyboardInterrupt:
            pass
        except Exception as exc:  # noqa: BLE001 - report and go on cleaning up
            if not received:
                raise
            print(f"{name}: while stopping: {exc}", file=sys.stderr)


# ------------------------------------------------------------------ console scripts (setup.py)
def _entry(module, renders=True):
    """Import `module` and run its main() with SIGINT/SIGTERM already a clean stop."""
    choose_gl_backend(renders=renders)   # before anything imports MuJoCo
    with stop_on_signals() as received:
        try:
            return importlib.import_module(module).main()
        except KeyboardInterrupt:  # stopped before the node's own handling began
            return 0
        except Exception:
            if not received:
                raise
            # A stop in the middle of an extension module's import is re-raised as an
            # ImportError ("initialization failed") caused by the KeyboardInterrupt.
            return 0


def planner_node():
    """`ros2 run srb_jump_planner planner_node`."""
    return _entry("srb_jump_ros.planner_node", renders=False)


def sim_node():
    """`ros2 run srb_jump_planner sim_node`."""
    return _entry("srb_jump_ros.sim_node")


def keyboard_teleop():
    """`ros2 run srb_jump_planner keyboard_teleop` (its rclpy handlers end in these)."""
    return _entry("srb_jump_ros.keyboard_teleop")


def foxglove_server():
    """`ros2 run srb_jump_planner foxglove_server`."""
    return _entry("srb_jump_ros.foxglove_server")
