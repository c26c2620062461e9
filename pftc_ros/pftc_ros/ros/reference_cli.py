"""pftc-reference: send the controller an operator's reference (reference_source:=topic).

    pftc-reference --alpha-deg 2 --beta-deg -0.5 [--ns /uav1] [--timeout S]
    pftc-reference --alpha 0.0349 --beta -0.0087                         (rad)
    (either form also takes --key-file FILE, or --unauthenticated)

alpha and beta are the reference from trim, both given (each --X in rad or --X-deg in deg),
finite and within +-20 deg (0.349 rad), the controller's range (pftc_ros.reference); the
command refuses any other before sending. It sends one pftc_interfaces/ReferenceCommand on
`reference_command` in the aircraft's namespace, stamped with this machine's wall clock and
tagged with the run's key (admire_sim_ros.flight_tags, the period the stamp in ns: the
controller takes each command once, and only one newer than the last it took). The key file
is --key-file, else $PFTC_FAULT_KEY_FILE, else log/launch/latest/fault.key, as for
fault-inject. It waits (at most --timeout s) for the controller's subscription, sends, and
waits until every subscriber has acknowledged the message; whether the controller took it,
its log says ('reference_command taken' or the refusal).
Exit status 0 when delivered, 1 when the reference is refused here (not sent), 2 for a usage
error, a key that cannot be used, or no controller listening.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from admire_sim_ros.fault_auth import ENV_KEY_FILE, LATEST_KEY
from pftc_ros.reference import check_reference

TOPIC = 'reference_command'


def reference_bytes(alpha: float, beta: float, stamp_ns: int, key: bytes | None,
                    topic: str) -> bytes:
    """A ReferenceCommand (rad from trim), stamped `stamp_ns` (ns since the Unix epoch) and
    serialised, its tag made with the run's `key` for the fully qualified `topic`, the period
    the stamp in ns (None: untagged, for a controller with allow_unauthenticated)."""
    from rclpy.serialization import serialize_message

    from admire_sim_ros.flight_tags import TopicTagger
    from pftc_interfaces.msg import ReferenceCommand
    msg = ReferenceCommand(alpha=float(alpha), beta=float(beta))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    raw = serialize_message(msg)
    return raw if key is None else TopicTagger(key, topic).seal_cdr(int(stamp_ns), raw)


def parse(argv) -> argparse.Namespace:
    """The command line, checked (argparse's exit status 2 and message for a usage error)."""
    parser = argparse.ArgumentParser(prog='pftc-reference', description=__doc__.splitlines()[0])
    for name in ('alpha', 'beta'):
        given = parser.add_mutually_exclusive_group(required=True)
        given.add_argument(f'--{name}', type=float, metavar='RAD', help=f'{name} from trim, rad')
        given.add_argument(f'--{name}-deg', type=float, metavar='DEG',
                           help=f'{name} from trim, deg')
    parser.add_argument('--ns', default='', help='namespace of the graph, e.g. /uav1')
    parser.add_argument('--timeout', type=float, default=10.0,
                        help='s to wait for the controller, and again for its acknowledgement')
    auth = parser.add_mutually_exclusive_group()
    auth.add_argument('--key-file', help=f'the run\'s key (default: ${ENV_KEY_FILE}, else '
                      f'{LATEST_KEY})')
    auth.add_argument('--unauthenticated', action='store_true',
                      help='send no tag (a controller with allow_unauthenticated:=true)')
    args = parser.parse_args(argv)
    if not (math.isfinite(args.timeout) and 0 < args.timeout <= 3600):
        parser.error('--timeout: a number of seconds in (0, 3600]')
    if args.ns:
        from rclpy.exceptions import InvalidNamespaceException
        from rclpy.validate_namespace import validate_namespace
        try:
            validate_namespace(args.ns if args.ns.startswith('/') else '/' + args.ns)
        except InvalidNamespaceException as exc:
            parser.error(f'--ns: {str(exc).splitlines()[0][:200]}')
    return args


def send(value, key: bytes | None, ns: str, timeout: float) -> int:
    """Publish the reference `value` ([alpha, beta], rad from trim) once the controller
    listens; 0 when every subscriber acknowledged it, 2 when none listens or acknowledges."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from admire_sim_ros.ros.graph.command import init_rclpy
    from admire_sim_ros.ros.graph.topics import PeersReady
    from pftc_interfaces.msg import ReferenceCommand
    init_rclpy()
    node = rclpy.create_node('pftc_reference_cli', namespace=ns or None)
    try:
        pub = node.create_publisher(ReferenceCommand, TOPIC, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE))
        ready, t0 = PeersReady(pub, 1), time.monotonic()
        while not ready() and time.monotonic() - t0 < timeout:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not ready():
            print(f'pftc-reference: nobody subscribes to {pub.topic_name} after {timeout:g} s '
                  f'(a controller with reference_source:=topic, in this ROS_DOMAIN_ID and '
                  f'namespace?)', file=sys.stderr)
            return 2
        pub.publish(reference_bytes(value[0], value[1], time.time_ns(), key, pub.topic_name))
        if not pub.wait_for_all_acked(Duration(seconds=timeout)):
            print(f'pftc-reference: sent, but not acknowledged within {timeout:g} s',
                  file=sys.stderr)
            return 2
        print(f'delivered to {pub.topic_name} ({pub.get_subscription_count()} subscriber(s)): '
              f'alpha {math.degrees(value[0]):g} deg, beta {math.degrees(value[1]):g} deg from '
              f'trim' + ('' if key is not None else ', untagged'))
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    """pftc-reference (the module's docstring); its exit status. As the program (argv None)
    it first yields the CPU to a flight's loop (admire_sim_ros.priority)."""
    if argv is None:
        from admire_sim_ros.priority import yield_to_the_loop
        yield_to_the_loop()
    args = parse(argv)
    alpha = math.radians(args.alpha_deg) if args.alpha_deg is not None else args.alpha
    beta = math.radians(args.beta_deg) if args.beta_deg is not None else args.beta
    try:
        value = check_reference(alpha, beta)
    except ValueError as exc:
        print(f'refused (not sent): {exc}', file=sys.stderr)
        return 1
    from admire_sim_ros.ros.graph.command import send_signed
    return send_signed('pftc-reference', args, lambda key: send(value, key, args.ns,
                                                                args.timeout),
                       'the delivery was confirmed (the controller\'s log says whether it '
                       'took a reference)')


if __name__ == '__main__':
    sys.exit(main())
