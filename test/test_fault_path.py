"""Issue 11, the fault path: each refusal found on main, as a test.

Out-of-range but well-formed times, fault lists that would kill the actuators, the scenario's
faults owned by the injector, atomic clearing, a second injector, bursts and bounded audit
lines, the conflict check's cost with 1,000 faults held, and the injector's clock in realtime
mode."""
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

VENV_BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]
SCENARIO1 = str(ROOT / 'config' / 'scenarios' / 'scenario1.yaml')


def _p(**kw):
    """Parameters of a node: unauthenticated (fault requests and lists unsigned, flight
    messages untagged) unless a key file is given; authentication: test_fault_auth.py and
    test_flight_auth.py."""
    if 'key_file' not in kw:
        kw.setdefault('allow_unauthenticated', True)
    return [Parameter(k, value=v) for k, v in kw.items()]


def _injector(ctx, tmp_path=None, namespace=None, **params):
    from fault_injector_ros.ros.injector_node import InjectorNode
    base = {'use_sim_time': True, 'claim_wait': 0.0, 'publish_gap': 0.0,
            'allow_unauthenticated': True}      # authentication: test_fault_auth.py
    if tmp_path is not None:
        base['audit_file'] = str(tmp_path / 'audit.log')
    base.update(params)
    return InjectorNode(context=ctx, namespace=namespace, parameter_overrides=_p(**base))


def _inject(node, **fields):
    from pftc_interfaces.srv import InjectFault
    fields.setdefault('duration', math.inf)
    return node.on_inject(InjectFault.Request(**fields), InjectFault.Response())


def _clear(node, **fields):
    from pftc_interfaces.srv import ClearFaults
    return node.on_clear(ClearFaults.Request(**fields), ClearFaults.Response())


def _published(node):
    """Capture what the injector publishes on fault_commands."""
    sent = []
    real = node.pub.publish

    def publish(msg):
        sent.append([(i, a, t, s, e, v) for i, a, t, s, e, v in zip(
            msg.ids, msg.actuators, msg.types, msg.start, msg.end, msg.values)])
        real(msg)
    node.pub.publish = publish
    return sent


def _fault_list(entries):
    """A FaultList of (id, actuator, type, start, end, value) entries."""
    from pftc_interfaces.msg import FaultList
    msg = FaultList()
    for i, a, t, s, e, v in entries:
        msg.ids.append(i)
        msg.actuators.append(a)
        msg.types.append(t)
        msg.start.append(s)
        msg.end.append(e)
        msg.values.append(v)
    return msg


# --- times and durations the schedule cannot represent ------------------------------------

@pytest.mark.parametrize('fields, field', [
    ({'start_now': False, 'start_time': 1e308}, 'start_time'),
    ({'start_now': True, 'duration': 1.7e308}, 'duration'),
    ({'start_now': False, 'start_time': 2e6}, 'start_time'),
    ({'start_now': True, 'duration': 1e7}, 'duration'),
])
def test_far_times_and_huge_durations_are_refused_naming_field_and_range(ctx, fields, field):
    node = _injector(ctx)
    sent = _published(node)
    r = _inject(node, actuators=['rc'], type='outage', **fields)
    assert not r.success and not r.fault_ids
    assert r.message.startswith(f'{field}:'), r.message
    assert '1e+06] s' in r.message, r.message           # the accepted range is stated
    assert sent == []
    node.destroy_node()


