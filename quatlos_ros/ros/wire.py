"""
The lockstep path's messages as bytes: read and written in CDR without rclpy's objects.

Every lockstep cycle carries ``/clock`` and ``odom`` (``nav_msgs/Odometry``) one way and
``desired_attitude`` (``geometry_msgs/QuaternionStamped``) back. Through rclpy each of
them is converted between a Python message object and its C struct on both ends, and an
``Odometry`` object is 13 nested objects and two 36-element arrays: about 37 µs to take
one here, and about 20 µs to fill and serialise one, against 1-2 µs for the fields the nodes
use read or written with :mod:`struct`. So the nodes subscribe ``raw=True`` and publish
``bytes`` on those topics (rclpy's ``publish_raw``); what goes over DDS is the same
serialised message, so any other subscriber (``ros2 topic echo``, rosbag, RViz) sees
nothing different.

Layout: the 4-byte encapsulation header, then the fields in order, each aligned to its
own size (8 for ``float64``) counted from the end of the header (OMG XCDR version 1,
what Fast DDS and Cyclone DDS write for ROS 2 messages). Strings are a ``uint32`` length
counting the terminating NUL, then the bytes. Only the little-endian encoding
(``CDR_LE``) is read here; any other (a big-endian host, XCDR2) goes through rclpy's
deserialiser instead, so every encoding DDS may deliver is read correctly.

The writers pack the stamp and the numbers; the frame strings with their padding are
made once per frame name (a bounded cache), and the covariances are all zeros
("unknown", as ``conversions.make_odometry`` leaves them).
"""

import functools
import struct
from typing import Sequence, Tuple

from geometry_msgs.msg import QuaternionStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message

from . import conversions

#: The encapsulation header of little-endian CDR (representation id 0x0001, options 0).
CDR_LE = b'\x00\x01\x00\x00'
_HEADER = len(CDR_LE)
_STAMP = struct.Struct('<iI')           # builtin_interfaces/Time: sec, nanosec
_LENGTH = struct.Struct('<I')           # a string's length, its NUL included
_POSE = struct.Struct('<7d')            # position x, y, z; orientation x, y, z, w
_TWIST = struct.Struct('<6d')           # linear x, y, z; angular x, y, z
_QUATERNION = struct.Struct('<4d')      # x, y, z, w
_COVARIANCE_BYTES = 36 * 8
_ZERO_COVARIANCE = bytes(_COVARIANCE_BYTES)

#: QuaternionStamped as the nodes read it: sec, nanosec, frame_id, (x, y, z, w).
QuaternionFields = Tuple[int, int, str, Tuple[float, float, float, float]]


class WireError(ValueError):
    """Bytes that are not a whole serialised message of the expected type."""


def _aligned(offset: int, size: int) -> int:
    """Round a payload offset (counted after the header) up to a multiple of ``size``."""
    return offset + (-offset) % size


def _read_string(data: bytes, offset: int) -> Tuple[str, int]:
    """Return the string at payload ``offset`` (4-aligned) and the offset after it."""
    offset = _aligned(offset, 4)
    (length,) = _LENGTH.unpack_from(data, _HEADER + offset)
    start = _HEADER + offset + 4
    end = start + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        raise WireError('a string without its terminating NUL')
    return data[start:end - 1].decode(), offset + 4 + length


def _string_bytes(text: str, offset: int) -> bytes:
    """Return the bytes of ``text`` at payload ``offset``: padding, length, UTF-8, NUL."""
    encoded = text.encode() + b'\x00'
    return _zeros_to(offset, 4) + _LENGTH.pack(len(encoded)) + encoded


def _zeros_to(offset: int, size: int) -> bytes:
    """Return the padding from payload ``offset`` to the next multiple of ``size``."""
    return b'\x00' * ((-offset) % size)


def _checked(data: bytes, end: int) -> None:
    if _HEADER + end > len(data):
        raise WireError(f'{len(data)} bytes, shorter than the message ({_HEADER + end})')


# ------------------------------------------------------------------------ odometry

