"""Messages <-> arrays: every encode/decode pair of the graph's messages in one place (SI units
and radians, REP 103; surfaces in the order RC, LC, ROE, RIE, LIE, LOE)."""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass

import numpy as np

from admire_sim_ros.aircraft.linear_model import INPUT_NAMES
from admire_sim_ros.ros.graph.cdr import Layout, stamp_s

SURFACE_JOINTS = tuple(n.lower() for n in INPUT_NAMES)    # rc, lc, roe, rie, lie, loe

def to_time(seconds: float):
    from builtin_interfaces.msg import Time
    return set_time(Time(), seconds)


def set_time(stamp, seconds: float):
    """Set a builtin_interfaces/Time in place to `seconds` (rounded to the ns); returns it."""
    ns = int(round(seconds * 1e9))
    stamp.sec, stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return stamp


def from_time(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def period_index(stamp, period: float) -> int:
    return int(round(from_time(stamp) / period))


def record_period(record, period: float) -> int:
    """period_index of a record's (ros.cdr) header stamp."""
    return int(round(stamp_s(record) / period))


#: a builtin_interfaces/Time in CDR: sec (int32), nanosec (uint32)
_TIME = struct.Struct('<iI')
#: where the header's stamp lies in the bytes of a message whose first field is a
#: std_msgs/Header: right after the 4-byte encapsulation header
HEADER_STAMP = 4


def aero_state_msg(y, alpha_trim, t, x_full=None, out=None):
    """AeroState from [alpha - alpha_trim, beta, p, q, r] (and the 6-DOF state if given),
    filled into `out` if given (a publisher may reuse one message: publish() serialises it at
    once)."""
    from pftc_interfaces.msg import AeroState
    msg = AeroState() if out is None else out
    set_time(msg.header.stamp, t)
    msg.alpha = float(y[0] + alpha_trim)
    msg.beta, msg.p, msg.q, msg.r = (float(v) for v in y[1:5])
    msg.alpha_trim = float(alpha_trim)
    if x_full is not None:
        msg.full_state = True
        msg.airspeed = float(x_full[0])
        msg.yaw, msg.pitch, msg.roll = float(x_full[6]), float(x_full[7]), float(x_full[8])
        msg.north, msg.east, msg.down = float(x_full[9]), float(x_full[10]), float(x_full[11])
    return msg


def joint_state(values, t, names=SURFACE_JOINTS, out=None):
    """JointState of positions `values` (rad) named `names`, filled into `out` if given."""
    from sensor_msgs.msg import JointState
    msg = JointState() if out is None else out
    set_time(msg.header.stamp, t)
    if out is None or list(msg.name) != list(names):
        msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def surface_positions_msg(values, t, out=None):
    """pftc_interfaces/SurfacePositions of `values` (rad, SURFACE_JOINTS order) stamped t,
    its tag zeroed; filled into `out` if given."""
    from pftc_interfaces.msg import SurfacePositions
    msg = SurfacePositions() if out is None else out
    set_time(msg.header.stamp, t)
    msg.position = np.asarray(values, dtype=float)
    return msg


def surfaces_of(msg, limit: float | None = None) -> np.ndarray:
    """The positions of a SurfacePositions, each finite and, with `limit` (rad), within
    +-limit (where a surface can be); ValueError otherwise."""
    values = np.array(msg.position, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError('surface positions not finite')
    if limit is not None and np.any(np.abs(values) > limit + 1e-9):
        raise ValueError(f'surface positions beyond the surfaces\' +-{limit:.4f} rad '
                         f'(largest {np.abs(values).max():.4f} rad)')
    return values


def surfaces_from_joint_state(msg, limit: float | None = None) -> np.ndarray:
    """Positions in SURFACE_JOINTS order from a JointState naming them (any order); with
    `limit` (rad), each must be within +-limit (where a surface can be)."""
    if len(msg.name) != len(msg.position):
        raise ValueError(f'JointState has {len(msg.name)} names and {len(msg.position)} positions')
    lookup = dict(zip(msg.name, msg.position))
    missing = [n for n in SURFACE_JOINTS if n not in lookup]
    if missing:
        raise ValueError(f'JointState lacks surfaces {missing}; expected {list(SURFACE_JOINTS)}')
    values = np.array([lookup[n] for n in SURFACE_JOINTS], dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError('JointState has non-finite positions')
    if limit is not None and np.any(np.abs(values) > limit + 1e-9):
        raise ValueError(f'JointState has positions beyond the surfaces\' +-{limit:.4f} rad '
                         f'(largest {np.abs(values).max():.4f} rad)')
    return values


def fault_list_msg(faults: dict, t: float, out=None, key=None, topic='', sequence=0):
    """Encode the injector's faults {id: ActuatorFault} as a pftc_interfaces/FaultList stamped
    t: parallel arrays; end = start + duration (+inf for a permanent fault); values 0 for the
    types that take none; with a key, tagged (fault_auth) for `topic` (its fully qualified
    name) and `sequence`. faults_from_fault_list is its inverse."""
    from array import array

    from pftc_interfaces.msg import FaultList
    msg = FaultList() if out is None else out
    set_time(msg.header.stamp, t)
    ids = sorted(faults)
    held = [faults[i] for i in ids]
    # typed arrays: the message takes them without checking element by element
    msg.ids = array('I', ids)
    msg.actuators = array('B', [f.actuator for f in held])
    msg.types = [f.type for f in held]
    msg.start = array('d', [f.start for f in held])
    msg.end = array('d', [f.end for f in held])
    msg.values = array('d', [0.0 if f.value is None else f.value for f in held])
    msg.sequence = sequence
    msg.tag = ''
    if key is not None:
        from admire_sim_ros.fault_auth import fault_list_bytes, tag
        msg.tag = tag(key, fault_list_bytes(topic, msg))
    return msg


def faults_from_fault_list(msg, limit: float) -> dict:
    """Decode a FaultList into {id: ActuatorFault}, every entry checked by validate_fault (the
    same check as a request: a list that would crash or reverse the actuators is refused) and
    the whole list for unique ids and no overlap. Raises FaultSpecError naming the entry and
    field (e.g. 'entries[3].start')."""
    from dataclasses import replace

    from admire_sim_ros.actuators import (
        MAX_FAULT_TIME,
        MAX_FAULTS,
        MIN_FAULT_DURATION,
        PERMANENT,
        FaultSpecError,
        check_conflicts,
        validate_fault,
    )
    from admire_sim_ros.voting import lane_type, validate_lane_fault
    n = len(msg.ids)
    if n > MAX_FAULTS:
        raise FaultSpecError('ids', f'{n} faults; at most {MAX_FAULTS}')
    lengths = {k: len(getattr(msg, k)) for k in ('actuators', 'types', 'start', 'end', 'values')}
    if any(v != n for v in lengths.values()):
        raise FaultSpecError('ids', f'{n} ids but arrays of lengths {lengths}')
    faults = {}
    for j, (i, a, t, s0, s1, v) in enumerate(zip(msg.ids, msg.actuators, msg.types, msg.start,
                                                 msg.end, msg.values)):
        if i in faults:
            raise FaultSpecError(f'entries[{j}].id', f'id {i} given twice')
        if not 0 <= a < len(INPUT_NAMES):
            raise FaultSpecError(f'entries[{j}].actuator', f'index {a} outside 0 ... '
                                                           f'{len(INPUT_NAMES) - 1}')
        duration = PERMANENT if s1 == PERMANENT else s1 - s0
        if MIN_FAULT_DURATION - 1e-8 <= duration < MIN_FAULT_DURATION:     # rounding of
            duration = MIN_FAULT_DURATION                                  # end = start + d
        elif MAX_FAULT_TIME < duration <= MAX_FAULT_TIME + 1e-8:
            duration = MAX_FAULT_TIME
        try:
            if lane_type(t) is not None:             # a lane's command fault (voting)
                fault, = validate_lane_fault([INPUT_NAMES[a]], t, s0, duration,
                                             None if t.split(':')[1] in ('stuck', 'silent')
                                             else v)
            else:
                fault, = validate_fault([INPUT_NAMES[a]], t, s0, duration, v, limit=limit)
        except FaultSpecError as exc:
            raise exc.renamed(prefix=f'entries[{j}].') from None
        faults[i] = replace(fault, end=float(s1))           # the wire's end, exactly
    # the actuators' faults among themselves, each lane's command faults among themselves
    channels = {}
    for f in faults.values():
        parsed = lane_type(f.type)
        channels.setdefault(None if parsed is None else parsed[0], []).append(f)
    for entries in channels.values():
        check_conflicts(entries)
    return faults


def surface_commands_msg(command, reference, t, out=None):
    """pftc_interfaces/SurfaceCommands of `command` (6 surfaces, rad) and the `reference`
    [alpha, beta] (rad from trim) it tracks, stamped t; filled into `out` if given."""
    from pftc_interfaces.msg import SurfaceCommands
    msg = SurfaceCommands() if out is None else out
    set_time(msg.header.stamp, t)
    msg.command = np.asarray(command, dtype=float)
    msg.reference = np.asarray(reference, dtype=float)
    return msg


def fault_state_msg(faults, t, out=None):
    """pftc_interfaces/FaultState of the actuators' FaultState `faults` (admire_sim_ros.
    actuators, run 0), stamped t; filled into `out` if given."""
    from pftc_interfaces.msg import FaultState
    msg = FaultState() if out is None else out
    set_time(msg.header.stamp, t)
    msg.effectiveness = faults.effectiveness[0].astype(float)
    msg.stuck = [bool(v) for v in faults.stuck[0]]
    msg.hardover = [bool(v) for v in faults.hardover[0]]
    msg.hardover_position = faults.hardover_position[0].astype(float)
    return msg


@dataclass(frozen=True)
class Frame:
    """One period of a flight as the listeners take it from a Telemetry (rad, rad/s, m/s, m).
    t is the period's start; state_t the state's stamp (the same in lockstep). Without
    `frame` only the state fields are meaningful."""
    t: float
    state_t: float
    frame: bool
    y: np.ndarray                  # [alpha - alpha_trim, beta, p, q, r]
    alpha: float                   # rad, absolute
    full_state: bool               # the 6-DOF: the fields below are valid
    attitude: tuple                # (roll, pitch, yaw) rad
    position_ned: tuple            # (north, east, down) m
    airspeed: float                # m/s
    reference: np.ndarray          # (2,) rad from trim
    command: np.ndarray            # (6,) rad
    position: np.ndarray           # (6,) rad, surface positions
    effectiveness: np.ndarray      # (6,)
    stuck: np.ndarray              # (6,) bool
    hardover: np.ndarray           # (6,) bool
    lanes: int = 1                 # lanes voting (0: a state-only frame)
    lane_in: tuple = (1, 0, 0)     # 1: the lane was in the vote after the period
    lane_check: tuple = (0, 0, 0)  # VOTE_CHECKS codes
    marks: int = 0                 # MARK_* bits

    @property
    def failed(self) -> np.ndarray:
        """Surfaces with a fault in force (loss of effectiveness, stuck or hardover)."""
        return (self.effectiveness < 1.0) | self.stuck | self.hardover


def frame_of(msg) -> Frame | None:
    """The Frame of a pftc_interfaces/Telemetry: its bytes (a raw subscription's) or the
    message; None for bytes that are no Telemetry."""
    r, raw = take_raw(msg, telemetry_read_layout())
    if r is None:
        return None
    return Frame(t=stamp_s(r), state_t=stamp_s(r, 'state.header.stamp'), frame=bool(r['frame']),
                 y=np.array([r['state.alpha'] - r['state.alpha_trim'], r['state.beta'],
                             r['state.p'], r['state.q'], r['state.r']]),
                 alpha=float(r['state.alpha']), full_state=bool(r['state.full_state']),
                 attitude=(float(r['state.roll']), float(r['state.pitch']),
                           float(r['state.yaw'])),
                 position_ned=(float(r['state.north']), float(r['state.east']),
                               float(r['state.down'])),
                 airspeed=float(r['state.airspeed']), reference=np.array(r['reference']),
                 command=np.array(r['command']), position=np.array(r['position']),
                 effectiveness=np.array(r['faults.effectiveness']),
                 stuck=np.array(r['faults.stuck']), hardover=np.array(r['faults.hardover']),
                 **lane_block_of(raw))


#: lane_check codes of SurfaceStages and Telemetry (voting's checks, and 'late')
VOTE_CHECKS = ('ok', 'missing', 'non-finite', 'out of tolerance', 'late')
#: the marks of a period (SurfaceStages / Telemetry `marks`)
MARK_LANE_LATE = 1          # a lane's command came after the vote's deadline
MARK_HELD = 2               # realtime: the period was flown on held stages (its own never came
                            # in time)
MARK_STAGES_LATE = 4        # realtime: its stages came after the period had been flown
#: bytes of the lane block (lanes, lane_in[3], lane_check[3], marks) before the tag
LANE_BLOCK = 8
TAG = 16


def lane_block_of(raw) -> dict:
    """The lane block of a SurfaceStages' or Telemetry's bytes (the 8 bytes before the tag,
    all uint8: at a fixed place from the end whatever the strings before them)."""
    b = bytes(raw[-TAG - LANE_BLOCK:-TAG])
    return dict(lanes=b[0], lane_in=tuple(b[1:4]), lane_check=tuple(b[4:7]), marks=b[7])


def set_lane_block(raw: bytearray, lanes: int, lane_in, lane_check, marks: int):
    """Write the lane block into a SurfaceStages' or Telemetry's bytes (a bytearray) in
    place."""
    raw[-TAG - LANE_BLOCK:-TAG] = bytes([lanes, *lane_in, *lane_check, marks])


# --- the loop's topics as bytes (ros.cdr): aero_state, measured_state, surface_commands,
# surface_stages and telemetry; the nodes take and publish these without message objects ------

@functools.cache
def aero_layout():
    from pftc_interfaces.msg import AeroState
    return Layout(AeroState)


@functools.cache
def clock_layout():
    from rosgraph_msgs.msg import Clock
    return Layout(Clock)


@functools.cache
def commands_layout():
    from pftc_interfaces.msg import SurfaceCommands
    return Layout(SurfaceCommands)


@functools.cache
def stages_layout(substeps: int):
    """SurfaceStages of `substeps` substeps; its tail is the faults' `active` lines."""
    from pftc_interfaces.msg import SurfaceStages
    return Layout(SurfaceStages, sizes={'stage_effective': substeps * 4 * 6},
                  stop='faults.active')


@functools.cache
def telemetry_layout():
    """Telemetry up to its faults, which follow as bytes: those of the period's stages, or of
    NAN_FAULTS. That the FaultState bytes of either serve here unchanged (CDR aligns from the
    stream's start) is checked: each FaultState starts at an offset = 0 mod 8, and the state at
    the same offset mod 8 as an AeroState's own fields."""
    from pftc_interfaces.msg import Telemetry
    layout = Layout(Telemetry, stop='faults')
    start = stages_layout(1).offset('faults.header.stamp.sec') - 4
    state = layout.spans['state'][0] - 4
    if layout.tail_origin % 8 or start % 8 or state % 8 != (aero_layout().spans['header'][0]
                                                            - 4) % 8:
        raise RuntimeError('Telemetry and SurfaceStages layouts do not line up')   # unreachable
    return layout


@functools.cache
def telemetry_read_layout():
    """Telemetry as its listeners read it: all but the faults' `active` lines."""
    from pftc_interfaces.msg import Telemetry
    return Layout(Telemetry, stop='faults.active')


class StageValues:
    """The values of a SurfaceStages of `layout` (stages_layout) the plant checks, read from
    its bytes as two arrays: stage_effective, position_end, command, reference and
    position_start lie in one run of doubles, each checked against its bound (the stages and
    the positions against `reach`, rad, the command and the reference finite: NaN is within
    no bound), and the effectiveness, after the faults' header, finite."""

    def __init__(self, layout, reach: float):
        run = ('stage_effective', 'position_end', 'command', 'reference', 'position_start')
        self.layout, fields = layout, layout.dtype.fields
        self.at = layout.offset(run[0])
        sizes = [fields[name][0].itemsize for name in run]
        if [layout.offset(name) - self.at for name in run] != \
                [sum(sizes[:i]) for i in range(5)] or layout.offset('substeps') != \
                layout.offset('period') + 8:
            raise RuntimeError('SurfaceStages: not the layout StageValues reads')  # unreachable
        self.count, self.size = sum(sizes) // 8, sizes[0] // 8
        self.substeps = self.size // 24
        self.effectiveness, self.timing_at = (layout.offset('faults.effectiveness'),
                                              layout.offset('period'))
        finite = float(np.finfo(float).max)
        self.bounds = np.array([reach] * (self.size + 6) + [finite] * 8 + [reach] * 6)

    def timing(self, raw) -> tuple:
        """(period s, substeps) the stages are for."""
        return _PERIOD_SUBSTEPS.unpack_from(raw, self.timing_at)

    def check(self, raw):
        """(stages (1, substeps, 4, 6), positions at their end (6,)) when every value is
        within its bound, else None."""
        values = np.frombuffer(raw, np.float64, self.count, self.at)
        if (np.abs(values) <= self.bounds).all() and \
                np.isfinite(np.frombuffer(raw, np.float64, 6, self.effectiveness)).all():
            size = self.size
            return (values[:size].reshape(1, self.substeps, 4, 6),
                    values[size:size + 6].copy())
        return None


class StagesOut:
    """The actuators' SurfaceStages as bytes: one buffer of `layout` (stages_layout) refilled
    each period, its period and substeps set once, the run of doubles (StageValues) and the
    faults' arrays written through views of it."""

    def __init__(self, layout, period: float):
        self.layout, self.buffer = layout, layout.buffer()
        values = StageValues(layout, 0.0)
        self.size, self.substeps = values.size, values.substeps
        record = self.buffer[0]
        record['period'], record['substeps'] = period, self.substeps
        self.values = self.buffer.view(np.uint8)[values.at:values.at + 8 * values.count] \
            .view(np.float64)
        self.stages = self.values[:self.size].reshape(self.substeps, 4, 6)
        self.faults = tuple(self.buffer['faults.' + name][0] for name in (
            'effectiveness', 'stuck', 'hardover', 'hardover_position'))
        start = layout.offset('faults.effectiveness')
        self.fault_span = (start, layout.offset('faults.hardover_position') + 48)
        self.stamps = (layout.offset('header.stamp.sec'), layout.offset('faults.header.stamp.sec'))

    def fill(self, ns: int, effectiveness, stages, position_end, command, reference,
             position_start, faults, tail: bytes) -> bytes:
        """The stages' bytes: stamped `ns` (and the faults' stamp), the effective deflections
        (effectiveness (6,) x stages (substeps, 4, 6)), the positions, command and reference,
        the faults (FaultState of one run: its effectiveness, stuck, hardover and hardover
        positions) and `tail` (stages_tail)."""
        at, faults_at = self.stamps
        _TIME.pack_into(self.buffer, at, *divmod(ns, 1_000_000_000))
        _TIME.pack_into(self.buffer, faults_at, *divmod(ns, 1_000_000_000))
        np.multiply(effectiveness, stages, out=self.stages)
        v, size = self.values, self.size
        v[size:size + 6], v[size + 6:size + 12] = position_end, command
        v[size + 12:size + 14], v[size + 14:size + 20] = reference, position_start
        eff, stuck, hardover, hardover_position = self.faults
        eff[:], stuck[:], hardover[:] = faults.effectiveness[0], faults.stuck[0], \
            faults.hardover[0]
        hardover_position[:] = faults.hardover_position[0]
        return self.buffer.tobytes() + tail

    def fault_bytes(self) -> bytes:
        """The faults' arrays as last filled (to tell when they change)."""
        start, end = self.fault_span
        return self.buffer.view(np.uint8)[start:end].tobytes()


#: a SurfaceStages' period (float64) and substeps (uint32), as they lie in its bytes
_PERIOD_SUBSTEPS = struct.Struct('<dI')


def take(raw, layout):
    """The record of a message taken raw on a topic of `layout`'s type (a message object, as a
    test hands a callback, is serialised first), or None if it has not the layout's sizes even
    after its strings are set to the layout's (a frame_id another publisher filled in), or is
    no message of the type at all (bytes anyone may publish raw)."""
    return take_raw(raw, layout)[0]


def take_raw(raw, layout):
    """(take's record, the bytes it views): those of `raw`, or of the message conformed."""
    from rclpy.serialization import deserialize_message, serialize_message
    if not isinstance(raw, bytes):
        raw = serialize_message(raw)
    record = layout.decode(raw)
    if record is None:
        try:
            msg = deserialize_message(raw, layout.msg_type)
        except Exception:             # rclpy's RMWError: bytes that are no such message
            return None, raw
        raw = serialize_message(layout.conform(msg))
        record = layout.decode(raw)
    return record, raw


def aero_array(record) -> np.ndarray:
    """[alpha - alpha_trim, beta, p, q, r] of an AeroState record (read with struct from the
    record's bytes: alpha to alpha_trim are one run of doubles, _aero_fields)."""
    alpha, beta, p, q, r, trim = _SIX.unpack_from(record, _aero_fields()[0])
    return np.array([alpha - trim, beta, p, q, r])


@functools.cache
def _aero_fields():
    """(offset of alpha, of airspeed) in an AeroState's bytes, the six doubles from alpha to
    alpha_trim and the seven from airspeed to down each one run (checked here)."""
    layout = aero_layout()
    names = ('alpha', 'beta', 'p', 'q', 'r', 'alpha_trim')
    full = ('airspeed', 'roll', 'pitch', 'yaw', 'north', 'east', 'down')
    for run in (names, full):
        if [layout.offset(n) - layout.offset(run[0]) for n in run] != list(range(0, 8 * len(run), 8)):
            raise RuntimeError('AeroState: its doubles are not where fill_aero_state writes them')
    if layout.offset('header.stamp.sec') != HEADER_STAMP:
        raise RuntimeError('AeroState: the stamp is not at HEADER_STAMP')
    return layout.offset('alpha'), layout.offset('airspeed')


_SIX, _SEVEN = struct.Struct('<6d'), struct.Struct('<7d')


def fill_aero_state(buf, y, alpha_trim, ns, x_full=None):
    """An AeroState buffer (aero_layout().buffer()) from [alpha - alpha_trim, beta, p, q, r]
    stamped `ns` (and the 6-DOF state if given, as aero_state_msg); its bytes. Written with
    struct into the buffer's bytes (a record's fields one by one cost five times as much)."""
    alpha, airspeed = _aero_fields()
    _TIME.pack_into(buf, HEADER_STAMP, *divmod(ns, 1_000_000_000))
    _SIX.pack_into(buf, alpha, y[0] + alpha_trim, y[1], y[2], y[3], y[4], alpha_trim)
    if x_full is not None:
        buf[0]['full_state'] = True
        _SEVEN.pack_into(buf, airspeed, x_full[0], x_full[8], x_full[7], x_full[6], x_full[9],
                         x_full[10], x_full[11])
    return buf.tobytes()


_FIVE = struct.Struct('<5d')


def measured_bytes(raw, y, alpha_trim) -> bytearray:
    """The bytes `raw` of an AeroState (its stamp and full state kept) with the measurement
    `y` = [alpha - alpha_trim, beta, p, q, r] in place of its own, and its tag zeroed: what
    the sensors seal and send."""
    out = bytearray(raw)
    _FIVE.pack_into(out, _aero_fields()[0], y[0] + alpha_trim, y[1], y[2], y[3], y[4])
    out[-TAG:] = bytes(TAG)
    return out


def commands_of(record) -> tuple[np.ndarray, np.ndarray]:
    """(command (6,), reference (2,)) of a SurfaceCommands record, rad; ValueError if not
    finite."""
    command, reference = np.array(record['command']), np.array(record['reference'])
    if not (np.isfinite(command).all() and np.isfinite(reference).all()):
        raise ValueError(f'non-finite surface command {command.tolist()} or reference '
                         f'{reference.tolist()}')
    return command, reference


@functools.cache
def _commands_at() -> int:
    """The offset of a SurfaceCommands' command, its reference right after it (checked)."""
    layout = commands_layout()
    if layout.offset('reference') != layout.offset('command') + 48 or \
            layout.offset('header.stamp.sec') != HEADER_STAMP:
        raise RuntimeError('SurfaceCommands: the fields are not where fill_commands writes them')
    return layout.offset('command')


_EIGHT = struct.Struct('<8d')


def fill_commands(buf, command, reference, ns) -> bytes:
    """A SurfaceCommands buffer (commands_layout().buffer()) stamped `ns`; its bytes."""
    _TIME.pack_into(buf, HEADER_STAMP, *divmod(ns, 1_000_000_000))
    _EIGHT.pack_into(buf, _commands_at(), *command, *reference)
    return buf.tobytes()


@functools.cache
def active_tail(active: tuple = ()) -> bytes:
    """The bytes of a FaultState's `active` lines, as they end a SurfaceStages."""
    from rclpy.serialization import serialize_message

    from pftc_interfaces.msg import FaultState
    fixed = Layout(FaultState, stop='active').itemsize
    return serialize_message(FaultState(active=list(active)))[fixed:]


@functools.cache
def stages_tail(lanes: int = 1, lane_in=(1, 0, 0), lane_check=(0, 0, 0), marks: int = 0,
                active: tuple = ()) -> bytes:
    """The bytes that end a SurfaceStages after its layout's fixed part: the faults' `active`
    lines, the lane block and a zeroed tag (Sealer.seal sets it)."""
    return active_tail(active) + bytes([lanes, *lane_in, *lane_check, marks]) + bytes(TAG)


def tail_whole(raw, layout) -> bool:
    """Whether the bytes after a SurfaceStages' or Telemetry's fixed part (`layout`, stopped
    at faults.active) are whole: the `active` lines, the lane block and the tag. With no
    active line (what the actuators send) their size is exact; otherwise rclpy must read the
    message."""
    import struct
    rest = len(raw) - layout.itemsize
    if rest < 4:
        return False
    count, = struct.unpack_from('<I', raw, layout.itemsize)
    if count == 0:
        return rest == 4 + LANE_BLOCK + TAG
    from rclpy.serialization import deserialize_message
    try:
        deserialize_message(bytes(raw), layout.msg_type)
    except Exception:                  # rclpy's RMWError: cut short
        return False
    return True


@functools.cache
def nan_faults() -> bytes:
    """A FaultState's bytes (effectiveness NaN, nothing active) and a zero lane block and tag,
    ending a state-only Telemetry."""
    from rclpy.serialization import serialize_message

    from pftc_interfaces.msg import FaultState
    return serialize_message(FaultState(effectiveness=np.full(6, np.nan)))[4:] + \
        bytes(LANE_BLOCK + TAG)


def fill_telemetry_bytes(buf, state: bytes, stages=None, stages_raw=b'') -> bytes:
    """A Telemetry (telemetry_layout().buffer()) of one period: the AeroState bytes `state`
    of the period's start and its SurfaceStages (`stages` record, `stages_raw` its bytes), or
    the state alone (frame false, the rest NaN). Its bytes."""
    layout = telemetry_layout()
    r = buf[0]
    s0, s1 = layout.spans['state']
    a0 = aero_layout().spans['header'][0]
    if stages is None:
        buf.view(np.uint8)[s0:s1] = np.frombuffer(state, np.uint8, s1 - s0, a0)
        r['header.stamp.sec'], r['header.stamp.nanosec'] = (r['state.header.stamp.sec'],
                                                            r['state.header.stamp.nanosec'])
        r['frame'] = False
        r['reference'], r['command'], r['position'] = np.nan, np.nan, np.nan
        return buf.tobytes() + nan_faults()
    # a frame: byte ranges of the telemetry's template, the state and the stages, joined
    sources = (_telemetry_frame_template(), state, stages_raw, bytes(TAG))
    return b''.join([sources[source][start:end]
                     for source, start, end in _telemetry_recipe(stages.dtype)])


@functools.cache
def _telemetry_frame_template() -> bytes:
    """A Telemetry frame's constant bytes (its layout's template with frame true)."""
    buf = telemetry_layout().buffer()
    buf[0]['frame'] = True
    return buf.tobytes()


@functools.cache
def _telemetry_recipe(stages_dtype) -> tuple:
    """How a frame's bytes are made of (source, start, end) ranges - source 0 the frame's
    template, 1 the state's bytes, 2 the stages' - for stages of `stages_dtype`: the header's
    stamp, the reference, the command and the positions at the period's start from the
    stages, the state from the state, the faults and lane block after the stages' fixed
    part, the tag field zeroed (source 3), the rest (lengths, padding, frame) the
    template's. Each field is copied whole from a field of the same type; adjacent ranges of
    one source are merged."""
    layout = telemetry_layout()
    fields = layout.dtype.fields
    stage_fields = stages_dtype.fields
    s0, s1 = layout.spans['state']
    a0 = aero_layout().spans['header'][0]
    ranges = []                       # (telemetry offset, source, start, end)
    for name, field in (('header.stamp.sec', 'header.stamp.sec'),
                        ('header.stamp.nanosec', 'header.stamp.nanosec'),
                        ('reference', 'reference'), ('command', 'command'),
                        ('position', 'position_start')):
        dtype, offset = fields[name][:2]
        if stage_fields[field][0] != dtype:
            raise RuntimeError(f'Telemetry {name} and SurfaceStages {field} differ in type')
        ranges.append((offset, 2, stage_fields[field][1], stage_fields[field][1] + dtype.itemsize))
    ranges.append((s0, 1, a0, a0 + s1 - s0))
    ranges.sort()
    recipe, at = [], 0
    for offset, source, start, end in ranges:
        if offset > at:
            recipe.append((0, at, offset))
        recipe.append((source, start, end))
        at = offset + end - start
    if at != layout.itemsize:
        recipe.append((0, at, layout.itemsize))
    recipe.append((2, stage_fields['faults.header.stamp.sec'][1], -TAG))
    recipe.append((3, 0, TAG))                      # the tag field, zeroed
    merged = [recipe[0]]
    for source, start, end in recipe[1:]:
        last = merged[-1]
        if source == last[0] and start == last[2]:
            merged[-1] = (source, last[1], end)
        else:
            merged.append((source, start, end))
    return tuple(merged)
