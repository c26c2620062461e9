"""The FlightGear check's steps (scripts/flightgear_check.sh runs them; outside the test suite).

    flightgear_check.py wait     --telnet PORT [--timeout S]
    flightgear_check.py command  --telnet PORT LINE...
    flightgear_check.py params   --out FILE --packet-log FILE
    flightgear_check.py poll     --telnet PORT --out SAMPLES.csv --while-pid PID
                                 [--packets PACKETS.csv --shot-dir DIR --shot-at S [S ...]]
    flightgear_check.py compare  --samples SAMPLES.csv --packets PACKETS.csv --run DIR

FlightGear's property server (`fgfs --telnet=PORT`) answers `get /path` lines with
`/path = 'value' (type)`; all the gets of one sample go in one write, so FlightGear answers
them in one frame, from one state. `poll` reads the properties of PROPS again and again while
the launch runs, with the wall time before and after each read; `compare` matches each read
asked after the first packet (an earlier one may show FlightGear's own start) with the packet
FlightGear showed - of the packets the bridge sent in the WINDOW s before the read, the one
whose recorded state fits best (FlightGear takes packets once per frame, and a
software-rendered frame here takes seconds) - and prints, per quantity, the largest
difference between FlightGear's value and the recording's at that packet's simulated time, and
how old that packet was. Exit status 1 when a difference exceeds its tolerance (the float32
resolution of the packet's fields and FlightGear's printed digits, with margin).
"""
from __future__ import annotations

import argparse
import math
import os
import re
import socket
import sys
import time
from pathlib import Path

import numpy as np

#: (property, name in the table, unit, tolerance)
PROPS = (
    ('/position/altitude-ft', 'altitude', 'ft', 0.01),
    ('/orientation/pitch-deg', 'pitch', 'deg', 0.001),
    ('/orientation/roll-deg', 'roll', 'deg', 0.001),
    ('/orientation/heading-deg', 'heading', 'deg', 0.001),
    ('/velocities/airspeed-kt', 'calibrated airspeed', 'kt', 0.01),
    ('/orientation/side-slip-deg', 'sideslip', 'deg', 0.001),
    ('/velocities/speed-north-fps', None, 'ft/s', None),
    ('/velocities/speed-east-fps', None, 'ft/s', None),
    ('/velocities/speed-down-fps', None, 'ft/s', None),
)
#: the speed FlightGear holds, |(north, east, down)|, against the recorded true airspeed
SPEED = ('speed (NED velocity)', 'm/s', 0.01)
WINDOW = 20.0                    # s of wall time before a read in which its packet is looked for
FOOT, KNOT = 0.3048, 1852.0 / 3600.0
_REPLY = re.compile(r"(/[^\s=]+) = '([^']*)'")


class Props:
    """FlightGear's telnet property server."""

    def __init__(self, port: int, timeout: float = 120.0):
        self.sock = socket.create_connection(('127.0.0.1', port), timeout=timeout)
        self.buffer = ''

    def _read_until(self, done):
        while not done(self.buffer):
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError('FlightGear closed its property server')
            self.buffer += data.decode('utf-8', 'replace')

    def get(self, paths) -> dict:
        """{path: value string} of `paths`, read in one frame."""
        self.buffer = ''
        self.sock.sendall(''.join(f'get {p}\r\n' for p in paths).encode())
        self._read_until(lambda b: len(_REPLY.findall(b)) >= len(paths))
        return dict(_REPLY.findall(self.buffer))

    def command(self, line: str) -> str:
        """One command line (`set /path value`, `run screen-capture`); its answer."""
        self.buffer = ''
        self.sock.sendall(f'{line}\r\n'.encode())
        self._read_until(lambda b: '/> ' in b or '<completed>' in b)
        return self.buffer.strip()