def test_actuators_survive_any_fault_list_and_keep_the_last_good_one(ctx):
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    node = ActuatorsNode(context=ctx, parameter_overrides=_p(scenario_file=SCENARIO1,
                                                             allow_unauthenticated=True))
    good = [(1, 0, 'outage', 2.0, math.inf, 0.0)]
    node.on_fault_list(_fault_list(good))
    held = list(node.schedule.faults[0])
    assert [(f.actuator, f.type, f.start) for f in held] == [(0, 'outage', 2.0)]
    bad_lists = [
        [(1, 0, 'outage', 1e308, math.inf, 0.0)],                  # OverflowError on main
        [(1, 0, 'outage', 0.0, 1.7e308, 0.0)],
        [(1, 0, 'outage', float('nan'), math.inf, 0.0)],
        [(1, 0, 'outage', 3.0, 1.0, 0.0)],                          # ends before it starts
        [(1, 9, 'outage', 1.0, math.inf, 0.0)],                     # no actuator 9
        [(1, 0, 'melt', 1.0, math.inf, 0.0)],
        [(1, 0, 'loss_of_effectiveness', 1.0, math.inf, -1.0)],     # reversed controls
        [(1, 0, 'hardover', 1.0, math.inf, 2.0)],                   # beyond the limit
        [(1, 0, 'outage', 1.0, math.inf, 0.5)],                     # an outage takes no value
        [(1, 0, 'outage', 1.0, math.inf, 0.0), (1, 1, 'outage', 1.0, math.inf, 0.0)],  # ids twice
        [(1, 0, 'outage', 1.0, math.inf, 0.0), (2, 0, 'stuck', 2.0, 3.0, 0.0)],    # overlap
    ]
    for entries in bad_lists:
        node.on_fault_list(_fault_list(entries))                    # must not raise
        assert list(node.schedule.faults[0]) == held, entries
    lengths = _fault_list(good)
    lengths.types.append('stuck')                                   # arrays of unequal length
    node.on_fault_list(lengths)
    assert list(node.schedule.faults[0]) == held
    assert node.refused_lists == len(bad_lists) + 1
    node.destroy_node()


# --- one owner: the injector holds the scenario's faults ----------------------------------

def test_actuators_apply_only_the_injectors_list_and_start_only_once_they_have_it(ctx):
    """Given Scenario 1 (elevon outage at 10 s), the actuators apply nothing of their own: an
    empty list from the injector means no fault at all."""
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    node = ActuatorsNode(context=ctx, parameter_overrides=_p(scenario_file=SCENARIO1,
                                                             allow_unauthenticated=True))
    assert list(node.schedule.faults[0]) == []
    assert not node.have_fault_list
    node.on_fault_list(_fault_list([]))
    assert node.have_fault_list and list(node.schedule.faults[0]) == []
    node.destroy_node()


def test_injector_holds_the_scenarios_faults_and_refuses_a_request_that_would_undo_one(ctx):
    node = _injector(ctx, scenario_file=SCENARIO1)
    sent = _published(node)
    held = node.registry.faults
    assert sorted((f.actuator_name, f.type, f.start, f.end) for f in held.values()) == [
        (n, 'outage', 10.0, math.inf) for n in ('LIE', 'LOE', 'RIE', 'ROE')]
    r = _inject(node, actuators=['elevons'], type='loss_of_effectiveness', value=0.5,
                start_time=12.0, duration=3.0)
    assert not r.success and r.message.startswith('actuators:'), r.message
    assert 'scenario' in r.message and 'ROE' in r.message, r.message
    assert sent == []
    # before the outage it composes (no overlap); the scenario's own faults cannot be cleared
    r = _inject(node, actuators=['elevons'], type='loss_of_effectiveness', value=0.5,
                start_time=5.0, duration=3.0)
    assert r.success, r.message
    assert len(sent) == 1 and len(sent[0]) == 8
    r = _clear(node, fault_ids=[1])
    assert not r.success and 'scenario' in r.message and len(sent) == 1
    node.destroy_node()


