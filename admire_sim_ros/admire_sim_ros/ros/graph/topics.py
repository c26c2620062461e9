"""The graph's topics, their QoS, and how a node waits for its peers and listens to a flight.

Topics (all SI units and radians, REP 103; relative to the namespace unless absolute):
    aero_state         pftc_interfaces/AeroState        plant -> sensors, fault injector (its
                                                        clock): the true state
    measured_state     pftc_interfaces/AeroState        sensors -> controller
    surface_commands   pftc_interfaces/SurfaceCommands  controller -> actuators: the commands
                                                        and the reference they track
    surface_stages     pftc_interfaces/SurfaceStages    actuators -> plant: one control period
                                                        (and what made it, for the telemetry)
    telemetry          pftc_interfaces/Telemetry        plant -> recorder, viz bridge: one
                                                        message per control period (Unit 1 ->
                                                        Unit 2)
    surface_positions  pftc_interfaces/SurfacePositions plant -> a (re)started actuators or
                                                        controller node: where the surfaces
                                                        are, with each state (transient local)
    fault_state        pftc_interfaces/FaultState       actuators -> anyone, when it changes
                                                        (transient local: a late subscriber
                                                        gets the faults in force)
    fault_commands     pftc_interfaces/FaultList        fault injector -> actuators
    flight_condition   pftc_interfaces/FlightCondition  plant -> controller (transient local)
    listener_progress  pftc_interfaces/ListenerProgress recorder, viz bridge -> plant (pacing)
    reference_command  pftc_interfaces/ReferenceCommand operator (pftc-reference) -> controller
                                                        (reference_source:=topic)
    flight_refusals    pftc_interfaces/RefusalCounts    every node -> recorder: the messages
                                                        it refused (the run's summary)
    lane<i>/measured_state, lane<i>/surface_commands    each lane's (launch.sh --lanes N > 1)

Every message of these but fault_state, fault_commands (signed by fault_auth) and /clock
carries a flight tag (the last field, `uint8[16] tag`; ros.graph.flight_auth).
    /clock             rosgraph_msgs/Clock              plant, in lockstep mode
"""

from __future__ import annotations

import time

from admire_sim_ros.ros.graph.messages import frame_of, set_time


