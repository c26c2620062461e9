"""The operator's reference and the nodes' refusal counts behind the flight tags.

reference_command (ReferenceCommand, its tag's period the stamp in ns): the controller refuses
an untagged, wrongly tagged, old, replayed or far-ahead command and counts it; a forger in a
lockstep flight moves nothing; the pftc-reference command's message is taken and moves the
reference, and the command refuses what the controller would. flight_refusals (RefusalCounts,
its period the report's sequence): the recorder's summary is made of the tagged reports, so a
forged /diagnostics status hides nothing and invents nothing, and a forged report (untagged,
another key, replayed) is refused and counted.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.experimental import EventsExecutor
from rclpy.serialization import serialize_message
from test_flight_auth import OTHER_KEY, _aero, _sealed, _subscription
from test_graph import KEY_FILE, _graph, _params, controller_params

from admire_sim_ros.fault_auth import load_key
from pftc_ros.ros.reference_cli import reference_bytes

VENV_BIN = Path(sys.executable).parent
KEY = load_key(KEY_FILE)
REFUSED_NONE = {'untagged': 0, 'bad tag': 0, 'replay': 0, 'wrong period': 0}


def _controller(ctx, config_dir, ns, **extra):
    from pftc_ros.ros.controller_node import ControllerNode
    params = {p.name: p.value for p in controller_params(config_dir)}
    params.update(reference_source='topic', **extra)
    if extra.get('allow_unauthenticated'):
        params.pop('key_file')
    return ControllerNode(context=ctx, namespace=ns, parameter_overrides=_params(**params))


def _spin_until(executor, done, timeout=20.0):
    t0 = time.monotonic()
    while not done() and time.monotonic() - t0 < timeout:
        executor.spin_once(timeout_sec=0.02)
    return done()


# --- reference_command -----------------------------------------------------------------------

def test_reference_commands_untagged_wrongly_tagged_old_replayed_or_far_ahead_are_refused(
        ctx, config_dir):
    """Each refused and counted by reason, the reference in force kept: untagged, another
    key, another topic's tag, stamped before the controller started ('replay': a command of
    before is old), sent again, older than the last taken, more than 60 s ahead of the
    controller's clock ('wrong period'). A tagged command beyond +-20 deg verifies and is
    refused by its value. Without a key (allow_unauthenticated) an untagged one is taken."""
    before_start = time.time_ns()
    node = _controller(ctx, config_dir, 'ref_in')
    try:
        fq = '/ref_in/reference_command'
        take = _subscription(node, fq).callback
        counts = node.auth.counts[fq]
        a, b = np.radians([2.0, -0.5])
        now = time.time_ns()
        take(reference_bytes(a, b, now, None, fq))                        # untagged
        take(reference_bytes(a, b, now + 1, OTHER_KEY, fq))               # another key
        take(reference_bytes(a, b, now + 2, KEY, '/other/reference_command'))
        take(reference_bytes(a, b, before_start, KEY, fq))                # before the start
        assert counts == {**REFUSED_NONE, 'untagged': 1, 'bad tag': 2, 'replay': 1}
        np.testing.assert_array_equal(node.commanded, [0.0, 0.0])
        older = reference_bytes(0.01, 0.0, now + 10, KEY, fq)
        genuine = reference_bytes(a, b, now + 20, KEY, fq)
        take(genuine)
        np.testing.assert_array_equal(node.commanded, [a, b])
        take(genuine)                                                     # sent again
        take(older)                                                       # older than it
        take(reference_bytes(0.02, 0.0, time.time_ns() + 61 * 10**9, KEY, fq))
        assert counts == {'untagged': 1, 'bad tag': 2, 'replay': 3, 'wrong period': 1}
        np.testing.assert_array_equal(node.commanded, [a, b])
        take(reference_bytes(np.radians(25.0), 0.0, now + 30, KEY, fq))   # beyond +-20 deg
        np.testing.assert_array_equal(node.commanded, [a, b])
        take(reference_bytes(0.03, -0.01, now + 40, KEY, fq))             # newer: taken
        np.testing.assert_array_equal(node.commanded, [0.03, -0.01])
        assert counts == {'untagged': 1, 'bad tag': 2, 'replay': 3, 'wrong period': 1}
        assert node.in_reference.guard.accepted == 3
    finally:
        node.destroy_node()
    open_node = _controller(ctx, config_dir, 'ref_open', allow_unauthenticated=True)
    try:
        take = _subscription(open_node, '/ref_open/reference_command').callback
        take(reference_bytes(0.01, 0.02, 0, None, '/ref_open/reference_command'))
        np.testing.assert_array_equal(open_node.commanded, [0.01, 0.02])
    finally:
        open_node.destroy_node()


def _fly_with_reference(ctx, config_dir, tmp_path, ns, attack: bool):
    """A 2 s lockstep flight with reference_source:=topic, its reference (2, -0.5) deg the
    second of two tagged commands taken before the flight starts (the first: 0, 0). With
    `attack`, every 10th period a forger publishes an untagged command (5 deg), one tagged
    with another key, and both genuine commands again. Returns (record, the controller's
    counts on reference_command, the sent attacks by kind)."""
    from rclpy.node import Node

    from pftc_interfaces.msg import ReferenceCommand
    g = _graph(ctx, config_dir, tmp_path, ns, 2.0)
    g['controller'].destroy_node()
    controller = g['controller'] = _controller(ctx, config_dir, ns)
    operator = Node('operator', namespace=ns, context=ctx)
    pub = operator.create_publisher(ReferenceCommand, 'reference_command', 10)
    fq = pub.topic_name
    executor = EventsExecutor(context=ctx)
    try:
        # the operator's commands, taken before the flight (the plant not spun yet)
        executor.add_node(controller)
        executor.add_node(operator)
        assert _spin_until(executor, lambda: pub.get_subscription_count() > 0)
        _spin_until(executor, lambda: False, timeout=0.3)
        first = reference_bytes(0.0, 0.0, time.time_ns(), KEY, fq)
        second = reference_bytes(*np.radians([2.0, -0.5]), time.time_ns(), KEY, fq)
        pub.publish(first)
        pub.publish(second)
        assert _spin_until(executor, lambda: controller.in_reference.guard.accepted == 2)
        for name, n in g.items():
            if name != 'controller':
                executor.add_node(n)
        plant, sent, seen = g['plant'], {'untagged': 0, 'bad tag': 0, 'replay': 0}, -1
        t0 = time.monotonic()
        while not plant.done and time.monotonic() - t0 < 90:
            executor.spin_once(timeout_sec=0.02)
            if attack and plant.k != seen and plant.k % 10 == 5:
                seen = plant.k
                forged = np.radians([5.0, 3.0])
                pub.publish(reference_bytes(*forged, time.time_ns(), None, fq))
                pub.publish(reference_bytes(*forged, time.time_ns(), OTHER_KEY, fq))
                pub.publish(first)
                pub.publish(second)
                sent['untagged'] += 1
                sent['bad tag'] += 1
                sent['replay'] += 2
        assert plant.done and plant.k == 200
        counts = controller.auth.counts[fq]
        _spin_until(executor, lambda: sum(counts.values()) >= sum(sent.values()), timeout=5)
        _spin_until(executor, lambda: False, timeout=0.3)        # the last telemetry
        return g['recorder'].arrays(), dict(counts), sent
    finally:
        for n in [*g.values(), operator]:
            executor.remove_node(n)
            n.destroy_node()
        executor.shutdown()


def test_a_forger_of_reference_commands_moves_nothing(ctx, config_dir, tmp_path):
    """In a lockstep flight on the operator's reference, 20 rounds of forged (untagged,
    another key) and replayed genuine commands are each refused and counted by reason, and
    the flight equals the unattacked one."""
    rec, counts, sent = _fly_with_reference(ctx, config_dir, tmp_path, 'calm', attack=False)
    assert counts == REFUSED_NONE
    attacked, counts, sent = _fly_with_reference(ctx, config_dir, tmp_path, 'attacked',
                                                 attack=True)
    assert sent['untagged'] == 20, sent
    assert counts == {**sent, 'wrong period': 0}
    assert len(rec['y_ref']) == 201
    np.testing.assert_array_equal(rec['y_ref'], np.broadcast_to(np.radians([2.0, -0.5]),
                                                                rec['y_ref'].shape))
    for name in ('y', 'y_ref', 'u_cmd', 'delta'):
        np.testing.assert_array_equal(attacked[name], rec[name], err_msg=name)


def test_pftc_reference_sends_a_command_the_controller_takes(ctx, config_dir):
    """`pftc-reference --alpha-deg 2 --beta-deg -0.5 --key-file K --ns /tool` (a process of
    its own) is delivered and taken, and the controller's next command tracks it."""
    from admire_sim_ros.ros.graph.messages import commands_layout, commands_of, take
    node = _controller(ctx, config_dir, 'tool')
    executor = EventsExecutor(context=ctx)
    executor.add_node(node)
    try:
        proc = subprocess.Popen(
            [str(VENV_BIN / 'pftc-reference'), '--alpha-deg', '2', '--beta-deg', '-0.5',
             '--key-file', KEY_FILE, '--ns', '/tool', '--timeout', '30'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert _spin_until(executor, lambda: proc.poll() is not None, timeout=60)
        out, err = proc.communicate()
        assert proc.returncode == 0, err
        assert 'delivered to /tool/reference_command (1 subscriber(s)): alpha 2 deg, beta ' \
               '-0.5 deg from trim' in out, out
        expected = np.radians([2.0, -0.5])
        assert _spin_until(executor, lambda: np.array_equal(node.commanded, expected))
        assert node.auth.counts['/tool/reference_command'] == REFUSED_NONE
        node.peers = lambda: True               # the actuators are not there: answer alone
        _subscription(node, '/tool/measured_state').callback(
            _sealed(KEY, '/tool/measured_state', 0, _aero(0.0)))
        _, reference = commands_of(take(node.last_cmd, commands_layout()))
        np.testing.assert_array_equal(reference, expected)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()


def test_pftc_reference_refuses_what_the_controller_would_and_says_why(tmp_path, capsys):
    """Out of range or not finite: refused before sending (exit 1); a missing or doubled
    value, a bad timeout: usage errors (2); a key file others may read, or nobody
    listening: 2, each with its reason."""
    from pftc_ros.ros.reference_cli import main
    key = ['--key-file', KEY_FILE]
    assert main(['--alpha-deg', '25', '--beta', '0', *key]) == 1
    assert 'refused (not sent): alpha 0.436332 rad (25 deg) from trim: finite values within ' \
           '+-0.349 rad (20 deg) are accepted' in capsys.readouterr().err
    assert main(['--alpha', '0', '--beta', 'nan', *key]) == 1
    assert 'beta nan rad' in capsys.readouterr().err
    for argv, said in ((['--alpha-deg', '1'], 'one of the arguments --beta --beta-deg is '
                        'required'),
                       (['--alpha', '0', '--alpha-deg', '1', '--beta', '0'], 'not allowed '
                        'with argument'),
                       (['--alpha', '0', '--beta', '0', '--timeout', '0'], '--timeout'),
                       (['--alpha', '0', '--beta', '0', '--ns', '/a b'], '--ns')):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2 and said in capsys.readouterr().err, argv
    loose = tmp_path / 'loose.key'
    loose.write_text(Path(KEY_FILE).read_text())
    loose.chmod(0o644)
    assert main(['--alpha', '0', '--beta', '0', '--key-file', str(loose)]) == 2
    assert 'mode 0644' in capsys.readouterr().err
    out = subprocess.run([str(VENV_BIN / 'pftc-reference'), '--alpha', '0', '--beta', '0',
                          *key, '--ns', '/nobody_here', '--timeout', '0.5'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'nobody subscribes to /nobody_here/reference_command' in \
        out.stderr, out.stderr


# --- the refusal counts ----------------------------------------------------------------------

def _counts(node, sequence, entries=(), started=1):
    """A RefusalCounts of `node` (entries: (topic, reason, count)), serialised untagged."""
    from pftc_interfaces.msg import RefusalCounts
    return serialize_message(RefusalCounts(
        node=node, started=started, sequence=sequence, topics=[t for t, _, _ in entries],
        reasons=[r for _, r, _ in entries], counts=[n for _, _, n in entries]))


def _recorder(ctx, tmp_path, ns):
    from pftc_ros.ros.recorder_node import RecorderNode
    return RecorderNode(context=ctx, namespace=ns, parameter_overrides=_params(
        record_file=str(tmp_path / f'{ns}.npz')))


def test_a_forged_diagnostics_status_neither_hides_nor_invents_refusals(ctx, tmp_path):
    """The sensors refuse three untagged states; the count reaches the recorder's summary
    (the sensors' tagged report). A forger then publishes on /diagnostics the sensors'
    'flight tags' status with no counts, and an actuators' status with 500 invented: both
    arrive (a listener sees them), and the summary stays the sensors' three."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.node import Node

    from admire_sim_ros.ros.graph.flight_auth import DIAGNOSTICS_ID
    from admire_sim_ros.ros.sensors_node import SensorsNode
    sensors = SensorsNode(context=ctx, namespace='hide', parameter_overrides=_params())
    recorder = _recorder(ctx, tmp_path, 'hide')
    forger = Node('forger', context=ctx)
    heard = []
    forger.create_subscription(DiagnosticArray, '/diagnostics', lambda m: heard.extend(
        s.name for s in m.status if s.hardware_id == DIAGNOSTICS_ID), 100)
    pub = forger.create_publisher(DiagnosticArray, '/diagnostics', 10)
    executor = EventsExecutor(context=ctx)
    nodes = (sensors, recorder, forger)
    for n in nodes:
        executor.add_node(n)
    try:
        take = _subscription(sensors, '/hide/aero_state').callback
        for i in range(3):
            take(_aero(0.01 * i))
        expected = {('/hide/aero_state', 'untagged'): 3}
        assert _spin_until(executor, lambda: recorder.refusal_summary() == expected)
        hide = DiagnosticStatus(level=b'\x00', name='/hide/sensors flight tags',
                                hardware_id=DIAGNOSTICS_ID, message='no flight message refused')
        invent = DiagnosticStatus(level=b'\x01', name='/hide/actuators flight tags',
                                  hardware_id=DIAGNOSTICS_ID, message='500 refused', values=[
                                      KeyValue(key='/hide/surface_commands|bad tag',
                                               value='500')])
        assert _spin_until(executor, lambda: pub.get_subscription_count() > 0)
        for _ in range(3):
            pub.publish(DiagnosticArray(status=[hide, invent]))
            _spin_until(executor, lambda: False, timeout=0.6)   # past the nodes' 0.5 s reports
        assert {'/hide/sensors flight tags', '/hide/actuators flight tags'} <= set(heard)
        assert recorder.refusal_summary() == expected
    finally:
        for n in nodes:
            executor.remove_node(n)
            n.destroy_node()
        executor.shutdown()


def test_forged_untagged_wrongly_tagged_and_replayed_counts_are_refused(ctx, tmp_path):
    """On flight_refusals the recorder takes a node's report when its tag verifies and its
    sequence is newer than the node's last: an untagged report (zero counts, or invented
    ones), one tagged with another key or for another topic, and a genuine one sent again or
    after a newer one are refused and counted on the topic; the summary holds the node's latest
    genuine report, and a node started again adds its new start's counts."""
    recorder = _recorder(ctx, tmp_path, 'counts')
    try:
        fq = '/counts/flight_refusals'
        take = _subscription(recorder, fq).callback
        own = recorder.auth.counts[fq]
        aero = ('/counts/aero_state', 'untagged')
        sensors = '/counts/sensors'
        first = _sealed(KEY, fq, 100, _counts(sensors, 100, [(*aero, 3)]))
        take(_sealed(KEY, fq, 50, _counts(sensors, 50)))                 # an earlier genuine one
        take(first)
        assert recorder.refusal_summary() == {aero: 3}
        take(_counts(sensors, 200))                                       # untagged, no counts
        take(_counts('/counts/plant', 201, [('/counts/surface_stages', 'bad tag', 99)]))
        take(_sealed(OTHER_KEY, fq, 300, _counts(sensors, 300)))          # another key
        take(_sealed(KEY, '/other/flight_refusals', 301, _counts(sensors, 301)))
        take(first)                                                       # sent again
        take(_sealed(KEY, fq, 50, _counts(sensors, 50)))                  # older than the last
        assert own == {'untagged': 2, 'bad tag': 2, 'replay': 2, 'wrong period': 0}
        refused_here = {(fq, r): n for r, n in own.items() if n}
        assert recorder.refusal_summary() == {aero: 3, **refused_here}
        take(_sealed(KEY, fq, 400, _counts(sensors, 400, [(*aero, 4)])))    # its latest
        take(_sealed(KEY, fq, 500, _counts(sensors, 500, [(*aero, 1)], started=2)))
        assert recorder.refusal_summary() == {aero: 5, **refused_here}
    finally:
        recorder.destroy_node()


@pytest.mark.parametrize('command', [
    ['pftc-reference', '--alpha-deg', '1', '--beta-deg', '0', '--unauthenticated'],
    ['fault-inject', 'elevons', 'outage', '--now', '--unauthenticated'],
])
def test_ctrl_c_while_a_command_waits_ends_it_with_a_line_not_a_traceback(command):
    """Ctrl-C while the operator's command waits for its peer (none here, in a domain of its
    own): exit status 130 and one line saying what may have happened, no traceback; meanwhile
    the command runs at a lower priority than the default (admire_sim_ros.priority)."""
    proc = subprocess.Popen([str(VENV_BIN / command[0]), *command[1:], '--timeout', '60'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # waiting: rclpy is up once the process runs DDS's threads
        t0 = time.monotonic()
        while len(os.listdir(f'/proc/{proc.pid}/task')) < 4 and time.monotonic() - t0 < 60:
            time.sleep(0.05)
        time.sleep(0.5)
        # and it runs BACKGROUND_NICE below the default priority (the flight's loop first)
        from admire_sim_ros.priority import BACKGROUND_NICE
        stat = Path(f'/proc/{proc.pid}/stat').read_text()
        nice = int(stat.rpartition(')')[2].split()[16])
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert 'interrupted' in err and 'Traceback' not in err, err
    assert nice == min(19, os.nice(0) + BACKGROUND_NICE)
