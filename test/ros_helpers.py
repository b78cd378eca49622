"""Helpers for tests that run real ROS processes over DDS on loopback."""

import contextlib
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor


@contextlib.contextmanager
def ros_process(args, env, log_path):
    """Run `python args...` as a child process; stop it with SIGINT (then SIGKILL) on exit."""
    with open(log_path, "w") as log:
        proc = subprocess.Popen([sys.executable, *args], env=env, stdout=log,
                                stderr=subprocess.STDOUT)
        try:
            yield proc
        finally:
            stop_process(proc)


def stop_process(proc, timeout=10):
    """Stop a child as Ctrl-C would (so it closes its files); kill it if it does not exit."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def ros_node(name, domain):
    """An in-process rclpy node with its own context on `domain`, and an executor for it."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def spin_until(executor, predicate, timeout, proc=None):
    """Spin until `predicate()` is true; False on timeout or when `proc` died."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if proc is not None and proc.poll() is not None:
            return False
        executor.spin_once(timeout_sec=0.05)
    return predicate()


def call_service(executor, client, request, timeout, proc=None):
    """Call a service and wait for the answer; raise AssertionError on timeout."""
    if not spin_until(executor, lambda: client.service_is_ready(), timeout, proc):
        raise AssertionError(f"service {client.srv_name} not available after {timeout} s")
    future = client.call_async(request)
    if not spin_until(executor, future.done, timeout, proc):
        raise AssertionError(f"no answer from {client.srv_name} within {timeout} s")
    return future.result()
