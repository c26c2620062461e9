#!/usr/bin/env bash
# Create (or refresh) the project's virtual environment in .venv and install the pinned
# dependencies and the project's own packages. Idempotent: a second run with nothing changed
# only compares two hashes and returns. Usage: scripts/bootstrap.sh  (PFTC_VENV overrides .venv)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${PFTC_VENV:-$root/.venv}"
packages=(admire_sim_ros pftc_ros fault_injector_ros viz_bridge_ros)
python="${PYTHON:-python3}"

if [ ! -x "$venv/bin/python" ]; then
  echo "bootstrap: creating virtual environment $venv" >&2
  "$python" -m venv "$venv"
fi

deps_hash=$(sha256sum "$root/requirements.txt" | cut -d' ' -f1)
if [ "$(cat "$venv/.deps_hash" 2>/dev/null)" != "$deps_hash" ]; then
  echo "bootstrap: installing pinned dependencies (requirements.txt)" >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$root/requirements.txt"
  echo "$deps_hash" > "$venv/.deps_hash"
fi

# pftc_interfaces (messages and services, rosidl + CMake) is built into the venv prefix with
# scikit-build-core; about 20 s, only when its files change.
if_hash=$(cd "$root" && find pftc_interfaces -type f -not -path '*/build/*' -print0 | sort -z \
  | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat "$venv/.interfaces_hash" 2>/dev/null)" != "$if_hash" ]; then
  echo "bootstrap: building pftc_interfaces (rosidl)" >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
    --no-build-isolation --force-reinstall "$root/pftc_interfaces"
  echo "$if_hash" > "$venv/.interfaces_hash"
fi

# The project's packages are installed (not editable) so that the ament index marker and the
# share/ files (config/ included: each package installs the parts it uses) land in the venv
# prefix as colcon would lay them out; reinstalled when any of their files or config/ changes.
src_hash=$(cd "$root" && find "${packages[@]}" config -type f -not -path '*/__pycache__/*' \
  -not -path '*.egg-info*' -not -path '*/build/*' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat "$venv/.src_hash" 2>/dev/null)" != "$src_hash" ]; then
  echo "bootstrap: installing the project's packages: ${packages[*]}" >&2
  args=()
  for p in "${packages[@]}"; do args+=("$root/$p"); done
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
    --force-reinstall --no-build-isolation "${args[@]}"
  # setuptools leaves build/ and *.egg-info beside the sources; they are not ours to keep.
  for p in "${packages[@]}"; do rm -rf "$root/$p/build" "$root/$p"/*.egg-info; done
  echo "$src_hash" > "$venv/.src_hash"
fi
