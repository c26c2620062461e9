"""viz-bridge: streams the flight to rerun (viz_bridge_ros.flight_log), the paper's Unit 2.

Subscribes to `aero_state`, `reference`, `surface_commands`, `surface_positions` and
`fault_state` and logs each on the simulated-time timeline as it arrives. Records to
`record_file` (.rrd, default reports/run.rrd); `spawn:=true` also opens a viewer, `serve:=true`
serves gRPC for one to connect to. The recording is flushed and closed on a normal end, Ctrl-C
and SIGTERM.
"""
from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node

from admire_sim_ros.ros.ros_util import (aero_state_array, checking, declare, from_time, run,
                                     subscribe_flight, surfaces_from_joint_state)

from ..flight_log import FlightLog


class BridgeNode(Node):
    def __init__(self, **kwargs):
        super().__init__('viz_bridge', **kwargs)
        record = declare(self, 'record_file', 'reports/run.rrd', '.rrd recording ("" for none)')
        spawn = declare(self, 'spawn', False, 'also open a rerun viewer')
        serve = declare(self, 'serve', False, 'also serve gRPC for a viewer to connect to')
        limit = declare(self, 'limit', math.radians(25.0), 'surface limit drawn, rad', low=0.001,
                        high=math.pi / 2)
        self.log = None
        if checking():                   # only checking the parameters: no recording
            return
        self.log = FlightLog(record or None, spawn=spawn, serve=serve, limit=limit)
        self.failed = np.zeros(6, dtype=bool)
        self.last_alpha_deg = 0.0
        subscribe_flight(self)
        self.last_state_stamp = None
        self.last_position_stamp = None
        self.get_logger().info(f'recording to {record or "(no file)"}')

    def on_state(self, msg):
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if stamp == self.last_state_stamp:
            return                                   # a re-publication
        self.last_state_stamp = stamp
        y = aero_state_array(msg)
        self.last_alpha_deg = math.degrees(y[0])
        full = msg.full_state
        attitude = (msg.roll, msg.pitch, msg.yaw) if full else None
        self.log.outputs(from_time(msg.header.stamp), y, attitude, alpha_abs=msg.alpha,
                         position=(msg.north, msg.east, msg.down) if full else None,
                         airspeed=msg.airspeed if full else None)

    def on_reference(self, msg):
        self.log.reference(from_time(msg.header.stamp), (msg.vector.x, msg.vector.y))

    def on_command(self, msg):
        try:
            self.log.commands(from_time(msg.header.stamp), surfaces_from_joint_state(msg))
        except ValueError:
            pass

    def on_position(self, msg):
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if stamp == self.last_position_stamp or msg.header.frame_id == 'repeat':
            return            # re-published by the actuators' watchdog (for a controller)
        self.last_position_stamp = stamp
        try:
            self.log.positions(from_time(msg.header.stamp), surfaces_from_joint_state(msg),
                               self.failed)
        except ValueError:
            pass

    def on_faults(self, msg):
        eff = np.array(msg.effectiveness)
        self.failed = (eff < 1.0) | np.array(msg.stuck) | np.array(msg.hardover)
        self.log.faults(from_time(msg.header.stamp), eff, list(msg.stuck), list(msg.hardover),
                        self.last_alpha_deg)

    def close(self):
        if self.log is None:
            return
        self.log.close()
        print(f'viz-bridge: recording closed ({self.log.path})', flush=True)


def main(args=None):
    return run(BridgeNode, args, drain=True)


if __name__ == '__main__':
    raise SystemExit(main())
