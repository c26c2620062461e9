"""Issue 11, who may inject: the run's key, tagged requests and fault lists.

Requests without a tag, with a wrong tag, replayed or with a counter far ahead are refused
and audited; a tagged one is accepted and reaches the actuators in a tagged list; a forged
list on fault_commands changes nothing there (logged, /diagnostics ERROR); with
injection_enabled false even a tagged request is refused; a key file others may read, or none,
is refused; launch.sh makes the 0600 key and fault-inject finds it."""
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from admire_sim_ros.fault_auth import KeyFileError, load_key, sign_request, tag, write_key

VENV_BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]
SCENARIO1 = str(ROOT / 'config' / 'scenarios' / 'scenario1.yaml')


def _p(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


@pytest.fixture
def key_file(tmp_path):
    path = tmp_path / 'fault.key'
    write_key(path)
    return path


def _injector(ctx, key_file, tmp_path, **params):
    from fault_injector_ros.ros.injector_node import InjectorNode
    base = {'claim_wait': 0.0, 'publish_gap': 0.0, 'key_file': str(key_file),
            'audit_file': str(tmp_path / 'audit.log')}
    base.update(params)
    return InjectorNode(context=ctx, parameter_overrides=_p(**base))


def _actuators(ctx, key_file):
    from admire_sim_ros.ros.actuators_node import ActuatorsNode
    node = ActuatorsNode(context=ctx, parameter_overrides=_p(
        scenario_file=SCENARIO1, key_file=str(key_file), wait_for_fault_list=False))
    node.peers_positions = node.peers_stages = lambda: True
    return node


def _request(**fields):
    from pftc_interfaces.srv import InjectFault
    base = dict(actuators=['rc'], type='outage', start_time=5.0, duration=math.inf)
    base.update(fields)
    return InjectFault.Request(**base)


def _send(node, request):
    from pftc_interfaces.srv import ClearFaults, InjectFault
    if hasattr(request, 'fault_ids'):
        return node.on_clear(request, ClearFaults.Response())
    return node.on_inject(request, InjectFault.Response())


def _audit(tmp_path):
    return [json.loads(line) for line in (tmp_path / 'audit.log').read_text().splitlines()]


def test_untagged_wrong_key_replayed_and_far_ahead_requests_are_refused_and_audited(
        ctx, key_file, tmp_path):
    from pftc_interfaces.srv import ClearFaults
    key = load_key(key_file)
    node = _injector(ctx, key_file, tmp_path)
    name = node.resolve_service_name('inject_fault')
    r = _send(node, _request())                                   # untagged
    assert not r.success and r.message.startswith('tag: untagged'), r.message
    other = bytes(32)
    r = _send(node, sign_request(other, name, _request()))        # another key
    assert not r.success and 'wrong tag' in r.message, r.message
    signed = sign_request(key, name, _request())
    altered = _request(type='stuck', counter=signed.counter, tag=signed.tag)   # tag of another
    r = _send(node, altered)
    assert not r.success and 'wrong tag' in r.message
    r = _send(node, sign_request(key, '/uav2/inject_fault', _request()))   # for another aircraft
    assert not r.success and 'wrong tag' in r.message
    assert node.registry.faults == {}
    r = _send(node, signed)                                       # the genuine one
    assert r.success and list(r.fault_ids) == [1], r.message
    r = _send(node, signed)                                       # and again: a replay
    assert not r.success and r.message.startswith('counter:') and 'replayed' in r.message
    older = sign_request(key, name, _request(start_time=7.0), counter=signed.counter - 1)
    r = _send(node, older)
    assert not r.success and 'not newer' in r.message
    huge = sign_request(key, name, _request(start_time=8.0), counter=2 ** 64 - 1)
    r = _send(node, huge)                                         # would lock everyone out
    assert not r.success and 'ahead of this clock' in r.message, r.message
    r = _send(node, sign_request(key, name, _request(actuators=['lc'])))    # still serves
    assert r.success, r.message
    clear = ClearFaults.Request(all=True)
    r = _send(node, clear)
    assert not r.success and 'untagged' in r.message and len(node.registry.faults) == 2
    cname = node.resolve_service_name('clear_faults')
    r = _send(node, sign_request(key, name, ClearFaults.Request(all=True)))   # inject's name
    assert not r.success and 'wrong tag' in r.message
    r = _send(node, sign_request(key, cname, ClearFaults.Request(all=True)))
    assert r.success and r.cleared == 2
    lines = _audit(tmp_path)
    assert len(lines) == 12
    assert [x['outcome'] for x in lines] == ['refused'] * 4 + ['accepted'] + ['refused'] * 3 + [
        'accepted'] + ['refused'] * 2 + ['accepted']
    assert [x['field'] for x in lines[:4]] == ['tag'] * 4 and lines[5]['field'] == 'counter'
    assert lines[4]['request']['counter'] == signed.counter
    node.destroy_node()


def test_a_huge_tag_is_refused_with_a_bounded_audit_line(ctx, key_file, tmp_path):
    node = _injector(ctx, key_file, tmp_path)
    r = _send(node, _request(counter=time.time_ns(), tag='f' * 1_000_000))
    assert not r.success and "not a tag" in r.message and len(r.message) < 200, r.message
    line = (tmp_path / 'audit.log').read_text()
    assert len(line) < 2000
    node.destroy_node()


def test_injection_disabled_refuses_even_a_tagged_request(ctx, key_file, tmp_path):
    from pftc_interfaces.srv import ClearFaults
    key = load_key(key_file)
    node = _injector(ctx, key_file, tmp_path, injection_enabled=False, scenario_file=SCENARIO1)
    held = dict(node.registry.faults)
    r = _send(node, sign_request(key, node.resolve_service_name('inject_fault'), _request()))
    assert not r.success and r.message.startswith('injection_enabled:'), r.message
    r = _send(node, sign_request(key, node.resolve_service_name('clear_faults'),
                                 ClearFaults.Request(all=True)))
    assert not r.success and r.message.startswith('injection_enabled:'), r.message
    assert node.registry.faults == held and len(held) == 4        # the scenario's stay
    node.destroy_node()


def _spin(ex, cond, timeout=10):
    t0 = time.monotonic()
    while not cond() and time.monotonic() - t0 < timeout:
        ex.spin_once(timeout_sec=0.01)
    return cond()


def _effectiveness(node, k):
    """Step the actuators to period k (a zero command) and return their effectiveness."""
    from admire_sim_ros.ros.graph.messages import surface_commands_msg
    node.on_command(surface_commands_msg([0.0] * 6, [0.0, 0.0], k * node.period))
    return node.faults.effectiveness[0].tolist()


def test_a_tagged_request_acts_and_forged_lists_change_nothing(ctx, key_file, tmp_path):
    """The injector's tagged list reaches the actuators; lists from another publisher without
    the key (untagged, a wrong key, a genuine list replayed, one for another aircraft) are
    refused with an ERROR on /diagnostics, and the effectiveness stays."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from admire_sim_ros.actuators import validate_fault
    from admire_sim_ros.ros.graph.messages import fault_list_msg
    from pftc_interfaces.msg import FaultList
    key = load_key(key_file)
    injector = _injector(ctx, key_file, tmp_path)
    actuators = _actuators(ctx, key_file)
    rogue = rclpy.create_node('rogue', context=ctx)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = rogue.create_publisher(FaultList, 'fault_commands', latched)
    diags = []
    rogue.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: diags.extend(s for s in m.status if
                                                     s.name == '/actuators'), 10)
    lists = []
    rogue.create_subscription(FaultList, 'fault_commands', lists.append, latched)
    ex = SingleThreadedExecutor(context=ctx)
    for n in (injector, actuators, rogue):
        ex.add_node(n)
    assert _spin(ex, lambda: actuators.have_fault_list and pub.get_subscription_count() >= 2)
    r = _send(injector, sign_request(key, injector.resolve_service_name('inject_fault'),
                                     _request(start_time=0.0, start_now=True)))
    assert r.success, r.message
    assert _spin(ex, lambda: len(actuators.schedule.faults[0]) == 1 and lists and
                 len(lists[-1].ids) == 1)
    assert _effectiveness(actuators, 1) == [0.0, 1, 1, 1, 1, 1]        # RC out, acting
    genuine = lists[-1]
    refused = actuators.refused_lists
    # forged: every surface reversed (loss of effectiveness 0 would be valid; -1 is caught by
    # the validator anyway, so the forgeries here are valid lists: only the tag stops them)
    forged_faults = {i + 1: f for i, f in enumerate(
        validate_fault(['all'], 'loss_of_effectiveness', 0.0, math.inf, 0.01, limit=1.0))}
    seq = time.time_ns()
    forgeries = [
        fault_list_msg(forged_faults, 0.0, sequence=seq),                             # untagged
        fault_list_msg(forged_faults, 0.0, key=bytes(32), topic='/fault_commands',
                       sequence=seq),                                                 # wrong key
        fault_list_msg(forged_faults, 0.0, key=key, topic='/uav2/fault_commands',
                       sequence=seq),                                # another aircraft's list
        fault_list_msg({}, 0.0, key=bytes(32), topic='/fault_commands', sequence=2 ** 64 - 1),
    ]
    old = FaultList(header=genuine.header, sequence=genuine.sequence, tag=genuine.tag,
                    ids=genuine.ids, actuators=genuine.actuators, types=genuine.types,
                    start=genuine.start, end=genuine.end, values=genuine.values)
    forgeries.append(old)                                          # the genuine list, replayed
    altered = FaultList(header=genuine.header, sequence=genuine.sequence + 1, tag=genuine.tag,
                        ids=[], actuators=[], types=[], start=[], end=[], values=[])
    forgeries.append(altered)                          # its tag on other content
    forgeries.append(FaultList(ids=list(range(1, 3001)), tag='0' * 64))     # too big to read
    for k, msg in enumerate(forgeries):
        n = actuators.refused_lists
        pub.publish(msg)
        assert _spin(ex, lambda: actuators.refused_lists > n), k
        assert _effectiveness(actuators, 2 + k) == [0.0, 1, 1, 1, 1, 1], k
    assert actuators.refused_lists == refused + len(forgeries)
    assert _spin(ex, lambda: sum(d.level == b'\x02' for d in diags) >= len(forgeries))
    errors = [d.message for d in diags if d.level == b'\x02']
    assert 'untagged' in errors[0] and 'wrong tag' in errors[1] and 'wrong tag' in errors[2]
    assert any('replayed' in e for e in errors), errors
    assert all('fault(s) in force stay' in e for e in errors)
    # the injector itself saw a rival and published again: that list, tagged, is applied
    assert _spin(ex, lambda: actuators.last_sequence > genuine.sequence)
    assert _effectiveness(actuators, 20) == [0.0, 1, 1, 1, 1, 1]
    for n in (injector, actuators, rogue):
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


def test_key_files_that_others_could_read_or_that_are_missing_are_refused(ctx, tmp_path):
    from admire_sim_ros.ros.graph.params import ParameterError
    good = tmp_path / 'good.key'
    write_key(good)
    assert (good.stat().st_mode & 0o777) == 0o600 and len(load_key(good)) == 32
    with pytest.raises(FileExistsError):
        write_key(good)                                  # never overwritten
    loose = tmp_path / 'loose.key'
    loose.write_text(good.read_text())
    loose.chmod(0o644)
    short = tmp_path / 'short.key'
    short.write_text('abcd\n')
    short.chmod(0o600)
    link = tmp_path / 'link.key'
    link.symlink_to(good)
    for path, said in ((loose, 'mode 0644'), (short, '64 hex digits'),
                       (tmp_path / 'none.key', 'not found'), (tmp_path, 'not a regular file'),
                       (link, 'key file')):
        with pytest.raises(KeyFileError, match=said):
            load_key(path)
    with pytest.raises(ParameterError, match='mode 0644'):
        _injector(ctx, loose, tmp_path)
    with pytest.raises(ParameterError, match='allow_unauthenticated'):
        _injector(ctx, '', tmp_path)
    out = subprocess.run([str(VENV_BIN / 'fault-inject'), 'rc', 'outage', '--now',
                          '--key-file', str(loose), '--timeout', '0.5'],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 2 and 'mode 0644' in out.stderr, out.stderr
    env = {k: v for k, v in os.environ.items() if k != 'PFTC_FAULT_KEY_FILE'}
    out = subprocess.run([str(VENV_BIN / 'fault-inject'), 'rc', 'outage', '--now',
                          '--timeout', '0.5'], capture_output=True, text=True, timeout=30,
                         cwd=tmp_path, env=env)
    assert out.returncode == 2 and 'no key file' in out.stderr, out.stderr


def _opens_within(path, seconds=5.0):
    """The KeyFileError load_key(path) raises, taken in a thread that must end within
    `seconds` (an open() blocking on a FIFO would wait for a writer for ever)."""
    import threading
    out = []

    def load():
        try:
            load_key(path)
        except KeyFileError as exc:
            out.append(exc)
    thread = threading.Thread(target=load, daemon=True)
    thread.start()
    thread.join(seconds)
    if thread.is_alive():                    # unblock it (a writer opens the FIFO), then fail
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
        pytest.fail(f'load_key({path}) still blocked in open() after {seconds} s')
    assert out, f'load_key({path}) accepted it'
    return out[0]


def test_a_fifo_device_or_socket_as_key_file_is_refused_without_blocking(ctx, tmp_path):
    """A key file must be a regular file: a FIFO (which open() would wait on for a writer for
    ever), a character device and a socket are refused at once, by load_key, by a node's
    key_file parameter and by fault-inject (--key-file and $PFTC_FAULT_KEY_FILE), naming what
    the file is."""
    import socket

    from admire_sim_ros.ros.graph.params import ParameterError
    fifo, sock_path = tmp_path / 'fifo.key', tmp_path / 'sock.key'
    os.mkfifo(fifo, 0o600)
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    try:
        assert 'is a FIFO, not a regular file' in str(_opens_within(fifo))
        assert 'is a character device, not a regular file' in str(_opens_within('/dev/zero'))
        assert 'a key file must be a regular file' in str(_opens_within(sock_path))
        with pytest.raises(ParameterError, match='FIFO'):
            _injector(ctx, fifo, tmp_path)
        for args, env in ((['--key-file', str(fifo)], {}),
                          ([], {'PFTC_FAULT_KEY_FILE': str(fifo)})):
            t0 = time.monotonic()
            out = subprocess.run([str(VENV_BIN / 'fault-inject'), 'rc', 'outage', '--now',
                                  '--timeout', '0.5', *args], capture_output=True, text=True,
                                 timeout=60, env=dict(os.environ, **env))
            assert out.returncode == 2 and 'is a FIFO' in out.stderr, out.stderr
            assert time.monotonic() - t0 < 30
    finally:
        sock.close()


def test_malformed_tags_are_refused_before_the_content_is_read():
    from admire_sim_ros.fault_auth import check_tag
    key = bytes(range(32))

    def content():
        raise AssertionError('encoded for a malformed tag')
    for given in ('', 'é' * 64, 'g' * 64, 'a' * 63, 'a' * 65, None):
        reason = check_tag(key, content, given)
        assert reason and ('untagged' in reason or 'not a tag' in reason), (given, reason)
    assert check_tag(key, b'x', tag(key, b'x').upper()) is None
    assert 'wrong tag' in check_tag(key, b'y', tag(key, b'x'))


@pytest.mark.parametrize('squatter', ['opens the topic', 'publishes a list of another key'])
def test_a_publisher_without_the_key_cannot_keep_the_runs_injector_from_serving(
        ctx, key_file, tmp_path, squatter, capfd):
    """A process without the key that only opens fault_commands, or publishes a list the key
    does not verify, is no rival: the run's injector serves after claim_wait, naming it in its
    log. A second injector of the run (the same key) then sees the first's list, which
    verifies, and refuses to start (exit status 3), the first serving on."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from admire_sim_ros.ros.graph.messages import fault_list_msg
    from fault_injector_ros.ros.injector_node import REFUSED_TO_START
    from pftc_interfaces.msg import FaultList
    rogue = rclpy.create_node('squatter', context=ctx)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = rogue.create_publisher(FaultList, 'fault_commands', latched)
    if squatter != 'opens the topic':
        pub.publish(fault_list_msg({}, 0.0, key=bytes(32), topic='/fault_commands',
                                   sequence=2 ** 63))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(rogue)
    first = _injector(ctx, key_file, tmp_path, claim_wait=1.5, scenario_file=SCENARIO1)
    ex.add_node(first)
    second = None
    try:
        assert _spin(ex, lambda: first.serving or first.done)
        assert first.serving and not first.done and first.exit_status == 0
        err = capfd.readouterr().err
        assert "1 other publisher(s) of /fault_commands (/squatter) sent no list that " \
               "verifies with the run's key" in err, err
        if squatter != 'opens the topic':
            assert "does not verify with the run's key (no fault injector of this run): " \
                   "not a rival" in err, err
        (tmp_path / 'second').mkdir()
        second = _injector(ctx, key_file, tmp_path / 'second', claim_wait=1.5,
                           scenario_file=SCENARIO1)
        ex.add_node(second)
        assert _spin(ex, lambda: second.done or second.serving)
        assert second.done and second.exit_status == REFUSED_TO_START and not second.serving
        assert first.serving and not first.done
    finally:
        for n in (first, second, rogue):
            if n is not None:
                ex.remove_node(n)
                n.destroy_node()
