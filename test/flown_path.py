"""
Track oracles on the path the guidance flies, fillets included (MATH.md §9.2).

With ``turn_radius`` > 0 the vehicle does not pass through a corner waypoint: it follows a
circular fillet that cuts the corner. The system tests therefore judge a run against the
path flown as the library draws it (``Guidance.flown_path()`` on the nodes' settings), a
polyline, instead of the raw waypoints: whatever the default turn radius, the same checks
hold. Sharp corners (``turn_radius`` 0) give back the waypoints themselves.

numpy and the guidance library only.
"""

from typing import NamedTuple, Sequence

import numpy as np

from quatlos_ros.guidance import Guidance, GuidanceConfig

#: Polyline pieces longer than this (m) are straight parts of legs, the rest fillet chords.
STRAIGHT_PIECE = 1.5
#: Spacing of the fillet points (m), well below STRAIGHT_PIECE.
SPACING = 0.25


def flown_path(waypoints: Sequence[Sequence[float]],
               config: GuidanceConfig = None) -> np.ndarray:
    """Return the path flown through ``waypoints`` with ``config``, (M, 3) NED m."""
    guidance = Guidance(GuidanceConfig() if config is None else config)
    guidance.set_path(waypoints, position=np.asarray(waypoints, dtype=float)[0])
    return guidance.flown_path(SPACING)


def _nearest(points: np.ndarray, path: np.ndarray):
    """Return per point (piece index, fraction along it, foot point), horizontal metric."""
    a = path[:-1]
    d = path[1:] - a
    r = points[:, None, :2] - a[None, :, :2]
    l2 = np.einsum('ij,ij->i', d[:, :2], d[:, :2])
    t = np.clip(np.einsum('nij,ij->ni', r, d[:, :2]) / np.where(l2 > 0.0, l2, 1.0), 0.0, 1.0)
    e = r - t[..., None] * d[None, :, :2]
    k = np.argmin(np.einsum('nij,nij->ni', e, e), axis=1)
    fraction = t[np.arange(len(points)), k]
    foot = a[k] + fraction[:, None] * d[k]
    return k, fraction, foot


def pass_points(waypoints: Sequence[Sequence[float]], path: np.ndarray) -> np.ndarray:
    """Return, for each waypoint after the first, the point of ``path`` nearest to it."""
    return _nearest(np.asarray(waypoints, dtype=float)[1:], path)[2]


def closest_approaches(positions: np.ndarray, points: np.ndarray) -> np.ndarray:
    """
    Return the smallest distance (m) from the track ``positions`` to each of ``points``.

    The track is the polyline through the samples (the vehicle moves continuously between
    them): a probe that missed samples of a fast lockstep run (a reliable depth-10 writer
    overwrites what a slow reader has not taken) leaves a chord, not a hole, near a corner.
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        return np.linalg.norm(p[None, :, :] - points[:, None, :], axis=2).min(axis=1)
    a, d = p[:-1], p[1:] - p[:-1]
    length2 = np.einsum('ij,ij->i', d, d)
    rel = points[:, None, :] - a[None, :, :]                      # (M, N-1, 3)
    t = np.einsum('mnk,nk->mn', rel, d) / np.where(length2 > 0.0, length2, 1.0)
    t = np.clip(t, 0.0, 1.0)
    gap = rel - t[:, :, None] * d[None, :, :]
    return np.sqrt(np.einsum('mnk,mnk->mn', gap, gap).min(axis=1))


class PathErrors(NamedTuple):
    """Per sample: signed horizontal offset, depth offset, and the straight-part position."""

    cross: np.ndarray          # m, > 0 to starboard of the piece (MATH.md §1.5)
    vertical: np.ndarray       # m, > 0 below the path
    straight: np.ndarray       # bool: nearest to a straight part of a leg
    along: np.ndarray          # m from the start of that straight part
    remaining: np.ndarray      # m to its end


def path_errors(positions: np.ndarray, path: np.ndarray) -> PathErrors:
    """Return the track errors of ``positions`` (N, 3) from the polyline ``path`` (M, 3)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    k, fraction, foot = _nearest(p, path)
    d = path[1:] - path[:-1]
    length = np.hypot(d[:, 0], d[:, 1])[k]
    unit = d[k, :2] / np.where(length > 0.0, length, 1.0)[:, None]
    offset = p[:, :2] - foot[:, :2]
    cross = unit[:, 0] * offset[:, 1] - unit[:, 1] * offset[:, 0]
    return PathErrors(cross, p[:, 2] - foot[:, 2], length > STRAIGHT_PIECE,
                      fraction * length, (1.0 - fraction) * length)
