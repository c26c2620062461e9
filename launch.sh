#!/usr/bin/env bash
# Run the paper's scenario through the ROS 2 node graph, as separate processes: viz bridge
# (rerun recording), recorder, fault injector, controller, sensors, actuators and plant (the
# clock owner, lockstep sim time). --compose runs plant, actuators, sensors and controller in
# one process instead (pftc-container: the paper's Unit 1) and the viz bridge with the recorder
# in another (Unit 2): the same nodes and topics, about twice as fast.
# Checks every node's parameters first (a refused launch starts nothing and writes nothing),
# stops every process at the end or on Ctrl-C, prints the metrics table and where the record
# is, and reports a node that died (with the end of its log) instead of hanging.
#
#   ./launch.sh [--scenario FILE] [--gains FILE] [--plant linear|sixdof] [--duration S]
#               [--flight-condition M0.6_h5000] [--mode lockstep|realtime] [--ns /name]
#               [--domain ID] [--out DIR] [--record FILE] [--rrd FILE] [--params FILE]
#               [--stall S] [--timeout S] [--respawn N] [--spawn] [--compose] [--lanes N]
#               [--flightgear [HOST:]PORT] [--rt-priority N]
# --flightgear [HOST:]PORT: also stream the flight to FlightGear (flightgear-bridge: its native
# FDM packets over UDP at 60 Hz of wall time to HOST, default 127.0.0.1; [::1]:PORT for IPv6),
# flown by: fgfs --fdm=external --native-fdm=socket,in,60,,PORT,udp. The bridge never holds the
# flight back (the plant does not wait for it; a packet that cannot go at once is dropped).
# --lanes N (1 default, 2, 3): N sensing-and-control lanes, each its own sensors and controller
# process (lane<i>/sensors, lane<i>/controller; with --compose each lane one process), fed by
# the one plant and voted per surface and period by the one actuators node (voting.Voter).
# --mode realtime: the plant steps on the wall clock (lockstep, the default: on the loop's
# answers). The loop's processes (plant, actuators, each lane's sensors and controller) then
# spin their executor under the real-time policy SCHED_FIFO at priority --rt-priority N (1 ...
# 99, default 20; 0: the default policy), where this user may (root, CAP_SYS_NICE, or `ulimit
# -r` >= N; otherwise launch.sh says so and runs them at the default), and the listeners and the
# fault injector run at nice 10: on a busy machine the loop gets the CPU first and meets its
# 10 ms period.
# --params FILE: the params file given instead of config/ros/graph.yaml; launch.sh's own options
# (and their defaults: --duration 20, --scenario, --mode, ...) are written after it and win.
# Outputs: a folder per run, reports/runs/<run>/ (run.npz, its sample stream run.samples,
# run.rrd, and the rosbag2 bag run_bag/); reports/run.npz, reports/run.rrd and reports/run_bag
# point at the latest run's. --out DIR: that folder instead (must not exist); --record / --rrd:
# those files (must not exist; the bag goes beside the record: <record>_bag/).
# --duration: simulated s (default 20; 0: until stopped with Ctrl-C or SIGTERM).
# --flight-condition: fly the linear plant at that grid point (a gain schedule follows it).
# --spawn: also open a rerun viewer. --stall (wall s, default 30): stop a graph whose simulated
# time has not advanced for that long (60 s at least before it first moves); --timeout
# (wall s, default 0 = none): a cap on the whole run. --respawn N: start a node that dies again,
# up to N times each, like ROS 2 launch's respawn (the fault injector, controller, sensors and
# actuators; not the plant, which is the flight, nor the recorder and viz bridge, whose files
# are the run's): the actuators continue from the surfaces where the plant has them, the
# controller bumplessly from them, the injector its book of faults. Without it (default 0) a
# node that dies stops the run. A run whose dead nodes all came back and that otherwise
# completed exits 0 and says which nodes were respawned; none is once the flight is over.
# Exit status: 0 a complete run; 1 a node failed or did not stop, the graph stalled or timed
# out, the actuators' watchdog tripped (realtime), or a recording is incomplete (a full disk
# included); 2 a usage or parameter error, or an output that cannot be written (nothing
# started); 3 the aircraft was lost (left the model's domain); 4 a complete run whose record
# marks periods flown on held or late stages (realtime); 130 interrupted (Ctrl-C, SIGTERM),
# 129 hung up (SIGHUP), the recordings complete up to the signal.
set -euo pipefail
# A script's background job starts with SIGINT ignored, and bash cannot trap a signal ignored
# on entry: start again with SIGINT at its default, so that Ctrl-C / kill -INT stop the graph.
sigign="$(awk '/^SigIgn:/ { print $2 }' /proc/$$/status 2>/dev/null || true)"
if [ -n "$sigign" ] && (( (16#$sigign >> 1) & 1 )) && [ -z "${PFTC_LAUNCH_REEXEC:-}" ]; then
  export PFTC_LAUNCH_REEXEC=1
  if command -v perl > /dev/null; then
    exec perl -e '$SIG{INT} = "DEFAULT"; exec @ARGV or die "launch.sh: $!\n"' bash "$0" "$@"
  fi
  exec python3 -c 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execvp("bash", ["bash"] + sys.argv[1:])' "$0" "$@"
fi
unset PFTC_LAUNCH_REEXEC
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
scenario=config/scenarios/scenario1.yaml
gains=
plant=linear
condition=
mode=lockstep
duration=20.0
ns=/
domain="${ROS_DOMAIN_ID:-}"
out=
record=
params=config/ros/graph.yaml
stall=30
timeout=0
rrd=
spawn=false
compose=false
respawn=0
lanes=1
flightgear=
rt_priority=
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }
die() { echo "launch.sh: $*" >&2; exit 2; }
value() { [ $# -ge 2 ] && [ -n "$2" ] || die "$1 needs a value (launch.sh --help)"; }
while [ $# -gt 0 ]; do
  case "$1" in
    --spawn) spawn=true; shift; continue ;;
    --compose) compose=true; shift; continue ;;
    -h|--help) usage; exit 0 ;;
    --scenario|--gains|--plant|--flight-condition|--mode|--duration|--ns|--domain|--out|--record|--params|--stall|--timeout|--rrd|--respawn|--lanes|--flightgear|--rt-priority)
      value "$@" ;;
    *) echo "launch.sh: unknown argument $1" >&2; usage >&2; exit 2 ;;
  esac
  case "$1" in
    --scenario) scenario="$2" ;;
    --gains) gains="$2" ;;
    --plant) plant="$2" ;;
    --flight-condition) condition="$2" ;;
    --mode) mode="$2" ;;
    --duration) duration="$2" ;;
    --ns) ns="$2" ;;
    --domain) domain="$2" ;;
    --out) out="$2" ;;
    --record) record="$2" ;;
    --params) params="$2" ;;
    --stall) stall="$2" ;;
    --timeout) timeout="$2" ;;
    --rrd) rrd="$2" ;;
    --respawn) respawn="$2" ;;
    --lanes) lanes="$2" ;;
    --flightgear) flightgear="$2" ;;
    --rt-priority) rt_priority="$2" ;;
  esac
  shift 2
