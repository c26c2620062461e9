"""Authentication tags of the flight topics' messages, and the replay guard (ROS-free).

Every message on a flight topic (aero_state, measured_state, surface_commands, surface_stages,
telemetry, surface_positions, flight_condition, listener_progress; with lanes, each lane's own
measured_state and surface_commands; the operator's reference_command and the nodes' refusal
counts on flight_refusals) carries a tag that only a holder of the run's key can make: a
receiver refuses a message whose tag does not verify, so a process without the key cannot
write the loop's topics, move the reference or change the run's refusal counts.

Keys. The run's key is the fault key of fault_auth (32 random bytes, a 0600 file per run).
Each topic has its own key derived from it,

    topic_key = HMAC-SHA256(run_key, S("pftc/flight_topic_key/1") || S(topic))        32 bytes

for three reasons: a key serves one purpose only (the run key also signs fault requests and
fault lists; no flight tag can then be valid as one of those, whatever the bytes); a launcher
can derive the keys and give each process only those of the topics it reads or writes, so
that a lane's controller, holding its own measured_state's and surface_commands' keys, cannot
sign another lane's commands or the plant's state; and per-lane topics get per-lane keys
without a key file each. The keys are symmetric: whoever can check a topic's tags can also
make them, so a process can forge only on the topics it already reads or writes.

Tags. With S(x) = the UTF-8 bytes of x preceded by their length as an unsigned 64-bit little
endian integer, and U64(n) = n as an unsigned 64-bit little endian integer:

    tag = BLAKE2b(key = topic_key, digest size 16 bytes,
                  S("pftc/flight_tag/1") || S(topic) || U64(period) || payload)

- topic: the fully qualified topic name ('/uav1/lane2/surface_commands'), so that a message
  of one aircraft or lane is no message of another (its key differs too);
- period: the control period the message is stamped with, an integer in [0, 2^64): the
  receiver computes it from the stamp it decodes (the stamp is also in the payload), and the
  replay guard compares it; on reference_command the stamp in ns (the sender's wall clock),
  on flight_refusals the report's sequence (the node's wall clock in ns), also in the payload;
- payload: the message's CDR serialisation as it goes on the wire (the 4-byte encapsulation
  header 00 01 00 00 included; admire_sim_ros/ros/graph/cdr.py, or rclpy.serialization.
  serialize_message) with the tag field zeroed. The tag field is the message's last field,
  `uint8[16] tag`: a fixed array of bytes, aligned to 1, so its 16 bytes are always the last
  16 of the serialisation (rmw_fastrtps pads nothing after the last field), whatever the
  message's strings and sequences before it. A sender fills the message with the tag zeroed,
  serialises it, computes the tag over those bytes and writes it into the last 16; a receiver
  takes the bytes as they came, reads the last 16 as the tag and computes over the bytes with
  those 16 zeroed. A zeroed field rather than a shorter payload: the bytes signed are then
  themselves a message of the type (the one with an all-zero tag), which any CDR tool can
  read. Both sides work on the bytes that travel (the loop's topics are published and taken
  as bytes), never on a message re-serialised from its fields.

Keyed BLAKE2b (RFC 7693) rather than HMAC-SHA256, which derives the topic keys: BLAKE2 takes
a key as its own first block and has no length extension, so keyed BLAKE2b is a MAC as it
stands, without HMAC's two nested hashes; Python's hashlib carries it. A tag is then
one copy of a state prepared per topic (the key and the fixed part taken in), two updates and
a digest: in the loop's callbacks the tags cost about 70 % of what they cost with two
prepared SHA-256 states (docs/benchmarks.md, "The nodes' callbacks"), and ten tags a period
are a share of the loop's CPU that matters.

16 bytes (128 bits): BLAKE2's digest size is a parameter of the hash, not a cut, and a forger
has to send each guess for a receiver to check, which refuses and counts it, so a 2^-128
chance a guess is far out of reach; the field stays a small fixed array. An all-zero tag is
an untagged message (a real tag is all zeros with probability 2^-128).

Replay. A genuine message recorded and sent again carries a valid tag: `ReplayGuard`, one
per (topic, sender), takes a period only once, refusing one at or before the last it accepted
('replay'); in lockstep, where the receiver knows the period it waits for (the one after the
last it accepted, or the one `expect` sets), it also refuses any other ('wrong period'). The
first message may be of any period (a node joining a flight in progress), as with topics.Reach,
but now only an authentic one. In lockstep the plant re-publishes the period it waits at, and
the loop's nodes answer a repeat of the period they answered last with the same answer
(topics.Answers): the guard refuses that repeat as a 'replay', and a node may still re-send its
stored answer for `guard.last` (it takes nothing from the message). Refusals are counted by
reason: 'untagged', 'bad tag', 'replay', 'wrong period'.
"""
from __future__ import annotations

