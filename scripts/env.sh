# Sourced by the project's scripts: the environment the ROS 2 wheels and rerun expect.
# (bash; no side effects beyond exports.)
_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PFTC_VENV="${PFTC_VENV:-$_root/.venv}"
# ament_index lookups (get_package_share_directory) search the venv prefix, where the wheels
# and the project's packages install their share/ files. (The venv goes in front of both
# paths, once: sourced again, this file adds nothing.)
case "${AMENT_PREFIX_PATH:-}:" in
  "$PFTC_VENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$PFTC_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
export ROS_LOG_DIR="${ROS_LOG_DIR:-$_root/log/ros}"
# Fast DDS (Jazzy's 2.14 reads FASTRTPS_DEFAULT_PROFILES_FILE): the graph's profile - UDP on
# loopback, discovery on this machine, the writers' heartbeat period (config/ros/fastdds.xml
# says why) - unless the caller has a profiles file of their own. Discovery stays on this
# machine unless the caller says otherwise: through the graph's profile (SYSTEM_DEFAULT: the
# middleware's own settings), else rmw's LOCALHOST.
_profile="$_root/config/ros/fastdds.xml"
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] || [ "$FASTRTPS_DEFAULT_PROFILES_FILE" = "$_profile" ]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_profile"
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-SYSTEM_DEFAULT}"
else
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
fi
export RERUN_TELEMETRY_ENABLED="${RERUN_TELEMETRY_ENABLED:-false}"
case "$PATH:" in "$PFTC_VENV/bin:"*) ;; *) export PATH="$PFTC_VENV/bin:$PATH" ;; esac
unset _root _profile

# with_design_configs ARGS...: prints nothing; sets PFTC_ARGS to ARGS, plus every
# config/design/*.yaml and the 6-DOF PFTCs (config/design/sixdof/) when ARGS name no .yaml file (so options alone keep the default set).
with_design_configs() {
  PFTC_ARGS=("$@")
  local a
  for a in "$@"; do case "$a" in *.yaml|*.yml) return 0 ;; esac; done
  PFTC_ARGS+=(config/design/*.yaml config/design/sixdof/theorem1.yaml config/design/sixdof/theorem2.yaml
              config/design/sixdof/outages_theorem1.yaml)
}
