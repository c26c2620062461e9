"""FlightGear's native FDM packet from the flight's state, and a UDP sender that never blocks
(ROS-free; the node is viz_bridge_ros.ros.flightgear_node).

The packet is FlightGear's `FGNetFDM` (src/Network/net_fdm.hxx, FG_NET_FDM_VERSION 24, the
version of FlightGear 2020.3): 408 bytes, every field in network byte order (big-endian), in
the order of FDM_FIELDS, with no padding between fields (the struct's own alignment puts none
there). FlightGear takes a datagram only when it is exactly that long and its version is 24.
Its units are FlightGear's own, per field: radians for angles and angular rates, metres for
the position's altitude, feet per second for the velocities and the climb rate, knots for the
calibrated airspeed, and normalised positions (-1 ... 1) for the control surfaces.

What the state gives the packet (`fdm_fields`):
- position: the 6-DOF's flat-earth NED position about a reference point (latitude and
  longitude of the NED origin, which lies at sea level: the altitude is -down). North and east
  are distances along the WGS-84 meridian and parallel through the reference point (their
  radii of curvature there); over the kilometres of a scenario the error is far below a metre.
  The linear plant (no position, no attitude) stays at the reference point at a fixed
  altitude, with no speed, pitched by its angle of attack, wings level and heading north (as
  the viz bridge draws it). agl is sent as -9999, which makes FlightGear take it from its own
  scenery.
- attitude: Euler roll, pitch and heading (the heading wrapped to [0, 2 pi)); alpha and beta.
- rates: FlightGear's fields are the Euler angles' rates, made from the body rates p, q, r
  (the heading's rate grows without bound as the pitch nears 90 deg: cos(pitch) is taken as
  at least 1e-6).
- speeds: the NED velocity and the body-axis velocity of the airspeed (no wind: the
  air-relative velocity), the climb rate, and the calibrated airspeed from the true airspeed
  in the model's ISA troposphere (admire_sim_ros.aircraft.sixdof.isa).
- surfaces, as fractions of the surface limit (25 deg), each clipped to -1 ... 1, trailing
  edge down positive as ADMIRE's (and FlightGear's) surfaces: `elevator` the pitch effort,
  half the four elevons' mean less the two canards' mean (a canard ahead of the centre of
  gravity pitches the other way); `left_aileron` half the left elevons' mean less the right
  ones' and `right_aileron` its negative (FlightGear animates elevator and ailerons apart:
  together they are the elevons); `rudder` half the right canard less the left one (the
  canards' differential part; ADMIRE's rudder is not one of the six surfaces).
- not in the telemetry, sent as 0: the accelerations, the stall warning, the slip ball,
  engines, tanks and wheels (their counts 0, so FlightGear leaves those properties alone).
"""
from __future__ import annotations

import errno
import math
import re
import socket
import struct
import time
from dataclasses import dataclass

#: FG_NET_FDM_VERSION of FlightGear 2020.3
FDM_VERSION = 24
#: sizeof(FGNetFDM), bytes
FDM_SIZE = 408
#: the most engines, tanks and wheels a packet holds
MAX_ENGINES, MAX_TANKS, MAX_WHEELS = 4, 4, 3

