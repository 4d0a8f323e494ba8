"""Serialized (CDR) form of the contract's hot-path messages, without rclpy message objects.

rclpy converts every message between its C struct and a tree of Python objects: 15 us for a
``JointState``, 22 us for a ``WrenchStamped`` on the development machine, against 1-3 us to
unpack the few fields a node needs from the bytes with :mod:`struct` (bench/bench.py prints
both). The sim and the controller publish bytes (``Publisher.publish`` takes them) and take
the sensor streams with ``raw=True`` subscriptions; rmw, QoS, remapping and the wire format
are unchanged, so any ROS 2 node or driver on the other end sees ordinary messages.

Format: the plain CDR of DDS-XTypes version 1 that ROS 2's rmw implementations use, a 4-byte
encapsulation header (``00 01`` little endian, ``00 00`` big endian, two option bytes), then
the fields, each aligned to its size counted from the end of that header. Strings are a
uint32 length including the NUL terminator, then the bytes; sequences a uint32 count, then the
elements. Anything else (an XCDR2 encapsulation, a truncated or inconsistent buffer) raises
:class:`CdrError`; callers fall back to ``rclpy.serialization`` or reject the sample.

Pure Python, no rclpy import: the tests check every function against rclpy's own
serialization.
"""

import struct
from typing import Sequence, Tuple

__all__ = ['CdrError', 'decode_clock', 'decode_joint_state', 'JointStateDecoder',
           'decode_wrench_force_z', 'decode_float64_array', 'decode_point_x',
           'decode_diagnostic_levels', 'header_stamp_ns',
           'JointStateEncoder', 'WrenchStampedEncoder', 'ClockEncoder', 'PointStampedEncoder',
           'Float64ArrayEncoder']

LE_HEADER = b'\x00\x01\x00\x00'
_ORDER = {b'\x00\x01': '<', b'\x00\x00': '>'}


class CdrError(ValueError):
    """The bytes are not a plain-CDR message of the expected type."""


def _order(buf) -> str:
    try:
        return _ORDER[bytes(buf[:2])]
    except KeyError:
        raise CdrError(f'unsupported CDR encapsulation {bytes(buf[:4]).hex()} (need plain CDR '
                       'version 1, 0001 or 0000)') from None


def _stamp_ns(buf, o: str) -> int:
    sec, nsec = struct.unpack_from(o + 'iI', buf, 4)
    return sec * 1_000_000_000 + nsec


def header_stamp_ns(buf) -> int:
    """The stamp a raw CDR message starts with - its std_msgs/Header's, or a Clock's time -
    [ns], in the buffer's byte order (CdrError for another encapsulation)."""
    try:
        return _stamp_ns(buf, _order(buf))
    except struct.error as exc:
        raise CdrError(f'truncated message ({len(buf)} bytes): {exc}') from None


def _skip_string(buf, o: str, pos: int) -> int:
    """Position after the string at ``pos`` (which is 4-aligned)."""
    (n,) = struct.unpack_from(o + 'I', buf, pos)
    end = pos + 4 + n
    if n == 0 or end > len(buf):
        raise CdrError(f'string of length {n} at {pos - 4} overruns a {len(buf)}-byte buffer')
    return end


def _align(pos: int, k: int) -> int:
    """Align ``pos`` (a buffer offset, data starting at 4) to ``k`` bytes."""
    return pos + (-(pos - 4) % k)


def _doubles(buf, o: str, pos: int) -> Tuple[Tuple[float, ...], int]:
    pos = _align(pos, 4)
    (n,) = struct.unpack_from(o + 'I', buf, pos)
    pos += 4
    if n:
        pos = _align(pos, 8)
    end = pos + 8 * n
    if end > len(buf):
        raise CdrError(f'sequence of {n} doubles at {pos} overruns a {len(buf)}-byte buffer')
    return struct.unpack_from(f'{o}{n}d', buf, pos), end


def _joint_state_names(buf, o: str) -> Tuple[Tuple[str, ...], int]:
    pos = _skip_string(buf, o, 12)           # header.frame_id
    pos = _align(pos, 4)
    (count,) = struct.unpack_from(o + 'I', buf, pos)
    pos += 4
    if count > len(buf):
        raise CdrError(f'{count} joint names in a {len(buf)}-byte buffer')
    names = []
    for _ in range(count):
        pos = _align(pos, 4)
        end = _skip_string(buf, o, pos)
        names.append(str(buf[pos + 4:end - 1], 'utf-8'))
        pos = end
    return tuple(names), pos


