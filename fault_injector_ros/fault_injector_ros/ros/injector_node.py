"""fault-injector: the fault-injection service node, the one owner of a run's faults.

Services (pftc_interfaces): `inject_fault` (InjectFault) and `clear_faults` (ClearFaults).
Publishes every fault it holds on `fault_commands` (pftc_interfaces/FaultList, transient local:
a late or restarted actuators node still gets them; the actuators apply nothing else) and a
status on /diagnostics.

- The scenario's faults: loaded from `scenario_file` at start-up, held like injected ones (a
  request overlapping one of them is refused), never clearable through the service.
- Time: the node's clock is its own aircraft's, the stamp of the latest `aero_state` in its
  namespace (the plant's time in lockstep and in realtime mode alike; 0 before the first
  state), not /clock, which two aircraft in one domain would share.
- One injector per namespace: for `claim_wait` wall seconds after start (default 5 s:
  discovery between processes took up to 2.9 s here) it only watches `fault_commands`; if
  another injector of the run is there (one already serving, whose latched list would
  otherwise be replaced by this one's), it logs why and exits with status 3, leaving the
  other's faults in force. Only then does it serve and publish. With a key, another injector
  of the run is one whose list verifies with the run's key (a serving injector's latched list
  reaches a new subscriber as soon as they match): a publisher without the key - one that
  only opens the topic, or publishes lists the key does not verify - is no rival and cannot
  keep the run's injector from serving (it is logged, named; the actuators refuse its
  lists). Without a key, any other publisher of the topic counts. A publisher that appears
  later (one started with a shorter claim_wait, or by hand) is reported: an error in the log
  and on /diagnostics.
- Who may inject (admire_sim_ros.fault_auth): with `key_file` (the run's 0600 key; launch.sh
  makes one) a request must carry the HMAC tag of its content and a counter newer than the
  last accepted one; untagged, wrong-tag and replayed requests are refused and audited. The
  list it publishes carries a sequence number and a tag, so that the actuators apply no other.
  Without a key file the node refuses to start unless `allow_unauthenticated:=true`.
- Every request, accepted or refused, is one bounded JSON line in the audit log (`audit_file`;
  '' for the node's log). With injection_enabled false every request is refused (tagged or
  not), and the list published holds the scenario's faults only.
- The services keep up to 4,096 requests queued, so a burst is answered, every request.
- Restart: with `book_file` (launch.sh: fault_book.json in the run's folder) the node writes
  its book there whenever it publishes it (replaced whole: a kill never leaves half a file).
  Started with a book file that exists, it continues that book - the faults injected before
  it died stay in force and ids go on from where they were - instead of starting again from
  the scenario's faults, which would silently undo every injected fault. The book names the
  injector's topic (another namespace's book is refused), is signed with the run's key (a book
  altered or written under another key is refused) and must hold the scenario's faults as its
  own (else it is another run's): a refused book stops the node with exit 2, naming the file.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from types import SimpleNamespace

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from admire_sim_ros.actuators import ActuatorParams, FaultSpecError
from admire_sim_ros.fault_auth import (
    ReplayGuard,
    check_fault_list,
    check_tag,
    request_bytes,
    tag,
)
from admire_sim_ros.files import replaced_whole
from admire_sim_ros.ros.graph.cdr import stamp_s
from admire_sim_ros.ros.graph.flight_auth import FlightAuth
from admire_sim_ros.ros.graph.messages import (
    aero_layout,
    fault_list_msg,
    faults_from_fault_list,
    record_period,
    take,
    to_time,
)
from admire_sim_ros.ros.graph.params import ParameterError, declare, declare_key
from admire_sim_ros.ros.graph.runner import run
from admire_sim_ros.ros.graph.topics import latched_qos
from admire_sim_ros.scenario import Scenario, ScenarioError, load_scenario
from fault_injector_ros.registry import MAX_ID, AuditLog, FaultRegistry, Outcome

REFUSED_TO_START = 3       # exit status when another injector serves the namespace
SERVICE_DEPTH = 4096


@dataclass(frozen=True)
class InjectorConfig:
    """The fault injector's parameters, checked (SI units and radians)."""

    enabled: bool               # fault injection requests are accepted
    scenario_file: str          # the scenario whose faults are held from the start ('': none)
    scenario: Scenario | None   # that scenario: its faults, its actuator limit, its control rate
    book_file: str              # where the book is kept, continued if it exists ('': nowhere)
    audit_file: str             # where the audit lines go ('': the node's log)
    claim_wait: float           # wall s to watch for another injector before serving
    publish_gap: float          # wall s: at most one fault list per gap in a burst of requests
    key: bytes | None           # the run's key (None: unauthenticated by permission)


