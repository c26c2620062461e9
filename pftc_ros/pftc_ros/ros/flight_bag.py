"""The recorder's rosbag2 bag of the flight (pftc_ros.sim.bag, beside the record: run.npz ->
run_bag/): what the recorder takes, as it takes it.

Topics: `telemetry`, every message the recorder takes (the bytes it checked and recorded, so
that the bag and run.npz hold the same periods), and the run's event topics, which change now
and then: `fault_commands` (the injector's signed list), `fault_state`, `flight_condition`
(both transient local) and `/diagnostics`. Not the loop's own topics (aero_state,
measured_state, surface_commands, surface_stages): their content of each period is in the
telemetry, and a listener of theirs would count among the subscribers the plant and the
controller wait for before the first period (wait_for_subscribers), and cost their publishers
its share of every period (bench/hop_bench.py).

The recorder's record does not depend on the bag: a write that fails (a full disk) stops the
bag with an error in the log and leaves the record going on; launch.sh's end
(pftc_ros.cli.run_outputs) then finds the bag short of the record's periods.
"""
from __future__ import annotations

import json
from pathlib import Path

from admire_sim_ros.files import failure_words
from pftc_ros.sim.bag import BagWriter, bag_path, message_definition, qos_yaml

#: (topic, message type, QoS kind) of the event topics the bag also holds
EVENT_TOPICS = (('fault_commands', 'pftc_interfaces/msg/FaultList', 'latched'),
                ('fault_state', 'pftc_interfaces/msg/FaultState', 'latched'),
                ('flight_condition', 'pftc_interfaces/msg/FlightCondition', 'latched'),
                ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'events'))
TELEMETRY = 'pftc_interfaces/msg/Telemetry'


def _share(package: str) -> Path:
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(package))


def read_msg(package: str, name: str) -> str:
    """The text of a message type's .msg file, as installed (share/<package>/msg/)."""
    return (_share(package) / 'msg' / f'{name}.msg').read_text()


def type_hash(msgtype: str) -> str:
    """The type's RIHS01 hash, from the type description rosidl installs beside its .msg."""
    package, _, name = msgtype.split('/')
    data = json.loads((_share(package) / 'msg' / f'{name}.json').read_text())
    return next(h['hash_string'] for h in data['type_hashes'] if h['type_name'] == msgtype)


def _profile(qos) -> dict:
    """A QoS profile (rclpy) as pftc_ros.sim.bag.qos_yaml takes it."""
    return {'history': qos.history.name.lower(), 'depth': qos.depth,
            'reliability': qos.reliability.name.lower(),
            'durability': qos.durability.name.lower(),
            'deadline': qos.deadline.nanoseconds, 'lifespan': qos.lifespan.nanoseconds,
            'liveliness': qos.liveliness.name.lower(),
            'liveliness_lease_duration': qos.liveliness_lease_duration.nanoseconds,
            'avoid_ros_namespace_conventions': qos.avoid_ros_namespace_conventions}


class FlightBag:
    """The bag a node (the recorder) writes: each topic's channel made at its first message,
    with the QoS its publishers offer (as `ros2 bag record` notes them) and its definition."""

    def __init__(self, node, folder):
        self.node = node
        self.writer = BagWriter(folder, library='pftc-recorder (mcap-python)')
        self.channels = {}             # resolved topic -> channel id
        self.telemetry_topic = node.resolve_topic_name('telemetry')
        self.clock_ns = 0              # the flight's time: the latest telemetry's stamp
        self.failed = ''               # why the bag stopped ('' while it goes on)
        self.count = 0

    def telemetry(self, raw: bytes, t: float):
        """A telemetry message taken by the recorder (its bytes; t its period's start, s)."""
        self.clock_ns = max(self.clock_ns, int(round(t * 1e9)))
        self._write(self.telemetry_topic, TELEMETRY, raw)

    def subscribe_events(self):
        """Raw subscriptions to EVENT_TOPICS (latched ones transient local, as published)."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile

        from admire_sim_ros.ros.graph.topics import latched_qos
        from pftc_interfaces.msg import FaultList, FaultState, FlightCondition
        classes = {'FaultList': FaultList, 'FaultState': FaultState,
                   'FlightCondition': FlightCondition, 'DiagnosticArray': DiagnosticArray}
        for topic, msgtype, kind in EVENT_TOPICS:
            qos = latched_qos() if kind == 'latched' else QoSProfile(depth=100)
            name = self.node.resolve_topic_name(topic)
            self.node.create_subscription(
                classes[msgtype.rsplit('/', 1)[1]], topic,
                lambda raw, name=name, msgtype=msgtype: self._write(name, msgtype, raw), qos,
                raw=True)

    def _channel(self, topic: str, msgtype: str) -> int:
        infos = self.node.get_publishers_info_by_topic(topic)
        qos = qos_yaml([_profile(i.qos_profile) for i in infos])
        definition = message_definition(msgtype, read_msg)
        channel = self.writer.add_topic(topic, msgtype, definition, qos, type_hash(msgtype))
        self.channels[topic] = channel
        return channel

    def _write(self, topic: str, msgtype: str, raw: bytes):
        if self.failed:
            return
        try:
            channel = self.channels.get(topic)
            if channel is None:
                channel = self._channel(topic, msgtype)
            self.writer.write(channel, self.clock_ns, raw)
            self.count += 1
        except Exception as exc:      # the bag stops; the record the recorder keeps goes on
            self.failed = _failure(exc)
            self.node.get_logger().error(
                f'bag {self.writer.folder}: writing {topic} failed ({self.failed}); the bag '
                f'stops here, after {self.count} messages (the record goes on)')

    def close(self):
        """Complete the bag's file and its metadata.yaml (a failure is logged: launch.sh's end
        completes what can be)."""
        try:
            self.writer.close()
        except Exception as exc:
            self.node.get_logger().error(f'bag {self.writer.folder}: closing it failed '
                                         f'({_failure(exc)})')


def attach_bag(node):
    """Open the bag of node.record_file for `node` (the recorder; node.flight_bag), subscribe
    it to the event topics, and return its telemetry hook for subscribe_telemetry. A folder
    that cannot be written is a parameter error naming it (the node does not start)."""
    from admire_sim_ros.ros.graph.params import ParameterError
    folder = bag_path(node.record_file)
    try:
        node.flight_bag = FlightBag(node, folder)
    except OSError as exc:
        raise ParameterError(f'parameter record_file: its bag {folder}: {exc}') from None
    node.flight_bag.subscribe_events()
    return node.flight_bag.telemetry


def _failure(exc: Exception) -> str:
    """What failed, in words: a failed write as the system names it (files.failure_words),
    anything else with its exception's name."""
    if isinstance(exc, OSError) and exc.errno is not None:
        return failure_words(exc)
    return f'{type(exc).__name__}: {exc}'
