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
