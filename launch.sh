#!/usr/bin/env bash
# Run the paper's scenario through the ROS 2 node graph, as separate processes: viz bridge
# (rerun recording), recorder, fault injector, controller, sensors, actuators and plant (the
# clock owner, lockstep sim time). --compose runs plant, actuators, sensors and controller in
# one process instead (pftc-container: the paper's Unit 1) and the viz bridge with the recorder
# in another (Unit 2): the same nodes and topics, about twice as fast.
# Stops every process at the end or on Ctrl-C, prints the metrics table and where the record
# is, and reports a node that died (with the end of its log) instead of hanging.
#
#   ./launch.sh [--scenario FILE] [--gains FILE] [--plant linear|sixdof] [--duration S]
#               [--flight-condition M0.6_h5000] [--ns /name] [--domain ID] [--record FILE]
#               [--params FILE] [--timeout S] [--rrd FILE] [--spawn] [--compose]
# --flight-condition: fly the linear plant at that grid point (a gain schedule follows it).
# --rrd: the rerun recording (default reports/run.rrd); --spawn: also open a rerun viewer.
# --timeout (wall s, default 300): give up on a graph that stops advancing.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
scenario=config/scenarios/scenario1.yaml
gains=
plant=linear
condition=
duration=20.0
ns=/
domain="${ROS_DOMAIN_ID:-}"
record=reports/run.npz
params=config/ros/graph.yaml
timeout=300
rrd=reports/run.rrd
spawn=false
compose=false
usage() { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) scenario="$2"; shift 2 ;;
    --gains) gains="$2"; shift 2 ;;
    --plant) plant="$2"; shift 2 ;;
    --flight-condition) condition="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --ns) ns="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --record) record="$2"; shift 2 ;;
    --params) params="$2"; shift 2 ;;
    --timeout) timeout="$2"; shift 2 ;;
    --rrd) rrd="$2"; shift 2 ;;
    --spawn) spawn=true; shift ;;
    --compose) compose=true; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "launch.sh: unknown argument $1" >&2; usage >&2; exit 2 ;;
  esac
done
case "$plant" in linear|sixdof) ;; *) echo "launch.sh: --plant must be linear or sixdof" >&2; exit 2 ;; esac
# The default controller: the paper's Theorem 1 PFTC on the linear plant, the 6-DOF PFTC
# (bank and speed held, pftc_ros/sixdof_loop.py) on the 6-DOF.
if [ -z "$gains" ]; then
  if [ "$plant" = sixdof ]; then gains=config/gains/sixdof_theorem1.json; else gains=config/gains/pftc_theorem1.json; fi
fi
[[ "$condition" =~ ^[A-Za-z0-9_.]*$ ]] || { echo "launch.sh: --flight-condition must name a grid point, e.g. M0.6_h5000" >&2; exit 2; }
[[ "$duration" =~ ^[0-9]+([.][0-9]*)?$ ]] || { echo "launch.sh: --duration must be a number of seconds" >&2; exit 2; }
[[ "$duration" == *.* ]] || duration="$duration.0"
for f in "$scenario" "$gains" "$params"; do
  [ -f "$root/$f" ] || [ -f "$f" ] || { echo "launch.sh: file not found: $f" >&2; exit 2; }
done

# A 6-DOF PFTC gains file (it carries the loop-as-flown certificate) flies the 6-DOF only, with
# its design model and the autothrottle it was certified with.
sixdof_pftc=false
gains_path="$gains"; [ -f "$gains_path" ] || gains_path="$root/$gains"
if grep -q '"loop_certificate"' "$gains_path"; then sixdof_pftc=true; fi
if [ "$sixdof_pftc" = true ] && [ "$plant" != sixdof ]; then
  echo "launch.sh: $gains is a 6-DOF PFTC: it flies the 6-DOF (--plant sixdof)" >&2; exit 2
fi
controller_model=config/admire/admire_linear.json
[ "$sixdof_pftc" = true ] && controller_model=config/admire/admire_sixdof_design.json

"$root/scripts/bootstrap.sh"
source "$root/scripts/env.sh"
cd "$root"
export ROS_DOMAIN_ID="${domain:-$(( (RANDOM % 100) + 100 ))}"
logdir="$root/log/launch/$(date +%Y%m%d-%H%M%S)-$$"
mkdir -p "$logdir"
chmod 700 "$logdir"
export ROS_LOG_DIR="$logdir/ros"
# The run's secret: only the injector, the actuators and fault-inject (which read this 0600
# file) can sign fault requests and lists; log/launch/latest points at the newest run.
keyfile="$logdir/fault.key"
"$PFTC_VENV/bin/python" -c 'import sys; from admire_sim_ros.fault_auth import write_key; write_key(sys.argv[1])' "$keyfile"
ln -sfn "$logdir" "$root/log/launch/latest"
export PFTC_FAULT_KEY_FILE="$keyfile"