def test_a_restarted_injector_continues_its_book(ctx, tmp_path):
    """Killed and started again with the same book_file, the injector holds what it held - the
    scenario's faults and the injected ones, under their ids - publishes that list, and gives
    the next id on; without the book it would publish the scenario's faults alone and undo the
    injected ones. A book that is not this run's, or broken, is refused naming the file."""
    from admire_sim_ros.ros.graph.params import ParameterError
    book = tmp_path / 'fault_book.json'
    first = _injector(ctx, scenario_file=SCENARIO1, book_file=str(book))
    r = _inject(first, actuators=['canards'], type='loss_of_effectiveness', value=0.5,
                start_time=3.0, duration=2.0)
    assert r.success and list(r.fault_ids) == [5, 6], r.message
    assert _clear(first, fault_ids=[5]).success
    held = dict(first.registry.faults)
    assert sorted(held) == [1, 2, 3, 4, 6]
    first.destroy_node()                            # as a kill: nothing more is written

    again = _injector(ctx, scenario_file=SCENARIO1, book_file=str(book))
    sent = _published(again)
    assert again.continued and again.registry.faults == held
    assert again.registry.scheduled == {1, 2, 3, 4}
    r = _inject(again, actuators=['rc'], type='outage', start_time=1.0, duration=1.0)
    assert r.success and list(r.fault_ids) == [7]
    assert [e[0] for e in sent[-1]] == [1, 2, 3, 4, 6, 7]
    assert not _clear(again, fault_ids=[1]).success           # still the scenario's
    again.destroy_node()

    good = book.read_text()
    with pytest.raises(ParameterError, match='another run'):   # another scenario's book
        _injector(ctx, book_file=str(book))
    book.write_text(good.replace('"start": [', '"start": [-5.0, '))
    with pytest.raises(ParameterError, match=r'fault_book.json: .*(lengths|ids)'):
        _injector(ctx, scenario_file=SCENARIO1, book_file=str(book))
    book.write_text('{"format": "pftc-fault-book/1", "ids": [1]')
    with pytest.raises(ParameterError, match='not a readable fault book'):
        _injector(ctx, scenario_file=SCENARIO1, book_file=str(book))
    import re
    assert re.search(r'"next_id": \d+', good)
    book.write_text(re.sub(r'"next_id": \d+', '"next_id": Infinity', good))
    with pytest.raises(ParameterError, match='malformed|next_id'):
        _injector(ctx, scenario_file=SCENARIO1, book_file=str(book))
    book.write_text(good)                            # another namespace's injector: refused
    with pytest.raises(ParameterError, match="'/fault_commands', not this one's "
                                             "'/uav2/fault_commands'"):
        _injector(ctx, scenario_file=SCENARIO1, book_file=str(book), namespace='uav2')
    book.unlink()                                   # a new run: from the scenario
    fresh = _injector(ctx, scenario_file=SCENARIO1, book_file=str(book))
    assert not fresh.continued and sorted(fresh.registry.faults) == [1, 2, 3, 4]
    assert json.loads(book.read_text())['ids'] == [1, 2, 3, 4]
    fresh.destroy_node()


def test_a_book_written_under_the_runs_key_is_refused_when_altered_or_under_another(
        ctx, tmp_path):
    """With the run's key the book is signed: the restarted injector continues it; one whose
    faults were edited (an outage turned into a hardover) or that was signed with another key
    is refused, naming the tag."""
    from admire_sim_ros.fault_auth import write_key
    from admire_sim_ros.ros.graph.params import ParameterError
    key, other = tmp_path / 'fault.key', tmp_path / 'other.key'
    write_key(str(key))
    write_key(str(other))
    book = tmp_path / 'fault_book.json'
    params = dict(scenario_file=SCENARIO1, book_file=str(book), key_file=str(key),
                  allow_unauthenticated=False)
    first = _injector(ctx, **params)
    first.destroy_node()
    assert len(json.loads(book.read_text())['tag']) == 64
    again = _injector(ctx, **params)
    assert again.continued and sorted(again.registry.faults) == [1, 2, 3, 4]
    again.destroy_node()
    good = book.read_text()
    book.write_text(good.replace('"outage"', '"hardover"', 1))
    with pytest.raises(ParameterError, match='tag: wrong tag'):
        _injector(ctx, **params)
    book.write_text(good)
    with pytest.raises(ParameterError, match='tag: wrong tag'):
        _injector(ctx, **dict(params, key_file=str(other)))


