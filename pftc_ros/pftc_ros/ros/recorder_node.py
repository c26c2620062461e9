"""pftc-recorder: records a run of the graph and prints its Table 2/3 metrics at the end.

Subscribes to `telemetry` (pftc_interfaces/Telemetry: one message per control period with the
state, reference, commands, surface positions and faults), keyed by control period, and
appends each to the sample stream beside `record_file` (run.npz -> run.samples,
pftc_ros.sim.record) the moment it arrives: a recorder that
is killed leaves every sample up to its death on disk (pftc_ros.sim.record.load_record reads the
stream), and one restarted on the same record_file goes on appending. On shutdown (end of run,
Ctrl-C, SIGTERM) it writes the record, `record_file` (.npz: t, y, y_ref, u_cmd, delta,
effectiveness, attitude; empty when nothing came), and, with a scenario file, prints the
metrics table (pftc_ros.sim.metrics, as pftc-report). Periods a topic did not deliver stay NaN in
the record, and a warning counts them and says when. A write the disk refuses (full, failing)
ends the recorder with exit status 1: the stream keeps every whole row up to it, and the
message names the file and the command that makes the record once there is room.
It also writes the flight as a rosbag2 bag (MCAP) beside the record, as the messages come
(run.npz -> run_bag/: pftc_ros.ros.flight_bag).

    pftc-recorder --recover STREAM RECORD [--scenario FILE]   the record of a stream, after a death
                                                              (and its bag completed, if there)
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node

from admire_sim_ros.aircraft.sixdof import SixDofAdmire
from admire_sim_ros.files import write_failure
from admire_sim_ros.ros.graph.flight_auth import FlightAuth, RefusalLedger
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
from admire_sim_ros.scenario import Scenario, ScenarioError, load_scenario
from pftc_ros.ros.flight_bag import attach_bag
from pftc_ros.sim.bag import BagError, bag_path, finish_bag
from pftc_ros.sim.record import (
    RecordError,
    StreamWriter,
    finish,
    load_stream,
    missing,
    recover_hint,
    stream_held,
    stream_path,
    to_record,
)

#: The flight's topics, each published by one node of a graph (telemetry, which the recorder
#: listens to, and aero_state: the plant; then the sensors, controller and actuators); the
#: recorder reports another publisher on any of them
FLIGHT_TOPICS = ('telemetry', 'aero_state', 'measured_state', 'surface_commands',
                 'surface_stages')
#: exit status of a recorder whose record marks periods flown on held or late stages, or with
#: a lane late (realtime): the flight is whole, but not that of a loop that answered in time
MARKED_RUN = 4
#: the topics of the nodes launch.sh may respawn (sensors, controller, actuators; never the
#: plant, which is the flight)
RESPAWNED_TOPICS = ('measured_state', 'surface_commands', 'surface_stages')
#: the node name the graph gives an endpoint whose node it no longer knows (seen for the old
#: endpoint of a SIGKILLed, respawned actuators node)
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's parameters, checked."""

    record_file: str            # .npz; the sample stream beside it (.samples)
    scenario: Scenario | None   # for the metrics (None: scenario_file '')
    label: str                  # the run's name in the metrics table
    aero_schedule: str          # the 6-DOF's aero schedule file ('': the linear plant)
    grace: float                # wall s (respawn_grace)
    period: float               # s, the control period
    key: bytes | None           # the run's key (None: unauthenticated by permission)


def read_config(node) -> RecorderConfig:
    """Declare the recorder's parameters and check them (ParameterError naming the one
    refused)."""
    record_file = check_output(node, 'record_file', declare(
        node, 'record_file', 'reports/run.npz', 'where the record goes (.npz; the sample '
        'stream beside it, .samples)'))
    _, scenario = declare_scenario(node, 'scenario YAML for the metrics ("" for none)',
                                   optional=True)
    label = declare(node, 'label', 'ROS graph', 'name of the run in the metrics table')
    aero_schedule = declare(node, 'aero_schedule_file', '', 'the 6-DOF\'s aero schedule when '
                            'the plant is the 6-DOF: the metrics end with its criteria ("" for '
                            'the linear plant)')
    grace = declare(node, 'respawn_grace', 0.0, 'wall s a second endpoint of one node name (or '
                    'of a node the graph no longer names) may stay on the topic of a node that '
                    'may be respawned before it counts as a rival publisher (launch.sh '
                    '--respawn: 30; 0: at once)', low=0.0, high=3600.0)
    rate, _ = declare_timing(node, scenario)
    return RecorderConfig(record_file, scenario, label, aero_schedule, grace, 1.0 / rate,
                          declare_key(node))


