"""fault-inject: call the fault-injection service from a shell (there is no `ros2 service call`
with the PyPI wheels).

    fault-inject ACTUATORS TYPE [--value V | --value-deg D] [--at T | --now] [--duration D] [--ns /uav1]
    fault-inject --clear ID [ID ...] | --clear all  [--ns /uav1]
    (either form also takes --key-file FILE, or --unauthenticated)

ACTUATORS: comma-separated names or groups (rc,lc,roe,rie,lie,loe, canards, elevons, ...);
TYPE: outage | loss_of_effectiveness (--value = remaining effectiveness in [0, 1)) | stuck |
hardover (--value in rad, or --value-deg). Times in s of the aircraft's clock, within [0, 1e6];
no --duration (or --duration inf): permanent. The request is checked here with the service's
own validator before it is sent. --clear all clears every injected fault (the scenario's stay).
The request is signed with the run's key (HMAC-SHA256 of its content and a counter, the wall
clock in ns): the key file is --key-file, else $PFTC_FAULT_KEY_FILE, else
log/launch/latest/fault.key (the latest launch.sh run, from the repository root); launch.sh
prints its key file. --unauthenticated sends no tag (for an injector run with
allow_unauthenticated:=true).
Exit status 0 when the service accepted, 1 when the request was refused (here, before sending,
or by the service; the reason is printed), 2 for a usage error or no service.
"""
from __future__ import annotations

import argparse
import math
import re
import sys

from admire_sim_ros.actuators import PERMANENT, FaultSpecError, validate_fault
from admire_sim_ros.fault_auth import (
    ENV_KEY_FILE,
    LATEST_KEY,
    sign_request,
)
from admire_sim_ros.voting import lane_type, validate_lane_fault
from fault_injector_ros.registry import MAX_ID

#: validator field -> this command's option
OPTIONS = {'start': '--at', 'duration': '--duration', 'value': '--value'}


def parse_clear(parser, values):
    """--clear arguments: ['all'] or fault ids (whole numbers 1 ... 2^32 - 1)."""
    if values == ['all']:
        return [], True
    if 'all' in values:
        parser.error("--clear: 'all' alone, or fault ids; got " + ' '.join(values))
    ids = []
    for v in values:
        try:
            i = int(v)
        except ValueError:
            i = None
        if i is None or not 1 <= i <= MAX_ID:
            parser.error(f'--clear: {v!r} is not a fault id (a whole number from 1 to {MAX_ID}) '
                         f"or 'all'")
        ids.append(i)
    return ids, False


def build_parser() -> argparse.ArgumentParser:
    """The command's arguments (the module's doc)."""
    parser = argparse.ArgumentParser(prog='fault-inject', description=__doc__.splitlines()[0])
    # argparse takes '-1e1' for an option (its test of a negative number has no exponent):
    # '--value-deg -1e1' would fail with 'expected one argument'
    parser._negative_number_matcher = re.compile(r'^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$')
    parser.add_argument('actuators', nargs='?', help='e.g. elevons or rc,lc')
    parser.add_argument('type', nargs='?', help='outage | loss_of_effectiveness | stuck | hardover; '
                        'a lane\'s command (launch.sh --lanes): lane<1-3>:<biased | stuck | '
                        'scaled | erratic | silent> (--value: rad added, factor, or standard '
                        'deviation rad)')
    parser.add_argument('--value', type=float, default=0.0)
    parser.add_argument('--value-deg', type=float, help='hardover deflection in degrees')
    when = parser.add_mutually_exclusive_group()
    when.add_argument('--at', type=float, help='start time, s')
    when.add_argument('--now', action='store_true', help='start at the next control period (default)')
    parser.add_argument('--duration', type=float, default=PERMANENT,
                        help='s; omit (or inf) for a permanent fault')
    parser.add_argument('--clear', nargs='+', metavar='ID',
                        help="clear these fault ids, or 'all' injected faults")
    parser.add_argument('--ns', default='', help='namespace of the graph, e.g. /uav1')
    parser.add_argument('--timeout', type=float, default=10.0, help='wait for the service, s')
    auth = parser.add_mutually_exclusive_group()
    auth.add_argument('--key-file', help=f'the run\'s key (default: ${ENV_KEY_FILE}, else '
                      f'{LATEST_KEY})')
    auth.add_argument('--unauthenticated', action='store_true',
                      help='send no tag (an injector with allow_unauthenticated:=true)')
    return parser


