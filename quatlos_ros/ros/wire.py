"""
The lockstep path's messages as bytes: read and written in CDR without rclpy's objects.

Every lockstep cycle carries ``/clock`` and ``odom`` (``nav_msgs/Odometry``) one way and
``desired_attitude`` (``geometry_msgs/QuaternionStamped``) back. Through rclpy each of
them is converted between a Python message object and its C struct on both ends, and an
``Odometry`` object is 13 nested objects and two 36-element arrays: about 37 µs to take
one here, and 10 µs to fill and publish one, against 1-2 µs for the fields the nodes use
read or written with :mod:`struct`. So the nodes subscribe ``raw=True`` and publish
``bytes`` on those topics (rclpy's ``publish_raw``); what goes over DDS is the same
serialised message, so any other subscriber (``ros2 topic echo``, rosbag, RViz) sees
nothing different.

Layout: the 4-byte encapsulation header, then the fields in order, each aligned to its
own size (8 for ``float64``) counted from the end of the header (OMG XCDR version 1,
what Fast DDS and Cyclone DDS write for ROS 2 messages). Strings are a ``uint32`` length
counting the terminating NUL, then the bytes. Only the little-endian encoding
(``CDR_LE``) is read here; any other (a big-endian host, XCDR2) goes through rclpy's
deserialiser instead, so every encoding DDS may deliver is read correctly.

The writers keep one template per frame pair: the strings and the covariances (all
zeros, "unknown", as ``conversions.make_odometry`` leaves them) never change between
messages, so each message is the template with its stamp and numbers packed in.
"""

import struct
from typing import Dict, Sequence, Tuple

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
    return data[start:end - 1].decode('utf-8'), offset + 4 + length


def _string_bytes(text: str, offset: int) -> Tuple[bytes, int]:
    """Return the bytes of ``text`` at payload ``offset`` (padding first) and the end."""
    encoded = text.encode('utf-8') + b'\x00'
    start = _aligned(offset, 4)
    return (b'\x00' * (start - offset) + _LENGTH.pack(len(encoded)) + encoded,
            start + 4 + len(encoded))


def _padding(offset: int, size: int) -> Tuple[bytes, int]:
    end = _aligned(offset, size)
    return b'\x00' * (end - offset), end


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


class OdometryWriter:
    """
    Serialise ``nav_msgs/Odometry`` messages of given frames, covariances all zeros.

    :meth:`message` returns the bytes rclpy's serialiser would produce for the message
    ``conversions.fill_odometry`` fills with the same arguments.
    """

    __slots__ = ('_frames', '_template', '_pose_at', '_twist_at')

    def __init__(self) -> None:
        """Start without a template (made for the first frame pair asked for)."""
        self._frames: Tuple[str, str] = ('', '')
        self._template = bytearray()
        self._pose_at = self._twist_at = 0
        self._build('', '')

    def _build(self, frame_id: str, child_frame_id: str) -> None:
        frame, offset = _string_bytes(frame_id, 8)
        child, offset = _string_bytes(child_frame_id, offset)
        pad, offset = _padding(offset, 8)
        self._pose_at = _HEADER + offset
        self._twist_at = self._pose_at + _POSE.size + _COVARIANCE_BYTES
        body = (bytes(_STAMP.size) + frame + child + pad
                + bytes(_POSE.size + _COVARIANCE_BYTES + _TWIST.size + _COVARIANCE_BYTES))
        self._template = bytearray(CDR_LE + body)
        self._frames = (frame_id, child_frame_id)

    def message(self, stamp_ns: int, frame_id: str, child_frame_id: str,
                position: Sequence[float], attitude: Sequence[float],
                body_velocity: Sequence[float],
                body_rates: Sequence[float] = (0.0, 0.0, 0.0)) -> bytes:
        """Return it serialised: stamp ns, NED m, attitude (w, x, y, z), FRD m/s and rad/s."""
        if (frame_id, child_frame_id) != self._frames:
            self._build(frame_id, child_frame_id)
        buf = self._template
        _STAMP.pack_into(buf, _HEADER, *divmod(int(stamp_ns), 1_000_000_000))
        _POSE.pack_into(buf, self._pose_at, float(position[0]), float(position[1]),
                        float(position[2]), float(attitude[1]), float(attitude[2]),
                        float(attitude[3]), float(attitude[0]))
        _TWIST.pack_into(buf, self._twist_at, float(body_velocity[0]),
                         float(body_velocity[1]), float(body_velocity[2]),
                         float(body_rates[0]), float(body_rates[1]), float(body_rates[2]))
        return bytes(buf)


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


class QuaternionStampedWriter:
    """Serialise ``geometry_msgs/QuaternionStamped`` messages (one template per frame)."""

    __slots__ = ('_prefixes',)

    def __init__(self) -> None:
        """Start with no frame's template."""
        self._prefixes: Dict[str, bytes] = {}

    def message(self, sec: int, nanosec: int, frame_id: str,
                q_wxyz: Sequence[float]) -> bytes:
        """Return one serialised message: the stamp as given, ``q_wxyz`` as (w, x, y, z)."""
        prefix = self._prefixes.get(frame_id)
        if prefix is None:
            if len(self._prefixes) > 16:        # frames come from messages: keep it bounded
                self._prefixes.clear()
            frame, offset = _string_bytes(frame_id, 8)
            pad, _ = _padding(offset, 8)
            prefix = self._prefixes[frame_id] = frame + pad
        return (CDR_LE + _STAMP.pack(sec, nanosec) + prefix
                + _QUATERNION.pack(float(q_wxyz[1]), float(q_wxyz[2]), float(q_wxyz[3]),
                                   float(q_wxyz[0])))


def _deserialize(data: bytes, kind: type):
    try:
        return deserialize_message(data, kind)
    except Exception as exc:  # noqa: B902 - rclpy raises a bare RuntimeError, or worse
        raise WireError(f'not a serialised {kind.__name__}: {exc!r}') from None
