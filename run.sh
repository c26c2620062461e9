#!/usr/bin/env bash
# The main job. Sets up the environment (idempotent), then runs the offline design step of the
# paper: synthesises the Theorem 1 and Theorem 2 PFTCs and the baselines (nominal peak-to-peak,
# classical peak-to-peak on all vertices, LQ/H-infinity), certifies each, writes the gains files
# into config/gains/ and prints the certificates.
# Usage: ./run.sh [design config ...]   (default: every config/design/*.yaml)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$root/scripts/bootstrap.sh"
source "$root/scripts/env.sh"
cd "$root"
if [ "$#" -eq 0 ]; then set -- config/design/*.yaml; fi
exec "$PFTC_VENV/bin/pftc-design" "$@"