def check_usage(parser, args):
    """The arguments' combination, --timeout and --ns: a usage error (parser.error, exit 2)
    naming what is wrong."""
    if args.clear is None and (not args.actuators or not args.type):
        parser.error('give ACTUATORS TYPE, or --clear ID ... | --clear all')
    if args.clear is not None and (args.actuators or args.type):
        parser.error('give ACTUATORS TYPE or --clear, not both')
    if not (math.isfinite(args.timeout) and 0 < args.timeout <= 3600):
        parser.error('--timeout: a number of seconds in (0, 3600]')
    if args.ns:
        from rclpy.exceptions import InvalidNamespaceException
        from rclpy.validate_namespace import validate_namespace
        try:
            validate_namespace(args.ns if args.ns.startswith('/') else '/' + args.ns)
        except InvalidNamespaceException as exc:
            parser.error(f'--ns: {str(exc).splitlines()[0][:200]}')


def inject_fields(args) -> dict:
    """The fields of the InjectFault request the arguments ask for, checked with the service's
    own checks that need no graph (its clock and its limit it has): FaultSpecError naming the
    validator's field."""
    value = math.radians(args.value_deg) if args.value_deg is not None else args.value
    start = 0.0 if args.at is None else args.at
    if lane_type(args.type) is not None:      # a lane's command: 'lane2:biased'
        validate_lane_fault(args.actuators.split(','), args.type, start, args.duration, value)
    else:
        validate_fault(args.actuators.split(','), args.type, start, args.duration, value,
                       limit=None)
    return dict(actuators=args.actuators.split(','), type=args.type, value=value,
                start_now=args.at is None, start_time=start, duration=args.duration)


def main(argv=None) -> int:
    """fault-inject (the module's doc): the exit status. As the program (argv None) it first
    yields the CPU to a flight's loop (admire_sim_ros.priority)."""
    if argv is None:
        from admire_sim_ros.priority import yield_to_the_loop
        yield_to_the_loop()
    parser = build_parser()
    args = parser.parse_args(argv)
    check_usage(parser, args)
    if args.clear is not None:
        ids, clear_all = parse_clear(parser, args.clear)
        fields = {'fault_ids': ids, 'all': clear_all}
    else:
        try:
            fields = inject_fields(args)
        except FaultSpecError as exc:
            print(f'refused (not sent): {exc.renamed(OPTIONS)}', file=sys.stderr)
            return 1
    from admire_sim_ros.ros.graph.command import send_signed
    return send_signed('fault-inject', args, lambda key: call_service(args.ns, args.timeout,
                                                                      fields, key),
                       'the service answered (whether the request was taken, the '
                       'injector\'s audit log says)')


def call_service(ns: str, timeout: float, fields: dict, key) -> int:
    """Send the request - ClearFaults with `fields` holding fault_ids, else InjectFault - to
    the service of namespace `ns`, signed with `key` (None: untagged), waiting up to `timeout`
    s for the service and as long for its answer; print the answer. The exit status: 0
    accepted, 1 refused, 2 no service or no answer."""
    import rclpy

    from admire_sim_ros.ros.graph.command import init_rclpy
    from pftc_interfaces.srv import ClearFaults, InjectFault
    init_rclpy()
    node = rclpy.create_node('fault_inject_cli', namespace=ns or None)
    try:
        service, name = ((ClearFaults, 'clear_faults') if 'fault_ids' in fields else
                         (InjectFault, 'inject_fault'))
        client = node.create_client(service, name)
        request = service.Request(**fields)
        if not client.wait_for_service(timeout_sec=timeout):
            print(f'fault-inject: no service {node.resolve_service_name(client.srv_name)} after '
                  f'{timeout} s', file=sys.stderr)
            return 2
        if key is not None:
            sign_request(key, node.resolve_service_name(client.srv_name), request)
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if not future.done():
            print('fault-inject: no answer', file=sys.stderr)
            return 2
        r = future.result()
        extra = f' ids {list(r.fault_ids)}' if hasattr(r, 'fault_ids') and r.success else ''
        print(f'{"accepted" if r.success else "refused"}: {r.message}{extra}')
        return 0 if r.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
