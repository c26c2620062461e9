#!/usr/bin/env bash
# Regenerate the committed gains files config/gains/*.json from config/design/*.yaml.
# Usage: scripts/regenerate_gains.sh [-q] [design config ...]   (default: all of them)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/bootstrap.sh"
source "$root/scripts/env.sh"
cd "$root"
with_design_configs "$@"
exec "$PFTC_VENV/bin/pftc-design" "${PFTC_ARGS[@]}"
