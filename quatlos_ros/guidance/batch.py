"""
Batch forms of the LOS laws (numpy): many positions, and optionally many segments, at once.

:func:`coupled_batch`, :func:`horizontal_batch` and :func:`vertical_batch` evaluate the
trig-free laws of :mod:`~quatlos_ros.guidance.los` (MATH.md §2–§5) over positions of shape
(N, 3), with one segment (3,) or one per row (N, 3); :func:`euler_coupled_batch` is the
vectorised Euler reference (MATH.md §3.3, §4). Each law states only what is its own
(which track errors, which angles it combines); the tails are shared: the lookahead
triangles (§5.1), the compensations (§4, §5.2), the quaternion (§5.3–5.4) and LOS point.
Results equal the scalar laws to rounding (a few ulp: ``np.hypot`` where the scalar law
uses ``sqrt``). Large inputs are evaluated in chunks of :data:`BATCH_CHUNK` rows.
"""

import functools
from typing import NamedTuple, Tuple, Union

import numpy as np

from quatlos_ros.guidance import quaternion as quat
from quatlos_ros.guidance.geometry import (
    angle_difference, angle_sum, check_lookahead, DEFAULT_MIN_SPEED, lookahead_cos_sin)


class LOSBatch(NamedTuple):
    """Arrays of the signals of :class:`~quatlos_ros.guidance.los.LOSCommand` over N rows."""

    quaternion: np.ndarray            # (N, 4)
    along_track_error: np.ndarray     # (N,)
    cross_track_error: np.ndarray     # (N,)
    vertical_track_error: np.ndarray  # (N,)
    los_point: np.ndarray             # (N, 3)


#: Rows per internal chunk of the batch forms: the temporaries of one chunk stay in the
#: CPU caches (bench/bench_batch.py: about 1.3x faster and a third of the memory at 1e6).
BATCH_CHUNK = 65536


def _chunked(batch_law):
    """Evaluate ``batch_law`` in chunks of ``BATCH_CHUNK`` rows; same results (elementwise)."""
    @functools.wraps(batch_law)
    def wrapper(positions, *args, **kwargs):
        p = np.asarray(positions, dtype=float)
        n = len(p) if p.ndim == 2 else 0
        if n <= BATCH_CHUNK:
            return batch_law(p, *args, **kwargs)

        def rows(a, lo, hi):
            # Per-row arrays (wp_from, wp_to, velocities, attitudes of shape (N, k),
            # lookaheads (N,)) are sliced; scalars and single segments (3,) are shared by
            # every chunk (a chunked call has N > 3 rows).
            if isinstance(a, (list, tuple, np.ndarray)):
                arr = np.asarray(a, dtype=float)
                if arr.ndim in (1, 2) and len(arr) == n:
                    return arr[lo:hi]
            return a
        out = None
        for lo in range(0, n, BATCH_CHUNK):
            hi = min(lo + BATCH_CHUNK, n)
            part = batch_law(p[lo:hi], *(rows(a, lo, hi) for a in args),
                             **{k: rows(v, lo, hi) for k, v in kwargs.items()})
            if out is None:
                out = [np.empty((n,) + np.shape(f)[1:]) for f in part]
            for dst, src in zip(out, part):
                dst[lo:hi] = src
        return type(part)(*out) if isinstance(part, LOSBatch) else tuple(out)
    return wrapper


# ---------------------------------------------------------------------------------------
# Geometry (MATH.md §2)


