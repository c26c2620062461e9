"""The flight topics' authentication tags and the replay guard (admire_sim_ros.flight_tags)."""
import hashlib
import hmac
import struct

import pytest

from admire_sim_ros import flight_tags
from admire_sim_ros.flight_tags import (
    BAD_TAG,
    REPLAY,
    TAG_BYTES,
    UNTAGGED,
    WRONG_PERIOD,
    ReplayGuard,
    TopicTagger,
    check,
    check_cdr,
    seal_cdr,
    signed_bytes,
    split_cdr,
    tag,
    topic_key,
)

RUN_KEY = bytes(range(32))
TOPIC = '/uav1/lane2/surface_commands'
PAYLOAD = b'\x00\x01\x00\x00' + bytes(range(40, 80)) + bytes(16)

# Computed once, outside the module, with Python's hmac and hashlib alone, with
# S(x) = struct.pack('<Q', len(utf8 x)) + utf8 x:
#   topic_key = hmac.new(RUN_KEY, S('pftc/flight_topic_key/1') + S(topic), sha256)
#   tag = hashlib.blake2b(S('pftc/flight_tag/1') + S(topic) + struct.pack('<Q', period)
#                         + payload, key=topic_key, digest_size=16)
VECTORS = [
    (TOPIC, 1234, PAYLOAD,
     '9b61baffb57f44772e59315e71c56b68ba415d01b4572136e885dcfacce5fdc1',
     'fa6256e489f922c1945e948b1ad9e99c'),
    ('/aero_state', 0, b'\x00\x01\x00\x00' + bytes(16),
     '9416c2f46209e5c1f8fc64cf3010e54062c32f2dfb19ad1fbb40af05a433a4da',
     '41550a271b339c25f7d621c5fd514f1d'),
    ('/aero_state', 2 ** 64 - 1, b'',
     '9416c2f46209e5c1f8fc64cf3010e54062c32f2dfb19ad1fbb40af05a433a4da',
     'd7074e059856725e22ae0d38388804cf'),
]


@pytest.mark.parametrize('topic, period, payload, key_hex, tag_hex', VECTORS)
def test_vectors_pin_the_byte_layout(topic, period, payload, key_hex, tag_hex):
    key = topic_key(RUN_KEY, topic)
    assert key.hex() == key_hex
    assert tag(key, topic, period, payload).hex() == tag_hex
    assert TopicTagger(RUN_KEY, topic).tag(period, payload).hex() == tag_hex
    assert TopicTagger(key, topic, derived=True).tag(period, payload).hex() == tag_hex


def test_signed_bytes_byte_for_byte():
    assert signed_bytes('/a', 1, b'\x01').hex() == (
        '1100000000000000' + b'pftc/flight_tag/1'.hex()      # S(label): u64 LE length, UTF-8
        + '0200000000000000' + '2f61'                        # S(topic)
        + '0100000000000000'                                 # U64(period)
        + '01')                                              # the payload
    # and the tag is keyed BLAKE2b of 16 bytes over exactly those bytes
    key = topic_key(RUN_KEY, '/a')
    assert tag(key, '/a', 1, b'\x01') == hashlib.blake2b(signed_bytes('/a', 1, b'\x01'),
                                                         key=key, digest_size=16).digest()
    # a topic's non-ASCII name goes as its UTF-8 bytes
    assert signed_bytes('/é', 0, b'')[25:36] == struct.pack('<Q', 3) + '/é'.encode()


def test_a_good_tag_verifies():
    key = topic_key(RUN_KEY, TOPIC)
    t = tag(key, TOPIC, 7, PAYLOAD)
    assert len(t) == TAG_BYTES
    assert check(key, TOPIC, 7, PAYLOAD, t) is None
    assert check(key, TOPIC, 7, bytearray(PAYLOAD), bytearray(t)) is None
    tagger = TopicTagger(RUN_KEY, TOPIC)
    assert tagger.check(7, PAYLOAD, t) is None
    assert ReplayGuard(TOPIC).verify(key, 7, PAYLOAD, t) is None
    assert ReplayGuard(TOPIC).verify(tagger, 7, PAYLOAD, t) is None


