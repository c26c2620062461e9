"""pftc-controller: the passive fault-tolerant controller u = K_e int e + K_x x as a ROS 2 node.

Loads a gains file (refusing a model-checksum mismatch or a failed certificate), follows the
reference schedule of the scenario file (or, with reference_source:=topic, the latest
`reference_command`, pftc_interfaces/ReferenceCommand: alpha and beta in rad from trim, tagged
with the run's key; the pftc-reference command sends one), and for
each `measured_state` (one per control period in lockstep) publishes the commanded deflections
and the reference they track on `surface_commands` (pftc_interfaces/SurfaceCommands, rad, same
stamp). The control law is pftc_ros.control_law, as in the batch
simulator. Watchdog: if no measurement arrives for `watchdog_timeout` s of wall time, it holds
the last command, reports ERROR on /diagnostics, and resumes when data returns.

Bumpless restart: a controller whose first measurement is of a period after 0 joins a flight
in progress (it was restarted). It waits (at most `restart_wait` s of wall time) for the
surface positions on `surface_positions` (the plant's, with each state it publishes; transient
local) and initialises its integrator from them (ControlLaw.initialise), so that its
first command continues the deflections the aircraft has instead of jumping to xi = 0. The
timing (control rate) is the scenario file's.

A gain schedule (pftc-gain-schedule/1, verified against `grid_file`) is flown on the flight
condition the plant reports on `flight_condition`: K is interpolated there (the schedule's
bilinear law) and the node answers no measurement before it knows the condition; a condition
outside the grid is refused (logged) and the gain in use kept.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.node import Node

from admire_sim_ros.aircraft.flight_envelope import load_flight_grid
from admire_sim_ros.aircraft.linear_model import ModelError, load_model
from admire_sim_ros.aircraft.sixdof import loop_bank_from_euler
from admire_sim_ros.ros.graph.cdr import stamp_ns, stamp_s
from admire_sim_ros.ros.graph.flight_auth import FlightAuth
from admire_sim_ros.ros.graph.messages import (
    aero_array,
    aero_layout,
    commands_layout,
    fill_commands,
    period_index,
    record_period,
    set_time,
    surfaces_of,
    take,
)
from admire_sim_ros.ros.graph.params import (
    ParameterError,
    declare,
    declare_key,
    declare_mode,
    declare_timing,
)
from admire_sim_ros.ros.graph.runner import run
from admire_sim_ros.ros.graph.topics import Answers, PeersReady, flight_qos, latched_qos
from admire_sim_ros.scenario import Scenario, ScenarioError, load_scenario
from pftc_ros.control_law import ControlLaw
from pftc_ros.reference import check_reference
from pftc_ros.synthesis.gains import SCHEDULE_FORMAT, GainsFileError, load_gain_schedule, load_gains
from pftc_ros.synthesis.sixdof_loop import ANTI_WINDUP, gains_structure, is_sixdof_design


@dataclass(frozen=True)
class ControllerConfig:
    """The controller's parameters, checked, and the design and scenario they load."""

    gains_file: str
    grid_file: str
    gains: object               # the gains file flown (GainsFile), or the gain schedule
    schedule: object | None     # the gain schedule (None: one gain)
    K0: np.ndarray              # the gain to start with (a schedule's: at its design point)
    sixdof: bool                # a 6-DOF PFTC (pftc_ros.synthesis.sixdof_loop)
    structure: object | None    # its loop structure (None: the linear PFTC's)
    scenario: Scenario
    period: float               # s, the scenario's control period
    watchdog_timeout: float     # wall s
    wait_for: int               # subscribers to surface_commands before period 0
    reference_source: str       # scenario | topic
    restart_wait: float         # wall s
    lane: int                   # 0: the graph has one lane
    lockstep: bool
    key: bytes | None           # the run's key (None: unauthenticated by permission)


