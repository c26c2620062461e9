"""The priorities of a realtime flight's processes: the loop's first, those with no deadline last.

A realtime loop on two cores flies periods on held stages when another process takes the CPU
from it as a period's answer is due: an operator's fault-inject starting up beside it
(Python's imports, rclpy, discovery: a second or two of CPU), the recorder and the viz bridge
writing (docs/node_graph.md, "The record tells the truth in realtime"). So:

- the loop's processes (plant, actuators, the lanes' sensors and controllers) run the thread
  that spins their executor under SCHED_FIFO at LOOP_RT_PRIORITY: launch.sh --mode realtime
  sets PFTC_RT_PRIORITY for them, and the node's main (ros.graph.runner.run) calls
  take_loop_priority once its nodes are built. With it, and one below it (1 at the least),
  Fast DDS's receive threads of the graph's messages (the UDP user-data port's with the
  graph's profile, config/ros/fastdds.xml; a shared-memory port's otherwise), which hand each
  message from another process to the executor (discovery arrives on receive threads of its
  own, which stay as they are): at the default policy they waited behind the discovery work
  of every process when a respawned lane joined the graph (other lanes' commands late,
  periods on held stages; docs/benchmarks.md, "Lanes", the respawns with the receive threads
  raised and not). Not the rest of the middleware: with whole processes under SCHED_FIFO, a
  3-lane start-up livelocked in Fast DDS's discovery (two controllers' main and
  asynchronous-writer threads each at 93 % of a core for minutes, the graph never started);
- the processes with no deadline run at nice BACKGROUND_NICE: launch.sh starts the listeners
  and the fault injector with `nice -n 10`, and fault-inject and pftc-reference, run as
  programs, call yield_to_the_loop first (stdlib only here, so that it runs before their
  heavier imports).

launch.sh, a bash script, writes both values literally; the tests compare them with these.
"""
import os

#: the loop's real-time priority (SCHED_FIFO, 1 ... 99): above every process at the default
#: policy, below the kernel's threaded interrupt handlers (SCHED_FIFO 50)
LOOP_RT_PRIORITY = 20

#: how much such a process lowers its priority (a nice increment; lowering needs no privilege)
BACKGROUND_NICE = 10


def yield_to_the_loop():
    """Lower this process's priority by BACKGROUND_NICE (os.nice), so that the loop of a flight
    on the same machine gets the CPU first. A system that refuses (OSError) leaves it as it
    is."""
    try:
        os.nice(BACKGROUND_NICE)
    except OSError:
        pass


#: the environment variable that asks a node's main for the loop's real-time priority
RT_PRIORITY_VARIABLE = 'PFTC_RT_PRIORITY'
#: the environment variable that says how much lower than its parent the process was started
#: (launch.sh starts the loop's processes at nice BACKGROUND_NICE, so that a node's start-up -
#: imports, the gains' proof re-checked - beside a flight does not take the CPU from the loop;
#: a respawned lane's start-up at the default priority had the other lanes voted out), taken
#: back for every thread of the process together with the real-time priority
STARTUP_NICE_VARIABLE = 'PFTC_STARTUP_NICE'