class JointStateDecoder:
    """``sensor_msgs/JointState`` CDR -> (stamp [ns], names, position, velocity, effort).

    A stream repeats its frame_id and joint names in every message: the bytes from the
    frame_id to the last name are kept, and a message that starts with the same bytes skips
    parsing them (a JointState in 3.5 us instead of 6.6, bench/bench.py)."""

    def __init__(self) -> None:
        self._prefix = None
        self._names = ()
        self._order = '<'

    def __call__(self, buf) -> Tuple[int, Tuple[str, ...], tuple, tuple, tuple]:
        try:
            o = _order(buf)
            stamp = _stamp_ns(buf, o)
            prefix = self._prefix
            if prefix is not None and o == self._order and buf.startswith(prefix, 12):
                names, pos = self._names, 12 + len(prefix)
            else:
                names, pos = _joint_state_names(buf, o)
                self._prefix, self._names, self._order = bytes(buf[12:pos]), names, o
            position, pos = _doubles(buf, o, pos)
            velocity, pos = _doubles(buf, o, pos)
            effort, pos = _doubles(buf, o, pos)
        except UnicodeDecodeError as exc:
            raise CdrError(f'joint name is not UTF-8: {exc}') from None
        except struct.error as exc:
            raise CdrError(f'truncated JointState ({len(buf)} bytes): {exc}') from None
        return stamp, names, position, velocity, effort


def decode_joint_state(buf) -> Tuple[int, Tuple[str, ...], tuple, tuple, tuple]:
    """``sensor_msgs/JointState`` CDR -> (stamp [ns], names, position, velocity, effort)."""
    return JointStateDecoder()(buf)


def decode_wrench_force_z(buf) -> Tuple[int, float]:
    """``geometry_msgs/WrenchStamped`` CDR -> (stamp [ns], wrench.force.z [N])."""
    try:
        o = _order(buf)
        stamp = _stamp_ns(buf, o)
        pos = _align(_skip_string(buf, o, 12), 8)  # header.frame_id, then 6 doubles
        if pos + 48 > len(buf):
            raise CdrError(f'truncated WrenchStamped ({len(buf)} bytes)')
        (fz,) = struct.unpack_from(o + 'd', buf, pos + 16)
    except struct.error as exc:
        raise CdrError(f'truncated WrenchStamped ({len(buf)} bytes): {exc}') from None
    return stamp, fz


def decode_clock(buf) -> int:
    """``rosgraph_msgs/Clock`` CDR -> clock [ns]."""
    o = _order(buf)
    if len(buf) < 12:
        raise CdrError(f'truncated Clock ({len(buf)} bytes, need 12)')
    return _stamp_ns(buf, o)


def decode_float64_array(buf) -> Tuple[float, ...]:
    """``std_msgs/Float64MultiArray`` CDR -> data (the layout is skipped)."""
    try:
        o = _order(buf)
        (ndim,) = struct.unpack_from(o + 'I', buf, 4)
        pos = 8
        if ndim > len(buf):
            raise CdrError(f'{ndim} layout dimensions in a {len(buf)}-byte buffer')
        for _ in range(ndim):                      # label, size, stride
            pos = _align(_skip_string(buf, o, _align(pos, 4)), 4) + 8
        pos = _align(pos, 4) + 4                   # data_offset
        data, _ = _doubles(buf, o, pos)
    except struct.error as exc:
        raise CdrError(f'truncated Float64MultiArray ({len(buf)} bytes): {exc}') from None
    return data


def decode_point_x(buf) -> Tuple[int, float]:
    """``geometry_msgs/PointStamped`` CDR -> (stamp [ns], point.x [m])."""
    try:
        o = _order(buf)
        stamp = _stamp_ns(buf, o)
        pos = _align(_skip_string(buf, o, 12), 8)  # header.frame_id, then 3 doubles
        (x,) = struct.unpack_from(o + 'd', buf, pos)
    except struct.error as exc:
        raise CdrError(f'truncated PointStamped ({len(buf)} bytes): {exc}') from None
    return stamp, x


def decode_diagnostic_levels(buf) -> Tuple[int, ...]:
    """``diagnostic_msgs/DiagnosticArray`` CDR -> the level of each status, in order."""
    try:
        o = _order(buf)
        pos = _align(_skip_string(buf, o, 12), 4)  # header.frame_id
        (n,) = struct.unpack_from(o + 'I', buf, pos)
        if n > len(buf):
            raise CdrError(f'{n} statuses in a {len(buf)}-byte buffer')
        pos += 4
        levels = []
        for _ in range(n):
            levels.append(buf[pos])                # byte level
            pos += 1
            for _ in range(3):                     # name, message, hardware_id
                pos = _skip_string(buf, o, _align(pos, 4))
            pos = _align(pos, 4)
            (k,) = struct.unpack_from(o + 'I', buf, pos)
            if k > len(buf):
                raise CdrError(f'{k} key-values in a {len(buf)}-byte buffer')
            pos += 4
            for _ in range(2 * k):                 # key, value
                pos = _skip_string(buf, o, _align(pos, 4))
    except (struct.error, IndexError) as exc:
        raise CdrError(f'truncated DiagnosticArray ({len(buf)} bytes): {exc}') from None
    return tuple(levels)