def wait(port: int, timeout: float):
    """Until FlightGear's property server answers and its scenery has loaded."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            props = Props(port)
            if props.get(['/sim/sceneryloaded'])['/sim/sceneryloaded'] == 'true':
                print(f'flightgear_check: FlightGear ready after {time.monotonic() - t0:.0f} s')
                return 0
        except OSError:
            pass
        time.sleep(2.0)
    print(f'flightgear_check: FlightGear did not answer on port {port} within {timeout:g} s',
          file=sys.stderr)
    return 1


def write_params(out: str, packet_log: str):
    """config/ros/graph.yaml with the FlightGear bridge's packet_log set."""
    import yaml
    root = Path(__file__).resolve().parents[1]
    data = yaml.safe_load((root / 'config/ros/graph.yaml').read_text())
    data['/**/flightgear_bridge']['ros__parameters']['packet_log'] = packet_log
    Path(out).write_text(yaml.safe_dump(data, sort_keys=False))
    return 0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _sim_time(packets: str | None) -> float:
    """The simulated time of the latest packet in the bridge's packet log (-1: none yet)."""
    if not packets or not os.path.exists(packets):
        return -1.0
    with open(packets, 'rb') as f:
        f.seek(max(0, os.path.getsize(packets) - 200))
        lines = f.read().decode().strip().splitlines()
    try:
        return float(lines[-1].split(',')[1])
    except (IndexError, ValueError):
        return -1.0


def poll(args):
    """Read PROPS while the launch (pid) runs; a screenshot once the flight passes each of the
    shot_at times (simulated s)."""
    props = Props(args.telnet)
    names = [p for p, *_ in PROPS]
    shots = sorted(args.shot_at) if args.shot_dir else []
    if shots:
        props.command(f'set /sim/paths/screenshot-dir {args.shot_dir}')
    with open(args.out, 'w') as f:
        f.write('wall_sent_s,wall_received_s,' + ','.join(names) + '\n')
        while _alive(args.while_pid):
            t0 = time.time()
            values = props.get(names)
            t1 = time.time()
            f.write(f'{t0:.6f},{t1:.6f},' + ','.join(values[n] for n in names) + '\n')
            f.flush()
            t = _sim_time(args.packets)
            if shots and t >= shots[0]:
                shots.pop(0)
                answer = props.command('run screen-capture').replace('\r\n', ' ')
                print(f'flightgear_check: screenshot at {t:.2f} s simulated: {answer}')
    return 0


def _recording(run: Path) -> dict:
    """The run's recording per control period: t, pitch, roll, yaw (rad), V (m/s), beta (rad),
    altitude (m)."""
    from viz_bridge_ros.flight_log import read_scalars
    rec = np.load(run / 'run.npz')
    t_alt, alt = read_scalars(run / 'run.rrd')['flight/altitude']
    t = rec['t']
    return {'t': t, 'roll': rec['attitude'][:, 0], 'pitch': rec['attitude'][:, 1],
            'yaw': rec['attitude'][:, 2], 'V': rec['attitude'][:, 3], 'beta': rec['y'][:, 1],
            'altitude': np.interp(t, t_alt, alt)}


def expected(rec: dict, k: int) -> dict:
    """What FlightGear should show of period k of the recording, in its units."""
    from viz_bridge_ros.flightgear import calibrated_airspeed
    h, V = float(rec['altitude'][k]), float(rec['V'][k])
    return {'altitude': h / FOOT, 'pitch': math.degrees(rec['pitch'][k]),
            'roll': math.degrees(rec['roll'][k]),
            'heading': math.degrees(rec['yaw'][k]) % 360.0,
            'calibrated airspeed': calibrated_airspeed(V, h) / KNOT,
            'sideslip': math.degrees(rec['beta'][k]), SPEED[0]: V}


def shown(row: dict) -> dict:
    """What FlightGear showed in one sample, by the table's names."""
    out = {name: float(row[p]) for p, name, *_ in PROPS if name}
    out[SPEED[0]] = math.sqrt(sum(float(row[f'/velocities/speed-{a}-fps']) ** 2
                                  for a in ('north', 'east', 'down'))) * FOOT
    return out


def _differences(fg: dict, want: dict) -> dict:
    d = {n: fg[n] - want[n] for n in want}
    d['heading'] = (d['heading'] + 180.0) % 360.0 - 180.0
    return d


TOLERANCES = {name: tol for _, name, _, tol in PROPS if name} | {SPEED[0]: SPEED[2]}
UNITS = {name: unit for _, name, unit, _ in PROPS if name} | {SPEED[0]: SPEED[1]}


def _best_fit(fg, packets, rec, t0, t1):
    """(differences, packet wall time, its simulated time) of the packet sent in the WINDOW
    before the read whose recorded state fits FlightGear's best; None if none was sent."""
    near = packets[(packets[:, 0] >= t0 - WINDOW) & (packets[:, 0] <= t1)]
    best = None
    for wall, sim in near[::-1]:
        k = int(np.argmin(np.abs(rec['t'] - sim)))
        d = _differences(fg, expected(rec, k))
        score = max(abs(v) / TOLERANCES[n] for n, v in d.items())
        if best is None or score < best[0]:
            best = (score, d, wall, sim)
    return None if best is None else best[1:]


