"""`srb-jump call` and `srb-jump trigger`: the ros2 CLI calls users need, from the wheels.

Clients of /plan_jump should use `plan_client_qos()`. A service's QoS governs four DDS
queues: the client's request writer and response reader (the client's profile) and the
server's request reader and response writer (the server's). With the default profile (keep
last 10) each of them drops the oldest sample once 10 are waiting: measured with 8 clients
sending 25 requests at once to a server taking 30 ms per request, 15 of 200 were answered
with default QoS on both sides, 176 with a deep server queue and default clients (requests
overwritten in the clients' writers before they were acknowledged), and a client that
spins late kept only 10 of 25 answers (its response reader). Keep-all on both sides: every
one of 4000 (8 x 500) answered. planner_node serves with keep-all; the client side is here.
"""

import math
import time

from srb_jump_apps.process import CliError


def plan_client_qos():
    """QoS for a /plan_jump client that loses no request and no answer: reliable, keep all.

    Use it as `node.create_client(PlanJump, "/plan_jump", qos_profile=plan_client_qos())`.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _server_endpoints(node, client):
    """GIDs of the DDS readers that take this service's requests (one per server)."""
    topic = f"rq{client.srv_name}Request"
    return {bytes(info.endpoint_gid)
            for info in node.get_subscriptions_info_by_topic(topic, no_mangle=True)}


def call_plan(node, client, request, timeout, executor=None, slice_s=0.05):
    """Send `request` on `client`, spinning `node`, and return the response (None: timeout).

    `executor` spins instead of the global one (a node of its own context needs its own).

    Waits for the service first. A request sent to a server that has since gone (a restarted
    planner_node: the graph still lists the old one for a moment, and the request goes to a
    reader that is gone) is never answered, so when a server appears that was not there at
    the send, the request is sent again; the first answer wins. Everything happens within
    `timeout` seconds.
    """
    import rclpy

    def spin():
        if executor is None:
            rclpy.spin_once(node, timeout_sec=slice_s)
        else:
            executor.spin_once(timeout_sec=slice_s)

    deadline = time.monotonic() + timeout
    while not client.service_is_ready():
        if time.monotonic() >= deadline:
            return None
        spin()
    futures = [client.call_async(request)]
    servers = _server_endpoints(node, client)
    try:
        while time.monotonic() < deadline:
            done = next((f for f in futures if f.done()), None)
            if done is not None:
                return done.result()
            spin()
            now = _server_endpoints(node, client)
            if now - servers and client.service_is_ready():
                futures.append(client.call_async(request))
            servers = now
        return None
    finally:
        for future in futures:
            if not future.done():
                client.remove_pending_request(future)


# The srb-jump sub-commands of this module (setup.py entry points) and their help lines.
COMMANDS = {
    "call": "call the /plan_jump service",
    "trigger": "publish one /jump_trigger",
}


def add_arguments(parser, name):
    """Arguments of `srb-jump call` / `srb-jump trigger`."""
    parser.add_argument("--timeout", type=float, default=30.0,
                        help="seconds to wait for the service / a subscriber (default 30)")
    if name == "trigger":
        parser.add_argument("--node", default="sim_node",
                            help="node that must receive the trigger (default sim_node)")
        parser.add_argument("--wait", action="store_true",
                            help="wait for the jump's /jump_result and print it; exit 1 if "
                                 "the jump failed")
    if name == "call":
        parser.add_argument("--type", dest="jump_type", default="",
                            choices=["", "vertical", "forward", "turn"],
                            help="jump type (default: inferred)")
        parser.add_argument("--height", type=float, default=0.10, help="apex rise [m]")
        parser.add_argument("--forward", type=float, default=0.0, help="forward displacement [m]")
        parser.add_argument("--lateral", type=float, default=0.0, help="lateral displacement [m]")
        parser.add_argument("--yaw", type=float, default=0.0, help="turn during the jump [rad]")
        parser.add_argument("--stand-height", type=float, default=0.0,
                            help="CoM height at start and end [m] (0: configured default)")
        parser.add_argument("--dry-run", action="store_true",
                            help="return the plan without publishing it")
        parser.add_argument("--out", help="write the returned plan as srb_jump_plan/1 JSON")


def _node(name):
    import rclpy

    rclpy.init()
    return rclpy, rclpy.create_node(name)