#: (field, struct code, count) in the packet's order: I uint32, i int32, d float64, f float32
FDM_FIELDS = (
    ('version', 'I', 1), ('padding', 'I', 1),
    ('longitude', 'd', 1), ('latitude', 'd', 1), ('altitude', 'd', 1),
    ('agl', 'f', 1), ('phi', 'f', 1), ('theta', 'f', 1), ('psi', 'f', 1), ('alpha', 'f', 1),
    ('beta', 'f', 1),
    ('phidot', 'f', 1), ('thetadot', 'f', 1), ('psidot', 'f', 1), ('vcas', 'f', 1),
    ('climb_rate', 'f', 1), ('v_north', 'f', 1), ('v_east', 'f', 1), ('v_down', 'f', 1),
    ('v_wind_body_north', 'f', 1), ('v_wind_body_east', 'f', 1), ('v_wind_body_down', 'f', 1),
    ('A_X_pilot', 'f', 1), ('A_Y_pilot', 'f', 1), ('A_Z_pilot', 'f', 1),
    ('stall_warning', 'f', 1), ('slip_deg', 'f', 1),
    ('num_engines', 'I', 1), ('eng_state', 'I', MAX_ENGINES), ('rpm', 'f', MAX_ENGINES),
    ('fuel_flow', 'f', MAX_ENGINES), ('fuel_px', 'f', MAX_ENGINES), ('egt', 'f', MAX_ENGINES),
    ('cht', 'f', MAX_ENGINES), ('mp_osi', 'f', MAX_ENGINES), ('tit', 'f', MAX_ENGINES),
    ('oil_temp', 'f', MAX_ENGINES), ('oil_px', 'f', MAX_ENGINES),
    ('num_tanks', 'I', 1), ('fuel_quantity', 'f', MAX_TANKS),
    ('num_wheels', 'I', 1), ('wow', 'I', MAX_WHEELS), ('gear_pos', 'f', MAX_WHEELS),
    ('gear_steer', 'f', MAX_WHEELS), ('gear_compression', 'f', MAX_WHEELS),
    ('cur_time', 'I', 1), ('warp', 'i', 1), ('visibility', 'f', 1),
    ('elevator', 'f', 1), ('elevator_trim_tab', 'f', 1), ('left_flap', 'f', 1),
    ('right_flap', 'f', 1), ('left_aileron', 'f', 1), ('right_aileron', 'f', 1),
    ('rudder', 'f', 1), ('nose_wheel', 'f', 1), ('speedbrake', 'f', 1), ('spoilers', 'f', 1),
)
_FIELDS = {name: (code, count) for name, code, count in FDM_FIELDS}
_STRUCT = struct.Struct('!' + ''.join(f'{count}{code}' for _, code, count in FDM_FIELDS))
assert _STRUCT.size == FDM_SIZE
_COUNTS = {'num_engines': MAX_ENGINES, 'num_tanks': MAX_TANKS, 'num_wheels': MAX_WHEELS}

FOOT = 0.3048                     # m
KNOT = 1852.0 / 3600.0            # m/s
#: agl that makes FlightGear compute the height above its own scenery
AGL_FROM_SCENERY = -9999.0
_WGS84_A = 6378137.0              # m, semi-major axis
_WGS84_E2 = 6.69437999014e-3      # first eccentricity squared


def encode_fdm(fields: dict) -> bytes:
    """The 408-byte packet of `fields` (name -> value, or a sequence for the arrays; a field not
    given is 0, `version` is FDM_VERSION unless given). ValueError naming a field that is not
    one of FDM_FIELDS, an array of the wrong length, an engine, tank or wheel count beyond the
    packet's arrays (FlightGear reads that many), or a value its type cannot hold."""
    unknown = sorted(set(fields) - set(_FIELDS))
    if unknown:
        raise ValueError(f'no such FGNetFDM field(s): {", ".join(unknown)} (accepted: '
                         f'{", ".join(_FIELDS)})')
    for name, most in _COUNTS.items():
        if not 0 <= int(fields.get(name, 0)) <= most:
            raise ValueError(f'{name} = {fields[name]}: 0 ... {most} accepted (the packet has '
                             f'{most})')
    values = []
    for name, code, count in FDM_FIELDS:
        value = fields.get(name, FDM_VERSION if name == 'version' else 0)
        if count == 1:
            values.append(value)
            continue
        value = list(value) if not isinstance(value, (int, float)) else [value] * count
        if len(value) != count:
            raise ValueError(f'{name}: {count} values expected, got {len(value)}')
        values.extend(value)
    try:
        return _STRUCT.pack(*values)
    except struct.error as exc:
        raise ValueError(f'a field does not fit its type: {exc}') from None


