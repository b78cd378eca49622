"""The life cycle every node of this package shares: init, build, run until Ctrl-C, clean up."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor


def run_node(name, make_node, run=None, args=None):
    """Run the node `make_node()` returns; 0 on a clean stop, 1 if it could not be built.

    run(node, executor) drives it (default: spin the executor). A node with a close() method
    has it called before it is destroyed, however the run ends.
    """
    rclpy.init(args=args)
    try:
        node = make_node()
    except Exception as exc:  # noqa: BLE001 - a bad configuration is one line, not a traceback
        print(f"{name}: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if run is None:
            executor.spin()
        else:
            run(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if hasattr(node, "close"):
            node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