def read_config(node) -> InjectorConfig:
    """Declare the injector's parameters and check them (ParameterError naming the one
    refused)."""
    enabled = declare(node, 'injection_enabled', True, 'accept fault injection requests')
    scenario_file = declare(node, 'scenario_file', '', 'scenario YAML whose faults this '
                            'node holds from the start ("" for none); its actuator limit '
                            'bounds hardover values')
    book_file = declare(node, 'book_file', '', 'file the book of faults is kept in, '
                        'continued if it exists (a restart; "" for none)')
    audit_file = declare(node, 'audit_file', '', 'file the audit lines are appended to '
                         '("" for the node\'s log)')
    claim_wait = declare(node, 'claim_wait', 5.0, 'wall s to watch for another '
                         'injector in the namespace before serving', low=0.0,
                         high=60.0)
    publish_gap = declare(node, 'publish_gap', 0.05, 'wall s: at most one fault list '
                          'per gap while requests come in a burst', low=0.0, high=1.0)
    key = declare_key(node)
    scenario = None
    if scenario_file:
        try:
            scenario = load_scenario(scenario_file)
        except (ScenarioError, OSError) as exc:
            raise ParameterError(f'parameter scenario_file: {exc}') from None
    return InjectorConfig(enabled, scenario_file, scenario, book_file, audit_file, claim_wait,
                          publish_gap, key)