@dataclass(frozen=True)
class ReferencePoint:
    """Where the NED origin lies: geodetic latitude and longitude (rad), at sea level."""

    latitude: float
    longitude: float

    def __post_init__(self):
        if not (math.isfinite(self.latitude) and abs(self.latitude) <= 1.4):
            raise ValueError(f'reference latitude {self.latitude!r} rad: -1.4 ... 1.4 rad '
                             f'(+-80 deg) accepted')
        if not (math.isfinite(self.longitude) and abs(self.longitude) <= math.pi):
            raise ValueError(f'reference longitude {self.longitude!r} rad: -pi ... pi '
                             f'accepted')

    def geodetic(self, north: float, east: float) -> tuple[float, float]:
        """(latitude, longitude) rad of the point `north`, `east` m from the reference point,
        the longitude wrapped to [-pi, pi)."""
        s2 = math.sin(self.latitude) ** 2
        meridian = _WGS84_A * (1 - _WGS84_E2) / (1 - _WGS84_E2 * s2) ** 1.5
        normal = _WGS84_A / math.sqrt(1 - _WGS84_E2 * s2)
        lat = self.latitude + north / meridian
        lon = self.longitude + east / (normal * math.cos(self.latitude))
        return max(-math.pi / 2, min(math.pi / 2, lat)), (lon + math.pi) % (2 * math.pi) - math.pi


def calibrated_airspeed(true_airspeed: float, altitude: float) -> float:
    """Calibrated airspeed (m/s) of a true airspeed (m/s) at an altitude (m, clipped to the
    troposphere, 0 ... 11,000 m) in the model's ISA (subsonic: the impact pressure of an
    isentropic compression, read back at sea level)."""
    from admire_sim_ros.aircraft.sixdof import isa
    h = min(max(altitude, 0.0), 11000.0)
    rho, a = (float(v) for v in isa(h))
    rho0, a0 = (float(v) for v in isa(0.0))
    p, p0 = rho * a * a / 1.4, rho0 * a0 * a0 / 1.4
    mach = true_airspeed / a
    impact = p * ((1.0 + 0.2 * mach * mach) ** 3.5 - 1.0)
    return a0 * math.sqrt(5.0 * ((impact / p0 + 1.0) ** (2.0 / 7.0) - 1.0))


def euler_rates(roll, pitch, p, q, r) -> tuple[float, float, float]:
    """(roll, pitch, heading) rates (rad/s) of the body rates p, q, r (rad/s) at the attitude
    (rad); cos(pitch) is taken as at least 1e-6 in size."""
    sphi, cphi = math.sin(roll), math.cos(roll)
    ctheta = math.cos(pitch)
    ctheta = math.copysign(max(abs(ctheta), 1e-6), ctheta)
    turn = q * sphi + r * cphi
    return p + turn * math.sin(pitch) / ctheta, q * cphi - r * sphi, turn / ctheta


def body_to_ned(roll, pitch, yaw, v) -> tuple[float, float, float]:
    """A body-axis vector v (x forward, y right, z down) in NED axes (yaw-pitch-roll Euler
    angles, rad)."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    x, y, z = v
    return (ct * cp * x + (sf * st * cp - cf * sp) * y + (cf * st * cp + sf * sp) * z,
            ct * sp * x + (sf * st * sp + cf * cp) * y + (cf * st * sp - sf * cp) * z,
            -st * x + sf * ct * y + cf * ct * z)


def surface_fields(position, limit: float) -> dict:
    """FlightGear's surface fields of the six positions (rad: RC, LC, ROE, RIE, LIE, LOE) as
    the module's docstring maps them, fractions of `limit` (rad) clipped to -1 ... 1."""
    rc, lc, roe, rie, lie, loe = (float(v) for v in position)

    def norm(x):
        return max(-1.0, min(1.0, x / limit))
    elevons = (roe + rie + lie + loe) / 4.0
    aileron = norm(((lie + loe) - (roe + rie)) / 4.0)
    return {'elevator': norm((elevons - (rc + lc) / 2.0) / 2.0), 'left_aileron': aileron,
            'right_aileron': -aileron, 'rudder': norm((rc - lc) / 2.0)}


