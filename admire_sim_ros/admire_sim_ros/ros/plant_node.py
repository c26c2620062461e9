"""admire-plant: the aircraft (linear 5-state or nonlinear 6-DOF) as a ROS 2 node.

Integrates the aircraft over each control period with the surface stages the actuators node
delivers (pftc_interfaces/SurfaceStages on `surface_stages`), publishes the true state on
`aero_state`, and for each period's stages the period's `telemetry` (pftc_interfaces/Telemetry:
the state with the reference, commands, positions and faults the stages carry; the recorder
and the viz bridge take only that: one message per period from Unit 1 to Unit 2), and, in
lockstep mode, owns simulated time: it publishes /clock and advances one
period only when that period's stages have arrived, so a run is reproducible and as fast as the
graph allows. While it waits it re-publishes the current state every `kick_period` s of wall
time (a late subscriber or a lost message cannot stall the loop). In realtime mode it steps on a
wall-clock timer with the latest stages, from the moment the loop first answers (the stages of
period 0 arrive; until then it re-publishes the state of period 0 every `kick_period` s): the
aircraft does not fly uncontrolled while the other nodes start (the actuators wait for the fault
injector's list, up to its claim_wait of 5 s). With each state it publishes where the surfaces are at
that instant on `surface_positions` (the end of the stages it integrated last; transient local):
the plant is the simulated world, so the surfaces stay where they are when the actuators node
dies, and a restarted actuators or controller node takes over from them. The timing (control
rate, RK4 substeps) is the scenario file's. An aircraft that leaves the model's domain is lost:
the node stops and exits with status 3 (LOST_AIRCRAFT). With `progress_file` it writes its
simulated time there twice a second of wall time (launch.sh's stall watchdog reads it).
Parameters: PlantConfig and read_config below, and config/ros/graph.yaml.
"""
from __future__ import annotations

import time
from bisect import bisect_left
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.node import Node

from admire_sim_ros.actuators import stage_bound
from admire_sim_ros.aircraft.flight_envelope import load_flight_grid, speed_of_sound
from admire_sim_ros.aircraft.linear_model import LinearAircraft, ModelError, load_linear_model, plant_rk4
from admire_sim_ros.aircraft.turbulence import FlightGusts
from admire_sim_ros.files import replaced_whole
from admire_sim_ros.flight_tags import REASONS
from admire_sim_ros.ros.graph.cdr import set_stamp
from admire_sim_ros.ros.graph.flight_auth import FlightAuth
from admire_sim_ros.ros.graph.messages import (
    MARK_HELD,
    MARK_STAGES_LATE,
    TAG,
    StageValues,
    aero_layout,
    clock_layout,
    fill_aero_state,
    fill_telemetry_bytes,
    period_index,
    record_period,
    stages_layout,
    surface_positions_msg,
    tail_whole,
    take_raw,
    telemetry_layout,
)
from admire_sim_ros.ros.graph.params import (
    ParameterError,
    checking,
    declare,
    declare_key,
    declare_mode,
    declare_scenario,
    declare_timing,
)
from admire_sim_ros.ros.graph.runner import run
from admire_sim_ros.ros.graph.topics import VIEWERS, PeersReady, flight_qos, latched_qos
from admire_sim_ros.scenario import Scenario

#: exit status of a run whose aircraft left the model's domain
LOST_AIRCRAFT = 3
CUT_SHORT = 1            # exit status: stopped by a signal before the flight's duration


def wall_clock():
    """The clock of the plant's timers: steady wall time, whatever use_sim_time says. The
    plant owns simulated time (its /clock follows the flight), so a timer on /clock would wait
    for a clock that only its own steps advance."""
    from rclpy.clock import Clock, ClockType
    return Clock(clock_type=ClockType.STEADY_TIME)


