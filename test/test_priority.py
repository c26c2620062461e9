"""The loop's real-time priority (admire_sim_ros.priority.take_loop_priority): which thread
takes it, what a bad value and a refusal do; and a node's main, asked for it, running its
executor under it, Fast DDS's receive threads of the graph's messages one below, while the
rest of the middleware's threads stay at the default policy."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from admire_sim_ros import priority
from admire_sim_ros.priority import RT_PRIORITY_VARIABLE, fifo_allowed, is_delivery_thread, take_loop_priority

VENV_BIN = Path(sys.executable).parent



@pytest.mark.parametrize('value', ['100', '-1', 'high', '2.5'])
def test_a_value_that_is_no_priority_is_refused_naming_what_is_accepted(monkeypatch, value):
    monkeypatch.setenv(RT_PRIORITY_VARIABLE, value)
    with pytest.raises(ValueError, match=r'PFTC_RT_PRIORITY must be a SCHED_FIFO priority '
                                         r'1 \.\.\. 99 .*got'):
        take_loop_priority('node')


@pytest.mark.parametrize('value', ['', '0'])
def test_unset_or_zero_leaves_the_default_policy(monkeypatch, value):
    monkeypatch.setenv(RT_PRIORITY_VARIABLE, value)
    called = []
    monkeypatch.setattr(priority.os, 'sched_setscheduler', lambda *a: called.append(a))
    assert take_loop_priority('node') == 0 and called == []


def test_a_refusal_says_so_in_one_line_and_goes_on(monkeypatch, capsys):
    monkeypatch.setenv(RT_PRIORITY_VARIABLE, '20')

    def refuse(*_):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(priority.os, 'sched_setscheduler', refuse)
    assert take_loop_priority('admire-plant') == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('admire-plant: runs at the default scheduling '
                                               'policy: SCHED_FIFO 20 was refused'), err


@pytest.mark.skipif(not fifo_allowed(), reason='this user may not use SCHED_FIFO')
def test_only_the_calling_thread_takes_it():
    """In a thread of its own (a process's other threads, as the middleware's, keep theirs)."""
    code = ('import os, threading; from admire_sim_ros.priority import take_loop_priority\n'
            'before = os.sched_getscheduler(0)\n'
            'got = []\n'
            't = threading.Thread(target=lambda: got.append((take_loop_priority("t"), '
            'os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)))\n'
            't.start(); t.join()\n'
            'print(before, os.sched_getscheduler(0), *got[0])\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=dict(os.environ, PFTC_RT_PRIORITY='20'), timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(os.SCHED_OTHER), str(os.SCHED_OTHER), '20',
                                  str(os.SCHED_FIFO), '20'], out.stdout


@pytest.mark.skipif(not fifo_allowed(), reason='this user may not use SCHED_FIFO')
def test_the_startup_nice_is_taken_back_by_every_thread_with_the_priority():
    """Started at nice 10 with PFTC_STARTUP_NICE=10 (as launch.sh starts the loop's
    processes), a process's threads - those started before it takes the priority too - are
    back at its parent's nice once it has taken it."""
    code = ('import os, threading, time; from admire_sim_ros.priority import take_loop_priority\n'
            'stop = threading.Event(); t = threading.Thread(target=stop.wait); t.start()\n'
            'before = os.getpriority(os.PRIO_PROCESS, t.native_id)\n'
            'take_loop_priority("t")\n'
            'after = sorted({os.getpriority(os.PRIO_PROCESS, int(x)) for x in '
            'os.listdir("/proc/self/task")})\n'
            'stop.set(); t.join(); print(before, *after)\n')
    out = subprocess.run(['nice', '-n', '10', sys.executable, '-c', code], capture_output=True,
                         text=True, timeout=60,
                         env=dict(os.environ, PFTC_RT_PRIORITY='20', PFTC_STARTUP_NICE='10'))
    assert out.returncode == 0, out.stderr
    parent = os.nice(0)
    assert out.stdout.split() == [str(min(19, parent + 10)), str(parent)], out.stdout


def _threads(pid):
    """{thread name: [(policy, priority), ...]} of process `pid`."""
    threads = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            name = (task / 'comm').read_text().strip()
            policy = os.sched_getscheduler(int(task.name))
            prio = os.sched_getparam(int(task.name)).sched_priority
        except OSError:
            continue
        threads.setdefault(name, []).append((policy, prio))
    return threads


