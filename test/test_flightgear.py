"""The FlightGear bridge's packets (viz_bridge_ros.flightgear), checked against a decoder of this
file written from FlightGear's documented layout alone: FGNetFDM of src/Network/net_fdm.hxx,
FG_NET_FDM_VERSION 24 (FlightGear 2020.3), network byte order. The anchors below are
offsetof() and sizeof() of that struct as gcc lays it out on x86-64 (the header's field list
compiled): the decoder's own offsets, counted from its field list, must meet them.

Also: the units of every field, the surfaces' mapping, a UDP round trip, refused hosts and
ports, drops counted instead of blocking (a full buffer, no route, a burst), and the node
itself in a graph (packets of the flight, the plant not waiting for it). launch.sh
--flightgear is tested in test_ros_processes.py (every launch.sh run is there)."""
import errno
import math
import os
import socket
import struct
import time

import numpy as np
import pytest

from viz_bridge_ros.flightgear import (
    FDM_SIZE,
    ReferencePoint,
    UdpSender,
    calibrated_airspeed,
    encode_fdm,
    euler_rates,
    fdm_fields,
    resolve,
    surface_fields,
)

# --- an independent decoder -------------------------------------------------------------------
#: net_fdm.hxx's members in order: (name, 'u32' | 'i32' | 'f64' | 'f32', count)
DOC = ([('version', 'u32', 1), ('padding', 'u32', 1)]
       + [(n, 'f64', 1) for n in ('longitude', 'latitude', 'altitude')]
       + [(n, 'f32', 1) for n in (
           'agl', 'phi', 'theta', 'psi', 'alpha', 'beta', 'phidot', 'thetadot', 'psidot', 'vcas',
           'climb_rate', 'v_north', 'v_east', 'v_down', 'v_wind_body_north', 'v_wind_body_east',
           'v_wind_body_down', 'A_X_pilot', 'A_Y_pilot', 'A_Z_pilot', 'stall_warning',
           'slip_deg')]
       + [('num_engines', 'u32', 1), ('eng_state', 'u32', 4)]
       + [(n, 'f32', 4) for n in ('rpm', 'fuel_flow', 'fuel_px', 'egt', 'cht', 'mp_osi', 'tit',
                                  'oil_temp', 'oil_px')]
       + [('num_tanks', 'u32', 1), ('fuel_quantity', 'f32', 4), ('num_wheels', 'u32', 1),
          ('wow', 'u32', 3)]
       + [(n, 'f32', 3) for n in ('gear_pos', 'gear_steer', 'gear_compression')]
       + [('cur_time', 'u32', 1), ('warp', 'i32', 1), ('visibility', 'f32', 1)]
       + [(n, 'f32', 1) for n in ('elevator', 'elevator_trim_tab', 'left_flap', 'right_flap',
                                  'left_aileron', 'right_aileron', 'rudder', 'nose_wheel',
                                  'speedbrake', 'spoilers')])
SIZES = {'u32': 4, 'i32': 4, 'f32': 4, 'f64': 8}
#: offsetof(FGNetFDM, member) and sizeof(FGNetFDM), gcc x86-64
ANCHORS = {'longitude': 8, 'agl': 32, 'phidot': 56, 'slip_deg': 116, 'num_engines': 120,
           'eng_state': 124, 'rpm': 140, 'oil_px': 268, 'num_tanks': 284, 'fuel_quantity': 288,
           'num_wheels': 304, 'wow': 308, 'gear_pos': 320, 'gear_compression': 344,
           'cur_time': 356, 'warp': 360, 'visibility': 364, 'elevator': 368, 'spoilers': 404}
SIZEOF = 408


def offsets() -> dict:
    """name -> (offset, kind, count), each member aligned to its own size (as the C struct)."""
    out, at = {}, 0
    for name, kind, count in DOC:
        size = SIZES[kind]
        at = (at + size - 1) // size * size
        out[name] = (at, kind, count)
        at += size * count
    return out


def _one(data: bytes, kind: str):
    if kind == 'u32':
        return int.from_bytes(data, 'big')
    if kind == 'i32':
        return int.from_bytes(data, 'big', signed=True)
    return struct.unpack('>d' if kind == 'f64' else '>f', data)[0]


