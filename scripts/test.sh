#!/usr/bin/env bash
# The test command: set up the environment (idempotent), then run the whole suite.
# Usage: scripts/test.sh [pytest arguments]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/bootstrap.sh"
source "$root/scripts/env.sh"
# A domain of its own for each run, so that parallel runs and other ROS graphs never mix.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 100 ))}"
export ROS_LOG_DIR="$(mktemp -d -t pftc-ros-log.XXXXXX)"
cd "$root"
# The linter first (ruff.toml: pyflakes, pycodestyle at 110 columns, import sorting, docstrings): a finding fails the run.
"$PFTC_VENV/bin/ruff" check --quiet . || { echo "scripts/test.sh: ruff found the above" >&2; exit 1; }
# Two workers, a test file's tests on one worker (module fixtures are computed once).
exec "$PFTC_VENV/bin/python" -m pytest -n 2 --dist loadfile "$@"
