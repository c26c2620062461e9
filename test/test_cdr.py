"""The loop's messages as bytes (admire_sim_ros.ros.graph.cdr, ros.messages): every layout against
rclpy's own serialisation, both ways, with random contents; messages of other sizes; the
Telemetry the plant assembles from a state's and a stages' bytes."""
import numpy as np
import pytest

pytest.importorskip('rclpy')


def _random_message(cls, rng, sequence=48):
    """An instance of `cls` with every float, bool, integer and array field random."""
    from rosidl_parser.definition import AbstractSequence, AbstractString, Array, BasicType, NamespacedType

    from admire_sim_ros.ros.graph.cdr import _message_class
    msg = cls()
    for name, slot in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
        if isinstance(slot, BasicType):
            t = slot.typename
            value = (bool(rng.integers(2)) if t == 'boolean' else
                     float(rng.normal()) if t in ('double', 'float') else
                     int(rng.integers(0, 256)) if t in ('uint8', 'octet') else
                     int(rng.integers(0, 2**31 - 1)))
            if t == 'float':
                value = float(np.float32(value))
            setattr(msg, name, value)
        elif isinstance(slot, NamespacedType):
            setattr(msg, name, _random_message(_message_class(slot), rng, sequence))
        elif isinstance(slot, Array) and slot.value_type.typename == 'double':
            setattr(msg, name, rng.normal(size=slot.size))
        elif isinstance(slot, Array) and slot.value_type.typename in ('uint8', 'octet'):
            setattr(msg, name, [int(v) for v in rng.integers(0, 256, slot.size)])
        elif isinstance(slot, Array) and slot.value_type.typename == 'boolean':
            setattr(msg, name, [bool(v) for v in rng.integers(0, 2, slot.size)])
        elif isinstance(slot, AbstractSequence) and not isinstance(slot.value_type,
                                                                    AbstractString):
            if slot.value_type.typename == 'double':
                setattr(msg, name, rng.normal(size=sequence).tolist())
    if hasattr(msg, 'sec'):
        msg.sec, msg.nanosec = int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9))
    return msg


def _leaves(msg, prefix=''):
    """{'dotted.name': value} of every field but strings."""
    out = {}
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        if hasattr(v, 'get_fields_and_field_types'):
            out.update(_leaves(v, f'{prefix}{name}.'))
        elif not isinstance(v, (str, list)) or (isinstance(v, list) and v and
                                                 not isinstance(v[0], str)):
            out[prefix + name] = np.asarray(v)
    return out


#: the fields after the faults (the lane block and the tag), in the tail as the faults are
AFTER_FAULTS = ('lanes', 'lane_in', 'lane_check', 'marks', 'tag')


def _layouts():
    from admire_sim_ros.ros.graph import messages as m
    return {'AeroState': m.aero_layout(), 'SurfaceCommands': m.commands_layout(),
            'SurfaceStages': m.stages_layout(2), 'Telemetry': m.telemetry_layout(),
            'Clock': m.clock_layout()}


@pytest.mark.parametrize('name', ['AeroState', 'SurfaceCommands', 'SurfaceStages', 'Telemetry',
                                  'Clock'])
def test_each_layout_reads_and_writes_what_rclpy_serialises(name):
    """Random messages: every field of rclpy's bytes read through the layout equals the
    message's; the layout's own bytes, filled from those fields, deserialise (rclpy) to the
    same message. 20 messages each."""
    from rclpy.serialization import deserialize_message, serialize_message
    layout = _layouts()[name]
    rng = np.random.default_rng(hash(name) % 2**32)
    for _ in range(20):
        msg = _random_message(layout.msg_type, rng)
        raw = serialize_message(msg)
        record = layout.decode(raw)
        assert record is not None
        leaves = _leaves(msg)
        for field in layout.dtype.names:
            if field in leaves:
                assert np.array_equal(np.asarray(record[field]), leaves[field]), field
        covered = {f for f in layout.dtype.names if f in leaves}
        missing = {f for f in leaves if f not in covered and
                   not (layout.tail_origin is not None and (f.startswith('faults.') or
                                                            f in AFTER_FAULTS))}
        assert not missing, missing                         # every field before the tail
        buf = layout.buffer()
        for field in covered:
            buf[0][field] = leaves[field]
        again = deserialize_message(layout.encode(buf, raw[layout.itemsize:]), layout.msg_type)
        assert {k: v.tolist() for k, v in _leaves(again).items()} == \
               {k: v.tolist() for k, v in leaves.items()}