def read_odometry(data: bytes) -> conversions.OdometryFields:
    """
    Read a serialised ``nav_msgs/Odometry``: ``conversions.OdometryFields``.

    The covariances are skipped. Raises :class:`WireError` for bytes that are not a whole
    message (too short, a string without its NUL, not UTF-8).
    """
    if data[:2] != CDR_LE[:2]:
        return conversions.odometry_fields(_deserialize(data, Odometry))
    try:
        sec, nanosec = _STAMP.unpack_from(data, _HEADER)
        frame_id, offset = _read_string(data, 8)
        child_frame_id, offset = _read_string(data, offset)
        pose_at = _aligned(offset, 8)
        twist_at = pose_at + _POSE.size + _COVARIANCE_BYTES
        _checked(data, twist_at + _TWIST.size + _COVARIANCE_BYTES)
        pose = _POSE.unpack_from(data, _HEADER + pose_at)
        twist = _TWIST.unpack_from(data, _HEADER + twist_at)
    except (struct.error, UnicodeDecodeError) as exc:
        raise WireError(f'not a serialised Odometry: {exc}') from None
    return sec, nanosec, frame_id, child_frame_id, pose, twist


def odometry_message(stamp_ns: int, frame_id: str, child_frame_id: str,
                     position: Sequence[float], attitude: Sequence[float],
                     body_velocity: Sequence[float],
                     body_rates: Sequence[float] = (0.0, 0.0, 0.0)) -> bytes:
    """
    Return a serialised ``nav_msgs/Odometry``, covariances all zeros.

    The bytes rclpy's serialiser makes of the message ``conversions.fill_odometry`` fills
    with the same arguments: stamp ns, position NED m, attitude (w, x, y, z), body
    velocity FRD m/s and rates rad/s.
    """
    return (CDR_LE + _STAMP.pack(*divmod(int(stamp_ns), 1_000_000_000))
            + _frames_block(frame_id, child_frame_id)
            + _POSE.pack(float(position[0]), float(position[1]), float(position[2]),
                         float(attitude[1]), float(attitude[2]), float(attitude[3]),
                         float(attitude[0]))
            + _ZERO_COVARIANCE
            + _TWIST.pack(float(body_velocity[0]), float(body_velocity[1]),
                          float(body_velocity[2]), float(body_rates[0]),
                          float(body_rates[1]), float(body_rates[2]))
            + _ZERO_COVARIANCE)


# ------------------------------------------------------------------ clock and attitude

def clock_message(stamp_ns: int) -> bytes:
    """Return a serialised ``rosgraph_msgs/Clock`` at ``stamp_ns`` (integer ns)."""
    return CDR_LE + _STAMP.pack(*divmod(int(stamp_ns), 1_000_000_000))


def read_quaternion_stamped(data: bytes) -> QuaternionFields:
    """Read a serialised ``geometry_msgs/QuaternionStamped``: see :data:`QuaternionFields`."""
    if data[:2] != CDR_LE[:2]:
        msg = _deserialize(data, QuaternionStamped)
        q = msg.quaternion
        return msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id, (
            q.x, q.y, q.z, q.w)
    try:
        sec, nanosec = _STAMP.unpack_from(data, _HEADER)
        frame_id, offset = _read_string(data, 8)
        at = _aligned(offset, 8)
        _checked(data, at + _QUATERNION.size)
        xyzw = _QUATERNION.unpack_from(data, _HEADER + at)
    except (struct.error, UnicodeDecodeError) as exc:
        raise WireError(f'not a serialised QuaternionStamped: {exc}') from None
    return sec, nanosec, frame_id, xyzw


def quaternion_stamped_message(sec: int, nanosec: int, frame_id: str,
                               q_wxyz: Sequence[float]) -> bytes:
    """Return a serialised ``geometry_msgs/QuaternionStamped``; ``q_wxyz`` is (w, x, y, z)."""
    return (CDR_LE + _STAMP.pack(sec, nanosec) + _frames_block(frame_id)
            + _QUATERNION.pack(float(q_wxyz[1]), float(q_wxyz[2]), float(q_wxyz[3]),
                               float(q_wxyz[0])))


@functools.lru_cache(maxsize=64)    # frames come from messages: the cache stays bounded
def _frames_block(*frames: str) -> bytes:
    return _strings_block(frames)


def _strings_block(texts: Sequence[str]) -> bytes:
    """
    Return the strings after a header's stamp, padded for the float64 fields after them.

    The bytes from payload offset 8 (after ``builtin_interfaces/Time``) up to the next
    multiple of 8: each string 4-aligned, as its length (NUL included) then its UTF-8.
    """
    block = b''
    for text in texts:
        block += _string_bytes(text, 8 + len(block))
    return block + _zeros_to(8 + len(block), 8)


def _deserialize(data: bytes, kind: type):
    try:
        return deserialize_message(data, kind)
    except Exception as exc:  # noqa: B902 - rclpy raises a bare RuntimeError, or worse
        raise WireError(f'not a serialised {kind.__name__}: {exc!r}') from None
