#!/usr/bin/env bash
# The FlightGear bridge checked against the real FlightGear (outside the test suite).
#
#   scripts/flightgear_check.sh [OUT_DIR]      (default log/flightgear/<run>)
#
# 1. Installs FlightGear from the distribution's packages if fgfs is missing (Debian 12:
#    flightgear 2020.3, with flightgear-data-base, about 1.8 GB; xvfb, xauth, dbus; as root).
# 2. Starts fgfs headless: Xvfb, software GL (Mesa llvmpipe), a D-Bus message bus of its own
#    (fgfs 2020.3 aborts without one), --fdm=external --native-fdm=socket,in,60,,FG_PORT,udp
#    and its telnet property server on FG_TELNET, near San Francisco airport (the bridge's
#    reference point), the helicopter view; waits until its scenery has loaded (the first start
#    also builds its navigation cache in OUT_DIR/../home: minutes).
# 3. Flies Scenario 1 on the 6-DOF through the graph: launch.sh --plant sixdof --flightgear
#    FG_PORT, the bridge logging every packet it sends (packet_log).
# 4. While it flies, reads FlightGear's own properties (altitude, pitch, roll, heading,
#    calibrated airspeed, sideslip, NED speed) again and again, and takes screenshots of its
#    window once the flight is past 5 s and 12 s (before and after Scenario 1's elevon outage
#    at 10 s), and one of the end (FlightGear holds the last packet).
# 5. Compares them with the recording (run.npz, run.rrd) and prints the largest differences
#    (scripts/flightgear_check.py says how a read is matched with its packet).
# Exit status: 0 every difference within its tolerance; 1 a difference beyond it, or a step
# failed; 2 FlightGear is missing and cannot be installed here. Ports: FG_PORT (5500) and
# FG_TELNET (5501) from the environment. Everything started is stopped at the end.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
fg_port="${FG_PORT:-5500}"
fg_telnet="${FG_TELNET:-5501}"
for p in "$fg_port" "$fg_telnet"; do
  [[ "$p" =~ ^[0-9]{1,5}$ ]] && [ "$p" -ge 1 ] && [ "$p" -le 65535 ] || {
    echo "flightgear_check: FG_PORT and FG_TELNET must be ports 1 ... 65535, got '$p'" >&2; exit 2; }
done
out="${1:-$root/log/flightgear/$(date +%Y%m%d-%H%M%S)}"
[ ! -e "$out" ] || { echo "flightgear_check: $out exists; give a new folder" >&2; exit 2; }
mkdir -p "$out"
out="$(cd "$out" && pwd)"
fgfs=/usr/games/fgfs
if [ ! -x "$fgfs" ] || ! command -v xvfb-run > /dev/null || ! command -v dbus-daemon > /dev/null; then
  if [ "$(id -u)" -ne 0 ] || ! command -v apt-get > /dev/null; then
    echo "flightgear_check: FlightGear is not installed; as root: apt-get install flightgear xvfb xauth dbus" >&2
    exit 2
  fi
  echo "flightgear_check: installing FlightGear (apt-get install flightgear xvfb xauth dbus)"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq flightgear xvfb xauth dbus > "$out/apt.log"
fi
"$root/scripts/bootstrap.sh"
source "$root/scripts/env.sh"
py="$PFTC_VENV/bin/python"
check="$root/scripts/flightgear_check.py"

# FlightGear's message bus: a D-Bus daemon of this check's own (any client may connect)
cat > "$out/bus.conf" <<'XML'
<!DOCTYPE busconfig PUBLIC "-//freedesktop//DTD D-Bus Bus Configuration 1.0//EN"
 "http://www.freedesktop.org/standards/dbus/1.0/busconfig.dtd">
<busconfig>
  <listen>unix:tmpdir=/tmp</listen>
  <policy context="default">
    <allow send_destination="*" eavesdrop="true"/>
    <allow eavesdrop="true"/>
    <allow own="*"/>
  </policy>
</busconfig>
XML
dbus-daemon --config-file="$out/bus.conf" --fork --print-address=3 --print-pid=4 \
  3> "$out/bus.address" 4> "$out/bus.pid"
bus_pid="$(cat "$out/bus.pid")"
# FlightGear, in a process group of its own (stopped as a whole at the end)
home="$(dirname "$out")/home"          # its settings and caches, kept between checks
mkdir -p "$home" "$out/screenshots"
DBUS_SESSION_BUS_ADDRESS="$(cat "$out/bus.address")" HOME="$home" \
  setsid xvfb-run -a -s "-screen 0 800x600x24" \
  env LIBGL_ALWAYS_SOFTWARE=1 "$fgfs" --fg-root=/usr/share/games/flightgear \
  --aircraft=c172p --fdm=external --native-fdm="socket,in,60,,$fg_port,udp" \
  --telnet="$fg_telnet" --lat=37.6189 --lon=-122.375 --altitude=9843 --heading=0 \
  --geometry=800x600 --timeofday=noon --disable-sound --disable-ai-traffic \
  --disable-real-weather-fetch --disable-terrasync --disable-splash-screen --disable-clouds3d \
  --disable-random-objects --disable-random-vegetation --disable-random-buildings \
  --prop:/sim/paths/screenshot-dir="$out/screenshots" > "$out/fgfs.log" 2>&1 &
fg_pid=$!
launch_pid=
cleanup() {
  [ -z "$launch_pid" ] || kill -TERM "$launch_pid" 2>/dev/null || true
  kill -TERM -- "-$fg_pid" 2>/dev/null || true
  sleep 2
  kill -KILL -- "-$fg_pid" 2>/dev/null || true
  kill -TERM "$bus_pid" 2>/dev/null || true
}
trap cleanup EXIT
echo "flightgear_check: fgfs started (process group $fg_pid; its log $out/fgfs.log); waiting for it"
"$py" "$check" wait --telnet "$fg_telnet" --timeout 1200
# the helicopter view: the aircraft from behind and above, the horizon level (its attitude shows)
"$py" "$check" command --telnet "$fg_telnet" 'set /sim/current-view/view-number 1' > /dev/null

# the flight, with the bridge's packet log
"$py" "$check" params --out "$out/params.yaml" --packet-log "$out/packets.csv"
"$root/launch.sh" --plant sixdof --flightgear "127.0.0.1:$fg_port" --out "$out/run" \
  --params "$out/params.yaml" --timeout 1800 > "$out/launch.log" 2>&1 &
launch_pid=$!
"$py" "$check" poll --telnet "$fg_telnet" --out "$out/samples.csv" --while-pid "$launch_pid" \
  --packets "$out/packets.csv" --shot-dir "$out/screenshots" --shot-at 5 12
rc=0; wait "$launch_pid" || rc=$?
launch_pid=
tail -n 4 "$out/launch.log"
[ "$rc" -eq 0 ] || { echo "flightgear_check: launch.sh exited with status $rc ($out/launch.log)" >&2; exit 1; }
# FlightGear holds the last packet: a second screenshot, of the flight's end
"$py" "$check" command --telnet "$fg_telnet" 'run screen-capture' > /dev/null || true
status=0
"$py" "$check" compare --samples "$out/samples.csv" --packets "$out/packets.csv" --run "$out/run" || status=$?
echo "flightgear_check: screenshots in $out/screenshots: $(ls "$out/screenshots" | tr '\n' ' ')"
exit "$status"