def flipped(data: bytes, bit: int) -> bytes:
    b = bytearray(data)
    b[bit // 8] ^= 1 << (bit % 8)
    return bytes(b)


def test_one_flipped_bit_anywhere_fails():
    key = topic_key(RUN_KEY, TOPIC)
    t = tag(key, TOPIC, 1234, PAYLOAD)
    tagger = TopicTagger(RUN_KEY, TOPIC)
    for bit in range(8 * len(PAYLOAD)):                  # the payload
        assert check(key, TOPIC, 1234, flipped(PAYLOAD, bit), t) == BAD_TAG
        assert tagger.check(1234, flipped(PAYLOAD, bit), t) == BAD_TAG
    for bit in range(64):                                # the period
        assert check(key, TOPIC, 1234 ^ (1 << bit), PAYLOAD, t) == BAD_TAG
    for bit in range(8 * len(RUN_KEY)):                  # the run's key, and the topic's
        assert check(topic_key(flipped(RUN_KEY, bit), TOPIC), TOPIC, 1234, PAYLOAD, t) == BAD_TAG
        assert check(flipped(key, bit), TOPIC, 1234, PAYLOAD, t) == BAD_TAG
    name = TOPIC.encode()
    for bit in range(8, 8 * len(name)):                  # the topic (after its leading '/')
        other = flipped(name, bit).decode('utf-8', 'replace')
        if other == TOPIC or '\x00' in other:
            continue
        # with the right topic's key, and with the other topic's own key
        assert check(key, other, 1234, PAYLOAD, t) == BAD_TAG
        assert check(topic_key(RUN_KEY, other), other, 1234, PAYLOAD, t) == BAD_TAG
    for bit in range(8 * TAG_BYTES):                     # the tag itself
        assert check(key, TOPIC, 1234, PAYLOAD, flipped(t, bit)) == BAD_TAG


def test_untagged_and_malformed_tags():
    key = topic_key(RUN_KEY, TOPIC)
    for given in (b'', None, bytes(16), bytearray(), []):
        assert check(key, TOPIC, 1, PAYLOAD, given) == UNTAGGED
    t = tag(key, TOPIC, 1, PAYLOAD)
    for given in (t[:15], t + b'\x00', t * 2, hashlib.sha256(b'').digest()):
        assert check(key, TOPIC, 1, PAYLOAD, given) == BAD_TAG
    for period in (-1, 2 ** 64, 1.0, True, '1'):          # no valid tag for these
        assert check(key, TOPIC, period, PAYLOAD, t) == BAD_TAG
    guard = ReplayGuard(TOPIC)
    assert guard.verify(key, 1, PAYLOAD, b'') == UNTAGGED
    assert guard.verify(key, 1, PAYLOAD, bytes(16)) == UNTAGGED
    assert guard.counts == {UNTAGGED: 2, BAD_TAG: 0, REPLAY: 0, WRONG_PERIOD: 0}
    assert guard.last is None


def test_keys_are_per_topic_and_bad_arguments_are_refused():
    keys = {topic_key(RUN_KEY, t) for t in ('/aero_state', '/measured_state', '/lane1/x',
                                            '/lane2/x', '/uav1/aero_state')}
    assert len(keys) == 5
    # the tag of one topic is no tag of another, whichever key the receiver holds
    t = tag(topic_key(RUN_KEY, '/lane1/x'), '/lane1/x', 3, PAYLOAD)
    assert check(topic_key(RUN_KEY, '/lane2/x'), '/lane2/x', 3, PAYLOAD, t) == BAD_TAG
    assert check(topic_key(RUN_KEY, '/lane1/x'), '/lane2/x', 3, PAYLOAD, t) == BAD_TAG
    for topic in ('aero_state', '', None, '/a\x00b', '/\udc80'):
        with pytest.raises(ValueError, match='^topic:'):
            topic_key(RUN_KEY, topic)
    for key in (b'', RUN_KEY[:31], RUN_KEY + b'\x00', RUN_KEY.hex(), None):
        with pytest.raises(ValueError, match='^run_key:'):
            topic_key(key, TOPIC)
        with pytest.raises(ValueError, match='^key:'):
            tag(key, TOPIC, 0, b'')
    with pytest.raises(ValueError, match='^period:'):
        tag(topic_key(RUN_KEY, TOPIC), TOPIC, -1, b'')


def test_tags_are_compared_in_constant_time(monkeypatch):
    calls = []
    real = hmac.compare_digest

    def spy(a, b):
        calls.append((a, b))
        return real(a, b)
    monkeypatch.setattr(flight_tags.hmac, 'compare_digest', spy)
    key = topic_key(RUN_KEY, TOPIC)
    t = tag(key, TOPIC, 5, PAYLOAD)
    assert check(key, TOPIC, 5, PAYLOAD, t) is None
    assert TopicTagger(RUN_KEY, TOPIC).check(5, PAYLOAD, flipped(t, 0)) == BAD_TAG
    assert len(calls) == 2


# --- replay ----------------------------------------------------------------------------------

def sealed(period, topic=TOPIC):
    """A real message of `period`: its bytes with the tag in the last 16."""
    body = b'\x00\x01\x00\x00' + struct.pack('<iI', period // 100, period % 100 * 10_000_000)
    return seal_cdr(topic_key(RUN_KEY, topic), topic, period, body + bytes(16))


def test_a_replay_of_an_earlier_period_fails_realtime():
    key = topic_key(RUN_KEY, TOPIC)
    guard = ReplayGuard(TOPIC, sender='lane2')
    assert guard.verify_cdr(key, 40, sealed(40)) is None          # the first: any period
    assert guard.verify_cdr(key, 41, sealed(41)) is None
    assert guard.verify_cdr(key, 44, sealed(44)) is None          # realtime: periods may skip
    for k in (44, 41, 40):
        assert guard.verify_cdr(key, k, sealed(k)) == REPLAY      # real tags, again
    assert guard.verify_cdr(key, 45, sealed(45)) is None
    assert guard.last == 45 and guard.accepted == 4
    assert guard.counts == {UNTAGGED: 0, BAD_TAG: 0, REPLAY: 3, WRONG_PERIOD: 0}


def test_lockstep_takes_only_the_period_waited_for():
    key = topic_key(RUN_KEY, TOPIC)
    guard = ReplayGuard(TOPIC, lockstep=True)
    assert guard.verify_cdr(key, 10, sealed(10)) is None
    assert guard.expected == 11
    assert guard.verify_cdr(key, 12, sealed(12)) == WRONG_PERIOD   # genuine, but ahead
    assert guard.verify_cdr(key, 10, sealed(10)) == REPLAY         # a repeat of the last
    assert guard.verify_cdr(key, 9, sealed(9)) == REPLAY
    assert guard.verify_cdr(key, 11, sealed(11)) is None
    guard.expect(15)                                               # told what it waits for
    assert guard.verify_cdr(key, 12, sealed(12)) == WRONG_PERIOD
    assert guard.verify_cdr(key, 15, sealed(15)) is None
    assert guard.counts == {UNTAGGED: 0, BAD_TAG: 0, REPLAY: 2, WRONG_PERIOD: 2}


def test_a_real_tag_moved_to_another_period_or_topic_is_a_bad_tag():
    key = topic_key(RUN_KEY, TOPIC)
    guard = ReplayGuard(TOPIC)
    raw = sealed(50)
    assert guard.verify_cdr(key, 51, raw) == BAD_TAG      # the tag is checked before the period
    assert guard.verify_cdr(key, 50, raw[:-17] + b'\x01' + raw[-16:]) == BAD_TAG
    assert guard.verify_cdr(key, 50, sealed(50, '/uav2/lane2/surface_commands')) == BAD_TAG
    assert guard.verify_cdr(key, 50, b'\x00' * 8) == BAD_TAG          # too short for a tag
    assert guard.last is None and guard.counts[BAD_TAG] == 4
    assert guard.verify_cdr(key, 50, raw) is None


def test_guards_are_per_sender():
    key = topic_key(RUN_KEY, TOPIC)
    a, b = ReplayGuard(TOPIC, 'a'), ReplayGuard(TOPIC, 'b')
    assert a.verify_cdr(key, 30, sealed(30)) is None
    assert b.verify_cdr(key, 20, sealed(20)) is None
    assert a.verify_cdr(key, 20, sealed(20)) == REPLAY
    with pytest.raises(ValueError, match='not of this guard'):
        a.verify(TopicTagger(RUN_KEY, '/other'), 31, b'', b'x' * 16)


# --- on CDR bytes ----------------------------------------------------------------------------

def test_split_and_seal_cdr():
    key = topic_key(RUN_KEY, TOPIC)
    raw = seal_cdr(key, TOPIC, 1234, PAYLOAD)
    assert raw[:-16] == PAYLOAD[:-16] and raw[-16:] == tag(key, TOPIC, 1234, PAYLOAD)
    assert split_cdr(raw) == (PAYLOAD, raw[-16:])
    assert seal_cdr(key, TOPIC, 1234, raw) == raw             # whatever the field held
    assert check_cdr(key, TOPIC, 1234, raw) is None
    assert TopicTagger(RUN_KEY, TOPIC).seal_cdr(1234, PAYLOAD) == raw
    assert TopicTagger(RUN_KEY, TOPIC).check_cdr(1234, raw) is None
    assert check_cdr(key, TOPIC, 1234, PAYLOAD) == UNTAGGED
    # a tag field elsewhere (offset): the bytes after it are covered too
    mid = seal_cdr(key, TOPIC, 9, PAYLOAD, offset=4)
    assert mid[4:20] == tag(key, TOPIC, 9, PAYLOAD[:4] + bytes(16) + PAYLOAD[20:])
    assert check_cdr(key, TOPIC, 9, mid, offset=4) is None
    assert check_cdr(key, TOPIC, 9, flipped(mid, 8 * 30), offset=4) == BAD_TAG
    with pytest.raises(ValueError, match='hold no tag field'):
        split_cdr(b'\x00' * 15)


def test_the_tagger_on_bytes_in_place_agrees_with_the_functions():
    import random
    rnd = random.Random(4)
    key = topic_key(RUN_KEY, TOPIC)
    tagger = TopicTagger(RUN_KEY, TOPIC)
    for _ in range(300):
        n = rnd.randrange(16, 200)
        offset = rnd.choice([None, rnd.randrange(0, n - 15)])
        period = rnd.randrange(0, 2 ** 64)
        raw = seal_cdr(key, TOPIC, period, bytes(rnd.randrange(256) for _ in range(n)), offset)
        if rnd.random() < 0.5:
            raw = flipped(raw, rnd.randrange(8 * n))
        expect = check_cdr(key, TOPIC, period, raw, offset)
        for form in (raw, bytearray(raw), memoryview(raw)):
            assert tagger.check_cdr(period, form, offset) == expect
        guard = ReplayGuard(TOPIC)
        assert guard.verify_cdr(tagger, period, raw, offset) == expect
    assert tagger.check_cdr(0, b'\x00' * 15) == BAD_TAG
    assert tagger.check_cdr(-1, seal_cdr(key, TOPIC, 0, PAYLOAD)) == BAD_TAG


def test_the_tagger_gives_the_mac_of_the_signed_bytes_on_every_path():
    """TopicTagger's prepared BLAKE2b state against hashlib.blake2b over signed_bytes: bytes
    and bytearrays with the field zeroed (the nodes' path), the field holding something,
    other offsets, memoryviews, numpy periods, every length from 16."""
    import random

    import numpy as np
    rnd = random.Random(7)
    for topic in (TOPIC, '/aero_state', '/' + 'x' * 200, '/t\u00e9l\u00e9m\u00e9trie'):
        tagger = TopicTagger(RUN_KEY, topic)
        key = topic_key(RUN_KEY, topic)
        for n in list(range(16, 90)) + [rnd.randrange(90, 2000) for _ in range(20)]:
            body = bytes(rnd.randrange(256) for _ in range(n - 16))
            period = rnd.choice([0, 1, rnd.randrange(2 ** 64), 2 ** 64 - 1])
            expect = hashlib.blake2b(signed_bytes(topic, period, body + bytes(16)), key=key,
                                     digest_size=16).digest()
            for form in (body + bytes(16), bytearray(body + bytes(16)),
                         body + bytes(rnd.randrange(256) for _ in range(16)),
                         memoryview(body + bytes(16))):
                raw = tagger.seal_cdr(period, form)
                assert type(raw) is bytes and raw == body + expect
                assert tagger.seal_cdr(np.uint64(period), form) == raw
            for form in (raw, bytearray(raw), memoryview(raw)):
                assert tagger.check_cdr(period, form) is None
                assert tagger.check_cdr(np.uint64(period), form) is None
                assert tagger.check_cdr((period + 1) % 2 ** 64, form) == BAD_TAG
            assert tagger.check_cdr(period, body + bytes(16)) == UNTAGGED
            assert tagger.check_cdr(-1, raw) == tagger.check_cdr(2 ** 64, raw) == BAD_TAG
            assert tagger.tag(period, body + bytes(16)) == expect
    with pytest.raises(ValueError, match='^period:'):
        TopicTagger(RUN_KEY, TOPIC).seal_cdr(-1, PAYLOAD)
    with pytest.raises(ValueError, match='hold no tag field'):
        TopicTagger(RUN_KEY, TOPIC).seal_cdr(0, bytes(15))


def test_the_tag_field_is_the_last_16_bytes_of_the_rclpy_serialisation():
    """A message whose last field is uint8[16] (unique_identifier_msgs/UUID) serialised by
    rclpy: the field is the last 16 bytes, the payload with it zeroed is the serialisation of
    the message with an all-zero field, and the sealed bytes read back with the tag in it; a
    string ending unaligned gets no padding after it."""
    rclpy_serialization = pytest.importorskip('rclpy.serialization')
    UUID = pytest.importorskip('unique_identifier_msgs.msg').UUID
    from std_msgs.msg import String

    from admire_sim_ros.ros.graph.cdr import Layout
    zero = rclpy_serialization.serialize_message(UUID(uuid=[0] * 16))
    key = topic_key(RUN_KEY, '/uuid')
    raw = seal_cdr(key, '/uuid', 77, zero)
    msg = rclpy_serialization.deserialize_message(raw, UUID)
    assert bytes(msg.uuid) == raw[-16:] == tag(key, '/uuid', 77, zero)
    assert rclpy_serialization.serialize_message(msg) == raw
    assert split_cdr(raw)[0] == zero and check_cdr(key, '/uuid', 77, raw) is None
    layout = Layout(UUID)
    assert layout.offset('uuid') == layout.itemsize - 16 == len(raw) - 16
    assert len(rclpy_serialization.serialize_message(String(data='a'))) == 10
