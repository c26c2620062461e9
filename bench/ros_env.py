"""The environment the benchmarks' ROS 2 processes run in (what scripts/env.sh sets for the
project's scripts): the venv as ament prefix, localhost-only discovery, a fresh random domain
id so that runs do not meet each other, logs under /tmp."""
import os
import random
import sys


def ros_env(log_dir: str) -> dict:
    """A copy of os.environ with those settings; log_dir is where ROS logs go."""
    return dict(os.environ, AMENT_PREFIX_PATH=sys.prefix, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                ROS_DOMAIN_ID=str(random.randrange(100, 200)), ROS_LOG_DIR=log_dir)