class _Template:
    """A message's CDR with every variable number zero, and the offsets to fill in."""

    def __init__(self) -> None:
        self.b = bytearray(LE_HEADER)

    def align(self, k: int) -> None:
        self.b += b'\x00' * (-(len(self.b) - 4) % k)

    def u32(self, value: int) -> None:
        self.align(4)
        self.b += struct.pack('<I', value)

    def stamp(self) -> int:
        self.align(4)
        at = len(self.b)
        self.b += b'\x00' * 8
        return at

    def string(self, s: str) -> None:
        raw = s.encode() + b'\x00'
        self.u32(len(raw))
        self.b += raw

    def doubles(self, n: int, counted: bool = True) -> int:
        """n doubles (after their count when ``counted``); returns their offset."""
        if counted:
            self.u32(n)
        if n:
            self.align(8)
        at = len(self.b)
        self.b += b'\x00' * (8 * n)
        return at


class JointStateEncoder:
    """CDR of a ``JointState`` with fixed frame_id and joint names."""

    def __init__(self, names: Sequence[str], frame_id: str = '') -> None:
        t = _Template()
        self._stamp = t.stamp()
        t.string(frame_id)
        t.u32(len(names))
        for name in names:
            t.string(name)
        n = len(names)
        self._at = (t.doubles(n), t.doubles(n), t.doubles(n))
        self._template = bytes(t.b)
        self._fmt = f'<{n}d'

    def __call__(self, stamp_sec: int, stamp_nsec: int, position: Sequence[float],
                 velocity: Sequence[float], effort: Sequence[float]) -> bytes:
        b = bytearray(self._template)
        f, (a0, a1, a2) = self._fmt, self._at
        struct.pack_into('<iI', b, self._stamp, stamp_sec, stamp_nsec)
        struct.pack_into(f, b, a0, *position)
        struct.pack_into(f, b, a1, *velocity)
        struct.pack_into(f, b, a2, *effort)
        return bytes(b)


class WrenchStampedEncoder:
    """CDR of a ``WrenchStamped`` with a fixed frame_id and only ``force.z`` variable; the other
    five axes are ``unused`` (0; a ros2_control force_torque_sensor_broadcaster sends NaN for
    the axes it is not configured with)."""

    def __init__(self, frame_id: str, unused: float = 0.0) -> None:
        t = _Template()
        t.stamp()
        t.string(frame_id)
        at = t.doubles(6, counted=False)           # force x y z, torque x y z
        struct.pack_into('<6d', t.b, at, unused, unused, 0.0, unused, unused, unused)
        self._head = bytes(t.b[12:at + 16])        # frame_id .. force.y
        self._tail = bytes(t.b[at + 24:])          # torque

    def __call__(self, stamp_sec: int, stamp_nsec: int, force_z: float) -> bytes:
        return b''.join((LE_HEADER, struct.pack('<iI', stamp_sec, stamp_nsec), self._head,
                         struct.pack('<d', force_z), self._tail))


class ClockEncoder:
    """CDR of a ``rosgraph_msgs/Clock``."""

    def __call__(self, sec: int, nsec: int) -> bytes:
        return LE_HEADER + struct.pack('<iI', sec, nsec)


class PointStampedEncoder:
    """CDR of a ``PointStamped`` with a fixed frame_id."""

    def __init__(self, frame_id: str) -> None:
        t = _Template()
        t.stamp()
        t.string(frame_id)
        at = t.doubles(3, counted=False)
        self._frame = bytes(t.b[12:at])

    def __call__(self, stamp_sec: int, stamp_nsec: int, x: float, y: float = 0.0,
                 z: float = 0.0) -> bytes:
        return b''.join((LE_HEADER, struct.pack('<iI', stamp_sec, stamp_nsec), self._frame,
                         struct.pack('<3d', x, y, z)))


class Float64ArrayEncoder:
    """CDR of a ``Float64MultiArray`` with an empty layout and ``n`` data values."""

    def __init__(self, n: int) -> None:
        t = _Template()
        t.u32(0)                                   # layout.dim: empty
        t.u32(0)                                   # layout.data_offset
        at = t.doubles(n)
        self._head = bytes(t.b[:at])
        self._fmt = f'<{n}d'

    def __call__(self, data: Sequence[float]) -> bytes:
        return self._head + struct.pack(self._fmt, *data)
