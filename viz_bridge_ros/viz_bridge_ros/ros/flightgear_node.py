"""flightgear-bridge: streams the flight to FlightGear as its native FDM packets over UDP.

Subscribes to `telemetry` (as the viz bridge: the flight tags checked with the run's key) and
sends, at a fixed `rate` of wall time (60 Hz by default; 30 ... 120 Hz accepted), one FGNetFDM
packet of the latest state to `host`:`port` (viz_bridge_ros.flightgear says what each field
carries). FlightGear flies it with

    fgfs --fdm=external --native-fdm=socket,in,60,,5500,udp

It never holds the flight back: it reports no listener progress (the plant does not wait for
it, nor count it among the listeners it waits for at the start), and its socket does not block
(a packet the system cannot take at once is dropped and counted; the counts are logged once a
second while packets are dropped, and at the end). `packet_log` (a file, '' for none) takes
one line per packet sent: the wall time and the simulated time of the state it carried, which
scripts/flightgear_check.sh matches with what FlightGear shows.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

from rclpy.node import Node

from admire_sim_ros.ros.graph.flight_auth import FlightAuth
from admire_sim_ros.ros.graph.params import (
    ParameterError,
    checking,
    declare,
    declare_key,
    declare_scenario,
    declare_timing,
)
from admire_sim_ros.ros.graph.runner import run
from admire_sim_ros.ros.graph.topics import subscribe_telemetry
from viz_bridge_ros.flightgear import ReferencePoint, UdpSender, encode_fdm, fdm_fields, resolve


@dataclass(frozen=True)
class FlightGearConfig:
    """The FlightGear bridge's parameters, checked (SI units and radians)."""

    host: str
    port: int
    rate: float                 # Hz of wall time, packets
    reference: ReferencePoint   # the NED origin (rad), at sea level
    linear_altitude: float      # m: where the linear plant flies
    limit: float                # rad: the surface deflection sent as +-1
    packet_log: str             # '' for none
    period: float               # s, the scenario's control period
    key: bytes | None           # the run's key (None: unauthenticated by permission)


def read_config(node) -> FlightGearConfig:
    """Declare the bridge's parameters and check them (ParameterError naming the one refused)."""
    host = declare(node, 'host', '127.0.0.1', 'FlightGear\'s host: an IPv4 or IPv6 address or '
                   'a host name')
    port = declare(node, 'port', 5500, 'FlightGear\'s UDP port (its --native-fdm=socket,in,'
                   'RATE,,PORT,udp)', low=1, high=65535)
    try:
        resolve(host, port)
    except ValueError as exc:
        raise ParameterError(f'parameter host/port: {exc}') from None
    rate = declare(node, 'rate', 60.0, 'packets per second of wall time', low=30.0, high=120.0)
    lat = declare(node, 'latitude', math.radians(37.6189), 'latitude of the NED origin, rad '
                  '(default: San Francisco airport, whose scenery FlightGear ships)',
                  low=-1.4, high=1.4)
    lon = declare(node, 'longitude', math.radians(-122.3750), 'longitude of the NED origin, '
                  'rad', low=-math.pi, high=math.pi)
    altitude = declare(node, 'linear_altitude', 3000.0, 'altitude the linear plant is shown '
                       'at, m (the linear model\'s trim)', low=0.0, high=20000.0)
    limit = declare(node, 'limit', math.radians(25.0), 'surface deflection sent as +-1 '
                    '(the surfaces\' limit), rad', low=0.001, high=math.pi / 2)
    log = declare(node, 'packet_log', '', 'file of the packets sent (wall time, simulated '
                  'time of the state), "" for none; one that exists is refused')
    if log and os.path.lexists(log):
        raise ParameterError(f'parameter packet_log: {log!r} exists (it is not overwritten); '
                             f'give a new file, or "" for none')
    _, scenario = declare_scenario(node, 'scenario YAML: its timing (control_rate)')
    rate_hz, _ = declare_timing(node, scenario)
    return FlightGearConfig(host, port, rate, ReferencePoint(lat, lon), altitude, limit, log,
                            1.0 / rate_hz, declare_key(node))


class FlightGearBridgeNode(Node):
    def __init__(self, **kwargs):
        super().__init__('flightgear_bridge', **kwargs)
        self.config = c = read_config(self)
        self.sender, self.latest, self.surfaces, self.log = None, None, None, None
        if checking():                   # only checking the parameters: no socket, no file
            return
        self.sender = UdpSender(c.host, c.port)
        if c.packet_log:
            self.log = open(c.packet_log, 'x', buffering=1)
            self.log.write('wall_time_s,sim_time_s\n')
        self.auth = FlightAuth(self, c.key)
        subscribe_telemetry(self, self.on_telemetry, c.period, self.auth,
                            report_progress=False)
        self._start_timer()
        self.get_logger().info(f'FlightGear packets to {c.host}:{c.port} at {c.rate:g} Hz')

    def _start_timer(self):
        from rclpy.clock import Clock, ClockType
        self.reported = 0
        self.create_timer(1.0 / self.config.rate, self.send,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def on_telemetry(self, f):
        """The latest state (a messages.Frame) and the latest surface positions known; a state
        that is not finite is refused (logged) and the one before is streamed on."""
        state = [f.alpha, *f.y] + ([*f.attitude, *f.position_ned, f.airspeed] if f.full_state
                                   else [])
        if not all(math.isfinite(v) for v in state):
            self.get_logger().error(f'telemetry of {f.state_t:.2f} s with a state that is not '
                                    f'finite: not streamed', throttle_duration_sec=1.0)
            return
        if self.latest is None or f.state_t >= self.latest.state_t:
            self.latest = f
        if f.frame and all(math.isfinite(v) for v in f.position):
            self.surfaces = f.position

    def send(self):
        """One packet of the latest state (none before the first)."""
        f = self.latest
        if f is None:
            return
        c = self.config
        packet = encode_fdm(fdm_fields(f, c.reference, c.limit, c.linear_altitude,
                                       self.surfaces if self.surfaces is not None
                                       else [0.0] * 6))
        if self.sender.send(packet) and self.log is not None:
            self.log.write(f'{time.time():.6f},{f.state_t:.6f}\n')
        dropped = self.sender.dropped_total
        if dropped != self.reported:
            self.reported = dropped
            self.get_logger().warning(f'FlightGear packets: {self.sender.summary()}',
                                      throttle_duration_sec=1.0)

    def close(self):
        """Say how many packets went and were dropped; close the socket and the packet log."""
        if self.sender is None:
            return
        print(f'flightgear-bridge: packets to {self.config.host}:{self.config.port}: '
              f'{self.sender.summary()}', flush=True)
        self.sender.close()
        if self.log is not None:
            self.log.close()
        self.sender = self.log = None


def main(args=None):
    return run(FlightGearBridgeNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
