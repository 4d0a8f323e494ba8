"""The contract's CDR codec against rclpy's own serialization (the reference): random messages
from a fixed seed, big-endian input, and broken buffers."""

import math
import random
import struct

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from cop_balance_msgs_py import CORNER_FRAMES, JOINT_NAMES
from cop_balance_msgs_py.cdr import (CdrError, ClockEncoder, decode_clock,
                                     decode_diagnostic_levels, decode_float64_array,
                                     decode_joint_state, decode_point_x, decode_wrench_force_z,
                                     Float64ArrayEncoder, JointStateDecoder, JointStateEncoder,
                                     PointStampedEncoder, WrenchStampedEncoder)

RNG = random.Random(20261213)


def _name(rng):
    # Lengths 0..9 make every alignment case of the following field (string ends mod 4 / 8).
    return ''.join(rng.choice('abcxyz_') for _ in range(rng.randrange(0, 10)))


def _values(rng, n):
    return [rng.choice([0.0, -0.0, 1e-300, -2.5e12, math.pi]) if rng.random() < 0.2
            else rng.uniform(-10, 10) for _ in range(n)]


def _random_joint_state(rng):
    m = JointState()
    m.header.stamp.sec = rng.randrange(-2 ** 31, 2 ** 31)
    m.header.stamp.nanosec = rng.randrange(0, 10 ** 9)
    m.header.frame_id = _name(rng)
    n = rng.randrange(0, 7)
    m.name = [_name(rng) for _ in range(n)]
    m.position = _values(rng, n)
    m.velocity = _values(rng, rng.choice([n, 0]))   # drivers may leave a field empty
    m.effort = _values(rng, rng.choice([n, 0, 1]))
    return m


def test_joint_state_decode_matches_rclpy():
    for _ in range(300):
        m = _random_joint_state(RNG)
        stamp, names, q, q_dot, tau = decode_joint_state(serialize_message(m))
        assert stamp == m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
        assert names == tuple(m.name)
        assert (list(q), list(q_dot), list(tau)) == \
            (list(m.position), list(m.velocity), list(m.effort))


def test_joint_state_decoder_reuses_names_only_when_the_bytes_match():
    # One decoder over a stream whose names change now and then (a driver restarting with
    # another joint set): every message must read as rclpy reads it.
    decode = JointStateDecoder()
    base = _random_joint_state(RNG)
    for _ in range(300):
        m = base if RNG.random() < 0.7 else _random_joint_state(RNG)
        if m is base:
            base.header.stamp.nanosec = RNG.randrange(0, 10 ** 9)
            base.position = _values(RNG, len(base.name))
        _, names, q, _, _ = decode(serialize_message(m))
        assert names == tuple(m.name) and list(q) == list(m.position)
    # Same names, other frame_id, and a name that is a prefix of the cached one.
    a = JointState(name=['ab', 'c'], position=[1.0, 2.0])
    b = JointState(name=['a', 'c'], position=[3.0, 4.0])
    b.header.frame_id = 'x'
    assert decode(serialize_message(a))[1] == ('ab', 'c')
    assert decode(serialize_message(b))[1:3] == (('a', 'c'), (3.0, 4.0))
    assert decode(serialize_message(a))[1:3] == (('ab', 'c'), (1.0, 2.0))


def test_wrench_decode_matches_rclpy():
    for _ in range(300):
        m = WrenchStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = RNG.randrange(0, 2 ** 31), 999_999_999
        m.header.frame_id = _name(RNG)
        (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z, m.wrench.torque.x,
         m.wrench.torque.y, m.wrench.torque.z) = _values(RNG, 6)
        stamp, fz = decode_wrench_force_z(serialize_message(m))
        assert stamp == m.header.stamp.sec * 10 ** 9 + 999_999_999
        assert fz == m.wrench.force.z


def test_clock_decode_matches_rclpy():
    for _ in range(200):
        c = Clock()
        c.clock.sec = RNG.randrange(-2 ** 31, 2 ** 31)
        c.clock.nanosec = RNG.randrange(0, 10 ** 9)
        assert decode_clock(serialize_message(c)) == c.clock.sec * 10 ** 9 + c.clock.nanosec
    # Big endian: 00 00 header, then int32 sec = 2, uint32 nanosec = 5 -> 2 s + 5 ns.
    assert decode_clock(b'\x00\x00\x00\x00' + struct.pack('>iI', 2, 5)) == 2_000_000_005


def test_float64_array_decode_matches_rclpy_with_and_without_layout():
    for _ in range(200):
        m = Float64MultiArray(data=_values(RNG, RNG.randrange(0, 9)))
        for _ in range(RNG.randrange(0, 3)):
            m.layout.dim.append(MultiArrayDimension(label=_name(RNG), size=3, stride=7))
        m.layout.data_offset = RNG.randrange(0, 5)
        assert list(decode_float64_array(serialize_message(m))) == list(m.data)


