"""admire-actuators: the six control-surface actuators and their faults as a ROS 2 node.

Commands in (pftc_interfaces/SurfaceCommands on `surface_commands`, rad), for each control
period: the faults active at that period are switched, the lag 1/(tau s + 1) with the +-limit
(and rate limit) is integrated over the period, and the effective deflections at the RK4
stages go to the plant (`surface_stages`, which also carries the command, the controller's
reference, the positions at the period's start and the faults in force: the plant's telemetry
is made of them), and the faults in force on `fault_state` whenever they change (transient
local). The physics is admire_sim_ros.actuators, as in the batch simulator.

Restart: the surfaces' positions live in the plant (the simulated world; it publishes them on
`surface_positions` with each state). A node that joins a flight in progress (its first command
is for a period k > 0: it was restarted, or started late) takes the surfaces from there, the
positions stamped k ... k + JOIN_WINDOW and inside the surfaces' limits, before it answers;
it waits for them up to `restart_wait` s of wall time (lockstep: the plant waits too), then
starts from trim, saying so. So a killed and restarted actuators node continues the flight
where the surfaces are, with no jump of every surface in one period from trim.

Faults: the node applies only the list the fault injector publishes on `fault_commands` (the
injector owns every fault of a run, the scenario file's included; the scenario file here gives
the actuator model only). Every list is decoded and checked with the same validator as a
request (faults_from_fault_list); a list that fails is refused and logged, and the last good
list stays in force. With `key_file` (the run's key, as the injector's) a list must also carry
a tag that verifies with the key and a sequence number newer than the last applied: a list
from anyone else in the ROS domain is refused, logged and reported on /diagnostics (ERROR).
Without a key file the node refuses to start unless `allow_unauthenticated:=true`. With
wait_for_fault_list (default) the first command is answered only once a list has arrived, so
a scheduled fault is never missed.

Watchdog (safety in depth, behind the controller's own): once commands have flowed, no valid
command for `command_timeout` s of wall time (with lanes, and the vote's deadline: a vote waits
that long for a lane gone silent) trips it - an ERROR on /diagnostics and in the log
('actuator watchdog: ...', which launch.sh reports) - and the surfaces HOLD the last command
(fail-fixed), through the actuator model (lag, limits; failed surfaces stay as their faults
have them). Why hold and not a safe deflection such as the trim (zero command): ADMIRE is
unstable in pitch, and the last command is the one that balanced the aircraft at its last
state; going to the trim deflection takes that balancing moment away at once. Measured in
realtime mode on Scenario 1 with the controller killed 1 s after the reference step (alpha
5 deg): surfaces to trim, the aircraft left the model's domain (alpha 20 deg) 1.2 s later;
holding, it stayed inside for the whole 1.1 s a restarted controller needed to take over.
In realtime mode the node steps the surfaces itself every control period while tripped. In
lockstep mode simulated time stands still without commands (the plant waits for stages), so
nothing moves (the plant re-publishes its state and the surface positions, which a restarted
controller takes over from). The first command that comes ends it (diagnostics OK). The time
this process itself did not run (stopped, or starved: a tick more than `command_timeout` s
after the one before) does not count: the commands that came meanwhile are queued behind the
tick.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node

from admire_sim_ros.actuators import (
    ActuatorParams,
    FaultSchedule,
    FaultSpecError,
    FaultState,
    actuator_stages,
)
from admire_sim_ros.fault_auth import check_fault_list
from admire_sim_ros.ros.graph.flight_auth import FlightAuth
from admire_sim_ros.ros.graph.messages import (
    StagesOut,
    commands_layout,
    commands_of,
    fault_state_msg,
    faults_from_fault_list,
    period_index,
    record_period,
    set_time,
    stages_layout,
    stages_tail,
    surfaces_of,
    take,
)
from admire_sim_ros.ros.graph.params import (
    declare,
    declare_key,
    declare_mode,
    declare_scenario,
    declare_timing,
)
from admire_sim_ros.ros.graph.runner import run
from admire_sim_ros.ros.graph.topics import Answers, PeersReady, flight_qos, latched_qos
from admire_sim_ros.ros.lane_vote import LaneVote
from admire_sim_ros.voting import LATCH, lane_faults_of, lane_type

#: periods after a joining node's first command that the surface positions it takes may be
#: stamped (realtime: the plant steps on while the command travels)
JOIN_WINDOW = 100


@dataclass(frozen=True)
class ActuatorsConfig:
    """The actuators node's parameters, checked (SI units and radians)."""

    model: ActuatorParams       # the scenario's actuator model (lag, limits, rate limit)
    wait_for_list: bool         # the first command is answered once the injector's list is in
    rate: float                 # Hz, the control rate (the scenario's)
    substeps: int               # RK4 steps per control period
    mode: str                   # lockstep or realtime
    command_timeout: float      # wall s without a command before the watchdog trips
    restart_wait: float         # wall s a node joining a flight waits for the surface positions
    lanes: int                  # lanes whose commands are voted (1: surface_commands, no vote)
    lane_deadline: float        # wall s a period's vote waits for the lanes (0: the mode's)
    lane_latch: int             # the vote-out that latches a lane out for the flight (0: none)
    key: bytes | None           # the run's key (None: unauthenticated by permission)


