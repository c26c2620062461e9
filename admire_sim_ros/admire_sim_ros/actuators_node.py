"""admire-actuators: the six control-surface actuators and their faults as a ROS 2 node.

Commands in (sensor_msgs/JointState on `surface_commands`, rad), for each control period: the
faults active at that period are switched (scheduled from the scenario file, and, when the
fault-injection service exists, from `fault_state`), the lag 1/(tau s + 1) with the +-limit
(and rate limit) is integrated over the period, and the effective deflections at the RK4 stages
go to the plant (`surface_stages`); the surface positions go out on `surface_positions` and the
active faults on `fault_state`. The physics is admire_sim_ros.actuators, as in the batch
simulator.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from .actuators import FaultSchedule, FaultState, actuator_stages
from .scenario import ScenarioError, load_scenario
from .ros_util import (ParameterError, PeersReady, declare, flight_qos, from_time, joint_state,
                       period_index, run, surfaces_from_joint_state)


class ActuatorsNode(Node):
    def __init__(self, **kwargs):
        super().__init__('actuators', **kwargs)
        from pftc_interfaces.msg import FaultState as FaultStateMsg, SurfaceStages
        from sensor_msgs.msg import JointState
        self.scenario_file = declare(self, 'scenario_file', 'config/scenarios/scenario1.yaml',
                                     'scenario YAML: actuator model and scheduled faults')
        self.rate = declare(self, 'control_rate', 100.0, 'control rate, Hz', low=1.0, high=10000.0)
        self.substeps = declare(self, 'substeps', 2, 'RK4 steps per control period', low=1, high=1000)
        self.use_schedule = declare(self, 'scheduled_faults', True,
                                    'apply the faults the scenario file schedules')
        self.wait_for = declare(self, 'wait_for_subscribers', 0, 'answer the first command only '
                                'when this many nodes subscribe to surface_positions',
                                low=0, high=100)
        if not Path(self.scenario_file).is_file():
            raise ParameterError(f'parameter scenario_file: file {self.scenario_file!r} not found')
        try:
            scenario = load_scenario(self.scenario_file)
        except ScenarioError as exc:
            raise ParameterError(f'parameter scenario_file: {exc}') from None
        self.params = scenario.actuators
        self.period = 1.0 / self.rate
        self.schedule = FaultSchedule([scenario.faults if self.use_schedule else ()], self.period)
        self.faults = FaultState(1)
        self.delta = np.zeros((1, 6))
        self.last_k = -1
        qos = flight_qos()
        self.pub_stages = self.create_publisher(SurfaceStages, 'surface_stages', qos)
        self.pub_positions = self.create_publisher(JointState, 'surface_positions', qos)
        self.pub_faults = self.create_publisher(FaultStateMsg, 'fault_state', qos)
        self.create_subscription(JointState, 'surface_commands', self.on_command, qos)
        self.peers_positions = PeersReady(self.pub_positions, self.wait_for)
        self.peers_stages = PeersReady(self.pub_stages, 1)
        from pftc_interfaces.msg import FaultList
        from rclpy.qos import DurabilityPolicy
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(FaultList, 'fault_commands', self.on_fault_list, latched)
        self.scheduled = list(scenario.faults) if self.use_schedule else []
        self.stages_msg, self.positions_msg, self.faults_msg = (SurfaceStages(), JointState(),
                                                                 FaultStateMsg())

    def on_fault_list(self, msg):
        """The fault injector's faults (with the scenario's, if scheduled_faults): they act from
        the next control period on, each at the first period at or after its start."""
        from .actuators import FAULT_TYPES, ActuatorFault
        n = len(msg.ids)
        if not all(len(a) == n for a in (msg.actuators, msg.types, msg.start, msg.end, msg.values)):
            self.get_logger().error('fault_commands with arrays of different lengths: ignored')
            return
        injected = []
        for a, t, s0, s1, v in zip(msg.actuators, msg.types, msg.start, msg.end, msg.values):
            if t not in FAULT_TYPES or not 0 <= a < 6:
                self.get_logger().error(f'fault_commands entry ({a}, {t!r}) not understood: ignored')
                return
            injected.append(ActuatorFault(int(a), t, float(s0),
                                          None if s1 == float('inf') else float(s1) - float(s0),
                                          float(v) if t in ('loss_of_effectiveness', 'hardover')
                                          else None))
        self.schedule.set_faults(0, self.scheduled + injected, self.faults, self.delta,
                                 self.last_k + 1)
        self.get_logger().info(f'{len(injected)} injected fault(s) in force from period '
                               f'{self.last_k + 1}')

    def on_command(self, msg):
        try:
            command = surfaces_from_joint_state(msg)
        except ValueError as exc:
            self.get_logger().error(f'surface command refused: {exc}')
            return
        k = period_index(msg.header.stamp, self.period)
        if self.last_k < 0 and not (self.peers_positions() and self.peers_stages()):
            return           # not everyone listens yet; the command will come again
        if k <= self.last_k:
            return                                  # this period is done already
        for j in range(self.last_k + 1, k + 1):
            self.schedule.apply(j, self.faults, self.delta)
        self.last_k = k
        t = from_time(msg.header.stamp)
        position = self.delta[0].copy()
        stages, self.delta = actuator_stages(self.delta, self.faults.surface_command(command[None]),
                                             self.params, self.faults.stuck,
                                             self.period / self.substeps, self.substeps)
        # one message of each kind, refilled each period (publish() serialises at once)
        out = self.stages_msg
        out.header.stamp = msg.header.stamp
        out.period = self.period
        out.substeps = self.substeps
        eff = self.faults.effectiveness[0]
        out.stage_effective = (eff * stages[0]).ravel().tolist()
        out.position_end = self.delta[0].tolist()
        out.effectiveness = eff.tolist()
        self.pub_stages.publish(out)
        self.pub_positions.publish(joint_state(position, t, out=self.positions_msg))
        fs = self.faults_msg
        fs.header.stamp = msg.header.stamp
        fs.effectiveness = eff.tolist()
        fs.stuck = [bool(v) for v in self.faults.stuck[0]]
        fs.hardover = [bool(v) for v in self.faults.hardover[0]]
        fs.hardover_position = self.faults.hardover_position[0].tolist()
        self.pub_faults.publish(fs)


def main(args=None):
    return run(ActuatorsNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
