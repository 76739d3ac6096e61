"""
How a node process runs: spin, clean exit, exit codes; private nodes of other programs.

:func:`run_node`: init, spin and a clean exit on Ctrl-C / SIGTERM, also when a second
signal arrives during the shutdown (:class:`quatlos_ros.ros.signals.StopSignals`). Shared
by the console scripts ``guidance_node`` and ``simulator_node``.

:func:`executor_choice`, :func:`make_executor`: the executor of a node process
(:mod:`quatlos_ros.ros.executor`).

:func:`no_publisher_events`: the event callbacks of the nodes' publishers (none: fewer
entities in the executor's wait set).

:class:`PrivateNode`: a node in a context of its own, for programs that drive their own
loop (the demo, ``send_mission``, test probes): no rclpy signal handler, so the program's
:class:`~quatlos_ros.ros.signals.StopSignals` sees the signals.
"""

import gc
import os
from typing import Callable, List, Optional, Sequence

import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import Executor
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from . import parameters
from . import signals
from .executor import LeanExecutor

#: Exit code for parameters refused at start.
EXIT_INVALID_PARAMETERS = 2
#: The environment variable choosing a node process's executor (:func:`executor_choice`).
EXECUTOR_VARIABLE = 'QUATLOS_EXECUTOR'
EXECUTORS = {'lean': LeanExecutor, 'single_threaded': SingleThreadedExecutor}


def run_node(make_node: Callable[[], Node], name: str,
             args: Optional[List[str]] = None) -> int:
    """
    Spin the node ``make_node()`` until shutdown; return the process exit code.

    0 after Ctrl-C / SIGTERM, once or repeated (no traceback), 2 when the node refuses its
    start parameters (:class:`parameters.ParameterError`, logged under ``name``) or the
    environment names an unknown executor (:func:`executor_choice`).
    """
    try:
        choice = executor_choice()
    except ValueError as exc:
        rclpy.logging.get_logger(name).error(f'not starting: {exc}')
        return EXIT_INVALID_PARAMETERS
    # Under rclpy's handler (installed by init): a signal shuts the context down, and the
    # handler it chains to must not raise into the teardown.
    stop = signals.StopSignals()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        # The executor first: a signal that arrives as soon as the node publishes then
        # finds a complete process to shut down.
        executor = make_executor(choice)
        node = make_node()
        executor.add_node(node)
        # What exists now (modules, the node, its entities) lives as long as the process:
        # frozen, out of the collector's reach, it is no longer scanned by every full
        # collection (about 10 ms here with the guidance loaded, long enough to overflow
        # the odometry queue at a few kHz; afterwards the callbacks' garbage only).
        gc.freeze()
        executor.spin()
    except parameters.ParameterError as exc:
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
        stop.release()
    return code


def executor_choice() -> str:
    """
    Return the executor a node process spins, from the environment: 'lean' by default.

    ``QUATLOS_EXECUTOR=single_threaded`` selects rclpy's ``SingleThreadedExecutor``
    instead of :class:`~quatlos_ros.ros.executor.LeanExecutor` (the same callbacks, more
    work per message: for comparison, or should the lean one misbehave). ``ValueError``
    for any other value.
    """
    choice = os.environ.get(EXECUTOR_VARIABLE, 'lean')
    if choice not in EXECUTORS:
        raise ValueError(f'{EXECUTOR_VARIABLE} must be one of '
                         f'{", ".join(map(repr, EXECUTORS))}, got {choice!r}')
    return choice


def make_executor(choice: str = 'lean') -> Executor:
    """Return a new executor of kind ``choice`` (:func:`executor_choice`) for rclpy's context."""
    return EXECUTORS[choice]()


def no_publisher_events() -> PublisherEventCallbacks:
    """
    Return publisher event callbacks that create no event handler.

    By default rclpy gives every publisher two QoS event handlers (incompatible QoS,
    incompatible type) that only log. Each is a waitable the executor handles in Python
    on every wait-set build (about 4 us each here), and the nodes build one or two per
    lockstep cycle. A QoS mismatch is still logged by the subscription's handler on the
    other side (rclpy and rclcpp subscriptions have it by default, and so do ours).
    """
    return PublisherEventCallbacks(use_default_callbacks=False)


class PrivateNode:
    """
    A node ``name`` (in ``namespace``) in its own context, with its own executor.

    ``args``: a command line whose ``--ros-args`` part applies (remappings, ``__ns``).
    Spin it with :meth:`spin_once`; :meth:`close` destroys node and context.
    """

    def __init__(self, name: str, namespace: Optional[str] = None,
                 args: Optional[Sequence[str]] = None) -> None:
        """Initialise the context (no signal handlers), create the node and executor."""
        self.context = rclpy.Context()
        rclpy.init(args=list(args) if args is not None else None, context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        kwargs = {'namespace': namespace} if namespace else {}
        self.node = rclpy.create_node(name, context=self.context, **kwargs)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_once(self, timeout: float) -> None:
        """Execute what is ready, waiting at most ``timeout`` s for something to be."""
        self.executor.spin_once(timeout_sec=timeout)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)