import hashlib
import hmac
import numbers
import struct

from admire_sim_ros.fault_auth import KEY_BYTES

TAG_BYTES = 16
TOPIC_KEY_LABEL = 'pftc/flight_topic_key/1'
TAG_LABEL = 'pftc/flight_tag/1'
MAX_PERIOD = 2 ** 64 - 1
ZERO_TAG = bytes(TAG_BYTES)
_U64 = struct.Struct('<Q').pack

UNTAGGED, BAD_TAG, REPLAY, WRONG_PERIOD = 'untagged', 'bad tag', 'replay', 'wrong period'
REASONS = (UNTAGGED, BAD_TAG, REPLAY, WRONG_PERIOD)


def _s(text: str) -> bytes:
    """S(text): its UTF-8 bytes after their length (unsigned 64-bit little endian)."""
    b = text.encode('utf-8')
    return struct.pack('<Q', len(b)) + b


def _topic(topic) -> str:
    if not isinstance(topic, str) or not topic.startswith('/') or '\x00' in topic:
        raise ValueError(f'topic: a fully qualified topic name (/...) is expected, got '
                         f'{topic!r:.60}')
    try:
        topic.encode('utf-8')
    except UnicodeEncodeError:
        raise ValueError(f'topic: {topic!r:.60} is not valid UTF-8') from None
    return topic


def _key(key, what: str = 'key') -> bytes:
    if not isinstance(key, (bytes, bytearray, memoryview)) or len(key) != KEY_BYTES:
        raise ValueError(f'{what}: {KEY_BYTES} bytes are expected, got '
                         f'{type(key).__name__}' + (f' of {len(key)} bytes'
                                                    if hasattr(key, '__len__') else ''))
    return bytes(key)


def _period(period) -> bool:
    """True for an integer (Python's or numpy's) in [0, 2^64)."""
    if type(period) is int:                      # the common case, without the ABC check
        return 0 <= period <= MAX_PERIOD
    return not isinstance(period, bool) and isinstance(period, numbers.Integral) and \
        0 <= period <= MAX_PERIOD


def _keyed(key: bytes, data: bytes = b''):
    """A keyed BLAKE2b state of TAG_BYTES digest bytes (RFC 7693's keyed mode) with `data`
    taken in."""
    return hashlib.blake2b(data, key=key, digest_size=TAG_BYTES)


def topic_key(run_key: bytes, topic: str) -> bytes:
    """The key of one topic's tags, derived from the run's key (see the module docstring).

    Parameters
    ----------
    run_key : bytes
        The run's key (fault_auth.load_key), 32 bytes.
    topic : str
        The fully qualified topic name.

    Returns
    -------
    bytes
        32 bytes.

    Raises
    ------
    ValueError
        For a key of another length or a topic name that is not fully qualified.
    """
    return hmac.new(_key(run_key, 'run_key'), _s(TOPIC_KEY_LABEL) + _s(_topic(topic)),
                    hashlib.sha256).digest()


