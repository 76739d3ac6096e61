"""
Seeded generators of hostile input for the quatlos_ros nodes (hardening tests, issue 6).

Every generator takes a ``random.Random`` (or a seed) so a failing case is reproducible
import paths
from the seed printed by the test. The generators produce plain data (lists and tuples of
floats) with an expected verdict; ``*_message`` functions build the ROS messages from them
(message modules are imported lazily, so this module imports without rclpy).

Verdicts: ``'reject'`` (the node must refuse it, keep the old path / command, count it),
``'accept'`` (valid input the node must use), ``'either'`` (a judgement call: the node may
do either, but must stay up and produce finite output).

Sizes: :func:`sized` returns the full-suite count when ``QUATLOS_FULL=1`` (``make
test-full``) and the smaller default otherwise.
"""

from dataclasses import dataclass, replace
import math
import os
import random
from typing import Any, Iterator, List, Optional, Sequence, Tuple

FULL = os.environ.get('QUATLOS_FULL', '') not in ('', '0')

Vec3 = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]

NAN = float('nan')
INF = float('inf')


def sized(default: int, full: int) -> int:
    """Return ``full`` under ``QUATLOS_FULL=1``, else ``default``."""
    return full if FULL else default


def rng_for(seed: Any) -> random.Random:
    """Return a ``random.Random`` from a seed (or pass a ``Random`` through)."""
    return seed if isinstance(seed, random.Random) else random.Random(seed)


def _bad_float(rng: random.Random) -> float:
    """Return NaN or +-inf."""
    return rng.choice((NAN, INF, -INF))


# --------------------------------------------------------------------------- paths

def valid_path(rng: random.Random, num_waypoints: Optional[int] = None,
               min_length: float = 20.0, max_length: float = 80.0,
               start: Sequence[float] = (0.0, 0.0, 2.0)) -> List[List[float]]:
    """
    Return a random followable path, NED m: segments ``min_length..max_length`` long.

    Headings turn by at most 120 degrees per waypoint; depth changes keep the segment
    elevation within +-30 degrees and the depth within 1..50 m.
    """
    n = num_waypoints if num_waypoints is not None else rng.randint(3, 6)
    points = [[float(start[0]), float(start[1]), float(start[2])]]
    heading = rng.uniform(-math.pi, math.pi)
    for _ in range(n - 1):
        length = rng.uniform(min_length, max_length)
        heading += rng.uniform(-2.0, 2.0)
        dz = rng.uniform(-0.5, 0.5) * length
        x, y, z = points[-1]
        z_new = min(max(z + dz, 1.0), 50.0)
        horizontal = math.sqrt(max(length ** 2 - (z_new - z) ** 2, 1.0))
        points.append([x + horizontal * math.cos(heading), y + horizontal * math.sin(heading),
                       z_new])
    return points


@dataclass(frozen=True)
class HostilePath:
    """
    One candidate path: waypoints (NED m), frames and the verdict expected.

    ``pose_frames`` is one frame id per pose (None: every pose carries the path's frame).
    """

    kind: str
    waypoints: Tuple[Tuple[float, float, float], ...]
    frame_id: str
    pose_frames: Optional[Tuple[str, ...]] = None
    expect: str = 'reject'


PATH_KINDS = ('nan', 'inf', 'empty', 'one_pose', 'all_duplicates', 'wrong_frame',
              'pose_frame_mismatch', 'short_segment')
"""Hostile path classes whose verdict is fixed (all must be rejected)."""

OVERFLOW_PATH_KINDS = ('huge',)
"""Finite coordinates whose squares overflow (1e155 .. 1e308 m): must be rejected."""

JUDGED_PATH_KINDS = ('empty_frame',)
"""Classes where either verdict is defensible (tested separately)."""

_WRONG_FRAMES = ('map', 'odom', 'base_link', 'world', 'world_enu', 'WORLD_NED', ' world_ned',
                 'world_ned ', 'earth', '\u00e9', 'x' * 300)


