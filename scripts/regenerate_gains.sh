#!/usr/bin/env bash
# Regenerate the committed gains files config/gains/*.json from config/design/*.yaml.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/bootstrap.sh"
source "$root/scripts/env.sh"
cd "$root"
exec "$PFTC_VENV/bin/pftc-design" config/design/*.yaml "$@"
