"""Small pieces every node of the graph uses: parameters with descriptors and start-up
validation, time conversions, message <-> array conversions, and a main() wrapper.

Topics (all SI units and radians, REP 103):
    aero_state         pftc_interfaces/AeroState        plant -> sensors, recorder, viz (true state)
    measured_state     pftc_interfaces/AeroState        sensors -> controller
    surface_commands   sensor_msgs/JointState           controller -> actuators (position = command)
    surface_stages     pftc_interfaces/SurfaceStages    actuators -> plant (one control period)
    surface_positions  sensor_msgs/JointState           actuators -> recorder, viz (position)
    fault_state        pftc_interfaces/FaultState       actuators -> recorder, viz
    reference          geometry_msgs/Vector3Stamped     controller -> recorder, viz
                                                        (x alpha, y beta, rad from trim)
    fault_commands     pftc_interfaces/FaultList        fault injector -> actuators (fault_list_msg)
    /clock             rosgraph_msgs/Clock              plant, in lockstep mode
"""
from __future__ import annotations

import math
import sys

import numpy as np

from ..linear_model import INPUT_NAMES, STATE_NAMES

SURFACE_JOINTS = tuple(n.lower() for n in INPUT_NAMES)    # rc, lc, roe, rie, lie, loe


class ParameterError(ValueError):
    """A node parameter outside what is accepted, naming it."""