def hostile_path(rng: random.Random, kind: str, acceptance_radius: float = 3.0,
                 world_frame: str = 'world_ned') -> HostilePath:
    """Return one hostile path of class ``kind`` (see :data:`PATH_KINDS`)."""
    base = valid_path(rng)
    frame = world_frame
    pose_frames = None
    expect = 'reject'
    if kind in ('nan', 'inf', 'huge'):
        i = rng.randrange(len(base))
        j = rng.randrange(3)
        if kind == 'nan':
            base[i][j] = NAN
        elif kind == 'inf':
            base[i][j] = rng.choice((INF, -INF))
        else:
            # Finite, but its squares overflow: 1e155 .. 1e308 m.
            base[i][j] = rng.choice((1.0, -1.0)) * 10.0 ** rng.uniform(155.0, 308.0)
    elif kind == 'empty':
        base = []
    elif kind == 'one_pose':
        base = base[:1]
    elif kind == 'all_duplicates':
        base = [list(base[0]) for _ in range(rng.randint(2, 50))]
    elif kind == 'wrong_frame':
        frame = rng.choice(_WRONG_FRAMES)
    elif kind == 'pose_frame_mismatch':
        pose_frames = [frame] * len(base)
        pose_frames[rng.randrange(len(base))] = rng.choice(_WRONG_FRAMES[:5])
        pose_frames = tuple(pose_frames)
    elif kind == 'short_segment':
        # One segment longer than the duplicate-merge tolerance but shorter than R.
        i = rng.randrange(len(base) - 1)
        length = rng.uniform(1e-3, 0.9) * acceptance_radius
        direction = [rng.gauss(0.0, 1.0) for _ in range(3)]
        norm = math.sqrt(sum(d * d for d in direction)) or 1.0
        inserted = [base[i][k] + length * direction[k] / norm for k in range(3)]
        base.insert(i + 1, inserted)
    elif kind == 'empty_frame':
        frame = ''
        expect = 'either'
    else:
        raise ValueError(f'unknown hostile path kind {kind!r}')
    return HostilePath(kind, tuple(tuple(float(c) for c in p) for p in base), frame,
                       pose_frames, expect)


def hostile_paths(seed: Any, count: int, kinds: Sequence[str] = PATH_KINDS,
                  acceptance_radius: float = 3.0,
                  world_frame: str = 'world_ned') -> Iterator[HostilePath]:
    """Yield ``count`` hostile paths, cycling through ``kinds`` in a shuffled order."""
    rng = rng_for(seed)
    order = list(kinds)
    for i in range(count):
        if i % len(order) == 0:
            rng.shuffle(order)
        yield hostile_path(rng, order[i % len(order)], acceptance_radius, world_frame)


def path_message(path: HostilePath) -> Any:
    """
    Build the ``nav_msgs/Path`` of a :class:`HostilePath` (``conversions.waypoints_to_path``).

    The one builder copies NaN, infinities and huge values as given; only the per-pose
    frames of ``pose_frame_mismatch`` (which the builder never makes) are set here.
    """
    from quatlos_ros.ros import conversions
    msg = conversions.waypoints_to_path(path.waypoints, path.frame_id)
    if path.pose_frames is not None:
        for pose, frame in zip(msg.poses, path.pose_frames):
            pose.header.frame_id = frame
    return msg