def _as_rows(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape[-1] != 3:
        raise ValueError(f'{name} must have shape (3,) or (N, 3), got {a.shape}')
    return a


def _batch_azimuth(d: np.ndarray, attitudes):
    """
    Return (cos pi_h, sin pi_h, l_h, l) of segments ``d``, trig-free (MATH.md §2).

    As :func:`~quatlos_ros.guidance.geometry.segment_angles`: a vertical segment takes the
    vehicle's heading from ``attitudes``, or north without one; coincident points raise.
    """
    l_h = np.hypot(d[..., 0], d[..., 1])
    length = np.hypot(l_h, d[..., 2])
    if np.any(length <= 0.0):
        raise ValueError('wp_from and wp_to coincide in at least one segment')
    vertical_seg = l_h == 0.0
    safe_lh = np.where(vertical_seg, 1.0, l_h)
    c_h = np.where(vertical_seg, 1.0, d[..., 0] / safe_lh)
    s_h = np.where(vertical_seg, 0.0, d[..., 1] / safe_lh)
    if attitudes is not None and np.any(vertical_seg):
        q = np.asarray(attitudes, dtype=float)
        w, x, y, z = np.moveaxis(q, -1, 0)
        hc, hs = 1.0 - 2.0 * (y * y + z * z), 2.0 * (w * z + x * y)
        n = np.hypot(hc, hs)
        ok = vertical_seg & (n > 0.0)
        n = np.where(n > 0.0, n, 1.0)
        c_h = np.where(ok, hc / n, c_h)
        s_h = np.where(ok, hs / n, s_h)
    return c_h, s_h, l_h, length


def _batch_geometry(positions, wp_from, wp_to, attitudes):
    """Return (p_k, angles, track errors, unit tangent) of the segments (MATH.md §2)."""
    p = _as_rows(positions, 'positions')
    p0 = _as_rows(wp_from, 'wp_from')
    d = _as_rows(wp_to, 'wp_to') - p0
    c_h, s_h, l_h, length = _batch_azimuth(d, attitudes)
    c_v = l_h / length
    s_v = -d[..., 2] / length
    r = p - p0
    a = c_h * r[..., 0] + s_h * r[..., 1]
    x_e = c_v * a - s_v * r[..., 2]
    y_e = -s_h * r[..., 0] + c_h * r[..., 1]
    z_e = s_v * a + c_v * r[..., 2]
    direction = np.stack(np.broadcast_arrays(c_v * c_h, c_v * s_h, -s_v), axis=-1)
    return p0, c_h, s_h, c_v, s_v, x_e, y_e, z_e, direction


# ---------------------------------------------------------------------------------------
# The shared tails: lookahead triangles, compensations, quaternion and LOS point


def _lookaheads(name: str, value) -> Union[float, np.ndarray]:
    """Return a lookahead (m): one for every row, or an array (N,) of one per row."""
    if np.ndim(value) == 0:
        return check_lookahead(name, value)
    a = np.asarray(value, dtype=float)
    if a.ndim != 1 or not np.all(np.isfinite(a) & (a > 0.0)):
        raise ValueError(f'{name} must be finite distances > 0 m, one per row, got {value!r}')
    return a


def _lookahead(delta: float, error: np.ndarray):
    """(cos, sin) of atan(error / delta) from its triangle, per row (MATH.md §5.1)."""
    return lookahead_cos_sin(delta, error, np.sqrt)


def _direction(x, y, min_speed: float):
    """(cos, sin) of atan2(y, x) per row; (1, 0) below ``min_speed`` or at rest (§4)."""
    speed = np.hypot(x, y)
    ok = (speed >= min_speed) & (speed > 0.0)
    safe = np.where(ok, speed, 1.0)
    return np.where(ok, x / safe, 1.0), np.where(ok, y / safe, 0.0)


def _minus_sideslip(c_psi, s_psi, u_h, v, min_speed: float):
    """(cos, sin) of psi - beta, beta = atan2(v, u_h) (MATH.md §4, §5.2)."""
    c_b, s_b = _direction(u_h, v, min_speed)
    return angle_difference(c_psi, s_psi, c_b, s_b)


def _plus_angle_of_attack(c_th, s_th, u, w, min_speed: float):
    """(cos, sin) of theta + alpha, alpha = atan2(w, u) (MATH.md §4, §5.2)."""
    c_al, s_al = _direction(u, w, min_speed)
    return angle_sum(c_th, s_th, c_al, s_al)


def _pitch(attitudes):
    """(cos theta, sin theta) per row from zero-roll quaternions; level when None (§4)."""
    if attitudes is None:
        return 1.0, 0.0
    q = np.asarray(attitudes, dtype=float)
    s_p = np.clip(2.0 * (q[..., 0] * q[..., 2] - q[..., 1] * q[..., 3]), -1.0, 1.0)
    return np.sqrt(1.0 - s_p * s_p), s_p


def _command(c_psi, s_psi, c_th, s_th, p0, x_e, y_e, z_e, delta: float,
             direction) -> LOSBatch:
    """Assemble q_z(psi_d) ⊗ q_y(theta_d) (§5.3–5.4) and the LOS point delta beyond x_e."""
    q = quat.from_cos_sin_batch(*np.broadcast_arrays(c_psi, s_psi, c_th, s_th))
    los = p0 + (x_e + delta)[..., None] * direction
    return LOSBatch(q, x_e, y_e, z_e, los)


# ---------------------------------------------------------------------------------------
# The laws


@_chunked
def coupled_batch(positions, wp_from, wp_to, lookahead_h: float, lookahead_v: float,
                  velocities=None, attitudes=None, *,
                  min_speed: float = DEFAULT_MIN_SPEED,
                  compensate_sideslip: bool = True,
                  compensate_angle_of_attack: bool = True) -> LOSBatch:
    """
    Vectorised :func:`~quatlos_ros.guidance.los.coupled` (MATH.md §3.3, §5).

    ``lookahead_h`` and ``lookahead_v`` (m): one for all rows, or one per row, (N,).
    """
    delta_h = _lookaheads('lookahead_h', lookahead_h)
    delta_v = _lookaheads('lookahead_v', lookahead_v)
    p0, c_h, s_h, c_v, s_v, x_e, y_e, z_e, direction = _batch_geometry(
        positions, wp_from, wp_to, attitudes)
    c_psi, s_psi = angle_sum(c_h, s_h, *_lookahead(delta_h, -y_e))   # pi_h + phi
    c_th, s_th = angle_sum(c_v, s_v, *_lookahead(delta_v, z_e))      # pi_v + vartheta
    if velocities is not None:
        vel = _as_rows(velocities, 'velocities')
        u, v, w = vel[..., 0], vel[..., 1], vel[..., 2]
        if compensate_sideslip:
            c_p, s_p = _pitch(attitudes)
            c_psi, s_psi = _minus_sideslip(c_psi, s_psi, u * c_p + w * s_p, v, min_speed)
        if compensate_angle_of_attack:
            c_th, s_th = _plus_angle_of_attack(c_th, s_th, u, w, min_speed)
    return _command(c_psi, s_psi, c_th, s_th, p0, x_e, y_e, z_e, delta_h, direction)


@_chunked
def horizontal_batch(positions, wp_from, wp_to, lookahead: float, velocities=None, *,
                     min_speed: float = DEFAULT_MIN_SPEED,
                     compensate: bool = True, attitudes=None) -> LOSBatch:
    """Vectorised :func:`~quatlos_ros.guidance.los.horizontal` (MATH.md §3.1, §5)."""
    delta = check_lookahead('lookahead', lookahead)
    p = _as_rows(positions, 'positions')
    p0 = _as_rows(wp_from, 'wp_from')
    c_h, s_h, _, _ = _batch_azimuth(_as_rows(wp_to, 'wp_to') - p0, attitudes)
    # The horizontal law ignores depth: x_e, y_e in the plane, the LOS point at the
    # vehicle's own depth.
    r = p - p0
    x_e = c_h * r[..., 0] + s_h * r[..., 1]
    y_e = -s_h * r[..., 0] + c_h * r[..., 1]
    c_psi, s_psi = angle_sum(c_h, s_h, *_lookahead(delta, -y_e))      # pi_h + phi
    if velocities is not None and compensate:
        vel = _as_rows(velocities, 'velocities')
        c_psi, s_psi = _minus_sideslip(c_psi, s_psi, vel[..., 0], vel[..., 1], min_speed)
    zeros = np.zeros_like(c_psi)
    level_from = np.array(np.broadcast_to(p0, p.shape))
    level_from[..., 2] = p[..., 2]
    direction = np.stack(np.broadcast_arrays(c_h, s_h, zeros), axis=-1)
    return _command(c_psi, s_psi, 1.0, zeros, level_from, x_e, y_e, zeros, delta,
                    direction)


@_chunked
def vertical_batch(positions, wp_from, wp_to, lookahead: float, velocities=None, *,
                   min_speed: float = DEFAULT_MIN_SPEED,
                   compensate: bool = True, attitudes=None) -> LOSBatch:
    """Vectorised :func:`~quatlos_ros.guidance.los.vertical` (MATH.md §3.2, §5)."""
    delta = check_lookahead('lookahead', lookahead)
    p0, c_h, s_h, c_v, s_v, x_e, y_e, z_e, direction = _batch_geometry(
        positions, wp_from, wp_to, attitudes)
    c_th, s_th = angle_sum(c_v, s_v, *_lookahead(delta, z_e))         # pi_v + vartheta
    if velocities is not None and compensate:
        vel = _as_rows(velocities, 'velocities')
        c_th, s_th = _plus_angle_of_attack(c_th, s_th, vel[..., 0], vel[..., 2], min_speed)
    return _command(c_h, s_h, c_th, s_th, p0, x_e, y_e, z_e, delta, direction)


@_chunked
def euler_coupled_batch(positions, wp_from, wp_to, lookahead_h: float,
                        lookahead_v: float, velocities=None, attitudes=None, *,
                        min_speed: float = DEFAULT_MIN_SPEED,
                        compensate_sideslip: bool = True,
                        compensate_angle_of_attack: bool = True
                        ) -> Tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`~quatlos_ros.guidance.euler.euler_coupled`: (psi_d, theta_d), rad."""
    delta_h = check_lookahead('lookahead_h', lookahead_h)
    delta_v = check_lookahead('lookahead_v', lookahead_v)
    p = _as_rows(positions, 'positions')
    p0 = _as_rows(wp_from, 'wp_from')
    d = _as_rows(wp_to, 'wp_to') - p0
    pi_h = np.arctan2(d[..., 1], d[..., 0])
    pi_v = np.arctan2(-d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    r = p - p0
    a = np.cos(pi_h) * r[..., 0] + np.sin(pi_h) * r[..., 1]
    y_e = -np.sin(pi_h) * r[..., 0] + np.cos(pi_h) * r[..., 1]
    z_e = np.sin(pi_v) * a + np.cos(pi_v) * r[..., 2]
    beta = alpha = 0.0
    if velocities is not None:
        vel = _as_rows(velocities, 'velocities')
        u, v, w = vel[..., 0], vel[..., 1], vel[..., 2]
        if compensate_sideslip:
            theta = 0.0 if attitudes is None else quat.to_yaw_pitch_batch(attitudes)[1]
            u_h = u * np.cos(theta) + w * np.sin(theta)
            beta = np.where(np.hypot(u_h, v) >= min_speed, np.arctan2(v, u_h), 0.0)
        if compensate_angle_of_attack:
            alpha = np.where(np.hypot(u, w) >= min_speed, np.arctan2(w, u), 0.0)
    return (pi_h - beta + np.arctan(-y_e / delta_h),
            pi_v + alpha + np.arctan(z_e / delta_v))
