"""
The ocean current of a simulated mission: constant, or changing in time (MATH.md §7.2).

A :class:`CurrentSchedule` starts from the current at t = 0 (``current_ned``, NED m/s) and
follows breakpoints ``(t, c_n, c_e, c_d)`` (s, NED m/s), linear in time between them and
held after the last: Fossen's MSS ``SIMremus100`` veers and strengthens its current during
the run, which a few dozen breakpoints reproduce. The simulator holds the current over each
physics step at its value at the step's start, as it holds the actuators' commands; the
water's own acceleration is not a force on the vehicle (as in MSS).
"""

import bisect
import math
from typing import Optional, Sequence, Tuple

Vector3 = Tuple[float, float, float]
Breakpoint = Tuple[float, float, float, float]


def checked_breakpoints(breakpoints: Sequence[Sequence[float]],
                        what: str = 'current_schedule') -> Tuple[Breakpoint, ...]:
    """
    Return ``breakpoints`` as a tuple of ``(t, c_n, c_e, c_d)`` float tuples.

    ``ValueError`` naming ``what`` unless every row is 4 finite numbers, the first time > 0
    (the current at t = 0 is ``current_ned``) and the times strictly increase.
    """
    try:
        rows = tuple(tuple(float(c) for c in row) for row in breakpoints)
    except (TypeError, ValueError):
        raise ValueError(f'{what} must be rows of (t s, north, east, down m/s), got '
                         f'{breakpoints!r}') from None
    if not rows:
        raise ValueError(f'{what} must have at least one row (t s, north, east, down m/s)')
    last = 0.0
    for i, row in enumerate(rows):
        if len(row) != 4 or not all(math.isfinite(c) for c in row):
            raise ValueError(f'{what}[{i}] must be 4 finite numbers (t s, north, east, down '
                             f'm/s), got {breakpoints[i]!r}')
        if not row[0] > last:
            raise ValueError(f'{what}[{i}]: times must be > 0 s and strictly increasing, '
                             f'got t = {row[0]!r} s after {last!r} s')
        last = row[0]
    return rows


class CurrentSchedule:
    """
    The current (NED m/s) at a time (s): ``current_ned`` at 0, then the breakpoints.

    Linear in time from ``current_ned`` at 0 to the first breakpoint and between
    consecutive breakpoints, the last breakpoint's current after it (a current held until
    a time is a breakpoint at that time with the same current).
    """

    __slots__ = ('_times', '_currents')

    def __init__(self, current_ned: Vector3,
                 breakpoints: Optional[Sequence[Sequence[float]]] = None) -> None:
        """Build the schedule; ``ValueError`` for invalid breakpoints (see above)."""
        rows = checked_breakpoints(breakpoints) if breakpoints else ()
        self._times = (0.0,) + tuple(row[0] for row in rows)
        self._currents = (tuple(float(c) for c in current_ned),) + tuple(row[1:] for row in rows)

    @property
    def constant(self) -> bool:
        """Return True if the current never changes (no breakpoints)."""
        return len(self._times) == 1

    def at(self, t: float) -> Vector3:
        """Return the current (north, east, down m/s) at time ``t`` (s)."""
        times, currents = self._times, self._currents
        k = bisect.bisect_right(times, t)
        if k >= len(times):
            return currents[-1]
        if k == 0:
            return currents[0]
        t0, t1 = times[k - 1], times[k]
        a = (t - t0) / (t1 - t0)
        c0, c1 = currents[k - 1], currents[k]
        return (c0[0] + a * (c1[0] - c0[0]), c0[1] + a * (c1[1] - c0[1]),
                c0[2] + a * (c1[2] - c0[2]))