def long_path(num_waypoints: int = 100_000, spacing: float = 10.0,
              seed: Any = 0) -> List[List[float]]:
    """
    Return a valid path of ``num_waypoints`` waypoints ``spacing`` m apart (a lawn-mower).

    Legs of 20 waypoints run north and south, joined by one step east; depth wanders
    between 2 and 20 m (segment elevation stays small).
    """
    rng = rng_for(seed)
    points = []
    x = y = 0.0
    z = 5.0
    leg = 20
    for i in range(num_waypoints):
        points.append([x, y, z])
        if (i + 1) % leg == 0:
            y += spacing
        else:
            x += spacing if (i // leg) % 2 == 0 else -spacing
        z = min(max(z + rng.uniform(-0.5, 0.5), 2.0), 20.0)
    return points


# ------------------------------------------------------------------------ odometry

@dataclass(frozen=True)
class OdometrySample:
    """One odometry message as plain data, with the verdict expected from the node."""

    kind: str
    stamp_ns: int
    frame_id: str
    child_frame_id: str
    position: Vec3
    orientation: Quat           # (w, x, y, z), as sent (not normalised)
    linear: Vec3                # body (u, v, w), m/s
    angular: Vec3               # body (p, q, r), rad/s
    expect: str = 'accept'


ODOM_KINDS = ('nan_position', 'inf_position', 'nan_orientation',
              'inf_orientation', 'zero_quaternion', 'tiny_quaternion', 'non_unit_quaternion',
              'nan_linear', 'inf_linear', 'nan_angular', 'inf_angular', 'absurd_speed',
              'stamp_past', 'stamp_zero', 'stamp_out_of_order', 'stamp_equal',
              'wrong_frame')
"""Hostile odometry classes used in the bulk run (verdicts fixed)."""

OVERFLOW_ODOM_KINDS = ('huge_position',)
"""Finite positions whose squares overflow (1e155 .. 1e308 m): must be rejected."""


def yaw_pitch_quaternion(psi: float, theta: float) -> Quat:
    """Return the zero-roll (w, x, y, z) for yaw ``psi`` and pitch ``theta`` (rad, ZYX)."""
    cy, sy = math.cos(psi / 2.0), math.sin(psi / 2.0)
    cp, sp = math.cos(theta / 2.0), math.sin(theta / 2.0)
    return (cy * cp, -sy * sp, cy * sp, sy * cp)


class OdometryStream:
    """
    A seeded odometry source near the first segment of a path, with hostile variants.

    ``valid()`` returns plausible odometry (stamps strictly increasing by ``dt`` s), the
    position within the first ``fraction`` of segment 0 and within 5 m of it, so the
    guidance law for segment 0 is the oracle. ``hostile(kind)`` returns a list of samples
    (usually one; ``'stamp_out_of_order'`` returns a newer valid one then an older one),
    each with its expected verdict; ``accepted(sample)`` must be called for every sample
    sent that the node is expected to accept, so the stream knows the last accepted stamp.
    """

    def __init__(self, seed: Any, wp_from: Sequence[float], wp_to: Sequence[float],
                 start_ns: int = 1_000_000_000_000, dt: float = 0.01,
                 frame_id: str = 'world_ned', child_frame_id: str = 'base_link_frd',
                 fraction: float = 0.3) -> None:
        """Create the stream along segment ``wp_from -> wp_to`` (NED m)."""
        self.rng = rng_for(seed)
        self.wp_from = tuple(float(c) for c in wp_from)
        self.wp_to = tuple(float(c) for c in wp_to)
        self.last_ns = int(start_ns)
        self.dt_ns = int(dt * 1e9)
        self.frame_id = frame_id
        self.child_frame_id = child_frame_id
        self.fraction = fraction

    def _nominal(self, stamp_ns: int, kind: str = 'valid') -> OdometrySample:
        rng = self.rng
        s = rng.uniform(0.0, self.fraction)
        base = [a + s * (b - a) for a, b in zip(self.wp_from, self.wp_to)]
        position = tuple(c + rng.uniform(-5.0, 5.0) for c in base)
        d = [b - a for a, b in zip(self.wp_from, self.wp_to)]
        psi = math.atan2(d[1], d[0]) + rng.uniform(-0.6, 0.6)
        theta = rng.uniform(-0.4, 0.4)
        return OdometrySample(
            kind, stamp_ns, self.frame_id, self.child_frame_id, position,
            yaw_pitch_quaternion(psi, theta),
            (rng.uniform(0.5, 2.0), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)),
            (rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)),
            'accept')

    def valid(self) -> OdometrySample:
        """Return a plausible odometry sample, newer than every accepted one."""
        return self._nominal(self.last_ns + self.dt_ns)

    def accepted(self, sample: OdometrySample) -> None:
        """Record that ``sample`` was (expected to be) accepted by the node."""
        self.last_ns = max(self.last_ns, sample.stamp_ns)

    def hostile(self, kind: str) -> List[OdometrySample]:
        """Return the sample(s) of hostile class ``kind`` (see :data:`ODOM_KINDS`)."""
        rng = self.rng
        nominal = self._nominal(self.last_ns + self.dt_ns, kind)
        reject = {'expect': 'reject'}
        pos, q, lin, ang = (list(nominal.position), list(nominal.orientation),
                            list(nominal.linear), list(nominal.angular))
        if kind in ('nan_position', 'inf_position', 'huge_position'):
            i = rng.randrange(3)
            if kind == 'nan_position':
                pos[i] = NAN
            elif kind == 'inf_position':
                pos[i] = rng.choice((INF, -INF))
            else:
                pos[i] = rng.choice((1.0, -1.0)) * 10.0 ** rng.uniform(155.0, 308.0)
            return [replace(nominal, position=tuple(pos), **reject)]
        if kind in ('nan_orientation', 'inf_orientation'):
            q[rng.randrange(4)] = NAN if kind == 'nan_orientation' else rng.choice((INF, -INF))
            return [replace(nominal, orientation=tuple(q), **reject)]
        if kind == 'zero_quaternion':
            return [replace(nominal, orientation=(0.0, 0.0, 0.0, 0.0), **reject)]
        if kind == 'tiny_quaternion':
            scale = 10.0 ** rng.uniform(-300.0, -8.0)
            return [replace(nominal, orientation=tuple(c * scale for c in q), **reject)]
        if kind == 'non_unit_quaternion':
            scale = 10.0 ** rng.choice((rng.uniform(-3.0, -0.5), rng.uniform(0.5, 3.0)))
            return [replace(nominal, orientation=tuple(c * scale for c in q))]
        if kind in ('nan_linear', 'inf_linear'):
            lin[rng.randrange(3)] = NAN if kind == 'nan_linear' else rng.choice((INF, -INF))
            return [replace(nominal, linear=tuple(lin), **reject)]
        if kind in ('nan_angular', 'inf_angular'):
            ang[rng.randrange(3)] = NAN if kind == 'nan_angular' else rng.choice((INF, -INF))
            return [replace(nominal, angular=tuple(ang), **reject)]
        if kind == 'absurd_speed':
            lin[rng.randrange(3)] = rng.choice((1.0, -1.0)) * 10.0 ** rng.uniform(3.0, 150.0)
            return [replace(nominal, linear=tuple(lin), **reject)]
        if kind == 'stamp_past':
            back = int(10.0 ** rng.uniform(0.0, 12.0))      # 1 ns .. 1000 s
            return [replace(nominal, stamp_ns=max(self.last_ns - back, 1), **reject)]
        if kind == 'stamp_zero':
            return [replace(nominal, stamp_ns=0, **reject)]
        if kind == 'stamp_out_of_order':
            newer = replace(self._nominal(self.last_ns + 2 * self.dt_ns, kind))
            older = replace(nominal, stamp_ns=self.last_ns + self.dt_ns, **reject)
            return [newer, older]
        if kind == 'stamp_equal':
            return [replace(nominal, stamp_ns=self.last_ns)]
        if kind == 'wrong_frame':
            return [replace(nominal, frame_id=rng.choice(_WRONG_FRAMES), **reject)]
        raise ValueError(f'unknown hostile odometry kind {kind!r}')


