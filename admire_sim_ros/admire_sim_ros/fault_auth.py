"""Who may inject: the per-run key and the authentication tags of fault requests and fault
lists, ROS-free.

A run's key is 32 random bytes written as 64 hex digits to a file only its owner may read
(mode 0600; launch.sh creates one per run under the run's log folder). A tag is
HMAC-SHA256(key, canonical encoding), as 64 hex digits. The canonical encoding is
unambiguous: a label naming the kind of message, the fully qualified service or topic name
(a request for /uav1 is no request for /uav2), the counter (requests) or sequence number
(lists), then every field in a fixed order, strings and arrays with their length first,
floats as their IEEE 754 bits.

Freshness: a request's counter is the client's wall clock in ns (time.time_ns()); the
injector takes only a counter greater than the last one it accepted from that key, and
greater than its own start time (a request recorded before it started is old), and not more
than MAX_AHEAD_NS ahead of its own clock (one huge counter would otherwise lock every later
request out). A list's sequence number must be greater than the last one applied.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
import stat
import struct
import time

#: bytes of a run's key: the key of the fault requests and lists here, and of the flight
#: topics' tags (admire_sim_ros.flight_tags)
KEY_BYTES = 32
TAG_CHARS = 64
MAX_AHEAD_NS = 60 * 1_000_000_000          # a counter at most 60 s ahead of the injector's clock
ENV_KEY_FILE = 'PFTC_FAULT_KEY_FILE'
#: the latest launch.sh run's key, from the repository root (launch.sh links log/launch/latest)
LATEST_KEY = 'log/launch/latest/fault.key'


class KeyFileError(ValueError):
    """A key file that cannot be used, saying why."""


def write_key(path) -> bytes:
    """Create a new key file (mode 0600, refused if it exists); returns the key."""
    key = secrets.token_bytes(KEY_BYTES)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'w') as f:
        f.write(key.hex() + '\n')
    return key


def load_key(path) -> bytes:
    """The key in `path`, refused (KeyFileError) when the file is missing, not a regular file
    (a symlink, FIFO, device, socket or folder), readable or writable by group or others,
    owned by another user, or not 64 hex digits. Opened without blocking (O_NONBLOCK: a FIFO
    would otherwise wait in open() for a writer for ever) and checked before it is read."""
    path = os.fspath(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, 'O_NOFOLLOW', 0))
    except FileNotFoundError:
        raise KeyFileError(f'key file {path!r} not found') from None
    except OSError as exc:            # ELOOP: a symlink; ENXIO: a socket
        raise KeyFileError(f'key file {path!r}: {exc.strerror or exc}; a key file must be a '
                           f'regular file') from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            from admire_sim_ros.files import file_kind
            raise KeyFileError(f'key file {path!r} is a {file_kind(st.st_mode)}, not a regular '
                               f'file (a FIFO, device, socket or folder is refused)')
        if st.st_mode & 0o077:
            raise KeyFileError(f'key file {path!r} has mode {stat.S_IMODE(st.st_mode):04o}; '
                               f'others could read it: chmod 600 it (or use a new run\'s key)')
        if st.st_uid != os.getuid():
            raise KeyFileError(f'key file {path!r} belongs to another user (uid {st.st_uid})')
        text = os.read(fd, 4 * TAG_CHARS).decode('ascii', 'replace').strip()
    finally:
        os.close(fd)
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b''
    if len(key) != KEY_BYTES:
        raise KeyFileError(f'key file {path!r} does not hold {2 * KEY_BYTES} hex digits')
    return key


def find_key(key_file=None):
    """(key, path) of a command line's key (fault-inject, pftc-reference): `key_file` (its
    --key-file), else $PFTC_FAULT_KEY_FILE, else LATEST_KEY; KeyFileError when none is found
    or it cannot be used (load_key)."""
    path = key_file or os.environ.get(ENV_KEY_FILE) or LATEST_KEY
    if not (key_file or os.environ.get(ENV_KEY_FILE)) and not os.path.exists(path):
        raise KeyFileError(f'no key file: give --key-file FILE or set {ENV_KEY_FILE} (launch.sh '
                           f'prints both), or run from the repository root after launch.sh '
                           f'({LATEST_KEY})')
    return load_key(path), path


# --- the canonical encoding ------------------------------------------------------------------

def _u(n: int, fmt='<Q') -> bytes:
    return struct.pack(fmt, n)


def _s(text: str) -> bytes:
    b = text.encode('utf-8', 'surrogatepass')
    return _u(len(b)) + b


def _floats(values) -> bytes:
    values = [float(v) for v in values]
    return _u(len(values)) + struct.pack(f'<{len(values)}d', *values)


def _ints(values, fmt) -> bytes:
    values = [int(v) for v in values]
    return _u(len(values)) + struct.pack(f'<{len(values)}{fmt}', *values)


def inject_bytes(name, counter, actuators, type, value, start_now, start_time, duration) -> bytes:
    """The canonical encoding of an InjectFault request to the service `name`."""
    return b''.join([_s('pftc/inject_fault/1'), _s(name), _u(counter), _u(len(actuators)),
                     *(_s(a) for a in actuators), _s(type), _floats([value]),
                     _u(bool(start_now), '<B'), _floats([start_time, duration])])


def clear_bytes(name, counter, fault_ids, all) -> bytes:
    """The canonical encoding of a ClearFaults request to the service `name`."""
    return b''.join([_s('pftc/clear_faults/1'), _s(name), _u(counter), _ints(fault_ids, 'I'),
                     _u(bool(all), '<B')])


def fault_list_bytes(name, msg) -> bytes:
    """A FaultList's content: its topic, sequence, stamp and every array (each with its length:
    arrays of unequal length encode unambiguously too)."""
    return b''.join([_s('pftc/fault_commands/1'), _s(name), _u(msg.sequence),
                     struct.pack('<iI', msg.header.stamp.sec, msg.header.stamp.nanosec),
                     _ints(msg.ids, 'I'), _ints(msg.actuators, 'B'), _u(len(msg.types)),
                     *(_s(t) for t in msg.types), _floats(msg.start), _floats(msg.end),
                     _floats(msg.values)])


def tag(key: bytes, data: bytes) -> str:
    """HMAC-SHA256 of `data` under `key`, as 64 hex digits."""
    return hmac.new(key, data, hashlib.sha256).hexdigest()


_HEX_TAG = re.compile(f'[0-9a-fA-F]{{{TAG_CHARS}}}')


def tag_form(given) -> str | None:
    """None when `given` has a tag's form (64 hex digits), else the reason: the cheap check,
    before any content is encoded."""
    if not given:
        return 'untagged (no authentication tag)'
    if not isinstance(given, str) or len(given) != TAG_CHARS or not _HEX_TAG.fullmatch(given):
        return f'not a tag ({TAG_CHARS} hex digits expected)'
    return None


def check_tag(key: bytes, data, given) -> str | None:
    """None when `given` is the tag of data (bytes, or a function making them, called only
    for a well-formed tag) under key, else the reason."""
    reason = tag_form(given)
    if reason is not None:
        return reason
    if callable(data):
        data = data()
    if not hmac.compare_digest(tag(key, data), given.lower()):
        return 'wrong tag (not signed with this run\'s key, or altered)'
    return None


def check_fault_list(key: bytes, name: str, msg) -> str | None:
    """None when FaultList `msg` on topic `name` is tagged with key, else why not: arrays of
    more than actuators.MAX_FAULTS entries are refused before any work on the content."""
    from admire_sim_ros.actuators import MAX_FAULTS
    sizes = [len(getattr(msg, k)) for k in ('ids', 'actuators', 'types', 'start', 'end',
                                              'values')]
    if max(sizes) > MAX_FAULTS:
        return f'ids: arrays of {max(sizes)} entries; at most {MAX_FAULTS}'
    reason = check_tag(key, lambda: fault_list_bytes(name, msg), msg.tag)
    return None if reason is None else f'tag: {reason}'


# --- the request side ------------------------------------------------------------------------

def request_bytes(name, request) -> bytes:
    """The canonical bytes of an InjectFault or ClearFaults request (told apart by its fields)."""
    if hasattr(request, 'fault_ids'):
        return clear_bytes(name, request.counter, list(request.fault_ids), request.all)
    return inject_bytes(name, request.counter, list(request.actuators), request.type,
                        request.value, request.start_now, request.start_time, request.duration)


def sign_request(key: bytes, name: str, request, counter: int | None = None):
    """Set the request's counter (default: time.time_ns()) and tag, in place; returns it."""
    request.counter = time.time_ns() if counter is None else counter
    request.tag = tag(key, request_bytes(name, request))
    return request


class ReplayGuard:
    """The injector's side: a counter must be newer than the last accepted one (initially the
    guard's creation time) and not far ahead of this clock."""

    def __init__(self, clock=time.time_ns):
        self.clock = clock
        self.last = clock()

    def check(self, counter: int) -> str | None:
        """None when `counter` may be accepted, else the reason (replayed, old, or too far
        ahead)."""
        if counter <= self.last:
            return (f'counter: {counter} is not newer than the last accepted ({self.last}): '
                    f'a replayed or an old request (sign it again and resend)')
        ahead = counter - self.clock()
        if ahead > MAX_AHEAD_NS:
            return (f'counter: {counter} is {ahead / 1e9:.3g} s ahead of this clock (at most '
                    f'{MAX_AHEAD_NS / 1e9:g} s; the counter is the wall clock in ns)')
        return None

    def accept(self, counter: int):
        """Record `counter` as the last accepted (after the request was carried out)."""
        self.last = counter