class InjectorNode(Node):
    def __init__(self, **kwargs):
        super().__init__('fault_injector', **kwargs)
        self.config = c = read_config(self)
        # the control period the aero_state's tags are made for (ros.graph.flight_auth)
        self.period = 1.0 / (c.scenario.control_rate if c.scenario is not None else 100.0)
        self._open_book()
        self._wire()
        self.get_logger().info(f'holding {len(self.registry.faults)} fault(s) from '
                               + (f'the book {c.book_file} (continued: a restart)'
                                  if self.continued else c.scenario_file or 'no scenario file')
                               + f'; watching for another '
                               f'injector for {c.claim_wait:g} s; requests '
                               f'{"authenticated" if c.key else "NOT authenticated"}; '
                               f'injection {"enabled" if c.enabled else "disabled"}')
        if c.claim_wait == 0:
            self.on_claim()

    def _open_book(self):
        """The book of faults - the scenario's, or book_file's when it exists (a restart:
        continued) - its audit log, and the state before serving: not serving yet, no
        request taken, the aircraft's time 0."""
        c = self.config
        limit = ActuatorParams().limit if c.scenario is None else c.scenario.actuators.limit
        self.registry = FaultRegistry(limit, c.enabled)
        scheduled = () if c.scenario is None else c.scenario.faults
        self.continued = c.book_file and os.path.isfile(c.book_file)
        if self.continued:
            restore_book(self.registry, c.book_file, scheduled,
                         self.resolve_topic_name('fault_commands'), c.key)
        else:
            self.registry.load(scheduled)
        try:
            self.audit = AuditLog(c.audit_file, sink=self.get_logger().info)
        except OSError as exc:
            raise ParameterError(f'parameter audit_file: {exc}') from None
        self.guard = ReplayGuard()
        self.sequence = 0
        self.dirty, self.last_publish = False, 0.0     # no list published yet (changed)
        self.t = 0.0                        # the aircraft's time, s
        self.done = False
        self.exit_status = 0
        self.serving = False
        self.foreign = 0                    # fault lists seen from another publisher

    def _wire(self):
        """The fault list's and the diagnostics' publishers, the aircraft's clock (aero_state,
        its tags checked), the watch for another injector, and the claim's wall-clock timer
        (serving starts from there: on_claim)."""
        from diagnostic_msgs.msg import DiagnosticArray

        from pftc_interfaces.msg import AeroState, FaultList
        self.pub = self.create_publisher(FaultList, 'fault_commands', latched_qos())
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        clock_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        # as bytes (admire_sim_ros.ros.graph.cdr): only the stamp is read
        sub = self.create_subscription(AeroState, 'aero_state', self.on_state, clock_qos,
                                       raw=True)
        self.auth = FlightAuth(self, self.config.key)
        self.in_state = self.auth.inbox(sub.topic_name)
        self.state_layout = aero_layout()
        self.watch = self.create_subscription(FaultList, 'fault_commands', self.on_foreign,
                                              latched_qos())
        self.started = time.monotonic()
        # its timers run on wall time whatever use_sim_time says: on sim time they would wait
        # for a /clock that does not come (realtime mode), or that the plant starts only once
        # the actuators have this node's list (lockstep)
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.claim_timer = self.create_timer(0.05, self.on_claim, clock=self.wall)

    # --- start-up: one injector per namespace ------------------------------------------------
    def on_foreign(self, msg):
        if self.serving:                    # watched before it serves, when this node has
            return                          # published nothing yet
        if self.config.key is not None and check_fault_list(self.config.key,
                                                            self.pub.topic_name, msg):
            self.get_logger().warning(
                f'a list on {self.pub.topic_name} that does not verify with the run\'s key '
                f'(no fault injector of this run): not a rival; the actuators refuse it',
                throttle_duration_sec=1.0)
            return
        self.foreign += 1

    def rivals(self) -> int:
        """Other injectors of the run in this namespace: with a key, those whose list verified
        (see the module's doc); without, every other publisher of the topic."""
        if self.config.key is not None:
            return self.foreign
        return self.count_publishers(self.pub.topic_name) - 1 + self.foreign

    def on_claim(self):
        if self.serving or self.done:
            return
        if self.rivals() > 0:
            self.get_logger().error(
                f'another fault injector publishes {self.pub.topic_name} in this namespace; '
                f'refusing to start, so that its faults stay in force (stop it first, or give '
                f'this one another namespace or ROS domain: launch.sh --ns NAME, --domain ID; '
                f'this one is in ROS_DOMAIN_ID {self.context.get_domain_id()})')
            self.exit_status = REFUSED_TO_START
            self.done = True
            self.claim_timer.cancel()
            return
        if time.monotonic() - self.started < self.config.claim_wait:
            return
        others = self.count_publishers(self.pub.topic_name) - 1
        if others > 0:
            names = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in
                            self.get_publishers_info_by_topic(self.pub.topic_name)} -
                           {self.get_fully_qualified_name()})
            self.get_logger().warning(
                f'{others} other publisher(s) of {self.pub.topic_name} ({", ".join(names)}) '
                f'sent no list that verifies with the run\'s key in {self.config.claim_wait:g} '
                f's: no fault injector of this run; serving (the actuators apply only lists '
                f'that verify)')
        self.claim_timer.cancel()
        self.destroy_subscription(self.watch)
        from pftc_interfaces.srv import ClearFaults, InjectFault
        qos = QoSProfile(depth=SERVICE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.create_service(InjectFault, 'inject_fault', self.on_inject, qos_profile=qos)
        self.create_service(ClearFaults, 'clear_faults', self.on_clear, qos_profile=qos)
        self.serving = True
        self.rival_reported = False
        self.create_timer(1.0, self.on_watch, clock=self.wall)
        self.create_timer(max(self.config.publish_gap / 2, 0.005), self.on_publish_timer,
                          clock=self.wall)
        self.publish()
        self.get_logger().info(f'serving inject_fault and clear_faults; '
                               f'{len(self.registry.faults)} fault(s) published')

    def on_watch(self):
        """While serving: report another publisher of fault_commands (once per appearance)."""
        others = self.count_publishers(self.pub.topic_name) - 1
        if others > 0 and not self.rival_reported:
            why = ('the actuators apply only lists that verify with the run\'s key: another '
                   'injector of this run, or none' if self.config.key is not None else
                   'the actuators may apply a list that is not this injector\'s')
            self.get_logger().error(f'{others} other publisher(s) of {self.pub.topic_name}: '
                                    f'{why}')
            self.rival_reported = True
            self.publish()
        elif others <= 0 and self.rival_reported:
            self.get_logger().info(f'this injector is again the only publisher of '
                                   f'{self.pub.topic_name}')
            self.rival_reported = False
            self.publish()                  # the diagnostics say so too

    # --- time --------------------------------------------------------------------------------
    def on_state(self, raw):
        # the latest stamp, not the largest: one stray message cannot push the clock ahead
        # for good (the plant's next state sets it back)
        msg = take(raw, self.state_layout)
        if msg is not None and self.in_state.admit(raw, record_period(msg, self.period)):
            self.t = stamp_s(msg)

    def now(self) -> float:
        return self.t

    # --- publishing --------------------------------------------------------------------------
    def changed(self):
        """The book changed: publish now, or, within publish_gap of the last publication (a
        burst), once at the end of the gap: the actuators decode and check a whole list each
        time (about 14 us per fault), so a burst must not send them one list per request."""
        if time.monotonic() - self.last_publish >= self.config.publish_gap:
            self.publish()
        else:
            self.dirty = True

    def on_publish_timer(self):
        if self.dirty and time.monotonic() - self.last_publish >= self.config.publish_gap:
            self.publish()

    def publish(self):
        self.dirty = False
        self.last_publish = time.monotonic()
        self.sequence = max(time.time_ns(), self.sequence + 1)
        msg = fault_list_msg(self.registry.faults, self.t, key=self.config.key,
                             topic=self.pub.topic_name, sequence=self.sequence)
        self.pub.publish(msg)
        if self.config.book_file:
            self.write_book(msg)
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        arr = DiagnosticArray()
        arr.header.stamp = to_time(self.t)
        lines = self.registry.describe()
        rival = getattr(self, 'rival_reported', False)
        arr.status = [DiagnosticStatus(level=bytes([2 if rival else 1 if lines else 0]),
                                       name='fault_injector',
                                       message=f'{len(self.registry.faults)} fault(s) held' +
                                       ('; another publisher of fault_commands' if rival else ''),
                                       hardware_id='pftc',
                                       values=[KeyValue(key=str(k), value=v)
                                               for k, v in enumerate(lines)])]
        self.pub_diag.publish(arr)

    def write_book(self, msg):
        """The book as published (the list's arrays), the scenario's ids and the next id, to
        book_file, replaced whole."""
        book = {'format': BOOK_FORMAT, 'topic': self.pub.topic_name,
                'next_id': self.registry.next_id,
                'scheduled': sorted(self.registry.scheduled), 'ids': list(msg.ids),
                'actuators': list(msg.actuators), 'types': list(msg.types),
                'start': list(msg.start), 'end': list(msg.end), 'values': list(msg.values)}
        if self.config.key is not None:
            book['tag'] = tag(self.config.key, book_bytes(book))
        try:
            with replaced_whole(self.config.book_file) as tmp, open(tmp, 'w') as f:
                json.dump(book, f)          # a permanent fault's end: Infinity
        except OSError as exc:
            self.get_logger().error(f'book_file: {exc}: a restart would not find this book',
                                    throttle_duration_sec=5.0)

    # --- the services -------------------------------------------------------------------------
    def authenticate(self, service, request):
        """None for a request whose tag verifies with the key and whose counter is fresh (the
        counter is then used up), else the refusal. Without a key (allow_unauthenticated):
        None."""
        key = self.config.key
        if key is None:
            return None
        reason = check_tag(key, lambda: request_bytes(self.resolve_service_name(service),
                                                      request), request.tag)
        if reason is not None:
            return Outcome(False, f'tag: {reason}; refused', (), 'tag')
        reason = self.guard.check(request.counter)
        if reason is not None:
            return Outcome(False, reason, (), 'counter')
        self.guard.accept(request.counter)
        return None

    def on_inject(self, request, response):
        fields = {'actuators': request.actuators, 'type': request.type, 'value': request.value,
                  'start_now': request.start_now, 'start_time': request.start_time,
                  'duration': request.duration, 'counter': request.counter,
                  'tag': request.tag[:16]}
        outcome = self._serve('inject', 'inject_fault', request, fields, lambda now: (
            self.registry.inject(list(request.actuators), request.type, request.value,
                                 request.start_now, request.start_time, request.duration, now)))
        response.success, response.message = outcome.ok, outcome.message
        response.fault_ids = list(outcome.ids)
        return response

    def on_clear(self, request, response):
        fields = {'fault_ids': request.fault_ids, 'all': request.all,
                  'counter': request.counter, 'tag': request.tag[:16]}
        outcome = self._serve('clear', 'clear_faults', request, fields, lambda now: (
            self.registry.clear(list(request.fault_ids), request.all, now)))
        response.success, response.message = outcome.ok, outcome.message
        response.cleared = len(outcome.ids)
        return response

    def _serve(self, kind, service, request, fields, act):
        """Authenticate, act on the book, audit one line, publish on a change: the outcome.
        Whatever goes wrong, the request is answered and the node keeps serving."""
        now = self.now()
        try:
            outcome = self.authenticate(service, request) or act(now)
        except Exception as exc:            # never let a request take the node down
            outcome = Outcome(False, f'request: not understood ({type(exc).__name__})', (),
                              'request')
        self.audit.record(now, kind, fields, outcome)
        if outcome.ok:
            self.changed()
        return outcome

    def close(self):
        self.audit.close()


BOOK_FORMAT = 'pftc-fault-book/1'


def book_bytes(book: dict) -> bytes:
    """The canonical bytes of a book (all but its tag) that its tag signs."""
    content = {k: v for k, v in book.items() if k != 'tag'}
    return b'pftc/fault_book/1\n' + json.dumps(content, sort_keys=True).encode()


def restore_book(registry, path, scheduled, topic, key=None):
    """Continue the book in `path` (InjectorNode.write_book): written for `topic` (this
    injector's fault_commands, fully qualified), signed with `key` (when there is one), every
    fault decoded and checked as a published list is (faults_from_fault_list), the scenario's
    faults `scheduled` present in it as the scenario's. ParameterError naming the file and
    what is wrong."""
    def refuse(why):
        raise ParameterError(f'parameter book_file: {path}: {why} (delete it to start from the '
                             f'scenario\'s faults)')
    try:
        with open(path) as f:
            book = json.load(f)
    except (OSError, ValueError) as exc:
        refuse(f'not a readable fault book ({exc})')
    if not isinstance(book, dict) or book.get('format') != BOOK_FORMAT:
        refuse(f'not a fault book (format {BOOK_FORMAT!r} expected)')
    if book.get('topic') != topic:
        refuse(f'the book of the injector publishing {book.get("topic")!r}, not this one\'s '
               f'{topic!r} (another namespace\'s)')
    if key is not None:
        reason = check_tag(key, lambda: book_bytes(book), book.get('tag'))
        if reason is not None:
            refuse(f'tag: {reason}')
    try:
        arrays = SimpleNamespace(**{k: list(book[k]) for k in
                                    ('ids', 'actuators', 'types', 'start', 'end', 'values')})
        faults = faults_from_fault_list(arrays, registry.limit)
        ids = {int(i) for i in book['scheduled']}
        next_id = int(book['next_id'])
    except FaultSpecError as exc:
        refuse(str(exc))
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        refuse(f'malformed ({type(exc).__name__}: {exc})')
    if not ids <= set(faults) or not max(faults, default=0) < next_id <= MAX_ID:
        refuse(f'its scheduled ids or next_id do not match its faults (ids 1 ... {MAX_ID})')
    def as_tuple(f):
        return (f.actuator, f.type, f.start, f.end, f.value or 0.0)
    if sorted(as_tuple(faults[i]) for i in ids) != sorted(as_tuple(f) for f in scheduled):
        refuse(f'its scenario faults ({len(ids)}) are not the scenario file\'s '
               f'({len(scheduled)}): the book of another run')
    registry.restore(faults, ids, next_id)


def main(args=None):
    return run(InjectorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
