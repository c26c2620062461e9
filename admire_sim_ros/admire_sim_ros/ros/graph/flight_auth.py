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
and reported, at most twice a second and when a count changed (`FlightAuth.report`), twice:
on /diagnostics for people and ROS tools (a DiagnosticStatus named '<node> flight tags',
hardware_id 'pftc-flight-tags', one KeyValue '<topic>|<reason>' per count), and on
`flight_refusals` (COUNTS_TOPIC, pftc_interfaces/RefusalCounts, in the node's namespace)
tagged like a flight message, its period the report's sequence (the node's wall clock in ns,
newer each report). The recorder builds the run's summary from the tagged reports alone
(`RefusalLedger`): /diagnostics carries no tag, so a process without the key could publish a
node's status with zero counts there and hide its attempts, or invent some.

A topic whose period is a sender's wall clock in ns (reference_command, flight_refusals) has no
repeats: its inbox (`repeats=False`) refuses a message of the period taken last as a replay.
With `clock` (reference_command: the operator's command, which matters only while the node
runs) the first message must also be newer than the inbox, and none may be more than 60 s
ahead of the node's clock (fault_auth.MAX_AHEAD_NS, as the fault injector's counters), else one
far-ahead period would lock every later command out.

Without a key file a node refuses to start (ParameterError naming key_file) unless
`allow_unauthenticated:=true`: it then publishes untagged (an all-zero tag) and takes every
message unchecked - a node started by hand for a test, never a flight launch.sh starts.
"""
from __future__ import annotations

import time

from admire_sim_ros.fault_auth import MAX_AHEAD_NS
from admire_sim_ros.flight_tags import (
    BAD_TAG,
    REASONS,
    WRONG_PERIOD,
    ZERO_TAG,
    ReplayGuard,
    TopicTagger,
)

#: the hardware_id of the /diagnostics statuses that carry refusal counts
DIAGNOSTICS_ID = 'pftc-flight-tags'
#: the nodes' tagged refusal counts (pftc_interfaces/RefusalCounts), relative: each aircraft's
#: own (launch.sh remaps the lanes' to the aircraft's namespace)
COUNTS_TOPIC = 'flight_refusals'
#: the largest count a RefusalCounts carries (uint32); a larger one is reported as this
MAX_COUNT = 2 ** 32 - 1


def counts_qos(depth: int = 1):
    """QoS of COUNTS_TOPIC: reliable and transient local, so that a listener that starts late
    gets each node's latest report; a publisher keeps its last (depth 1), the listener up to
    `depth` (one topic for every node: reports of several nodes may arrive together)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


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
    message to handle (new, or with `repeats` a tagged repeat of the period taken last), False
    for one refused (counted in `auth.counts[topic]`). `clock` (a wall clock in ns, for a topic
    whose periods are the sender's wall clock in ns): the first period taken must be newer
    than the inbox, and none more than MAX_AHEAD_NS ahead of the clock (the module's
    docstring)."""

    def __init__(self, auth, topic: str, sender: str = '', *, repeats: bool = True,
                 clock=None):
        self.auth, self.topic, self.sender = auth, topic, sender
        self.tagger = None if auth.key is None else TopicTagger(auth.key, topic)
        self.guard = ReplayGuard(topic, sender)
        self.repeats, self.clock = repeats, clock
        if clock is not None:
            self.guard.last = int(clock())       # a message older than the inbox is old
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
            if period == self.guard.last and self.repeats:
                return True          # a repeat of the period taken last: answered again
            if self.clock is not None and period - self.clock() > MAX_AHEAD_NS:
                reason = self.guard.refuse(WRONG_PERIOD)
            else:
                reason = self.guard.admit(period)
            if reason is None:
                return True
        else:
            self.guard.refuse(reason)
        self.auth.refused(self.topic, reason, period)
        return False


class FlightAuth:
    """A node's flight tags: its key, its sealers and inboxes, its refusal counts and their
    reports (on /diagnostics, and tagged on COUNTS_TOPIC)."""

    def __init__(self, node, key):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType

        from pftc_interfaces.msg import RefusalCounts
        self.node, self.key = node, key
        self.counts = {}                 # topic -> {reason: count}
        self.inboxes = {}                # (topic, sender) -> Inbox
        self.reported = None
        self.stamp = 0.0                 # s: the aircraft's time the report carries
        self.started = time.time_ns()    # ns: the wall clock at the node's start
        self.sequence = 0                # ns: the last report's sequence
        self.pub_diag = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.pub_counts = node.create_publisher(RefusalCounts, COUNTS_TOPIC, counts_qos())
        self.seal_counts = self.sealer(self.pub_counts).seal
        node.create_timer(0.5, self.report, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def sealer(self, publisher) -> Sealer:
        return Sealer(publisher, self.key)

    def inbox(self, topic: str, sender: str = '', **options) -> Inbox:
        """The Inbox of `topic` from `sender` (`options`: Inbox's repeats and clock)."""
        inbox = Inbox(self, topic, sender, **options)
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
        """The refusal counts on /diagnostics (WARN while any) and on COUNTS_TOPIC, when they
        changed."""
        snapshot = {t: dict(c) for t, c in self.counts.items()}
        if snapshot == self.reported and not force:
            return
        if self.reported is None and not self.total and not force:
            self.reported = snapshot
            return
        self.reported = snapshot
        entries = [(t, r, n) for t, c in snapshot.items() for r, n in c.items() if n]
        self.pub_diag.publish(self.diagnostics(entries))
        self.sequence = max(time.time_ns(), self.sequence + 1)
        self.pub_counts.publish(self.seal_counts(self.sequence, self.counts_bytes(entries)))

    def diagnostics(self, entries):
        """The DiagnosticArray of the counts `entries` ((topic, reason, count), each above 0)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        from admire_sim_ros.ros.graph.messages import set_time
        arr = DiagnosticArray()
        set_time(arr.header.stamp, self.stamp)
        total = sum(n for _, _, n in entries)
        arr.status = [DiagnosticStatus(
            level=bytes([1 if total else 0]), name=f'{self.node.get_fully_qualified_name()} '
            f'flight tags', hardware_id=DIAGNOSTICS_ID,
            values=[KeyValue(key=f'{t}|{r}', value=str(n)) for t, r, n in entries],
            message=(f'{total} flight message(s) refused' if total else
                     'no flight message refused'))]
        return arr

    def counts_bytes(self, entries) -> bytes:
        """The RefusalCounts of `entries`, serialised with the tag zeroed, its sequence this
        report's."""
        from rclpy.serialization import serialize_message

        from admire_sim_ros.ros.graph.messages import set_time
        from pftc_interfaces.msg import RefusalCounts
        msg = RefusalCounts(node=self.node.get_fully_qualified_name(), started=self.started,
                            sequence=self.sequence, topics=[t for t, _, _ in entries],
                            reasons=[r for _, r, _ in entries],
                            counts=[min(n, MAX_COUNT) for _, _, n in entries])
        set_time(msg.header.stamp, self.stamp)
        return serialize_message(msg)


class RefusalLedger:
    """The refusal counts of an aircraft's nodes for the run's summary, from their tagged
    reports on COUNTS_TOPIC: per node (sender), a report is taken when its tag verifies and its
    sequence is newer than the node's last taken; the rest are refused and counted in `auth`
    on COUNTS_TOPIC like any flight message. Each node's latest report per start (a node
    started again counts from zero: both starts' counts add up). The owner's own counts are
    its `auth`'s, as they stand.

    Parameters
    ----------
    node : rclpy.node.Node
        The listening node (the recorder), subscribed here to COUNTS_TOPIC.
    auth : FlightAuth
        Its flight tags.
    """

    def __init__(self, node, auth):
        from pftc_interfaces.msg import RefusalCounts
        self.node, self.auth = node, auth
        self.own = node.get_fully_qualified_name()
        self.reports = {}                # (node, started) -> {(topic, reason): count}
        self.inboxes = {}                # node -> Inbox
        sub = node.create_subscription(RefusalCounts, COUNTS_TOPIC, self.on_counts,
                                       counts_qos(100), raw=True)
        self.topic = sub.topic_name
        auth.counts.setdefault(self.topic, dict.fromkeys(REASONS, 0))

    def on_counts(self, raw):
        from rclpy.serialization import deserialize_message

        from pftc_interfaces.msg import RefusalCounts
        try:
            msg = deserialize_message(raw, RefusalCounts) if isinstance(raw, bytes) else raw
        except Exception:                # rclpy's RMWError
            msg = None
        if msg is None:
            self.node.get_logger().error(f'{self.topic}: a message that is no RefusalCounts: '
                                         f'ignored', throttle_duration_sec=1.0)
            return
        inbox = self.inboxes.get(msg.node)
        if inbox is None:                # kept only for a sender whose report verified
            inbox = self.auth.inbox(self.topic, msg.node, repeats=False)
            if not inbox.admit(raw, msg.sequence):
                return
            self.inboxes[msg.node] = inbox
        elif not inbox.admit(raw, msg.sequence):
            return
        counts = counts_of(msg)
        if counts is None:
            self.node.get_logger().error(f'{self.topic}: report of {msg.node} with arrays of '
                                         f'unequal length or an unknown reason: ignored')
        elif msg.node != self.own:
            self.reports[(msg.node, msg.started)] = counts

    def summary(self) -> dict:
        """{(topic, reason): count} over every node's reports and the owner's own counts."""
        own = {(t, r): n for t, c in self.auth.counts.items() for r, n in c.items()}
        out = {}
        for counts in (*self.reports.values(), own):
            for key, n in counts.items():
                if n:
                    out[key] = out.get(key, 0) + n
        return out


def counts_of(msg) -> dict | None:
    """{(topic, reason): count} of a RefusalCounts, or None when its arrays differ in length or
    a reason is none of flight_tags.REASONS."""
    if not len(msg.topics) == len(msg.reasons) == len(msg.counts) or \
            any(r not in REASONS for r in msg.reasons):
        return None
    return {(t, r): int(n) for t, r, n in zip(msg.topics, msg.reasons, msg.counts)}