def read_config(node) -> ActuatorsConfig:
    """Declare the actuators' parameters and check them (ParameterError naming the one
    refused)."""
    _, scenario = declare_scenario(node, 'scenario YAML: the actuator model (its faults reach '
                                   'this node through the fault injector)')
    wait_for_list = declare(node, 'wait_for_fault_list', True, 'answer the first '
                            'command only once the fault injector\'s list has arrived')
    rate, substeps = declare_timing(node, scenario)
    mode = declare_mode(node)
    command_timeout = declare(node, 'command_timeout', 0.5, 'wall s without a '
                              'surface command before the watchdog trips (the '
                              'surfaces hold the last command)', low=0.001, high=3600.0)
    restart_wait = declare(node, 'restart_wait', 1.0, 'wall s a node joining a flight '
                           'in progress waits for the plant\'s surface positions '
                           'before starting from trim', low=0.0, high=3600.0)
    lanes = declare(node, 'lanes', 1, 'sensing-and-control lanes whose commands are '
                    'voted per surface and period (1: surface_commands, no vote; 2, 3: '
                    'lane<i>/surface_commands, voting.Voter)', low=1, high=3)
    lane_deadline = declare(node, 'lane_deadline', 0.0, 'wall s the vote of a period '
                            'waits for the lanes after the first one\'s command (0: '
                            'the mode\'s: lockstep 1.0, realtime 0.003)', low=0.0,
                            high=10.0)
    lane_latch = declare(node, 'lane_latch', LATCH, 'the vote-out of the flight that '
                         'latches a lane out (it then comes back only if no lane is left in '
                         'the vote; 0: none, every lane agreeing again rejoins)', low=0,
                         high=1000)
    return ActuatorsConfig(scenario.actuators, wait_for_list, rate, substeps, mode,
                           command_timeout, restart_wait, lanes, lane_deadline, lane_latch,
                           declare_key(node))


