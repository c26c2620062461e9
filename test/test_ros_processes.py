"""The graph as separate processes (launch.sh), the nodes' start-up validation, and a colcon
build placing the executables where `ros2 run` looks."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

VENV_BIN = Path(sys.executable).parent


def _env(tmp_path):
    env = dict(os.environ)
    env['ROS_LOG_DIR'] = str(tmp_path / 'ros-log')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    return env


SERIES = (['outputs/alpha', 'outputs/alpha_ref', 'outputs/beta', 'outputs/beta_ref',
           'surfaces/limits/upper', 'surfaces/limits/lower']
          + [f'surfaces/{s}/{k}' for s in ('RC', 'LC', 'ROE', 'RIE', 'LIE', 'LOE')
             for k in ('command', 'position')]
          + [f'effectiveness/{s}' for s in ('RC', 'LC', 'ROE', 'RIE', 'LIE', 'LOE')])


@pytest.mark.parametrize('layout', [[], ['--compose']], ids=['processes', 'composed'])
def test_launch_runs_the_full_scenario_as_processes_with_both_recordings(root, tmp_path, layout):
    """Seven processes, or Unit 1 (plant, actuators, sensors, controller) in one: the same
    records, sample for sample."""
    from viz_bridge_ros.flight_log import read_scalars
    record, rrd = tmp_path / 'run.npz', tmp_path / 'run.rrd'
    out = subprocess.run(['bash', str(root / 'launch.sh'), '--duration', '20', '--record',
                          str(record), '--rrd', str(rrd), '--ns', '/uav1', '--timeout', '200',
                          *layout],
                         cwd=root, capture_output=True, text=True, timeout=300, env=_env(tmp_path))
    assert out.returncode == 0, out.stderr[-2000:]
    said = out.stdout[-3000:] + out.stderr[-1000:]
    assert 'pftc-recorder: 2001 samples (20.00 s) written to' in out.stdout, said
    assert 'periods missing' not in out.stdout, said
    assert '| alpha settling / returning (s) | 1.88 / 0.00 |' in out.stdout, said
    assert 'status after the failure: ok; saturated: no' in out.stdout, said
    rec = np.load(record)
    assert rec['y'].shape == (2001, 5) and np.all(np.isfinite(rec['y']))
    # the rerun recording, read back with rerun's own reader: every series, the whole run
    series = read_scalars(rrd)
    for name in SERIES:
        t, v = series[name]
        assert len(t) == 2001 and t[0] == 0.0 and abs(t[-1] - 20.0) < 1e-9, name
    np.testing.assert_allclose(series['outputs/alpha'][1], np.degrees(rec['y'][:, 0]), atol=1e-9)
    assert list(series['events/markers'][0]) == [10.0]         # the elevon outage
    # the rosbag2 bag beside the record, read back with rosbags: every period, equal to it
    from test_bag import assert_bag_matches_record
    assert_bag_matches_record(tmp_path / 'run_bag', rec, telemetry='/uav1/telemetry')
    # which reached the actuators from the injector, the one owner of the scenario's faults
    import re
    logdir = Path(re.search(r'logs: (\S+)', out.stdout).group(1))
    assert 'holding 4 fault(s) from config/scenarios/scenario1.yaml' in \
        (logdir / 'fault_injector.log').read_text()
    # every process was stopped
    assert subprocess.run(['pgrep', '-f', f'record_file:={record}'], capture_output=True).returncode == 1


def test_a_refused_launch_starts_nothing_and_writes_nothing(root, tmp_path):
    """Every node's parameters are checked before anything starts: a refused gains file ends
    the launch with exit status 2 and the node's message, and no record, rerun recording or
    log folder is left."""
    record, rrd = tmp_path / 'refused.npz', tmp_path / 'refused.rrd'
    out = subprocess.run(['bash', str(root / 'launch.sh'), '--gains', 'config/design/theorem1.yaml',
                          '--record', str(record), '--rrd', str(rrd)],
                         cwd=root, capture_output=True, text=True, timeout=200, env=_env(tmp_path))
    assert out.returncode == 2, out.stderr[-2000:]
    assert 'refused, nothing started' in out.stderr
    assert 'not a gains file' in out.stderr or 'not valid JSON' in out.stderr
    assert list(tmp_path.glob('refused*')) == []
    # the command line's own errors: exit 2 with a message, before anything is set up
    for args, message in ((['--duration'], '--duration needs a value'),
                          (['--stall', 'soon'], '--stall must be a whole number'),
                          (['--mode', 'fast'], '--mode must be lockstep or realtime'),
                          (['--ns', 'a b'], '--ns must be a namespace'),
                          (['--record', str(tmp_path)], '--record must name an .npz file'),
                          (['--mode', 'realtime', '--rt-priority', '100'],
                           '--rt-priority must be a SCHED_FIFO priority 1 ... 99'),
                          (['--mode', 'realtime', '--rt-priority', 'high'],
                           '--rt-priority must be a SCHED_FIFO priority 1 ... 99'),
                          (['--rt-priority', '20'],
                           '--rt-priority applies to --mode realtime only'),
                          (['--respawn', '9' * 20], '--respawn must be a whole number'),
                          (['--domain', '9' * 20], '--domain must be a ROS domain id'),
                          (['--duration', '1e7'], '--duration must be simulated seconds '
                           'written as digits, 0 ... 1000000'),
                          (['--duration', '2000000'], '0 ... 1000000'),
                          (['--scenario', '/dev/null'], 'not a regular file: /dev/null')):
        bad = subprocess.run(['bash', str(root / 'launch.sh'), *args], cwd=root,
                             capture_output=True, text=True, timeout=60, env=_env(tmp_path))
        assert bad.returncode == 2 and message in bad.stderr, (args, bad.stderr)
        assert 'integer expression' not in bad.stderr, (args, bad.stderr)


def test_launch_refuses_to_overwrite_another_runs_files(root, tmp_path):
    rrd = tmp_path / 'taken.rrd'
    rrd.write_bytes(b'another run')
    out = subprocess.run(['bash', str(root / 'launch.sh'), '--record', str(tmp_path / 'x.npz'),
                          '--rrd', str(rrd)], cwd=root, capture_output=True, text=True,
                         timeout=60, env=_env(tmp_path))
    assert out.returncode == 2 and 'exists; a run does not overwrite' in out.stderr
    assert rrd.read_bytes() == b'another run'


@pytest.mark.parametrize('text, message', [
    ('/**:\n  ros__parameters:\n    duration: [1, \n', 'the ROS arguments were refused'),
    ('/**:\n  ros__parameters:\n    use_sim_time: "yes"\n', 'a parameter was refused'),
    ('/**:\n  ros__parameters:\n    control_rate: 50.0\n', "parameter 'control_rate' = 50 "
     "contradicts the scenario 'scenario1' (control_rate: 100)"),
    # a misspelt key in the node's own section ran the node on its default without a word
    ('/**/plant:\n  ros__parameters:\n    durration: 5.0\n', "parameter(s) 'durration' given "
     "to node '/plant', which declares no such parameter (a misspelling?); it declares: "
     "aero_schedule_file, allow_unauthenticated, autothrottle, control_rate, duration,"),
    ('/**:\n  ros__parameters:\n    durration: 5.0\n', "parameter(s) 'durration' under /** of a "
     "params file, for every node: no node of the graph declares such a parameter"),
])
def test_a_broken_params_file_is_a_parameter_error(root, tmp_path, text, message):
    params = tmp_path / 'params.yaml'
    params.write_text(text)
    out = subprocess.run([str(VENV_BIN / 'admire-plant'), '--ros-args', '--params-file',
                          str(params), *UNAUTHENTICATED], cwd=root, capture_output=True,
                         text=True, timeout=60, env=_env(tmp_path))
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert 'Traceback' not in out.stderr


#: a node run alone without the run's key: refused unless given this (flight_auth)
UNAUTHENTICATED = ['-p', 'allow_unauthenticated:=true']


@pytest.mark.parametrize('exe, args, message', [
    ('admire-plant', ['-p', 'control_rate:=-5.0'], "control_rate"),
    ('admire-plant', ['-p', 'plant:=jet'], "parameter 'plant' = 'jet'; accepted: linear, sixdof"),
    ('admire-plant', ['-p', 'model_file:=/nonexistent.json'], "parameter 'model_file': file"),
    ('admire-plant', ['-p', 'no_such_param:=1'], "parameter(s) 'no_such_param' given to node"),
    ('admire-sensors', ['-p', 'noise_std:=[0.1, 0.1]'], 'sensor noise_std needs 5 finite values'),
    ('admire-actuators', ['-p', 'scenario_file:=config/design/theorem1.yaml'], 'parameter scenario_file'),
    ('pftc-controller', ['-p', 'gains_file:=config/scenarios/scenario1.yaml'], 'not valid JSON'),
    # no authentication by accident: a key file, or the explicit permission
    ('admire-actuators', [], 'parameter key_file: no key file given'),
    ('fault-injector', ['-p', 'key_file:=/nonexistent/fault.key'], "'/nonexistent/fault.key' not found"),
])
def test_nodes_refuse_bad_parameters_naming_them(root, tmp_path, exe, args, message):
    # every node needs the run's key, or the permission (given here unless the key is tested)
    extra = [] if 'key' in message else UNAUTHENTICATED
    out = subprocess.run([str(VENV_BIN / exe), '--ros-args', *args, *extra], cwd=root,
                         capture_output=True, text=True, timeout=60, env=_env(tmp_path))
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert message in out.stderr, out.stderr


def test_container_refuses_unknown_or_repeated_nodes_and_bad_parameters(root, tmp_path):
    exe = str(VENV_BIN / 'pftc-container')
    for args, message in ((['plant', 'autopilot'], 'unknown node(s) autopilot'),
                          (['plant', 'plant'], 'node(s) named twice: plant'),
                          ([], 'no node named'),
                          (['plant', 'sensors', '--ros-args', '-p', 'plant:=jet',
                            *UNAUTHENTICATED],
                           "parameter 'plant' = 'jet'; accepted: linear, sixdof"),
                          # -p reaches every node of the process: refused when none declares it
                          (['--check', 'plant', 'sensors', '--ros-args', '-p', 'durration:=5',
                            *UNAUTHENTICATED],
                           "parameter(s) 'durration' given to node '/plant'")):
        out = subprocess.run([exe, *args], cwd=root, capture_output=True, text=True, timeout=60,
                             env=_env(tmp_path))
        assert out.returncode == 2 and message in out.stderr, (args, out.stderr)
        if 'unknown' in message:
            assert 'NODE: one of plant, actuators, sensors, controller' in out.stderr
    # a key one node of the process declares (duration: the plant's) is no error
    out = subprocess.run([exe, '--check', 'plant', 'sensors', '--ros-args', '-p', 'duration:=5',
                          *UNAUTHENTICATED], cwd=root, capture_output=True, text=True,
                         timeout=60, env=_env(tmp_path))
    assert out.returncode == 0, out.stderr


def test_colcon_build_puts_executables_where_ros2_run_looks(root, tmp_path):
    colcon = shutil.which('colcon', path=str(VENV_BIN))
    assert colcon, 'colcon is installed by the bootstrap'
    pkgs = ['admire_sim_ros', 'pftc_ros', 'fault_injector_ros', 'viz_bridge_ros']
    out = subprocess.run([colcon, 'build', '--base-paths', *[str(root / p) for p in pkgs],
                          '--build-base', str(tmp_path / 'build'),
                          '--install-base', str(tmp_path / 'install')],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300,
                         env=_env(tmp_path))
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    for pkg, exe in (('admire_sim_ros', 'admire-plant'), ('admire_sim_ros', 'admire-actuators'),
                     ('admire_sim_ros', 'admire-sensors'), ('pftc_ros', 'pftc-controller'),
                     ('pftc_ros', 'pftc-design'), ('pftc_ros', 'pftc-container')):
        path = tmp_path / 'install' / pkg / 'lib' / pkg / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (tmp_path / 'install' / 'pftc_ros' / 'share' / 'ament_index' / 'resource_index'
            / 'packages' / 'pftc_ros').is_file()
    # the config each package uses lands in its share folder, in the repository's layout
    for pkg, f in (('pftc_ros', 'config/gains/pftc_theorem1.json'),
                   ('pftc_ros', 'config/design/base/paper_common.yaml'),
                   ('admire_sim_ros', 'config/admire/admire_linear.json'),
                   ('admire_sim_ros', 'config/ros/graph.yaml'),
                   ('fault_injector_ros', 'config/scenarios/scenario1.yaml')):
        assert (tmp_path / 'install' / pkg / 'share' / pkg / f).is_file(), (pkg, f)


def test_a_node_started_from_any_folder_finds_its_config_through_the_ament_index(tmp_path):
    """The documented `ros2 run pftc_ros pftc-controller` away from the repository: its
    default gains, model, scenario and grid come from the installed share folders."""
    import signal
    # started as from a terminal: SIGINT at its default whatever this process inherited
    p = subprocess.Popen([str(VENV_BIN / 'pftc-controller'), '--ros-args', *UNAUTHENTICATED],
                         cwd=tmp_path, text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=_env(tmp_path),
                         start_new_session=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = p.stdout.readline()             # the controller's log line: what it loaded
        if 'allow_unauthenticated' in line:    # (after the warning that it runs untagged)
            line = p.stdout.readline()
    finally:
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.communicate(timeout=30)
        except subprocess.TimeoutExpired:      # the threads' stacks (runner: SIGUSR1), then fail
            os.killpg(p.pid, signal.SIGUSR1)
            try:
                out, _ = p.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                out, _ = p.communicate()
            pytest.fail(f'pftc-controller still running 30 s after SIGINT; its end:\n{out[-4000:]}')
    share = Path(sys.prefix) / 'share' / 'pftc_ros' / 'config' / 'gains' / 'pftc_theorem1.json'
    assert f'pftc_theorem1 (theorem1, gamma 1.1989) from {share}' in line, line


@pytest.mark.parametrize('how, layout', [('ctrl-c', []), ('sigterm', []),
                                         ('ctrl-c', ['--compose'])],
                         ids=['ctrl-c', 'sigterm', 'ctrl-c-composed'])
def test_interrupt_stops_every_node_and_keeps_the_record(root, tmp_path, how, layout):
    """Ctrl-C: SIGINT to the launch's process group, as a terminal sends it; or SIGTERM to
    launch.sh alone, as a supervisor would."""
    import signal
    import time
    record, rrd = tmp_path / 'interrupted.npz', tmp_path / 'interrupted.rrd'
    p = subprocess.Popen(['bash', str(root / 'launch.sh'), '--duration', '500', '--record',
                          str(record), '--rrd', str(rrd), '--timeout', '120', *layout],
                         cwd=root, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True,
                         env=_env(tmp_path))
    # wait until the graph runs: launch.sh names its log folder first, the plant says 'starting'
    first = p.stdout.readline()
    logdir = Path(first.split('logs in ')[1].strip())
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        plant_log = logdir / ('unit1.log' if layout else 'plant.log')
        if plant_log.exists() and 'starting' in plant_log.read_text():
            break
        time.sleep(0.1)
    # the start-up handshake (every listener matched, each for 0.3 s) can take a discovery
    # round of about 2 s more; then let it fly a while
    time.sleep(6.0)
    if how == 'ctrl-c':
        os.killpg(p.pid, signal.SIGINT)
    else:
        p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    out = first + out
    assert p.returncode == 130 and 'interrupted; stopping the graph' in err
    rec = np.load(record)
    n = rec['y'].shape[0]
    assert n > 100 and f'pftc-recorder: {n} samples' in out
    from viz_bridge_ros.flight_log import read_scalars
    # every series, from the start without a gap to where the graph stopped: both listeners
    # drain what was already sent before closing, so they hold the same samples
    series = read_scalars(rrd)
    for name in SERIES:
        t = series[name][0]
        assert t[0] == 0.0 and np.allclose(np.diff(t), 0.01), name
        assert abs(len(t) - n) <= 2, (name, len(t), n)
    assert subprocess.run(['pgrep', '-f', f'record_file: "{record}"|{record}'],
                          capture_output=True).returncode == 1


def _start(root, tmp_path, *args):
    """launch.sh in a session of its own; (process, log folder) once it has said where."""
    p = subprocess.Popen(['bash', str(root / 'launch.sh'), *args], cwd=root,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, env=_env(tmp_path))
    first = p.stdout.readline()
    return p, Path(first.split('logs in ')[1].strip()), first


def _wait_flying(logdir, seconds=3.0, limit=90):
    """Until the plant has flown `seconds` of simulated time (its progress file)."""
    import time

    from admire_sim_ros.ros.plant_node import read_progress
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        progress = read_progress(logdir / 'progress')
        if progress and progress[2] == 'flying' and progress[0] >= seconds:
            return progress[0]
        time.sleep(0.05)
    raise AssertionError(f'the graph did not fly {seconds} s in {limit} s')


def _pid(pattern):
    out = subprocess.run(['pgrep', '-f', pattern], capture_output=True, text=True)
    pids = [int(x) for x in out.stdout.split()]
    assert len(pids) == 1, (pattern, pids)
    return pids[0]


@pytest.mark.parametrize('layout', [[], ['--compose']], ids=['processes', 'composed'])
def test_killed_listeners_leave_readable_recordings_and_a_failed_run(root, tmp_path, layout):
    """SIGKILL to the recorder and the viz bridge (Unit 2 when composed) in flight: launch.sh
    says so and exits 1; the record is made from the recorder's sample stream, every period
    up to its death there without a gap, the .rrd the bridge left is read by the project's
    reader (flight_log.read_scalars), also without a gap, and the bag, completed, by rosbags."""
    import signal

    from pftc_ros.sim.record import load_record
    from viz_bridge_ros.flight_log import read_scalars
    record, rrd = tmp_path / 'killed.npz', tmp_path / 'killed.rrd'
    p, logdir, _ = _start(root, tmp_path, '--duration', '500', '--record', str(record),
                          '--rrd', str(rrd), '--stall', '60', *layout)
    _wait_flying(logdir, 4.0)
    names = ['pftc-container viz_bridge recorder'] if layout else ['bin/pftc-recorder',
                                                                    'bin/viz-bridge']
    for name in names:
        os.kill(_pid(f'{name} .*{logdir}'), signal.SIGKILL)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 1, err[-2000:]
    assert 'died' in err and 'recording incomplete' in err, err[-2000:]
    rec = load_record(record)
    n = len(rec['t'])
    assert n > 300 and np.isfinite(rec['y']).all()
    assert np.isfinite(rec['u_cmd'][:n - 1]).all() and np.isfinite(rec['delta'][:n - 1]).all()
    series = read_scalars(rrd)
    t = series['outputs/alpha'][0]
    assert len(t) > 200 and t[0] == 0.0 and np.allclose(np.diff(t), 0.01)
    # the bag the recorder left is completed at the end and holds every period it had taken
    from test_bag import assert_bag_matches_record
    assert 'killed_bag: not closed by the recorder' in err, err[-2000:]
    assert_bag_matches_record(tmp_path / 'killed_bag', rec, short=1)


def test_a_stalled_graph_is_stopped_by_the_stall_watchdog(root, tmp_path):
    """The controller stopped (SIGSTOP) in flight: lockstep time stands still, the actuators'
    watchdog trips, and after --stall s launch.sh stops the graph and exits 1 saying both."""
    import signal
    import threading
    p, logdir, _ = _start(root, tmp_path, '--duration', '500', '--stall', '3', '--record',
                          str(tmp_path / 's.npz'), '--rrd', str(tmp_path / 's.rrd'))
    _wait_flying(logdir, 2.0)
    pid = _pid(f'bin/pftc-controller .*{logdir}')
    os.kill(pid, signal.SIGSTOP)
    threading.Timer(7.0, os.kill, (pid, signal.SIGCONT)).start()
    out, err = p.communicate(timeout=120)
    assert p.returncode == 1, err[-2000:]
    assert 'stalled: simulated time has not advanced for 3 s wall' in err
    assert "the actuators' watchdog tripped 1 time(s) during the flight (lockstep)" in err
    assert 'actuator watchdog: no surface command for 0.5 s' in err


def test_a_lost_aircraft_is_a_failed_run(root, tmp_path):
    """The nominal design loses the aircraft after the elevon outage: exit status 3."""
    out = subprocess.run(['bash', str(root / 'launch.sh'), '--gains', 'config/gains/nominal_p2p.json',
                          '--duration', '14', '--compose', '--record', str(tmp_path / 'l.npz'),
                          '--rrd', str(tmp_path / 'l.rrd')],
                         cwd=root, capture_output=True, text=True, timeout=300, env=_env(tmp_path))
    assert out.returncode == 3, out.stderr[-2000:]
    assert 'launch.sh: the aircraft was lost: it left the model domain at 1' in out.stderr


def test_ctrl_c_during_start_up_leaves_readable_recordings(root, tmp_path):
    import signal
    import time

    from pftc_ros.sim.record import load_record
    from viz_bridge_ros.flight_log import read_scalars
    record, rrd = tmp_path / 'early.npz', tmp_path / 'early.rrd'
    p, logdir, _ = _start(root, tmp_path, '--record', str(record), '--rrd', str(rrd))
    time.sleep(0.5)
    os.killpg(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-2000:]
    assert 'Traceback' not in out + err
    assert len(load_record(record)['t']) >= 0          # readable (possibly empty)
    assert isinstance(read_scalars(rrd), dict)
    for log in logdir.glob('*.log'):
        assert 'Traceback' not in log.read_text(), log


# Here, not in test_fault_auth.py, because it runs launch.sh and reads log/launch/latest: every
# launch.sh run of the suite is in this file, which pytest-xdist keeps on one worker.
def test_launch_makes_a_0600_key_and_fault_inject_uses_it(root, tmp_path):
    import json
    import re
    import signal
    import time

    from admire_sim_ros.fault_auth import write_key
    """The documented way: from the repository root fault-inject signs with the latest run's
    key; with PFTC_FAULT_KEY_FILE too; another key is refused by the running injector."""
    env = dict(os.environ)
    env['ROS_LOG_DIR'] = str(tmp_path / 'ros-log')
    env.pop('PFTC_FAULT_KEY_FILE', None)
    p = subprocess.Popen(['bash', str(root / 'launch.sh'), '--duration', '500', '--compose',
                          '--record', str(tmp_path / 'r.npz'), '--rrd', str(tmp_path / 'r.rrd'),
                          '--timeout', '120'], cwd=root, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True, env=env)
    try:
        first = p.stdout.readline() + p.stdout.readline()
        logdir = Path(re.search(r'logs in (\S+)', first).group(1))
        key = logdir / 'fault.key'
        assert f'fault key {key}' in first, first
        assert (key.stat().st_mode & 0o777) == 0o600
        assert (root / 'log' / 'launch' / 'latest').resolve() == logdir.resolve()
        t0 = time.monotonic()
        log = logdir / 'fault_injector.log'
        while time.monotonic() - t0 < 60 and not (log.exists() and 'serving' in log.read_text()):
            time.sleep(0.1)
        cli = [str(VENV_BIN / 'fault-inject'), '--timeout', '20']
        out = subprocess.run(cli + ['rc', 'outage', '--at', '450', '--duration', '1'], cwd=root, env=env,
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and 'accepted' in out.stdout, (out.stdout, out.stderr)
        other = tmp_path / 'other.key'
        write_key(other)
        out = subprocess.run(cli + ['lc', 'outage', '--at', '450', '--duration', '1'], cwd=tmp_path,
                             capture_output=True, text=True, timeout=60,
                             env={**env, 'PFTC_FAULT_KEY_FILE': str(other)})
        assert out.returncode == 1 and 'wrong tag' in out.stdout, (out.stdout, out.stderr)
        out = subprocess.run(cli + ['--clear', 'all'], cwd=tmp_path, capture_output=True,
                             text=True, timeout=60, env={**env, 'PFTC_FAULT_KEY_FILE': str(key)})
        assert out.returncode == 0 and 'cleared 1' in out.stdout, (out.stdout, out.stderr)
        audit = [json.loads(line) for line in (logdir / 'fault_audit.log').read_text()
                 .splitlines()]
        assert [a['outcome'] for a in audit] == ['accepted', 'refused', 'accepted']
        # the accepted fault (late: an RC outage on top of the elevons' flies the aircraft out
        # of the model's domain) reached the actuators in a tagged list: 4 scenario faults + 1
        t0 = time.monotonic()
        unit1 = logdir / 'unit1.log'
        while time.monotonic() - t0 < 20 and '5 fault(s) from the injector' not in \
                unit1.read_text():
            time.sleep(0.1)
        assert '5 fault(s) from the injector' in unit1.read_text()
        assert 'fault_commands refused' not in unit1.read_text()
    finally:
        os.killpg(p.pid, signal.SIGINT)
        p.communicate(timeout=60)


def test_respawned_injector_and_actuators_continue_the_flight(root, tmp_path):
    """launch.sh --respawn 1, lockstep: a fault is injected (RC loss of effectiveness 0.5 from
    100 s for 1 s), then the fault injector and, later, the actuators are SIGKILLed in flight.
    Both come back: the injector continues its book (the injected fault acts at 100 s), the
    actuators continue from the surfaces where they were (no jump at the restart), the run
    completes and exits 0, naming the respawned nodes."""
    import re
    import signal
    import time

    from pftc_ros.sim.record import load_record
    record = tmp_path / 'respawn.npz'
    # 120 s: the injector's respawn takes ~8 s of wall time (its claim_wait 5 s), ~30 s flown
    p, logdir, _ = _start(root, tmp_path, '--duration', '120', '--respawn', '1', '--record',
                          str(record), '--rrd', str(tmp_path / 'respawn.rrd'), '--stall', '60')
    try:
        log = logdir / 'fault_injector.log'
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and not (log.exists() and 'serving' in log.read_text()):
            time.sleep(0.1)
        env = {**_env(tmp_path), 'PFTC_FAULT_KEY_FILE': str(logdir / 'fault.key')}
        out = subprocess.run([str(VENV_BIN / 'fault-inject'), '--timeout', '20', 'rc',
                              'loss_of_effectiveness', '--value', '0.5', '--at', '100',
                              '--duration', '1'], cwd=root, env=env, capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0 and 'accepted' in out.stdout, (out.stdout, out.stderr)
        os.kill(_pid(f'bin/fault-injector .*{logdir}'), signal.SIGKILL)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and 'continued: a restart' not in log.read_text():
            time.sleep(0.1)
        # the scenario's four and the injected one
        assert 'holding 5 fault(s) from the book' in log.read_text(), log.read_text()[-2000:]
        from admire_sim_ros.ros.plant_node import read_progress
        flown = read_progress(logdir / 'progress')
        assert flown and flown[0] < 110, f'the flight is nearly over ({flown}): kill in flight'
        os.kill(_pid(f'bin/admire-actuators .*{logdir}'), signal.SIGKILL)
        out, err = p.communicate(timeout=180)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
            p.communicate(timeout=60)
    assert p.returncode == 0, err[-3000:]
    assert "node 'fault_injector' died" in err and "node 'actuators' died" in err, err[-3000:]
    assert 'respawned (--respawn 1), once each time named: fault_injector actuators' in err
    rec = load_record(record)
    t, eff, delta = rec['t'], rec['effectiveness'][:, 0], np.degrees(rec['delta'])
    assert len(t) == 12001 and np.isfinite(delta).all()
    assert np.all(eff[(t >= 100.0) & (t < 101.0)] == 0.5) and np.all(eff[t < 100.0] == 1.0)
    assert np.all(eff[t >= 101.0] == 1.0)
    # the flight: the step response's largest move in one period is 1.3 deg, the elevon
    # outage at 10 s moves the canards more; a restart from trim jumped 2-5 deg in one period
    k_restart = int(re.search(r'joined the flight at period (\d+)',
                              (logdir / 'actuators.log').read_text()).group(1))
    step = np.abs(np.diff(delta, axis=0)).max(axis=1)
    around = step[k_restart - 3:k_restart + 3]
    assert around.max() < 1.0, (k_restart, around)


def _mount_tmpfs(where, *options):
    """Mount a tmpfs at `where` (options such as size=600k, ro); False where this user may
    not (mounting needs root): the test is then skipped."""
    if os.geteuid() != 0 or shutil.which('mount') is None:
        return False
    where.mkdir(exist_ok=True)
    return subprocess.run(['mount', '-t', 'tmpfs', '-o', ','.join(options), 'tmpfs',
                           str(where)], capture_output=True).returncode == 0


def _launch_logs_naming(root, text):
    """The launch log folders whose overrides name `text` (a path of one test's launch)."""
    return [d for d in (root / 'log' / 'launch').glob('*/')
            if text in ((d / 'overrides.yaml').read_text()
                        if (d / 'overrides.yaml').is_file() else '')]


def test_outputs_that_cannot_be_written_are_refused_before_anything_starts(root, tmp_path):
    """An output under a device (/dev/full/x, /dev/null/x), in /proc, under a regular file, a
    device itself, or on a read-only mount: exit status 2 naming the path and what is wrong,
    and nothing written - no record, sample stream or log folder with a key, and
    log/launch/latest not moved to the refused launch."""
    import uuid
    tag = uuid.uuid4().hex[:8]
    plain = tmp_path / 'plain'
    plain.write_text('a file')
    cases = [(['--record', f'/dev/full/{tag}.npz'], '/dev/full is a character device'),
             (['--rrd', f'/dev/full/{tag}.rrd'], '/dev/full is a character device'),
             (['--record', f'/dev/null/{tag}.npz'], '/dev/null is a character device'),
             (['--out', f'/proc/self/{tag}'], '/proc/self does not take new files'),
             (['--record', str(plain / f'{tag}.npz')], f'{plain} is a regular file, not a '
                                                        f'folder')]
    ro = tmp_path / 'ro'
    if _mount_tmpfs(ro, 'ro', 'size=64k'):
        cases.append((['--out', str(ro / tag)], 'does not take new files (Read-only file '
                                                  'system)'))
    latest = root / 'log' / 'launch' / 'latest'
    try:
        for args, message in cases:
            before = os.readlink(latest) if latest.is_symlink() else None
            out = subprocess.run(['bash', str(root / 'launch.sh'), *args], cwd=root,
                                 capture_output=True, text=True, timeout=120,
                                 env=_env(tmp_path))
            assert out.returncode == 2, (args, out.stderr[-2000:])
            assert 'refused, nothing started' in out.stderr and message in out.stderr, \
                (args, out.stderr)
            assert 'Traceback' not in out.stderr
            assert _launch_logs_naming(root, tag) == []
            after = os.readlink(latest) if latest.is_symlink() else None
            if after != before:         # another launch of the suite may have moved it since
                assert tag not in ((Path(after) / 'overrides.yaml').read_text()
                                   if (Path(after) / 'overrides.yaml').is_file() else ''), after
        assert sorted(p.name for p in tmp_path.iterdir() if p.name != 'ros-log') == \
            ['plain'] + (['ro'] if len(cases) > 5 else [])
    finally:
        if len(cases) > 5:
            subprocess.run(['umount', str(ro)], capture_output=True)


def test_a_hang_up_winds_the_run_up_as_sigterm_and_exits_129(root, tmp_path):
    """SIGHUP to the launch's process group, as a terminal that closes sends it: every node
    takes it as SIGTERM, launch.sh winds the run up (its words from then on in the run's
    launch.log, the terminal being gone), the record and the rerun recording are complete up
    to the hang-up, and the exit status is 129."""
    import signal

    from viz_bridge_ros.flight_log import read_recording
    record, rrd = tmp_path / 'hup.npz', tmp_path / 'hup.rrd'
    p, logdir, _ = _start(root, tmp_path, '--duration', '500', '--record', str(record), '--rrd',
                          str(rrd), '--timeout', '120', '--compose')
    _wait_flying(logdir, 2.0)
    os.killpg(p.pid, signal.SIGHUP)
    out, err = p.communicate(timeout=90)
    text = (logdir / 'launch.log').read_text()
    assert p.returncode == 129, err[-2000:] + text[-2000:]
    assert 'interrupted; stopping the graph' in text and 'exit status 129' in text, text
    assert 'recording incomplete' not in text, text
    rec = np.load(record)
    n = rec['y'].shape[0]
    assert n > 100
    series, closed = read_recording(rrd)
    assert closed and abs(len(series['outputs/alpha'][0]) - n) <= 2


def test_a_launch_that_fills_its_disk_ends_with_exit_1_and_keeps_what_was_recorded(root,
                                                                                   tmp_path):
    """--out on a 1.2 MB tmpfs (root only: mounted for the test): the disk fills in flight.
    No traceback in any log or message; the run ends with exit status 1; the messages name the
    files, what they keep and how to make the record (pftc-recorder --recover); no temporary
    file is left; the sample stream and the .rrd are readable up to the failure."""
    from pftc_ros.sim.record import load_record
    from viz_bridge_ros.flight_log import read_scalars
    disk = tmp_path / 'disk'
    if not _mount_tmpfs(disk, 'size=1200k'):
        pytest.skip('mounting a tmpfs needs root')
    try:
        out = subprocess.run(['bash', str(root / 'launch.sh'), '--out', str(disk / 'run'),
                              '--timeout', '150', '--compose'], cwd=root, capture_output=True,
                             text=True, timeout=300, env=_env(tmp_path))
        text = out.stdout + out.stderr
        logdir = Path(out.stdout.split('logs in ')[1].split()[0].rstrip(';'))
        assert out.returncode == 1, text[-3000:]
        assert 'Traceback' not in text, text[-3000:]
        for log in logdir.glob('*.log'):
            assert 'Traceback' not in log.read_text(), log
        assert 'No space left on device (ENOSPC)' in text, text[-3000:]
        assert f'pftc-recorder --recover {disk / "run" / "run.samples"}' in text, text[-3000:]
        assert '[Errno' not in text, text[-3000:]         # each failure in words, the bag's too
        files = sorted(str(p.relative_to(disk)) for p in (disk / 'run').rglob('*'))
        assert [f for f in files if f.endswith('.tmp') or f.endswith('.repair')] == [], files
        rec = load_record(disk / 'run' / 'run.samples')
        assert len(rec['t']) > 100
        sizes = {f: (disk / f).stat().st_size for f in files}
        t_alpha, alpha = read_scalars(disk / 'run' / 'run.rrd').get('outputs/alpha', ((), ()))
        assert len(t_alpha) > 0, sizes
        n = min(len(t_alpha), len(rec['t']))      # the same samples, as far as both go
        np.testing.assert_allclose(alpha[:n], np.degrees(rec['y'][:n, 0]), atol=1e-9)
    finally:
        subprocess.run(['umount', str(disk)], capture_output=True)


# --- launch.sh --flightgear -------------------------------------------------------------------------

@pytest.mark.parametrize('value, message', [
    ('fg', "--flightgear must be [HOST:]PORT with a UDP port 1 ... 65535 (IPv6: [ADDRESS]:PORT), "
           "got 'fg'"),
    ('0', "got '0'"), ('65536', "got '65536'"), ('host:', "got 'host:'"),
    ('fg host:5500', "got 'fg host:5500'"), ('[::1]:99999', "got '[::1]:99999'"),
])
def test_launch_refuses_a_bad_flightgear_address_before_anything_starts(root, tmp_path, value,
                                                                       message):
    out = subprocess.run(['bash', str(root / 'launch.sh'), '--flightgear', value, '--out',
                          str(tmp_path / 'run')], cwd=root, capture_output=True, text=True,
                         timeout=60, env=_env(tmp_path))
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert not (tmp_path / 'run').exists()


def test_launch_streams_the_6dof_flight_to_flightgears_port(root, tmp_path):
    """./launch.sh --plant sixdof --flightgear 127.0.0.1:PORT: the flight completes as without
    the bridge, and FlightGear's port gets packets of 408 bytes, version 24, of the flight; the
    bridge says how many went. A host that does not resolve is refused by the parameter check:
    nothing starts."""
    import re

    from test_flightgear import _Collector, decode
    rx = _Collector()
    try:
        out = subprocess.run(['bash', str(root / 'launch.sh'), '--plant', 'sixdof', '--duration',
                              '1', '--flightgear', f'127.0.0.1:{rx.port}', '--out',
                              str(tmp_path / 'run'), '--timeout', '200'], cwd=root,
                             capture_output=True, text=True, timeout=300,
                             env=_env(tmp_path))
    finally:
        rx.close()
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert f'FlightGear packets to 127.0.0.1:{rx.port} at 60 Hz' in out.stdout
    assert 'pftc-recorder: 101 samples (1.00 s) written to' in out.stdout
    logdir = Path(re.search(r'logs: (\S+)', out.stdout).group(1))
    said = re.search(r'packets to 127\.0\.0\.1:\d+: (\d+) sent, 0 dropped',
                     (logdir / 'flightgear_bridge.log').read_text())
    assert said and int(said.group(1)) == len(rx.packets) > 10
    fields = [decode(p) for p in rx.packets]
    assert {f['version'] for f in fields} == {24}
    assert all(2900.0 < f['altitude'] < 3100.0 for f in fields)
    refused = subprocess.run(['bash', str(root / 'launch.sh'), '--flightgear',
                              'nosuch.invalid:5500', '--out', str(tmp_path / 'refused')],
                             cwd=root, capture_output=True, text=True, timeout=200,
                             env=_env(tmp_path))
    assert refused.returncode == 2 and 'refused, nothing started' in refused.stderr
    assert "host 'nosuch.invalid' does not resolve" in refused.stderr
    assert not (tmp_path / 'refused').exists()


@pytest.mark.parametrize('lost, status', [((2, 3), 0), ((1, 2, 3), 1)],
                         ids=['two-of-three', 'all-three'])
def test_lanes_killed_in_flight_through_launch(root, tmp_path, lost, status):
    """launch.sh --compose --lanes 3, lockstep, each lane one process: SIGKILL of two lanes'
    processes in flight leaves the last one flying the scenario (exit 0, the run names the
    lanes lost and the one left, the aircraft at its reference at the end); of all three, the
    surfaces hold and the run fails (exit 1, 'every lane lost', the graph stopped by its stall
    watchdog: in lockstep no stages, no time)."""
    import signal

    from pftc_ros.sim.record import load_record
    record = tmp_path / 'lanes.npz'
    p, logdir, _ = _start(root, tmp_path, '--compose', '--lanes', '3', '--duration', '8',
                          '--record', str(record), '--rrd', str(tmp_path / 'lanes.rrd'),
                          '--stall', '4')
    _wait_flying(logdir, 2.0)
    for lane in lost:
        os.kill(_pid(f'pftc-container sensors controller .*{logdir}.*__ns:=/lane{lane} '),
                signal.SIGKILL)
    out, err = p.communicate(timeout=180)
    assert p.returncode == status, err[-3000:]
    names = ' '.join(f'lane{i}' for i in lost)
    if status == 0:
        assert f'lane(s) lost in flight: {names}' in err, err[-3000:]
        assert 'the flight went on on the vote of the 1 left' in err, err[-3000:]
        for i in lost:
            assert f'lane {i} voted out at' in out + err, (out + err)[-3000:]
        rec = load_record(record)
        assert rec['t'][-1] == pytest.approx(8.0)
        # lane 1 flew on alone: the aircraft at its reference (alpha 5, beta 1 deg)
        np.testing.assert_allclose(np.degrees(rec['y'][-1, :2]), [5.0, 1.0], atol=0.05)
    else:
        assert 'every lane lost in flight' in err, err[-3000:]
        assert 'stalled' in err, err[-3000:]
        rec = load_record(record)
        assert rec['t'][-1] < 8.0


def test_a_lanes_sensors_respawned_through_launch_rejoin_with_its_controller_equalised(
        root, tmp_path, ctx):
    """launch.sh --lanes 3 --respawn 1, lockstep, each node its own process: lane 2's sensors
    SIGKILLed in flight and started again by launch.sh. Lane 2's controller,
    which knows its lane from launch.sh (a params file of the lane's own: the graph's file sets
    `lane: 0` in the controller's section, which a `-p lane:=2` would not override), holds,
    and when the measurements are back equalises its integrator from the voted command, so
    that lane 2, if it was voted out, rejoins the vote; the flight completes at its reference,
    exit 0. Each lane's sensors and controller, asked for their parameter `lane` (their
    parameter services), answer their lane's number (the sensors draw their noise from it)."""
    import signal

    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor

    from pftc_ros.sim.record import load_record
    record = tmp_path / 'lanes.npz'
    p, logdir, _ = _start(root, tmp_path, '--lanes', '3', '--respawn', '1', '--duration', '40',
                          '--record', str(record), '--rrd', str(tmp_path / 'lanes.rrd'))
    _wait_flying(logdir, 2.0)
    probe = rclpy.create_node('lane_probe', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(probe)
    lanes = {}

    def ask(name):
        client = probe.create_client(GetParameters, f'/{name}/get_parameters')
        assert client.wait_for_service(timeout_sec=20), name
        future = client.call_async(GetParameters.Request(names=['lane']))
        executor.spin_until_future_complete(future, timeout_sec=20)
        lanes[name] = future.result().values[0].integer_value
    # lane 2's sensors asked first and killed at once, early in the 40 s flight, so that the
    # restart and the controller's equalisation fall well within it
    ask('lane2/sensors')
    os.kill(_pid(f'admire-sensors .*{logdir}.*__ns:=/lane2 '), signal.SIGKILL)
    for name in ('lane1/sensors', 'lane1/controller', 'lane2/controller', 'lane3/sensors',
                 'lane3/controller'):
        ask(name)
    executor.remove_node(probe)
    probe.destroy_node()
    assert lanes == {f'lane{i}/{n}': i for i in (1, 2, 3) for n in ('sensors', 'controller')}
    out, err = p.communicate(timeout=240)
    assert p.returncode == 0, err[-3000:]
    assert "node 'lane2_sensors' died" in err and 'respawning it (1 of 1)' in err, err[-3000:]
    assert "actuators' watchdog tripped" not in err, err[-3000:]   # the vote waited, no more
    # in lockstep the vote waits for lane 2, whose controller answers with its held command
    # (0.5 s of wall time without measurements): out only when that command leaves TOL
    # before the sensors are back (benchmarks.md: 1 of 5 lockstep runs), and then back in
    said = out + err
    assert 'lane 2 rejoined at' in said or ('lane 2 voted out at' not in said and
                                            'every lane in the vote throughout' in said), \
        said[-3000:]
    controller = (logdir / 'lane2_controller.log').read_text()
    assert 'integrator initialised from the voted command (bumpless)' in controller, controller
    for i in (1, 2, 3):
        assert f'lane: {i}' in (logdir / f'lane{i}.yaml').read_text()
    rec = load_record(record)
    assert rec['t'][-1] == pytest.approx(40.0)
    np.testing.assert_allclose(np.degrees(rec['y'][-1, :2]), [5.0, 1.0], atol=0.05)
