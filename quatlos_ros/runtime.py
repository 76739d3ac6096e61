"""
How a node process runs: spin, clean exit, exit codes, rate-limited problem logs.

Init, spin and a clean exit on Ctrl-C / SIGTERM; one log line per kind of problem and
period however many bad messages arrive. Shared by the console scripts ``guidance_node``
and ``simulator_node``.
"""

import math
import time
from typing import Callable, Dict, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from . import params

#: Exit code for parameters refused at start.
EXIT_INVALID_PARAMETERS = 2


def run_node(make_node: Callable[[], Node], name: str,
             args: Optional[List[str]] = None) -> int:
    """
    Spin the node ``make_node()`` until shutdown; return the process exit code.

    0 after Ctrl-C / SIGTERM (no traceback), 2 when the node refuses its start
    parameters (:class:`params.ParameterError`, logged under ``name``).
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        # The executor first: a signal that arrives as soon as the node publishes then
        # finds a complete process to shut down.
        executor = SingleThreadedExecutor()
        node = make_node()
        executor.add_node(node)
        executor.spin()
    except params.ParameterError as exc:
        rclpy.logging.get_logger(name).error(f'invalid parameters, not starting: {exc}')
        code = EXIT_INVALID_PARAMETERS
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # a signal during start-up invalidates the context mid-way
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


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
        held = self._held.pop(key, 0)
        if held:
            message = f'{message} [{held} more like it in the last {self._period:g} s]'
        log(message)
        return True
