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
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '150')) % 230)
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


def _profiles_file(root, preset=None) -> str:
    env = {k: v for k, v in os.environ.items() if k != 'FASTRTPS_DEFAULT_PROFILES_FILE'}
    if preset is not None:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = preset
    return subprocess.run(['bash', '-c', 'source scripts/env.sh && '
                           'printf %s "$FASTRTPS_DEFAULT_PROFILES_FILE"'], cwd=root, env=env,
                          capture_output=True, text=True, timeout=30, check=True).stdout


def test_the_scripts_give_fast_dds_the_graphs_profile_unless_the_user_has_one(root, profile,
                                                                             tmp_path):
    assert Path(_profiles_file(root)) == profile
    own = str(tmp_path / 'mine.xml')
    assert _profiles_file(root, own) == own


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