class ActuatorsNode(Node):
    def __init__(self, **kwargs):
        super().__init__('actuators', **kwargs)
        self.config = c = read_config(self)
        self.period = 1.0 / c.rate
        self._start_flight()
        self._wire()

    def _start_flight(self):
        """The state before the first command: no faults (until the injector's list comes),
        the surfaces at trim, the watchdog not armed."""
        self.last_sequence = 0
        self.schedule = FaultSchedule([()], self.period)
        self.have_fault_list = False
        self.refused_lists = 0
        self.faults = FaultState(1)
        self.delta = np.zeros((1, 6))
        self.lane_block = (1, (1, 0, 0), (0, 0, 0), 0)   # the stages' lane block (one lane)
        self.commands_layout = commands_layout()
        self.stages_out = StagesOut(stages_layout(self.config.substeps), self.period)
        self.position = None           # (period, positions rad) latest from the plant
        self.joined = None             # wall time a joining node first had a command
        self.seen_k = -1               # the latest period commanded: the aircraft's time
        self.last_command_wall = None          # wall time of the last valid command
        self.last_command = np.zeros(6)
        self.last_reference = np.zeros(2)
        self.published_faults = None           # the fault state last sent on fault_state
        self.tripped = False
        self.trips = 0
        self.last_tick_wall = None             # wall time of the watchdog's last tick

    def _wire(self):
        """The publishers (the stages sealed with the run's key), the subscriptions (the
        commands as bytes, ros.cdr: no message objects on the loop; with lanes, the vote's)
        and the watchdog's wall-clock timer."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType

        from pftc_interfaces.msg import FaultList, SurfaceCommands, SurfacePositions, SurfaceStages
        from pftc_interfaces.msg import FaultState as FaultStateMsg
        c, qos = self.config, flight_qos()
        self.auth = FlightAuth(self, c.key)
        self.pub_stages = self.create_publisher(SurfaceStages, 'surface_stages', qos)
        self.seal = self.auth.sealer(self.pub_stages).seal
        self.pub_faults = self.create_publisher(FaultStateMsg, 'fault_state', latched_qos())
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.peers_stages = PeersReady(self.pub_stages, 1)
        # a repeated command: the same stages
        self.answers = Answers(self.pub_stages.publish, self, self.period, 'surface command',
                               lockstep=c.mode == 'lockstep', tagged=c.key is not None)
        self.sub_faults = self.create_subscription(FaultList, 'fault_commands',
                                                   self.on_fault_list, latched_qos())
        # where the surfaces are (the plant's), for joining a flight in progress; dropped once
        # this node follows commands (one message less per period)
        self.sub_positions = self.create_subscription(SurfacePositions, 'surface_positions',
                                                      self.on_positions, latched_qos(),
                                                      raw=True)
        self.in_positions = self.auth.inbox(self.sub_positions.topic_name)
        tick = self.period if c.mode == 'realtime' else min(0.05, c.command_timeout / 2)
        self.create_timer(tick, self.on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        if c.lanes > 1:
            self.vote_lanes = LaneVote(self, SurfaceCommands, qos)
        else:
            sub = self.create_subscription(SurfaceCommands, 'surface_commands', self.on_command,
                                           qos, raw=True)
            self.in_commands = self.auth.inbox(sub.topic_name)

    def close(self):
        """At the end (ros.runner): what the vote saw, with lanes."""
        if self.config.lanes > 1 and hasattr(self, 'vote_lanes'):
            self.get_logger().info(f'lanes: {self.vote_lanes.summary()}')

    def report(self, level: int, message: str):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        arr = DiagnosticArray()
        # the aircraft's time: the latest period commanded (0 before any command: a node that
        # joins a flight knows its time only from the first command it sees)
        set_time(arr.header.stamp, max(self.seen_k, 0) * self.period)
        arr.status = [DiagnosticStatus(level=bytes([level]), name=self.get_fully_qualified_name(),
                                       message=message[:300], hardware_id='pftc')]
        self.pub_diag.publish(arr)

    def refuse_list(self, why: str):
        self.refused_lists += 1
        text = (f'fault_commands refused ({why[:200]}); the {len(self.schedule.faults[0])} '
                f'fault(s) in force stay')
        self.get_logger().error(text)
        self.report(2, text)

    def authentic(self, msg):
        """None for a list tagged with the key and newer than the last applied, else why not."""
        if self.config.key is None:
            return None
        reason = check_fault_list(self.config.key, self.sub_faults.topic_name, msg)
        if reason is not None:
            return reason
        if msg.sequence <= self.last_sequence:
            return (f'sequence: {msg.sequence} is not newer than the last applied '
                    f'({self.last_sequence}): a replayed list')
        return None

    def on_fault_list(self, msg):
        """The fault injector's list, in force from the next control period on (each fault at
        the first period at or after its start). A list that is not authentic (with a key) or
        does not pass the validator is refused, logged, reported on /diagnostics and counted;
        the one in force stays."""
        try:
            reason = self.authentic(msg)
            if reason is not None:
                self.refuse_list(reason)
                return
            faults = faults_from_fault_list(msg, self.config.model.limit)
        except FaultSpecError as exc:
            self.refuse_list(str(exc))
            return
        except Exception as exc:                     # never let a message take the node down
            self.refuse_list(f'not understood: {type(exc).__name__}: {str(exc)[:200]}')
            return
        if self.config.key is not None:
            self.last_sequence = msg.sequence
        lane_entries = [f for f in faults.values() if lane_type(f.type) is not None]
        faults = {i: f for i, f in faults.items() if lane_type(f.type) is None}
        beyond = [f for f in lane_entries if lane_type(f.type)[0] >= self.config.lanes]
        if beyond:
            lanes = sorted({lane_type(f.type)[0] + 1 for f in beyond})
            self.get_logger().warning(
                f'{len(beyond)} lane fault entries in the list for lane(s) '
                f'{", ".join(map(str, lanes))}: this graph flies {self.config.lanes} '
                f'lane(s) (launch.sh --lanes), ignored')
        if self.config.lanes > 1:
            self.vote_lanes.set_faults(lane_faults_of(lane_entries, self.config.lanes))
        self.schedule.set_faults(0, list(faults.values()), self.faults, self.delta,
                                 self.last_k + 1)
        self.have_fault_list = True
        self.get_logger().info(f'{len(faults)} fault(s) from the injector in force from period '
                               f'{self.last_k + 1}')
        self.report(0, f'{len(faults)} fault(s) from the injector in force')

    def decode_command(self, raw, inbox):
        """(period, command, reference) of a command taken on `inbox`'s topic, or None
        (refused: logged, or counted by the inbox)."""
        msg = take(raw, self.commands_layout)
        try:
            if msg is None:
                raise ValueError('not of the SurfaceCommands layout')
            command, reference = commands_of(msg)
        except ValueError as exc:
            self.get_logger().error(f'surface command refused: {exc}',
                                    throttle_duration_sec=1.0)     # a burst: one a second
            return None
        k = record_period(msg, self.period)
        if not inbox.admit(raw, k):
            return None
        self.auth.stamp = k * self.period
        if not self.answers.reach.beyond(k):        # the aircraft's time (diagnostics' stamps)
            self.seen_k = max(self.seen_k, k)
        return k, command, reference

    def on_command(self, raw):
        taken = self.decode_command(raw, self.in_commands)
        if taken is None or not self.ready(taken[0]):
            return
        self.follow(*taken)

    def ready(self, k) -> bool:
        """Whether a command of period k can be followed now: the plant listens and the fault
        list is in (the first command), the surfaces are known (joining a flight)."""
        if self.last_k < 0 and not (self.peers_stages() and
                                    (self.have_fault_list or not self.config.wait_for_list)):
            if not self.have_fault_list and self.config.wait_for_list:
                self.get_logger().info('waiting for the fault injector\'s list on '
                                       'fault_commands (wait_for_fault_list)', once=True)
            return False     # the plant does not listen yet, or no fault list; it comes again
        if self.last_k < 0 and k > 0 and not self.take_over(k):
            return False     # joining a flight: waiting for the surface positions
        if self.sub_positions is not None:
            self.destroy_subscription(self.sub_positions)
            self.sub_positions = None
        return True

    def follow(self, k, command, reference):
        """Follow the command of period k (the lane's, or the vote's): integrate and publish
        the period's stages, or answer a repeat with the same stages."""
        self.last_command_wall = time.monotonic()
        if self.tripped:
            self.tripped = False
            if self.config.mode == 'realtime':
                self.last_k = min(self.last_k, k - 1)      # the plant's count, not ours
            text = f'actuator watchdog: surface commands back at period {k}; following them'
            self.get_logger().info(text)
            self.report(0, text)
        if self.answers.repeat(k):
            return                                  # this period is done already
        self.last_command, self.last_reference = command, reference
        self.advance(k, command, reference)

    def on_positions(self, raw):
        from rclpy.serialization import deserialize_message

        from pftc_interfaces.msg import SurfacePositions
        try:
            msg = raw if not isinstance(raw, bytes) else deserialize_message(raw,
                                                                             SurfacePositions)
        except Exception:                 # rclpy's RMWError: no SurfacePositions
            self.get_logger().error('surface_positions that are no SurfacePositions: ignored',
                                    throttle_duration_sec=1.0)
            return
        k = period_index(msg.header.stamp, self.period)
        if not self.in_positions.admit(raw, k):
            return
        try:
            self.position = (k, surfaces_of(msg, self.config.model.limit))
        except ValueError as exc:
            self.get_logger().error(f'surface positions refused: {exc}',
                                    throttle_duration_sec=1.0)

    def take_over(self, k) -> bool:
        """Joining a flight at period k: the surfaces from the positions on surface_positions
        stamped k ... k + JOIN_WINDOW periods (True; later ones are not the plant's at this
        point of the flight), or wait for them (False) up to restart_wait, then from trim."""
        now = time.monotonic()
        if self.joined is None:
            self.joined = now
        if self.position is not None and k <= self.position[0] <= k + JOIN_WINDOW:
            self.delta[0] = self.position[1]
            text = (f'joined the flight at period {k}: surfaces from surface_positions at '
                    f'period {self.position[0]}')
        elif now - self.joined < self.config.restart_wait:
            return False
        else:
            text = (f'joined the flight at period {k} without the surface positions after '
                    f'{self.config.restart_wait:g} s: surfaces from trim')
            self.get_logger().warning(text)
            self.report(1, text)
            return True
        self.get_logger().info(text)
        self.report(0, text)
        return True

    @property
    def last_k(self) -> int:
        """The last period integrated (-1: none yet)."""
        return self.answers.k

    @last_k.setter
    def last_k(self, k: int):
        self.answers.k = k

    def on_watchdog(self):
        """Trips when commands stop (see the module's doc); while tripped, steps the surfaces
        with the last command (realtime). Not armed before the first command."""
        now = time.monotonic()
        gap = None if self.last_tick_wall is None else now - self.last_tick_wall
        self.last_tick_wall = now
        if self.last_command_wall is None:
            return
        if gap is not None and gap > self.config.command_timeout and not self.tripped:
            # this process did not run for longer than the timeout (stopped, or starved of
            # the CPU): the commands that came meanwhile are queued behind this tick, so the
            # time it did not run does not count against them
            self.last_command_wall += gap
            self.get_logger().warning(f'the actuators did not run for {gap:.2f} s: the '
                                      f'commands that came meanwhile are taken first')
            return
        timeout, why = self.watchdog_timeout()
        if not self.tripped and now - self.last_command_wall > timeout:
            self.tripped = True
            self.trips += 1
            action = ('surfaces holding the last command' if self.config.mode == 'realtime' else
                      'simulated time waits; surfaces where they are')
            text = (f'actuator watchdog: no surface command for {timeout:g} s{why} '
                    f'(after period {self.last_k}): {action}')
            self.get_logger().error(text)
            self.report(2, text)
        if self.tripped and self.config.mode == 'realtime':
            self.advance(self.last_k + 1, self.last_command, self.last_reference)

    def watchdog_timeout(self) -> tuple:
        """(wall s without a command that trip the watchdog, what it is made of, for its
        message): command_timeout, and with lanes the vote's deadline besides - a vote waits
        up to that long for a lane gone silent (lockstep: 1 s, above command_timeout) while
        the other lanes' commands are in, which is no loss of the commands."""
        timeout = self.config.command_timeout
        if self.config.lanes == 1:
            return timeout, ''
        deadline = self.vote_lanes.deadline
        return timeout + deadline, (f' (command_timeout {timeout:g} s and the vote\'s deadline '
                                    f'{deadline:g} s)')

    def advance(self, k, command, reference):
        """Integrate the surfaces over period k with `command` (rad) and publish the stages
        (with the command, the `reference` it tracks, the positions at the period's start and
        the faults in force), stamped k; the fault state when it changed."""
        for j in range(self.last_k + 1, k + 1):
            self.schedule.apply(j, self.faults, self.delta)
        self.last_k = k
        t = k * self.period
        position = self.delta[0].copy()
        c = self.config
        stages, self.delta = actuator_stages(self.delta, self.faults.surface_command(command[None]),
                                             c.model, self.faults.stuck, self.period / c.substeps,
                                             c.substeps)
        # the stages as bytes (ros.cdr), one buffer refilled each period
        f = self.faults
        self.answers.answer(k, self.seal(k, self.stages_out.fill(
            int(round(t * 1e9)), f.effectiveness[0], stages[0], self.delta[0], command,
            reference, position, f, stages_tail(*self.lane_block))))
        state = self.stages_out.fault_bytes()
        if state != self.published_faults:
            self.published_faults = state
            self.pub_faults.publish(fault_state_msg(self.faults, t))   # stamped this period


def main(args=None):
    return run(ActuatorsNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