def decode(packet: bytes) -> dict:
    """The fields of a packet, read at the layout's offsets, big-endian."""
    assert len(packet) == SIZEOF
    out = {}
    for name, (at, kind, count) in offsets().items():
        size = SIZES[kind]
        values = [_one(packet[at + i * size:at + (i + 1) * size], kind) for i in range(count)]
        out[name] = values[0] if count == 1 else values
    return out


def test_the_decoders_layout_meets_the_compiled_struct():
    table = offsets()
    assert {n: table[n][0] for n in ANCHORS} == ANCHORS
    last, kind, count = table['spoilers']
    assert last + SIZES[kind] * count == SIZEOF == FDM_SIZE


def _every_field() -> dict:
    """A distinct value for every field (exact in float32), arrays included."""
    values, i = {}, 0
    for name, kind, count in DOC:
        if name in ('version', 'padding', 'num_engines', 'num_tanks', 'num_wheels'):
            continue
        vals = []
        for _ in range(count):
            i += 1
            vals.append(i * 3 if kind in ('u32', 'i32') else i * 0.25 - 7.0)
        values[name] = vals[0] if count == 1 else vals
    values['warp'] = -3600
    values['latitude'] = 0.6565736659784948          # float64: not rounded on the wire
    values.update(num_engines=1, num_tanks=2, num_wheels=3)
    return values


def test_every_field_lands_at_its_documented_place_in_network_byte_order():
    fields = _every_field()
    packet = encode_fdm(fields)
    assert len(packet) == 408
    assert packet[:4] == bytes([0, 0, 0, 24])                   # version 24, big-endian
    got = decode(packet)
    assert got['version'] == 24 and got['padding'] == 0
    for name, value in fields.items():
        assert got[name] == value, name
    # a float64 field's bytes, most significant first
    at = offsets()['latitude'][0]
    assert packet[at:at + 8] == struct.pack('>d', 0.6565736659784948)


