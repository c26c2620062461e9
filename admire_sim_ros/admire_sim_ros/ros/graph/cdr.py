"""The flight messages as bytes: a message type's CDR layout as a numpy structured dtype.

rclpy turns every message it takes into a Python object and every object it publishes back
into bytes, field by field; on the lockstep loop that conversion was a third of the main
thread's time (py-spy of the loop: `*_convert_to_py`, the messages' `__init__` and setters).
The four hot topics (aero_state, measured_state, surface_commands, surface_stages) and the
telemetry therefore go as bytes: the nodes subscribe with `raw=True` and publish `bytes`, and
read and write the fields through a `Layout`, one `np.frombuffer` to take a message and one
`tobytes` to send one. Other ROS tools see ordinary messages: the bytes are what rclpy's own
`serialize_message` makes of the same values (test/test_cdr.py checks every field of every
layout against it).

The encoding (OMG XCDR1 "plain CDR", little endian, as rmw_fastrtps writes ROS 2 messages):
a 4-byte encapsulation header 00 01 00 00, then the fields in order, each primitive aligned to
its own size (at most 8) counted from the first byte after the header; nested messages add no
alignment of their own; a string is a uint32 length (NUL included), its bytes and a NUL; a
sequence a uint32 count and its elements. A layout fixes each string's and sequence's size
(`sizes`; strings default to '', sequences to 0), so it describes one size of message exactly;
a message of another size (a frame_id some other publisher set) does not match it (`decode`
returns None) and the caller takes the slow path through rclpy. Fields from `stop` on (a
string sequence, say) are the message's tail: bytes after the fixed part, which `decode`
leaves alone and `encode` appends.
"""
from __future__ import annotations

import importlib
import struct

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'     # plain CDR, little endian
_BASIC = {'double': 'f8', 'float': 'f4', 'boolean': '?', 'octet': 'u1', 'uint8': 'u1',
          'int8': 'i1', 'char': 'u1', 'uint16': 'u2', 'int16': 'i2', 'uint32': 'u4',
          'int32': 'i4', 'uint64': 'u8', 'int64': 'i8'}


def _align(pos: int, n: int) -> int:
    return pos + (-pos) % n


def _message_class(namespaced):
    return getattr(importlib.import_module('.'.join(namespaced.namespaces)), namespaced.name)