def stamp_from_ns(stamp_ns: int) -> Any:
    """Return a ``builtin_interfaces/Time`` for integer nanoseconds (>= 0)."""
    from builtin_interfaces.msg import Time
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return Time(sec=int(sec), nanosec=int(nanosec))


def odometry_message(sample: OdometrySample) -> Any:
    """Build the ``nav_msgs/Odometry`` of an :class:`OdometrySample`."""
    from nav_msgs.msg import Odometry
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(sample.stamp_ns)
    msg.header.frame_id = sample.frame_id
    msg.child_frame_id = sample.child_frame_id
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(c) for c in sample.position)
    o = msg.pose.pose.orientation
    o.w, o.x, o.y, o.z = (float(c) for c in sample.orientation)
    v = msg.twist.twist.linear
    v.x, v.y, v.z = (float(c) for c in sample.linear)
    w = msg.twist.twist.angular
    w.x, w.y, w.z = (float(c) for c in sample.angular)
    return msg


def normalized(q: Sequence[float]) -> Quat:
    """Return ``q`` divided by its norm."""
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q)


# ------------------------------------------------------- simulator set-points

@dataclass(frozen=True)
class AttitudeCommand:
    """A desired attitude (w, x, y, z) as sent to the simulator, with its verdict."""

    kind: str
    quaternion: Quat
    frame_id: str = 'world_ned'
    expect: str = 'reject'


