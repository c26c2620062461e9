"""fault-inject: call the fault-injection service from a shell (there is no `ros2 service call`
with the PyPI wheels).

    fault-inject ACTUATORS TYPE [--value V] [--at T | --now] [--duration D] [--ns /uav1]
    fault-inject --clear [ID ...] [--ns /uav1]

ACTUATORS: comma-separated names or groups (rc,lc,roe,rie,lie,loe, canards, elevons, ...);
TYPE: outage | loss_of_effectiveness (--value = remaining effectiveness in [0, 1)) | stuck |
hardover (--value in rad, or --value-deg). Times in s of the graph's clock. Exit status 0 when
the service accepted, 1 when it refused (its reason is printed), 2 when it could not be reached.
"""
from __future__ import annotations

import argparse
import math
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='fault-inject', description=__doc__.splitlines()[0])
    parser.add_argument('actuators', nargs='?', help='e.g. elevons or rc,lc')
    parser.add_argument('type', nargs='?', help='outage | loss_of_effectiveness | stuck | hardover')
    parser.add_argument('--value', type=float, default=0.0)
    parser.add_argument('--value-deg', type=float, help='hardover deflection in degrees')
    when = parser.add_mutually_exclusive_group()
    when.add_argument('--at', type=float, help='start time, s')
    when.add_argument('--now', action='store_true', help='start at the next control period')
    parser.add_argument('--duration', type=float, default=0.0, help='s; 0 = permanent')
    parser.add_argument('--clear', nargs='*', type=int, metavar='ID',
                        help='clear these fault ids (none: all)')
    parser.add_argument('--ns', default='', help='namespace of the graph, e.g. /uav1')
    parser.add_argument('--timeout', type=float, default=10.0, help='wait for the service, s')
    args = parser.parse_args(argv)
    if args.clear is None and (not args.actuators or not args.type):
        parser.error('give ACTUATORS TYPE, or --clear')
    import rclpy
    from pftc_interfaces.srv import ClearFaults, InjectFault
    rclpy.init()
    node = rclpy.create_node('fault_inject_cli', namespace=args.ns or None)
    try:
        if args.clear is not None:
            client = node.create_client(ClearFaults, 'clear_faults')
            request = ClearFaults.Request(fault_ids=args.clear)
        else:
            client = node.create_client(InjectFault, 'inject_fault')
            value = math.radians(args.value_deg) if args.value_deg is not None else args.value
            request = InjectFault.Request(actuators=args.actuators.split(','), type=args.type,
                                          value=value, start_now=args.at is None,
                                          start_time=args.at or 0.0, duration=args.duration)
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(f'fault-inject: no service {client.srv_name} after {args.timeout} s',
                  file=sys.stderr)
            return 2
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.timeout)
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
