"""
Circular fillets at the corners of a waypoint path (MATH.md §9.2–9.4).

With a turn radius R_t > 0 every corner p_j between two legs with a horizontal direction
is rounded by a horizontal circular arc tangent to both legs, with the depth linear in
arc length between the two tangent points (a piece of helix). Built once per path,
vectorised (:func:`build`); per message the path manager calls :func:`arc_track`, which
projects the vehicle on the arc and returns the virtual segment the laws follow there:
from the foot point along the arc's unit tangent (MATH.md §9.3). Trig-free at set time
except the sweep angle of each arc (for its length); per message one ``atan2`` gives the
angle travelled along the arc (its length, depth and the distance to go).
"""

import math
from typing import List, NamedTuple, Sequence, Tuple

import numpy as np

Point = Tuple[float, float, float]

#: Columns of one arc row (:attr:`Fillets.rows`, the floats :func:`arc_track` reads):
#: centre (cx, cy), radius, turn sign (+1 starboard, -1 port), unit radius to the entry
#: (e0x, e0y), entry depth z_in, slope dz / ds_h, sweep (rad), stretch √(1 + slope²),
#: the entry and exit leg directions (ax, ay), (bx, by), entry and exit points.
ARC_COLUMNS = ('cx', 'cy', 'radius', 'sign', 'e0x', 'e0y', 'z_in', 'slope', 'sweep',
               'stretch', 'ax', 'ay', 'bx', 'by', 'tix', 'tiy', 'tiz', 'tox', 'toy', 'toz')

#: A leg has a horizontal direction for a fillet when ℓ_h >= this times its length
#: (steeper than 89.99994° it counts as vertical: a fillet would be a vertical helix).
MIN_HORIZONTAL_FRACTION = 1e-6

#: Only corners with cos Δχ = a · b >= this are rounded (Δχ <= 120°, MATH.md §9.2): a
#: fillet misses its waypoint by R (sec(Δχ / 2) - 1), more than its radius beyond 120°
#: and without bound towards a reversal, where no circle is tangent to both legs.
MIN_FILLET_COS = -0.5


class Fillets(NamedTuple):
    """
    The fillets of one path, one row per waypoint (MATH.md §9.2).

    ``has`` (N+1,) marks the rounded corners (never the first and last waypoints);
    ``tangent_distance`` s_j, m, horizontal, from the waypoint to each tangent point;
    ``radius`` the radius in force (R_t, or less where s_j was capped); ``length`` the
    3-D arc length, m, and ``length_h`` its horizontal length; ``rows`` the
    :data:`ARC_COLUMNS` (zeros where ``has`` is false); ``capped`` the indices whose
    radius was reduced.
    """

    has: np.ndarray
    tangent_distance: np.ndarray
    radius: np.ndarray
    length: np.ndarray
    length_h: np.ndarray
    rows: np.ndarray
    capped: np.ndarray


def build(points: np.ndarray, turn_radius: float) -> Fillets:
    """
    Return the fillets of the path ``points`` (N+1, 3), NED m, for turn radius R_t (m).

    At corner j, with a and b the horizontal unit directions of the legs before and after
    it: tan(Δχ / 2) = |a × b| / (1 + a · b) (trig-free), the tangent points lie
    s_j = R_t tan(Δχ / 2) before and after p_j, capped at half the shorter adjacent
    horizontal leg (the radius then shrinks to s_j / tan(Δχ / 2)), and the centre is R
    to the side of the turn (MATH.md §9.2). No fillet at the ends, at a vertical leg, at
    collinear legs (Δχ = 0) or where the course changes by more than 120°
    (:data:`MIN_FILLET_COS`), nor anywhere when R_t = 0.
    """
    points = np.asarray(points, dtype=float)
    n = len(points)
    d = np.diff(points, axis=0)
    l_h = np.hypot(d[:, 0], d[:, 1])
    # Legs (nearly) vertical have no direction to round: l_h = 0 stands for them here.
    l_h = np.where(l_h >= MIN_HORIZONTAL_FRACTION * np.linalg.norm(d, axis=1), l_h, 0.0)
    with np.errstate(invalid='ignore', divide='ignore'):
        u_h = np.where(l_h[:, None] > 0.0, d[:, :2] / l_h[:, None], 0.0)
    has = np.zeros(n, dtype=bool)
    s = np.zeros(n)
    radius = np.zeros(n)
    length = np.zeros(n)
    length_h = np.zeros(n)
    rows = np.zeros((n, len(ARC_COLUMNS)))
    capped = np.zeros(n, dtype=bool)
    if n < 3 or not turn_radius > 0.0:
        return Fillets(has, s, radius, length, length_h, rows, np.flatnonzero(capped))
    a, b = u_h[:-1], u_h[1:]
    la, lb = l_h[:-1], l_h[1:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]
    ok = (la > 0.0) & (lb > 0.0) & (cross != 0.0) & (dot >= MIN_FILLET_COS)
    with np.errstate(invalid='ignore', divide='ignore'):
        tan_half = np.where(ok, np.abs(cross) / np.where(ok, 1.0 + dot, 1.0), 0.0)
        s_full = turn_radius * tan_half
        s_max = 0.5 * np.minimum(la, lb)
        cut = ok & (s_full > s_max)
        s_in = np.where(cut, s_max, s_full)
        r_in = np.where(cut, s_in / np.where(ok, tan_half, 1.0), turn_radius)
    ok &= (s_in > 0.0) & (r_in > 0.0)
    inner = np.flatnonzero(ok) + 1                     # waypoint indices with a fillet
    if inner.size == 0:
        return Fillets(has, s, radius, length, length_h, rows, np.flatnonzero(capped))
    k = inner - 1                                      # index into the corner arrays
    sj, rj = s_in[k], r_in[k]
    sign = np.where(cross[k] > 0.0, 1.0, -1.0)
    t_in = points[inner] - (sj / la[k])[:, None] * d[inner - 1]
    t_out = points[inner] + (sj / lb[k])[:, None] * d[inner]
    aj, bj = a[k], b[k]
    # The centre lies R to the turn's side of the entry: starboard normal (-a_y, a_x).
    normal = sign[:, None] * np.column_stack((-aj[:, 1], aj[:, 0]))
    centre = t_in[:, :2] + rj[:, None] * normal
    e0 = -normal
    sweep = np.arctan2(np.abs(cross[k]), dot[k])
    arc_h = rj * sweep
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
        slope = (t_out[:, 2] - t_in[:, 2]) / arc_h
        stretch = np.sqrt(1.0 + slope * slope)
    # A helix too steep to represent (an arc of no horizontal length) stays a sharp corner.
    keep = np.isfinite(stretch)
    if not keep.all():
        inner, k, sj, rj, sign, t_in, t_out, aj, bj, centre, e0, sweep, arc_h, slope, \
            stretch = (x[keep] for x in (inner, k, sj, rj, sign, t_in, t_out, aj, bj,
                                         centre, e0, sweep, arc_h, slope, stretch))
    has[inner] = True
    s[inner] = sj
    radius[inner] = rj
    length_h[inner] = arc_h
    length[inner] = arc_h * stretch
    capped[inner] = cut[k]
    rows[inner] = np.column_stack((centre, rj, sign, e0, t_in[:, 2], slope, sweep, stretch,
                                   aj, bj, t_in, t_out))
    return Fillets(has, s, radius, length, length_h, rows, np.flatnonzero(capped))


