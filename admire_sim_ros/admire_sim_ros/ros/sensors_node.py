"""admire-sensors: what the controller measures of the aircraft, as a ROS 2 node.

`aero_state` in, `measured_state` out (pftc_interfaces/AeroState, same stamp): ideal by default;
per channel [alpha, beta, p, q, r] (rad, rad/s) additive Gaussian noise (noise_std), a bias, a
delay of delay_steps samples, and dropout (a sample withheld with probability dropout, which the
controller's watchdog then sees). The model is admire_sim_ros.sensors, as in the batch simulator.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rclpy.node import Node

from admire_sim_ros.ros.graph.flight_auth import FlightAuth
from admire_sim_ros.ros.graph.messages import (
    aero_array,
    aero_layout,
    measured_bytes,
    record_period,
    take_raw,
)
from admire_sim_ros.ros.graph.params import (
    ParameterError,
    declare,
    declare_key,
    declare_mode,
    declare_scenario,
    declare_timing,
)
from admire_sim_ros.ros.graph.runner import run
from admire_sim_ros.ros.graph.topics import Answers, flight_qos
from admire_sim_ros.sensors import SensorParams, Sensors


@dataclass(frozen=True)
class SensorsConfig:
    """The sensors node's parameters, checked (SI units and radians)."""

    noise_std: tuple            # per channel [alpha, beta, p, q, r], rad and rad/s
    bias: tuple
    delay_steps: int
    seed: int                   # the lane's own: seed + lane - 1
    dropout: float
    period: float               # s, the scenario's control period
    lockstep: bool
    key: bytes | None           # the run's key (None: unauthenticated by permission)


def read_config(node) -> SensorsConfig:
    """Declare the sensors' parameters and check them (ParameterError naming the one refused)."""
    noise = declare(node, 'noise_std', [0.0] * 5, 'noise standard deviation per channel '
                    '[alpha, beta, p, q, r], rad and rad/s')
    bias = declare(node, 'bias', [0.0] * 5, 'bias per channel, rad and rad/s')
    delay = declare(node, 'delay_steps', 0, 'delay in samples', low=0, high=1000)
    seed = declare(node, 'seed', 0, 'noise and dropout seed', low=0, high=2**31 - 1)
    lane = declare(node, 'lane', 0, 'the lane this node measures for (launch.sh --lanes: '
                   '1 ... 3; 0: the graph has one lane); lane i > 1 draws its noise from '
                   'seed + i - 1, so the lanes\' noises are independent', low=0, high=3)
    dropout = declare(node, 'dropout', 0.0, 'probability of withholding a sample', low=0.0,
                      high=1.0)
    # the control period (the scenario's timing, as the other nodes of the loop): a state
    # stamped beyond the periods the aircraft can have reached is refused (topics.Reach)
    _, scenario = declare_scenario(node, 'scenario YAML: its timing (control_rate)')
    rate, _ = declare_timing(node, scenario)
    lockstep = declare_mode(node) == 'lockstep'
    check_flyable(noise, bias, dropout, lockstep)
    return SensorsConfig(tuple(noise), tuple(bias), delay, seed + max(lane - 1, 0), dropout,
                         1.0 / rate, lockstep, declare_key(node))


#: the largest noise standard deviation and bias a channel may have, rad (alpha, beta) and
#: rad/s (p, q, r): beyond 1 rad (57 deg) the measurement says nothing of the attitude, and
#: far beyond it the controller's command overflows (noise_std 1e308: -inf)
CHANNEL_LIMIT = 1.0
#: the largest dropout in realtime mode (in lockstep: 0, since simulated time waits for
#: every measurement, so the first one withheld would stop the flight for good)
MAX_DROPOUT = 0.5


def check_flyable(noise, bias, dropout, lockstep):
    """ParameterError for sensor errors a flight cannot be flown with: noise_std and bias
    with 5 finite values within +-CHANNEL_LIMIT (noise_std >= 0), dropout above 0 in lockstep
    or above MAX_DROPOUT in realtime."""
    for name, values, low in (('noise_std', noise, 0.0), ('bias', bias, -CHANNEL_LIMIT)):
        v = np.asarray(values, dtype=float)
        if v.shape != (5,) or not np.all(np.isfinite(v)) or \
                np.any(v < low) or np.any(v > CHANNEL_LIMIT):
            raise ParameterError(f'sensor {name} needs 5 finite values for alpha, beta, p, q, '
                                 f'r, each in [{low:g}, {CHANNEL_LIMIT:g}] rad or rad/s, got '
                                 f'{list(values)}')
    if lockstep and dropout > 0:
        raise ParameterError(f'parameter \'dropout\' = {dropout:g} in lockstep: simulated time '
                             f'waits for every measurement, so the first sample withheld would '
                             f'stop the flight; 0 in lockstep, up to {MAX_DROPOUT:g} with mode '
                             f'realtime (where the controller\'s watchdog holds the command)')
    if dropout > MAX_DROPOUT:
        raise ParameterError(f'parameter \'dropout\' = {dropout:g}: at most {MAX_DROPOUT:g} (the '
                             f'controller is then without a measurement half of the time)')


class SensorsNode(Node):
    def __init__(self, **kwargs):
        super().__init__('sensors', **kwargs)
        from pftc_interfaces.msg import AeroState
        self.config = c = read_config(self)
        try:
            self.sensors = Sensors(SensorParams(c.noise_std, c.bias, c.delay_steps, c.seed), 1)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.period, self.dropout = c.period, c.dropout
        self.rng = np.random.default_rng(c.seed + 1)
        self.auth = FlightAuth(self, c.key)
        qos = flight_qos()
        self.pub = self.create_publisher(AeroState, 'measured_state', qos)
        self.seal = self.auth.sealer(self.pub).seal
        # as bytes (ros.cdr): no message objects on the loop
        sub = self.create_subscription(AeroState, 'aero_state', self.on_state, qos, raw=True)
        self.inbox = self.auth.inbox(sub.topic_name)
        self.layout = aero_layout()
        # a re-publication: the same measurement
        self.answers = Answers(self.pub.publish, self, self.period, 'aero_state',
                               lockstep=c.lockstep, tagged=c.key is not None)

    def on_state(self, raw):
        state, data = take_raw(raw, self.layout)
        if state is None:
            self.get_logger().error('aero_state of an unexpected layout: ignored',
                                    throttle_duration_sec=1.0)
            return
        k = record_period(state, self.period)
        if not self.inbox.admit(raw, k):
            return
        self.auth.stamp = k * self.period
        if self.answers.repeat(k):
            return
        x = aero_array(state)
        if not np.isfinite(x).all():
            self.get_logger().error(f'aero_state of period {k} not finite: ignored',
                                    throttle_duration_sec=1.0)
            return
        y = self.sensors.measure(x[None])[0]
        # never the first period answered: a realtime plant re-publishes period 0 until the
        # loop answers it, and a period withheld is withheld again when repeated
        if self.dropout and self.answers.k >= 0 and self.rng.random() < self.dropout:
            self.answers.answer(k, None)         # withheld, and withheld again if re-published
            return
        # the state as it came (stamp, full state), measured
        self.answers.answer(k, self.seal(k, measured_bytes(data, y, state['alpha_trim'])))


def main(args=None):
    return run(SensorsNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
