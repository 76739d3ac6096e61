"""
One log line per kind of problem and period, however many bad messages arrive.

ROS-free (it takes any logger with ``warning`` / ``error`` methods), so it is unit-tested
without rclpy; the nodes pass their rclpy logger.
"""

import math
import time
from typing import Callable, Dict


class LogLimiter:
    """
    At most one log line per key and period; the lines held back are counted.

    rclpy's own ``throttle_duration_sec`` inspects the caller's frame on every call, about
    1 ms even when the line is suppressed: too slow for a flood of bad messages. Keys
    name a class of problem (e.g. ``'path:non_finite'``), so one kind of bad input cannot
    hide another in the log.
    """

    def __init__(self, logger, period: float) -> None:
        """Log through ``logger`` (an rclpy logger), one line per key per ``period`` s."""
        self._logger = logger
        self._period = float(period)
        self._next: Dict[str, float] = {}
        self._held: Dict[str, int] = {}

    def warning(self, key: str, message: str) -> bool:
        """Log ``message`` as a warning unless ``key`` was logged within the period."""
        return self._emit(self._logger.warning, key, message)

    def error(self, key: str, message: str) -> bool:
        """Log ``message`` as an error unless ``key`` was logged within the period."""
        return self._emit(self._logger.error, key, message)

    def _emit(self, log: Callable[[str], object], key: str, message: str) -> bool:
        now = time.monotonic()
        if now < self._next.get(key, -math.inf):
            self._held[key] = self._held.get(key, 0) + 1
            return False
        self._next[key] = now + self._period
        if key in self._held:           # lines held back since this key's last one
            message = (f'{message} [{self._held.pop(key)} more like it in the last '
                       f'{self._period:g} s]')
        log(message)
        return True