ATTITUDE_KINDS = ('zero', 'tiny', 'nan', 'inf', 'huge', 'non_unit')
"""Hostile desired-attitude classes (``non_unit`` is 'either': normalising is fine)."""

SURGE_KINDS = ('nan', 'inf')
"""Hostile surge set-point classes with a fixed verdict (reject)."""


def hostile_attitude(rng: random.Random, kind: str,
                     base: Optional[Sequence[float]] = None) -> AttitudeCommand:
    """
    Return one hostile desired attitude of class ``kind``.

    ``base`` (w, x, y, z): the unit quaternion the ``non_unit`` class scales (so that
    normalising it gives ``base`` back); random when None.
    """
    q = list(yaw_pitch_quaternion(rng.uniform(-math.pi, math.pi), rng.uniform(-0.5, 0.5)))
    if base is not None and kind == 'non_unit':
        q = [float(c) for c in base]
    if kind == 'zero':
        return AttitudeCommand(kind, (0.0, 0.0, 0.0, 0.0))
    if kind == 'tiny':
        scale = 10.0 ** rng.uniform(-300.0, -8.0)
        return AttitudeCommand(kind, tuple(c * scale for c in q))
    if kind in ('nan', 'inf'):
        q[rng.randrange(4)] = NAN if kind == 'nan' else rng.choice((INF, -INF))
        return AttitudeCommand(kind, tuple(q))
    if kind == 'huge':
        scale = 10.0 ** rng.uniform(155.0, 308.0)
        return AttitudeCommand(kind, tuple(c * scale for c in q))
    if kind == 'non_unit':
        scale = 10.0 ** rng.choice((rng.uniform(-3.0, -0.5), rng.uniform(0.5, 3.0)))
        return AttitudeCommand(kind, tuple(c * scale for c in q), expect='either')
    raise ValueError(f'unknown hostile attitude kind {kind!r}')


def hostile_surge(rng: random.Random, kind: str) -> float:
    """Return one hostile surge set-point (m/s) of class ``kind``."""
    if kind == 'nan':
        return NAN
    if kind == 'inf':
        return rng.choice((INF, -INF))
    raise ValueError(f'unknown hostile surge kind {kind!r}')


def attitude_message(cmd: AttitudeCommand, stamp_ns: int = 0) -> Any:
    """Build the ``geometry_msgs/QuaternionStamped`` of an :class:`AttitudeCommand`."""
    from geometry_msgs.msg import QuaternionStamped
    msg = QuaternionStamped()
    msg.header.stamp = stamp_from_ns(stamp_ns)
    msg.header.frame_id = cmd.frame_id
    q = msg.quaternion
    q.w, q.x, q.y, q.z = (float(c) for c in cmd.quaternion)
    return msg


# ---------------------------------------------------------------- parameters

@dataclass(frozen=True)
class ParameterCase:
    """One invalid parameter update: ``{name: value}`` (applied atomically or one by one)."""

    kind: str
    values: Tuple[Tuple[str, Any], ...]


_BAD_DISTANCES = (0.0, -0.0, -1.0, -1e-9, -1e300, NAN, INF, -INF)
_WRONG_TYPES_FOR_DOUBLE = ('8.0', True, [1.0, 2.0], 'nan', [b'x'], 8)
_WRONG_TYPES_FOR_BOOL = ('true', 1, 1.0, [True], 'yes')
_WRONG_TYPES_FOR_STRING = (1, 2.5, True, ['coupled'])


