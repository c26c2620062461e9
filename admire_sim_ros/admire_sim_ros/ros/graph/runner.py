"""The main() of every node: init, build, spin, shut down cleanly (ros.runner.run)."""

from __future__ import annotations

import sys

from admire_sim_ros.ros.graph.params import _CHECKING, ParameterError, graph_parameters


def _program(args):
    import os
    argv = sys.argv if args is None else args
    return os.path.basename(argv[0]) if argv else 'node'


def run(node_factory, args=None, drain=False, check=False):
    """init, build the node, spin, shut down cleanly on Ctrl-C / SIGTERM / the node's own
    request (node.done; the exit status is then the node's exit_status, 0 if it has none).
    A node that a signal ends before it is done has its cut_short() called, if it has one (the
    plant: a flight stopped before its duration exits 1).

    Every error of the parameters - a ParameterError of a node, a params file rclpy cannot
    parse, a parameter of the wrong type (use_sim_time: "yes") - is printed as one line and the
    exit status is 2. check=True builds the nodes and ends there (exit 0: they would start).

    node_factory may also be a list of factories: the nodes are built in that order into one
    process and spun on one executor (manual composition; they still talk over topics), and the
    process ends when any of them is done.

    Signals: SIGTERM, SIGHUP (a terminal's hang-up, taken as SIGTERM) and SIGINT, these two
    unless the process started with them ignored (nohup; a background job of a script, as
    launch.sh starts the nodes: launch.sh then stops each with SIGTERM, in order), end the
    spin loop; the nodes are closed, taken off the executor and destroyed
    before the context is shut down, so no callback runs on a dead context.
    drain=True (the recording nodes): keep taking the messages already on their way until none
    has come for 0.5 s (at most 3 s), then close.

    Executor: the EventsExecutor (rclpy.experimental; PFTC_EXECUTOR=single for the
    SingleThreadedExecutor, which rebuilds its wait set of every entity at each wait: 4-5x
    slower here, too slow for 100 Hz in realtime mode on a busy machine). Its spin_once has
    been seen never to return (once in a CI run: a controller deaf to SIGTERM); a _Watchdog
    thread therefore sees every signal too, and if the process has not shut down (spin loop
    and teardown) STOP_GRACE s after one, it closes the nodes itself (nothing recorded is lost)
    and ends the process.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    factories = list(node_factory) if isinstance(node_factory, (list, tuple)) else [node_factory]
    prog = _program(args)
    stop = _catch_signals()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:           # rclpy's RCLError: a params file or argument it refuses
        print(f'{prog}: the ROS arguments were refused: {_one_line(exc)}', file=sys.stderr)
        return 2
    nodes, executor = [], None
    watchdog = _Watchdog(prog, nodes)
    try:
        refused = _build(factories, nodes, prog, sys.argv if args is None else args, check)
        if refused is None and not check:
            refused = _take_loop_priority(prog, nodes)
        if refused is not None or check:
            return 0 if refused is None else refused
        executor = _executor()
        for node in nodes:
            executor.add_node(node)
        _spin(executor, nodes, stop, drain)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        _teardown(nodes, executor, watchdog)
    return _exit_status(nodes)


def _catch_signals() -> list:
    """The process's signals (run): SIGTERM when its parent dies (PFTC_DIE_WITH_PARENT=1),
    every thread's traceback on SIGUSR1, and SIGINT, SIGTERM and SIGHUP appending their wall
    time to the list returned (the spin loop ends when it is not empty), SIGINT and SIGHUP
    only when the process did not start with them ignored."""
    import os
    import signal
    import time
    stop = []
    if os.environ.get('PFTC_DIE_WITH_PARENT') == '1':
        _die_with_parent()
    _dump_on_sigusr1()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):     # a hang-up as SIGTERM
        if sig != signal.SIGTERM and signal.getsignal(sig) == signal.SIG_IGN:
            continue
        signal.signal(sig, lambda *_: stop.append(time.monotonic()))
    return stop


def _build(factories, nodes, prog, argv, check):
    """Build the nodes into `nodes`, in order (check=True: only to check their parameters,
    params.checking), and check that every parameter given to them is one they declare
    (undeclared). None when they are built, else exit status 2, what was refused printed as
    one line."""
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
    unknown = undeclared(nodes, argv)
    if unknown:
        print(f'{prog}: {unknown}', file=sys.stderr)
        return 2
    return None


def _take_loop_priority(prog, nodes):
    """The spinning thread under SCHED_FIFO when PFTC_RT_PRIORITY asks for it (the loop's
    processes in realtime; admire_sim_ros.priority), said in the first node's log. None, or
    exit status 2 with one line for a value that is not a priority."""
    from admire_sim_ros.priority import take_loop_priority
    try:
        priority = take_loop_priority(prog)
    except ValueError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    if priority and nodes:
        import os

        from admire_sim_ros.priority import delivery_threads
        raised = sum(os.sched_getscheduler(t) == os.SCHED_FIFO for t in delivery_threads())
        log = nodes[0].get_logger()
        log.info(f'its executor runs under SCHED_FIFO priority {priority}, Fast DDS\'s '
                 f'{raised} receive thread(s) of the graph\'s messages under '
                 f'{max(1, priority - 1)}')
        if not raised:
            log.warning('no Fast DDS receive thread of the graph\'s messages under SCHED_FIFO '
                        '(a transport or ports of another profile?): messages from other '
                        'processes are handed on at the default policy')
    return None


def _executor():
    """The executor of run's nodes: the EventsExecutor, or with PFTC_EXECUTOR=single the
    SingleThreadedExecutor (see run)."""
    import os
    if os.environ.get('PFTC_EXECUTOR', 'events') == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def _spin(executor, nodes, stop, drain):
    """Spin until a signal (`stop` not empty) or a node that is done. Ended by a signal: the
    nodes not done have their cut_short() called (those that have one), and with `drain` the
    messages already on their way are taken until none has come for 0.5 s (at most 3 s)."""
    import time
    # the hot loop (one event per call): only the nodes that can end are asked
    enders = [n for n in nodes if hasattr(n, 'done')]
    while not stop and not any(n.done for n in enders):
        executor.spin_once(timeout_sec=0.1)
    if not stop:
        return
    for node in enders:          # ended by the signal, not by itself: it may say so
        if not node.done and hasattr(node, 'cut_short'):
            node.cut_short()
    if not drain:
        return

    def received():
        return sum(getattr(n, 'flight_messages', 0) for n in nodes)
    count, quiet_since = received(), time.monotonic()
    while time.monotonic() - quiet_since < 0.5 and time.monotonic() - stop[0] < 3.0:
        executor.spin_once(timeout_sec=0.05)
        if received() != count:
            count, quiet_since = received(), time.monotonic()


#: wall s the teardown (executor, nodes, context) may take once the nodes are closed; then the
#: process ends with its exit status, from a thread of the C library (_exit_later)
TEARDOWN_GRACE = 4.0


def _teardown(nodes, executor, watchdog):
    """Record first (the nodes closed: nothing recorded is lost), then take the nodes off the
    executor before destroying either (destroying a node an executor still holds can spin
    forever), destroy them and shut the context down.

    Bounded: rclpy's destroy_node has been seen to stay in the middleware (rcl_node_fini
    under Node.destroy_when_not_in_use) for more than 10 s with the GIL held, where no Python
    thread - neither a signal handler nor the _Watchdog - can run. So before it starts, a
    timer of the C library is armed (_exit_later) that ends the process with the nodes' exit
    status TEARDOWN_GRACE s later, their files long closed, after faulthandler has written
    every thread's traceback to stderr (the node's log) half a second before. The watchdog
    keeps watching until all of it is done: a respawned actuators node once hung here, after
    its spin loop had ended, deaf to SIGTERM until launch.sh killed it."""
    import faulthandler

    import rclpy
    watchdog.close_nodes()
    sys.stdout.flush()
    sys.stderr.flush()
    disarm = _exit_later(TEARDOWN_GRACE, _exit_status(nodes))
    try:
        faulthandler.dump_traceback_later(TEARDOWN_GRACE - 0.5, file=sys.stderr)
    except (ValueError, OSError, RuntimeError):
        pass                           # stderr without a file descriptor: no dump
    try:
        if executor is not None:
            for node in nodes:
                executor.remove_node(node)
            executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        faulthandler.cancel_dump_traceback_later()
        disarm()
        watchdog.spun()
        watchdog.stop()


def _exit_status(nodes) -> int:
    """A node that ended the process for a reason of its own says so by its exit_status."""
    return max((getattr(n, 'exit_status', 0) for n in nodes), default=0)


#: wall s from a signal to the end of the spin loop and the teardown (drain included, at most
#: 3 s) after which the watchdog takes over; launch.sh waits 10 s before it kills a node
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
            print(f'{self.prog}: not shut down within {STOP_GRACE:g} s of the signal (the '
                  f'executor or the teardown hung): closing the nodes and exiting',
                  file=sys.stderr, flush=True)
            self.close_nodes()
            sys.stdout.flush()
            os._exit(_exit_status(self.nodes))

    def spun(self):
        """The spin loop and the teardown have ended."""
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


def _exit_later(seconds: float, status: int):
    """Arm a one-shot timer of the C library (POSIX timer_create with SIGEV_THREAD) whose
    thread calls _exit(status) after `seconds`: it runs whether or not the main thread holds
    the GIL, which a Python thread's timer does not. Returns the function that disarms it (a
    no-op where the C library lacks such timers). The status travels as the timer's sigval,
    which _exit takes as its int argument (an integer register on the 64-bit Linux ABIs)."""
    import ctypes

    class SigEvent(ctypes.Structure):          # struct sigevent (64 bytes)
        _fields_ = [('value', ctypes.c_void_p), ('signo', ctypes.c_int),
                    ('notify', ctypes.c_int), ('function', ctypes.c_void_p),
                    ('attributes', ctypes.c_void_p), ('pad', ctypes.c_int * 8)]

    class TimeSpec(ctypes.Structure):
        _fields_ = [('sec', ctypes.c_long), ('nsec', ctypes.c_long)]

    class ITimerSpec(ctypes.Structure):
        _fields_ = [('interval', TimeSpec), ('value', TimeSpec)]
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        create, settime, delete = libc.timer_create, libc.timer_settime, libc.timer_delete
        event = SigEvent(value=int(status) & 0xFF, notify=2,     # SIGEV_THREAD
                         function=ctypes.cast(libc._exit, ctypes.c_void_p).value)
    except (OSError, AttributeError):
        return lambda: None
    timer = ctypes.c_void_p()
    if create(1, ctypes.byref(event), ctypes.byref(timer)) != 0:          # CLOCK_MONOTONIC
        return lambda: None
    whole = int(seconds)
    spec = ITimerSpec(value=TimeSpec(whole, int((seconds - whole) * 1e9)))
    if settime(timer, 0, ctypes.byref(spec), None) != 0:
        delete(timer)
        return lambda: None
    return lambda: delete(timer)


def _dump_on_sigusr1():
    """SIGUSR1 writes every thread's Python traceback to stderr (the node's log), from C,
    without the GIL (faulthandler): what a process deaf to SIGTERM is doing. launch.sh sends it
    before it kills a node that did not stop."""
    import faulthandler
    import signal
    try:
        faulthandler.register(signal.SIGUSR1, file=sys.stderr, all_threads=True)
    except (AttributeError, ValueError, OSError, RuntimeError):
        pass                           # no such signal here, or stderr has no file descriptor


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


#: parameters rclpy declares on every node itself
RCLPY_PARAMETERS = frozenset(('use_sim_time', 'start_type_description_service'))


def wildcard_keys(argv) -> set:
    """The parameter names the params files of `argv` (--params-file) set in sections for
    many nodes - a name ending in a wildcard: `/**`, `/*`, `/**/*`, `/uav1/**` - which a node
    need not declare (model_file is the plant's and the controller's, scenario_file not the
    sensors', ...). Read as strings, as rcl reads them (PyYAML's YAML 1.1 would make `on` a
    bool)."""
    import yaml
    keys = set()
    for i, a in enumerate(argv[:-1]):
        if a == '--params-file':
            try:
                with open(argv[i + 1]) as f:
                    data = yaml.load(f, Loader=yaml.BaseLoader) or {}
            except (OSError, yaml.YAMLError):
                continue                  # rclpy.init has said what is wrong with it already
            if not isinstance(data, dict):
                continue
            for name, section in data.items():
                if str(name).rstrip('/').rsplit('/', 1)[-1] not in ('*', '**'):
                    continue
                params = section.get('ros__parameters', {}) if isinstance(section, dict) else {}
                if isinstance(params, dict):
                    keys |= {str(k) for k in params}
    return keys


def undeclared(nodes, argv) -> str:
    """'' or what is wrong: a parameter given to the nodes of this process (a section of a
    params file naming a node, or -p on the command line, which reaches every node of the
    process) that none of those given it declares - a misspelt key would otherwise be
    ignored and the node run on its default without a word. Keys under /** are for every node
    of a graph and may be any node's (params.graph_parameters)."""
    wild = wildcard_keys(argv)
    known = graph_parameters()
    stray = sorted(wild - known - RCLPY_PARAMETERS) if known else []
    if stray:
        return (f'parameter(s) {", ".join(map(repr, stray))} under /** of a params file, for '
                f'every node: no node of the graph declares such a parameter (a misspelling?); '
                f'they declare: {", ".join(sorted(known - RCLPY_PARAMETERS))}')
    wild |= RCLPY_PARAMETERS
    given = {}
    for node in nodes:
        for name in getattr(node, '_parameter_overrides', {}):
            if name not in wild:
                given.setdefault(name, []).append(node)
    bad = sorted(name for name, ns in given.items()
                 if not any(n.has_parameter(name) for n in ns))
    if not bad:
        return ''
    node = given[bad[0]][0]
    known = ', '.join(sorted(p for p in node._parameters if p not in RCLPY_PARAMETERS))
    return (f'parameter(s) {", ".join(map(repr, bad))} given to node '
            f'{node.get_fully_qualified_name()!r}, which declares no such parameter (a '
            f'misspelling?); it declares: {known}')


def _one_line(exc) -> str:
    text = ' '.join(str(exc).split())
    return text[:500] or type(exc).__name__