def read_config(node) -> ControllerConfig:
    """Declare the controller's parameters, check them and load what they name
    (ParameterError naming the one refused)."""
    gains_file = declare(node, 'gains_file', 'config/gains/pftc_theorem1.json',
                         'gains file written by pftc-design')
    model_file = declare(node, 'model_file', 'config/admire/admire_linear.json',
                         'the linear model the gains must have been designed for (the '
                         '6-DOF PFTC: config/admire/admire_sixdof_design.json)')
    scenario_file = declare(node, 'scenario_file', 'config/scenarios/scenario1.yaml',
                            'scenario YAML: reference schedule, limits, anti-windup')
    timeout = declare(node, 'watchdog_timeout', 0.5, 'wall s without a measurement before '
                      'the watchdog holds the command', low=0.001, high=3600.0)
    wait_for = declare(node, 'wait_for_subscribers', 1, 'answer the first measurement only '
                       'when this many nodes subscribe to surface_commands', low=0, high=100)
    source = declare(node, 'reference_source', 'scenario', 'scenario: the scenario file\'s '
                     'schedule; topic: the latest reference_command (ReferenceCommand, alpha '
                     'and beta in rad from trim, tagged with the run\'s key)',
                     choices=('scenario', 'topic'))
    restart_wait = declare(node, 'restart_wait', 1.0, 'wall s a controller joining a flight in '
                           'progress waits for the surface positions to start from', low=0.0,
                           high=60.0)
    lane = declare(node, 'lane', 0, 'the lane this controller is (launch.sh --lanes: 1 ... 3; '
                   '0: the graph has one lane); a lane joining a flight equalises its '
                   'integrator from the voted command in force (the stages), not from the '
                   'surface positions', low=0, high=3)
    grid_file = declare(node, 'grid_file', 'config/admire/admire_linear_grid.json',
                        'flight grid a gain schedule must have been designed on')
    for name, value in (('gains_file', gains_file), ('model_file', model_file),
                        ('scenario_file', scenario_file)):
        if not Path(value).is_file():
            raise ParameterError(f'parameter {name!r}: file {value!r} not found')
    gains, schedule, K0, sixdof, structure = load_design(gains_file, model_file, grid_file)
    try:
        scenario = load_scenario(scenario_file)
    except ScenarioError as exc:
        raise ParameterError(str(exc)) from None
    rate, _ = declare_timing(node, scenario)
    return ControllerConfig(gains_file, grid_file, gains, schedule, K0, sixdof, structure,
                            scenario, 1.0 / rate, timeout, wait_for, source, restart_wait, lane,
                            declare_mode(node) == 'lockstep', declare_key(node))


def load_design(gains_file, model_file, grid_file) -> tuple:
    """(gains, schedule, K0, sixdof, structure) of a gains file: a gain schedule verified
    against the grid; or one gain, designed for the model, whose proof is checked at every
    grid point when the grid is at hand (else at its design point; the node logs it), with
    the loop structure of a 6-DOF PFTC. ParameterError for a file that is refused."""
    try:
        if _is_schedule(gains_file):
            if not Path(grid_file).is_file():
                raise ParameterError(f'parameter \'grid_file\': file {grid_file!r} not found')
            schedule = load_gain_schedule(gains_file, load_flight_grid(grid_file))
            dp = schedule.payload['design_point']
            return schedule, schedule, schedule.gain_at(dp['mach'], dp['altitude_m']), False, \
                None
        model = load_model(model_file)
        grid = load_flight_grid(grid_file) if Path(grid_file).is_file() else None
        gains = load_gains(gains_file, model, grid=grid)
    except (GainsFileError, ModelError) as exc:
        raise ParameterError(str(exc)) from None
    if not is_sixdof_design(model):
        return gains, None, gains.K, False, None
    try:
        return gains, None, gains.K, True, gains_structure(model, gains)
    except ValueError as exc:
        raise ParameterError(f'gains file {gains_file!r}: {exc}') from None


def control_law(c: ControllerConfig) -> ControlLaw:
    """The controller's law: the gain to start with, the scenario's limit and anti-windup (a
    6-DOF PFTC: its own anti-windup and loop structure)."""
    s = c.scenario
    return ControlLaw(np.asarray(c.K0)[None], c.period, s.actuators.limit, 1,
                      anti_windup=ANTI_WINDUP if c.sixdof else s.anti_windup,
                      tracking_time=s.tracking_time, structure=c.structure)


class ControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        self.config = c = read_config(self)
        self.period, self.scenario = c.period, c.scenario
        self.law, self.schedule = control_law(c), c.schedule    # the core: law and schedule
        self.start_state()
        self.auth = FlightAuth(self, c.key)
        self.wire_loop(c)
        self.wire_inputs(c)
        self.log_design(c)

    def start_state(self):
        """What the controller knows before its first measurement."""
        self.position = None           # the latest surface positions (rad), for a restart
        self.position_k = -1           # their period
        self.in_positions = None       # their Inbox
        self.joined = None             # wall time a restarted controller first saw a state
        self.seen_k = -1               # the latest period measured: the aircraft's time
        self.condition = None          # (mach, altitude_m) the schedule is flying at
        self.warned_condition = False
        self.commanded = np.zeros(2)   # rad from trim: the reference_command in force
        self.first_k = None            # the first period this controller answered
        self.last_cmd = None
        self.last_wall = time.monotonic()
        self.stale = False

    def wire_loop(self, c: ControllerConfig):
        """The loop's topics: measured_state in, surface_commands out (their re-publication and
        the watchdog's), and the surface positions (a lane's: the stages) to start from."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType

        from pftc_interfaces.msg import AeroState, SurfaceCommands, SurfacePositions
        qos = flight_qos()
        self.pub_cmd = self.create_publisher(SurfaceCommands, 'surface_commands', qos)
        self.seal = self.auth.sealer(self.pub_cmd).seal
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # as bytes (ros.cdr): no message objects on the loop
        sub = self.create_subscription(AeroState, 'measured_state', self.on_measurement, qos,
                                       raw=True)
        self.in_measured = self.auth.inbox(sub.topic_name)
        self.measurement_layout = aero_layout()
        self.command_buffer = commands_layout().buffer()
        # needed only to start from (destroyed once the actuators follow: one message less per
        # period)
        if c.lane:
            self.subscribe_stages()
        else:
            self.sub_positions = self.create_subscription(SurfacePositions, 'surface_positions',
                                                          self.on_position, latched_qos(),
                                                          raw=True)
        if not c.lane:
            self.in_positions = self.auth.inbox(self.sub_positions.topic_name)
        self.peers = PeersReady(self.pub_cmd, c.wait_for)
        # a re-publication: the same command
        self.answers = Answers(self.pub_cmd.publish, self, self.period, 'measured_state',
                               lockstep=c.lockstep, tagged=c.key is not None)
        # the watchdog runs on wall time even with use_sim_time: a stalled graph stops /clock
        self.create_timer(min(c.watchdog_timeout / 2, 0.1), self.on_watchdog,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def wire_inputs(self, c: ControllerConfig):
        """The inputs besides the loop: the flight condition (a gain schedule) and the
        operator's reference_command (reference_source:=topic). A reference command's tag has
        the stamp in ns as its period: each is taken once, only if newer than the last taken
        and than this node, and not more than a minute ahead of its clock
        (flight_auth.Inbox's clock)."""
        if c.schedule is not None:
            from pftc_interfaces.msg import FlightCondition
            sub = self.create_subscription(FlightCondition, 'flight_condition',
                                           self.on_condition, latched_qos(), raw=True)
            self.in_condition = self.auth.inbox(sub.topic_name)
        if c.reference_source == 'topic':
            from pftc_interfaces.msg import ReferenceCommand
            sub = self.create_subscription(ReferenceCommand, 'reference_command',
                                           self.on_reference, flight_qos(), raw=True)
            self.in_reference = self.auth.inbox(sub.topic_name, repeats=False,
                                                clock=time.time_ns)

    def log_design(self, c: ControllerConfig):
        """The gains flown and their proof, in the log (a 6-DOF PFTC: its set-point trim)."""
        proof = c.gains.proof
        self.get_logger().info(f'{c.gains.name} ({c.gains.method}, gamma {c.gains.gamma:.4f}) '
                               f'from {c.gains_file}; its LMI proof re-checked at '
                               f'{proof.vertices_checked} vertices (smallest margin '
                               f'{proof.min_margin:.2e})')
        if proof.vertices_skipped:
            self.get_logger().warning(f'{proof.vertices_skipped} vertices of the proof not '
                                      f'checked: grid_file {c.grid_file!r} not found')
        if c.sixdof:
            st = self.law.structure
            band = 'always' if math.isinf(st.trim_band) else \
                f'while beta is within {st.trim_band:.0%} of its reference'
            where = ('its setpoint_trim' if 'setpoint_trim' in c.gains.payload else
                     'the defaults (the gains file has no setpoint_trim)')
            self.get_logger().info(f'6-DOF PFTC: bank and alpha integrated, beta by set-point; '
                                   f'set-point trim from {where}: rate {st.trim_rate:g} 1/s, '
                                   f'authority +-{st.trim_limit:.0%}, integrating {band}')

    def on_measurement(self, raw):
        self.last_wall = time.monotonic()
        msg = take(raw, self.measurement_layout)
        if msg is None:
            self.get_logger().error('measured_state of an unexpected layout: ignored',
                                    throttle_duration_sec=1.0)
            return
        ns = stamp_ns(msg)
        k = record_period(msg, self.period)
        if not self.in_measured.admit(raw, k):
            return
        self.auth.stamp = k * self.period
        if not self.answers.reach.beyond(k):        # the aircraft's time (diagnostics' stamps)
            self.seen_k = max(self.seen_k, k)
        if self.stale and k > self.last_k and (
                self.answers.reach.refuse(k, self, 'measured_state') or not self.resume(k, msg)):
            return           # a lane waiting for the voted command to equalise from
        if self.schedule is not None and self.condition is None:
            if not self.warned_condition:
                self.warned_condition = True
                self.diagnose(1, 'a gain schedule needs the flight condition: no control '
                                 'until one inside the grid arrives on flight_condition')
            return           # the plant will publish this state again
        if self.last_k < 0 and not self.peers():
            return           # not everyone listens yet; the plant will publish this state again
        if self.last_k < 0 and k > 0 and not self.take_over(k, msg):
            return           # a restart waiting for the surface positions
        if self.answers.repeat(k):
            return
        y = self.measurement(msg)
        if y is None:
            return
        r = self.reference(msg)
        u, _ = self.law.step(r, y[None])
        if self.last_k < 0:
            self.first_k = k
        # the bytes are what a re-publication or the watchdog sends again
        self.last_cmd = self.seal(k, fill_commands(self.command_buffer, u[0], r[0], ns))
        self.answers.answer(k, self.last_cmd)

    @property
    def last_k(self) -> int:
        """The last period answered (-1: none yet)."""
        return self.answers.k

    def on_position(self, raw):
        msg = _deserialize(raw, 'SurfacePositions')
        if msg is None:
            return
        k = period_index(msg.header.stamp, self.period)
        if not self.in_positions.admit(raw, k):
            return
        if self.last_k >= 0 and k >= self.last_k:
            # the actuators follow this controller's commands (they count it among the
            # listeners they wait for at the start): no need of the positions any more
            self.destroy_subscription(self.sub_positions)
            self.sub_positions = None
            return
        try:
            self.position = surfaces_of(msg, self.scenario.actuators.limit)
            self.position_k = k
        except ValueError as exc:
            self.get_logger().error(f'surface positions refused: {exc}',
                                    throttle_duration_sec=1.0)

    def subscribe_stages(self):
        """A lane's controller: the stages (the vote's command in force), to equalise from
        (on_stages)."""
        from pftc_interfaces.msg import SurfaceStages
        self.sub_positions = self.create_subscription(SurfaceStages, 'surface_stages',
                                                      self.on_stages, flight_qos(), raw=True)
        if self.in_positions is None:     # one inbox for all: no period taken before again
            self.in_positions = self.auth.inbox(self.sub_positions.topic_name)

    def on_stages(self, raw):
        """A lane's controller: the command in force (the vote's, which the stages carry), to
        equalise its integrator from when it joins a flight or resumes after a hold
        (bumpless)."""
        from admire_sim_ros.ros.graph.messages import stages_layout, take_raw
        msg, _ = take_raw(raw, stages_layout(self.scenario.integration_substeps))
        if msg is None:
            return
        k = record_period(msg, self.period)
        if not self.in_positions.admit(raw, k):
            return
        if self.last_k >= 0 and k >= self.last_k and not self.stale:
            self.destroy_subscription(self.sub_positions)      # following: not needed now
            self.sub_positions = None
            return
        command = np.array(msg['command'])
        if np.all(np.isfinite(command)):
            self.position, self.position_k = command, k

    def measurement(self, msg):
        """The design model's state from a measured_state message: [alpha, beta, p, q, r] and,
        for a 6-DOF PFTC, the bank it holds (sixdof.loop_bank from pitch and roll); None (and
        an error logged) when it cannot be used."""
        y = aero_array(msg)
        if self.config.sixdof:
            if not msg['full_state']:
                self.get_logger().error('the 6-DOF PFTC needs the full state (pitch, roll): '
                                        'measurement ignored', throttle_duration_sec=1.0)
                return None
            y = np.append(y, loop_bank_from_euler(msg['pitch'], msg['roll']))
        if not np.isfinite(y).all():
            self.get_logger().error('non-finite measurement ignored',
                                    throttle_duration_sec=1.0)     # a burst: one a second
            return None
        return y

    def reference(self, msg):
        """(1, 2) references [alpha, beta] (rad) at the message's time."""
        if self.config.reference_source == 'scenario':
            return self.scenario.reference([stamp_s(msg)])
        return self.commanded[None].copy()

    def take_over(self, k, msg, how='joined the flight') -> bool:
        """A controller joining a flight in progress at period k: initialise the integrator from
        the surface positions (a lane's: the voted command in force) (True), or wait for them
        (False) up to restart_wait, then start from xi = 0 (a lane resuming: from the
        integrator it had).

        A measurement of a period before the positions' is not answered (False): the flight
        has flown past it. In realtime a node that starts, or whose input comes back, can be
        handed at once every measurement the middleware held for it meanwhile; answering each
        would take the CPU from the other lanes when their answers are due (the loop's threads
        share one SCHED_FIFO priority, which does not time-slice), and equalising an older
        period from a later period's command would not be bumpless."""
        if self.position is not None and k < self.position_k:
            return False
        now = time.monotonic()
        if self.joined is None:
            self.joined = now
        if self.position is None and now - self.joined < self.config.restart_wait:
            return False
        y = self.measurement(msg)
        source = 'the voted command' if self.config.lane else 'the surface positions'
        if self.position is None:
            rest = 'integrator from zero' if self.last_k < 0 else 'integrator as it was'
            self.diagnose(1, f'{how} at period {k} without {source} after '
                             f'{self.config.restart_wait:g} s: {rest}')
        elif y is not None:
            r_f = None
            if self.config.reference_source == 'scenario':   # the lag is the scenario's: replay it
                r_f = self.law.replay_setpoint(self.scenario.reference(
                    np.arange(k) * self.period))[None]
            self.law.initialise(self.position[None], y[None], self.reference(msg), r_f)
            self.diagnose(0, f'{how} at period {k}: integrator initialised from {source} '
                             f'(bumpless)')
        return True

    def resume(self, k, msg) -> bool:
        """Measurements back after the watchdog's hold, at period k. A lane's controller has
        missed the periods the other lanes flew: like a restarted one it equalises its
        integrator from the voted command in force (take_over; the stages, subscribed again
        when it went stale), so that its command agrees with theirs again and it rejoins the
        vote (True once it answers again, False while it waits for the stages). One lane
        alone held the surfaces where its integrator is, and a lane that has not answered yet
        has nothing to equalise: they resume as they are."""
        equalise = self.config.lane and self.last_k >= 0
        if equalise and not self.take_over(k, msg, 'measurements back'):
            return False
        self.stale = False
        if not equalise:
            self.diagnose(0, 'measurements back; control resumed')
        return True

    def on_condition(self, raw):
        msg = _deserialize(raw, 'FlightCondition')
        if msg is None or not self.in_condition.admit(raw, period_index(msg.header.stamp,
                                                                          self.period)):
            return
        mach, altitude = float(msg.mach), float(msg.altitude_m)
        try:
            K = self.schedule.gain_at(mach, altitude)
        except (ValueError, TypeError) as exc:
            self.get_logger().error(f'flight condition Mach {mach} / {altitude} m refused: {exc}; '
                                    f'keeping the gain in use' if self.condition else
                                    f'flight condition Mach {mach} / {altitude} m refused: {exc}; '
                                    f'no control until a condition inside the grid arrives')
            return
        self.law.set_gain(K)
        self.condition = (mach, altitude)
        self.get_logger().info(f'scheduled gain at Mach {mach:g} / {altitude:g} m '
                               f'({msg.grid_point or "between grid points"})')

    def on_reference(self, raw):
        """An operator's reference (ReferenceCommand): taken when its tag verifies with the
        stamp in ns as its period (flight_auth.Inbox: once, newer than the last taken) and its
        values are accepted (pftc_ros.reference.check_reference); else refused, logged, and
        the reference in force kept."""
        msg = _deserialize(raw, 'ReferenceCommand')
        if msg is None:
            self.get_logger().error('reference_command that is no ReferenceCommand: ignored',
                                    throttle_duration_sec=1.0)
            return
        stamp = msg.header.stamp
        if not self.in_reference.admit(raw, stamp.sec * 1_000_000_000 + stamp.nanosec):
            return
        try:
            self.commanded = check_reference(msg.alpha, msg.beta)
        except ValueError as exc:
            self.get_logger().error(f'reference_command refused: {exc}; the reference in force '
                                    f'kept', throttle_duration_sec=1.0)
            return
        self.get_logger().info(f'reference_command taken: alpha {math.degrees(msg.alpha):g} deg, '
                               f'beta {math.degrees(msg.beta):g} deg from trim')

    def on_watchdog(self):
        timeout = self.config.watchdog_timeout
        if not self.stale and time.monotonic() - self.last_wall > timeout:
            self.stale = True
            self.diagnose(2, f'no measurement for {timeout} s: holding the last command')
            if self.config.lane:    # the other lanes fly on: back at any later period
                self.answers.reach.forget()
                if self.last_k >= 0:                 # to equalise from when they are back
                    self.position, self.joined = None, None
                    if self.sub_positions is None:
                        self.subscribe_stages()
        if self.stale and self.last_cmd is not None:
            self.pub_cmd.publish(self.last_cmd)

    def diagnose(self, level, message):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        arr = DiagnosticArray()
        # the aircraft's time: the latest period measured (0 before any measurement: a node
        # that joins a flight knows its time only from the first state it sees)
        set_time(arr.header.stamp, max(self.seen_k, 0) * self.period)
        arr.status = [DiagnosticStatus(level=bytes([level]), name='pftc_controller',
                                       message=message, hardware_id='pftc')]
        self.pub_diag.publish(arr)
        if level:
            self.get_logger().warning(message)
        else:
            self.get_logger().info(message)


def _deserialize(raw, type_name):
    """The pftc_interfaces message `type_name` of raw bytes (a message object is returned as
    it is), or None for bytes that are no such message."""
    if not isinstance(raw, bytes):
        return raw
    from rclpy.serialization import deserialize_message

    import pftc_interfaces.msg
    try:
        return deserialize_message(raw, getattr(pftc_interfaces.msg, type_name))
    except Exception:                  # rclpy's RMWError
        return None


def _is_schedule(path) -> bool:
    import json
    try:
        return json.loads(Path(path).read_text()).get('format') == SCHEDULE_FORMAT
    except (OSError, ValueError, AttributeError):
        return False          # load_gains then says what is wrong with the file


def main(args=None):
    return run(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