class Layout:
    """The CDR bytes of `msg_type` with the given string and sequence sizes, as a numpy
    structured dtype: field names dotted as in the message ('header.stamp.sec',
    'faults.effectiveness'); a string's or a sequence's length word is '<name>#n'.

    sizes: {'dotted.name': str for a string's value, int for a sequence's count}
    stop: the first field of the tail (not in the layout); None: the whole message
    origin, encapsulated: for a nested message read on its own (a tail), the offset its
    first byte has in the stream (only origin mod 8 matters) and no header.
    """

    def __init__(self, msg_type, sizes=None, stop=None, origin=0, encapsulated=True):
        self.msg_type = msg_type
        self.sizes = dict(sizes or {})
        self._stop, self._sized = stop, set()
        self._names, self._formats, self._offsets = [], [], []
        self.constants = []                # (offset, bytes) every message of the layout has
        self.spans = {}                    # nested message name -> (start, end) in the buffer
        self._base = len(ENCAPSULATION) if encapsulated else 0
        self._origin = origin
        if encapsulated:
            self._field('_encapsulation', ('u1', (4,)), -len(ENCAPSULATION) + origin)
            self.constants.append((0, ENCAPSULATION))
        self.stopped = False
        end = self._walk(msg_type, '', origin)
        self.tail_origin = end if self.stopped else None     # stream offset of the tail
        unused = set(self.sizes) - self._sized
        if unused:
            raise ValueError(f'Layout of {msg_type.__name__}: no string or sequence field '
                             f'{sorted(unused)}')
        if stop is not None and not self.stopped:
            raise ValueError(f'Layout of {msg_type.__name__}: no field {stop!r} to stop at')
        self.itemsize = end - origin + self._base
        self.dtype = np.dtype({'names': self._names, 'formats': self._formats,
                               'offsets': self._offsets, 'itemsize': self.itemsize})
        template = bytearray(self.itemsize)
        for offset, value in self.constants:
            template[offset:offset + len(value)] = value
        self._template = np.frombuffer(bytes(template), self.dtype, count=1)

    # --- building --------------------------------------------------------------------------
    def _field(self, name, fmt, pos):
        self._names.append(name)
        self._formats.append(fmt)
        self._offsets.append(pos - self._origin + self._base)

    def _walk(self, msg_type, prefix, pos):
        from rosidl_parser.definition import (
            AbstractSequence,
            AbstractString,
            Array,
            BasicType,
            NamespacedType,
        )
        for name, slot in zip(msg_type.get_fields_and_field_types(), msg_type.SLOT_TYPES):
            full = prefix + name
            if full == self._stop:
                self.stopped = True
                return pos
            if isinstance(slot, BasicType):
                fmt = _BASIC[slot.typename]
                pos = _align(pos, np.dtype(fmt).itemsize)
                self._field(full, fmt, pos)
                pos += np.dtype(fmt).itemsize
            elif isinstance(slot, NamespacedType):
                sub = _message_class(slot)
                pos = self._walk(sub, full + '.', pos)
                if self.stopped:
                    return pos
            elif isinstance(slot, AbstractString):
                value = self.sizes.get(full, '')
                self._sized.add(full)
                data = value.encode() + b'\x00'
                pos = _align(pos, 4)
                self._field(full + '#n', 'u4', pos)
                self.constants.append((pos - self._origin + self._base,
                                       np.uint32(len(data)).tobytes()))
                self._field(full, ('u1', (len(data),)), pos + 4)
                self.constants.append((pos + 4 - self._origin + self._base, data))
                pos += 4 + len(data)
            elif isinstance(slot, (Array, AbstractSequence)) and isinstance(slot.value_type,
                                                                             BasicType):
                fmt = _BASIC[slot.value_type.typename]
                size = np.dtype(fmt).itemsize
                if isinstance(slot, Array):
                    count = slot.size
                else:
                    count = int(self.sizes.get(full, 0))
                    self._sized.add(full)
                    pos = _align(pos, 4)
                    self._field(full + '#n', 'u4', pos)
                    self.constants.append((pos - self._origin + self._base,
                                           np.uint32(count).tobytes()))
                    pos += 4
                if count:
                    pos = _align(pos, size)
                    self._field(full, (fmt, (count,)), pos)
                    pos += count * size
            else:
                raise ValueError(f'Layout of {self.msg_type.__name__}: field {full!r} '
                                 f'({type(slot).__name__}) has no fixed layout; stop before it')
        if prefix:                     # from its first field (aligned) to its end
            first = next(o for n, o in zip(self._names, self._offsets) if n.startswith(prefix))
            self.spans[prefix[:-1]] = (first, pos - self._origin + self._base)
        return pos

    # --- using -----------------------------------------------------------------------------
    def decode(self, raw):
        """The message's fields as a read-only record (a view of `raw`), or None when `raw`
        is not a message of this layout (other sizes, another encoding, too short). With a
        tail the bytes after the fixed part are raw[layout.itemsize:]."""
        if len(raw) < self.itemsize or (self.tail_origin is None and len(raw) != self.itemsize):
            return None
        for offset, value in self.constants:
            if raw[offset:offset + len(value)] != value:
                return None
        return np.frombuffer(raw, self.dtype, count=1)[0]

    def conform(self, msg):
        """`msg` (of msg_type) with its strings set to this layout's values (a frame_id
        cleared): what a message of another publisher becomes before `decode`. Returns msg."""
        for name in self._sized:
            value = self.sizes.get(name, '')
            if isinstance(value, str):
                *path, last = name.split('.')
                holder = msg
                for part in path:
                    holder = getattr(holder, part)
                setattr(holder, last, value)
        return msg

    def offset(self, name: str) -> int:
        """Byte offset of field `name` in the buffer."""
        return self.dtype.fields[name][1]

    def buffer(self) -> np.ndarray:
        """A message of this layout to fill: a (1,) array of the dtype, its constant fields
        (header, lengths) set, the rest zero. Its bytes are `encode(buffer)`."""
        return self._template.copy()

    def encode(self, buffer, tail: bytes = b'') -> bytes:
        return buffer.tobytes() + tail


def set_stamp(record, field: str, ns: int):
    """Set the builtin_interfaces/Time `field` ('header.stamp') of a record to `ns`."""
    record[field + '.sec'], record[field + '.nanosec'] = divmod(ns, 1_000_000_000)


#: a builtin_interfaces/Time in CDR: sec (int32), then nanosec (uint32)
_TIME = struct.Struct('<iI')


def _time_of(record, field: str) -> tuple:
    """(sec, nanosec) of a record's builtin_interfaces/Time `field`, read from the record's
    bytes with struct (a record's fields by name cost several times as much)."""
    fields = record.dtype.fields
    at = fields[field + '.sec'][1]
    if fields[field + '.nanosec'][1] != at + 4:
        raise ValueError(f'{field}: not a builtin_interfaces/Time')        # unreachable
    return _TIME.unpack_from(record, at)


def stamp_ns(record, field: str = 'header.stamp') -> int:
    sec, nanosec = _time_of(record, field)
    return sec * 1_000_000_000 + nanosec


def stamp_s(record, field: str = 'header.stamp') -> float:
    """The builtin_interfaces/Time `field` of a record in seconds (as from_time)."""
    sec, nanosec = _time_of(record, field)
    return sec + nanosec * 1e-9