def signed_bytes(topic: str, period: int, payload) -> bytes:
    """Everything the tag covers, in order: S(TAG_LABEL) || S(topic) || U64(period) ||
    payload. Raises ValueError for a topic or period that cannot be encoded."""
    if not _period(period):
        raise ValueError(f'period: an integer in [0, 2^64) is expected, got {period!r:.40}')
    return _s(TAG_LABEL) + _s(_topic(topic)) + struct.pack('<Q', int(period)) + bytes(payload)


def tag(key: bytes, topic: str, period: int, payload) -> bytes:
    """The tag of a message.

    Parameters
    ----------
    key : bytes
        The topic's key (topic_key), 32 bytes.
    topic : str
        The fully qualified topic name.
    period : int
        The control period the message is stamped with, in [0, 2^64).
    payload : bytes-like
        The message's CDR bytes with the tag field zeroed.

    Returns
    -------
    bytes
        TAG_BYTES bytes.

    Raises
    ------
    ValueError
        For a key, topic or period that is not accepted.
    """
    return _keyed(_key(key), signed_bytes(topic, period, payload)).digest()


def tag_form(given) -> str | None:
    """None when `given` can be a tag (TAG_BYTES bytes, not all zero), else the reason:
    UNTAGGED for none (None, empty, all zeros), BAD_TAG for bytes of another length."""
    if given is None or len(given) == 0:
        return UNTAGGED
    given = bytes(given)
    if len(given) != TAG_BYTES:
        return BAD_TAG
    if given == ZERO_TAG:
        return UNTAGGED
    return None


def check(key: bytes, topic: str, period, payload, given) -> str | None:
    """Whether `given` is the message's tag.

    Parameters
    ----------
    key, topic, period, payload
        As for `tag`; a period that cannot be encoded has no valid tag.
    given : bytes-like or None
        The tag the message carries.

    Returns
    -------
    str or None
        None when it verifies (compared in constant time, hmac.compare_digest), else UNTAGGED
        or BAD_TAG.

    Raises
    ------
    ValueError
        For a key or topic that is not accepted (the receiver's own mistake, not the
        message's).
    """
    reason = tag_form(given)
    if reason is not None:
        return reason
    key, topic = _key(key), _topic(topic)
    if not _period(period):
        return BAD_TAG
    return None if hmac.compare_digest(tag(key, topic, period, payload), bytes(given)) \
        else BAD_TAG


# --- on CDR bytes ----------------------------------------------------------------------------

def split_cdr(raw, offset: int | None = None):
    """A serialised message as (payload, given tag): the payload the bytes with the tag field
    zeroed, the tag the field's bytes. `offset`: the tag field's offset in the bytes (None:
    the last TAG_BYTES bytes, where the last field `uint8[16] tag` lies).

    Raises
    ------
    ValueError
        For bytes too short to hold the field there.
    """
    raw = bytes(raw)
    if offset is None:
        offset = len(raw) - TAG_BYTES
    if not 0 <= offset <= len(raw) - TAG_BYTES:
        raise ValueError(f'raw: {len(raw)} bytes hold no tag field at offset {offset}')
    return (raw[:offset] + ZERO_TAG + raw[offset + TAG_BYTES:],
            raw[offset:offset + TAG_BYTES])


def seal_cdr(key: bytes, topic: str, period: int, raw, offset: int | None = None) -> bytes:
    """The serialised message `raw` with its tag field set: the tag over raw with the field
    zeroed (whatever it held), written into the field (split_cdr's `offset`)."""
    payload, _ = split_cdr(raw, offset)
    if offset is None:
        offset = len(payload) - TAG_BYTES
    return payload[:offset] + tag(key, topic, period, payload) + payload[offset + TAG_BYTES:]


def check_cdr(key: bytes, topic: str, period, raw, offset: int | None = None) -> str | None:
    """`check` of a serialised message as received: None, UNTAGGED or BAD_TAG (also for bytes
    too short to hold a tag)."""
    try:
        payload, given = split_cdr(raw, offset)
    except ValueError:
        return BAD_TAG
    return check(key, topic, period, payload, given)


