"""
The executor the package's node processes spin: rclpy's single-threaded one, leaner.

:class:`LeanExecutor` runs the same callbacks as ``rclpy.executors.SingleThreadedExecutor``
(subscriptions, timers, services, clients, guard conditions, waitables such as QoS event
handlers, and tasks), in the spinning thread, with less work per message. Measured with
both nodes in lockstep (docs/DESIGN.md, "Executor"), rclpy's executor spends, per
message:

- a whole wait-set build (collect every entity of every node, enter each handle, build
  an ``rcl`` wait set) before *every* wait, although the entities only change when one is
  created or destroyed;
- one more wait, returning at once, after every callback: it triggers its own guard
  condition when a callback is taken and when it ends (for other threads and mutually
  exclusive callback groups, which one thread does not have);
- a ``Task`` and a coroutine per callback.

Here the entities are collected, their handles entered and the wait set sized once, and
again only when they may have changed: rclpy calls the executor's ``wake`` whenever a node
of this executor creates or destroys an entity, and ``add_node`` / ``remove_node`` (then
the collection is stale before the next wait); its guard condition, which rclpy fires for
those, for a new task and on shutdown, only ends the wait (a task or a shutdown changes no
entity, and every change of an entity has marked the collection stale already). Each wait
re-adds the entities to the kept wait set (rcl clears what was not ready) and waits; each
ready entity's callback runs at once, through rclpy's own ``_take_*`` methods (so
messages, timer calls, requests and responses are taken exactly as rclpy takes them). A
callback that awaits (a coroutine waiting on a future) continues as a ``Task``, resumed
before each wait like rclpy's. Exceptions from callbacks propagate out of
:meth:`spin_once`, as from rclpy's executor. Callback groups are not consulted: one thread
runs one callback at a time whatever the group, and a coroutine awaiting a future does not
hold its group (rclpy's executor holds it, so there a coroutine awaiting a client of its
own mutually exclusive group never gets the answer).

Handles stay entered while the collection is kept, so an entity destroyed meanwhile is
destroyed when the executor lets go of it: at the next wake-up (its destruction wakes
the executor) or when spinning ends.
"""

from contextlib import ExitStack
import threading
from typing import Any, Callable, List, Optional, Union

from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException, TimeoutObject
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.task import Future, Task
from rclpy.utilities import timeout_sec_to_nsec
from rclpy.waitable import NumberOfEntities


class _Collection:
    """The entities of the executor's nodes, their handles entered, and a wait set."""

    __slots__ = ('stack', 'wait_set', 'timers', 'subscriptions', 'clients', 'services',
                 'guards', 'node_guards', 'waitables')

    def __init__(self, executor: 'LeanExecutor') -> None:
        self.stack = ExitStack()
        self.timers: List[Any] = []
        self.subscriptions: List[Any] = []
        self.clients: List[Any] = []
        self.services: List[Any] = []
        self.node_guards: List[Any] = []
        self.waitables: List[Any] = []
        stack = self.stack
        try:
            for node in executor.get_nodes():
                for kind, entities in (('timers', node.timers),
                                       ('subscriptions', node.subscriptions),
                                       ('clients', node.clients),
                                       ('services', node.services),
                                       ('node_guards', node.guards)):
                    kept = getattr(self, kind)
                    for entity in entities:
                        try:
                            stack.enter_context(entity.handle)
                        except InvalidHandle:
                            continue          # destroyed meanwhile
                        kept.append(entity)
                for waitable in node.waitables:
                    try:
                        stack.enter_context(waitable)
                    except InvalidHandle:
                        continue
                    self.waitables.append(waitable)
            self.guards = self.node_guards + [executor._guard, executor._sigint_gc]
            for guard in self.guards[-2:]:
                stack.enter_context(guard.handle)
            count = NumberOfEntities(len(self.subscriptions), len(self.guards),
                                     len(self.timers), len(self.clients),
                                     len(self.services))
            for waitable in self.waitables:
                count += waitable.get_num_entities()
            context = executor.context
            stack.enter_context(context.handle)
            self.wait_set = _rclpy.WaitSet(
                count.num_subscriptions, count.num_guard_conditions, count.num_timers,
                count.num_clients, count.num_services, count.num_events, context.handle)
        except BaseException:
            stack.close()
            raise

    def wait(self, timeout_ns: int) -> None:
        """
        Add every entity again (rcl clears the ones not ready) and wait.

        ``InvalidHandle`` when an entity's destruction was requested meanwhile (from
        another thread: this thread's own requests mark the collection stale first).
        """
        ws = self.wait_set
        ws.clear_entities()
        for sub in self.subscriptions:
            ws.add_subscription(sub.handle)
        for client in self.clients:
            ws.add_client(client.handle)
        for srv in self.services:
            ws.add_service(srv.handle)
        for tmr in self.timers:
            ws.add_timer(tmr.handle)
        for guard in self.guards:
            ws.add_guard_condition(guard.handle)
        for waitable in self.waitables:
            waitable.add_to_wait_set(ws)
        ws.wait(timeout_ns)

    def close(self) -> None:
        """Let go of every handle (destroyed entities are destroyed now)."""
        self.stack.close()