def test_messages_of_other_sizes_do_not_match_and_take_conforms_them():
    """A frame_id another publisher set, or another number of stages: decode says None; take()
    clears the frame_id and reads the message (the same values); stages of another count stay
    refused."""
    from rclpy.serialization import serialize_message

    from admire_sim_ros.ros.graph.messages import aero_layout, stages_layout, take
    from pftc_interfaces.msg import AeroState, SurfaceStages
    msg = AeroState(alpha=0.1, beta=-0.02)
    msg.header.frame_id = 'base_link'
    raw = serialize_message(msg)
    assert aero_layout().decode(raw) is None
    assert aero_layout().decode(raw[:-1]) is None and aero_layout().decode(raw + b'\0') is None
    record = take(raw, aero_layout())
    assert record['alpha'] == 0.1 and record['beta'] == -0.02
    stages = SurfaceStages(stage_effective=[0.0] * 24)       # one substep, the layout two
    assert take(serialize_message(stages), stages_layout(2)) is None
    assert take(serialize_message(SurfaceStages(stage_effective=[0.5] * 48)),
                stages_layout(2))['stage_effective'].tolist() == [0.5] * 48
    big_endian = bytearray(serialize_message(AeroState()))
    big_endian[1] = 0
    assert aero_layout().decode(bytes(big_endian)) is None


def test_the_plants_telemetry_bytes_are_its_state_and_the_stages():
    """fill_telemetry_bytes: a Telemetry of the state's bytes and the stages' (faults and
    their active lines included) as rclpy reads it; a state-only one has NaN frame fields."""
    from rclpy.serialization import deserialize_message, serialize_message

    from admire_sim_ros.ros.graph.messages import (
        aero_layout,
        fill_aero_state,
        fill_telemetry_bytes,
        stages_layout,
        telemetry_layout,
    )
    from pftc_interfaces.msg import SurfaceStages, Telemetry
    rng = np.random.default_rng(5)
    full = rng.normal(size=12)
    state = fill_aero_state(aero_layout().buffer(), rng.normal(size=5), 0.06, 1_230_000_000,
                            full)
    stages = _random_message(SurfaceStages, rng)
    stages.faults.active = ['outage of LOE from 10.000 s', 'stuck RC']
    raw = serialize_message(stages)
    record = stages_layout(2).decode(raw)
    out = deserialize_message(fill_telemetry_bytes(telemetry_layout().buffer(), state, record,
                                                   raw), Telemetry)
    s = deserialize_message(state, type(out.state))
    assert _leaves(out.state).keys() == _leaves(s).keys()
    assert all(np.array_equal(v, _leaves(s)[k]) for k, v in _leaves(out.state).items())
    assert s.full_state and s.airspeed == full[0] and s.roll == full[8] and s.down == full[11]
    assert out.frame and out.header.stamp == stages.header.stamp
    assert out.command.tolist() == stages.command.tolist()
    assert out.position.tolist() == stages.position_start.tolist()
    assert out.faults.effectiveness.tolist() == stages.faults.effectiveness.tolist()
    assert out.faults.stuck == stages.faults.stuck and out.faults.active == stages.faults.active
    alone = deserialize_message(fill_telemetry_bytes(telemetry_layout().buffer(), state),
                                Telemetry)
    assert not alone.frame and alone.header.stamp == s.header.stamp
    assert np.isnan(alone.command).all() and np.isnan(alone.faults.effectiveness).all()