class TopicTagger:
    """The tags of one topic, its key derived once and its fixed part (label and topic)
    taken into a keyed BLAKE2b state once: what a node keeps per topic it publishes or takes.
    A tag copies that state (one C call of hashlib), takes the period and the payload in and
    finishes: the bytes of the module's `tag` (the tests compare them). Works on the received
    bytes in place (no copy with the tag zeroed).

    Parameters
    ----------
    run_key : bytes
        The run's key (32 bytes); or, with `derived` True, the topic's key itself.
    topic : str
        The fully qualified topic name.
    derived : bool
        `run_key` is already the topic's key (a launcher handed the node only that).
    """

    def __init__(self, run_key: bytes, topic: str, derived: bool = False):
        self.topic = _topic(topic)
        self.key = _key(run_key) if derived else topic_key(run_key, topic)
        self._fixed = _s(TAG_LABEL) + _s(self.topic)
        self._start = _keyed(self.key)
        self._start.update(self._fixed)

    def _mac(self, period, *parts) -> bytes:
        if type(period) is not int or not 0 <= period <= MAX_PERIOD:
            if not _period(period):
                raise ValueError(f'period: an integer in [0, 2^64) is expected, got '
                                 f'{period!r:.40}')
            period = int(period)
        h = self._start.copy()
        h.update(_U64(period))
        for part in parts:
            h.update(part)
        return h.digest()

    def tag(self, period: int, payload) -> bytes:
        """As the module's `tag` (ValueError for a period outside [0, 2^64))."""
        return self._mac(period, payload)

    def check(self, period, payload, given) -> str | None:
        """As the module's `check`: None, UNTAGGED or BAD_TAG."""
        reason = tag_form(given)
        if reason is not None:
            return reason
        if not _period(period):
            return BAD_TAG
        return None if hmac.compare_digest(self._mac(period, payload), bytes(given)) \
            else BAD_TAG

    def seal_cdr(self, period: int, raw, offset: int | None = None) -> bytes:
        """As the module's `seal_cdr` (on the bytes in place, without a zeroed copy)."""
        if offset is None and type(raw) in (bytes, bytearray) and type(period) is int and \
                0 <= period <= MAX_PERIOD and raw.endswith(ZERO_TAG):
            # what the nodes publish: bytes whose last TAG_BYTES, the field, are zeroed
            h = self._start.copy()
            h.update(_U64(period))
            h.update(raw)
            sealed = raw[:-TAG_BYTES] + h.digest()
            return sealed if type(sealed) is bytes else bytes(sealed)
        view = memoryview(raw).cast('B')
        if offset is None:
            offset = len(view) - TAG_BYTES
        if not 0 <= offset <= len(view) - TAG_BYTES:
            raise ValueError(f'raw: {len(view)} bytes hold no tag field at offset {offset}')
        rest = view[offset + TAG_BYTES:]
        mac = self._mac(period, view[:offset], ZERO_TAG, rest)
        return b''.join((view[:offset], mac, rest))

    def check_cdr(self, period, raw, offset: int | None = None) -> str | None:
        """As the module's `check_cdr`."""
        if offset is None and type(raw) is bytes and type(period) is int and \
                0 <= period <= MAX_PERIOD and len(raw) >= TAG_BYTES:
            # what a raw subscription hands a node: the tag the last TAG_BYTES of bytes
            given = raw[-TAG_BYTES:]
            if given == ZERO_TAG:
                return UNTAGGED
            h = self._start.copy()
            h.update(_U64(period))
            h.update(memoryview(raw)[:-TAG_BYTES])
            h.update(ZERO_TAG)
            return None if hmac.compare_digest(h.digest(), given) else BAD_TAG
        view = memoryview(raw).cast('B')
        n = len(view) - TAG_BYTES
        if offset is None:
            offset = n
        if not 0 <= offset <= n:
            return BAD_TAG
        given = bytes(view[offset:offset + TAG_BYTES])
        if given == ZERO_TAG:
            return UNTAGGED
        if not _period(period):
            return BAD_TAG
        mac = self._mac(period, view[:offset], ZERO_TAG, view[offset + TAG_BYTES:])
        return None if hmac.compare_digest(mac, given) else BAD_TAG