done
case "$plant" in linear|sixdof) ;; *) die "--plant must be linear or sixdof, got '$plant'" ;; esac
case "$mode" in lockstep|realtime) ;; *) die "--mode must be lockstep or realtime, got '$mode'" ;; esac
# The default controller: the paper's Theorem 1 PFTC on the linear plant, the 6-DOF PFTC
# (bank and speed held, pftc_ros/synthesis/sixdof_loop.py) on the 6-DOF.
if [ -z "$gains" ]; then
  if [ "$plant" = sixdof ]; then gains=config/gains/sixdof_theorem1.json; else gains=config/gains/pftc_theorem1.json; fi
fi
[[ "$condition" =~ ^[A-Za-z0-9_.]*$ ]] || die "--flight-condition must name a grid point, e.g. M0.6_h5000"
[[ "$duration" =~ ^[0-9]{1,7}([.][0-9]*)?$ ]] && [ "${duration%%.*}" -le 1000000 ] || die "--duration must be simulated seconds written as digits, 0 ... 1000000 (e.g. 20 or 12.5; 0: until stopped), got '$duration'"
[[ "$duration" == *.* ]] || duration="$duration.0"
[[ "$stall" =~ ^[0-9]{1,9}$ ]] && [ "$stall" -ge 1 ] || die "--stall must be a whole number of seconds >= 1, got '$stall'"
[[ "$respawn" =~ ^[0-9]{1,3}$ ]] && [ "$((10#$respawn))" -le 100 ] || die "--respawn must be a whole number of restarts per node, 0 ... 100, got '$respawn'"
respawn=$((10#$respawn))
if [ -n "$rt_priority" ]; then
  [[ "$rt_priority" =~ ^[0-9]{1,2}$ ]] || die "--rt-priority must be a SCHED_FIFO priority 1 ... 99, or 0 for the default policy, got '$rt_priority'"
  [ "$mode" = realtime ] || die "--rt-priority applies to --mode realtime only (in lockstep the loop has no deadline)"
  rt_priority=$((10#$rt_priority))
fi
[[ "$lanes" =~ ^[1-3]$ ]] || die "--lanes must be 1, 2 or 3 (sensing-and-control lanes), got '$lanes'"
[[ "$timeout" =~ ^[0-9]{1,9}$ ]] || die "--timeout must be a whole number of seconds (0: none), got '$timeout'"
[ -z "$domain" ] || { [[ "$domain" =~ ^[0-9]{1,3}$ ]] && [ "$((10#$domain))" -le 232 ]; } || die "--domain must be a ROS domain id 0 ... 232, got '$domain'"
[ -z "$domain" ] || domain=$((10#$domain))
[[ "$ns" =~ ^/([A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*)?$ ]] || die "--ns must be a namespace such as /uav1, got '$ns'"
# --flightgear [HOST:]PORT: the port checked here, the host by the bridge (it must resolve)
fg_host=127.0.0.1; fg_port="$flightgear"
if [[ "$flightgear" =~ ^(\[([0-9A-Fa-f:.]+)\]|([A-Za-z0-9._-]+)):([0-9]+)$ ]]; then
  fg_host="${BASH_REMATCH[2]}${BASH_REMATCH[3]}"; fg_port="${BASH_REMATCH[4]}"
fi
if [ -n "$flightgear" ]; then
  [[ "$fg_port" =~ ^[0-9]{1,5}$ ]] && [ "$fg_port" -ge 1 ] && [ "$fg_port" -le 65535 ] || die "--flightgear must be [HOST:]PORT with a UDP port 1 ... 65535 (IPv6: [ADDRESS]:PORT), got '$flightgear'"
fi
for f in "$scenario" "$gains" "$params"; do
  [ -f "$root/$f" ] || [ -f "$f" ] || { [ -e "$f" ] && die "not a regular file: $f"; } || die "file not found: $f"
done
if [ "$lanes" -gt 1 ]; then
  case "$root$params" in *[[:space:]]*) die "--lanes needs file names without blanks (the lanes' ROS arguments)" ;; esac
fi
case "$scenario$gains$params$out$record$rrd" in *'"'*|*'\'*) die "file names with \" or \\ are not accepted" ;; esac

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
# From here a Ctrl-C / SIGTERM is noted and the run wound up in order; the commands that take a
# while run in the background (a script's background job ignores SIGINT), waited for.
interrupted=0 hangup=0
trap 'interrupted=1' INT TERM
# a terminal's hang-up (SIGHUP to the process group): wound up as SIGTERM, exit status 129; the
# terminal is gone, so what launch.sh says from here goes to the run's log folder (launch.log)
trap 'interrupted=1 hangup=1; exec >> "${logdir:-/dev/null}/launch.log" 2>&1' HUP
waitfor() {   # command...: run it to its end whatever signal comes meanwhile; its exit status
  "$@" &
  local pid=$! rc=0
  while :; do
    wait "$pid" && return 0 || rc=$?
    kill -0 "$pid" 2>/dev/null || return "$rc"
  done
}
export ROS_DOMAIN_ID="${domain:-$(( (RANDOM % 100) + 100 ))}"
run_id="$(date +%Y%m%d-%H%M%S)-$$"
# Where this run's outputs go: a folder of its own unless files are named; nothing that exists
# is overwritten (checked here, claimed once the graph's parameters have passed).
default_out=false
if [ -z "$out" ] && [ -z "$record" ] && [ -z "$rrd" ]; then out="reports/runs/$run_id"; default_out=true; fi
if [ -n "$out" ]; then
  [ ! -e "$out" ] || die "--out $out exists; every run gets a folder of its own"
  record="${record:-$out/run.npz}"; rrd="${rrd:-$out/run.rrd}"
fi
record="${record:-reports/runs/$run_id/run.npz}"; rrd="${rrd:-reports/runs/$run_id/run.rrd}"
case "$record" in *.npz) ;; *) die "--record must name an .npz file, got '$record'" ;; esac
case "$rrd" in *.rrd) ;; *) die "--rrd must name an .rrd file, got '$rrd'" ;; esac
samples="${record%.npz}.samples"
bag="${record%.npz}_bag"           # the recorder's rosbag2 bag (a folder), beside the record
for f in "$record" "$samples" "$rrd" "$bag"; do
  [ ! -e "$f" ] || die "$f exists; a run does not overwrite another's files (give another --record / --rrd / --out, or remove it)"
done
# ... and each can be created and written (not under a device or a file, not on a read-only
# mount): refused before anything is written, log/launch/latest left where it was
outputs_ok=0
waitfor "$PFTC_VENV/bin/python" -m pftc_ros.cli.run_outputs --check --record "$record" --rrd "$rrd" ${out:+--out "$out"} || outputs_ok=$?
if [ "$interrupted" -eq 1 ]; then echo "launch.sh: interrupted before the start; nothing started" >&2; exit $(( 130 - hangup )); fi
[ "$outputs_ok" -eq 0 ] || exit 2

logdir="$root/log/launch/$run_id"
mkdir -p "$logdir"
chmod 700 "$logdir"
export ROS_LOG_DIR="$logdir/ros"
progress="$logdir/progress"
# The run's secret: only the injector, the actuators and fault-inject (which read this 0600
# file) can sign fault requests and lists; log/launch/latest points at the newest run.
keyfile="$logdir/fault.key"
waitfor "$PFTC_VENV/bin/python" -c 'import sys; from admire_sim_ros.fault_auth import write_key; write_key(sys.argv[1])' "$keyfile"

# What the command line sets goes into a second params file, with node-specific sections: in a
# params file those take precedence over plain -p overrides, and a later file over an earlier.
# the recorder's respawn_grace: a node killed and respawned leaves its old endpoint in the graph
# until DDS sees it gone (a SIGKILLed node's left 20.0 s after the kill here, Fast DDS's lease)
grace=0.0; [ "$respawn" -gt 0 ] && grace=30.0
recorder_schedule=; [ "$plant" = sixdof ] && recorder_schedule=config/admire/aero_schedule.json
overrides="$logdir/overrides.yaml"
cat > "$overrides" <<YAML
/**:
  ros__parameters:
    scenario_file: "$scenario"
    mode: $mode
    key_file: "$keyfile"         # fault lists signed, flight messages tagged with it
/**/plant:
  ros__parameters:
    plant: "$plant"
    flight_condition: "$condition"
    duration: $duration
    autothrottle: $sixdof_pftc
    wait_for_subscribers: $lanes      # the sensors (one per lane), on aero_state
    listeners: 2                 # recorder, viz bridge, on telemetry: waited for, and never
                                 # more than 400 periods ahead of them
    progress_file: "$progress"
/**/controller:
  ros__parameters:
    gains_file: "$gains"
    model_file: "$controller_model"
    wait_for_subscribers: 1      # the actuators
/**/actuators:
  ros__parameters:
    lanes: $lanes                # the lanes voted (lane<i>/surface_commands when more than 1)
/**/recorder:
  ros__parameters:
    record_file: "$record"
    aero_schedule_file: "$recorder_schedule"   # the 6-DOF's criteria end the metrics
    respawn_grace: $grace        # a respawned node's old endpoint stays until DDS's lease ends
/**/viz_bridge:
  ros__parameters:
    record_file: "$rrd"
    spawn: $spawn
/**/flightgear_bridge:
  ros__parameters:
    host: "$fg_host"
    port: ${fg_port:-5500}
/**/fault_injector:
  ros__parameters:
    scenario_file: "$scenario"   # the injector owns the scenario's faults
    audit_file: "$logdir/fault_audit.log"
    book_file: "$logdir/fault_book.json"   # a restarted injector continues this run's book
YAML
common=(--ros-args --params-file "$params" --params-file "$overrides" -r "__ns:=$ns")
# Every node's parameters, checked before anything starts (no discovery: it meets nobody).
checked=0
fg_node=(); if [ -n "$flightgear" ]; then fg_node=(flightgear_bridge); fi
ROS_AUTOMATIC_DISCOVERY_RANGE=OFF waitfor "$PFTC_VENV/bin/pftc-container" --check plant actuators \
  sensors controller recorder fault_injector viz_bridge "${fg_node[@]}" "${common[@]}" > "$logdir/check.log" 2>&1 || checked=$?
if [ "$interrupted" -eq 1 ]; then
  echo "launch.sh: interrupted before the start; nothing started" >&2
  rm -rf "$logdir"
  exit $(( 130 - hangup ))
fi
if [ "$checked" -ne 0 ]; then
  echo "launch.sh: refused, nothing started:" >&2
  grep -v '^\[' "$logdir/check.log" | tail -n 5 >&2
  rm -rf "$logdir"
  exit 2
fi
# claim the outputs: created here exclusively (noclobber), so two runs never share a file; a
# claim that fails takes back the ones made before it
claimed=()
for f in "$record" "$samples" "$rrd"; do
  { mkdir -p "$(dirname "$f")" && ( set -o noclobber; : > "$f" ); } 2> /dev/null || { echo "launch.sh: $f was taken by another run meanwhile, or cannot be made" >&2; rm -f "${claimed[@]}"; rm -rf "$logdir"; exit 2; }
  claimed+=("$f")
done
mkdir "$bag" 2> /dev/null || { echo "launch.sh: $bag was taken by another run meanwhile, or cannot be made" >&2; rm -f "${claimed[@]}"; rm -rf "$logdir"; exit 2; }
ln -sfn "$logdir" "$root/log/launch/latest"
export PFTC_FAULT_KEY_FILE="$keyfile"

declare -A pids
export PFTC_DIE_WITH_PARENT=1     # a node ends when launch.sh does, even when it is killed
declare -A commands respawned
respawn_summary=""
declare -A rosargs
# Realtime: the loop's processes (plant, actuators, sensors, controllers; with --compose Unit 1
# and the lanes' containers) spin their executor under SCHED_FIFO at --rt-priority
# (admire_sim_ros.priority's LOOP_RT_PRIORITY by default; PFTC_RT_PRIORITY asks the node's main
# for it, which takes it for that thread only, not for the middleware's threads: see
# admire_sim_ros/priority.py), so that no process at the default policy takes the CPU from them
# when a period's answer is due; the kernel's real-time throttling (sched_rt_runtime_us, by
# default 0.95 s of each second at most) keeps a loop that spins from locking the machine.
# The processes with no deadline (the listeners and the fault injector) run at nice 10
# (BACKGROUND_NICE, which fault-inject and pftc-reference take too): they come last. The loop's
# processes start at nice 10 as well and take it back with the real-time priority once their
# nodes are built (PFTC_STARTUP_NICE), so that a respawned node's start-up does not take the
# CPU from the flight.
unset PFTC_RT_PRIORITY PFTC_STARTUP_NICE   # only the loop's processes get them (start below)
declare -A niceness rtprio
if [ "$mode" = realtime ]; then
  for name in unit2 viz_bridge recorder flightgear_bridge fault_injector; do niceness[$name]=10; done
  rt="${rt_priority:-20}"
  if [ "$rt" -gt 0 ] && ! "$PFTC_VENV/bin/python" -c 'import sys; from admire_sim_ros.priority import fifo_allowed; sys.exit(not fifo_allowed(int(sys.argv[1])))' "$rt" 2> /dev/null; then
    echo "launch.sh: the loop's processes run at the default scheduling policy: SCHED_FIFO $rt is not allowed for this user (it needs root, CAP_SYS_NICE or 'ulimit -r' >= $rt); on a busy machine periods may fly on held stages (--rt-priority 0: the default policy, without this line)" >&2
    rt=0
  fi
  if [ "$rt" -gt 0 ]; then   # started at nice 10 too, which they take back once built
    for name in unit1 plant actuators sensors controller lane1 lane2 lane3 \
        lane1_sensors lane1_controller lane2_sensors lane2_controller lane3_sensors lane3_controller; do
      rtprio[$name]=$rt; niceness[$name]=10
    done
  fi
fi
start() {   # name executable [arguments before --ros-args...]
  local name="$1" exe="$2"; shift 2
  commands[$name]="$exe $*"
  local args=("${common[@]}")
  # a lane's ROS arguments: words without blanks (checked)
  [ -z "${rosargs[$name]:-}" ] || read -r -a args <<< "${rosargs[$name]}"
  ${niceness[$name]:+nice -n "${niceness[$name]}"} ${rtprio[$name]:+env PFTC_RT_PRIORITY="${rtprio[$name]}" PFTC_STARTUP_NICE=10} "$PFTC_VENV/bin/$exe" "$@" "${args[@]}" > "$logdir/$name.log" 2>&1 &
  pids[$name]=$!
}
lane_args() {   # i: a lane's ROS arguments: its namespace, the aircraft's topics it takes
  # (and the operator's reference), its refusal counts, which the aircraft's recorder takes,
  # and its number in a params file of its own, given last: the graph's params file names
  # `lane` in the sensors' and the controller's own sections, which win over a `-p lane:=`
  local base="${ns%/}" numbered="$logdir/lane$1.yaml"
  printf '/**/sensors:\n  ros__parameters:\n    lane: %s\n/**/controller:\n  ros__parameters:\n    lane: %s\n' \
    "$1" "$1" > "$numbered"
  echo "--ros-args --params-file $params --params-file $overrides --params-file $numbered" \
    "-r __ns:=$base/lane$1" \
    "-r aero_state:=$base/aero_state -r surface_stages:=$base/surface_stages" \
    "-r surface_positions:=$base/surface_positions -r flight_condition:=$base/flight_condition" \
    "-r reference_command:=$base/reference_command -r flight_refusals:=$base/flight_refusals"
}
start_again() {   # name: its command again, its log continued
  local name="$1"
  local args=("${common[@]}")
  [ -z "${rosargs[$name]:-}" ] || read -r -a args <<< "${rosargs[$name]}"
  # shellcheck disable=SC2086  # the command's words, as start() was given them
  ${niceness[$name]:+nice -n "${niceness[$name]}"} ${rtprio[$name]:+env PFTC_RT_PRIORITY="${rtprio[$name]}" PFTC_STARTUP_NICE=10} "$PFTC_VENV/bin/"${commands[$name]} "${args[@]}" >> "$logdir/$name.log" 2>&1 &
  pids[$name]=$!
  respawned[$name]=$(( ${respawned[$name]:-0} + 1 ))
  respawn_summary+=" $name"
}
declare -A rcs
lanes_lost=""                   # the lanes' processes that died (the vote flies on)
stop() {   # name...: SIGTERM each, wait up to 10 s, then SIGKILL (and say so)
  local name
  for name in "$@"; do kill -TERM "${pids[$name]}" 2>/dev/null || true; done
  local i
  for ((i = 0; i < 200; i++)); do
    local alive=0
    for name in "$@"; do kill -0 "${pids[$name]}" 2>/dev/null && alive=1; done
    [ "$alive" -eq 0 ] && break
    sleep 0.05 || true
  done
  for name in "$@"; do
    if kill -0 "${pids[$name]}" 2>/dev/null; then
      # its threads' tracebacks first (ros.runner: faulthandler on SIGUSR1), into its log
      kill -USR1 "${pids[$name]}" 2>/dev/null || true
      sleep 0.5 || true
      echo "launch.sh: $name did not stop within 10 s of SIGTERM; killed (its threads' tracebacks, if it had started spinning: the end of its log)" >&2
      kill -KILL "${pids[$name]}" 2>/dev/null || true
    fi
    [ -n "${rcs[$name]:-}" ] && continue
    wait "${pids[$name]}" 2>/dev/null && rcs[$name]=0 || rcs[$name]=$?
  done
}
echo "launch.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, namespace $ns, $plant plant, $mode, $scenario, $gains; logs in $logdir"
if [ "$mode" = realtime ]; then
  if [ "$rt" -gt 0 ]; then loop_policy="under SCHED_FIFO priority $rt"; else loop_policy="at the default scheduling policy"; fi
  echo "launch.sh: realtime: the loop's executors $loop_policy, the listeners and the fault injector at nice 10"
fi
echo "launch.sh: fault key $keyfile (fault-inject finds it from here; elsewhere: export PFTC_FAULT_KEY_FILE=$keyfile, or --key-file)"
if [ -n "$flightgear" ]; then   # a listener of its own process (composed or not), never waited for
  echo "launch.sh: FlightGear packets to $fg_host:$fg_port at 60 Hz (fgfs --fdm=external --native-fdm=socket,in,60,,$fg_port,udp)"
fi
if [ "$compose" = true ]; then
  main=unit1; listeners=(unit2); others=(fault_injector)
  actuators_log=unit1; recorder_log=unit2
  start unit2 pftc-container viz_bridge recorder
  start fault_injector fault-injector
  if [ "$lanes" -eq 1 ]; then
    start unit1 pftc-container plant actuators sensors controller
  else
    for ((i = 1; i <= lanes; i++)); do      # each lane its own process: sensors and controller
      rosargs[lane$i]="$(lane_args "$i")"; others+=("lane$i")
      start "lane$i" pftc-container sensors controller
    done
    start unit1 pftc-container plant actuators
  fi
  if [ -n "$flightgear" ]; then listeners+=(flightgear_bridge); start flightgear_bridge flightgear-bridge; fi
else
  main=plant; listeners=(viz_bridge recorder); others=(fault_injector actuators)
  actuators_log=actuators; recorder_log=recorder
  start viz_bridge viz-bridge
  start recorder pftc-recorder
  if [ -n "$flightgear" ]; then listeners+=(flightgear_bridge); start flightgear_bridge flightgear-bridge; fi
  start fault_injector fault-injector
  if [ "$lanes" -eq 1 ]; then
    others+=(controller sensors)
    start controller pftc-controller
    start sensors admire-sensors
  else
    for ((i = 1; i <= lanes; i++)); do
      rosargs[lane${i}_controller]="$(lane_args "$i")"; rosargs[lane${i}_sensors]="$(lane_args "$i")"
      others+=("lane${i}_controller" "lane${i}_sensors")
      start "lane${i}_controller" pftc-controller
      start "lane${i}_sensors" admire-sensors
    done
  fi
  start actuators admire-actuators
  start plant admire-plant
fi

status=0
failed=()
t0=$EPOCHSECONDS
last_sim=""; last_advance=$t0; trips=0; flight_end=""
while :; do
  if [ "$interrupted" -eq 1 ]; then echo "launch.sh: interrupted; stopping the graph" >&2; status=$(( 130 - hangup )); break; fi
  now=$EPOCHSECONDS          # builtins only in this loop: a Ctrl-C kills child commands
  if ! kill -0 "${pids[$main]}" 2>/dev/null; then
    wait "${pids[$main]}" && rc=0 || rc=$?
    rcs[$main]=$rc
    if [ "$rc" -eq 3 ]; then
      echo "launch.sh: the aircraft was lost: $(grep -ho -m 1 'it left the model domain.*' "$logdir/$main.log")" >&2
      status=3
    elif [ "$rc" -ne 0 ]; then
      echo "launch.sh: the $main process exited with status $rc; its log:" >&2
      tail -n 20 "$logdir/$main.log" >&2; status=1; failed+=("$main")
    fi
    break
  fi
  if [ "$timeout" -gt 0 ] && [ $(( now - t0 )) -ge "$timeout" ]; then
    echo "launch.sh: stopped at the --timeout of $timeout s wall (simulated: ${last_sim:-0} s)" >&2
    status=1; break
  fi
  read -r sim _ state 2>/dev/null < "$progress" || { sim=""; state=""; }
  if [ -z "$flight_end" ] && { [ "$state" = finished ] || [ "$state" = lost ]; }; then
    flight_end="$EPOCHREALTIME"
  fi
  if [ "$sim" != "$last_sim" ]; then last_sim="$sim"; last_advance=$now; fi
  # start-up (discovery, every listener matched, the first period) may take longer than a
  # stall: 60 s at least until simulated time first moves
  allowed=$stall
  case "${sim:-0}" in 0|0.000) [ "$stall" -ge 60 ] || allowed=60 ;; esac
  if [ $(( now - last_advance )) -ge "$allowed" ]; then
    echo "launch.sh: stalled: simulated time has not advanced for $allowed s wall (at ${last_sim:-start-up, 0} s); the last lines of each log:" >&2
    for name in "$main" "${listeners[@]}" "${others[@]}"; do
      echo "--- $name" >&2; tail -n 3 "$logdir/$name.log" >&2
    done
    status=1; break
  fi
  for name in "${listeners[@]}" "${others[@]}"; do
    if ! kill -0 "${pids[$name]}" 2>/dev/null; then
      wait "${pids[$name]}" && rcs[$name]=0 || rcs[$name]=$?
      # not once the flight is over: the run is ending, a node started now would be stopped
      if [ -z "$flight_end" ] && [[ " ${others[*]} " == *" $name "* ]] && [ "${respawned[$name]:-0}" -lt "$respawn" ]; then
        echo "launch.sh: node '$name' died (exit status ${rcs[$name]}) at ${last_sim:-0} s simulated; respawning it ($(( ${respawned[$name]:-0} + 1 )) of $respawn)" >&2
        unset "rcs[$name]"
        start_again "$name"
        continue
      fi
      if [[ "$name" == lane* ]] && [[ " $lanes_lost " != *" $name "* ]]; then
        # a lane's process: the vote flies on without it (the run's end says so)
        lanes_lost+=" $name"
        echo "launch.sh: lane process '$name' died (exit status ${rcs[$name]}) at ${last_sim:-0} s simulated; the vote flies on without it" >&2
        failed+=("$name")
        continue
      fi
      [[ " $lanes_lost " == *" $name "* ]] && continue
      echo "launch.sh: node '$name' died (exit status ${rcs[$name]}); the end of its log ($logdir/$name.log):" >&2
      tail -n 20 "$logdir/$name.log" >&2
      status=1; failed+=("$name")
      break 2
    fi
  done
  sleep 0.05 || true      # a Ctrl-C kills the sleep; the trap then stops the graph
done
# winding up: a second Ctrl-C changes nothing (the stop below ends in 10 s per group at most)
trap '' INT HUP
# the actuators' watchdog while the aircraft flew (a trip after its end is no matter)
flight_end="${flight_end:-$EPOCHREALTIME}"
trips=$(awk -v end="$flight_end" '/actuator watchdog: no surface command/ {
  t = substr($2, 2, length($2) - 2); if (t + 0 < end + 0) n++ } END { print n + 0 }' \
  "$logdir/$actuators_log.log" 2>/dev/null || echo 0)
# the aircraft's side first, then the listeners (they drain what is on its way), so that they
# see everything that was sent
stop "$main" "${others[@]}"
stop "${listeners[@]}"
# a killed node's Fast DDS shared-memory segment (about 0.55 MB of RAM in /dev/shm) stays:
# removed now that the graph has ended (only files no live process holds)
shm_swept="$("$PFTC_VENV/bin/python" -m admire_sim_ros.ros.graph.dds_shm --if-any 2>&1 || true)"
[ -n "$shm_swept" ] && echo "launch.sh: $shm_swept" >&2
if [ "$status" -ne 130 ] && [ "$status" -ne 129 ]; then
  for name in "$main" "${listeners[@]}" "${others[@]}"; do
    rc="${rcs[$name]:-0}"
    if [ "$rc" -eq 4 ] && [ "$name" = "$recorder_log" ]; then
      # the recorder: periods flown on held or late stages (realtime), marked in the record
      marked=1
      continue
    fi
    if [ "$rc" -ne 0 ] && [ "$rc" -ne 3 ] && [[ ! " ${failed[*]} " == *" $name "* ]]; then
      echo "launch.sh: $name ended with exit status $rc; the end of its log:" >&2
      tail -n 10 "$logdir/$name.log" >&2
      [ "$status" -eq 0 ] && status=1
    fi
  done
fi
if [ "${trips:-0}" -gt 0 ]; then
  # realtime: the aircraft flew on held surfaces, a failed run; lockstep: simulated time waited
  # (a stall is the stall watchdog's), so it is said and no more
  echo "launch.sh: the actuators' watchdog tripped $trips time(s) during the flight ($mode):" >&2
  grep -h -m 6 'actuator watchdog' "$logdir/$actuators_log.log" | cut -c1-250 >&2
  [ "$mode" = realtime ] && [ "$status" -eq 0 ] && status=1
fi
if [ -n "$lanes_lost" ]; then
  # a lane is lost with any of its processes; the flight stands while one lane is left, as
  # redundant lanes are meant to make it (all lost: the surfaces held, a failed run)
  lost_lanes="$(for n in $lanes_lost; do echo "${n%%_*}"; done | sort -u | tr '\n' ' ')"
  n_lost="$(echo $lost_lanes | wc -w)"
  if [ "$n_lost" -lt "$lanes" ]; then
    echo "launch.sh: lane(s) lost in flight: ${lost_lanes% } (process(es)$lanes_lost died); the flight went on on the vote of the $((lanes - n_lost)) left" >&2
  else
    echo "launch.sh: every lane lost in flight ($lanes_lost died): no command after that, the surfaces held (exit status 1)" >&2
    [ "$status" -eq 0 ] && status=1
  fi
fi
if [ "${marked:-0}" -eq 1 ] && [ "$status" -eq 0 ]; then
  echo "launch.sh: the record marks periods flown on held or late stages (realtime): a complete flight, not a clean one (exit status 4)" >&2
  status=4
fi
if [ -s "$logdir/$recorder_log.log" ]; then grep -v '^\[\|^viz-bridge:' "$logdir/$recorder_log.log" || true; fi
# The recordings: each must be readable whatever happened; what a dead node left is recovered
# (the record from its sample stream, the rerun recording re-encoded) and the run is failed.
if ! waitfor "$PFTC_VENV/bin/python" -m pftc_ros.cli.run_outputs --record "$record" --rrd "$rrd" --bag "$bag" --scenario "$scenario"; then
  [ "$status" -eq 0 ] && status=1
fi
if [ "$default_out" = true ]; then
  ln -sfn "runs/$run_id" reports/latest
  [ -s "$record" ] && ln -sfn "runs/$run_id/run.npz" reports/run.npz
  [ -s "$rrd" ] && ln -sfn "runs/$run_id/run.rrd" reports/run.rrd
  [ -s "$bag/metadata.yaml" ] && ln -sfn "runs/$run_id/run_bag" reports/run_bag
fi
speed="$(grep -ho 'run: .* periods' "$logdir/$main.log" || true)"
if [ -n "$speed" ]; then echo "launch.sh: plant $speed"; fi
echo "launch.sh: run took $(( EPOCHSECONDS - t0 )) s wall; record: $record; rerun recording: $rrd (open it with: .venv/bin/rerun $rrd); rosbag2 bag: $bag; logs: $logdir"
ns_hint=""; [ "$ns" != "/" ] && ns_hint=" --ns $ns"
echo "launch.sh: inject a fault while it runs with: ROS_DOMAIN_ID=$ROS_DOMAIN_ID .venv/bin/fault-inject elevons outage --now$ns_hint (signed with $keyfile); audit log: $logdir/fault_audit.log"
if [ -n "$respawn_summary" ]; then
  echo "launch.sh: respawned (--respawn $respawn), once each time named:$respawn_summary" >&2
fi
echo "launch.sh: exit status $status"
exit "$status"
