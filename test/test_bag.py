"""The recorder's rosbag2 bag (pftc_ros.sim.bag, pftc_ros.ros.flight_bag), read back with
rosbags: a reader of its own (its MCAP and CDR code, and the message types it builds from the
definitions in the bag, each checked against the type hash the bag carries), which opens the
bag folder through metadata.yaml as rosbag2 does. Every message is compared with what was sent
or with run.npz; a writer killed in flight leaves every message it wrote."""
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml

from pftc_ros.sim.bag import (
    BagWriter,
    bag_files,
    finish_bag,
    message_definition,
    qos_yaml,
    whole_records,
)

#: the keys rosbag2's metadata.yaml decoder (rosbag2_storage/yaml.hpp) reads at version 8
TOPIC_KEYS = {'name', 'type', 'serialization_format', 'offered_qos_profiles',
              'type_description_hash'}
BAG_KEYS = {'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
            'topics_with_message_count', 'compression_format', 'compression_mode',
            'relative_file_paths', 'files', 'custom_data', 'ros_distro'}


def read_bag(folder) -> dict:
    """{topic: [(log time ns, decoded message), ...]} of a bag folder, read with rosbags
    (types only from the bag's own definitions)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out = {}
    with AnyReader([folder], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
        out['_connections'] = {c.topic: c for c in reader.connections}
    return out


def check_metadata(folder, topics: dict):
    """metadata.yaml has what rosbag2 reads, and counts what the reader found."""
    info = yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert BAG_KEYS <= set(info) and info['version'] == 8 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == [p.name for p in bag_files(folder)]
    counts = {}
    for entry in info['topics_with_message_count']:
        assert TOPIC_KEYS <= set(entry['topic_metadata'])
        assert isinstance(entry['topic_metadata']['offered_qos_profiles'], str)
        assert entry['topic_metadata']['serialization_format'] == 'cdr'
        counts[entry['topic_metadata']['name']] = entry['message_count']
    found = {t: len(v) for t, v in topics.items() if not t.startswith('_')}
    assert {t: n for t, n in counts.items() if n} == found
    assert info['message_count'] == sum(found.values())
    return info


def _read_msg(package, name):
    from pftc_ros.ros.flight_bag import read_msg
    return read_msg(package, name)


def _telemetry(k: int, rng):
    """A Telemetry message of period k with random values where the flight puts numbers."""
    from pftc_interfaces.msg import Telemetry
    m = Telemetry()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 10_000_000, 1_000_000_000)
    m.header.frame_id = 'f' * (k % 3)            # strings of other lengths: the alignment
    m.state.alpha, m.state.beta, m.state.p = rng.normal(size=3)
    m.state.full_state = bool(k % 2)
    m.state.down = float(rng.normal())
    m.frame = True
    m.reference = rng.normal(size=2)
    m.command = rng.normal(size=6)
    m.position = rng.normal(size=6)
    m.faults.effectiveness = rng.uniform(size=6)
    m.faults.stuck = [bool(v) for v in rng.integers(0, 2, 6)]
    m.faults.active = ['RC outage'] * (k % 4)
    m.lanes, m.lane_in, m.marks = 3, [1, 0, 1], k % 8
    m.tag = rng.integers(0, 256, 16).astype(np.uint8)
    return m


def test_a_bag_reads_back_field_for_field_with_an_independent_reader(tmp_path):
    """Telemetry (nested messages, fixed arrays, strings and a string sequence before the
    tail) and DiagnosticArray (sequences of messages of strings): the definitions rosbag2
    would store, the hashes of the installed types, every field back as it was sent."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from pftc_ros.ros.flight_bag import type_hash
    rng = np.random.default_rng(7)
    folder = tmp_path / 'run_bag'
    w = BagWriter(folder)
    qos = qos_yaml([dict(history='keep_last', depth=1000, reliability='reliable',
                         durability='volatile', deadline=0, lifespan=0, liveliness='automatic',
                         liveliness_lease_duration=0, avoid_ros_namespace_conventions=False)])
    types = {'/uav1/telemetry': 'pftc_interfaces/msg/Telemetry',
             '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
    ch = {t: w.add_topic(t, m, message_definition(m, _read_msg), qos, type_hash(m))
          for t, m in types.items()}
    sent = {t: [] for t in types}
    for k in range(300):
        m = _telemetry(k, rng)
        w.write(ch['/uav1/telemetry'], k * 10_000_000, serialize_message(m))
        sent['/uav1/telemetry'].append(m)
        if k % 50 == 0:
            d = DiagnosticArray(status=[DiagnosticStatus(level=b'\x01', name=f'/n{k}',
                                                         message='x' * k,
                                                         values=[KeyValue(key='a', value='b')])])
            w.write(ch['/diagnostics'], k * 10_000_000, serialize_message(d))
            sent['/diagnostics'].append(d)
    w.close()
    got = read_bag(folder)
    check_metadata(folder, got)
    assert got['_connections']['/uav1/telemetry'].msgtype == 'pftc_interfaces/msg/Telemetry'
    qos_read = got['_connections']['/uav1/telemetry'].ext.offered_qos_profiles[0]
    assert qos_read.depth == 1000 and qos_read.reliability.name == 'RELIABLE'
    for (t, b), m in zip(got['/uav1/telemetry'], sent['/uav1/telemetry'], strict=True):
        assert t == m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        assert (b.header.stamp.sec, b.header.stamp.nanosec, b.header.frame_id) == \
            (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id)
        assert (b.state.alpha, b.state.beta, b.state.p, b.state.full_state, b.state.down) == \
            (m.state.alpha, m.state.beta, m.state.p, m.state.full_state, m.state.down)
        for name in ('reference', 'command', 'position', 'lane_in', 'tag'):
            np.testing.assert_array_equal(getattr(b, name), getattr(m, name), err_msg=name)
        np.testing.assert_array_equal(b.faults.effectiveness, m.faults.effectiveness)
        np.testing.assert_array_equal(b.faults.stuck, m.faults.stuck)
        assert list(b.faults.active) == list(m.faults.active)
        assert (b.lanes, b.marks) == (m.lanes, m.marks)
    for (_, b), m in zip(got['/diagnostics'], sent['/diagnostics'], strict=True):
        s, r = b.status[0], m.status[0]
        assert (s.name, s.message, s.values[0].key, s.values[0].value) == \
            (r.name, r.message, r.values[0].key, r.values[0].value)


def test_a_message_record_is_the_mcap_librarys_and_the_file_passes_its_checks(tmp_path):
    """The message record packed by the writer is byte for byte the mcap library's own, and
    the library's reader takes the file, its summary CRC checked."""
    from mcap.reader import make_reader
    from mcap.records import Message

    from pftc_ros.sim.bag import _record
    folder = tmp_path / 'b_bag'
    w = BagWriter(folder)
    c = w.add_topic('/t', 'std_msgs/msg/UInt32', 'uint32 data\n')
    before = w.pos
    w.write(c, 123_456_789, b'\x00\x01\x00\x00\x07\x00\x00\x00')
    w.close()
    data = bag_files(folder)[0].read_bytes()
    ours = data[before:before + 9 + 22 + 8]
    assert ours == _record(Message(channel_id=c, sequence=0, log_time=123_456_789,
                                   publish_time=123_456_789,
                                   data=b'\x00\x01\x00\x00\x07\x00\x00\x00'))
    with open(bag_files(folder)[0], 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 1
        assert summary.statistics.channel_message_counts == {c: 1}
        assert [m.log_time for _, _, m in reader.iter_messages()] == [123_456_789]


def test_a_definition_is_the_types_text_then_each_dependency_once():
    """As rosbag2 stores it: the root .msg, then behind a delimiter each type it uses, depth
    first and once (Header's Time after Header; FaultState, which Telemetry uses, once)."""
    text = message_definition('pftc_interfaces/msg/Telemetry', _read_msg)
    parts = text.split('\n' + '=' * 80 + '\n')
    assert parts[0] == _read_msg('pftc_interfaces', 'Telemetry')
    names = [p.split('\n', 1)[0] for p in parts[1:]]
    assert names == ['MSG: pftc_interfaces/AeroState', 'MSG: std_msgs/Header',
                     'MSG: builtin_interfaces/Time', 'MSG: pftc_interfaces/FaultState']
    assert parts[2].split('\n', 1)[1] == _read_msg('std_msgs', 'Header')


WRITER = '''
import os, signal, sys
from pftc_ros.sim.bag import BagWriter
w = BagWriter(sys.argv[1])
c = w.add_topic('/t', 'std_msgs/msg/UInt32', 'uint32 data\\n', '', '')
for k in range(2000):
    w.write(c, k * 10_000_000, b'\\x00\\x01\\x00\\x00' + k.to_bytes(4, 'little'))
    if k == int(sys.argv[2]):
        os.kill(os.getpid(), signal.SIGKILL)
'''


def _killed_writer(folder, at: int):
    out = subprocess.run([sys.executable, '-c', WRITER, str(folder), str(at)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == -signal.SIGKILL, out.stderr


def test_a_killed_writer_leaves_every_message_it_wrote(tmp_path):
    """SIGKILL right after message 777: the file holds messages 0 ... 777 and no footer; a
    reader that needs the footer refuses it until finish_bag completes it; then all 778 read
    back in order, metadata.yaml counting them; finishing it again changes nothing."""
    from rosbags.highlevel import AnyReaderError
    folder = tmp_path / 'killed_bag'
    _killed_writer(folder, 777)
    path = bag_files(folder)[0]
    _, records = whole_records(path)
    assert sum(type(r).__name__ == 'Message' for r in records) == 778
    with pytest.raises(AnyReaderError, match="end magic"):
        read_bag(folder)
    assert '778 whole messages kept' in finish_bag(folder)
    got = read_bag(folder)
    assert [m.data for _, m in got['/t']] == list(range(778))
    assert [t for t, _ in got['/t']] == [k * 10_000_000 for k in range(778)]
    check_metadata(folder, got)
    before = path.read_bytes()
    assert finish_bag(folder) == '' and path.read_bytes() == before


def test_a_bag_that_cannot_be_completed_on_a_full_disk_stays_as_its_writer_left_it(
        tmp_path, monkeypatch):
    """finish_bag on a full disk (the completed copy's write fails with ENOSPC): the error goes
    on to the caller, the file is byte for byte what the killed writer left, no temporary file
    is left in the folder, and it completes once there is room."""
    import errno

    from mcap.writer import Writer
    folder = tmp_path / 'full_bag'
    _killed_writer(folder, 50)
    path = bag_files(folder)[0]
    before = path.read_bytes()
    names = sorted(p.name for p in folder.iterdir())

    def full(*_args, **_kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    with monkeypatch.context() as m:
        m.setattr(Writer, 'finish', full)
        with pytest.raises(OSError) as exc:
            finish_bag(folder)
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(path)
    assert path.read_bytes() == before and sorted(p.name for p in folder.iterdir()) == names
    assert '51 whole messages kept' in finish_bag(folder)


def test_a_record_cut_short_is_dropped_and_the_rest_kept(tmp_path):
    """A death in the middle of a write (the file's last bytes missing): the message cut
    short is dropped, every whole one before it kept."""
    folder = tmp_path / 'cut_bag'
    _killed_writer(folder, 99)
    path = bag_files(folder)[0]
    os.truncate(path, path.stat().st_size - 5)
    finish_bag(folder)
    assert [m.data for _, m in read_bag(folder)['/t']] == list(range(99))


def test_a_file_cut_anywhere_reads_back_its_whole_records(tmp_path):
    """A disk that fills in the middle of a record can cut the file at any byte: wherever it
    stops (every offset through the last three records and the first bytes), the records
    before the cut are read back and nothing else is raised."""
    from pftc_ros.sim.bag import BagError, whole_records
    folder = tmp_path / 'whole_bag'
    _killed_writer(folder, 20)
    path = bag_files(folder)[0]
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    seen = set()
    for n in list(range(0, 64)) + list(range(len(data) - 200, len(data))):
        cut.write_bytes(data[:n])
        try:
            _, records = whole_records(cut)
        except BagError:
            assert n < 64, n           # only a file cut within its first bytes has no header
            continue
        seen.add(sum(type(r).__name__ == 'Message' for r in records))
    assert max(seen) == 20 and len(seen) >= 3, seen


def test_a_bag_left_empty_or_never_started_becomes_an_empty_bag(tmp_path):
    """A recorder killed before its file's first record (an empty file), or one that never
    started (no file): launch.sh's check makes each an empty bag that readers open, and says
    so."""
    from pftc_ros.cli.run_outputs import check_bag
    empty = tmp_path / 'empty_bag'
    empty.mkdir()
    (empty / 'empty_bag_0.mcap').write_bytes(b'')
    assert 'not closed by the recorder' in check_bag(empty, None)[0]
    none = tmp_path / 'none_bag'
    none.mkdir()
    assert 'no bag' in check_bag(none, None)[0]
    for folder in (empty, none):
        assert {t: v for t, v in read_bag(folder).items() if not t.startswith('_')} == {}
        check_metadata(folder, {})


def test_a_second_writer_on_a_bag_adds_the_next_file(tmp_path):
    """A recorder restarted on the same record: the bag goes on in <bag>_1.mcap, and
    metadata.yaml lists both files, counting both."""
    folder = tmp_path / 'run_bag'
    _killed_writer(folder, 9)
    w = BagWriter(folder)
    c = w.add_topic('/t', 'std_msgs/msg/UInt32', 'uint32 data\n', '', '')
    w.write(c, 10 * 10_000_000, b'\x00\x01\x00\x00' + (10).to_bytes(4, 'little'))
    w.close()
    finish_bag(folder)
    assert [p.name for p in bag_files(folder)] == ['run_bag_0.mcap', 'run_bag_1.mcap']
    got = read_bag(folder)
    assert [m.data for _, m in got['/t']] == list(range(11))
    check_metadata(folder, got)


def _stamp_s(h):
    return h.stamp.sec + h.stamp.nanosec * 1e-9


def assert_bag_matches_record(folder, rec, telemetry: str = '/telemetry', short: int = 0):
    """Every telemetry message of the bag (read with rosbags) equals run.npz's row of its
    period, bit for bit: t, y, attitude, y_ref, u_cmd, delta, effectiveness; the bag holds
    every period of the record (the last `short` may be missing: a recorder killed between
    the two writes)."""
    got = read_bag(folder)
    check_metadata(folder, got)
    msgs = got[telemetry]
    n = len(rec['t'])
    assert n - short <= len(msgs) <= n
    for i, (t, m) in enumerate(msgs):
        k = int(round(_stamp_s(m.header) / 0.01))
        assert k == i and t == k * 10_000_000
        s = m.state
        np.testing.assert_array_equal(rec['y'][k], [s.alpha - s.alpha_trim, s.beta, s.p, s.q, s.r])
        np.testing.assert_array_equal(rec['attitude'][k], [s.roll, s.pitch, s.yaw, s.airspeed])
        if m.frame:
            for name, values in (('y_ref', m.reference), ('u_cmd', m.command),
                                 ('delta', m.position), ('effectiveness', m.faults.effectiveness)):
                np.testing.assert_array_equal(rec[name][k], values, err_msg=name)
    return got


def test_the_recorder_bags_the_flight_and_the_bag_equals_the_record(ctx, config_dir, tmp_path):
    """Scenario 1 through the graph in one process: the recorder's bag holds every period's
    telemetry, equal to run.npz, and the run's events: the injector's list with the
    scenario's elevon outage, the fault state at 10 s, the flight condition, diagnostics."""
    from test_graph import run_graph

    from pftc_ros.sim.record import load_record
    plant, _, _ = run_graph(ctx, config_dir, tmp_path, 20.0,
                            on_end=lambda nodes, executor: nodes[0].close())
    assert plant.done
    rec = load_record(tmp_path / 'run.npz')
    assert len(rec['t']) == 2001
    got = assert_bag_matches_record(tmp_path / 'run_bag', rec)
    lists = got['/fault_commands']
    assert sorted(lists[-1][1].types) == ['outage'] * 4
    assert list(lists[-1][1].start) == [10.0] * 4
    # the actuators' fault state changes at 10 s (logged at the flight's time it came)
    t, state = got['/fault_state'][-1]
    assert list(state.effectiveness) == [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    assert abs(t - 10_000_000_000) <= 20_000_000
    # the flight condition, published once by the plant (latched) and bagged once
    assert len(got['/flight_condition']) == 1 and got['/diagnostics']
    conn = got['_connections']['/telemetry']
    assert conn.ext.offered_qos_profiles[0].reliability.name == 'RELIABLE'


def test_a_failing_bag_stops_alone_and_the_record_goes_on(ctx, config_dir, tmp_path,
                                                         monkeypatch):
    """The bag's file system fails (ENOSPC) after 50 messages: the bag stops there with an
    error, the record is whole, and launch.sh's check finds the bag short of it."""
    import errno

    from test_graph import run_graph

    from pftc_ros.cli.run_outputs import check_bag
    from pftc_ros.sim import bag as bag_module
    from pftc_ros.sim.record import load_record
    real, calls = bag_module.BagWriter.write, [0]

    def full_disk(self, channel, t_ns, data):
        calls[0] += 1
        if calls[0] > 50:
            raise OSError(errno.ENOSPC, 'No space left on device')
        real(self, channel, t_ns, data)
    monkeypatch.setattr(bag_module.BagWriter, 'write', full_disk)
    run_graph(ctx, config_dir, tmp_path, 2.0, on_end=lambda nodes, executor: nodes[0].close())
    rec = load_record(tmp_path / 'run.npz')
    assert len(rec['t']) == 201 and np.isfinite(rec['y']).all()
    got = read_bag(tmp_path / 'run_bag')
    assert sum(len(v) for t, v in got.items() if not t.startswith('_')) == 50
    problems = check_bag(tmp_path / 'run_bag', 201)
    assert len(problems) == 1 and 'the record 201 periods' in problems[0], problems