def test_point_decode_matches_rclpy():
    for _ in range(200):
        m = PointStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = RNG.randrange(0, 2 ** 31), 7
        m.header.frame_id = _name(RNG)
        m.point.x, m.point.y, m.point.z = _values(RNG, 3)
        assert decode_point_x(serialize_message(m)) == \
            (m.header.stamp.sec * 10 ** 9 + 7, m.point.x)


def test_diagnostic_levels_decode_matches_rclpy():
    for _ in range(200):
        m = DiagnosticArray()
        m.header.frame_id = _name(RNG)
        for _ in range(RNG.randrange(0, 4)):
            st = DiagnosticStatus(level=bytes([RNG.randrange(0, 4)]), name=_name(RNG),
                                  message=_name(RNG), hardware_id=_name(RNG))
            st.values = [KeyValue(key=_name(RNG), value=_name(RNG))
                         for _ in range(RNG.randrange(0, 4))]
            m.status.append(st)
        assert decode_diagnostic_levels(serialize_message(m)) == \
            tuple(st.level[0] for st in m.status)
    with pytest.raises(CdrError):
        decode_diagnostic_levels(serialize_message(m)[:-3] if m.status else b'\x00\x01\x00\x00')


SIGNAL_DURING_DECODE = """
import os, signal, threading, time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message
from cop_balance_msgs_py.cdr import decode_diagnostic_levels
buf = serialize_message(DiagnosticArray(status=[DiagnosticStatus(
    values=[KeyValue(key='k', value='v')] * 20)]))
for _ in range(5):
    threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
    try:
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            decode_diagnostic_levels(buf)
        print('no interrupt')
    except KeyboardInterrupt:
        print('KeyboardInterrupt')
    except Exception as exc:
        print(type(exc).__name__, exc)
"""


