"""The run's rosbag2 bag (ROS-free): the flight's messages, as they come, in the MCAP storage
format of rosbag2, so that `ros2 bag info`, `ros2 bag play` (ROS 2 Jazzy), Foxglove and
PlotJuggler open it.

A bag is a folder (rosbag2's layout): `metadata.yaml` (rosbag2's bag information, version 8)
and its MCAP files `<folder name>_<i>.mcap` (i = 0, and 1, 2, ... for a recorder restarted on
the same bag). Each file has the ros2 profile: per topic a channel (message encoding `cdr`, the
`offered_qos_profiles` and `topic_type_hash` rosbag2 puts there) and per message type a schema
(encoding `ros2msg`: the type's .msg text with the definitions it depends on after it, each
behind a line of 80 '=' and `MSG: pkg/Type`, as rosbag2 writes them); the messages are their
CDR bytes as they came off the wire, encapsulation header included. Log and publish times are
the simulated time of the flight (ns from its first control period), as a `ros2 bag record
--use-sim-time` on the plant's /clock would log them: `ros2 bag play` replays the flight at
its own pace, `--clock` publishes that time.

Written as it goes: the file is unchunked (the layout of rosbag2's own `fastwrite` storage
preset), each message one record appended with one unbuffered write(), so a recorder that is
killed (SIGKILL included) leaves every message it had taken on disk, as the sample stream does.
close() appends the summary and the footer (schemas, channels, per-channel counts); a file
without them (its writer died) is made whole by finish_bag(), which copies its whole records
into a complete file (a record cut short by the death is dropped) and rewrites metadata.yaml
from the files. metadata.yaml is also written each time a topic is added, so that the folder
names its topics while the flight goes on. Readers of an unchunked file read it in file order
(rosbag2's default; Foxglove reads such a file whole).
"""
from __future__ import annotations

import os
import re
import struct
import zlib
from pathlib import Path

from admire_sim_ros.files import replaced_whole

#: the line rosbag2 puts before each dependency of a message definition
DELIMITER = '=' * 80 + '\n'
#: rosbag2's metadata.yaml version written (ROS 2 Iron and Jazzy write and read version 8)
METADATA_VERSION = 8
ROS_DISTRO = 'jazzy'
#: rosbag2's way to find the types a .msg file uses: the first word of each line
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
               'int32', 'uint32', 'int64', 'uint64', 'string'}
#: rmw's QoS policy values, as metadata.yaml version 8 writes them
HISTORY = {'system_default': 0, 'keep_last': 1, 'keep_all': 2, 'unknown': 3}
RELIABILITY = {'system_default': 0, 'reliable': 1, 'best_effort': 2, 'unknown': 3,
               'best_available': 4}
DURABILITY = {'system_default': 0, 'transient_local': 1, 'volatile': 2, 'unknown': 3,
              'best_available': 4}
LIVELINESS = {'system_default': 0, 'automatic': 1, 'manual_by_topic': 3, 'unknown': 4,
              'best_available': 5}


class BagError(ValueError):
    """A bag that cannot be written or read, naming its folder or file."""


def bag_path(record_file) -> Path:
    """The bag folder of a record: run.npz -> run_bag/ beside it."""
    record_file = Path(record_file)
    return record_file.with_name(record_file.stem + '_bag')


def message_definition(msgtype: str, read_msg) -> str:
    """The full text of `msgtype` ('pkg/msg/Type') as rosbag2 stores it: the type's .msg text,
    then each type it uses (depth first, each once, in sorted order per file) after a
    DELIMITER line and 'MSG: pkg/Type'. `read_msg(package, name)` returns a .msg file's
    text."""
    seen = set()

    def text_of(name: str) -> str:
        package, _, type_name = name.partition('/')
        type_name = type_name.split('/')[-1]
        text = read_msg(package, type_name)
        out = text
        for dep in sorted(_dependencies(text, package)):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + DELIMITER + f'MSG: {dep}\n' + text_of(dep)
        return out
    return text_of(msgtype)


def _dependencies(text: str, package: str) -> set:
    out = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        out.add(name if '/' in name else f'{package}/{name}')
    return out