def fifo_allowed(priority: int = LOOP_RT_PRIORITY) -> bool:
    """Whether this user may put a thread under SCHED_FIFO at `priority`: tried in a child
    process, so that the caller keeps its own policy (launch.sh asks before it starts the
    loop; the tests, to know what to expect)."""
    import subprocess
    import sys
    code = ('import os, sys; '
            'os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(sys.argv[1])))')
    try:
        return subprocess.run([sys.executable, '-c', code, str(priority)], capture_output=True,
                              timeout=30).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def take_loop_priority(prog: str) -> int:
    """Put the calling thread under SCHED_FIFO at the priority $PFTC_RT_PRIORITY names (the
    threads it starts from then on inherit it; those already running keep theirs), and Fast
    DDS's receive threads of the graph's messages one below it (delivery_threads). Returns the
    priority taken: 0 when the variable is unset, empty or 0, or when the system refuses it
    (a user without CAP_SYS_NICE or an RLIMIT_RTPRIO that high: one line on stderr says so and
    the thread stays at the default policy). A value that is not a priority 0 ... 99 raises
    ValueError, saying what is accepted."""
    text = os.environ.get(RT_PRIORITY_VARIABLE, '').strip()
    if not text:
        return 0
    if not text.isdigit() or not 0 <= int(text) <= 99:
        raise ValueError(f'{RT_PRIORITY_VARIABLE} must be a SCHED_FIFO priority 1 ... 99 (0 or '
                         f'unset: the default policy), got {text!r}')
    priority = int(text)
    if priority == 0:
        return 0
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        _take_back_startup_nice()
        _raise_delivery_threads(max(1, priority - 1))
    except OSError as exc:
        import sys
        print(f'{prog}: runs at the default scheduling policy: SCHED_FIFO {priority} was '
              f'refused ({exc.strerror}; it needs CAP_SYS_NICE or an RLIMIT_RTPRIO of '
              f'{priority}, ulimit -r)', file=sys.stderr)
        return 0
    return priority


def _take_back_startup_nice():
    """Every thread of this process back up by $PFTC_STARTUP_NICE (the middleware's threads
    included: they carry the loop's messages); a thread the system refuses stays as it is."""
    text = os.environ.get(STARTUP_NICE_VARIABLE, '').strip()
    if not text.isdigit() or int(text) == 0:
        return
    for task in os.listdir('/proc/self/task'):
        try:
            tid = int(task)
            os.setpriority(os.PRIO_PROCESS, tid,
                           max(-20, os.getpriority(os.PRIO_PROCESS, tid) - int(text)))
        except (OSError, ValueError):
            pass


#: the name prefixes of Fast DDS's receive threads: 'dds.shm.<port>' for a shared-memory port
#: ('dds.shm.wdog', the ports' watchdog, is none), 'dds.udp.<port>' for a UDP port
SHM_THREAD_PREFIX, UDP_THREAD_PREFIX = 'dds.shm.', 'dds.udp.'


def is_delivery_thread(name: str, domain: int) -> bool:
    """Whether the Fast DDS thread `name` hands the graph's messages from other processes to
    the executor: a shared-memory port's receive thread, or the receive thread of a UDP port
    that carries user data in ROS domain `domain` - by RTPS's well-known ports, which Fast DDS
    keeps by default, 7400 + 250 domain + 11 + 2 participant id (discovery's are 7400 + 250
    domain, and + 10 + 2 participant id; those threads stay as they are)."""
    if name.startswith(SHM_THREAD_PREFIX):
        return name != SHM_THREAD_PREFIX + 'wdog'
    port = name[len(UDP_THREAD_PREFIX):]
    if not name.startswith(UDP_THREAD_PREFIX) or not port.isdigit():
        return False
    offset = int(port) - 7400 - 250 * domain
    return 11 <= offset < 250 and offset % 2 == 1


def delivery_threads() -> list[int]:
    """The thread ids of this process's Fast DDS receive threads of the graph's messages
    (is_delivery_thread, in this process's ROS_DOMAIN_ID)."""
    try:
        domain = int(os.environ.get('ROS_DOMAIN_ID', '') or 0)
    except ValueError:
        domain = 0
    out = []
    for task in os.listdir('/proc/self/task'):
        try:
            with open(f'/proc/self/task/{task}/comm') as f:
                name = f.read().strip()
        except OSError:
            continue
        if is_delivery_thread(name, domain):
            out.append(int(task))
    return out


def _raise_delivery_threads(priority: int):
    """The receive threads of the graph's messages under SCHED_FIFO at `priority` (one below
    the loop's; the module docstring says why); the other middleware threads (discovery's
    receive threads, events, the asynchronous writer) stay as they are. A thread the system
    refuses stays as it is."""
    for tid in delivery_threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except OSError:
            pass