class LeanExecutor(Executor):
    """A single-threaded executor with the entities kept between waits (module doc)."""

    def __init__(self, *, context: Optional[Context] = None) -> None:
        """Create the executor for ``context`` (the default context if None)."""
        super().__init__(context=context)
        self._collection: Optional[_Collection] = None
        self._stale = True                       # collect the entities before the next wait
        self._spinner: Optional[int] = None      # the thread that waits (it owns the set)

    # rclpy calls these when the entities change: a node creates or destroys one (wake), a
    # node comes or goes. The collection is then stale before the next wait: a destroyed
    # entity must not be added to it again.

    def wake(self) -> None:
        """Wake the executor because an entity was created or destroyed."""
        self._stale = True
        super().wake()

    def add_node(self, node: Any) -> bool:
        """Add a node whose callbacks this executor runs."""
        self._stale = True
        return super().add_node(node)

    def remove_node(self, node: Any) -> None:
        """Stop running the callbacks of ``node``."""
        self._stale = True
        super().remove_node(node)

    # --------------------------------------------------------------- spinning

    def spin(self) -> None:
        """Execute callbacks until shutdown; let go of the entities' handles at the end."""
        try:
            super().spin()
        finally:
            self._drop_collection()
            self._spinner = None

    def spin_once(self, timeout_sec: Optional[Union[float, TimeoutObject]] = None) -> None:
        """
        Wait once, then run every callback that is ready.

        ``timeout_sec``: at most that long (None or < 0: forever, 0: not at all).
        ``ExternalShutdownException`` when the context is shut down meanwhile.
        """
        if self._is_shutdown:
            return
        self._spinner = threading.get_ident()
        self._resume_tasks()
        if self._stale:
            self._drop_collection()
        collection = self._collection
        if collection is None:
            with self._shutdown_lock:     # not while shutdown() destroys the guards
                if self._is_shutdown:
                    return
                self._stale = False
                collection = self._collection = _Collection(self)
        timeout = timeout_sec.timeout if isinstance(timeout_sec, TimeoutObject) else timeout_sec
        try:
            collection.wait(timeout_sec_to_nsec(timeout))
        except InvalidHandle:
            self._drop_collection()       # destroyed from another thread: collect again
            return
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        ws = collection.wait_set
        guards_ready = ws.get_ready_entities('guard_condition')
        # The order of rclpy's executor: waitables, then timers, subscriptions, guard
        # conditions, clients, services.
        for waitable in collection.waitables:
            if waitable.is_ready(ws):
                self._run(self._take_waitable(waitable))
        timers_ready = ws.get_ready_entities('timer')
        if timers_ready:
            for tmr in collection.timers:
                if tmr.handle.pointer in timers_ready and tmr.handle.is_timer_ready():
                    self._run(self._take_timer(tmr))
        subs_ready = ws.get_ready_entities('subscription')
        if subs_ready:
            for sub in collection.subscriptions:
                if sub.handle.pointer in subs_ready:
                    self._run(self._take_subscription(sub))
        for guard in collection.node_guards:
            if guard.handle.pointer in guards_ready:
                self._run(self._take_guard_condition(guard))
        clients_ready = ws.get_ready_entities('client')
        if clients_ready:
            for client in collection.clients:
                if client.handle.pointer in clients_ready:
                    self._run(self._take_client(client))
        services_ready = ws.get_ready_entities('service')
        if services_ready:
            for srv in collection.services:
                if srv.handle.pointer in services_ready:
                    self._run(self._take_service(srv))

    def spin_once_until_future_complete(
            self, future: Future,
            timeout_sec: Optional[Union[float, TimeoutObject]] = None) -> None:
        """Wait once and run what is ready (``spin_until_future_complete``'s step)."""
        self.spin_once(timeout_sec)

    def shutdown(self, timeout_sec: Optional[float] = None) -> bool:
        """
        Stop executing callbacks (waiting at most ``timeout_sec`` s for the one running).

        The thread that spins lets go of the entities' handles when it wakes (this wakes
        it); called from that thread, or with no spin in progress, this does it at once.
        """
        done = super().shutdown(timeout_sec)
        if self._spinner in (None, threading.get_ident()):
            self._drop_collection()
        return done

    # --------------------------------------------------------------- internals

    def _drop_collection(self) -> None:
        collection, self._collection = self._collection, None
        if collection is not None:
            collection.close()

    def _run(self, call: Optional[Callable[[], Any]]) -> None:
        """Run a taken callback (rclpy's ``_take_*`` result); an awaiting one as a Task."""
        if call is None:            # nothing to take after all (destroyed, or no message)
            return
        if not self._context.ok():
            # Shut down (a signal) during an earlier callback of this wait: publishing
            # would fail now.
            raise ExternalShutdownException()
        task = Task(call, executor=self)
        with self._work_tracker:    # what shutdown() waits for
            task()
        if not task.done():
            with self._tasks_lock:
                self._tasks.append((task, None, None))
            return
        task.result()               # raise the callback's exception, as rclpy does

    def _resume_tasks(self) -> None:
        """Resume the tasks waiting on a future, and those of ``create_task``."""
        with self._tasks_lock:
            tasks = list(self._tasks)
        if not tasks:
            return
        for task, _, _ in tasks:
            if not task.executing() and not task.done():
                task()
        with self._tasks_lock:
            self._tasks = [entry for entry in self._tasks
                           if not entry[0].done() and not entry[0].cancelled()]
        for task, _, _ in tasks:
            if task.done() and not task.cancelled():
                task.result()       # raise a task's exception