def arc_track(px: float, py: float, row: Sequence[float]) -> Tuple[Point, Point, float]:
    """
    Project (px, py) on an arc; return (foot, foot + unit tangent, length to go), m.

    The foot is the closest point of the arc, C + R e with e the unit radius towards the
    vehicle (the entry point where the vehicle is at the centre or still behind the arc's
    start, the exit point where it is past the arc's end), at the depth of the helix
    there; the tangent is the arc's 3-D unit tangent (MATH.md §9.3). The length to go is
    the 3-D arc length from the foot to the exit.
    """
    (cx, cy, radius, sign, e0x, e0y, z_in, slope, sweep, stretch) = row[:10]
    rx = px - cx
    ry = py - cy
    r = math.sqrt(rx * rx + ry * ry)
    if r > 0.0:
        ex = rx / r
        ey = ry / r
        # Angle from the entry radius in the turn's direction (MATH.md §9.3), in (-pi, pi]:
        # "+ 0.0" turns a -0.0 cross product into +0.0, so the point opposite the entry
        # radius (on the entry half-plane, not behind it) is at +pi, past the exit.
        sigma = math.atan2(sign * (e0x * ey - e0y * ex) + 0.0, e0x * ex + e0y * ey)
        if sigma < 0.0:
            ex, ey, sigma = e0x, e0y, 0.0
        elif sigma > sweep:
            # Past the exit radius: the foot is the exit point T_out (columns tox, toy).
            ex = (row[17] - cx) / radius
            ey = (row[18] - cy) / radius
            sigma = sweep
    else:
        ex, ey, sigma = e0x, e0y, 0.0
    foot = (cx + radius * ex, cy + radius * ey, z_in + slope * radius * sigma)
    tx = -sign * ey / stretch
    ty = sign * ex / stretch
    tz = slope / stretch
    return (foot, (foot[0] + tx, foot[1] + ty, foot[2] + tz),
            (sweep - sigma) * radius * stretch)


def polyline(points: np.ndarray, fillets: Fillets, spacing: float = 1.0) -> np.ndarray:
    """
    Return the path flown as a polyline of shape (M, 3), NED m, arcs sampled finely.

    The waypoints themselves where a corner is sharp; where it is rounded, the tangent
    points and arc points at most ``spacing`` m apart (horizontally). For display (the
    markers, plots): uses trigonometry, once.
    """
    points = np.asarray(points, dtype=float)
    out: List[np.ndarray] = [points[:1]]
    spacing = float(spacing)
    if not (spacing > 0.0 and math.isfinite(spacing)):
        raise ValueError(f'spacing must be a finite distance > 0 m, got {spacing!r}')
    col = {name: i for i, name in enumerate(ARC_COLUMNS)}
    for j in range(1, len(points)):
        if not fillets.has[j]:
            out.append(points[j:j + 1])
            continue
        row = fillets.rows[j]
        pieces = max(1, int(math.ceil(fillets.length_h[j] / spacing)))
        sigma = np.linspace(0.0, row[col['sweep']], pieces + 1)
        e0 = row[col['e0x']] + 1j * row[col['e0y']]
        # Rotate the entry radius by sigma in the turn's direction (complex numbers).
        e = e0 * np.exp(1j * row[col['sign']] * sigma)
        arc = np.column_stack((row[col['cx']] + row[col['radius']] * e.real,
                               row[col['cy']] + row[col['radius']] * e.imag,
                               row[col['z_in']] + row[col['slope']] * row[col['radius']]
                               * sigma))
        arc[0] = row[col['tix']:col['tiz'] + 1]
        arc[-1] = row[col['tox']:col['toz'] + 1]
        out.append(arc)
    return np.concatenate(out)