# --- clearing ----------------------------------------------------------------------------

def test_clear_is_atomic_and_all_must_be_explicit(ctx):
    node = _injector(ctx)
    sent = _published(node)
    assert _inject(node, actuators=['rc'], type='outage', start_time=5.0).success
    assert _inject(node, actuators=['lc'], type='stuck', start_time=5.0).success
    n = len(sent)
    for ids in ([1, 1], [1, 99], [99]):
        r = _clear(node, fault_ids=ids)
        assert not r.success and r.message.startswith('fault_ids:'), r.message
        assert sorted(node.registry.faults) == [1, 2] and len(sent) == n      # untouched
    r = _clear(node, fault_ids=[])
    assert not r.success and 'all' in r.message and sorted(node.registry.faults) == [1, 2]
    r = _clear(node, fault_ids=[1])
    assert r.success and r.cleared == 1 and len(sent) == n + 1 and [e[0] for e in sent[-1]] == [2]
    r = _clear(node, fault_ids=[2], all=True)
    assert not r.success                                 # ids and all: ambiguous
    r = _clear(node, all=True)
    assert r.success and r.cleared == 1 and sent[-1] == []
    node.destroy_node()


def _cli(*args, timeout=20):
    return subprocess.run([str(VENV_BIN / 'fault-inject'), *args, '--timeout', '0.5'],
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize('args, code, said', [
    (['--clear', '-1'], 2, "--clear: '-1' is not a fault id"),
    (['--clear'], 2, '--clear'),
    (['--clear', '3', 'x'], 2, "--clear: 'x' is not a fault id"),
    (['--clear', 'all', '3'], 2, "--clear: 'all' alone, or fault ids; got all 3"),
    (['rc', 'outage', '--at', '1e308'], 1, '--at: 1e+308 s is beyond the schedule'),
    (['rc', 'outage', '--now', '--duration', '1.7e308'], 1, '--duration: 1.7e+308 s'),
    (['rc', 'outage', '--now', '--duration', '0'], 1, '--duration:'),
    (['rc', 'loss_of_effectiveness', '--value', '-1', '--now'], 1, '--value:'),
    (['rc', 'loss_of_effectiveness', '--value', '-1e0', '--now'], 1, '--value:'),   # a number
    (['rc', 'hardover', '--value-deg', '-1e3', '--now'], 1, '--value:'),
    (['rudder', 'outage', '--now'], 1, "actuators: unknown actuator 'rudder'"),
    (['rc', 'outage', '--now', '--ns', 'bad ns'], 2, '--ns: Invalid namespace'),
])
def test_cli_refuses_bad_input_before_sending_with_a_clear_message(args, code, said):
    out = _cli(*args)
    assert out.returncode == code, (out.stdout, out.stderr)
    assert 'Traceback' not in out.stderr
    assert said in out.stdout + out.stderr, (out.stdout, out.stderr)
    if code == 1:
        assert 'not sent' in out.stdout + out.stderr


# --- bursts, bounded audit lines, the conflict check's cost --------------------------------

def test_a_burst_of_a_thousand_requests_is_answered_and_audited_one_bounded_line_each(
        ctx, tmp_path):
    from pftc_interfaces.srv import InjectFault
    node = _injector(ctx, tmp_path)
    client_node = rclpy.create_node('burst', context=ctx)
    client = client_node.create_client(InjectFault, 'inject_fault')
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(client_node)
    t0 = time.monotonic()
    while not client.service_is_ready() and time.monotonic() - t0 < 10:
        ex.spin_once(timeout_sec=0.01)
    assert client.service_is_ready()
    names = ['rc', 'lc', 'roe', 'rie', 'lie', 'loe']
    futures = []
    for i in range(1000):
        if i % 10 == 9:        # a malformed one now and then, one of them huge
            req = InjectFault.Request(actuators=['x' * (1_000_000 if i == 9 else 40)],
                                      type='outage', start_time=1.0, duration=1.0)
        else:                  # on each surface a fault per 0.1 s slot: no overlaps
            req = InjectFault.Request(actuators=[names[i % 6]], type='outage',
                                      start_time=1.0 + 0.1 * (i // 6), duration=0.05)
        futures.append(client.call_async(req))
    t0 = time.monotonic()
    while not all(f.done() for f in futures) and time.monotonic() - t0 < 60:
        ex.spin_once(timeout_sec=0.01)
    answered = [f.result() for f in futures if f.done()]
    assert len(answered) == 1000
    accepted = sum(r.success for r in answered)
    assert accepted == 900 and all(r.message for r in answered)
    assert all(r.message.startswith('actuators:') for r in answered if not r.success)
    lines = (tmp_path / 'audit.log').read_text().splitlines()
    assert len(lines) == 1000
    assert max(len(line) for line in lines) <= 2000
    records = [json.loads(line) for line in lines]
    assert sum(r['outcome'] == 'accepted' for r in records) == 900
    assert records[9]['outcome'] == 'refused' and records[9]['op'] == 'inject'
    for n in (node, client_node):
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


def test_a_burst_is_published_as_one_list_per_gap_and_the_last_list_holds_everything(
        ctx, monkeypatch):
    # the injector's wall clock is the test's: a loaded machine cannot stretch the burst past
    # the gap (4 requests once took 97 ms in CI against a 50 ms gap)
    from types import SimpleNamespace

    from fault_injector_ros.ros import injector_node
    wall = [1000.0]
    monkeypatch.setattr(injector_node, 'time',
                        SimpleNamespace(monotonic=lambda: wall[0], time_ns=time.time_ns))
    node = _injector(ctx, publish_gap=0.05)
    sent = _published(node)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    wall[0] += 0.06                                         # the start-up list's gap passes
    for i, name in enumerate(['rc', 'lc', 'roe', 'rie']):
        assert _inject(node, actuators=[name], type='outage', start_time=5.0 + i).success
    assert len(sent) == 1 and len(sent[0]) == 1             # the first at once, then deferred
    for _ in range(10):                                     # the publish timer runs, but the
        ex.spin_once(timeout_sec=0.01)                      # gap has not passed
    assert len(sent) == 1
    wall[0] += 0.06
    t0 = time.monotonic()
    while len(sent) < 2 and time.monotonic() - t0 < 5:
        ex.spin_once(timeout_sec=0.01)
    assert len(sent) == 2 and [e[0] for e in sent[1]] == [1, 2, 3, 4]
    wall[0] += 1.0
    for _ in range(10):
        ex.spin_once(timeout_sec=0.02)
    assert len(sent) == 2                                   # nothing more to say
    ex.remove_node(node)
    node.destroy_node()
    ex.shutdown()


class _CountingBook(dict):
    """The registry's book of faults, counting how many held faults a request looks at."""
    looked = 0

    def __getitem__(self, key):
        _CountingBook.looked += 1
        return super().__getitem__(key)

    def __iter__(self):
        _CountingBook.looked += len(self)
        return super().__iter__()

    def values(self):
        _CountingBook.looked += len(self)
        return super().values()

    def items(self):
        _CountingBook.looked += len(self)
        return super().items()


def test_conflict_check_looks_at_one_candidate_with_1000_held_and_prunes_ended_faults():
    """The conflict check is a bisection per actuator, not a scan of the book: with 1,000 faults
    held a request looks at a handful of them (a scan would look at all 1,000). Its speed is
    bench/injector_bench.py's (13 us median measured): wall time on this shared machine is no
    test (a p99 < 1 ms assertion failed a clean-clone CI run at 2.4 ms)."""
    from fault_injector_ros.registry import FaultRegistry
    reg = FaultRegistry(math.radians(25))
    names = ['rc', 'lc', 'roe', 'rie', 'lie', 'loe']
    for i in range(1000):
        r = reg.inject([names[i % 6]], 'outage', 0.0, False, 10.0 + i // 6, 0.5, now=0.0)
        assert r[0], r[1]
    assert len(reg.faults) == 1000
    reg.faults = _CountingBook(reg.faults)
    looked = []
    for j in range(300):                  # half conflict, half fit between two held ones
        start = 10.0 + (j % 150) + (0.2 if j % 2 else 0.6)
        _CountingBook.looked = 0
        r = reg.inject([names[j % 6]], 'stuck', 0.0, False, start, 0.3, now=0.0)
        looked.append(_CountingBook.looked)
        assert r[0] == bool(j % 2 == 0), (j, r[1])
        if r[0]:
            reg.clear(list(r[2]), now=0.0)
    assert max(looked) <= 5, max(looked)
    # an hour later every fault has ended: the next request prunes them
    r = reg.inject(['rc'], 'outage', 0.0, True, 0.0, math.inf, now=3600.0)
    assert r[0] and len(reg.faults) == 1


# --- a second injector in the namespace ----------------------------------------------------

def test_a_second_injector_refuses_to_start_and_the_first_keeps_its_faults(tmp_path):
    """Two processes: the first injector holds a fault; a second started in the same
    namespace exits with an error and the latched list still holds the fault."""
    from rclpy.context import Context
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from pftc_interfaces.msg import FaultList
    from pftc_interfaces.srv import InjectFault
    env = dict(os.environ)
    env['ROS_LOG_DIR'] = str(tmp_path / 'log')
    args = ['--ros-args', '-r', '__ns:=/two', '-p', 'allow_unauthenticated:=true']
    first = subprocess.Popen([str(VENV_BIN / 'fault-injector'), *args, '-p', 'claim_wait:=0.5'],
                             env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
    second = None
    try:
        node = rclpy.create_node('watch', namespace='two', context=ctx)
        lists = []
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(FaultList, 'fault_commands', lambda m: lists.append(list(m.ids)),
                                 latched)
        client = node.create_client(InjectFault, 'inject_fault')
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        assert client.wait_for_service(timeout_sec=20)
        fut = client.call_async(InjectFault.Request(actuators=['rc'], type='outage',
                                                    start_now=True, duration=math.inf))
        t0 = time.monotonic()
        while not (fut.done() and lists and lists[-1] == [1]) and time.monotonic() - t0 < 10:
            ex.spin_once(timeout_sec=0.05)
        assert fut.result().success and lists[-1] == [1]
        second = subprocess.Popen([str(VENV_BIN / 'fault-injector'), *args], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        t0 = time.monotonic()
        while second.poll() is None and time.monotonic() - t0 < 15:
            ex.spin_once(timeout_sec=0.05)
        said = second.communicate(timeout=5)[0]
        assert second.returncode == 3, said
        assert 'another fault injector' in said, said
        assert f'this one is in ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}' in said, said
        for _ in range(20):
            ex.spin_once(timeout_sec=0.02)
        assert lists[-1] == [1]                     # nothing wiped
        assert first.poll() is None                 # and the first still serves
        fut = client.call_async(InjectFault.Request(actuators=['lc'], type='outage',
                                                    start_now=True, duration=math.inf))
        t0 = time.monotonic()
        while not fut.done() and time.monotonic() - t0 < 10:
            ex.spin_once(timeout_sec=0.05)
        assert fut.result().success and list(fut.result().fault_ids) == [2]
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
    finally:
        for p in (first, second):
            if p is not None and p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
        rclpy.shutdown(context=ctx)


def test_injectors_in_two_namespaces_both_serve_and_a_second_in_one_refuses(ctx):
    """One process (immediate discovery): /uav1 and /uav2 each get an injector; a second one
    in /uav1 ends itself with status 3 and publishes nothing."""
    nodes = [_injector(ctx, namespace=ns, claim_wait=0.3) for ns in ('uav1', 'uav2')]
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)
    t0 = time.monotonic()
    while not all(n.serving for n in nodes) and time.monotonic() - t0 < 10:
        ex.spin_once(timeout_sec=0.02)
    assert all(n.serving for n in nodes)
    third = _injector(ctx, namespace='uav1', claim_wait=0.3)
    sent = _published(third)
    ex.add_node(third)
    t0 = time.monotonic()
    while not third.done and time.monotonic() - t0 < 10:
        ex.spin_once(timeout_sec=0.02)
    assert third.done and third.exit_status == 3 and not third.serving and sent == []
    assert all(n.serving and not n.done for n in nodes)
    for n in nodes + [third]:
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


def test_a_foreign_list_is_answered_by_the_injector_publishing_its_own_again(ctx):
    """Someone publishes an empty list on fault_commands while the injector serves: it says
    so (log, /diagnostics at ERROR) and publishes its own list again, so the actuators'
    latest list is the injector's."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from pftc_interfaces.msg import FaultList
    node = _injector(ctx, namespace='uav9', scenario_file=SCENARIO1)
    sent = _published(node)
    rogue = rclpy.create_node('rogue', namespace='uav9', context=ctx)
    pub = rogue.create_publisher(FaultList, 'fault_commands', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    pub.publish(FaultList())
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    t0 = time.monotonic()
    while not sent and time.monotonic() - t0 < 5:
        ex.spin_once(timeout_sec=0.02)
    assert node.rival_reported and len(sent) == 1 and len(sent[0]) == 4   # the scenario's
    rogue.destroy_node()
    t0 = time.monotonic()
    while node.rival_reported and time.monotonic() - t0 < 5:
        ex.spin_once(timeout_sec=0.02)
    assert not node.rival_reported and len(sent) == 2
    ex.remove_node(node)
    node.destroy_node()
    ex.shutdown()


# --- realtime mode: the injector's clock is its aircraft's -------------------------------

def test_realtime_mode_injector_clock_follows_the_aircraft_and_now_faults_act(ctx, config_dir,
                                                                               tmp_path):
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    from admire_sim_ros.ros.plant_node import PlantNode
    from admire_sim_ros.ros.sensors_node import SensorsNode
    from pftc_ros.ros.controller_node import ControllerNode
    from pftc_ros.ros.recorder_node import RecorderNode
    model = str(config_dir / 'admire' / 'admire_linear.json')
    kw = {'context': ctx, 'namespace': 'rtf'}
    # every node on sim time (config/ros/graph.yaml has it off; a user may turn it on): in
    # realtime mode no /clock comes, and no node may depend on it
    sim = {'use_sim_time': True}
    nodes = {
        'recorder': RecorderNode(**kw, parameter_overrides=_p(
            record_file=str(tmp_path / 'r.npz'), scenario_file=SCENARIO1, **sim)),
        'controller': ControllerNode(**kw, parameter_overrides=_p(
            gains_file=str(config_dir / 'gains' / 'pftc_theorem1.json'), model_file=model,
            scenario_file=SCENARIO1, **sim)),
        'sensors': SensorsNode(**kw, parameter_overrides=_p(**sim)),
        'actuators': ActuatorsNode(**kw, parameter_overrides=_p(scenario_file=SCENARIO1,
                                                                allow_unauthenticated=True, **sim)),
        'injector': _injector(ctx, namespace='rtf'),
        'plant': PlantNode(**kw, parameter_overrides=_p(model_file=model, duration=2.5,
                                                        linger=0.0, mode='realtime')),
    }
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes.values():
        ex.add_node(n)
    plant, injector = nodes['plant'], nodes['injector']
    t0 = time.monotonic()
    while plant.k < 100 and time.monotonic() - t0 < 20:
        ex.spin_once(timeout_sec=0.01)
    assert plant.k >= 100
    assert abs(injector.now() - plant.k * 0.01) <= 0.05, (injector.now(), plant.k)
    r = _inject(injector, actuators=['rc'], type='outage', start_now=True, duration=0.5)
    assert r.success, r.message
    k_inject = plant.k
    r = _inject(injector, actuators=['lc'], type='outage', start_time=0.5, duration=5.0)
    assert not r.success and 'past' in r.message           # 0.5 s is behind the aircraft
    while not plant.done and time.monotonic() - t0 < 20:
        ex.spin_once(timeout_sec=0.01)
    for _ in range(20):
        ex.spin_once(timeout_sec=0.01)
    rec = nodes['recorder'].arrays()
    eff = rec['effectiveness'][:, 0]
    off = np.flatnonzero(eff == 0.0)
    assert off.size >= 45, off                    # about 0.5 s of outage...
    assert k_inject - 5 <= off[0] <= k_inject + 10, (off[0], k_inject)    # ...from the request
    assert np.all(np.diff(off) == 1) and eff[off[-1] + 1] == 1.0     # one block, then restored
    for n in nodes.values():
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


# --- the one codec ---------------------------------------------------------------------------

def test_fault_list_round_trip_is_exact_and_validates_whatever_the_book_holds():
    """Whatever the injector's book can hold, the actuators' decoder takes back unchanged:
    random valid faults, touching end to start, at the edges of the accepted range."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from admire_sim_ros.actuators import MAX_FAULT_TIME, MIN_FAULT_DURATION
    from admire_sim_ros.ros.graph.messages import fault_list_msg, faults_from_fault_list
    from fault_injector_ros.registry import FaultRegistry
    lim = math.radians(25)
    times = st.one_of(st.floats(0, MAX_FAULT_TIME), st.sampled_from([0.0, MAX_FAULT_TIME, 0.1]))
    durations = st.one_of(st.floats(MIN_FAULT_DURATION, MAX_FAULT_TIME),
                          st.sampled_from([MIN_FAULT_DURATION, MAX_FAULT_TIME, math.inf, 0.2]))
    fault = st.tuples(st.sampled_from(['rc', 'lc', 'roe', 'rie', 'lie', 'loe', 'all']),
                      st.sampled_from(['outage', 'loss_of_effectiveness', 'stuck', 'hardover']),
                      times, durations, st.floats(0, 0.99), st.booleans())

    @settings(max_examples=300, deadline=None, database=None)
    @given(st.lists(fault, max_size=12))
    def round_trip(specs):
        reg = FaultRegistry(lim)
        last_end = {}
        for name, type, start, duration, value, touch in specs:
            if touch and name in last_end and last_end[name] <= MAX_FAULT_TIME:
                start = last_end[name]               # starts exactly where the last one ended
            v = value if type == 'loss_of_effectiveness' else value * lim if type == 'hardover' \
                else 0.0
            r = reg.inject([name], type, v, False, start, duration, now=0.0)
            if r.ok:
                last_end[name] = reg.faults[r.ids[-1]].end
        back = faults_from_fault_list(fault_list_msg(reg.faults, 0.0), lim)

        def key(faults):      # what the schedule acts on (duration is end - start, rounded)
            return {i: (f.actuator, f.type, f.start, f.end, f.value) for i, f in faults.items()}
        assert key(back) == key(reg.faults)
    round_trip()


def test_field_sizes_are_bounded(ctx, tmp_path):
    node = _injector(ctx, tmp_path)
    r = _clear(node, fault_ids=list(range(1, 5001)))
    assert not r.success and 'at most 2000' in r.message
    r = _inject(node, actuators=['rc'] * 100, type='outage', start_now=True)
    assert not r.success and 'at most 16 names' in r.message
    r = _inject(node, actuators=['rc'], type='o' * 100_000, start_now=True)
    assert not r.success and r.message.startswith('type:') and len(r.message) < 300
    lines = (tmp_path / 'audit.log').read_text().splitlines()
    assert len(lines) == 3 and max(map(len, lines)) <= 2000
    assert '(100000 chars)' in lines[2] and '(5000 items)' in lines[0]
    node.destroy_node()