@pytest.mark.parametrize('name, domain, delivers', [
    ('dds.shm.7001', 0, True), ('dds.shm.wdog', 0, False),
    ('dds.udp.7411', 0, True), ('dds.udp.7413', 0, True),        # user data, participants 0, 1
    ('dds.udp.7410', 0, False), ('dds.udp.7412', 0, False),      # discovery's unicast ports
    ('dds.udp.7400', 0, False),                                   # discovery's multicast port
    ('dds.udp.65161', 231, True), ('dds.udp.65160', 231, False),
    ('dds.udp.7411', 1, False),                                   # another domain's port
    ('dds.udp.7008', 231, False), ('dds.ev.0', 0, False), ('dds.asyn.0.0', 0, False),
    ('dds.udp.', 0, False), ('dds.udp.x', 0, False)])
def test_the_receive_threads_of_the_graphs_messages_are_told_by_name_and_port(name, domain,
                                                                            delivers):
    """The threads raised with the loop: a shared-memory port's receive thread, and the UDP
    receive thread of a user-data port of the domain (RTPS's well-known ports: 7400 + 250
    domain + 11 + 2 participant id); discovery's ports and the middleware's other threads not."""
    assert is_delivery_thread(name, domain) is delivers


@pytest.mark.skipif(not fifo_allowed(), reason='this user may not use SCHED_FIFO')
def test_a_node_asked_for_it_spins_under_it_its_receive_threads_one_below(tmp_path):
    """admire-sensors run by hand with PFTC_RT_PRIORITY=20 (no flight: it waits for states):
    its main thread under SCHED_FIFO 20, its log says so, Fast DDS's receive threads of the
    graph's messages (with the graph's profile, UDP: dds.udp.<user-data port>) under SCHED_FIFO
    19, its other threads (discovery's dds.udp, dds.ev, dds.asyn) at the default policy; with
    a bad value it exits 2 with one line and starts nothing."""
    domain = int(os.environ['ROS_DOMAIN_ID'])
    env = dict(os.environ, PFTC_RT_PRIORITY='20')
    proc = subprocess.Popen([str(VENV_BIN / 'admire-sensors'), '--ros-args', '-p',
                             'allow_unauthenticated:=true'], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    try:
        t0, threads = time.monotonic(), {}
        while time.monotonic() - t0 < 60 and proc.poll() is None:
            threads = _threads(proc.pid)
            if os.sched_getscheduler(proc.pid) == os.SCHED_FIFO and any(
                    n.startswith('dds.') for n in threads):
                break
            time.sleep(0.1)
        main = (os.sched_getscheduler(proc.pid), os.sched_getparam(proc.pid).sched_priority)
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=30)
    assert main == (os.SCHED_FIFO, 20), (main, out)
    delivering = [n for n in threads if is_delivery_thread(n, domain)]
    receive = {p for n in delivering for p in threads[n]}
    other = {p for n, ps in threads.items() if n.startswith('dds.') and n not in delivering
             for p in ps}
    assert receive == {(os.SCHED_FIFO, 19)} and other == {(os.SCHED_OTHER, 0)}, threads
    # the graph's profile: UDP only, discovery on receive threads of its own
    assert [n for n in delivering if n.startswith('dds.udp.')] == delivering, threads
    assert any(n.startswith('dds.udp.') and n not in delivering for n in threads), threads
    assert 'its executor runs under SCHED_FIFO priority 20' in out, out
    raised = sum(len(threads[n]) for n in delivering)
    assert f"Fast DDS's {raised} receive thread(s) of the graph's messages under 19" in out, out
    bad = subprocess.run([str(VENV_BIN / 'admire-sensors'), '--ros-args', '-p',
                          'allow_unauthenticated:=true'], capture_output=True, text=True,
                         env=dict(env, PFTC_RT_PRIORITY='150'), timeout=60)
    assert bad.returncode == 2, bad.stderr
    assert bad.stderr.strip().splitlines()[-1].startswith(
        'admire-sensors: PFTC_RT_PRIORITY must be a SCHED_FIFO priority'), bad.stderr


def test_the_probe_leaves_the_caller_as_it_is_and_refuses_what_is_no_priority():
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    fifo_allowed()
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert not fifo_allowed(100) and not fifo_allowed(0)
