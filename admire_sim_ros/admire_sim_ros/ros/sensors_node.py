"""admire-sensors: what the controller measures of the aircraft, as a ROS 2 node.

`aero_state` in, `measured_state` out (pftc_interfaces/AeroState, same stamp): ideal by default;
per channel [alpha, beta, p, q, r] (rad, rad/s) additive Gaussian noise (noise_std), a bias, a
delay of delay_steps samples, and dropout (a sample withheld with probability dropout, which the
controller's watchdog then sees). The model is admire_sim_ros.sensors, as in the batch simulator.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node

from .messages import aero_state_array
from .params import ParameterError, declare
from .runner import run
from .topics import Answers, flight_qos
from ..sensors import SensorParams, Sensors


class SensorsNode(Node):
    def __init__(self, **kwargs):
        super().__init__('sensors', **kwargs)
        from pftc_interfaces.msg import AeroState
        noise = declare(self, 'noise_std', [0.0] * 5, 'noise standard deviation per channel '
                        '[alpha, beta, p, q, r], rad and rad/s')
        bias = declare(self, 'bias', [0.0] * 5, 'bias per channel, rad and rad/s')
        delay = declare(self, 'delay_steps', 0, 'delay in samples', low=0, high=1000)
        seed = declare(self, 'seed', 0, 'noise and dropout seed', low=0, high=2**31 - 1)
        self.dropout = declare(self, 'dropout', 0.0, 'probability of withholding a sample',
                               low=0.0, high=1.0)
        try:
            self.sensors = Sensors(SensorParams(tuple(noise), tuple(bias), delay, seed), 1)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.rng = np.random.default_rng(seed + 1)
        qos = flight_qos()
        self.pub = self.create_publisher(AeroState, 'measured_state', qos)
        self.create_subscription(AeroState, 'aero_state', self.on_state, qos)
        self.out_msg = AeroState()
        self.answers = Answers(self.pub.publish)     # a re-publication: the same measurement

    def on_state(self, msg):
        k = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec   # its period
        if self.answers.repeat(k):
            return
        y = self.sensors.measure(aero_state_array(msg)[None])[0]
        if self.dropout and self.rng.random() < self.dropout:
            self.answers.answer(k, None)         # withheld, and withheld again if re-published
            return
        out = self.out_msg            # one message, refilled (publish() serialises at once)
        out.header = msg.header
        out.alpha_trim = msg.alpha_trim
        out.alpha = float(y[0] + msg.alpha_trim)
        out.beta, out.p, out.q, out.r = (float(v) for v in y[1:])
        out.full_state = msg.full_state
        out.airspeed, out.roll, out.pitch, out.yaw = msg.airspeed, msg.roll, msg.pitch, msg.yaw
        out.north, out.east, out.down = msg.north, msg.east, msg.down
        self.answers.answer(k, out)


def main(args=None):
    return run(SensorsNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