def compare(args):
    """Print the largest differences between FlightGear and the recording; 1 beyond tolerance."""
    import csv
    rec = _recording(Path(args.run))
    packets = np.loadtxt(args.packets, delimiter=',', skiprows=1, ndmin=2)
    with open(args.samples) as f:
        rows = list(csv.DictReader(f))
    fits = []
    for row in rows:
        t0, t1 = float(row['wall_sent_s']), float(row['wall_received_s'])
        if t0 < packets[0, 0]:
            continue                # it may show FlightGear's own start: not compared
        fit = _best_fit(shown(row), packets, rec, t0, t1)
        if fit is not None:
            d, wall, sim = fit
            fits.append({'d': d, 'sim': sim, 'age': t1 - wall, 'read': t1 - t0,
                         'flying': t1 <= packets[-1, 0]})
    if not fits:
        print('flightgear_check: no read of FlightGear came while packets were sent',
              file=sys.stderr)
        return 1
    sent = np.array([float(r['wall_sent_s']) for r in rows])
    early, late = int(np.sum(sent < packets[0, 0])), int(np.sum(sent > packets[-1, 0]))
    print(f'flightgear_check: {len(rows)} reads of FlightGear: {early} asked before the first '
          f'packet (they may show its own start: not compared), {len(rows) - early - late} '
          f'while the bridge sent packets, {late} after the last one; {len(fits)} compared (a '
          f'packet sent within {WINDOW:g} s before the read)')
    return _report(fits, len(packets))


def _report(fits, packets: int) -> int:
    sims, takes = [f['sim'] for f in fits], [f['read'] for f in fits]
    ages = [f['age'] for f in fits if f['flying']] or [math.nan]
    print(f'flightgear_check: {packets} packets sent; the states FlightGear showed are of '
          f'simulated time {min(sims):.2f} ... {max(sims):.2f} s')
    print(f'flightgear_check: a read took {min(takes):.2f} ... {max(takes):.2f} s wall '
          f'(FlightGear answers once per frame); while the bridge sent, the packet shown had '
          f'been sent {min(ages):.2f} ... {max(ages):.2f} s before the answer (median '
          f'{float(np.median(ages)):.2f} s)')
    worst = 0.0
    print(f'  {"quantity":<22} {"largest |FlightGear - recording|":>34}   tolerance')
    for name, tol in TOLERANCES.items():
        d = max(abs(f['d'][name]) for f in fits)
        worst = max(worst, d / tol)
        print(f'  {name:<22} {d:>30.6f} {UNITS[name]:<4}   {tol:g} {UNITS[name]}')
    ok = worst <= 1.0
    print('flightgear_check: ' + ('every quantity within its tolerance' if ok else
                                  'a difference beyond its tolerance'))
    return 0 if ok else 1


def main(argv=None):
    """The command line (the module's docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest='step', required=True)
    w = sub.add_parser('wait')
    w.add_argument('--telnet', type=int, required=True)
    w.add_argument('--timeout', type=float, default=900.0)
    c = sub.add_parser('command')
    c.add_argument('--telnet', type=int, required=True)
    c.add_argument('lines', nargs='+')
    m = sub.add_parser('params')
    m.add_argument('--out', required=True)
    m.add_argument('--packet-log', required=True)
    q = sub.add_parser('poll')
    q.add_argument('--telnet', type=int, required=True)
    q.add_argument('--out', required=True)
    q.add_argument('--while-pid', type=int, required=True)
    q.add_argument('--packets')
    q.add_argument('--shot-dir')
    q.add_argument('--shot-at', type=float, nargs='+', default=[12.0])
    r = sub.add_parser('compare')
    r.add_argument('--samples', required=True)
    r.add_argument('--packets', required=True)
    r.add_argument('--run', required=True)
    a = p.parse_args(argv)
    if a.step == 'wait':
        return wait(a.telnet, a.timeout)
    if a.step == 'command':
        props = Props(a.telnet)
        for line in a.lines:
            print(props.command(line).replace('\r\n', ' '))
        return 0
    if a.step == 'params':
        return write_params(a.out, a.packet_log)
    return poll(a) if a.step == 'poll' else compare(a)


if __name__ == '__main__':
    raise SystemExit(main())