def qos_yaml(profiles) -> str:
    """metadata.yaml version 8's `offered_qos_profiles`: a YAML list, as a string, of the
    publishers' QoS (dicts: history, depth, reliability, durability, liveliness as rmw's
    policy names, deadline, lifespan and liveliness_lease_duration in ns, and
    avoid_ros_namespace_conventions)."""
    import yaml
    out = []
    for p in profiles:
        def span(ns):
            return {'sec': int(ns) // 1_000_000_000, 'nsec': int(ns) % 1_000_000_000}
        out.append({'history': HISTORY[p['history']], 'depth': int(p['depth']),
                    'reliability': RELIABILITY[p['reliability']],
                    'durability': DURABILITY[p['durability']],
                    'deadline': span(p['deadline']), 'lifespan': span(p['lifespan']),
                    'liveliness': LIVELINESS[p['liveliness']],
                    'liveliness_lease_duration': span(p['liveliness_lease_duration']),
                    'avoid_ros_namespace_conventions': bool(p['avoid_ros_namespace_conventions'])})
    return yaml.safe_dump(out, sort_keys=False).strip() if out else ''


#: MCAP's magic, at the start and the end of a file
MAGIC = b'\x89MCAP0\r\n'
#: a Message record's opcode, length, channel, sequence, log time, publish time (the data after)
_MESSAGE = struct.Struct('<BQHIQQ')


def _record(record) -> bytes:
    """The bytes of one MCAP record (the mcap library's serialisation)."""
    from mcap.data_stream import RecordBuilder
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class BagWriter:
    """A bag being recorded: `add_topic` once per topic, then `write` each message; `close`
    completes the file and metadata.yaml. Each record goes to the operating system as it is
    made, with one write (module docstring). A folder that holds a bag already gets the next
    file of it (a recorder restarted on the same record). Raises OSError as the file system
    does (the caller decides what becomes of the recording).

    The records are the mcap library's (mcap.records: header, schemas, channels, metadata, the
    summary and the footer, as its Writer lays out an unchunked file), except a message's,
    packed here in one struct (its Writer spends about 35 us of Python on each; the test
    compares the bytes with the library's)."""

    def __init__(self, folder, library: str = 'pftc-recorder'):
        from mcap.records import Header, Metadata
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        i = 0
        while True:
            self.path = self.folder / f'{self.folder.name}_{i}.mcap'
            try:
                self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND,
                                   0o644)
                break
            except FileExistsError:
                i += 1
        self.pos = 0
        self.schemas = {}               # message type -> Schema record
        self.channels = {}              # channel id -> Channel record
        self.topics = {}                # topic -> channel id
        self.counts = {}                # channel id -> messages written
        self.start = self.end = None    # log times (ns) of the first and the last message
        self._entries = {}              # topic -> its metadata.yaml entry, until close
        self._write(MAGIC + _record(Header(profile='ros2', library=library)))
        metadata = Metadata(name='rosbag2', metadata={'ROS_DISTRO': ROS_DISTRO})
        self._metadata = (self.pos, metadata)
        self._write(_record(metadata))
        self.closed = False
        write_metadata(self.folder, extra=self._entries.values())

    def _write(self, data: bytes, tail: bytes = b''):
        os.writev(self._fd, [data, tail] if tail else [data])
        self.pos += len(data) + len(tail)

    def add_topic(self, topic: str, msgtype: str, definition: str, qos: str = '',
                  type_hash: str = '') -> int:
        """Register `topic` (its fully qualified name) of `msgtype` ('pkg/msg/Type') with its
        message definition text (message_definition), offered QoS (qos_yaml) and type hash
        (RIHS01_...); the channel id to write its messages with."""
        from mcap.records import Channel, Schema
        if topic in self.topics:
            return self.topics[topic]
        if msgtype not in self.schemas:
            schema = Schema(id=len(self.schemas) + 1, name=msgtype, encoding='ros2msg',
                            data=definition.encode())
            self._write(_record(schema))
            self.schemas[msgtype] = schema
        channel = Channel(id=len(self.channels) + 1, topic=topic, message_encoding='cdr',
                          schema_id=self.schemas[msgtype].id,
                          metadata={'offered_qos_profiles': qos, 'topic_type_hash': type_hash})
        self._write(_record(channel))
        self.channels[channel.id] = channel
        self.topics[topic] = channel.id
        self.counts[channel.id] = 0
        self._entries[topic] = _topic_entry(topic, msgtype, qos, type_hash, 0)
        write_metadata(self.folder, extra=self._entries.values())
        return channel.id

    def write(self, channel: int, t_ns: int, data: bytes):
        """Append one message of `channel` (add_topic's) at simulated time t_ns."""
        t_ns = int(t_ns)
        self._write(_MESSAGE.pack(0x05, 22 + len(data), channel, 0, t_ns, t_ns), data)
        self.counts[channel] += 1
        if self.start is None:
            self.start = t_ns
        self.end = t_ns if self.end is None else max(self.end, t_ns)

    def _summary(self) -> bytes:
        """DataEnd, the summary section (schemas, channels, statistics, metadata index, their
        offsets) and the footer, as the mcap library's Writer ends an unchunked file."""
        from mcap.opcode import Opcode
        from mcap.records import DataEnd, Footer, MetadataIndex, Statistics, SummaryOffset
        data_end = _record(DataEnd(data_section_crc=0))
        summary_start = self.pos + len(data_end)
        offset, metadata = self._metadata
        groups = [(Opcode.SCHEMA, list(self.schemas.values())),
                  (Opcode.CHANNEL, list(self.channels.values())),
                  (Opcode.STATISTICS, [Statistics(
                      message_count=sum(self.counts.values()), schema_count=len(self.schemas),
                      channel_count=len(self.channels), attachment_count=0, metadata_count=1,
                      chunk_count=0, message_start_time=self.start or 0,
                      message_end_time=self.end or 0,
                      channel_message_counts=dict(self.counts))]),
                  (Opcode.METADATA_INDEX, [MetadataIndex(
                      offset=offset, length=len(_record(metadata)), name=metadata.name)])]
        summary, offsets = b'', b''
        for opcode, records in groups:
            block = b''.join(_record(r) for r in records)
            offsets += _record(SummaryOffset(group_opcode=opcode,
                                             group_start=summary_start + len(summary),
                                             group_length=len(block)))
            summary += block
        summary += offsets
        offsets_start = summary_start + len(summary) - len(offsets)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start, offsets_start),
                         zlib.crc32(summary))
        footer = Footer(summary_start=summary_start, summary_offset_start=offsets_start,
                        summary_crc=crc)
        return data_end + summary + _record(footer) + MAGIC

    def close(self):
        """Append the summary and the footer, close the file, write metadata.yaml (once)."""
        if self.closed:
            return
        self.closed = True
        try:
            self._write(self._summary())
        finally:
            os.close(self._fd)
        write_metadata(self.folder)