def test_the_encoder_refuses_what_flightgear_would_misread():
    with pytest.raises(ValueError, match=r"no such FGNetFDM field\(s\): altitude_ft"):
        encode_fdm({'altitude_ft': 1.0})
    # FlightGear reads num_engines entries of each engine array: more than 4 overruns them
    with pytest.raises(ValueError, match=r'num_engines = 5: 0 \.\.\. 4 accepted'):
        encode_fdm({'num_engines': 5})
    with pytest.raises(ValueError, match=r'num_wheels = -1'):
        encode_fdm({'num_wheels': -1})
    with pytest.raises(ValueError, match=r'rpm: 4 values expected, got 3'):
        encode_fdm({'rpm': [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match='does not fit its type'):
        encode_fdm({'cur_time': -1})


# --- what the state puts into the packet --------------------------------------------------------

class _Frame:
    """The attributes fdm_fields reads of a messages.Frame."""

    def __init__(self, full_state=True, alpha=0.08, beta=0.01, pqr=(0.0, 0.0, 0.0),
                 attitude=(0.0, 0.08, 0.0), ned=(0.0, 0.0, -3000.0), airspeed=148.0,
                 position=(0.0,) * 6):
        self.full_state, self.alpha, self.attitude = full_state, alpha, attitude
        self.y = np.array([alpha - 0.065, beta, *pqr])
        self.position_ned, self.airspeed, self.position = ned, airspeed, np.array(position)


REF = ReferencePoint(math.radians(37.6189), math.radians(-122.375))
LIMIT = math.radians(25.0)


def _haversine(lat1, lon1, lat2, lon2, radius=6371008.8):
    a = (math.sin((lat2 - lat1) / 2) ** 2
         + math.cos(lat1) * math.cos(lat2) * math.sin((lon2 - lon1) / 2) ** 2)
    return 2 * radius * math.asin(math.sqrt(a))


def test_position_is_geodetic_about_the_reference_point_in_radians_and_metres():
    f = decode(encode_fdm(fdm_fields(_Frame(ned=(0.0, 0.0, -4321.5)), REF, LIMIT, 3000.0)))
    assert f['latitude'] == REF.latitude and f['longitude'] == REF.longitude
    assert f['altitude'] == 4321.5                             # m above sea level: -down
    assert f['agl'] == -9999.0                                 # FlightGear's scenery decides
    for north, east in ((2000.0, 0.0), (0.0, -3000.0), (15000.0, 12000.0)):
        f = decode(encode_fdm(fdm_fields(_Frame(ned=(north, east, -3000.0)), REF, LIMIT, 0.0)))
        # a sphere's distance: the ellipsoid's differs by well under 1 %
        d = _haversine(REF.latitude, REF.longitude, f['latitude'], f['longitude'])
        assert d == pytest.approx(math.hypot(north, east), rel=0.006)
        assert math.copysign(1, f['latitude'] - REF.latitude) == math.copysign(1, north) or \
            north == 0
        assert math.copysign(1, f['longitude'] - REF.longitude) == math.copysign(1, east) or \
            east == 0
    # across the antimeridian the longitude wraps
    far_east = ReferencePoint(0.0, math.pi - 1e-7)
    lat, lon = far_east.geodetic(0.0, 5000.0)
    assert -math.pi <= lon < -math.pi + 1e-3


def test_attitude_rates_and_speeds_in_flightgears_units():
    V, alpha, beta = 150.0, 0.1, 0.02
    frame = _Frame(alpha=alpha, beta=beta, attitude=(0.2, 0.3, -0.5), pqr=(0.01, 0.02, 0.03),
                   ned=(0.0, 0.0, 0.0), airspeed=V)
    f = decode(encode_fdm(fdm_fields(frame, REF, LIMIT, 0.0)))
    assert f['phi'] == pytest.approx(0.2, abs=1e-7) and f['theta'] == pytest.approx(0.3, abs=1e-7)
    assert f['psi'] == pytest.approx(2 * math.pi - 0.5, abs=1e-6)     # heading in [0, 2 pi)
    assert f['alpha'] == pytest.approx(alpha, abs=1e-7)
    assert f['beta'] == pytest.approx(beta, abs=1e-7)
    # body-axis airspeed in ft/s: its length is V
    body = np.array([f['v_wind_body_north'], f['v_wind_body_east'], f['v_wind_body_down']])
    assert np.linalg.norm(body) * 0.3048 == pytest.approx(V, rel=1e-6)
    assert body[2] / body[0] == pytest.approx(math.tan(alpha), rel=1e-5)
    ned = np.array([f['v_north'], f['v_east'], f['v_down']])
    assert np.linalg.norm(ned) * 0.3048 == pytest.approx(V, rel=1e-6)
    assert f['climb_rate'] == pytest.approx(-f['v_down'], rel=1e-6)
    # at sea level the calibrated airspeed is the true one, in knots
    assert f['vcas'] == pytest.approx(V / (1852 / 3600), rel=1e-6)
    # Euler rates: wings level, the pitch rate is q; banked 90 deg, q turns the heading
    assert euler_rates(0.0, 0.0, 0.0, 0.05, 0.0) == pytest.approx((0.0, 0.05, 0.0))
    assert euler_rates(math.pi / 2, 0.0, 0.0, 0.05, 0.0) == pytest.approx((0.0, 0.0, 0.05))
    assert all(math.isfinite(v) for v in euler_rates(0.0, math.pi / 2, 0.1, 0.1, 0.1))


def test_calibrated_airspeed_is_below_the_true_one_at_altitude():
    from admire_sim_ros.aircraft.sixdof import isa
    tas, h = 148.0, 5000.0
    cas = calibrated_airspeed(tas, h)
    eas = tas * math.sqrt(float(isa(h)[0]) / float(isa(0.0)[0]))
    # compressibility puts CAS a little above EAS at Mach 0.46
    assert eas < cas < eas * 1.02
    assert calibrated_airspeed(tas, 0.0) == pytest.approx(tas, rel=1e-12)


def test_surfaces_map_to_elevator_ailerons_and_rudder_as_fractions_of_the_limit():
    d = math.radians(5.0)
    # RC, LC, ROE, RIE, LIE, LOE; trailing edge down positive
    assert surface_fields([0, 0, 2 * d, 2 * d, 2 * d, 2 * d], LIMIT) == pytest.approx(
        {'elevator': 0.2, 'left_aileron': 0.0, 'right_aileron': 0.0, 'rudder': 0.0})
    # canards trailing edge down pitch the nose up: the elevator the other way
    assert surface_fields([2 * d, 2 * d, 0, 0, 0, 0], LIMIT)['elevator'] == pytest.approx(-0.2)
    # left elevons down, right up: a roll to the right, the left aileron down
    s = surface_fields([0, 0, -d, -d, d, d], LIMIT)
    assert s == pytest.approx({'elevator': 0.0, 'left_aileron': 0.2, 'right_aileron': -0.2,
                               'rudder': 0.0})
    assert surface_fields([d, -d, 0, 0, 0, 0], LIMIT)['rudder'] == pytest.approx(0.2)
    # clipped to the fields' range
    s = surface_fields([0, 0, -1.0, -1.0, 1.0, 1.0], math.radians(10.0))
    assert s['left_aileron'] == 1.0 and s['right_aileron'] == -1.0
    f = decode(encode_fdm(fdm_fields(_Frame(position=[0, 0, 2 * d, 2 * d, 2 * d, 2 * d]), REF,
                                     LIMIT, 0.0)))
    assert f['elevator'] == pytest.approx(0.2, abs=1e-7)


def test_the_linear_plant_shows_its_attitude_at_a_fixed_position():
    frame = _Frame(full_state=False, alpha=0.09, beta=0.02, pqr=(0.1, 0.2, 0.3),
                   attitude=(0.0, 0.0, 0.0), ned=(0.0, 0.0, 0.0), airspeed=0.0)
    f = decode(encode_fdm(fdm_fields(frame, REF, LIMIT, 3000.0)))
    assert (f['latitude'], f['longitude'], f['altitude']) == (REF.latitude, REF.longitude,
                                                              3000.0)
    assert f['theta'] == pytest.approx(0.09, abs=1e-7) and f['phi'] == 0.0 and f['psi'] == 0.0
    assert f['beta'] == pytest.approx(0.02, abs=1e-7)
    assert f['vcas'] == 0.0 and f['v_north'] == 0.0 and f['climb_rate'] == 0.0
    assert f['thetadot'] == pytest.approx(0.2, abs=1e-7)


def test_the_reference_point_is_checked():
    with pytest.raises(ValueError, match=r'latitude 1\.5 rad: -1\.4 \.\.\. 1\.4 rad'):
        ReferencePoint(1.5, 0.0)
    with pytest.raises(ValueError, match='longitude nan'):
        ReferencePoint(0.0, float('nan'))


# --- the sender -----------------------------------------------------------------------------------

def _receiver(family=socket.AF_INET, host='127.0.0.1'):
    sock = socket.socket(family, socket.SOCK_DGRAM)
    sock.bind((host, 0))
    sock.settimeout(5.0)
    return sock


def test_a_packet_goes_through_udp_intact():
    rx = _receiver()
    sender = UdpSender('127.0.0.1', rx.getsockname()[1])
    fields = fdm_fields(_Frame(ned=(100.0, -50.0, -3500.0), attitude=(0.1, 0.2, 0.3)), REF,
                        LIMIT, 0.0, unix_time=1_700_000_000)
    try:
        assert sender.send(encode_fdm(fields))
        data, _ = rx.recvfrom(4096)
    finally:
        sender.close()
        rx.close()
    assert len(data) == 408                 # one datagram, exactly the struct: FlightGear's test
    got = decode(data)
    assert got['altitude'] == 3500.0 and got['cur_time'] == 1_700_000_000
    assert got['latitude'] == fields['latitude'] and got['longitude'] == fields['longitude']
    assert got['phi'] == pytest.approx(0.1, abs=1e-7)
    assert sender.sent == 1 and sender.dropped_total == 0


def test_ipv6_and_host_names_resolve():
    rx = _receiver()
    sender = UdpSender('localhost', rx.getsockname()[1])
    sender.close()
    rx.close()
    if not socket.has_ipv6:
        pytest.skip('no IPv6 here')
    try:
        rx = _receiver(socket.AF_INET6, '::1')
    except OSError:
        pytest.skip('no IPv6 loopback here')
    sender = UdpSender('::1', rx.getsockname()[1])
    try:
        assert sender.send(b'x' * 408) and len(rx.recvfrom(4096)[0]) == 408
    finally:
        sender.close()
        rx.close()


@pytest.mark.parametrize('host, port, message', [
    ('127.0.0.1', 0, r'port 0: a UDP port 1 \.\.\. 65535 accepted'),
    ('127.0.0.1', 65536, r'port 65536'),
    ('127.0.0.1', '5500', r"port '5500'"),
    ('127.0.0.1', True, r'port True'),
    ('', 5500, r"host '': an IPv4 or IPv6 address or a host name accepted"),
    ('fg host', 5500, r"host 'fg host'"),
    ('x' * 300, 5500, r'host'),
    ('1.2.3.4; rm -rf', 5500, r'host'),
    ('256.256.256.256.invalid', 5500, r"host '256\.256\.256\.256\.invalid' does not resolve"),
])
def test_bad_hosts_and_ports_are_refused_naming_them(host, port, message):
    with pytest.raises(ValueError, match=message):
        resolve(host, port)


class _FullSocket:
    """A socket whose sendto fails as the system's would: a full buffer, no route."""

    def __init__(self, errors):
        self.errors = list(errors)

    def setblocking(self, flag):
        assert flag is False

    def sendto(self, data, address):
        err = self.errors.pop(0)
        if err is not None:
            raise OSError(err, os.strerror(err)) if err != errno.EAGAIN else BlockingIOError(
                err, os.strerror(err))
        return len(data)

    def close(self):
        pass


def test_a_packet_the_system_cannot_take_is_dropped_and_counted_never_raised():
    sender = UdpSender('127.0.0.1', 5500, sock=_FullSocket(
        [errno.EAGAIN, None, errno.ENOBUFS, errno.EAGAIN, errno.ENETUNREACH, None]))
    sent = [sender.send(b'p' * 408) for _ in range(6)]
    assert sent == [False, True, False, False, False, True]
    assert sender.dropped == {'EAGAIN': 2, 'ENOBUFS': 1, 'ENETUNREACH': 1}
    assert sender.sent == 2 and sender.summary() == \
        '2 sent, 4 dropped (EAGAIN: 2, ENETUNREACH: 1, ENOBUFS: 1)'


def test_an_address_the_system_refuses_costs_a_count_not_an_error():
    """The broadcast address without SO_BROADCAST: sendto fails at once (EACCES); a real
    socket, no fake."""
    sender = UdpSender('255.255.255.255', 5500)
    try:
        assert [sender.send(b'p' * 408) for _ in range(3)] == [False] * 3
    finally:
        sender.close()
    assert sender.sent == 0 and sender.dropped == {'EACCES': 3}


def test_a_burst_to_a_receiver_that_does_not_read_never_blocks():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    rx.bind(('127.0.0.1', 0))
    sender = UdpSender('127.0.0.1', rx.getsockname()[1])
    sender.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
    packet = b'b' * 408
    t0 = time.monotonic()
    for _ in range(20000):
        sender.send(packet)
    elapsed = time.monotonic() - t0
    rx.setblocking(False)
    received = 0
    try:
        while True:
            rx.recv(4096)
            received += 1
    except BlockingIOError:
        pass
    sender.close()
    rx.close()
    assert sender.sent + sender.dropped_total == 20000
    assert received < 20000              # the receiver's buffer overflowed: the kernel dropped
    assert elapsed < 10.0, f'20,000 sends took {elapsed:.1f} s'


# --- the node -----------------------------------------------------------------------------------

def _node_params(**values):
    from rclpy.parameter import Parameter
    values.setdefault('allow_unauthenticated', True)
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.mark.parametrize('params, message', [
    ({'port': 0}, "parameter 'port'"),
    ({'port': 70000}, "parameter 'port'"),
    ({'host': 'fg host'}, "parameter host/port: host 'fg host': an IPv4 or IPv6 address"),
    ({'host': 'nosuch.invalid'}, "host 'nosuch.invalid' does not resolve"),
    ({'rate': 200.0}, "parameter 'rate'"),
    ({'rate': 10.0}, "parameter 'rate'"),
    ({'latitude': 1.5}, "parameter 'latitude'"),
    ({'limit': 0.0}, "parameter 'limit'"),
    ({'packet_log': 'EXISTS'}, r'exists \(it is not overwritten\)'),
])
def test_the_bridge_refuses_bad_parameters_naming_them(ctx, tmp_path, params, message):
    from admire_sim_ros.ros.graph.params import ParameterError
    from viz_bridge_ros.ros.flightgear_node import FlightGearBridgeNode
    if params.get('packet_log') == 'EXISTS':
        (tmp_path / 'packets.csv').write_text('a run\'s\n')
        params = {'packet_log': str(tmp_path / 'packets.csv')}
    with pytest.raises(ParameterError, match=message):
        FlightGearBridgeNode(context=ctx, parameter_overrides=_node_params(**params))
    if 'packet_log' in params:
        assert (tmp_path / 'packets.csv').read_text() == 'a run\'s\n'


class _Collector:
    """A UDP receiver on 127.0.0.1 reading in a thread of its own: every datagram, in order,
    but DDS's (RTPS, the wire protocol's magic first): the port, free when taken, can be a
    DDS participant's port of some ROS domain (7400 + 250 domain + 10 + 2 participant: 48440
    is domain 164's participant 15), and another test's graph then sends there too. Those are
    kept apart, in `others`."""

    def __init__(self):
        import threading
        self.sock = _receiver()
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.packets, self.others, self.stopped = [], [], False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self.stopped:
            try:
                data = self.sock.recv(4096)
                (self.others if data.startswith(b'RTPS') else self.packets).append(data)
            except socket.timeout:
                continue

    def close(self):
        self.stopped = True
        self.thread.join()
        self.sock.close()


def _spin(executor, cond, limit=20.0):
    t0 = time.monotonic()
    while not cond() and time.monotonic() - t0 < limit:
        executor.spin_once(timeout_sec=0.02)
    return cond()


def test_a_keyed_bridge_refuses_untagged_telemetry_and_goes_on(ctx, tmp_path):
    """Untagged telemetry (anyone in the domain) is refused and counted, nothing is sent of it;
    the run's tagged telemetry that follows is streamed, at the bridge's rate."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import serialize_message

    from admire_sim_ros.fault_auth import write_key
    from admire_sim_ros.flight_tags import TopicTagger
    from admire_sim_ros.ros.graph.messages import aero_state_msg, fill_telemetry_bytes, telemetry_layout
    from pftc_interfaces.msg import Telemetry
    from viz_bridge_ros.ros.flightgear_node import FlightGearBridgeNode
    key_file = tmp_path / 'fault.key'
    key = write_key(key_file)
    rx = _Collector()
    bridge = FlightGearBridgeNode(context=ctx, parameter_overrides=_node_params(
        allow_unauthenticated=False, key_file=str(key_file), port=rx.port))
    pub_node = rclpy_node(ctx, 'forger')
    pub = pub_node.create_publisher(Telemetry, 'telemetry', 10)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(bridge)
    executor.add_node(pub_node)

    def telemetry(t, down, pitch=0.07):
        x = np.zeros(12)
        x[0], x[7], x[11] = 150.0, pitch, down
        return fill_telemetry_bytes(telemetry_layout().buffer(), serialize_message(
            aero_state_msg(np.array([0.01, 0, 0, 0, 0]), 0.06, t, x_full=x)))
    try:
        assert _spin(executor, lambda: pub.get_subscription_count() > 0)
        pub.publish(telemetry(0.0, -1234.0))                      # untagged
        assert _spin(executor, lambda: bridge.auth.counts['/telemetry']['untagged'] == 1)
        _spin(executor, lambda: False, 0.3)
        assert bridge.latest is None and rx.packets == []
        pub.publish(TopicTagger(key, '/telemetry').seal_cdr(1, telemetry(0.01, -2500.0)))
        assert _spin(executor, lambda: len(rx.packets) >= 1)
        # the latest state again and again, at the bridge's 60 Hz of wall time
        n0, t0 = len(rx.packets), time.monotonic()
        _spin(executor, lambda: time.monotonic() - t0 > 2.0, 3.0)
        rate = (len(rx.packets) - n0) / (time.monotonic() - t0)
        assert 45.0 < rate < 62.0, rate
        assert {decode(p)['altitude'] for p in rx.packets} == {2500.0}
        assert bridge.auth.counts['/telemetry']['untagged'] == 1
        # a tagged state that is not finite (an infinite pitch) is not streamed: the one
        # before goes on, the node with it
        pub.publish(TopicTagger(key, '/telemetry').seal_cdr(2, telemetry(0.02, -2600.0,
                                                                         math.inf)))
        _spin(executor, lambda: bridge.flight_messages == 2)
        n0 = len(rx.packets)
        assert _spin(executor, lambda: len(rx.packets) >= n0 + 5)
        assert bridge.flight_messages == 2
        assert {decode(p)['altitude'] for p in rx.packets} == {2500.0}
    finally:
        rx.close()
        bridge.close()


def rclpy_node(ctx, name):
    from rclpy.node import Node
    return Node(name, context=ctx)


def test_the_plant_does_not_wait_for_the_flightgear_bridge(ctx, config_dir):
    """A plant told to wait for one listener on the telemetry does not take the bridge for it
    (it would then start before the recorder and lose its first samples); a viz bridge counts."""
    from rclpy.executors import SingleThreadedExecutor

    from admire_sim_ros.ros.plant_node import PlantNode
    from pftc_interfaces.msg import Telemetry
    from viz_bridge_ros.ros.flightgear_node import FlightGearBridgeNode
    plant = PlantNode(context=ctx, parameter_overrides=_node_params(
        model_file=str(config_dir / 'admire' / 'admire_linear.json'), listeners=1))
    bridge = FlightGearBridgeNode(context=ctx, parameter_overrides=_node_params(port=5500))
    executor = SingleThreadedExecutor(context=ctx)
    for n in (plant, bridge):
        executor.add_node(n)
    try:
        assert _spin(executor, lambda: plant.pub_telemetry.get_subscription_count() >= 1)
        _spin(executor, lambda: False, 1.0)                  # PeersReady's settle time, and more
        assert not plant.peers_telemetry()
        viz = rclpy_node(ctx, 'viz_bridge')
        viz.create_subscription(Telemetry, 'telemetry', lambda m: None, 10)
        executor.add_node(viz)
        assert _spin(executor, plant.peers_telemetry)
    finally:
        bridge.close()


def test_the_bridge_streams_a_6dof_flight_of_the_graph(ctx, config_dir, tmp_path):
    """Plant, actuators, sensors, controller, injector and recorder in one process with the
    bridge: every packet is one of the flight's states (the recorder's, to float32)."""
    from rclpy.parameter import Parameter
    from test_graph import KEY_FILE, run_graph

    from viz_bridge_ros.flightgear import KNOT
    from viz_bridge_ros.ros.flightgear_node import FlightGearBridgeNode
    rx = _Collector()
    log = tmp_path / 'packets.csv'
    bridge = FlightGearBridgeNode(context=ctx, parameter_overrides=[
        Parameter('key_file', value=KEY_FILE), Parameter('port', value=rx.port),
        Parameter('packet_log', value=str(log))])
    try:
        plant, rec, _ = run_graph(ctx, config_dir, tmp_path, duration=3.0,
                                  gains='sixdof_theorem1.json', plant='sixdof',
                                  plant_params={'autothrottle': True},
                                  controller_model='admire_sixdof_design.json',
                                  extra_nodes=(bridge,))
        dropped = bridge.sender.dropped_total
    finally:
        time.sleep(0.1)
        rx.close()
        bridge.close()
    assert plant.done and plant.k == 300
    rows = np.loadtxt(log, delimiter=',', skiprows=1, ndmin=2)
    assert len(rx.packets) == len(rows) > 10, (len(rx.packets), len(rows))
    assert dropped == 0
    # the bridge shares this process's executor with the whole loop here: at most its rate
    assert np.median(np.diff(rows[:, 0])) > 1 / 60 * 0.9
    for packet, (_, t) in zip(rx.packets, rows):
        f = decode(packet)
        k = int(round(t / 0.01))
        roll, pitch, yaw, V = rec['attitude'][k]
        assert f['version'] == 24
        assert f['phi'] == pytest.approx(roll, abs=1e-6) and f['theta'] == pytest.approx(
            pitch, abs=1e-6)
        assert f['psi'] == pytest.approx(yaw % (2 * math.pi), abs=1e-5)
        assert f['beta'] == pytest.approx(rec['y'][k, 1], abs=1e-7)
        assert f['vcas'] == pytest.approx(calibrated_airspeed(V, f['altitude']) / KNOT, rel=1e-6)
        assert 2900.0 < f['altitude'] < 3300.0              # the trim's 3000 m, 3 s on
        assert f['elevator'] == pytest.approx(surface_fields(rec['delta'][k], LIMIT)['elevator'],
                                              abs=1e-6)
    # the flight went by: the packets are of many states, the last ones near its end
    assert len(set(rows[:, 1])) > 5 and rows[-1, 1] > 2.5