@dataclass(frozen=True)
class PlantConfig:
    """The plant node's parameters, checked (SI units and radians)."""

    kind: str                   # the aircraft model: linear (5-state) or sixdof
    model_file: str             # the linear model (also the trim the 6-DOF is checked at)
    schedule_file: str          # the 6-DOF's aerodynamic schedule
    grid_file: str              # the flight grid (models at 28 flight conditions)
    condition: str              # the grid point the linear plant flies ('': model_file's model)
    autothrottle: bool          # 6-DOF: the throttle holds the trim speed
    scenario: Scenario          # its timing, its actuators' reach and its air
    rate: float                 # Hz, the control rate (the scenario's)
    substeps: int               # RK4 steps per control period
    limit: float                # rad: no surface, and no RK4 stage of the actuators' lag, deflects further
    progress_file: str          # where the simulated time is written ('': nowhere)
    duration: float             # s simulated (0: until shut down)
    mode: str                   # lockstep or realtime
    kick: float                 # wall s between re-publications while the plant waits
    linger: float               # wall s the node stays up after the run
    wait_for: int               # subscribers of aero_state to wait for (the fault injector not counted)
    pace: int                   # listeners of the telemetry to wait for and, in lockstep, to pace
    window: int                 # periods a paced plant may run ahead of its slowest listener
    key: bytes | None           # the run's key (None: unauthenticated by permission)


def read_config(node) -> PlantConfig:
    """Declare the plant's parameters and check them (ParameterError naming the one refused).
    While run(check=True) only checks them, there is no progress_file (nothing is written)."""
    kind = declare(node, 'plant', 'linear', 'aircraft model: linear (5-state) or sixdof',
                   choices=('linear', 'sixdof'))
    model_file = declare(node, 'model_file', 'config/admire/admire_linear.json',
                         'linear model JSON (also gives the trim for the 6-DOF check)')
    schedule_file = declare(node, 'aero_schedule_file', 'config/admire/aero_schedule.json',
                            '6-DOF aerodynamic schedule JSON')
    _, scenario = declare_scenario(node, 'scenario YAML: its timing (control_rate, '
                                   'integration_substeps)')
    rate, substeps = declare_timing(node, scenario)
    progress_file = declare(node, 'progress_file', '', 'file the simulated time is '
                            'written to twice a wall second ("" for none)')
    duration = declare(node, 'duration', 20.0, 'stop after this simulated time, s '
                       '(0: run until shut down)', low=0.0, high=1e6)
    mode = declare_mode(node)
    kick = declare(node, 'kick_period', 0.2, 'wall s between re-publications while '
                   'waiting in lockstep', low=0.001, high=60.0)
    linger = declare(node, 'linger', 0.3, 'wall s the node stays up after the run, '
                     're-publishing the final state for late subscribers', low=0.0,
                     high=60.0)
    wait_for = declare(node, 'wait_for_subscribers', 1, 'start only when this many '
                       'nodes (the fault injector not counted) subscribe to '
                       'aero_state (the sensors)', low=0, high=100)
    pace = declare(node, 'listeners', 0, 'the nodes that take the telemetry (recorder, '
                   'viz bridge): start only when this many subscribe to it (nothing '
                   'recorded is missed) and, in lockstep, stay at most pace_window '
                   'periods ahead of the slowest (their listener_progress)',
                   low=0, high=100)
    window = declare(node, 'pace_window', 400, 'periods a paced plant may run ahead '
                     'of its slowest listener (below the topics\' depth of 1,000)',
                     low=10, high=900)
    grid_file = declare(node, 'grid_file', 'config/admire/admire_linear_grid.json',
                        'flight grid JSON (models at 28 flight conditions)')
    condition = declare(node, 'flight_condition', '', 'grid point to fly the linear '
                        'plant at, e.g. M0.6_h5000 (empty: model_file)')
    autothrottle = declare(node, 'autothrottle', False, '6-DOF: hold the trim speed with '
                           'the throttle (sixdof.Autothrottle, the 6-DOF PFTC\'s)')
    check_model_files(kind, model_file, schedule_file, grid_file, condition)
    return PlantConfig(
        kind=kind, model_file=model_file, schedule_file=schedule_file, grid_file=grid_file,
        condition=condition, autothrottle=autothrottle, scenario=scenario, rate=rate,
        substeps=substeps, limit=stage_bound(scenario.actuators, 1.0 / (rate * substeps), substeps),
        progress_file='' if checking() else progress_file, duration=duration, mode=mode,
        kick=kick, linger=linger, wait_for=wait_for, pace=pace, window=window,
        key=declare_key(node))


