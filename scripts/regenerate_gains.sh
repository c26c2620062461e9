#!/usr/bin/env bash
# Regenerate the committed gains files config/gains/*.json from config/design/*.yaml.
# Usage: scripts/regenerate_gains.sh [-q] [design config ...]   (default: all of them)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/bootstrap.sh"
source "$root/scripts/env.sh"
cd "$root"
has_config=0
for a in "$@"; do case "$a" in *.yaml|*.yml) has_config=1 ;; esac; done
if [ "$has_config" -eq 0 ]; then set -- "$@" config/design/*.yaml; fi
exec "$PFTC_VENV/bin/pftc-design" "$@"