def guidance_parameter_cases(seed: Any, count: int) -> List[ParameterCase]:
    """
    Return ``count`` invalid parameter updates for ``guidance_node``.

    Classes: non-positive / NaN / infinite lookaheads and radius, unknown enumeration
    values, wrong types, odometry timeouts that are not positive finite numbers, gains,
    bounds and radii of the laws (issue 11) that are negative or not finite, and atomic
    mixtures of one valid with one invalid value (all must be refused).
    """
    rng = rng_for(seed)
    distances = ('lookahead_horizontal', 'lookahead_vertical', 'acceptance_radius')
    positive = ('alos_max_estimate', 'alos_projection_margin', 'max_integration_step',
                'lookahead_horizontal_min', 'lookahead_vertical_min')
    non_negative = ('ilos_kappa_horizontal', 'ilos_kappa_vertical', 'alos_gamma_horizontal',
                    'alos_gamma_vertical', 'lookahead_horizontal_decay',
                    'lookahead_vertical_decay', 'turn_radius', 'command_filter_bandwidth')
    enums = {'mode': ('coupled', 'horizontal', 'vertical'),
             'end_behavior': ('stop', 'extrapolate'),
             'representation': ('quaternion', 'euler'),
             'law': ('los', 'ilos', 'alos')}
    bools = ('compensate_sideslip', 'compensate_angle_of_attack',
             'start_from_current_position')
    unknown = ('', 'COUPLED', 'Coupled', 'coupled ', 'lateral', 'none', 'nan', 'stop',
               '\u00e9', 'x' * 1000, 'quaternion;rm -rf', '3d')

    def bad_distance():
        return ParameterCase('bad_distance', ((rng.choice(distances),
                                               rng.choice(_BAD_DISTANCES)),))

    def unknown_enum():
        name = rng.choice(sorted(enums))
        value = rng.choice([u for u in unknown + ('extrapolate', 'euler', 'coupled')
                            if u not in enums[name]])
        return ParameterCase('unknown_choice', ((name, value),))

    def wrong_type():
        kind = rng.randrange(3)
        if kind == 0:
            return ParameterCase('wrong_type', ((rng.choice(distances + ('odom_timeout',)),
                                                 rng.choice(_WRONG_TYPES_FOR_DOUBLE)),))
        if kind == 1:
            return ParameterCase('wrong_type', ((rng.choice(bools),
                                                 rng.choice(_WRONG_TYPES_FOR_BOOL)),))
        return ParameterCase('wrong_type', ((rng.choice(sorted(enums) + ['world_frame']),
                                             rng.choice(_WRONG_TYPES_FOR_STRING)),))

    def bad_timeout():
        return ParameterCase('bad_timeout', (('odom_timeout', rng.choice(_BAD_DISTANCES)),))

    def bad_gain():
        if rng.randrange(2):
            return ParameterCase('bad_gain', ((rng.choice(positive),
                                               rng.choice(_BAD_DISTANCES)),))
        return ParameterCase('bad_gain', ((rng.choice(non_negative),
                                           rng.choice(_BAD_GAINS[:5] + (-1e300,))),))

    def mixed():
        good = rng.choice(distances[:2])
        return ParameterCase('valid_with_invalid', (
            (good, rng.uniform(2.0, 20.0)),
            (rng.choice(distances), rng.choice(_BAD_DISTANCES))))

    def undeclared():
        return ParameterCase('undeclared', ((rng.choice(
            ('lookahead', 'Mode', 'acceptance radius', 'lookahead_horizontal ')), 5.0),))

    makers = [bad_distance, bad_distance, unknown_enum, wrong_type, bad_timeout, mixed,
              undeclared, bad_gain]
    return [makers[i % len(makers)]() for i in range(count)]


