"""fault-injector: the fault-injection service node.

Services (pftc_interfaces): `inject_fault` (InjectFault) and `clear_faults` (ClearFaults).
Publishes the faults it holds on `fault_commands` (pftc_interfaces/FaultList, transient local:
a late actuators node still gets them) and a status on /diagnostics. Faults scheduled by a
scenario file are loaded at start-up (parameter scenario_file). With injection_enabled false
every request is refused. Every request, accepted or refused, is logged as an audit line with
the time and the request. Times are the node's clock: simulated time with use_sim_time.
"""
from __future__ import annotations

import math

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from admire_sim_ros.ros_util import ParameterError, declare, run, to_time
from admire_sim_ros.scenario import ScenarioError, load_scenario

from .registry import FaultRegistry


class InjectorNode(Node):
    def __init__(self, **kwargs):
        super().__init__('fault_injector', **kwargs)
        from pftc_interfaces.msg import FaultList
        from pftc_interfaces.srv import ClearFaults, InjectFault
        enabled = declare(self, 'injection_enabled', True, 'accept fault injection requests')
        scenario_file = declare(self, 'scenario_file', '', 'scenario YAML whose faults are '
                                'scheduled at start-up ("" for none)')
        limit = declare(self, 'limit', math.radians(25.0), 'surface position limit for hardover '
                        'values, rad', low=0.001, high=math.pi / 2)
        self.registry = FaultRegistry(limit, enabled)
        if scenario_file:
            try:
                self.registry.load(load_scenario(scenario_file).faults)
            except (ScenarioError, ValueError) as exc:
                raise ParameterError(f'parameter scenario_file: {exc}') from None
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = self.create_publisher(FaultList, 'fault_commands', qos)
        from diagnostic_msgs.msg import DiagnosticArray
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(InjectFault, 'inject_fault', self.on_inject)
        self.create_service(ClearFaults, 'clear_faults', self.on_clear)
        self.FaultList = FaultList
        self.publish()

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def publish(self):
        msg = self.FaultList()
        msg.header.stamp = to_time(self.now())
        for i, f in sorted(self.registry.faults.items()):
            msg.ids.append(i)
            msg.actuators.append(f.actuator)
            msg.types.append(f.type)
            msg.start.append(f.start)
            msg.end.append(f.end)
            msg.values.append(f.value if f.value is not None else 0.0)
        self.pub.publish(msg)
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        arr = DiagnosticArray()
        arr.header.stamp = msg.header.stamp
        lines = self.registry.describe()
        arr.status = [DiagnosticStatus(level=bytes([1 if lines else 0]), name='fault_injector',
                                       message=f'{len(lines)} fault(s) held', hardware_id='pftc',
                                       values=[KeyValue(key=str(k), value=v)
                                               for k, v in enumerate(lines)])]
        self.pub_diag.publish(arr)

    def on_inject(self, request, response):
        now = self.now()
        try:
            ok, message, ids = self.registry.inject(
                list(request.actuators), request.type, request.value, request.start_now,
                request.start_time, request.duration, now)
        except Exception as exc:            # never let a request take the node down
            ok, message, ids = False, f'request not understood: {exc}', []
        audit = (f'audit t={now:.3f} s inject actuators={list(request.actuators)} '
                 f'type={request.type!r} value={request.value} start_now={request.start_now} '
                 f'start_time={request.start_time} duration={request.duration}: ')
        if ok:
            self.get_logger().info(audit + f'accepted {ids}: {message}')
            self.publish()
        else:
            self.get_logger().warning(audit + f'refused: {message}')
        response.success, response.message, response.fault_ids = ok, message, ids
        return response

    def on_clear(self, request, response):
        now = self.now()
        try:
            ok, message, count = self.registry.clear(list(request.fault_ids), now)
        except Exception as exc:
            ok, message, count = False, f'request not understood: {exc}', 0
        audit = f'audit t={now:.3f} s clear fault_ids={list(request.fault_ids)}: '
        if ok:
            self.get_logger().info(audit + message)
            self.publish()
        else:
            self.get_logger().warning(audit + f'refused: {message}')
        response.success, response.message, response.cleared = ok, message, count
        return response


def main(args=None):
    return run(InjectorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