def _topic_entry(topic, msgtype, qos, type_hash, count) -> dict:
    return {'topic_metadata': {'name': topic, 'type': msgtype, 'serialization_format': 'cdr',
                               'offered_qos_profiles': qos, 'type_description_hash': type_hash},
            'message_count': int(count)}


def bag_files(folder) -> list:
    """The MCAP files of a bag folder, in their order (_0, _1, ...)."""
    folder = Path(folder)
    found = []
    for p in folder.glob(f'{folder.name}_*.mcap'):
        index = p.stem[len(folder.name) + 1:]
        if index.isdigit():
            found.append((int(index), p))
    return [p for _, p in sorted(found)]


def file_summary(path) -> dict | None:
    """{'topics': {topic: (type, count, qos, type_hash)}, 'start', 'end', 'count'} (ns) of a
    complete MCAP file, from its summary; None when the file has no footer (its writer died)
    or is no MCAP file."""
    from mcap.exceptions import McapError
    from mcap.reader import SeekingReader
    try:
        with open(path, 'rb') as f:
            summary = SeekingReader(f).get_summary()
    except (McapError, OSError, ValueError, EOFError, AssertionError) as exc:
        if isinstance(exc, FileNotFoundError):
            raise
        return None
    if summary is None or summary.statistics is None:
        return None
    stats = summary.statistics
    topics = {}
    for cid, ch in summary.channels.items():
        schema = summary.schemas.get(ch.schema_id)
        topics[ch.topic] = (schema.name if schema else '', stats.channel_message_counts.get(cid, 0),
                            ch.metadata.get('offered_qos_profiles', ''),
                            ch.metadata.get('topic_type_hash', ''))
    return {'topics': topics, 'count': stats.message_count,
            'start': stats.message_start_time, 'end': stats.message_end_time}