SIMULATOR_BAD_VALUES = {
    'physics_rate': (0.0, -50.0, NAN, INF, 100.0, '50'),           # read-only at run time
    'odom_rate': (0.0, -10.0, NAN, 20.0, 'fast'),                    # read-only at run time
    'real_time_factor': (-1.0, -1e-9, NAN, INF, -INF, 1e6, '2', True),
    'lockstep_timeout': (0.0, -1.0, NAN, INF, '1.0'),
    'surge_speed': (NAN, INF, -INF, -1.0, 1e6, '1.5', [1.5]),
    'current_ned': ([], [0.0], [0.0, 0.0], [0.0] * 4, [NAN, 0.0, 0.0],
                    [0.0, INF, 0.0], [0.0, 0.0, -INF], '0,0,0', 1.0),
    'initial_state': ([0.0] * 11, [0.0, 0.0, 0.0, 2.0], [NAN], [0.0, INF], 'origin'),
    'lockstep': ('true', 1, [True]),
    'publish_clock': ('false', 0),
    'trajectory_length': (0, -5, 1.5, '100'),
    'trajectory_period': (0.0, -1.0, NAN),
    'world_frame': ('', 1, [1.0]),
    'body_frame': ('', 2.0),
    'plant': ('remus600', '', 1.0),                                  # read-only at run time
    'odometry_velocity': ('', 'dvl', 'Ground', 1.0, True),
}
"""Invalid values per simulator parameter (docs/DESIGN.md names plus the node's own)."""

_BAD_GAINS = (-1.0, -1e-9, NAN, INF, -INF, 'high', True)


def simulator_parameter_cases(seed: Any, count: int,
                              declared: Any = None) -> List[ParameterCase]:
    """
    Return ``count`` invalid parameter updates for ``simulator_node``.

    ``declared``: the node's parameter names (from its list_parameters service), or a
    dict of name -> current value (then boolean ``autopilot.*`` switches get
    boolean-specific wrong values); cases use only those names.

    Classes: bad rates / factors / timeouts (zero, negative, NaN, inf, out of range),
    bad surge speeds, current and initial-state vectors of the wrong length or with
    NaN / inf, autopilot gains that are negative or not finite, wrong types, undeclared
    names, and atomic mixtures of one valid value with one invalid value.
    """
    rng = rng_for(seed)
    table = dict(SIMULATOR_BAD_VALUES)
    current = declared if isinstance(declared, dict) else {}
    for name in declared or ():
        if name.startswith('actuators.'):
            table[name] = _BAD_GAINS
        elif name.startswith('autopilot.'):
            is_bool = isinstance(current.get(name), bool)
            table[name] = _WRONG_TYPES_FOR_BOOL if is_bool else _BAD_GAINS
    if declared is not None:
        table = {k: v for k, v in table.items() if k in declared}
    names = sorted(table)
    cases = []
    while len(cases) < count:
        name = rng.choice(names)
        value = rng.choice(table[name])
        if len(cases) % 7 == 6 and 'surge_speed' in table and name != 'surge_speed':
            cases.append(ParameterCase('valid_with_invalid', (
                ('surge_speed', rng.uniform(0.8, 2.0)), (name, value))))
        elif len(cases) % 11 == 10:
            cases.append(ParameterCase('undeclared', ((rng.choice(
                ('surge', 'rtf', 'physics_rate ', 'autopilot', 'Lockstep')), 1.0),)))
        else:
            kind = 'wrong_type' if isinstance(value, (str, bool, list)) and not (
                isinstance(value, list) and all(isinstance(v, float) for v in value)) \
                else 'bad_value'
            cases.append(ParameterCase(kind, ((name, value),)))
    return cases


# ------------------------------------------------------------ ROS test harness

def status_values(status: Any) -> dict:
    """Return the key/value pairs of a ``diagnostic_msgs/DiagnosticStatus`` as a dict."""
    return {kv.key: kv.value for kv in status.values}


