"""
The simulator's lockstep handshake: a ROS-free state machine with an injected clock.

In lockstep the simulator publishes odometry stamped t_k and waits for the
``desired_attitude`` stamped exactly t_k before it advances one odometry period. The
node tells :class:`Lockstep` what happened (``published``, ``answer``, ``timeout``,
``rearm``) with the steady-clock time in integer nanoseconds; the class answers what to
do next (an :class:`Action`). It reads no clock itself and imports nothing from ROS.

- *Holding* (before the first answer, and again after :meth:`Lockstep.rearm`, which
  ``sim/reset`` calls): no guidance is answering yet (or an idle guidance publishes
  nothing). A timeout republishes the same odometry (:attr:`Action.REPUBLISH`); the
  vehicle does not move.
- *Running* (after the first answer): the answer for t_k advances
  (:attr:`Action.ADVANCE`); a missing answer for ``timeout_ns`` advances with the last
  command (:attr:`Action.ADVANCE_ON_TIMEOUT`).
- An answer with any other stamp, or a second answer for the same stamp, is dropped
  (:attr:`Action.DROP`). A timeout that is not yet due (a timer that fired early) does
  nothing (:attr:`Action.WAIT`).
"""

import enum
from typing import Optional


class Action(enum.Enum):
    """What the simulator does after a lockstep event."""

    WAIT = 'wait'
    DROP = 'drop'
    ADVANCE = 'advance'
    ADVANCE_ON_TIMEOUT = 'advance on timeout'
    REPUBLISH = 'republish'


class Lockstep:
    """
    Lockstep bookkeeping: the stamp awaited, its deadline, holding or running.

    ``timeout_ns``: steady time to wait for an answer, ns, > 0.
    """

    def __init__(self, timeout_ns: int) -> None:
        """Start holding, with nothing published yet."""
        self.timeout_ns = int(timeout_ns)
        self._holding = True
        self._awaiting_ns: Optional[int] = None
        self._deadline_ns: Optional[int] = None

    @property
    def holding(self) -> bool:
        """Return whether no answer has come since the start or the last re-arm."""
        return self._holding

    @property
    def awaiting_ns(self) -> Optional[int]:
        """Return the odometry stamp whose answer is awaited (ns), or None."""
        return self._awaiting_ns

    def published(self, stamp_ns: int, now_ns: int) -> None:
        """Odometry stamped ``stamp_ns`` went out at steady time ``now_ns``: await it."""
        self._awaiting_ns = int(stamp_ns)
        self._deadline_ns = int(now_ns) + self.timeout_ns

    def answer(self, stamp_ns: int) -> Action:
        """Take a valid ``desired_attitude`` stamped ``stamp_ns``: ADVANCE or DROP."""
        if self._awaiting_ns is None or stamp_ns != self._awaiting_ns:
            return Action.DROP
        self._awaiting_ns = None       # a second answer for the same stamp is dropped
        self._deadline_ns = None
        self._holding = False
        return Action.ADVANCE

    def timeout(self, now_ns: int) -> Action:
        """Handle the answer timer firing at steady time ``now_ns``: WAIT, REPUBLISH, advance."""
        if self._deadline_ns is None or now_ns < self._deadline_ns:
            return Action.WAIT
        if self._holding:
            return Action.REPUBLISH
        return Action.ADVANCE_ON_TIMEOUT

    def rearm(self) -> None:
        """Hold again until the next answer (``sim/reset``)."""
        self._holding = True
