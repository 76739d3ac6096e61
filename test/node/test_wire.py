"""
``ros/wire.py``: the lockstep messages read and written as CDR bytes.

The oracle is rclpy's own serialiser (``rclpy.serialization``, the C type support Fast
DDS uses): what the writers produce must deserialise to the message the node used to
fill and publish, and what the readers take from rclpy's bytes must be the message's
fields, for any frame names (UTF-8 of any length: the padding after a string moves the
doubles) and any values, non-finite ones included.
"""

import math
import struct

from hypothesis import given
from hypothesis import strategies as st
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import QuaternionStamped  # noqa: E402, I100 (after the importorskip)
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from quatlos_ros.ros import conversions  # noqa: E402, I100
from quatlos_ros.ros import wire  # noqa: E402

FRAMES = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'),
                 max_size=12)
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
STAMP_NS = st.integers(min_value=0, max_value=2 ** 31 * 1_000_000_000 - 1)
VEC3 = st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT)
QUAT = st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT)


def _bits(values):
    """Floats as their IEEE 754 bit patterns: NaN == NaN, and -0.0 != 0.0."""
    return tuple(struct.pack('<d', v) for v in values)


def _odometry(stamp_ns, frame, child, position, attitude, velocity, rates, covariance=0.0):
    msg = Odometry()
    conversions.fill_odometry(msg, stamp_ns, frame, child, position, attitude, velocity,
                              rates)
    msg.pose.covariance[:] = covariance
    msg.twist.covariance[:] = -covariance
    return msg


def _same_fields(a, b):
    assert a[:4] == b[:4]
    assert _bits(a[4]) == _bits(b[4]) and _bits(a[5]) == _bits(b[5])


@given(STAMP_NS, FRAMES, FRAMES, VEC3, QUAT, VEC3, VEC3)
def test_the_odometry_writer_serialises_what_fill_odometry_fills(
        stamp_ns, frame, child, position, attitude, velocity, rates):
    data = wire.odometry_message(stamp_ns, frame, child, position, attitude,
                                 velocity, rates)
    expected = _odometry(stamp_ns, frame, child, position, attitude, velocity, rates)
    assert len(data) == len(serialize_message(expected))
    got = deserialize_message(data, Odometry)
    _same_fields(conversions.odometry_fields(got), conversions.odometry_fields(expected))
    assert not any(got.pose.covariance) and not any(got.twist.covariance)


def test_the_odometry_writer_follows_changing_frames():
    for frame, child in [('world_ned', 'base_link_frd'), ('a', 'b'), ('', ''),
                         ('a', 'b'), ('odom_ned', 'base_link_frd_longer')]:
        data = wire.odometry_message(1_500_000_000, frame, child, (1.0, 2.0, 3.0),
                                     (0.5, 0.5, 0.5, 0.5), (1.5, 0.0, 0.1), (0.0, 0.2, -0.3))
        msg = deserialize_message(data, Odometry)
        assert (msg.header.frame_id, msg.child_frame_id) == (frame, child)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_000)
        o = msg.pose.pose.orientation
        assert (o.w, o.x, o.y, o.z) == (0.5, 0.5, 0.5, 0.5)
        assert msg.twist.twist.angular.z == -0.3


@given(STAMP_NS, FRAMES, FRAMES, VEC3, QUAT, VEC3, VEC3, ANY_FLOAT)
def test_read_odometry_takes_the_fields_from_rclpys_bytes(stamp_ns, frame, child, position,
                                                          attitude, velocity, rates, cov):
    msg = _odometry(stamp_ns, frame, child, position, attitude, velocity, rates, cov)
    _same_fields(wire.read_odometry(serialize_message(msg)),
                 conversions.odometry_fields(msg))


def _big_endian_odometry(frame: bytes, pose, twist) -> bytes:
    """Write a big-endian CDR Odometry by hand (what a big-endian host would send)."""
    body = struct.pack('>iI', 4, 2) + struct.pack('>I', len(frame) + 1) + frame + b'\x00'
    body += b'\x00' * ((-len(body)) % 4) + struct.pack('>I', 1) + b'\x00'
    body += b'\x00' * ((-len(body)) % 8)
    body += struct.pack('>7d', *pose) + bytes(288) + struct.pack('>6d', *twist) + bytes(288)
    return b'\x00\x00\x00\x00' + body