def flight_qos():
    """QoS of every flight topic: reliable, keeping the last 1,000 samples (10 s at 100 Hz) on
    both sides, so that a listener that falls behind for a while (the recorder, the viz bridge on
    a busy machine) catches up instead of losing samples."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def latched_qos():
    """QoS of a value kept for late subscribers (the flight condition, the surface positions,
    the fault state, the fault injector's fault list): reliable, transient local, depth 1."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class PeersReady:
    """True once `publisher` has had at least `count` subscriptions for `settle` s of wall time:
    the publisher may see a subscription a moment before that subscriber can receive, and a
    sample published in between would be lost to it. With `node` and `ignore` (node names),
    subscriptions of those nodes do not count (the controller listens to the surface positions
    only to start from: the actuators wait for the recorder and the bridge, not for it)."""

    def __init__(self, publisher, count: int, settle: float = 0.3, node=None, ignore=()):
        self.publisher, self.count, self.settle = publisher, count, settle
        self.node, self.ignore = node, tuple(ignore)
        self.since = None

    def subscriptions(self) -> int:
        if self.node is None or not self.ignore:
            return self.publisher.get_subscription_count()
        return sum(1 for info in self.node.get_subscriptions_info_by_topic(
            self.publisher.topic_name) if info.node_name not in self.ignore)

    def __call__(self) -> bool:
        if self.subscriptions() < self.count:
            self.since = None
            return False
        if self.since is None:
            self.since = time.monotonic()
        return time.monotonic() - self.since >= self.settle


#: every this many telemetry messages a listener reports how far it has taken them
PROGRESS_EVERY = 50
#: the nodes that take the telemetry only to show it and never hold the flight back: they report
#: no progress (subscribe_telemetry(report_progress=False)), and the plant does not count them
#: among the `listeners` it waits for at the start
VIEWERS = ('flightgear_bridge',)


class ProgressReports:
    """A listener's reports on `listener_progress` (ListenerProgress: its name, and stamped with
    the simulated time up to which it has taken the telemetry): `send()` publishes the latest
    time taken (`latest`, s) when it has changed, and a timer sends it every 0.1 s of wall time
    (a plant waiting for it sends no more). With `auth` (flight_auth.FlightAuth) the reports
    are sealed with the run's key."""

    def __init__(self, node, auth, period: float | None):
        from rclpy.clock import Clock, ClockType

        from pftc_interfaces.msg import ListenerProgress
        self.pub = node.create_publisher(ListenerProgress, 'listener_progress', 10)
        self.sealer = None if auth is None else auth.sealer(self.pub)
        self.report = ListenerProgress()
        self.report.listener = node.get_fully_qualified_name()
        self.period, self.latest, self.reported = period, 0.0, -1.0
        node.create_timer(0.1, self.send, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def send(self):
        """The report, if the time taken has changed since the last one."""
        from rclpy.serialization import serialize_message
        if self.latest == self.reported:
            return
        self.reported = self.latest
        set_time(self.report.header.stamp, self.latest)
        if self.sealer is None:
            self.pub.publish(self.report)
        else:
            k = int(round(self.latest / self.period)) if self.period else 0
            self.pub.publish(self.sealer.seal(k, serialize_message(self.report)))


def subscribe_telemetry(node, handler, period: float | None = None, auth=None, *,
                        report_progress: bool = True, taken=None):
    """Subscribe a listening node (recorder, viz bridge) to the flight's `telemetry` with
    `handler` (called with each period's Frame); with the control `period` (s), telemetry
    beyond reach (Reach; with `auth` holding a key, tagged: a listener stopped for longer than
    the topic's depth takes the flight again after the gap) is refused.

    The listener also reports on `listener_progress` (ProgressReports) every PROGRESS_EVERY
    messages and every 0.1 s of wall time when it has changed: a lockstep plant with
    `listeners` waits for them instead of running more than pace_window periods ahead (a
    listener further behind than the topic's depth of 1,000 samples would lose the oldest);
    report_progress=False: no reports (one of the VIEWERS, which the plant does not wait for).
    node.flight_messages counts the messages taken (ros.runner.run's drain waits for them to
    stop coming). With `auth` (flight_auth.FlightAuth) the telemetry's tags are checked and the
    progress reports sealed. `taken(raw, t)` is given each message taken, its bytes (the
    recorder's bag)."""
    from pftc_interfaces.msg import Telemetry
    node.flight_messages = 0
    progress = ProgressReports(node, auth, period) if report_progress else None
    reach = None if period is None else Reach(
        period, tagged=auth is not None and auth.key is not None)
    inbox = []

    def receive(raw):
        frame = frame_of(raw)
        if frame is None:
            node.get_logger().error('telemetry that is no Telemetry message: ignored',
                                    throttle_duration_sec=1.0)
            return
        if inbox and not inbox[0].admit(raw, int(round(frame.t / period))):
            return
        if reach is not None and reach.refuse(int(round(max(frame.t, frame.state_t) / period)),
                                              node, 'telemetry'):
            return
        node.flight_messages += 1
        if progress is not None:
            progress.latest = frame.t
        handler(frame)
        if taken is not None:
            taken(raw, frame.t)
        if progress is not None and node.flight_messages % PROGRESS_EVERY == 0:
            progress.send()
    # as bytes (ros.cdr): one Frame from one np.frombuffer, no message objects
    sub = node.create_subscription(Telemetry, 'telemetry', receive, flight_qos(), raw=True)
    if auth is not None:
        inbox.append(auth.inbox(sub.topic_name))


#: periods a flight message may lie past the latest one taken, besides one per period of wall
#: time since then (realtime)
AHEAD = 2


class Reach:
    """The periods the aircraft can have reached. In realtime: at most AHEAD past the latest
    one taken, plus one for each control period of wall time since it came (the flight's pace;
    a message lost on the way makes the next one skip). In lockstep (`lockstep` True) only the
    next period: simulated time waits for the loop, so no node of it sees period k + 2 before
    it has taken k + 1. A message stamped further ahead is no message of this flight (a stray
    or hostile publisher's, a corrupted stamp): taken, it would make every real period after
    it look old and stall the loop (in lockstep one stamped for the period after the next one
    did: the plant waits at the next one and drops what is ahead of it), or size a record by
    it. The first message may be of any period (a node joining a flight in progress), and so
    may the first later one after `forget` (a node whose input was lost while the flight went
    on). A node
    told lockstep in a realtime graph refuses everything after the first lost message (it
    says so each second): every node of a graph needs the graph's mode (launch.sh gives it to
    all). Nothing re-synchronises on a run of periods beyond reach: three such messages in a
    row stall a node for good, which is why the flight tags keep a keyless publisher's out.

    `tagged` (the node checks the flight tags before it asks): in realtime every later period
    is within reach. A message whose tag verifies is of this flight, however far ahead, and
    the allowance above counts wall time since the latest period was taken, not since it was
    sent: a node stopped for longer than its topic's depth (SIGSTOP, a swapped-out process)
    takes its backlog and then the flight's periods after a gap in a burst, which the
    allowance would refuse for the rest of the flight. Lockstep keeps its one period."""

    def __init__(self, period: float, clock=time.monotonic, lockstep: bool = False,
                 tagged: bool = False):
        self.period, self.clock, self.lockstep = period, clock, bool(lockstep)
        self.unbounded = bool(tagged) and not self.lockstep
        self.k = None                    # the latest period taken
        self.wall = 0.0                  # when it came (clock s)
        self.lost = False                # forget: any later period is within reach

    def beyond(self, k: int) -> int:
        """0 if period k is within reach (taken as the latest if later than it), else how
        many periods past the latest one it lies."""
        now = self.clock()
        reach = 1 if self.lockstep else AHEAD + (now - self.wall) / self.period
        if self.k is not None and k > self.k + reach and not self.lost and not self.unbounded:
            return k - self.k
        if self.k is None or k > self.k:
            self.k, self.wall, self.lost = k, now, False
        return 0

    def forget(self):
        """Take the next message of any later period, as a node joining a flight does: for a
        node that finds its input lost (a lane's controller whose sensors died: in lockstep
        simulated time waits for the vote, not for a lane voted out, so the periods it sees
        when they are back lie far past the latest it took). An older period still leaves the
        latest alone (a replay of one cannot make the real ones look out of reach); once a
        later one is taken, only the next period after it is within reach again."""
        self.lost = True

    def refuse(self, k: int, node, what: str) -> bool:
        """True (and an error in node's log, once a second: a burst) if period k of a `what`
        message is beyond reach."""
        ahead = self.beyond(k)
        if ahead:
            node.get_logger().error(f'{what} for period {k}, {ahead} periods past period '
                                    f'{self.k}, the latest taken: beyond what the aircraft can '
                                    f'have reached (another publisher\'s?); ignored',
                                    throttle_duration_sec=1.0)
        return bool(ahead)


class Answers:
    """Each node of the lockstep loop (sensors, controller, actuators) answers each control
    period once. The plant re-publishes the state of the period it waits at (every
    kick_period), so any message on the way may come more than once: a repeat of the period
    answered last is answered again with the same message (a message lost further on is made
    good), an older period is ignored, and a period beyond reach (Reach) is refused, so that
    one message from elsewhere cannot make the real ones look old. `k` is the last period
    answered (-1: none yet), `message` its answer (None: withheld, e.g. a sensor dropout:
    withheld again when repeated). `lockstep`: the node's mode is lockstep; `tagged`: its
    input's tags are checked before (Reach)."""

    def __init__(self, publish, node, period: float, what: str, lockstep: bool = False,
                 tagged: bool = False):
        self.publish = publish
        self.k = -1
        self.message = None
        self.reach = Reach(period, lockstep=lockstep, tagged=tagged)
        self._node, self._what = node, what

    def repeat(self, k: int) -> bool:
        """True if period k is not to be answered now: answered already (a repeat of the last
        one is answered again), or beyond reach (logged)."""
        if k > self.k:
            return self.reach.refuse(k, self._node, self._what)
        if k == self.k and self.message is not None:
            self.publish(self.message)
        return True

    def answer(self, k: int, message):
        """Period k's answer (None: none); sent now, and again to a repeat of period k."""
        self.k, self.message = k, message
        self.reach.beyond(k)
        if message is not None:
            self.publish(message)
