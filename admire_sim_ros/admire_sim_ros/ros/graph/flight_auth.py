"""The flight topics' tags in a node: sealing what it publishes, checking what it takes, and
counting what it refuses (admire_sim_ros.flight_tags holds the scheme).

Every node of the graph that publishes or acts on a flight topic holds the run's key
(`key_file`, the fault key launch.sh writes per run; params.declare_key). It seals every
message it publishes on a flight topic (`Sealer`: the tag over the CDR bytes as they go out)
and takes a message only when its tag verifies with the topic's key and its period is new
(`Inbox`: a TopicTagger and a ReplayGuard per topic). A tagged message of the period taken
last is a repeat, not a replay (the plant re-publishes the period it waits at, a node answers
a repeat with its stored answer, and rclpy's serialisation leaves the alignment padding
undefined, so a repeat need not be bitwise equal): it is handed on, and the node answers it
as before (topics.Answers, which takes nothing new from it); a message of an earlier period is
a replay and refused. Refusals are counted per
topic and reason ('untagged', 'bad tag', 'replay', 'wrong period'), logged (once a second)
and reported on /diagnostics (`FlightAuth.report`: a DiagnosticStatus named '<node> flight
tags', hardware_id 'pftc-flight-tags', one KeyValue '<topic>|<reason>' per count, at most twice
a second and when a count changed); the recorder collects them into the run's summary.

Without a key file a node refuses to start (ParameterError naming key_file) unless
`allow_unauthenticated:=true`: it then publishes untagged (an all-zero tag) and takes every
message unchecked - a node started by hand for a test, never a flight launch.sh starts.
"""
from __future__ import annotations

from admire_sim_ros.flight_tags import BAD_TAG, REASONS, ZERO_TAG, ReplayGuard, TopicTagger

#: the hardware_id of the /diagnostics statuses that carry refusal counts
DIAGNOSTICS_ID = 'pftc-flight-tags'


class Sealer:
    """Seals the messages of one publisher: `seal(period, raw)` returns raw with its tag field
    (the last 16 bytes) set; without a key, with the field zeroed."""

    def __init__(self, publisher, key):
        self.topic = publisher.topic_name
        self.tagger = None if key is None else TopicTagger(key, self.topic)
        if self.tagger is not None:
            self.seal = self.tagger.seal_cdr         # one call less per message

    def seal(self, period: int, raw) -> bytes:
        if self.tagger is None:
            return bytes(raw[:-16]) + ZERO_TAG if len(raw) >= 16 else bytes(raw)
        return self.tagger.seal_cdr(period, raw)


class Inbox:
    """What one node takes on one topic from one sender: `admit(raw, period)` True for a
    message to handle (new, or a bitwise repeat of the last one taken), False for one refused
    (counted in `auth.counts[topic]`)."""

    def __init__(self, auth, topic: str, sender: str = ''):
        self.auth, self.topic, self.sender = auth, topic, sender
        self.tagger = None if auth.key is None else TopicTagger(auth.key, topic)
        self.guard = ReplayGuard(topic, sender)
        auth.counts.setdefault(topic, dict.fromkeys(REASONS, 0))

    def admit(self, raw, period: int) -> bool:
        tagger = self.tagger
        if tagger is None:
            return True
        if type(raw) is not bytes and not isinstance(raw, (bytearray, memoryview)):
            from rclpy.serialization import serialize_message
            raw = serialize_message(raw)         # a message object, as a test may hand it
        reason = tagger.check_cdr(period, raw)
        if reason == BAD_TAG and len(raw) % 4 == 0:
            # a message whose size is no multiple of 4 (strings) arrives from another process
            # padded with up to 3 zero bytes (Fast DDS): its tag ends before them
            for pad in (1, 2, 3):
                if bytes(raw[-pad:]) != bytes(pad):
                    break
                if tagger.check_cdr(period, memoryview(raw)[:-pad]) is None:
                    reason = None
                    break
        if reason is None:
            if period == self.guard.last:
                return True          # a repeat of the period taken last: answered again
            reason = self.guard.admit(period)
            if reason is None:
                return True
        else:
            self.guard.refuse(reason)
        self.auth.refused(self.topic, reason, period)
        return False


class FlightAuth:
    """A node's flight tags: its key, its sealers and inboxes, its refusal counts and their
    report on /diagnostics."""

    def __init__(self, node, key):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType
        self.node, self.key = node, key
        self.counts = {}                 # topic -> {reason: count}
        self.inboxes = {}                # (topic, sender) -> Inbox
        self.reported = None
        self.stamp = 0.0                 # s: the aircraft's time the report carries
        self.pub_diag = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        node.create_timer(0.5, self.report, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def sealer(self, publisher) -> Sealer:
        return Sealer(publisher, self.key)

    def inbox(self, topic: str, sender: str = '') -> Inbox:
        inbox = Inbox(self, topic, sender)
        if not sender:
            self.inboxes[(topic, sender)] = inbox
        return inbox

    @property
    def total(self) -> int:
        return sum(sum(c.values()) for c in self.counts.values())

    def refused(self, topic, reason, period):
        self.counts[topic][reason] += 1
        self.node.get_logger().error(
            f'{topic}: message for period {period} refused ({reason}; '
            f'{sum(self.counts[topic].values())} refused on it so far): not signed with the '
            f'run\'s key, or a replay', throttle_duration_sec=1.0)

    def report(self, force: bool = False):
        """The refusal counts on /diagnostics when they changed (WARN while any)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        from admire_sim_ros.ros.graph.messages import set_time
        snapshot = {t: dict(c) for t, c in self.counts.items()}
        if snapshot == self.reported and not force:
            return
        if self.reported is None and not self.total and not force:
            self.reported = snapshot
            return
        self.reported = snapshot
        arr = DiagnosticArray()
        set_time(arr.header.stamp, self.stamp)
        values = [KeyValue(key=f'{t}|{r}', value=str(n)) for t, c in snapshot.items()
                  for r, n in c.items() if n]
        total = self.total
        arr.status = [DiagnosticStatus(
            level=bytes([1 if total else 0]), name=f'{self.node.get_fully_qualified_name()} '
            f'flight tags', hardware_id=DIAGNOSTICS_ID, values=values,
            message=(f'{total} flight message(s) refused' if total else
                     'no flight message refused'))]
        self.pub_diag.publish(arr)


def refusals_of(status) -> dict:
    """{(topic, reason): count} of a /diagnostics status FlightAuth.report made ({} for any
    other status)."""
    if status.hardware_id != DIAGNOSTICS_ID:
        return {}
    out = {}
    for kv in status.values:
        topic, _, reason = kv.key.rpartition('|')
        try:
            out[(topic, reason)] = int(kv.value)
        except ValueError:
            continue
    return out