def fdm_fields(frame, reference: ReferencePoint, limit: float, linear_altitude: float,
               surfaces=None, unix_time=None) -> dict:
    """The packet's fields of one period's state (a messages.Frame, or anything with its
    attributes alpha, y, full_state, attitude, position_ned, airspeed; the module's docstring
    says what goes where). `surfaces`: the positions to show (rad, six; default the frame's);
    `unix_time`: cur_time (default now)."""
    alpha, beta = float(frame.alpha), float(frame.y[1])
    p, q, r = (float(v) for v in frame.y[2:5])
    if frame.full_state:
        roll, pitch, yaw = (float(v) for v in frame.attitude)
        north, east, down = (float(v) for v in frame.position_ned)
        V = float(frame.airspeed)
    else:                           # the linear plant: its attitude at a fixed position
        roll, pitch, yaw, north, east, down, V = 0.0, alpha, 0.0, 0.0, 0.0, -linear_altitude, 0.0
    lat, lon = reference.geodetic(north, east)
    body = (V * math.cos(alpha) * math.cos(beta), V * math.sin(beta),
            V * math.sin(alpha) * math.cos(beta))
    vn, ve, vd = body_to_ned(roll, pitch, yaw, body)
    rates = euler_rates(roll, pitch, p, q, r)
    fields = dict(
        longitude=lon, latitude=lat, altitude=-down, agl=AGL_FROM_SCENERY, phi=roll,
        theta=pitch, psi=yaw % (2 * math.pi), alpha=alpha, beta=beta, phidot=rates[0],
        thetadot=rates[1], psidot=rates[2],
        vcas=calibrated_airspeed(V, -down) / KNOT if V > 0 else 0.0, climb_rate=-vd / FOOT,
        v_north=vn / FOOT, v_east=ve / FOOT, v_down=vd / FOOT, v_wind_body_north=body[0] / FOOT,
        v_wind_body_east=body[1] / FOOT, v_wind_body_down=body[2] / FOOT,
        cur_time=int(time.time() if unix_time is None else unix_time) & 0xFFFFFFFF)
    fields.update(surface_fields(frame.position if surfaces is None else surfaces, limit))
    return fields


# --- the sender -------------------------------------------------------------------------------

_HOST = re.compile(r'[A-Za-z0-9._:%-]{1,253}')


def resolve(host: str, port: int) -> tuple:
    """(family, socket address) of `host` (an IPv4 or IPv6 address, or a name) and `port`;
    ValueError naming what was refused and what is accepted."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise ValueError(f'port {port!r}: a UDP port 1 ... 65535 accepted')
    if not isinstance(host, str) or not _HOST.fullmatch(host):
        raise ValueError(f'host {host!r}: an IPv4 or IPv6 address or a host name accepted '
                         f'(letters, digits, ".", "-", ":")')
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ValueError(f'host {host!r} does not resolve ({exc}); an IPv4 or IPv6 address or '
                         f'a resolvable host name accepted') from None
    family, _, _, _, address = infos[0]
    return family, address


class UdpSender:
    """Sends datagrams to one address from a non-blocking socket: a datagram the system cannot
    take at once (a full buffer: EAGAIN, ENOBUFS; no route; any other error of sendto) is
    dropped and counted by reason, never waited for. `sent` counts the datagrams handed to the
    system (UDP: whether anybody receives them is not known)."""

    def __init__(self, host: str, port: int, sock=None):
        self.family, self.address = resolve(host, port)
        self.sock = sock or socket.socket(self.family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sent = 0
        self.dropped = {}               # reason (errno name) -> count

    @property
    def dropped_total(self) -> int:
        """Datagrams dropped, all reasons."""
        return sum(self.dropped.values())

    def send(self, packet: bytes) -> bool:
        """True if the datagram went out, False if it was dropped (counted)."""
        try:
            self.sock.sendto(packet, self.address)
        except OSError as exc:
            reason = errno.errorcode.get(exc.errno, type(exc).__name__)
            self.dropped[reason] = self.dropped.get(reason, 0) + 1
            return False
        self.sent += 1
        return True

    def summary(self) -> str:
        """'N sent, M dropped (REASON: n, ...)'."""
        drops = ', '.join(f'{k}: {v}' for k, v in sorted(self.dropped.items()))
        return f'{self.sent} sent, {self.dropped_total} dropped' + (f' ({drops})' * bool(drops))

    def close(self):
        """Close the socket."""
        self.sock.close()
