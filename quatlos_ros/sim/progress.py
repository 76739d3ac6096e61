"""A one-line progress bar (standard library only): done / total, rate, ETA."""

import math
import sys
import threading
import time
from typing import Any, Callable, Optional


def format_duration(seconds: float) -> str:
    """Return ``m:ss`` or ``h:mm:ss`` (``--:--`` when unknown)."""
    if not math.isfinite(seconds) or seconds < 0.0:
        return '--:--'
    total = int(round(seconds))
    hours, rest = divmod(total, 3600)
    minutes, secs = divmod(rest, 60)
    return f'{hours}:{minutes:02d}:{secs:02d}' if hours else f'{minutes}:{secs:02d}'


def format_progress(done: int, total: int, elapsed: float, width: int = 24) -> str:
    """Return ``[#####-----]  12/40  30%  3.1 missions/s  ETA 0:09`` (elapsed in s)."""
    fraction = done / total if total else 1.0
    filled = int(round(width * fraction))
    rate = done / elapsed if done and elapsed > 0.0 else math.nan
    eta = (total - done) / rate if done and rate > 0.0 else math.nan
    digits = len(str(total))
    rate_text = f'{rate:.1f}' if math.isfinite(rate) else '-'
    return (f'[{"#" * filled}{"-" * (width - filled)}]  {done:>{digits}}/{total}  '
            f'{100.0 * fraction:3.0f}%  {rate_text} missions/s  ETA {format_duration(eta)}')


class ProgressBar:
    """
    Completed / total, rate and ETA of a sweep on one line of ``stream`` (stderr).

    Shown when ``enabled`` (default: when ``stream`` is a terminal); redrawn in place (a
    carriage return) at most every ``min_interval`` s and on the last mission;
    ``advance`` is thread-safe.
    """

    def __init__(self, total: int, stream: Any = None, enabled: Optional[bool] = None,
                 clock: Callable[[], float] = time.monotonic,
                 min_interval: float = 0.2) -> None:
        self.total = total
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            enabled = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.enabled = enabled
        self.done = 0
        self._clock = clock
        self._start = clock()
        self._last_draw = -math.inf
        self._min_interval = min_interval
        self._lock = threading.Lock()
        self._drawn = False
        self._draw()                    # the first frame (_last_draw = -inf: never too soon)

    def _draw(self, force: bool = False) -> None:
        now = self._clock()
        if not self.enabled or (not force and now - self._last_draw < self._min_interval):
            return
        self._last_draw = now
        self.stream.write('\r' + format_progress(self.done, self.total, now - self._start))
        self.stream.flush()
        self._drawn = True

    def advance(self, n: int = 1) -> None:
        """Count ``n`` more finished missions."""
        with self._lock:
            self.done += n
            self._draw(force=self.done >= self.total)

    def __enter__(self) -> 'ProgressBar':
        """Return the bar; :meth:`close` at the end of the ``with`` block."""
        return self

    def __exit__(self, *exc_info: Any) -> None:
        """End the line."""
        self.close()

    def close(self) -> None:
        """End the line (once)."""
        with self._lock:
            if self._drawn:
                self.stream.write('\n')
                self.stream.flush()
                self._drawn = False


# ---------------------------------------------------------------------------------------