def declare(node, name, default, description, *, low=None, high=None, choices=None,
            read_only=True):
    """Declare a parameter with a descriptor (description, range) and return its value, checked:
    a value outside [low, high] or not among `choices` raises ParameterError naming it. A
    parameter whose default is a project file (`config/...`) is resolved through the share
    folders when the path given does not exist from the working folder."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    desc = ParameterDescriptor(description=description, read_only=read_only)
    # a float parameter also takes an integer (`-p duration:=12`); it is converted below
    desc.dynamic_typing = isinstance(default, float)
    if low is not None and isinstance(default, float):
        desc.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
    elif low is not None and isinstance(default, int) and not isinstance(default, bool):
        desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    if choices:
        desc.additional_constraints = 'one of: ' + ', '.join(choices)
    try:
        value = node.declare_parameter(name, default, desc).value
    except Exception as exc:          # rclpy raises its own types for out-of-range / wrong type
        raise ParameterError(f'parameter {name!r}: {exc} (expected {description})') from None
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'parameter {name!r} must be a number ({description}), got '
                                 f'{value!r}')
        value = float(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise ParameterError(f'parameter {name!r} must be finite, got {value}')
    if low is not None and not (low <= value <= high):
        raise ParameterError(f'parameter {name!r} = {value} outside [{low}, {high}]')
    if choices and value not in choices:
        raise ParameterError(f'parameter {name!r} = {value!r}; accepted: {", ".join(choices)}')
    if isinstance(default, str) and default.startswith('config/'):
        # one of the project's files: found from any folder (admire_sim_ros.ros.share)
        from .share import resolve
        value = resolve(value)
    return value


def declare_timing(node, scenario):
    """(control_rate Hz, substeps) of a node: the scenario's timing (control_rate,
    integration_substeps), which parameters control_rate and substeps may repeat (0, the
    default: the scenario's) but not contradict - a graph at another rate than its scenario
    would fly a different experiment without a word. With no scenario (None) the parameters
    are used, 0 meaning 100 Hz and 2 substeps."""
    rate = declare(node, 'control_rate', 0.0, 'control rate, Hz (0: the scenario\'s)',
                   low=0.0, high=10000.0)
    substeps = declare(node, 'substeps', 0, 'RK4 steps per control period (0: the '
                       'scenario\'s)', low=0, high=1000)
    if 0.0 < rate < 1.0:
        raise ParameterError(f'parameter \'control_rate\' = {rate} Hz: 0 (the scenario\'s) '
                             f'or 1 ... 10000 Hz accepted')
    if scenario is None:
        return rate or 100.0, substeps or 2
    for name, value, own in (('control_rate', rate, scenario.control_rate),
                             ('substeps', substeps, scenario.integration_substeps)):
        if value and abs(value - own) > 1e-9 * max(1.0, own):
            key = 'control_rate' if name == 'control_rate' else 'integration_substeps'
            raise ParameterError(f'parameter {name!r} = {value:g} contradicts the scenario '
                                 f'{scenario.name!r} ({key}: {own:g}): give 0 (the '
                                 f'scenario\'s) or {own:g}, or a scenario with that timing')
    return float(scenario.control_rate), int(scenario.integration_substeps)


def declare_key(node):
    """The fault key of a node that takes or makes fault lists (injector, actuators):
    parameters key_file (the run's 0600 key file; launch.sh makes one) and
    allow_unauthenticated. Returns the key, or None when key_file is '' and
    allow_unauthenticated is true; no key file and no such permission raises ParameterError,
    so that no node runs without authentication by accident."""
    from ..fault_auth import KeyFileError, load_key
    key_file = declare(node, 'key_file', '', "the run's fault key file (mode 0600; launch.sh "
                       "writes log/launch/<run>/fault.key); '' for none")
    allow = declare(node, 'allow_unauthenticated', False, "with no key_file: run without "
                    "authentication (anyone in the ROS domain may inject faults)")
    if key_file:
        try:
            return load_key(key_file)
        except KeyFileError as exc:
            raise ParameterError(f'parameter key_file: {exc}') from None
    if not allow:
        raise ParameterError('parameter key_file: no key file given; give the run\'s key '
                             '(-p key_file:=log/launch/<run>/fault.key), or -p '
                             'allow_unauthenticated:=true to let anyone in the ROS domain '
                             'inject faults')
    node.get_logger().warning('no key file: fault requests and lists are not authenticated '
                              '(allow_unauthenticated)')
    return None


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


def aero_state_array(msg) -> np.ndarray:
    """[alpha - alpha_trim, beta, p, q, r] of an AeroState."""
    return np.array([msg.alpha - msg.alpha_trim, msg.beta, msg.p, msg.q, msg.r])


def joint_state(values, t, names=SURFACE_JOINTS, out=None):
    """JointState of positions `values` (rad) named `names`, filled into `out` if given."""
    from sensor_msgs.msg import JointState
    msg = JointState() if out is None else out
    set_time(msg.header.stamp, t)
    if out is None or list(msg.name) != list(names):
        msg.name = list(names)
    msg.position = [float(v) for v in values]
    return msg


def surfaces_from_joint_state(msg) -> np.ndarray:
    """Positions in SURFACE_JOINTS order from a JointState naming them (any order)."""
    if len(msg.name) != len(msg.position):
        raise ValueError(f'JointState has {len(msg.name)} names and {len(msg.position)} positions')
    lookup = dict(zip(msg.name, msg.position))
    missing = [n for n in SURFACE_JOINTS if n not in lookup]
    if missing:
        raise ValueError(f'JointState lacks surfaces {missing}; expected {list(SURFACE_JOINTS)}')
    values = np.array([lookup[n] for n in SURFACE_JOINTS], dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError('JointState has non-finite positions')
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
        from ..fault_auth import fault_list_bytes, tag
        msg.tag = tag(key, fault_list_bytes(topic, msg))
    return msg


def faults_from_fault_list(msg, limit: float) -> dict:
    """Decode a FaultList into {id: ActuatorFault}, every entry checked by validate_fault (the
    same check as a request: a list that would crash or reverse the actuators is refused) and
    the whole list for unique ids and no overlap. Raises FaultSpecError naming the entry and
    field (e.g. 'entries[3].start')."""
    from dataclasses import replace

    from ..actuators import (MAX_FAULT_TIME, MAX_FAULTS, MIN_FAULT_DURATION, PERMANENT,
                            FaultSpecError, check_conflicts, validate_fault)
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
            fault, = validate_fault([INPUT_NAMES[a]], t, s0, duration, v, limit=limit)
        except FaultSpecError as exc:
            raise exc.renamed(prefix=f'entries[{j}].') from None
        faults[i] = replace(fault, end=float(s1))           # the wire's end, exactly
    check_conflicts(faults.values())
    return faults


def flight_qos():
    """QoS of every flight topic: reliable, keeping the last 1,000 samples (10 s at 100 Hz) on
    both sides, so that a listener that falls behind for a while (the recorder, the viz bridge on
    a busy machine) catches up instead of losing samples."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def latched_qos():
    """QoS of a value published once and kept for late subscribers (the flight condition):
    reliable, transient local, depth 1."""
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
        import time
        self.publisher, self.count, self.settle, self._time = publisher, count, settle, time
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
            self.since = self._time.monotonic()
        return self._time.monotonic() - self.since >= self.settle


#: every this many states a listener reports how far it has taken every topic
PROGRESS_EVERY = 50


def subscribe_flight(node):
    """Subscribe a listening node (recorder, viz bridge) to everything a flight publishes, with
    its handlers on_state, on_reference, on_command, on_position and on_faults.

    The listener also reports on `listener_progress` (std_msgs/Header: frame_id its name, stamp
    the simulated time up to which it has taken all five topics) every PROGRESS_EVERY states
    and every 0.1 s of wall time when it has changed:
    a lockstep plant with pace_listeners waits for its listeners instead of running more than
    pace_window periods ahead of them (a listener further behind than the topics' depth of
    1,000 samples would lose the oldest)."""
    from geometry_msgs.msg import Vector3Stamped
    from pftc_interfaces.msg import AeroState, FaultState
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header
    qos = flight_qos()
    node.flight_messages = 0          # counted, so that run(drain=True) knows when all is in
    latest = [0.0] * 5                # simulated time of the last message of each topic
    progress = node.create_publisher(Header, 'listener_progress', 10)
    report = Header()
    report.frame_id = node.get_fully_qualified_name()
    states = [0]

    reported = [-1.0]

    def send_progress():
        upto = min(latest)
        if upto != reported[0]:
            reported[0] = upto
            set_time(report.stamp, upto)
            progress.publish(report)

    def counted(handler, i):
        def receive(msg):
            node.flight_messages += 1
            latest[i] = from_time(msg.header.stamp)
            handler(msg)
            if i == 0:
                states[0] += 1
                if states[0] % PROGRESS_EVERY == 0:
                    send_progress()
        return receive
    # and every 0.1 s of wall time (a plant waiting for it sends no more states)
    from rclpy.clock import Clock, ClockType
    node.create_timer(0.1, send_progress, clock=Clock(clock_type=ClockType.STEADY_TIME))
    for i, (msg_type, topic, handler) in enumerate((
            (AeroState, 'aero_state', node.on_state),
            (Vector3Stamped, 'reference', node.on_reference),
            (JointState, 'surface_commands', node.on_command),
            (JointState, 'surface_positions', node.on_position),
            (FaultState, 'fault_state', node.on_faults))):
        node.create_subscription(msg_type, topic, counted(handler, i), qos)


_CHECKING = []


def checking() -> bool:
    """True while run(check=True) builds the nodes only to check their parameters: a node then
    opens no output file (a refused launch writes nothing)."""
    return bool(_CHECKING)


def _program(args):
    import os
    argv = sys.argv if args is None else args
    return os.path.basename(argv[0]) if argv else 'node'


def run(node_factory, args=None, drain=False, check=False):
    """init, build the node, spin, shut down cleanly on Ctrl-C / SIGTERM / the node's own
    request (node.done; the exit status is then the node's exit_status, 0 if it has none).

    Every error of the parameters - a ParameterError of a node, a params file rclpy cannot
    parse, a parameter of the wrong type (use_sim_time: "yes") - is printed as one line and the
    exit status is 2. check=True builds the nodes and ends there (exit 0: they would start).

    node_factory may also be a list of factories: the nodes are built in that order into one
    process and spun on one executor (manual composition; they still talk over topics), and the
    process ends when any of them is done.

    Signals: SIGTERM, and SIGINT unless the process started with SIGINT ignored (a background
    job of a script, as launch.sh starts the nodes: launch.sh then stops each with SIGTERM, in
    order), end the spin loop; the nodes are closed, taken off the executor and destroyed
    before the context is shut down, so no callback runs on a dead context.
    drain=True (the recording nodes): keep taking the messages already on their way until none
    has come for 0.5 s (at most 3 s), then close.

    Executor: the EventsExecutor (rclpy.experimental; PFTC_EXECUTOR=single for the
    SingleThreadedExecutor, which rebuilds its wait set of every entity at each wait: 4-5x
    slower here, too slow for 100 Hz in realtime mode on a busy machine). Its spin_once has
    been seen never to return (once in a CI run: a controller deaf to SIGTERM); a _Watchdog
    thread therefore sees every signal too, and if the spin loop has not ended STOP_GRACE s
    after one, it closes the nodes itself (nothing recorded is lost) and ends the process.
    """
    import os
    import signal
    import time

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    factories = list(node_factory) if isinstance(node_factory, (list, tuple)) else [node_factory]
    prog = _program(args)
    stop = []
    if os.environ.get('PFTC_DIE_WITH_PARENT') == '1':
        _die_with_parent()
    for sig in (signal.SIGINT, signal.SIGTERM):
        if sig == signal.SIGINT and signal.getsignal(sig) == signal.SIG_IGN:
            continue
        signal.signal(sig, lambda *_: stop.append(time.monotonic()))
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:           # rclpy's RCLError: a params file or argument it refuses
        print(f'{prog}: the ROS arguments were refused: {_one_line(exc)}', file=sys.stderr)
        return 2
    nodes, executor = [], None
    watchdog = _Watchdog(prog, nodes)

    def received():
        return sum(getattr(n, 'flight_messages', 0) for n in nodes)
    try:
        try:
            if check:
                _CHECKING.append(True)
            for factory in factories:
                nodes.append(factory())
        except ParameterError as exc:
            print(f'{exc}', file=sys.stderr)
            return 2
        except Exception as exc:
            from rclpy.exceptions import ParameterException
            if not isinstance(exc, ParameterException) and type(exc).__name__ != 'RCLError':
                raise
            print(f'{prog}: a parameter was refused: {_one_line(exc)}', file=sys.stderr)
            return 2
        finally:
            _CHECKING.clear()
        if check:
            return 0
        if os.environ.get('PFTC_EXECUTOR', 'events') == 'single':
            executor = SingleThreadedExecutor()
        else:
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        # the hot loop (one event per call): only the nodes that can end are asked
        enders = [n for n in nodes if hasattr(n, 'done')]
        while not stop and not any(n.done for n in enders):
            executor.spin_once(timeout_sec=0.1)
        if stop and drain:
            count, quiet_since = received(), time.monotonic()
            while time.monotonic() - quiet_since < 0.5 and time.monotonic() - stop[0] < 3.0:
                executor.spin_once(timeout_sec=0.05)
                if received() != count:
                    count, quiet_since = received(), time.monotonic()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        watchdog.spun()
        # record first (nothing recorded is lost), then take the nodes off the executor before
        # destroying either: destroying a node an executor still holds can spin forever
        watchdog.close_nodes()
        if executor is not None:
            for node in nodes:
                executor.remove_node(node)
            executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        watchdog.stop()
    return _exit_status(nodes)


def _exit_status(nodes) -> int:
    """A node that ended the process for a reason of its own says so by its exit_status."""
    return max((getattr(n, 'exit_status', 0) for n in nodes), default=0)


#: wall s from a signal to the end of the spin loop (drain included, at most 3 s) after which
#: the watchdog takes over; launch.sh waits 10 s before it kills a node
STOP_GRACE = 5.0


class _Watchdog:
    """Ends the process when its spin loop does not end after a signal.

    Python runs a signal handler only in the main thread, between bytecodes: an executor call
    that never returns would leave SIGTERM unanswered. The C-level handler also writes the
    signal's number to a wakeup fd (signal.set_wakeup_fd) from whichever thread takes it; a
    thread of this class reads it, and if the spin loop has not ended STOP_GRACE s later it
    closes the nodes (the recorders write what they hold) and ends the process (os._exit) with
    the nodes' exit status, saying so. The nodes are closed once, by whichever thread comes
    first."""

    QUIT = b'\xff'                 # not a signal number: the thread's own end

    def __init__(self, prog, nodes):
        import os
        import signal
        import threading
        self.prog, self.nodes = prog, nodes
        self.lock = threading.Lock()
        self.closed = False
        self.done = threading.Event()
        self.read_fd = self.write_fd = None
        self.thread = None
        if threading.current_thread() is not threading.main_thread():
            return                   # set_wakeup_fd works only in the main thread
        self.read_fd, self.write_fd = os.pipe()
        os.set_blocking(self.write_fd, False)
        try:
            self.previous = signal.set_wakeup_fd(self.write_fd, warn_on_full_buffer=False)
        except ValueError:
            os.close(self.read_fd)
            os.close(self.write_fd)
            self.read_fd = self.write_fd = None
            return
        self.thread = threading.Thread(target=self._watch, name='pftc-signal-watchdog',
                                       daemon=True)
        self.thread.start()

    def _watch(self):
        import os
        while True:
            try:
                got = os.read(self.read_fd, 64)
            except OSError:
                return
            if not got or self.QUIT in got:
                return
            if self.done.wait(STOP_GRACE):
                return
            print(f'{self.prog}: the executor did not return within {STOP_GRACE:g} s of the '
                  f'signal: closing the nodes and exiting', file=sys.stderr, flush=True)
            self.close_nodes()
            sys.stdout.flush()
            os._exit(_exit_status(self.nodes))

    def spun(self):
        """The spin loop has ended."""
        self.done.set()

    def close_nodes(self):
        with self.lock:
            if self.closed:
                return
            self.closed = True
            for node in self.nodes:
                if getattr(node, 'close', None) is not None:
                    node.close()

    def stop(self):
        import os
        import signal
        if self.thread is None:
            return
        signal.set_wakeup_fd(self.previous)
        os.write(self.write_fd, self.QUIT)
        self.thread.join(timeout=1.0)
        os.close(self.read_fd)
        os.close(self.write_fd)
        self.thread = None


def _die_with_parent():
    """SIGTERM to this process when its parent dies (Linux prctl PR_SET_PDEATHSIG): a node
    launch.sh started does not outlive a launch.sh that was killed."""
    import ctypes
    import os
    import signal
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)          # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:               # the parent died before the call: nobody to wait for
        os.kill(os.getpid(), signal.SIGTERM)


def _one_line(exc) -> str:
    text = ' '.join(str(exc).split())
    return text[:500] or type(exc).__name__


__all__ = ['STATE_NAMES', 'SURFACE_JOINTS', 'ParameterError', 'declare', 'to_time', 'set_time',
           'from_time',
           'period_index', 'aero_state_msg', 'aero_state_array', 'joint_state',
           'surfaces_from_joint_state', 'fault_list_msg', 'faults_from_fault_list', 'flight_qos',
           'PeersReady', 'subscribe_flight', 'run', 'declare_key', 'declare_timing', 'checking']