def test_another_encoding_is_read_by_rclpys_deserialiser():
    pose, twist = (1.0, -2.0, 3.0, 0.0, 0.0, 0.6, 0.8), (1.5, 0.1, -0.1, 0.0, 0.01, 0.02)
    fields = wire.read_odometry(_big_endian_odometry(b'world_ned', pose, twist))
    assert fields == (4, 2, 'world_ned', '', pose, twist)


@pytest.mark.parametrize('cut', [3, 7, 15, 40, 200, 731])
def test_a_truncated_odometry_is_a_wire_error(cut):
    data = wire.odometry_message(1, 'world_ned', 'base_link_frd', (0.0,) * 3,
                                 (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
    assert len(data) == 732
    wire.read_odometry(data)
    with pytest.raises(wire.WireError):
        wire.read_odometry(data[:cut])


def test_strings_without_their_nul_or_not_utf8_are_wire_errors():
    data = bytearray(wire.odometry_message(1, 'abc', 'd', (0.0,) * 3,
                                           (1.0, 0.0, 0.0, 0.0), (0.0,) * 3))
    no_nul = bytearray(data)
    no_nul[19] = ord('x')            # header 4, stamp 8, length 4, 'abc' + NUL at 19
    with pytest.raises(wire.WireError, match='NUL'):
        wire.read_odometry(bytes(no_nul))
    zero_length = bytearray(data)
    zero_length[12:16] = struct.pack('<I', 0)
    with pytest.raises(wire.WireError, match='NUL'):
        wire.read_odometry(bytes(zero_length))
    not_utf8 = bytearray(data)
    not_utf8[16] = 0xff
    with pytest.raises(wire.WireError, match='Odometry'):
        wire.read_odometry(bytes(not_utf8))
    with pytest.raises(wire.WireError, match='Odometry'):
        wire.read_odometry(b'\x00\x05\x00\x00' + bytes(data[4:]))   # no such encoding


@given(STAMP_NS)
def test_clock_message_is_rclpys_clock(stamp_ns):
    data = wire.clock_message(stamp_ns)
    assert data == serialize_message(Clock(clock=conversions.nanoseconds_to_stamp(stamp_ns)))


@given(st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(0, 2 ** 32 - 1), FRAMES, QUAT)
def test_quaternion_stamped_both_ways(sec, nanosec, frame, q_wxyz):
    data = wire.quaternion_stamped_message(sec, nanosec, frame, q_wxyz)
    msg = deserialize_message(data, QuaternionStamped)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nanosec)
    assert msg.header.frame_id == frame
    assert _bits(conversions.msg_to_quaternion(msg.quaternion)) == _bits(q_wxyz)
    sec2, nanosec2, frame2, xyzw = wire.read_quaternion_stamped(serialize_message(msg))
    assert (sec2, nanosec2, frame2) == (sec, nanosec, frame)
    assert _bits(xyzw) == _bits(q_wxyz[1:] + q_wxyz[:1])
    assert wire.quaternion_stamped_message(sec, nanosec, frame, q_wxyz) == data   # cached


def test_the_frame_blocks_are_cached_and_the_cache_is_bounded():
    wire._frames_block.cache_clear()
    for i in range(200):
        frame = f'frame_{i}'
        msg = deserialize_message(wire.quaternion_stamped_message(i, 0, frame,
                                                                  (1.0, 0.0, 0.0, 0.0)),
                                  QuaternionStamped)
        assert msg.header.frame_id == frame and msg.header.stamp.sec == i
    wire.quaternion_stamped_message(0, 0, 'frame_199', (1.0, 0.0, 0.0, 0.0))
    info = wire._frames_block.cache_info()
    assert info.hits == 1 and info.currsize == info.maxsize == 64


def test_little_endian_bytes_never_go_through_rclpys_deserialiser(monkeypatch):
    def refuse(data, kind):
        raise AssertionError('the fast path fell back to rclpy')
    odometry = wire.odometry_message(3, 'world_ned', 'base_link_frd', (1.0, 2.0, 3.0),
                                     (1.0, 0.0, 0.0, 0.0), (1.5, 0.0, 0.0))
    attitude = wire.quaternion_stamped_message(1, 2, 'world_ned', (1.0, 0.0, 0.0, 0.0))
    monkeypatch.setattr(wire, '_deserialize', refuse)
    assert wire.read_odometry(odometry)[:4] == (0, 3, 'world_ned', 'base_link_frd')
    assert wire.read_quaternion_stamped(attitude) == (1, 2, 'world_ned', (0.0, 0.0, 0.0, 1.0))
    with pytest.raises(AssertionError, match='fell back'):
        wire.read_odometry(b'\x00\x00' + odometry[2:])
    with pytest.raises(AssertionError, match='fell back'):
        wire.read_quaternion_stamped(b'\x01\x01' + attitude[2:])


def test_the_wire_errors_say_what_is_wrong():
    attitude = wire.quaternion_stamped_message(1, 2, 'world_ned', (1.0, 0.0, 0.0, 0.0))
    assert len(attitude) == 60
    cases = [
        (attitude[:59], '59 bytes, shorter than the message (60)'),
        # cut right after the frame: the string is whole, the quaternion missing
        (attitude[:26], '26 bytes, shorter than the message (60)'),
        (attitude[:25], 'a string without its terminating NUL'),
        (attitude[:6], 'not a serialised QuaternionStamped: unpack_from requires a buffer '
                       'of at least 12 bytes'),
        (b'\x00\x05' + attitude[2:], 'not a serialised QuaternionStamped: RMWError'),
    ]
    for data, message in cases:
        with pytest.raises(wire.WireError) as info:
            wire.read_quaternion_stamped(data)
        assert str(info.value).startswith(message), (len(data), str(info.value))
    odometry = wire.odometry_message(1, 'abc', 'd', (0.0,) * 3, (1.0, 0.0, 0.0, 0.0),
                                     (0.0,) * 3)
    with pytest.raises(wire.WireError) as info:
        wire.read_odometry(odometry[:-1])
    assert str(info.value) == f'{len(odometry) - 1} bytes, shorter than the message ' \
                              f'({len(odometry)})'
    with pytest.raises(wire.WireError) as info:
        wire.read_odometry(odometry[:5])
    assert str(info.value).startswith('not a serialised Odometry: unpack_from')


def test_quaternion_stamped_errors():
    data = wire.quaternion_stamped_message(1, 2, 'world_ned', (1.0, 0.0, 0.0, 0.0))
    assert wire.read_quaternion_stamped(data)[:3] == (1, 2, 'world_ned')
    for cut in (2, 6, 20, len(data) - 1):
        with pytest.raises(wire.WireError):
            wire.read_quaternion_stamped(data[:cut])
    big = (b'\x00\x00\x00\x00' + struct.pack('>iII', 3, 7, 3) + b'ab\x00' + bytes(1)
           + struct.pack('>4d', 0.1, 0.2, 0.3, 0.9))
    assert wire.read_quaternion_stamped(big) == (3, 7, 'ab', (0.1, 0.2, 0.3, 0.9))


def test_the_guidance_reads_what_the_simulator_writes():
    """The two nodes' ends of the wire agree: odometry fields survive, values bit-exact."""
    position, attitude = (12.5, -3.25, 7.0), (math.cos(0.3), 0.0, 0.0, math.sin(0.3))
    velocity, rates = (1.5, -0.02, 0.01), (0.0, 0.004, -0.03)
    data = wire.odometry_message(2_100_000_000, 'world_ned', 'base_link_frd',
                                 position, attitude, velocity, rates)
    sec, nanosec, frame, child, pose, twist = wire.read_odometry(data)
    assert (sec, nanosec, frame, child) == (2, 100_000_000, 'world_ned', 'base_link_frd')
    assert pose == position + attitude[1:] + attitude[:1]
    assert twist == velocity + rates
    assert conversions.check_odometry(pose, twist) == conversions.read_odometry(
        deserialize_message(data, Odometry))