def write_metadata(folder, extra=None):
    """metadata.yaml of a bag folder from the summaries of its complete files (and `extra`,
    topic entries of a file still being written), written to a temporary file and renamed."""
    import yaml
    folder = Path(folder)
    files, topics, counts = [], {}, 0
    start, end = None, None
    for path in bag_files(folder):
        s = file_summary(path)
        if s is None:
            files.append({'path': path.name, 'starting_time': {'nanoseconds_since_epoch': 0},
                          'duration': {'nanoseconds': 0}, 'message_count': 0})
            continue
        for topic, (msgtype, n, qos, type_hash) in s['topics'].items():
            if topic in topics:
                topics[topic]['message_count'] += n
            else:
                topics[topic] = _topic_entry(topic, msgtype, qos, type_hash, n)
        counts += s['count']
        if s['count']:
            start = s['start'] if start is None else min(start, s['start'])
            end = s['end'] if end is None else max(end, s['end'])
        files.append({'path': path.name,
                      'starting_time': {'nanoseconds_since_epoch': s['start'] if s['count'] else 0},
                      'duration': {'nanoseconds': s['end'] - s['start'] if s['count'] else 0},
                      'message_count': s['count']})
    for entry in extra or ():
        topics.setdefault(entry['topic_metadata']['name'], entry)
    info = {'version': METADATA_VERSION, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': (end - start) if start is not None else 0},
            'starting_time': {'nanoseconds_since_epoch': start or 0},
            'message_count': counts,
            'topics_with_message_count': list(topics.values()),
            'compression_format': '', 'compression_mode': '',
            'relative_file_paths': [f['path'] for f in files],
            'files': files,
            'custom_data': {'time': 'simulated: ns of the flight from its first control period'},
            'ros_distro': ROS_DISTRO}
    with replaced_whole(folder / 'metadata.yaml') as tmp:
        tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))


def whole_records(path):
    """(header, records) of an MCAP file read from its start: every whole record up to the end
    of the data section, or up to where the file stops (a writer that died; a record cut short
    there is dropped). Raises BagError when it is no MCAP file."""
    from mcap.exceptions import McapError
    from mcap.records import DataEnd, Footer, Header
    from mcap.stream_reader import StreamReader
    header, records = None, []
    try:
        with open(path, 'rb') as f:
            for record in StreamReader(f).records:
                if isinstance(record, Header):
                    header = record
                elif isinstance(record, (DataEnd, Footer)):
                    break
                else:
                    records.append(record)
    except (McapError, EOFError, ValueError, OSError, struct.error) as exc:
        # struct.error: a file cut inside a record's fixed-size fields (a full disk)
        if header is None:
            raise BagError(f'{path}: no MCAP file ({exc})') from None
    if header is None:
        raise BagError(f'{path}: no MCAP header')
    return header, records


def complete_file(path) -> int:
    """Make the MCAP file at `path` whole when its writer did not close it: its whole records
    copied into a complete file (summary and footer), which replaces it (a file with no MCAP
    header in it, its writer killed at once, becomes an empty bag file). Returns the messages
    it holds; -1 when it was complete already."""
    from mcap.records import Channel, Header, Message, Metadata, Schema
    from mcap.writer import CompressionType, Writer
    path = Path(path)
    if file_summary(path) is not None:
        return -1
    try:
        header, records = whole_records(path)
    except BagError:                  # killed before its header was written: an empty file
        header, records = Header(profile='ros2', library='pftc-recorder'), []
    with replaced_whole(path) as tmp, open(tmp, 'wb') as f:   # a full disk: the file stays
        w = Writer(f, use_chunking=False, compression=CompressionType.NONE)
        w.start(profile=header.profile, library=header.library)
        schemas, channels, n = {}, {}, 0
        for r in records:
            if isinstance(r, Schema):
                schemas[r.id] = w.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel):
                channels[r.id] = w.register_channel(r.topic, r.message_encoding,
                                                    schemas.get(r.schema_id, 0), r.metadata)
            elif isinstance(r, Message) and r.channel_id in channels:
                w.add_message(channels[r.channel_id], r.log_time, r.data, r.publish_time,
                              r.sequence)
                n += 1
            elif isinstance(r, Metadata):
                w.add_metadata(r.name, r.metadata)
        w.finish()
    return n


def finish_bag(folder) -> str:
    """Make a bag folder whole for any reader: each file its writer did not close completed
    (complete_file), metadata.yaml written from the files. Returns what was done ('' when every
    file was complete); raises BagError for a folder with no bag file."""
    folder = Path(folder)
    files = bag_files(folder)
    if not files:
        raise BagError(f'{folder}: no bag file ({folder.name}_0.mcap) in it')
    done = []
    for path in files:
        n = complete_file(path)
        if n >= 0:
            done.append(f'{path.name} not closed by its writer: its {n} whole messages kept, '
                        f'summary and footer added')
    write_metadata(folder)
    return '; '.join(done)
