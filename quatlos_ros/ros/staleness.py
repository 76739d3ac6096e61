"""
Odometry staleness and stamp order for ``guidance_node``: a ROS-free state machine.

The guidance node gives no output while odometry is stale. Two clocks decide it, both
passed in as integer nanoseconds so the logic runs (and is tested) without ROS:

- the node clock (``now_ns``: the ROS clock, simulation time under ``use_sim_time``):
  odometry is stale when none has arrived for ``timeout_ns`` of it;
- a steady clock (``steady_ns``): odometry is also stale when neither odometry came nor
  the node clock moved for ``timeout_ns`` of steady time (the simulator died and took
  ``/clock`` with it, so the node clock froze, however shortly after the last odometry
  its last ``/clock`` came).

The odometry callback only calls :meth:`StalenessMonitor.on_odometry` (no clock read on
the latency-critical path); the arrival time is taken by the periodic :meth:`check`, at
its resolution. Stamps must not go backwards: an older stamp than the newest accepted one
is refused (equal stamps pass). The order is forgotten when odometry goes stale (a
restarted publisher restarts its stamps), when the node clock jumps back (a simulation
restart, a bag loop) and on :meth:`reset`.
"""

import enum
from typing import Optional


class OdometryVerdict(enum.Enum):
    """What :meth:`StalenessMonitor.on_odometry` made of one odometry stamp."""

    ACCEPTED = 'accepted'
    #: Accepted, and it ended a stale period: the output resumes.
    RESUMED = 'resumed'
    #: Older than the newest accepted stamp: dropped.
    OUT_OF_ORDER = 'out of order'


class StalenessMonitor:
    """
    Decide whether odometry is stale and whether a stamp is in order.

    ``timeout_ns``: the odometry timeout (node clock, and steady time for a frozen node
    clock), ns, > 0. ``now_ns`` / ``steady_ns``: the node clock and the steady clock at
    creation, ns (no odometry has arrived yet: stale after the timeout).
    """

    def __init__(self, timeout_ns: int, now_ns: int, steady_ns: int) -> None:
        """Start fresh, with no odometry yet and no stamp order."""
        self.timeout_ns = int(timeout_ns)
        self._stale = False
        self._last_stamp_ns: Optional[int] = None     # newest accepted; None: any passes
        self._received = 0                # accepted odometry messages, ever
        self._seen = 0                    # that count at the last check
        self._out_of_order = 0
        self._arrival_ns = int(now_ns)    # node clock at the check that saw the last odometry
        self._clock_ns = int(now_ns)      # node clock at the last check
        self._clock_moved_steady_ns = int(steady_ns)   # steady time it last moved (or odometry)

    @property
    def stale(self) -> bool:
        """Return True while odometry is stale, so the node gives no output."""
        return self._stale

    @property
    def received(self) -> int:
        """Return the number of accepted odometry messages."""
        return self._received

    @property
    def out_of_order(self) -> int:
        """Return the number of odometry messages dropped as older than the newest one."""
        return self._out_of_order

    def age_ns(self, now_ns: int) -> int:
        """Return the node-clock time since the last odometry was noticed, ns."""
        return int(now_ns) - self._arrival_ns

    def on_odometry(self, stamp_ns: int) -> OdometryVerdict:
        """Judge one valid odometry message by its stamp (ns); no clock is read."""
        last = self._last_stamp_ns
        if last is not None and stamp_ns < last:
            self._out_of_order += 1
            return OdometryVerdict.OUT_OF_ORDER
        self._last_stamp_ns = stamp_ns
        self._received += 1
        if self._stale:
            self._stale = False
            return OdometryVerdict.RESUMED
        return OdometryVerdict.ACCEPTED

    def check(self, now_ns: int, steady_ns: int) -> bool:
        """
        Take the arrival time of new odometry, or decide staleness; call periodically.

        ``now_ns``: node clock, ``steady_ns``: steady clock, ns. Returns True exactly when
        odometry has just become stale.
        """
        if now_ns != self._clock_ns or self._received != self._seen:
            self._clock_ns = now_ns
            self._clock_moved_steady_ns = steady_ns
        if self._received != self._seen:
            self._seen = self._received
            self._arrival_ns = now_ns
            return False
        age_ns = now_ns - self._arrival_ns
        if age_ns < 0:
            # The node clock jumped back (simulation restart, bag loop): start over.
            self._arrival_ns = now_ns
            self._last_stamp_ns = None
            return False
        clock_frozen = steady_ns - self._clock_moved_steady_ns > self.timeout_ns
        if self._stale or not (age_ns > self.timeout_ns or clock_frozen):
            return False
        self._stale = True
        # A publisher that restarted its clock must be able to come back.
        self._last_stamp_ns = None
        return True

    def reset(self) -> None:
        """Forget the stamp order (the path was dropped: any stamp may start again)."""
        self._last_stamp_ns = None