class ReplayGuard:
    """What one receiver takes from one sender on one topic: each period once, in order.

    Parameters
    ----------
    topic : str
        The fully qualified topic name.
    sender : str
        Who sends (a lane, a node's name): one guard per (topic, sender).
    lockstep : bool
        Lockstep: only the period waited for is taken (the one after the last accepted, or
        the one set by `expect`); realtime: any period after the last accepted.

    Attributes
    ----------
    last : int or None
        The last period accepted (None: none yet; then any period is taken).
    expected : int or None
        Lockstep: the period waited for (None: any).
    counts : dict
        Refusals by reason (REASONS), each from 0.
    accepted : int
        Messages accepted.
    """

    def __init__(self, topic: str, sender: str = '', lockstep: bool = False):
        self.topic, self.sender, self.lockstep = _topic(topic), str(sender), bool(lockstep)
        self.last = None
        self.expected = None
        self.counts = dict.fromkeys(REASONS, 0)
        self.accepted = 0

    def expect(self, period: int):
        """Lockstep: wait for `period` next (the plant, say, waiting for the stages of the
        period it published)."""
        self.expected = int(period)

    def period_reason(self, period: int) -> str | None:
        """None when `period` is the one to take now, else REPLAY (at or before the last
        accepted) or WRONG_PERIOD (lockstep, not the period waited for). Changes nothing."""
        if self.last is not None and period <= self.last:
            return REPLAY
        if self.lockstep and self.expected is not None and period != self.expected:
            return WRONG_PERIOD
        return None

    def refuse(self, reason: str) -> str:
        """Count a refusal (one of REASONS) and return its reason."""
        self.counts[reason] += 1
        return reason

    def admit(self, period: int) -> str | None:
        """After the tag verified: take `period` (None; it becomes the last accepted) or
        refuse it (its reason, counted)."""
        reason = self.period_reason(period)
        if reason is not None:
            return self.refuse(reason)
        self.last = int(period)
        if self.lockstep:
            self.expected = self.last + 1
        self.accepted += 1
        return None

    def verify(self, key, period, payload, given) -> str | None:
        """The whole check of one message: its tag (`check`; with a TopicTagger of this topic
        as `key`, its own), then its period (`admit`).

        Parameters
        ----------
        key : bytes or TopicTagger
            The topic's key, or its tagger.
        period : int
            The period of the message's stamp.
        payload : bytes-like
            The message's CDR bytes with the tag field zeroed.
        given : bytes-like or None
            The tag it carries.

        Returns
        -------
        str or None
            None when accepted, else the reason (counted): UNTAGGED, BAD_TAG, REPLAY,
            WRONG_PERIOD. The tag is checked first, so an altered period is a BAD_TAG.
        """
        if isinstance(key, TopicTagger):
            if key.topic != self.topic:
                raise ValueError(f'key: a tagger of {key.topic!r}, not of this guard\'s '
                                 f'{self.topic!r}')
            reason = key.check(period, payload, given)
        else:
            reason = check(key, self.topic, period, payload, given)
        if reason is not None:
            return self.refuse(reason)
        return self.admit(period)

    def verify_cdr(self, key, period, raw, offset: int | None = None) -> str | None:
        """`verify` of a serialised message as received (its tag in the field at `offset`,
        None: its last TAG_BYTES bytes); with a TopicTagger as `key`, on the bytes in
        place."""
        if isinstance(key, TopicTagger):
            if key.topic != self.topic:
                raise ValueError(f'key: a tagger of {key.topic!r}, not of this guard\'s '
                                 f'{self.topic!r}')
            reason = key.check_cdr(period, raw, offset)
        else:
            reason = check_cdr(key, self.topic, period, raw, offset)
        if reason is not None:
            return self.refuse(reason)
        return self.admit(period)