class Harness:
    """
    One rclpy context holding the node under test, a driver node and one executor.

    The driver publishes the hostile input and records what comes back: answers on
    ``answer_topic`` (in arrival order) and every ``/diagnostics`` status by name.
    Everything is spun from the test thread (``spin_until``), so no locking is needed.
    """

    def __init__(self, make_node: Any, answer_type: Any = None,
                 answer_topic: Optional[str] = None, namespace: str = '') -> None:
        """Create the context, ``make_node(context)`` and the driver."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from diagnostic_msgs.msg import DiagnosticArray
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = None
        try:
            self.node = make_node(self.context)
            self.driver = rclpy.create_node(f'hostile_driver_{os.getpid()}',
                                            namespace=namespace or None,
                                            context=self.context)
        except BaseException:
            self.close()
            raise
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.driver)
        self.answers: List[Any] = []
        self.diagnostics: dict = {}
        self.diagnostics_received = 0
        if answer_type is not None:
            self.driver.create_subscription(answer_type, answer_topic,
                                            self.answers.append, 1000)

        def on_diagnostics(msg: Any) -> None:
            self.diagnostics_received += 1
            for status in msg.status:
                self.diagnostics[status.name] = status

        self.driver.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 100)

    def publisher(self, msg_type: Any, topic: str, depth: int = 100,
                  reliable: bool = True) -> Any:
        """Return a new reliable, volatile driver publisher once a subscription matches."""
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        qos = QoSProfile(depth=depth, durability=DurabilityPolicy.VOLATILE,
                         reliability=(ReliabilityPolicy.RELIABLE if reliable
                                      else ReliabilityPolicy.BEST_EFFORT))
        pub = self.driver.create_publisher(msg_type, topic, qos)
        if not self.spin_until(lambda: pub.get_subscription_count() > 0, 10.0):
            raise AssertionError(f'no subscription matched the publisher on {topic!r}')
        return pub

    def spin_until(self, predicate: Any, timeout: float, period: float = 0.01) -> bool:
        """Spin until ``predicate()`` is true or ``timeout`` s pass; return the outcome."""
        import time
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() >= deadline:
                return False
            self.executor.spin_once(timeout_sec=period)
        return True

    def spin_for(self, duration: float) -> None:
        """Spin for ``duration`` s."""
        self.spin_until(lambda: False, duration)

    def status(self, name_contains: str) -> Optional[dict]:
        """Return the values of the newest diagnostics status whose name contains a text."""
        for name, status in self.diagnostics.items():
            if name_contains in name:
                values = status_values(status)
                values['_message'] = status.message
                values['_level'] = status.level
                return values
        return None

    def close(self) -> None:
        """Destroy the nodes and shut the context down."""
        import rclpy
        for node in (getattr(self, 'driver', None), self.node):
            if node is not None:
                try:
                    node.destroy_node()
                except Exception:  # noqa: B902 - teardown must go on
                    pass
        rclpy.try_shutdown(context=self.context)


def count_lines(text: str, *needles: str) -> int:
    """Return how many lines of ``text`` contain any of ``needles``."""
    return sum(1 for line in text.splitlines() if any(n in line for n in needles))


def spawn_node_process(module: str, *ros_args: str, params: Optional[dict] = None,
                       namespace: Optional[str] = None, env: Optional[dict] = None) -> Any:
    """
    Start ``quatlos_ros.<module>.main`` as a process from the source tree.

    Runs ``python -c 'from quatlos_ros.<module> import main; main()' --ros-args ...`` with
    the repository root as the working directory, so the current source runs even when
    the installed console scripts are stale. Output goes to ``proc.log_path`` like
    ``ros_testing.spawn``; stop it with ``ros_testing.stop``.
    """
    import subprocess
    import sys
    import tempfile
    import paths
    import ros_testing
    root = paths.REPO
    code = (f'import sys; from quatlos_ros.ros.{module} import main; '
            'sys.exit(main())')
    argv = [sys.executable, '-c', code] + ros_testing.ros_arguments(namespace, params,
                                                                    ros_args)
    log = tempfile.NamedTemporaryFile(prefix=f'{module}-', suffix='.log', delete=False)
    try:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, cwd=root,
                                env=env or ros_testing.ros_env(), start_new_session=True)
    finally:
        log.close()
    proc.log_path = log.name
    proc.argv = argv
    return proc