def test_the_struct_fills_write_what_the_records_fields_would():
    """fill_aero_state, fill_commands and a frame of fill_telemetry_bytes (struct and byte
    ranges) give byte for byte what setting each field of the layout's record gives, for
    random values, stamps, substeps and faults' active lines."""
    from rclpy.serialization import serialize_message

    from admire_sim_ros.ros.graph.cdr import set_stamp
    from admire_sim_ros.ros.graph.messages import (
        aero_layout,
        commands_layout,
        fill_aero_state,
        fill_commands,
        fill_telemetry_bytes,
        stages_layout,
        telemetry_layout,
    )
    from pftc_interfaces.msg import SurfaceStages

    def same(a, b, layout):
        """Equal in every field of the layout (its alignment padding is undefined, as in
        rclpy's serialisation) and in the bytes after it."""
        n = layout.itemsize
        return len(a) == len(b) and a[n:] == b[n:] and \
            np.frombuffer(a, layout.dtype, 1) == np.frombuffer(b, layout.dtype, 1)
    rng = np.random.default_rng(11)
    for _ in range(50):
        ns = int(rng.integers(0, 2 ** 40))
        y, trim, full = rng.normal(size=5), float(rng.normal()), rng.normal(size=12)
        for x_full in (None, full):
            ref = aero_layout().buffer()
            r = ref[0]
            set_stamp(r, 'header.stamp', ns)
            r['alpha'], r['alpha_trim'] = y[0] + trim, trim
            r['beta'], r['p'], r['q'], r['r'] = y[1], y[2], y[3], y[4]
            if x_full is not None:
                r['full_state'], r['airspeed'] = True, x_full[0]
                r['yaw'], r['pitch'], r['roll'] = x_full[6], x_full[7], x_full[8]
                r['north'], r['east'], r['down'] = x_full[9], x_full[10], x_full[11]
            state = fill_aero_state(aero_layout().buffer(), y, trim, ns, x_full)
            assert same(state, ref.tobytes(), aero_layout())
        command, reference = rng.normal(size=6), rng.normal(size=2)
        ref = commands_layout().buffer()
        set_stamp(ref[0], 'header.stamp', ns)
        ref[0]['command'], ref[0]['reference'] = command, reference
        assert same(fill_commands(commands_layout().buffer(), command, reference, ns),
                    ref.tobytes(), commands_layout())
        substeps = int(rng.integers(1, 4))
        stages = _random_message(SurfaceStages, rng)
        stages.substeps = substeps
        stages.stage_effective = rng.normal(size=24 * substeps)
        stages.faults.active = ['stuck RC'] * int(rng.integers(0, 3))
        raw = serialize_message(stages)
        record = stages_layout(substeps).decode(raw)
        ref = telemetry_layout().buffer()
        t = ref[0]
        lo, hi = telemetry_layout().spans['state']
        a0 = aero_layout().spans['header'][0]
        ref.view(np.uint8)[lo:hi] = np.frombuffer(state, np.uint8, hi - lo, a0)
        t['header.stamp.sec'] = record['header.stamp.sec']
        t['header.stamp.nanosec'] = record['header.stamp.nanosec']
        t['frame'], t['reference'], t['command'] = True, record['reference'], record['command']
        t['position'] = record['position_start']
        start = record.dtype.fields['faults.header.stamp.sec'][1]
        buf = telemetry_layout().buffer()
        expect = ref.tobytes() + raw[start:-16] + bytes(16)     # its tag field zeroed
        assert same(fill_telemetry_bytes(buf, state, record, raw), expect, telemetry_layout())
        fill_telemetry_bytes(buf, state)            # a state-only one in between
        assert same(fill_telemetry_bytes(buf, state, record, raw), expect, telemetry_layout())


def test_the_actuators_stages_out_are_the_records_fields():
    """StagesOut.fill (views of one buffer) gives the SurfaceStages that setting each field of
    the layout's record gives, for 1 to 3 substeps and random faults; fault_bytes changes with
    the faults."""
    from admire_sim_ros.actuators import FaultState
    from admire_sim_ros.ros.graph.cdr import set_stamp
    from admire_sim_ros.ros.graph.messages import StagesOut, stages_layout, stages_tail
    rng = np.random.default_rng(3)
    for substeps in (1, 2, 3):
        layout = stages_layout(substeps)
        out = StagesOut(layout, 0.01)
        seen = set()
        for _ in range(20):
            f = FaultState(1)
            f.effectiveness[:], f.hardover_position[:] = rng.random((1, 6)), rng.normal(size=(1, 6))
            f.stuck[:], f.hardover[:] = rng.random((1, 6)) < 0.5, rng.random((1, 6)) < 0.5
            stages = rng.normal(size=(substeps, 4, 6))
            end, command, reference, start = (rng.normal(size=n) for n in (6, 6, 2, 6))
            ns = int(rng.integers(0, 2 ** 40))
            tail = stages_tail(2, (1, 1, 0), (0, 3, 0), 1)
            got = out.fill(ns, f.effectiveness[0], stages, end, command, reference, start, f,
                           tail)
            seen.add(out.fault_bytes())
            ref = layout.buffer()
            r = ref[0]
            set_stamp(r, 'header.stamp', ns)
            set_stamp(r, 'faults.header.stamp', ns)
            r['period'], r['substeps'] = 0.01, substeps
            r['stage_effective'] = (f.effectiveness[0] * stages).ravel()
            r['position_end'], r['command'], r['reference'] = end, command, reference
            r['position_start'], r['faults.effectiveness'] = start, f.effectiveness[0]
            r['faults.stuck'], r['faults.hardover'] = f.stuck[0], f.hardover[0]
            r['faults.hardover_position'] = f.hardover_position[0]
            expect = ref.tobytes() + tail
            n = layout.itemsize
            assert got[n:] == expect[n:]
            assert np.frombuffer(got, layout.dtype, 1) == np.frombuffer(expect, layout.dtype, 1)
        assert len(seen) == 20