class RecorderNode(Node):
    #: the recorder ends the process itself when its stream cannot be written (a full disk)
    done = False

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self.config = c = read_config(self)
        self.record_file, self.stream_file = c.record_file, stream_path(c.record_file)
        self.closed = checking()             # only checking the parameters: no file
        if self.closed:
            return
        self.stream = self.open_stream()
        self.auth = FlightAuth(self, c.key)
        self.wire()
        self.exit_status = 0
        self.foreign = None            # (topic, publishers) of a topic more than one publishes
        self.doubled = {}              # topic -> wall s since which a node name publishes twice

    def open_stream(self) -> StreamWriter:
        """The sample stream (a record_file whose stream cannot be written is a parameter
        error)."""
        try:
            return StreamWriter(self.stream_file, self.config.period)
        except (OSError, RecordError) as exc:
            raise ParameterError(f'parameter record_file: {exc}') from None

    def wire(self):
        """The telemetry (and the bag), every node's tagged refusal counts (flight_auth
        .RefusalLedger: the run's summary), and the watch on the flight topics' publishers."""
        from rclpy.clock import Clock, ClockType
        subscribe_telemetry(self, self.on_telemetry, self.config.period, self.auth,
                            taken=attach_bag(self))
        self.ledger = RefusalLedger(self, self.auth)
        self.create_timer(1.0, self.check_publishers,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def check_publishers(self):
        """Each flight topic has one publisher in a graph; a second one (another controller or
        aircraft in this namespace, a hand-made publisher) is reported, for information: the
        flight tags (ros.graph.flight_auth) are what keeps a publisher without the run's key
        out, and count its attempts. With respawn_grace (launch.sh --respawn), two endpoints
        of one node name on a topic of a node that may be respawned count once they have both
        been there that long (a respawned node's old one goes within it); otherwise, and on
        the plant's topics always (a second graph in the same domain and namespace), at
        once."""
        import time
        if self.foreign is not None:
            return
        now = time.monotonic()
        for topic in FLIGHT_TOPICS:
            infos = self.get_publishers_info_by_topic(topic)
            if len(infos) < 2:
                self.doubled.pop(topic, None)
                continue
            each = [f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos]
            names = sorted(set(each))
            # a dead node's endpoint may also lose its node's name before it goes
            named = [n for n in names if not n.endswith(UNKNOWN_NODE)]
            if len(named) <= 1 and topic in RESPAWNED_TOPICS and \
                    now - self.doubled.setdefault(topic, now) < self.config.grace:
                continue
            self.foreign = (topic, len(infos))
            who = ', '.join(n + (f' x{each.count(n)}' if each.count(n) > 1 else '') for n in names)
            self.get_logger().warning(f'{len(infos)} publishers on {topic} ({who}): only '
                                      f'messages tagged with the run\'s key are taken')
            return

    def refusal_summary(self) -> dict:
        """{(topic, reason): count} over every node, the recorder's own included, from the
        nodes' tagged reports (not /diagnostics, which anyone in the domain can write)."""
        return self.ledger.summary()

    def lane_summary(self):
        """(what the lanes did, one line or ''; the vote-outs and rejoins as 'time|event|lane'
        strings; the periods marked late or held, a line or '') from the record's lane series
        (SurfaceStages' lane block, the plant's marks)."""
        import numpy as np

        from admire_sim_ros.ros.graph.messages import MARK_HELD, MARK_LANE_LATE, MARK_STAGES_LATE
        try:
            rec = to_record(*load_stream(self.stream_file))
        except (OSError, RecordError):
            return '', [], ''
        lanes = rec['lanes']
        framed = lanes[np.isfinite(lanes[:, 0]) & (lanes[:, 0] > 0)]
        events, words = [], []
        n = int(framed[:, 0].max()) if len(framed) else 0
        t = rec['t']
        for j in range(n if n > 1 else 0):
            inside = lanes[:, 1 + j]
            known = np.flatnonzero(np.isfinite(inside))
            for a, b in zip(known[:-1], known[1:]):
                if inside[a] == 1 and inside[b] == 0:
                    events.append(f'{t[b]:.2f}|out|{j + 1}')
                    words.append(f'lane {j + 1} voted out at {t[b]:.2f} s')
                elif inside[a] == 0 and inside[b] == 1:
                    events.append(f'{t[b]:.2f}|rejoin|{j + 1}')
                    words.append(f'lane {j + 1} rejoined at {t[b]:.2f} s')
        text = ''
        if n > 1:
            missing = int(np.sum(np.any(framed[:, 4:4 + n] == 1, axis=1)))
            text = (f'{n} lanes voted; ' + ('; '.join(words) if words else 'every lane in the '
                    'vote throughout') + f'; periods with a lane\'s command missing at the '
                    f'vote: {missing}')
        marks = np.nan_to_num(lanes[:, 7]).astype(int)
        held = int(np.sum(marks & MARK_HELD > 0))
        late = int(np.sum(marks & MARK_STAGES_LATE > 0))
        lane_late = int(np.sum(marks & MARK_LANE_LATE > 0))
        marked = ''
        if held or late or lane_late:
            marked = (f'periods flown on held stages: {held}, with stages that came late: '
                      f'{late}, with a lane late: {lane_late} (the record\'s lanes[:, 7] marks '
                      f'them): the record is not the flight of a healthy loop')
        return text, events, marked

    def on_telemetry(self, f):
        """One period's Frame (messages.frame_of of the telemetry), appended to the stream; a
        write that fails (a full disk, a device error) ends the recorder (stream_failed)."""
        if self.done:
            return
        try:
            self.append(f)
        except OSError as exc:
            self.stream_failed(exc)

    def stream_failed(self, exc):
        """The stream cannot be written: say which file, what it keeps and how to go on, and
        end with exit status 1 (launch.sh then stops the graph: a flight nobody records is no
        run). The rows written before stay, whole (StreamWriter)."""
        why = write_failure(self.stream_file, exc)
        self.get_logger().error(f'the sample stream cannot be written: {why}; '
                                f'{stream_held(self.stream_file)} kept in it; the recorder '
                                f'stops (exit status 1)')
        self.exit_status, self.done = 1, True

    def append(self, f):
        """The rows of one period's Frame, to the stream."""
        k = int(round(f.t / self.config.period))
        w = self.stream.write
        w('state', int(round(f.state_t / self.config.period)), (*f.y, *f.attitude, f.airspeed))
        if not f.frame:
            if f.marks:                   # realtime: flown on held stages, none came
                w('lanes', k, (np.nan,) * 7 + (f.marks,))
            return                        # the state alone
        w('lanes', k, (f.lanes, *f.lane_in, *f.lane_check, f.marks))
        w('y_ref', k, f.reference)
        w('u_cmd', k, f.command)
        w('delta', k, f.position)
        w('effectiveness', k, f.effectiveness)

    def arrays(self):
        """The record so far, read back from the stream (None before the first state)."""
        rec = to_record(*load_stream(self.stream_file))
        return rec if len(rec['t']) else None

    def missing(self, rec) -> dict:
        return missing(rec)

    def sixdof_linearisation(self):
        """(A_12, B_12) of the 6-DOF at trim when aero_schedule_file names it (its criteria end
        the metrics), else None; a schedule that cannot be read is said, and the metrics end
        with the linear status line."""
        if not self.config.aero_schedule:
            return None
        try:
            model = SixDofAdmire(self.config.aero_schedule)
            return model.linearise(model.trim())
        except (OSError, ValueError, KeyError) as exc:
            print(f'pftc-recorder: aero_schedule_file {self.config.aero_schedule}: {exc}; the '
                  f'6-DOF criteria are not judged', flush=True)
            return None

    def close(self):
        if self.closed:
            return
        self.closed = True
        self.stream.close()
        self.flight_bag.close()
        refused = self.refusal_summary()
        import numpy as np
        extra = {'refusals': np.array([f'{t}|{r}|{n}' for (t, r), n in sorted(refused.items())],
                                      dtype=str)}
        lanes_text, lane_events, marked = self.lane_summary()
        extra['lane_events'] = np.array(lane_events, dtype=str)
        try:
            finish(self.stream_file, self.record_file, self.config.scenario, self.config.label,
                   extra=extra, linearisation=self.sixdof_linearisation())
        except OSError as exc:           # a full disk: the record cannot be written
            why = write_failure(self.record_file, exc)
            print(f'pftc-recorder: the record was not written: {why}; '
                  f'{recover_hint(self.stream_file, self.record_file)}', flush=True)
            self.exit_status = 1
        if lanes_text:
            print(f'pftc-recorder: {lanes_text}', flush=True)
        if marked:
            print(f'pftc-recorder: WARNING: {marked}', flush=True)
            self.exit_status = self.exit_status or MARKED_RUN
        if refused:
            per_topic = {}
            for (topic, reason), n in sorted(refused.items()):
                per_topic.setdefault(topic, []).append(f'{n} {reason}')
            print(f'pftc-recorder: flight messages refused (not signed with the run\'s key, or '
                  f'replayed): {sum(refused.values())}: ' + '; '.join(
                      f'{t}: {", ".join(v)}' for t, v in per_topic.items()), flush=True)
        else:
            print('pftc-recorder: flight messages refused: none', flush=True)
        if self.foreign is not None:
            # informative: the flight tags decide what is taken (a publisher without the run's
            # key moves nothing, and its messages are counted above); a second publisher is a
            # stale endpoint of a respawned node, a listener's tool, or a key holder's
            print(f'pftc-recorder: note: {self.foreign[1]} publishers on {self.foreign[0]} '
                  f'(only messages tagged with the run\'s key are taken)', flush=True)


def recover(argv) -> int:
    """pftc-recorder --recover STREAM RECORD [--scenario FILE]: the record made from the
    stream, and the bag beside it completed. Exit 0 complete, 1 periods missing or the record
    or the bag could not be written (a full disk: the message says so; the record is made
    without the bag), 2 a usage error or a stream that cannot be read."""
    import argparse
    parser = argparse.ArgumentParser(prog='pftc-recorder --recover',
                                     description='the record (.npz) of a sample stream')
    parser.add_argument('stream')
    parser.add_argument('record')
    parser.add_argument('--scenario', default='')
    parser.add_argument('--label', default='ROS graph')
    a = parser.parse_args(argv)
    try:
        scenario = load_scenario(a.scenario) if a.scenario else None
        bag_failed = False
        if bag_path(a.record).is_dir():
            try:
                done = finish_bag(bag_path(a.record)) or 'complete'
                print(f'pftc-recorder: bag {bag_path(a.record)}: {done}', flush=True)
            except OSError as exc:       # the record is made all the same
                bag_failed = True
                print(f'pftc-recorder: bag not completed: '
                      f'{write_failure(bag_path(a.record), exc)}', file=sys.stderr, flush=True)
        status = finish(a.stream, a.record, scenario, a.label)
        return max(status, 1) if bag_failed else status
    except (RecordError, ScenarioError, BagError) as exc:
        print(f'pftc-recorder: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:               # the record cannot be written (a full disk)
        print(f'pftc-recorder: the record was not written: {write_failure(a.record, exc)}; '
              f'{recover_hint(a.stream, a.record)}', file=sys.stderr)
        return 1


def main(args=None):
    argv = sys.argv if args is None else args
    if len(argv) > 1 and argv[1] == '--recover':
        return recover(argv[2:])
    return run(RecorderNode, args, drain=True)


if __name__ == '__main__':
    raise SystemExit(main())
