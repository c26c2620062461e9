"""The environment the benchmarks' ROS 2 processes run in (what scripts/env.sh sets for the
project's scripts): the venv as ament prefix, the graph's Fast DDS profile with discovery on
this machine (config/ros/fastdds.xml), a fresh random domain id so that runs do not meet each
other, logs under /tmp."""
import os
import random
import sys
from pathlib import Path

PROFILE = Path(__file__).resolve().parents[1] / 'config' / 'ros' / 'fastdds.xml'


def ros_env(log_dir: str) -> dict:
    """A copy of os.environ with those settings; log_dir is where ROS logs go. A profiles
    file of the caller's own is kept, with rmw's LOCALHOST discovery unless a range is set."""
    env = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix,
               ROS_DOMAIN_ID=str(random.randrange(100, 200)), ROS_LOG_DIR=log_dir)
    if env.get('FASTRTPS_DEFAULT_PROFILES_FILE', '') in ('', str(PROFILE)):
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SYSTEM_DEFAULT')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return env
