"""
Where a node process's time goes: py-spy samples of its main thread, by activity.

:class:`Spy` attaches py-spy (``pip install py-spy``; optional: without it the
benchmarks skip their profiles) to a running process by PID, with native frames and
idle samples, and :func:`classify_profile` splits the main thread's samples into the
activities of an rclpy node (:data:`PROFILE_CATEGORIES`): waiting in ``rcl_wait``, the
executor's wait set and dispatch, taking (DDS read + deserialisation into Python
objects), publishing (serialisation + DDS write), timers, ``/clock`` handling, the node's
own callback code and the package's cores. py-spy pauses the process for each sample
(native stacks need it), which slows what it samples; the shares of the busy samples
are what to read, scaled by CPU time measured without the profiler.
"""

import collections
import os
import shutil
import subprocess
import sys
from typing import Any, Dict, List, Optional, Tuple

from quatlos_ros.ros import processes

#: Samples per second.
RATE_HZ = 100

#: What a main-thread sample was doing: the first category (in this order) with a frame
#: in the sample's stack that contains one of its keys. Categories marked True look only
#: at the frames inside the executor's dispatch (the node's own code).
PROFILE_CATEGORIES: List[Tuple[str, bool, Tuple[str, ...]]] = [
    ('waiting (idle in rcl_wait)', False, ('rcl_wait (',)),
    ('physics (sim core)', False, ('quatlos_ros/sim/',)),
    ('guidance step (core)', False, ('quatlos_ros/guidance/',)),
    ('publish (serialise + DDS write)', False, ('rclpy/publisher.py',)),
    ('take (DDS read + deserialise)', False, ('_take_subscription (', 'take_message')),
    ('/clock: TimeSource callback', False, ('rclpy/time_source.py',)),
    ('timers (call, reset)', False, ('rclpy/timer.py', '_take_timer')),
    ('node callbacks (checks, conversions)', True, ('quatlos_ros/ros/', 'echo_node.py',
                                                    'pinger_node.py')),
    ('executor: wait set, collect, dispatch', False, ('rclpy/',)),
]
WAITING = PROFILE_CATEGORIES[0][0]
_EXECUTOR_FRAMES = ('rclpy/executors.py', 'rclpy/task.py')


def py_spy() -> Optional[str]:
    """Return the py-spy executable (the venv's, else on PATH), or None."""
    candidate = os.path.join(os.path.dirname(sys.executable), 'py-spy')
    return candidate if os.path.exists(candidate) else shutil.which('py-spy')


class Spy:
    """py-spy recording one process until :meth:`finish` (or ``seconds``)."""

    def __init__(self, pid: int, path: str, seconds: float = 600.0) -> None:
        """Attach to ``pid``; write raw stacks to ``path`` when done."""
        self.path = path
        argv = [py_spy(), 'record', '--pid', str(pid), '--duration', str(int(seconds)),
                '--rate', str(RATE_HZ), '--native', '--idle', '--format', 'raw',
                '--output', path]
        self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     start_new_session=True)

    def finish(self, wait: float = 30.0) -> Dict[str, Any]:
        """Stop recording (SIGINT makes py-spy write its file); return the classification."""
        try:
            self.proc.wait(timeout=0.0)
        except subprocess.TimeoutExpired:
            processes.stop_process(self.proc, wait)
        try:
            with open(self.path, encoding='utf-8', errors='replace') as f:
                return classify_profile(f.read())
        except OSError:
            return classify_profile('')

    def close(self) -> None:
        """Stop py-spy if it still runs (by PID)."""
        if self.proc.poll() is None:
            processes.stop_process(self.proc, 5.0)


def _category(frames: List[str]) -> Optional[str]:
    inner = max((i for i, f in enumerate(frames) if any(k in f for k in _EXECUTOR_FRAMES)),
                default=len(frames))
    callback = frames[inner + 1:]
    for name, in_callback, keys in PROFILE_CATEGORIES:
        if any(k in f for f in (callback if in_callback else frames) for k in keys):
            return name
    return None


def classify_profile(raw: str) -> Dict[str, Any]:
    """
    Split a py-spy raw profile of one process by :data:`PROFILE_CATEGORIES`.

    Only the main thread (the executor; Fast DDS's threads have no Python frames) is
    classified: its sample count, each category's share of its wall time and of its busy
    (not waiting) time, and the innermost frames of the uncategorised rest.
    """
    counts: Dict[str, int] = collections.Counter()
    other: Dict[str, int] = collections.Counter()
    total = 0
    for line in raw.splitlines():
        stack, _, n = line.rpartition(' ')
        if not stack or not n.isdigit() or '<module> (' not in stack:
            continue                      # not a sample of the main thread
        frames = stack.split(';')
        total += int(n)
        category = _category(frames)
        if category is None:
            category = 'other'
            other[frames[-1]] += int(n)
        counts[category] += int(n)
    names = [c for c, _, _ in PROFILE_CATEGORIES] + ['other']
    busy = total - counts[WAITING]
    return {'samples': total,
            'share': {name: counts[name] / total for name in names} if total else {},
            'share_of_busy': {name: counts[name] / busy for name in names
                              if name != WAITING} if busy else {},
            'other_top': [{'frame': f, 'share': n / total} for f, n in other.most_common(5)]}


def split_us(profile: Dict[str, Any], main_thread_us: float) -> Dict[str, Dict[str, float]]:
    """Scale a profile's busy shares by the main thread's CPU µs (per cycle or message)."""
    return {category: {'share_of_busy': share, 'us': share * main_thread_us}
            for category, share in profile.get('share_of_busy', {}).items()}
