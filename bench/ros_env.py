"""The environment the benchmarks' ROS 2 processes run in: what scripts/env.sh exports (the
venv as ament prefix, the graph's Fast DDS profile and discovery range: config/ros/fastdds.xml;
a profiles file of the caller's own is kept, with rmw's LOCALHOST unless a range is set),
taken from it, plus a fresh random domain id so that runs do not meet each other and logs
under `log_dir`."""
import os
import random
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: what bash itself sets in the environment it was given
BASH_OWN = ('_', 'SHLVL', 'PWD', 'OLDPWD')


def ros_env(log_dir: str) -> dict:
    """A copy of os.environ with those settings; log_dir is where ROS logs go."""
    base = dict(os.environ, PFTC_VENV=os.environ.get('PFTC_VENV', sys.prefix),
                ROS_DOMAIN_ID=str(random.randrange(100, 200)), ROS_LOG_DIR=log_dir)
    out = subprocess.run(['bash', '-c', 'source scripts/env.sh && env -0'], cwd=ROOT, env=base,
                         capture_output=True, text=True, timeout=60, check=True).stdout
    exported = dict(item.split('=', 1) for item in out.split('\0') if '=' in item)
    return base | {k: v for k, v in exported.items() if k not in BASH_OWN}