def test_a_signal_during_a_status_decode_is_a_keyboard_interrupt():
    """SIGINT while rclpy converts a message (Python code runs inside its C++ call) surfaces as
    pybind11's TypeError 'Unable to convert function return value' (seen: `cop-balance run`
    exited 1 instead of 130; rclpy's deserialize_message in this loop: 5 of 6 times); the
    contract's decoders run no code a signal can break into. In a process of its own: the
    signal is the process's, and pytest's must not see it."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, '-c', SIGNAL_DURING_DECODE], capture_output=True,
                         text=True, timeout=60)
    assert out.stdout.split('\n')[:5] == ['KeyboardInterrupt'] * 5, out.stdout + out.stderr


def test_encoders_give_what_rclpy_reads():
    for _ in range(200):
        names = [_name(RNG) for _ in range(RNG.randrange(0, 7))]
        frame = _name(RNG)
        n = len(names)
        q, q_dot, tau = _values(RNG, n), _values(RNG, n), _values(RNG, n)
        sec, nsec = RNG.randrange(0, 2 ** 31), RNG.randrange(0, 10 ** 9)
        js = deserialize_message(JointStateEncoder(names, frame)(sec, nsec, q, q_dot, tau),
                                 JointState)
        assert (js.header.stamp.sec, js.header.stamp.nanosec, js.header.frame_id) == \
            (sec, nsec, frame)
        assert (list(js.name), list(js.position), list(js.velocity), list(js.effort)) == \
            (names, q, q_dot, tau)
        fz, x = _values(RNG, 2)
        w = deserialize_message(WrenchStampedEncoder(frame)(sec, nsec, fz), WrenchStamped)
        assert (w.header.stamp.sec, w.header.stamp.nanosec, w.header.frame_id) == \
            (sec, nsec, frame)
        f, t = w.wrench.force, w.wrench.torque
        assert (f.x, f.y, f.z, t.x, t.y, t.z) == (0.0, 0.0, fz, 0.0, 0.0, 0.0)
        p = deserialize_message(PointStampedEncoder(frame)(sec, nsec, x, fz), PointStamped)
        assert (p.header.frame_id, p.header.stamp.nanosec, p.point.x, p.point.y, p.point.z) == \
            (frame, nsec, x, fz, 0.0)
        c = deserialize_message(ClockEncoder()(sec, nsec), Clock)
        assert (c.clock.sec, c.clock.nanosec) == (sec, nsec)
        a = deserialize_message(Float64ArrayEncoder(n)(q), Float64MultiArray)
        assert list(a.data) == q and len(a.layout.dim) == 0


def test_contract_messages_round_trip_byte_for_byte_in_rclpy():
    # The encoders' bytes equal rclpy's for the contract's own names and frames, up to the
    # alignment padding (rclpy leaves it uninitialized): compare after rclpy's re-encoding of
    # what it read, whose padding the decoder ignores either way.
    b = JointStateEncoder(JOINT_NAMES)(12, 345, [0.1, 0.2, 0.3, 0.4], [1.0] * 4, [-1.0] * 4)
    m = deserialize_message(b, JointState)
    assert len(serialize_message(m)) == len(b)
    assert decode_joint_state(serialize_message(m)) == decode_joint_state(b)
    for frame in CORNER_FRAMES:
        b = WrenchStampedEncoder(frame)(1, 2, 12.25)
        assert len(serialize_message(deserialize_message(b, WrenchStamped))) == len(b)
        assert decode_wrench_force_z(b) == (1_000_000_002, 12.25)


def _big_endian_joint_state(names, values, stamp=(3, 4)):
    # Plain CDR, big endian (encapsulation 00 00), built by hand from the layout rules.
    out = bytearray(b'\x00\x00\x00\x00') + struct.pack('>iI', *stamp)

    def align(k):
        out.extend(b'\x00' * (-(len(out) - 4) % k))

    def string(s):
        align(4)
        raw = s.encode() + b'\x00'
        out.extend(struct.pack('>I', len(raw)) + raw)
    string('base')
    align(4)
    out.extend(struct.pack('>I', len(names)))
    for name in names:
        string(name)
    for _ in range(3):
        align(4)
        out.extend(struct.pack('>I', len(values)))
        align(8)
        out.extend(struct.pack(f'>{len(values)}d', *values))
    return bytes(out)


def test_big_endian_input_is_read():
    b = _big_endian_joint_state(['a', 'bcd'], [1.5, -2.0])
    assert decode_joint_state(b) == (3_000_000_004, ('a', 'bcd'), (1.5, -2.0), (1.5, -2.0),
                                     (1.5, -2.0))


@pytest.mark.parametrize('cut', [0, 3, 7, 13, 30, 60, -1])
def test_truncated_or_foreign_buffers_raise_cdr_error(cut):
    js = JointStateEncoder(JOINT_NAMES)(1, 2, [0.0] * 4, [0.0] * 4, [0.0] * 4)
    w = WrenchStampedEncoder(CORNER_FRAMES[0])(1, 2, 3.0)
    a = Float64ArrayEncoder(4)([1.0, 2.0, 3.0, 4.0])
    c = ClockEncoder()(1, 2)
    for buf, decode in ((js, decode_joint_state), (w, decode_wrench_force_z),
                        (a, decode_float64_array), (c, decode_clock)):
        with pytest.raises(CdrError):
            decode(buf[:min(cut, len(buf) - 1)])
        # An XCDR2 encapsulation (00 07) is not plain CDR: refused, not misread.
        with pytest.raises(CdrError, match='encapsulation'):
            decode(b'\x00\x07' + buf[2:])


def test_inconsistent_counts_raise_cdr_error_not_memory_errors():
    js = bytearray(JointStateEncoder(['a'])(1, 2, [0.0], [0.0], [0.0]))
    # The name count follows the header: encapsulation 4 + stamp 8 + frame_id '' (length 4,
    # NUL 1, padded to 4) = offset 20.
    assert struct.unpack_from('<I', js, 20) == (1,)
    struct.pack_into('<I', js, 20, 2 ** 31)
    with pytest.raises(CdrError):
        decode_joint_state(bytes(js))
    bad = bytearray(Float64ArrayEncoder(2)([1.0, 2.0]))
    struct.pack_into('<I', bad, 12, 10 ** 6)      # the data count
    with pytest.raises(CdrError):
        decode_float64_array(bytes(bad))


def test_decode_raw_falls_back_to_rclpy_and_else_raises_the_fast_readers_error():
    from cop_balance_msgs_py.runtime import decode_raw, stamp_to_ns

    def refuses(buf):   # stands for bytes in an encoding the fast reader does not take
        raise CdrError('not plain CDR')
    c = Clock()
    c.clock.sec, c.clock.nanosec = 3, 4
    buf = serialize_message(c)
    assert decode_raw(buf, decode_clock, Clock, lambda m: -1) == 3_000_000_004   # fast path
    assert decode_raw(buf, refuses, Clock, lambda m: stamp_to_ns(m.clock)) == 3_000_000_004
    with pytest.raises(CdrError, match='not plain CDR'):
        decode_raw(b'\x00\x01\x00\x00\x01', refuses, Clock, lambda m: m)


def test_the_one_stamp_reader_honours_the_byte_order():
    # cdr.header_stamp_ns: the stamp a message starts with (its header's, a Clock's time) in
    # the encapsulation's byte order - little endian (00 01) as rclpy writes, big endian
    # (00 00) as a big-endian writer would; the run monitor and replay-check read stamps with
    # it (they assumed little endian).
    import struct
    from cop_balance_msgs_py.cdr import CdrError, header_stamp_ns
    le = b'\x00\x01\x00\x00' + struct.pack('<iI', 12, 345)
    be = b'\x00\x00\x00\x00' + struct.pack('>iI', 12, 345)
    assert header_stamp_ns(le) == header_stamp_ns(be) == 12_000_000_345
    with pytest.raises(CdrError):
        header_stamp_ns(b'\x00\x01\x00\x00\x01')
    with pytest.raises(CdrError):
        header_stamp_ns(b'\x00\x07\x00\x00' + bytes(8))