def check_model_files(kind, model_file, schedule_file, grid_file, condition):
    """ParameterError for a model file of the plant that is not there, or a flight_condition
    the plant cannot fly (the 6-DOF flies its own trim; the linear plant needs the grid)."""
    for name, value in (('model_file', model_file), ('aero_schedule_file', schedule_file)):
        if (name == 'model_file' or kind == 'sixdof') and not Path(value).is_file():
            raise ParameterError(f'parameter {name!r}: file {value!r} not found')
    if condition and kind != 'linear':
        raise ParameterError(f'parameter \'flight_condition\': {condition!r} needs the '
                             f'linear plant (the 6-DOF flies its own trim)')
    if condition and not Path(grid_file).is_file():
        raise ParameterError(f'parameter \'grid_file\': file {grid_file!r} not found')


def aircraft_of(c: PlantConfig):
    """(the aircraft, the flight grid's point it is, or None) of a plant's parameters: the
    linear model at flight_condition's grid point or model_file's (a grid point when the
    grid holds that model), or the 6-DOF with its schedule."""
    if c.kind == 'sixdof':
        from admire_sim_ros.aircraft.sixdof import Autothrottle, SixDofAdmire, SixDofAircraft
        return SixDofAircraft(SixDofAdmire(c.schedule_file),
                              autothrottle=Autothrottle() if c.autothrottle else None), None
    if c.condition:
        try:
            grid_point = load_flight_grid(c.grid_file).by_name(c.condition)
        except ModelError as exc:
            raise ParameterError(f'parameter \'flight_condition\': {exc}') from None
        return LinearAircraft(grid_point.model), grid_point
    model = load_linear_model(c.model_file)
    return LinearAircraft(model), _grid_point_of(model, c.grid_file)


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__('plant', **kwargs)
        self.config = c = read_config(self)
        # the plant's timing, read with every message
        self.period, self.substeps = 1.0 / c.rate, c.substeps
        self.plant, grid_point = aircraft_of(c)
        self.gusts = self.air_of(c.scenario)
        # the linear plant's RK4 over a period as its linear map (one product, not 8 derivatives)
        self.rk4_map = (self.plant.period_map(self.substeps, self.period / self.substeps)
                        if c.kind == 'linear' else None)
        self.n_steps = int(round(c.duration * c.rate)) if c.duration > 0 else None
        self._start_run()
        self._make_buffers()
        self._wire()
        self._publish_condition(grid_point)
        self.get_logger().info(f'{c.kind} plant, {c.mode}, {c.rate:g} Hz, '
                               f'{c.substeps} RK4 substeps')

    def _start_run(self):
        """The run's state before period 0: the aircraft at its initial state, the surfaces at
        trim, nothing published, heard or measured yet."""
        self.x = self.plant.initial_state(1)
        self.k = 0
        self.done = False          # the node may exit
        self.finished = None       # wall time the run ended
        self.diverged = None
        self.exit_status = 0
        self.progress_written = 0.0
        self.position = np.zeros(6)    # rad from trim: the surfaces at the start of period k
        self.telemetry_k = -1          # the last period whose telemetry went out
        self.recent = {}               # realtime: period -> the AeroState published (bytes)
        self.listeners = {}            # name -> period it has taken everything up to
        self.pending = None            # stages held back while a listener catches up
        self.paused = 0                # times that happened
        self.latest = None
        self.latest_k = -1             # realtime: the period of the latest stages
        self.held = {}                 # realtime: period -> flown on held stages (recent ones)
        self.marked = {'held': 0, 'late': 0}
        self.last_publish = 0.0
        self.started = None
        self.waiting = True            # for the subscribers, before period 0
        self.loop_closed = self.config.mode == 'lockstep'    # realtime: once period 0 is answered
        # wall time from publishing a state to its stages: a histogram (bounded memory however
        # long the run), log-spaced bins 1 us ... 10 s at 1 % resolution
        self.cycle_edges = np.logspace(-6, 1, 1621).tolist()       # a list, for bisect
        self.cycle_counts = np.zeros(len(self.cycle_edges) + 1, dtype=np.int64)

    def _make_buffers(self):
        """The loop's topics as bytes (ros.cdr), one buffer each refilled every period:
        aero_state, telemetry and /clock out, the stages in (checked against the surfaces'
        reach)."""
        from pftc_interfaces.msg import SurfacePositions
        self.aero_buffer = aero_layout().buffer()
        self.telemetry_buffer = telemetry_layout().buffer()
        self.clock_buffer = clock_layout().buffer()
        self.stage_values = StageValues(stages_layout(self.substeps), self.config.limit + 1e-9)
        self.state_bytes = self.aero_buffer.tobytes()   # the AeroState of the plant's period
        self.positions_msg = SurfacePositions()

    def _wire(self):
        """The publishers (each sealed with the run's key), the subscriptions (each with its
        inbox, which checks the tags) and the wall-clock timers."""
        from rosgraph_msgs.msg import Clock

        from pftc_interfaces.msg import AeroState, SurfacePositions, SurfaceStages, Telemetry
        c, qos = self.config, flight_qos()
        self.auth = FlightAuth(self, c.key)
        self.pub_state = self.create_publisher(AeroState, 'aero_state', qos)
        self.pub_telemetry = self.create_publisher(Telemetry, 'telemetry', qos)
        self.pub_positions = self.create_publisher(SurfacePositions, 'surface_positions',
                                                   latched_qos())
        self.pub_clock = self.create_publisher(Clock, '/clock', qos) if c.mode == 'lockstep' else None
        self.seal_state = self.auth.sealer(self.pub_state)
        self.seal_telemetry = self.auth.sealer(self.pub_telemetry)
        self.seal_positions = self.auth.sealer(self.pub_positions)
        sub = self.create_subscription(SurfaceStages, 'surface_stages', self.on_stages, qos,
                                       raw=True)
        self.in_stages = self.auth.inbox(sub.topic_name)
        if c.pace and c.mode == 'lockstep':
            self._listen_to_progress()
        # the injector listens for its clock only: not counted (else the bridge, slow to start,
        # could miss the first states)
        self.peers = PeersReady(self.pub_state, c.wait_for, node=self, ignore=('fault_injector',))
        self.peers_telemetry = PeersReady(self.pub_telemetry, c.pace, node=self, ignore=VIEWERS)
        self.create_timer(min(c.kick, 0.05), self.on_kick, clock=wall_clock())
        if c.mode == 'realtime':
            self.create_timer(self.period, self.on_wall_step, clock=wall_clock())

    def _listen_to_progress(self):
        """Lockstep with listeners: their listener_progress, each listener's with an inbox of
        its own (one sender each)."""
        from pftc_interfaces.msg import ListenerProgress
        sub = self.create_subscription(ListenerProgress, 'listener_progress',
                                       self.on_progress, 10, raw=True)
        self.progress_topic = sub.topic_name
        self.in_progress = {}       # listener -> its Inbox (one sender each)
        self.auth.counts.setdefault(sub.topic_name, dict.fromkeys(REASONS, 0))

    def _publish_condition(self, grid_point):
        """The flight condition flown, once, on flight_condition (transient local: a
        controller that starts later has it too)."""
        from rclpy.serialization import serialize_message

        from pftc_interfaces.msg import FlightCondition
        self.pub_condition = self.create_publisher(FlightCondition, 'flight_condition',
                                                   latched_qos())
        self.pub_condition.publish(self.auth.sealer(self.pub_condition).seal(
            0, serialize_message(self._condition_msg(grid_point))))

    def _condition_msg(self, grid_point):
        """The flight condition: the grid point flown, or the 6-DOF's trim (speed and
        altitude, Mach from the standard troposphere); NaN and no name for a linear model
        that is no grid point (a gain schedule then refuses it)."""
        from pftc_interfaces.msg import FlightCondition
        msg = FlightCondition()
        if grid_point is not None:
            msg.mach, msg.altitude_m = grid_point.mach, grid_point.altitude_m
            msg.airspeed_m_s, msg.grid_point = grid_point.airspeed_m_s, grid_point.name
        elif self.config.kind == 'sixdof':
            V, altitude = float(self.plant.trim.x[0]), -float(self.plant.trim.x[11])
            msg.mach = round(V / speed_of_sound(altitude), 4)
            msg.altitude_m, msg.airspeed_m_s = altitude, V
        else:
            msg.mach = msg.altitude_m = msg.airspeed_m_s = float('nan')
        return msg

    def publish(self):
        t = self.k * self.period
        ns = int(round(t * 1e9))
        # /clock and surface_positions only when somebody listens (a ROS tool on sim time; a
        # joining actuators or controller node, which drops the subscription once it follows
        # commands): each publish costs ~20 us even to nobody, and the loop has none to spare
        if self.pub_clock is not None and self.pub_clock.get_subscription_count():
            set_stamp(self.clock_buffer[0], 'clock', ns)
            self.pub_clock.publish(self.clock_buffer.tobytes())
        y = self.plant.measure(self.x)[0]
        full = None
        if self.config.kind == 'sixdof':
            from admire_sim_ros.aircraft.sixdof import to_euler_state
            full = to_euler_state(self.x)[0]
        self.state_bytes = self.seal_state.seal(self.k, fill_aero_state(
            self.aero_buffer, y, self.plant.alpha_trim, ns, full))
        self.auth.stamp = t
        self.pub_state.publish(self.state_bytes)
        if self.pub_positions.get_subscription_count():
            from rclpy.serialization import serialize_message
            self.pub_positions.publish(self.seal_positions.seal(self.k, serialize_message(
                surface_positions_msg(self.position, t, out=self.positions_msg))))
        self.last_publish = time.monotonic()
        if self.config.mode == 'realtime' and self.k not in self.recent and self.k > self.telemetry_k:
            # kept for the telemetry of the stages still to come; one whose stages never came
            # goes out alone when it is 200 periods old (or at the end)
            self.recent[self.k] = self.state_bytes
            if self.k - 200 in self.recent:
                self.send_state_only(self.k - 200)

    def flush_states(self):
        """At the end (realtime): the states whose stages never came go out alone."""
        for k in sorted(self.recent):
            self.send_state_only(k)

    def send_state_only(self, k):
        raw = bytearray(fill_telemetry_bytes(self.telemetry_buffer, self.recent.pop(k)))
        raw[-TAG - 1] = self.marks_of(k, raw[-TAG - 1])
        self.pub_telemetry.publish(self.seal_telemetry.seal(k, raw))

    def marks_of(self, k, marks: int, framed: bool = False) -> int:
        """The marks of period k's telemetry (realtime): flown on held stages (its own had
        not come when the wall clock stepped it), and, for a frame (`framed`), its stages late
        (they came after the period had been flown)."""
        if self.config.mode != 'realtime':
            return marks
        if self.held.get(k):
            marks |= MARK_HELD
        if framed and k < self.k:
            marks |= MARK_STAGES_LATE
            self.marked['late'] += 1
        return marks

    def send_telemetry(self, k, stages, raw, state=None):
        """The telemetry of period k: its stages (`stages` record, `raw` its bytes) and the state at its
        start - in lockstep `state`, or the state the plant holds (it waits at k for these
        stages), in realtime the one published for k (kept for 200 periods). Once per
        period."""
        if k <= self.telemetry_k:
            return                        # a repeat
        if self.config.mode == 'lockstep':
            if state is None:
                if k != self.k:
                    return
                state = self.state_bytes
        else:
            if k not in self.recent:
                return                    # gone out alone already
            while next(iter(self.recent)) < k:     # kept in period order
                self.send_state_only(next(iter(self.recent)))   # their stages will not come
            state = self.recent.pop(k)
        self.telemetry_k = k
        out = fill_telemetry_bytes(self.telemetry_buffer, state, stages, raw)
        if self.config.mode == 'realtime':              # the marks (lockstep has none)
            out = bytearray(out)
            out[-TAG - 1] = self.marks_of(k, out[-TAG - 1], framed=True)
        self.pub_telemetry.publish(self.seal_telemetry.seal(k, out))

    def write_progress(self):
        """'<simulated s> <period> <state>' to progress_file (replaced whole: a reader never
        sees half a line); state is waiting, flying, finished or lost."""
        now = time.monotonic()
        if not self.config.progress_file or now - self.progress_written < 0.5:
            return
        self.progress_written = now
        state = ('lost' if self.diverged else 'finished' if self.finished is not None else
                 'waiting' if self.waiting else 'flying')
        try:
            with replaced_whole(self.config.progress_file) as tmp:
                tmp.write_text(f'{self.k * self.period:.3f} {self.k} {state}\n')
        except OSError as exc:
            self.get_logger().warning(f'progress_file: {exc}', once=True)

    def on_kick(self):
        self.write_progress()
        if self.waiting:
            if not (self.peers() and self.peers_telemetry()):
                return
            self.waiting = False
            self.get_logger().info(f'{self.pub_state.get_subscription_count()} subscriber(s) '
                                   f'to aero_state, {self.pub_telemetry.get_subscription_count()}'
                                   f' to telemetry: starting')
            self.publish()                # period 0 (realtime: the wall clock steps from here)
            return
        if self.finished is not None:
            self.publish()
            self.done = time.monotonic() - self.finished >= self.config.linger
            if self.done:
                self.flush_states()
        elif time.monotonic() - self.last_publish >= self.config.kick:
            # also while waiting for a listener: the controller answers again, so the
            # actuators' watchdog sees the graph alive
            self.publish()

    def cut_short(self):
        """A signal ended the node before its flight did (ros.runner.run): say so, exit 1,
        so that nobody takes the record for the whole flight. A flight without a duration
        (0: until shut down) ends that way normally."""
        if self.n_steps is None or self.finished is not None:
            return
        self.get_logger().error(f'stopped by a signal at {self.k * self.period:.2f} s of '
                                f'{self.config.duration:g} s simulated: the flight is incomplete')
        self.exit_status = CUT_SHORT

    def finish(self):
        self.finished = time.monotonic()
        self.done = self.config.linger == 0
        if self.done:
            self.flush_states()
        self.progress_written = 0.0
        self.write_progress()
        if self.cycle_counts.sum() and self.started is not None:
            wall = self.finished - self.started
            n = int(self.cycle_counts.sum())
            cumulative = np.cumsum(self.cycle_counts)
            edges = np.array(self.cycle_edges)
            mids = np.concatenate(([edges[0]], np.sqrt(edges[1:] * edges[:-1]),
                                   [edges[-1]])) * 1e3

            def quantile(q):
                return mids[int(np.searchsorted(cumulative, q * n))]
            self.get_logger().info(
                f'run: {self.k * self.period:.2f} s simulated in {wall:.2f} s wall '
                f'(real-time factor {self.k * self.period / wall:.1f}); cycle latency median '
                f'{quantile(0.5):.3f} ms, p99 {quantile(0.99):.3f} ms over {n} periods; '
                f'this process\'s CPU {(time.process_time() - self.started_cpu) / n * 1e3:.3f} '
                f'ms per period'
                + (f'; waited {self.paused} time(s) for a listener' if self.paused else '')
                + (f'; {self.marked["held"]} period(s) flown on held stages, '
                   f'{self.marked["late"]} with stages that came late (marked in the '
                   f'telemetry)' if self.config.mode == 'realtime' else ''))

    def _check(self, msg, raw):
        """(stages (1, substeps, 4, 6), the positions at their end) of a SurfaceStages record
        (`raw` its bytes), or None (logged, once a second: a burst) if it is not for this
        plant's period and substeps or not finite."""
        values = self.stage_values
        if self._other_timing(*values.timing(raw)):
            return None
        checked = values.check(raw)
        return self._refused(msg) if checked is None else checked

    def _refused(self, msg):
        """Why stages that did not pass _check are refused: logged (once a second); None."""
        log = self.get_logger()
        stages = msg['stage_effective']
        if not np.isfinite(stages).all():
            log.error(f'surface stages with {stages.size} values (expected '
                      f'{self.substeps * 24}, finite): ignored', throttle_duration_sec=1.0)
            return None
        frame = np.concatenate((msg['command'], msg['reference'], msg['position_start'],
                                msg['position_end'], msg['faults.effectiveness']))
        if not np.isfinite(frame).all():
            log.error('surface stages with a non-finite command, reference, position or '
                      'effectiveness: ignored', throttle_duration_sec=1.0)
            return None
        reach = max(np.abs(stages).max(), np.abs(msg['position_start']).max(),
                    np.abs(msg['position_end']).max())
        log.error(f'surface stages deflecting {reach:.4g} rad, beyond the +-{self.config.limit:.4f} '
                  f'rad the surfaces can reach: ignored', throttle_duration_sec=1.0)
        return None

    def _other_timing(self, period: float, substeps: int) -> bool:
        """True (logged, once a second) if stages are for another period or substeps."""
        if abs(period - self.period) <= 1e-12 and substeps == self.substeps:
            return False
        self.get_logger().error(f'surface stages for period {period} s / {substeps} substeps, '
                                f'expected {self.period} s / {self.substeps}: ignored (set '
                                f'control_rate and substeps alike on all nodes)',
                                throttle_duration_sec=1.0)
        return True

    def _stages_of_other_sizes(self, raw):
        """Stages that do not fit this plant's layout: refused, saying what they hold."""
        from rclpy.serialization import deserialize_message

        from pftc_interfaces.msg import SurfaceStages
        log = self.get_logger()
        try:
            msg = deserialize_message(raw, SurfaceStages)
        except Exception:                 # rclpy's RMWError: not a SurfaceStages at all
            log.error('surface_stages bytes that are no SurfaceStages message: ignored',
                      throttle_duration_sec=1.0)
            return
        if not self._other_timing(msg.period, msg.substeps):
            log.error(f'surface stages with {len(msg.stage_effective)} values (expected '
                      f'{self.substeps * 24}, finite): ignored', throttle_duration_sec=1.0)

    def air_of(self, scenario):
        """The scenario's turbulence, one period at a time (aircraft.turbulence.FlightGusts, the
        air the batch simulator flies), or None for still air; refused on the linear plant."""
        if scenario.turbulence.quiet:
            return None
        if self.config.kind != 'sixdof':
            raise ParameterError(f'parameter scenario_file: {scenario.path} has turbulence, '
                                 f'which the 6-DOF flies (plant:=sixdof); the linear plant '
                                 f'flies still air')
        return FlightGusts(scenario.turbulence, self.plant, self.period)

    def step(self, stages, position_end):
        if self.rk4_map is not None:
            M_x, M_u = self.rk4_map
            self.x = self.x @ M_x + stages.reshape(1, -1) @ M_u
        else:
            gust = None if self.gusts is None else self.gusts.next()[None]
            self.x = plant_rk4(self.plant, self.x, stages, None, self.period / self.substeps,
                               gust)
        self.position = position_end
        self.k += 1
        if self.plant.outside_domain(self.x)[0]:
            self.diverged = (self.k * self.period, self.plant.domain_reason(self.x[0]))
            self.get_logger().error(f'aircraft lost: it left the model domain at '
                                    f'{self.diverged[0]:.2f} s: {self.diverged[1]}; stopping')
            self.exit_status = LOST_AIRCRAFT
            self.finish()
            return
        self.publish()
        self.write_progress()        # here too: a busy executor may delay the kick timer
        if self.n_steps is not None and self.k >= self.n_steps:
            self.finish()

    def on_stages(self, raw):
        if self.waiting:
            return
        received = raw
        msg, raw = take_raw(raw, self.stage_values.layout)
        if msg is not None and not tail_whole(raw, self.stage_values.layout):
            msg = None
        if msg is None:
            self._stages_of_other_sizes(raw)
            return
        k = record_period(msg, self.period)
        if not self.in_stages.admit(received, k):
            return
        checked = self._check(msg, raw)    # (stages, the positions at their end)
        if checked is None:
            return
        if self.config.mode == 'lockstep' and self.finished is None and k == self.k:
            self.take_lockstep(k, msg, raw, checked)
            return
        self.send_telemetry(k, msg, raw)  # also of the last period, after the run's end
        if self.finished is not None or self.config.mode == 'lockstep':
            return              # lockstep: a repeat of an earlier period, or ahead of us
        self.latest, self.latest_k = checked, k
        if not self.loop_closed:
            self.loop_closed = True
            self.get_logger().info('the loop answered period 0: the wall clock runs')

    def take_lockstep(self, k, msg, raw, checked):
        """Lockstep, the stages of the period the plant waits at: step (the next state goes
        out to the lanes first), then the period's telemetry to the listeners, whose publish
        is then off the loop's path. Paced (ahead): the telemetry at once, the step once the
        listeners catch up (on_progress)."""
        now = time.monotonic()
        if self.started is None:
            self.started, self.started_cpu = self.last_publish, time.process_time()
        if k > self.telemetry_k:          # not a repeat
            self.cycle_counts[bisect_left(self.cycle_edges, now - self.last_publish)] += 1
        if self.ahead():
            self.send_telemetry(k, msg, raw)
            if self.pending is None:
                self.paused += 1
            self.pending = checked            # on_progress steps once the listeners catch up
            return
        state = self.state_bytes
        self.step(*checked)
        self.send_telemetry(k, msg, raw, state)

    def ahead(self) -> bool:
        """Lockstep with listeners: the next state would be more than pace_window periods
        ahead of the slowest listener (one not heard from yet counts as at period 0)."""
        if not self.config.pace:
            return False
        heard = sorted(self.listeners.values())
        slowest = heard[0] if len(heard) >= self.config.pace else 0
        return self.k + 1 - slowest > self.config.window

    def on_progress(self, raw):
        from rclpy.serialization import deserialize_message

        from pftc_interfaces.msg import ListenerProgress
        try:
            msg = deserialize_message(raw, ListenerProgress)
        except Exception:                 # rclpy's RMWError: bytes that are no such message
            self.get_logger().error('listener_progress that is no ListenerProgress: ignored',
                                    throttle_duration_sec=1.0)
            return
        k = period_index(msg.header.stamp, self.period)
        inbox = self.in_progress.get(msg.listener)
        if inbox is None:
            inbox = self.auth.inbox(self.progress_topic, msg.listener)
            if not inbox.admit(raw, k):
                return                    # a listener is known only once its tag verifies
            self.in_progress[msg.listener] = inbox
        elif not inbox.admit(raw, k):
            return
        self.listeners[msg.listener] = k
        if self.pending is not None and self.finished is None and not self.ahead():
            stages, self.pending = self.pending, None
            self.step(*stages)

    def on_wall_step(self):
        if self.finished is not None or self.waiting or not self.loop_closed:
            return
        if self.latest_k != self.k:     # its own stages did not come in time: marked
            self.held[self.k] = True
            self.marked['held'] += 1
            if len(self.held) > 400:
                self.held.pop(next(iter(self.held)))
        if self.latest is None:         # no stages yet: the surfaces at trim
            self.step(np.zeros((1, self.substeps, 4, 6)), self.position)
        else:
            self.step(*self.latest)


def read_progress(path):
    """(simulated s, period, state) from a plant's progress_file (PlantNode.write_progress),
    or None while there is none or it cannot be read."""
    try:
        sim, k, state = Path(path).read_text().split()
        return float(sim), int(k), state
    except (OSError, ValueError):
        return None


def _grid_point_of(model, grid_file):
    """The grid point whose model is this one (same checksum), or None."""
    if not Path(grid_file).is_file():
        return None
    try:
        grid = load_flight_grid(grid_file)
    except ModelError:
        return None
    return next((p for p in grid if p.model.checksum() == model.checksum()), None)


def main(args=None):
    return run(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