def call(args):
    """Call /plan_jump once and print the answer; exit 0 only on success."""
    from srb_jump_msgs.srv import PlanJump

    from srb_jump_planner import export
    from srb_jump_ros.msg_convert import msg_to_plan

    # Checked before the call: a plan that is published must not be lost to a bad path.
    outputs = export.OutputSet()
    answer = {}
    try:
        outputs.add("--out", args.out,
                    lambda p: msg_to_plan(answer["plan"]).save_json(p, indent=None))
    except export.OutputError as exc:
        raise CliError(str(exc)) from None
    rclpy, node = _node("srb_jump_call")
    try:
        client = node.create_client(PlanJump, "/plan_jump", qos_profile=plan_client_qos())
        if not client.wait_for_service(timeout_sec=args.timeout):
            raise CliError(f"service /plan_jump not available after {args.timeout} s "
                           "(is planner_node running in this ROS_DOMAIN_ID?)")
        request = PlanJump.Request(jump_type=args.jump_type, height=args.height,
                                   forward=args.forward, lateral=args.lateral, yaw=args.yaw,
                                   stand_height=args.stand_height, dry_run=args.dry_run,
                                   return_trajectory=bool(args.out))
        start = time.perf_counter()
        response = call_plan(node, client, request, args.timeout)
        if response is None:
            raise CliError(f"no answer from /plan_jump within {args.timeout} s")
        round_trip = time.perf_counter() - start
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    names = {getattr(PlanJump.Response, n): n for n in
             ("OK", "INVALID_REQUEST", "INFEASIBLE", "SOLVER_FAILED", "TIMEOUT")}
    if not response.success:
        raise CliError(f"{names.get(response.error_code, response.error_code)}: "
                       f"{response.message}")
    print(f"{response.message} (round trip {1e3 * round_trip:.1f} ms"
          f"{', dry run' if args.dry_run else ''})")
    if len(outputs):
        answer["plan"] = response.trajectory
        try:
            outputs.commit()
        except export.OutputError as exc:
            raise CliError(str(exc)) from None
        print(f"plan written to {args.out}")
    return 0


JUMP_MODES = ("PUSH", "FLIGHT", "LANDING")


def _stamp_s(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def trigger(args):
    """Publish one /jump_trigger once a subscriber is there, so it is not lost.

    With --wait, print the /jump_result of this jump: one stamped after the simulator's last
    status before the trigger (older results reach a new subscriber too: the topic keeps 10).
    """
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from srb_jump_msgs.msg import JumpResult, SimStatus
    from std_msgs.msg import Empty

    rclpy, node = _node("srb_jump_trigger")
    try:
        pub = node.create_publisher(Empty, "/jump_trigger", 10)
        statuses, results = [], []
        if args.wait:
            node.create_subscription(SimStatus, "/sim/status", statuses.append, 10)
            node.create_subscription(JumpResult, "/jump_result", results.append, QoSProfile(
                depth=10, reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL))
        deadline = time.monotonic() + args.timeout
        # A recorder may subscribe too: wait until the simulator itself is matched.
        while True:
            subs = node.get_subscriptions_info_by_topic("/jump_trigger")
            if any(s.node_name == args.node for s in subs) \
                    and pub.get_subscription_count() >= len(subs) \
                    and (statuses or not args.wait):
                break
            if time.monotonic() > deadline:
                raise CliError(f"{args.node} does not subscribe to /jump_trigger after "
                               f"{args.timeout} s (is it running in this ROS_DOMAIN_ID?)")
            rclpy.spin_once(node, timeout_sec=0.05)
        since = _stamp_s(statuses[-1].header.stamp) if statuses else 0.0
        pub.publish(Empty())
        # Give the reliable writer time to hand the sample over before the process exits.
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        print("published /jump_trigger", flush=True)
        if not args.wait:
            return 0
        end = time.monotonic() + args.timeout
        jumping = False
        while True:
            new = [r for r in results if _stamp_s(r.header.stamp) > since]
            if new:
                break
            for status in (s for s in statuses if _stamp_s(s.header.stamp) > since):
                jumping = jumping or status.mode in JUMP_MODES
                if not jumping and status.mode in (SimStatus.MODE_STANDING,
                                                   SimStatus.MODE_FALLEN):
                    raise CliError(f"{args.node} ignored the trigger: no plan was armed "
                                   f"(mode {status.mode}); plan one with srb-jump call")
            del statuses[:]
            if time.monotonic() > end:
                raise CliError(f"no /jump_result within {args.timeout} s of the trigger "
                               f"(was a plan armed? see /sim/status)")
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    r = new[0]
    print(f"jump {r.plan_id}: {'success' if r.success else 'FAILED'}, rise {r.achieved_apex:.3f} m "
          f"(planned {r.planned_apex:.3f}), landing error {100 * r.landing_error:.1f} cm, "
          f"largest pitch {math.degrees(r.max_abs_pitch):.1f} deg{', fell' if r.fell else ''}")
    return 0 if r.success else 1


def run(args):
    """Dispatch `call` or `trigger`."""
    return call(args) if args.command == "call" else trigger(args)