# What the command line sets goes into a second params file, with node-specific sections: in a
# params file those take precedence over plain -p overrides, and a later file over an earlier.
overrides="$logdir/overrides.yaml"
cat > "$overrides" <<YAML
/**:
  ros__parameters:
    scenario_file: "$scenario"
/**/plant:
  ros__parameters:
    plant: "$plant"
    flight_condition: "$condition"
    duration: $duration
    autothrottle: $sixdof_pftc
    wait_for_subscribers: 3      # sensors, recorder, viz bridge
/**/controller:
  ros__parameters:
    gains_file: "$gains"
    model_file: "$controller_model"
    wait_for_subscribers: 3      # actuators, recorder, viz bridge
/**/actuators:
  ros__parameters:
    wait_for_subscribers: 2      # recorder, viz bridge
    key_file: "$keyfile"
/**/recorder:
  ros__parameters:
    record_file: "$record"
/**/viz_bridge:
  ros__parameters:
    record_file: "$rrd"
    spawn: $spawn
/**/fault_injector:
  ros__parameters:
    scenario_file: "$scenario"   # the injector owns the scenario's faults
    audit_file: "$logdir/fault_audit.log"
    key_file: "$keyfile"
YAML
common=(--ros-args --params-file "$params" --params-file "$overrides" -r "__ns:=$ns")
declare -A pids
start() {   # name executable [arguments before --ros-args...]
  local name="$1" exe="$2"; shift 2
  "$PFTC_VENV/bin/$exe" "$@" "${common[@]}" > "$logdir/$name.log" 2>&1 &
  pids[$name]=$!
}
stop_all() {
  local name
  for name in "${!pids[@]}"; do kill -INT "${pids[$name]}" 2>/dev/null || true; done
  for _ in $(seq 50); do
    local alive=0
    for name in "${!pids[@]}"; do kill -0 "${pids[$name]}" 2>/dev/null && alive=1; done
    [ "$alive" -eq 0 ] && break
    sleep 0.1
  done
  for name in "${!pids[@]}"; do kill -KILL "${pids[$name]}" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
interrupted=0
trap 'interrupted=1' INT TERM

echo "launch.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, namespace $ns, $plant plant, $scenario, $gains; logs in $logdir"
echo "launch.sh: fault key $keyfile (fault-inject finds it from here; elsewhere: export PFTC_FAULT_KEY_FILE=$keyfile, or --key-file)"
if [ "$compose" = true ]; then
  main=unit1; others=(unit2 fault_injector); recorder_log=unit2
  start unit2 pftc-container viz_bridge recorder
  start fault_injector fault-injector
  start unit1 pftc-container plant actuators sensors controller
else
  recorder_log=recorder
  start viz_bridge viz-bridge
  start recorder pftc-recorder
  start fault_injector fault-injector
  main=plant; others=(viz_bridge recorder fault_injector controller sensors actuators)
  start controller pftc-controller
  start sensors admire-sensors
  start actuators admire-actuators
  start plant admire-plant
fi

status=0
t0=$(date +%s)
while :; do
  if [ "$interrupted" -eq 1 ]; then echo "launch.sh: interrupted; stopping the graph" >&2; status=130; break; fi
  if ! kill -0 "${pids[$main]}" 2>/dev/null; then
    wait "${pids[$main]}" && rc=0 || rc=$?
    if [ "$rc" -ne 0 ]; then
      echo "launch.sh: the $main process exited with status $rc; its log:" >&2
      tail -n 20 "$logdir/$main.log" >&2; status=1
    fi
    break
  fi
  if [ $(( $(date +%s) - t0 )) -gt "$timeout" ]; then
    echo "launch.sh: no end after $timeout s wall; the last lines of each log:" >&2
    for name in "$main" "${others[@]}"; do
      echo "--- $name" >&2; tail -n 3 "$logdir/$name.log" >&2
    done
    status=1
    break
  fi
  for name in "${others[@]}"; do
    if ! kill -0 "${pids[$name]}" 2>/dev/null; then
      echo "launch.sh: node '$name' died; the end of its log ($logdir/$name.log):" >&2
      tail -n 20 "$logdir/$name.log" >&2
      status=1
      break 2
    fi
  done
  sleep 0.05 || true      # a Ctrl-C kills the sleep; the trap then stops the graph
done
stop_all
trap - INT TERM
grep -h "left the model domain" "$logdir/$main.log" >&2 || true
if [ -s "$logdir/$recorder_log.log" ]; then grep -v '^\[\|^viz-bridge:' "$logdir/$recorder_log.log" || true; fi
speed="$(grep -ho 'run: .* periods' "$logdir/$main.log" || true)"
if [ -n "$speed" ]; then echo "launch.sh: plant $speed"; fi
echo "launch.sh: run took $(( $(date +%s) - t0 )) s wall; record: $record; rerun recording: $rrd (open it with: .venv/bin/rerun $rrd); logs: $logdir"
ns_hint=""; [ "$ns" != "/" ] && ns_hint=" --ns $ns"
echo "launch.sh: inject a fault while it runs with: ROS_DOMAIN_ID=$ROS_DOMAIN_ID .venv/bin/fault-inject elevons outage --now$ns_hint (signed with $keyfile); audit log: $logdir/fault_audit.log"
exit "$status"
