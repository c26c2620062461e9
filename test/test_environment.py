"""What the bootstrap must leave behind: the ROS 2 wheels import, the project's packages are in
the ament index (where `ros2 run` and get_package_share_directory look) and the design command
is on the venv's PATH."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGES = ('admire_sim_ros', 'pftc_ros', 'fault_injector_ros', 'viz_bridge_ros')


def test_rclpy_imports_and_creates_a_node():
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    try:
        node = rclpy.create_node('pftc_env_check', context=ctx)
        assert node.get_name() == 'pftc_env_check'
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize('package', PACKAGES)
def test_packages_are_in_the_ament_index(package):
    from ament_index_python.packages import get_package_share_directory
    share = Path(get_package_share_directory(package))
    assert (share / 'package.xml').is_file()


def test_design_console_script_is_installed():
    exe = Path(sys.executable).parent / 'pftc-design'
    assert exe.is_file() or shutil.which('pftc-design')
    out = subprocess.run([str(exe) if exe.is_file() else 'pftc-design', '--help'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and 'Synthesise and certify' in out.stdout


@pytest.fixture
def profile(config_dir):
    return config_dir / 'ros' / 'fastdds.xml'


def _scripts_env(root, **preset) -> tuple[str, str]:
    """(FASTRTPS_DEFAULT_PROFILES_FILE, ROS_AUTOMATIC_DISCOVERY_RANGE) after scripts/env.sh,
    from an environment without either but what `preset` gives."""
    names = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
    env = {k: v for k, v in os.environ.items() if k not in names} | preset
    out = subprocess.run(['bash', '-c', 'source scripts/env.sh && printf "%s\\n%s" '
                          '"$FASTRTPS_DEFAULT_PROFILES_FILE" "$ROS_AUTOMATIC_DISCOVERY_RANGE"'],
                         cwd=root, env=env, capture_output=True, text=True, timeout=30,
                         check=True).stdout
    return tuple(out.split('\n'))


def _bench_env(root, **preset) -> tuple[str, str]:
    """The same two variables from bench/ros_env.py's ros_env (the benchmarks' processes)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location('bench_ros_env', root / 'bench' / 'ros_env.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    names = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
    saved = {k: os.environ.pop(k) for k in names if k in os.environ}
    try:
        os.environ.update(preset)
        env = module.ros_env('/tmp/pftc-env-test-log')
    finally:
        for k in names:
            os.environ.pop(k, None)
        os.environ.update(saved)
    assert env['ROS_LOG_DIR'] == '/tmp/pftc-env-test-log' and 100 <= int(env['ROS_DOMAIN_ID']) < 200
    return tuple(env[k] for k in names)


@pytest.mark.parametrize('environment', [_scripts_env, _bench_env], ids=['env.sh', 'ros_env'])
def test_the_scripts_give_fast_dds_the_graphs_profile_unless_the_user_has_one(root, profile,
                                                                             tmp_path, environment):
    """The graph's profile with the middleware's discovery settings (the profile's: this
    machine), a profiles file of the user's with rmw's LOCALHOST, a range the user sets kept:
    scripts/env.sh, which the benchmarks' environment and the suite's conftest (for a plain
    pytest) take it from."""
    assert environment(root) == (str(profile), 'SYSTEM_DEFAULT')
    assert environment(root, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile)) == (str(profile),
                                                                            'SYSTEM_DEFAULT')
    own = str(tmp_path / 'mine.xml')
    assert environment(root, FASTRTPS_DEFAULT_PROFILES_FILE=own) == (own, 'LOCALHOST')
    assert environment(root, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET') == (str(profile), 'SUBNET')
    if Path(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']) == profile:
        assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'


def test_the_scripts_environment_sourced_twice_is_the_same(root):
    """scripts/env.sh puts the venv in front of PATH and AMENT_PREFIX_PATH once: a script that
    sources it under another (scripts/test.sh, then the suite's conftest) adds nothing."""
    show = 'printf "%s\\n%s\\n" "$PATH" "$AMENT_PREFIX_PATH"'
    env = {k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'} | {
        'PATH': '/usr/bin:/bin'}
    once, twice = (subprocess.run(['bash', '-c', f'{sources} && {show}'], cwd=root, env=env,
                                  capture_output=True, text=True, timeout=30, check=True).stdout
                   for sources in ('source scripts/env.sh',
                                   'source scripts/env.sh && source scripts/env.sh'))
    venv = os.environ.get('PFTC_VENV', str(root / '.venv'))
    assert once == twice == f'{venv}/bin:/usr/bin:/bin\n{venv}\n'


_SUBSCRIBER = """
import os, socket, struct, time, rclpy
from std_msgs.msg import Int64
rclpy.init(); node = rclpy.create_node('transport_check_sub')
got = []
node.create_subscription(Int64, 'transport_check', lambda m: got.append(m.data), 10)
t0 = time.monotonic()
while len(got) < 3 and time.monotonic() - t0 < 30:
    rclpy.spin_once(node, timeout_sec=0.1)
shm = sorted({l.split()[-1] for l in open('/proc/self/maps') if '/dev/shm/fastrtps' in l})
sockets = set()
for fd in os.listdir('/proc/self/fd'):
    try:
        target = os.readlink(f'/proc/self/fd/{fd}')
    except OSError:
        continue
    if target.startswith('socket:['):
        sockets.add(target[8:-1])
bound = set()
for line in open('/proc/self/net/udp').readlines()[1:]:
    fields = line.split()
    if fields[9] in sockets:
        bound.add(socket.inet_ntoa(struct.pack('<I', int(fields[1].split(':')[0], 16))))
print(repr((len(got), shm, sorted(bound))))
"""

_PUBLISHER = """
import time, rclpy
from std_msgs.msg import Int64
rclpy.init(); node = rclpy.create_node('transport_check_pub')
pub = node.create_publisher(Int64, 'transport_check', 10)
for i in range(600):
    pub.publish(Int64(data=i)); time.sleep(0.05)
"""


@pytest.mark.parametrize('discovery', ['profile', 'LOCALHOST'])
def test_the_graphs_participants_talk_udp_on_loopback_with_no_shared_memory(discovery):
    """Two processes with the graph's profile find each other and talk with no Fast DDS
    shared memory mapped and no UDP socket but on 127.0.0.1 (config/ros/fastdds.xml says why:
    a shared-memory port's health check stalled the loop). The control case: rmw's LOCALHOST
    mode, which puts its shared-memory transport in, so that the check can fail."""
    import ast
    env = dict(os.environ)
    if discovery == 'LOCALHOST':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    pub = subprocess.Popen([sys.executable, '-c', _PUBLISHER], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = subprocess.run([sys.executable, '-c', _SUBSCRIBER], env=env, capture_output=True,
                             text=True, timeout=90)
    finally:
        pub.kill()
        pub.wait()
    assert out.returncode == 0, out.stderr
    received, shm, bound = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    assert received >= 3
    if discovery == 'profile':
        assert shm == [] and bound == ['127.0.0.1'], (shm, bound)
    else:
        assert shm, shm


def test_the_writers_heartbeat_is_the_voters_persistence(config_dir, profile):
    """config/ros/fastdds.xml: a reliable writer's heartbeat every P control periods of
    Scenario 1 (50 ms): a reader that matches a flowing writer holds what arrives for one
    heartbeat at most, as long as the voter takes to vote a lane out."""
    import xml.etree.ElementTree as ET

    from admire_sim_ros.scenario import load_scenario
    from admire_sim_ros.voting import P
    ns = {'d': 'http://www.eprosima.com'}
    writer = ET.parse(profile).getroot().find('d:profiles/d:data_writer', ns)
    assert writer.get('is_default_profile') == 'true'
    period = writer.find('d:times/d:heartbeatPeriod', ns)
    seconds = int(period.find('d:sec', ns).text) + int(period.find('d:nanosec', ns).text) * 1e-9
    rate = load_scenario(config_dir / 'scenarios' / 'scenario1.yaml').control_rate
    assert seconds == pytest.approx(P / rate)


@pytest.mark.parametrize('typo', [False, True])
def test_fast_dds_reads_the_profile_without_an_error(tmp_path, profile, typo):
    """A node and a publisher made with the profile: Fast DDS parses it with no error (it
    checks every element: a misspelt one is reported, which the second case shows)."""
    if typo:
        misspelt = tmp_path / 'typo.xml'
        misspelt.write_text(profile.read_text().replace('heartbeatPeriod>', 'heartbeatPerod>'))
        profile = misspelt
    code = ('import rclpy; from std_msgs.msg import Int64; rclpy.init(); '
            'n = rclpy.create_node("profile_check"); n.create_publisher(Int64, "t", 10); '
            'print("made")')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, env=dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(
                             profile), ROS_AUTOMATIC_DISCOVERY_RANGE='OFF'))
    assert out.returncode == 0 and 'made' in out.stdout, out.stderr
    said = out.stdout + out.stderr                 # Fast DDS's log goes to stdout
    assert ('XMLPARSER' in said) == typo, said


def test_each_test_has_a_domain_of_its_own_that_no_parallel_worker_shares(monkeypatch):
    """The suite's domains (conftest.SuiteDomains): two workers' shares are disjoint and cover
    SUITE_DOMAINS; a domain a flight ran in stays out of turn for QUIET s, one a quick test
    used comes round again at once; with every domain quiet-pending, the one quiet soonest."""
    import conftest
    shares = [conftest.SuiteDomains(start=57, worker=w, workers=2) for w in (0, 1)]
    assert set(shares[0].domains).isdisjoint(shares[1].domains)
    assert set(shares[0].domains) | set(shares[1].domains) == set(conftest.SUITE_DOMAINS)
    assert shares[0].domains[:2] == [157, 159] and shares[1].domains[:2] == [158, 160]
    now = [1000.0]
    monkeypatch.setattr(conftest.time, 'monotonic', lambda: now[0])
    d = shares[0]
    first = d.take()
    d.give_back(first, lasted=5.0)                  # a flight: quiet for QUIET s
    rest = [d.take() for _ in range(len(d.domains) - 1)]
    assert first not in rest and len(set(rest)) == len(rest)
    for domain in rest[1:]:
        d.give_back(domain, lasted=0.01)            # quick tests: free at once
    now[0] += 1.0
    d.give_back(rest[0], lasted=5.0)                # quiet until 1031 (first: 1030)
    again = [d.take() for _ in range(len(d.domains) - 2)]
    assert first not in again and rest[0] not in again
    now[0] += 1.0
    for domain in again:
        d.give_back(domain, lasted=5.0)             # quiet until 1032
    now[0] += 1.0                                   # every domain pending: the soonest quiet
    assert [d.take(), d.take()] == [first, rest[0]]
    now[0] += conftest.QUIET                        # all quiet again: the next in turn
    assert d.take() == d.domains[(d.domains.index(rest[0]) + 1) % len(d.domains)]


def test_this_test_runs_in_the_domain_it_was_given(ros_domain):
    assert os.environ['ROS_DOMAIN_ID'] == str(ros_domain)
    assert ros_domain in __import__('conftest').SUITE_DOMAINS
