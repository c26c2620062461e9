"""viz-bridge: streams the flight to rerun (viz_bridge_ros.flight_log), the paper's Unit 2.

Subscribes to `telemetry` (pftc_interfaces/Telemetry: one message per control period with the
state, reference, commands, surface positions and faults) and logs each on the simulated-time
timeline as it arrives. Records to `record_file` (.rrd, default reports/run.rrd; a file that
holds a recording is refused unless overwrite:=true, reports/run.rrd being launch.sh's link to
the latest run's: ros.params.check_output); `spawn:=true`
also opens a viewer, `serve:=true` serves gRPC for one to connect to. The recording is flushed
and closed on a normal end, Ctrl-C and SIGTERM. A recording the disk stops taking (full,
failing: rerun's file writer then stops) is noticed within SINK_CHECK s and ends the bridge
with exit status 1, the file keeping what was written until then.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from rclpy.node import Node

from admire_sim_ros.ros.graph.flight_auth import FlightAuth
from admire_sim_ros.ros.graph.params import (
    ParameterError,
    check_output,
    checking,
    declare,
    declare_key,
    declare_scenario,
    declare_timing,
)
from admire_sim_ros.ros.graph.runner import run
from admire_sim_ros.ros.graph.topics import subscribe_telemetry
from viz_bridge_ros.flight_log import FlightLog


@dataclass(frozen=True)
class BridgeConfig:
    """The viz bridge's parameters, checked."""

    record_file: str            # .rrd ('' for none)
    spawn: bool
    serve: bool
    limit: float                # rad, the surface limit drawn
    period: float               # s, the scenario's control period
    key: bytes | None           # the run's key (None: unauthenticated by permission)


def read_config(node) -> BridgeConfig:
    """Declare the bridge's parameters and check them (ParameterError naming the one refused)."""
    record = check_output(node, 'record_file', declare(
        node, 'record_file', 'reports/run.rrd', '.rrd recording ("" for none)'))
    spawn = declare(node, 'spawn', False, 'also open a rerun viewer')
    serve = declare(node, 'serve', False, 'also serve gRPC for a viewer to connect to')
    limit = declare(node, 'limit', math.radians(25.0), 'surface limit drawn, rad', low=0.001,
                    high=math.pi / 2)
    # the control period (the scenario's timing): telemetry beyond reach is refused
    _, scenario = declare_scenario(node, 'scenario YAML: its timing (control_rate)')
    rate, _ = declare_timing(node, scenario)
    return BridgeConfig(record, spawn, serve, limit, 1.0 / rate, declare_key(node))


#: wall s between the bridge's checks that its recording's file still takes what it logs
SINK_CHECK = 2.0


def open_log(c: BridgeConfig) -> FlightLog:
    """The bridge's FlightLog; a recording that cannot even be started (its first bytes refused:
    a full disk, a device) is a ParameterError naming record_file."""
    try:
        return FlightLog(c.record_file or None, spawn=c.spawn, serve=c.serve, limit=c.limit)
    except (RuntimeError, OSError) as exc:
        raise ParameterError(f'parameter record_file: {c.record_file!r} cannot be written '
                             f'({exc})') from None


class BridgeNode(Node):
    #: the bridge ends the process itself when its recording cannot be written (a full disk)
    done = False
    exit_status = 0
    sink_checked = 0.0

    def __init__(self, **kwargs):
        super().__init__('viz_bridge', **kwargs)
        self.config = c = read_config(self)
        self.log = None
        if checking():                   # only checking the parameters: no recording
            return
        self.log = open_log(c)
        self.last_state_t = None
        self.auth = FlightAuth(self, c.key)
        subscribe_telemetry(self, self.on_telemetry, c.period, self.auth)
        self.get_logger().info(f'recording to {c.record_file or "(no file)"}')

    def on_telemetry(self, f):
        """One period's Frame (messages.frame_of of the telemetry), logged; every SINK_CHECK s
        the recording's sink is asked whether it still writes (sink_failed)."""
        if self.done:
            return
        self.log_frame(f)
        now = time.monotonic()
        if self.config.record_file and now - self.sink_checked >= SINK_CHECK:
            self.sink_checked = now
            failure = self.log.sink_failure()
            if failure:
                self.sink_failed(failure)

    def sink_failed(self, failure):
        """The .rrd cannot be written (rerun's file writer has stopped): say so and end with
        exit status 1; what was written before stays in the file."""
        self.get_logger().error(f'the rerun recording {self.log.path} cannot be written '
                                f'(rerun: {failure}; a full disk or a device error: rerun\'s '
                                f'message above); {KEPT}; the bridge stops (exit status 1)')
        self.exit_status, self.done = 1, True

    def log_frame(self, f):
        """One period's Frame, to rerun."""
        log = self.log
        if f.state_t != self.last_state_t:          # (realtime: a state may come twice)
            self.last_state_t = f.state_t
            log.outputs(f.state_t, f.y, f.attitude if f.full_state else None, alpha_abs=f.alpha,
                        position=f.position_ned if f.full_state else None,
                        airspeed=f.airspeed if f.full_state else None)
        if not f.frame:
            return                                   # the state alone
        log.reference(f.t, f.reference)
        log.commands(f.t, f.command)
        log.positions(f.t, f.position, f.failed)
        log.faults(f.t, f.effectiveness, list(f.stuck), list(f.hardover),
                   math.degrees(f.y[0]))
        if f.lanes > 1 or f.marks:
            log.lanes(f.t, f.lanes, f.lane_in, f.lane_check, f.marks)

    def close(self):
        if self.log is None:
            return
        failure = self.log.close()
        if failure:
            print(f'viz-bridge: the rerun recording {self.log.path} is incomplete (rerun: '
                  f'{failure}; a full disk or a device error?); {KEPT}', flush=True)
            self.exit_status = 1
            return
        print(f'viz-bridge: recording closed ({self.log.path})', flush=True)


#: what a recording whose writes failed keeps, and how it is made whole
KEPT = ('it keeps what was written before the failure, readable as it is; '
        'viz_bridge_ros.flight_log.repair_recording (launch.sh does it at the end) drops a '
        'last frame cut short')


def main(args=None):
    from viz_bridge_ros.flight_log import keep_pandas_out
    keep_pandas_out()
    return run(BridgeNode, args, drain=True)


if __name__ == '__main__':
    raise SystemExit(main())
