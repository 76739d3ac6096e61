"""
The node processes' executor, :class:`quatlos_ros.ros.executor.LeanExecutor`.

It must run exactly the callbacks rclpy's ``SingleThreadedExecutor`` runs, so every test
here runs against both (``executor`` is parametrised) and states the behaviour, not the
implementation: messages reach subscriptions in order and none is lost, timers fire,
services answer clients (rclpy's own parameter services too), entities created or
destroyed while spinning are picked up or dropped, coroutine callbacks that await a
future finish, ``create_task`` runs, guard conditions call back, an exception in a
callback reaches the caller, and a shutdown of the context or of the executor ends
``spin``. Real DDS in a private context; every wait is bounded.
"""

import gc
import threading
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from rcl_interfaces.srv import GetParameters  # noqa: E402, I100 (after the importorskip)
from rclpy.callback_groups import ReentrantCallbackGroup  # noqa: E402
from rclpy.event_handler import SubscriptionEventCallbacks  # noqa: E402
from rclpy.executors import ExternalShutdownException  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from std_msgs.msg import Int32  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from quatlos_ros.ros import runtime  # noqa: E402, I100
from quatlos_ros.ros.executor import LeanExecutor  # noqa: E402
from ros_testing import publish_once  # noqa: E402

pytestmark = pytest.mark.ros

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TIMEOUT = 10.0


@pytest.fixture(params=[LeanExecutor, SingleThreadedExecutor], ids=['lean', 'rclpy'])
def setup(request):
    """Yield (executor, node, second node) in a private context; all torn down after."""
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = request.param(context=context)
    nodes = [rclpy.create_node(name, context=context) for name in ('exec_a', 'exec_b')]
    for node in nodes:
        executor.add_node(node)
    try:
        yield executor, nodes[0], nodes[1]
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def spin_until(executor, predicate, timeout=TIMEOUT):
    """Spin ``executor`` until ``predicate()``; return whether it held in time."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def spin_idle(executor, times=10):
    """Spin ``times`` waits of at most 10 ms each, whatever runs in them."""
    for _ in range(times):
        executor.spin_once(timeout_sec=0.01)


def matched(executor, publisher, count=1):
    return spin_until(executor, lambda: publisher.get_subscription_count() >= count)


def test_every_message_reaches_its_subscription_in_order(setup):
    executor, a, b = setup
    got = []
    b.create_subscription(Int32, 'numbers', lambda m: got.append(m.data), RELIABLE)
    pub = a.create_publisher(Int32, 'numbers', RELIABLE)
    assert matched(executor, pub)
    for i in range(300):
        pub.publish(Int32(data=i))
    assert spin_until(executor, lambda: len(got) == 300), len(got)
    assert got == list(range(300))


def test_a_ping_pong_between_two_nodes_runs_every_round(setup):
    # The lockstep pattern: each answer triggers the next message.
    executor, a, b = setup
    pong = b.create_publisher(Int32, 'pong', RELIABLE)
    b.create_subscription(Int32, 'ping', lambda m: pong.publish(Int32(data=m.data)),
                          RELIABLE)
    ping = a.create_publisher(Int32, 'ping', RELIABLE)
    rounds = []

    def on_pong(msg):
        rounds.append(msg.data)
        if msg.data < 200:
            ping.publish(Int32(data=msg.data + 1))
    a.create_subscription(Int32, 'pong', on_pong, RELIABLE)
    assert matched(executor, ping) and matched(executor, pong)
    ping.publish(Int32(data=0))
    assert spin_until(executor, lambda: len(rounds) == 201), len(rounds)
    assert rounds == list(range(201))


def test_a_timer_fires_at_its_period(setup):
    executor, a, _ = setup
    calls = []
    start = time.monotonic()
    a.create_timer(0.02, lambda: calls.append(time.monotonic()))
    assert spin_until(executor, lambda: len(calls) >= 10)
    # Never more often than its period allows (a late call may be followed by an early
    # one: rcl keeps the schedule, so count, do not take gaps).
    assert len(calls) <= (calls[-1] - start) / 0.02 + 1, (len(calls), calls[-1] - start)


def test_a_service_answers_a_client_and_rclpys_parameter_services_answer(setup):
    executor, a, b = setup
    b.create_service(Trigger, 'poke', lambda req, res: setattr(res, 'message', 'poked')
                     or setattr(res, 'success', True) or res)
    client = a.create_client(Trigger, 'poke')
    assert spin_until(executor, client.service_is_ready)
    future = client.call_async(Trigger.Request())
    executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
    assert future.done() and future.result().success and future.result().message == 'poked'
    b.declare_parameter('gain', 2.5)
    params = a.create_client(GetParameters, '/exec_b/get_parameters')
    assert spin_until(executor, params.service_is_ready)
    future = params.call_async(GetParameters.Request(names=['gain']))
    executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
    assert future.result().values[0].double_value == 2.5


def test_a_subscription_created_while_spinning_is_served(setup):
    executor, a, b = setup
    pub = a.create_publisher(Int32, 'late', RELIABLE)
    spin_idle(executor, 5)                          # the entities are collected already
    got = []
    b.create_subscription(Int32, 'late', lambda m: got.append(m.data), RELIABLE)
    assert matched(executor, pub)
    pub.publish(Int32(data=7))
    assert spin_until(executor, lambda: got == [7]), got


def test_a_destroyed_subscription_is_no_longer_called_and_is_destroyed(setup):
    executor, a, b = setup
    got = []
    sub = b.create_subscription(Int32, 'gone', lambda m: got.append(m.data), RELIABLE)
    pub = a.create_publisher(Int32, 'gone', RELIABLE)
    assert matched(executor, pub)
    pub.publish(Int32(data=1))
    assert spin_until(executor, lambda: got == [1])
    assert b.destroy_subscription(sub)
    # The destruction completes once the executor lets go of the handle: the publisher
    # sees no subscriber any more, and a message published now reaches nobody.
    assert spin_until(executor, lambda: pub.get_subscription_count() == 0)
    pub.publish(Int32(data=2))
    spin_idle(executor, 20)
    assert got == [1]


def test_entities_created_and_destroyed_between_spins_never_break_the_wait(setup):
    # publish_once's pattern: a publisher (with rclpy's default QoS event handlers, which
    # are waitables) created, used and destroyed between waits, many times over.
    executor, a, b = setup
    got = []
    b.create_subscription(Int32, 'churn', lambda m: got.append(m.data), RELIABLE)
    for i in range(5):
        assert publish_once(a, 'churn', Int32(data=i), linger=0.05, spin=executor)
        assert spin_until(executor, lambda: len(got) == i + 1), got
        timer = a.create_timer(0.01, lambda: None)
        executor.spin_once(timeout_sec=0.01)
        a.destroy_timer(timer)
    assert got == list(range(5))


def test_a_coroutine_callback_awaiting_a_service_finishes(setup):
    executor, a, b = setup
    b.create_service(Trigger, 'inner', lambda req, res: setattr(res, 'success', True) or res)
    # rclpy's pattern: the callback awaits a client of a reentrant group (in one mutually
    # exclusive group, rclpy's executor would never take the response).
    group = ReentrantCallbackGroup()
    client = a.create_client(Trigger, 'inner', callback_group=group)
    results = []

    async def on_msg(msg):
        response = await client.call_async(Trigger.Request())
        results.append((msg.data, response.success))
    a.create_subscription(Int32, 'go', on_msg, RELIABLE, callback_group=group)
    pub = b.create_publisher(Int32, 'go', RELIABLE)
    assert spin_until(executor, client.service_is_ready) and matched(executor, pub)
    pub.publish(Int32(data=3))
    assert spin_until(executor, lambda: results == [(3, True)]), results


def test_create_task_and_a_guard_condition_call_back(setup):
    executor, a, _ = setup
    calls = []
    guard = a.create_guard_condition(lambda: calls.append('guard'))
    task = executor.create_task(lambda: calls.append('task') or 42)
    assert spin_until(executor, task.done)
    assert task.result() == 42
    guard.trigger()
    assert spin_until(executor, lambda: 'guard' in calls), calls


def test_an_exception_in_a_callback_reaches_the_spinner(setup):
    executor, a, _ = setup

    def fail():
        raise RuntimeError('boom')
    a.create_timer(0.01, fail)
    with pytest.raises(RuntimeError, match='boom'):
        spin_until(executor, lambda: False, timeout=5.0)


def test_an_exception_in_a_task_reaches_the_spinner(setup):
    executor, _, _ = setup

    async def fail():
        raise RuntimeError('task boom')
    executor.create_task(fail)
    with pytest.raises(RuntimeError, match='task boom'):
        spin_until(executor, lambda: False, timeout=5.0)


def test_a_guard_condition_calls_back_once_per_trigger_and_never_untriggered(setup):
    executor, a, _ = setup
    calls = []
    guard = a.create_guard_condition(lambda: calls.append(1))
    spin_idle(executor)
    assert calls == []
    guard.trigger()
    assert spin_until(executor, lambda: calls == [1])
    spin_idle(executor)
    assert calls == [1]


def test_a_qos_event_callback_runs(setup):
    # A best-effort publisher cannot serve a reliable subscription: DDS reports the
    # incompatible QoS to the subscription's event handler, a waitable.
    executor, a, b = setup
    events = []
    b.create_subscription(
        Int32, 'mismatch', lambda m: None, RELIABLE,
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=events.append))
    a.create_publisher(Int32, 'mismatch',
                       QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert spin_until(executor, lambda: events), 'no incompatible-QoS event'


def test_spin_until_future_complete_returns_at_its_timeout(setup):
    executor, _, _ = setup
    returned = []

    def spin():
        executor.spin_until_future_complete(Future(), timeout_sec=0.2)
        returned.append(True)
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    thread.join(TIMEOUT)
    assert returned == [True]


@pytest.mark.parametrize('stop', ['context', 'executor'])
def test_spin_ends_when_the_context_or_the_executor_shuts_down(setup, stop):
    executor, a, _ = setup
    a.create_timer(0.5, lambda: None)
    outcome = []

    def spin():
        try:
            executor.spin()
            outcome.append('returned')
        except ExternalShutdownException:
            outcome.append('external shutdown')
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    time.sleep(0.3)
    if stop == 'context':
        rclpy.try_shutdown(context=executor.context)
    else:
        executor.shutdown(timeout_sec=1.0)
    thread.join(TIMEOUT)
    assert not thread.is_alive()
    assert outcome and outcome[0] in ('returned', 'external shutdown'), outcome


def test_the_environment_chooses_the_node_processes_executor(monkeypatch):
    monkeypatch.delenv(runtime.EXECUTOR_VARIABLE, raising=False)
    assert runtime.executor_choice() == 'lean'
    monkeypatch.setenv(runtime.EXECUTOR_VARIABLE, 'single_threaded')
    assert runtime.executor_choice() == 'single_threaded'
    monkeypatch.setenv(runtime.EXECUTOR_VARIABLE, 'events')
    with pytest.raises(ValueError, match="'lean', 'single_threaded'"):
        runtime.executor_choice()
    assert runtime.EXECUTORS['lean'] is LeanExecutor


def test_a_node_process_freezes_what_it_made_before_spinning(monkeypatch):
    """run_node: the modules, the node and its entities are out of the collector's reach."""
    seen = {}

    class ProbeExecutor:
        def add_node(self, node):
            seen['node'] = node

        def spin(self):
            seen['frozen'] = gc.get_freeze_count()
            seen['node_tracked'] = any(o is seen['node'] for o in gc.get_objects())
            raise KeyboardInterrupt

    monkeypatch.setattr(runtime, 'make_executor', lambda choice: ProbeExecutor())
    gc.unfreeze()
    try:
        code = runtime.run_node(lambda: rclpy.node.Node('freeze_probe'), 'freeze_probe',
                                args=[])
    finally:
        gc.unfreeze()
    assert code == 0
    assert seen['frozen'] > 1000
    assert not seen['node_tracked']


# ------------------------------------------------- the lean executor's own bookkeeping
# What it adds to rclpy's executor: the entities collected once and kept between waits,
# collected again at once when they change. Stated on LeanExecutor alone.

@pytest.fixture
def lean():
    """Yield (LeanExecutor, node, context), the node added; all torn down after."""
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = LeanExecutor(context=context)
    node = rclpy.create_node('lean_a', context=context)
    executor.add_node(node)
    try:
        yield executor, node, context
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_entities_are_kept_between_waits_while_nothing_changes(lean):
    executor, node, _ = lean
    node.create_timer(10.0, lambda: None)
    spin_idle(executor)                             # the add_node wake-up consumed
    kept = executor._collection
    spin_idle(executor, 5)
    assert kept is not None and executor._collection is kept


def test_a_timer_created_between_spins_fires_in_the_very_next_spin(lean):
    executor, node, _ = lean
    spin_idle(executor)
    calls = []
    node.create_timer(0.001, lambda: calls.append(1))
    time.sleep(0.01)
    executor.spin_once(timeout_sec=1.0)
    assert calls


def test_a_node_added_between_spins_is_served_in_the_very_next_spin(lean):
    executor, _, context = lean
    spin_idle(executor)
    late = rclpy.create_node('lean_late', context=context)
    try:
        calls = []
        late.create_timer(0.001, lambda: calls.append(1))
        time.sleep(0.01)
        executor.add_node(late)
        executor.spin_once(timeout_sec=1.0)
        assert calls
    finally:
        executor.remove_node(late)
        late.destroy_node()


def test_a_shutdown_from_the_spinning_thread_lets_go_of_the_entities_at_once(lean):
    executor, node, _ = lean
    node.create_timer(10.0, lambda: None)
    spin_idle(executor)
    assert executor._collection is not None
    assert executor.shutdown(timeout_sec=1.0)
    assert executor._collection is None


def test_a_shutdown_from_another_thread_leaves_the_entities_to_the_spinner(lean):
    executor, node, _ = lean
    node.create_timer(10.0, lambda: None)
    spin_idle(executor)
    collection = executor._collection
    done = []
    thread = threading.Thread(target=lambda: done.append(executor.shutdown(timeout_sec=1.0)))
    thread.start()
    thread.join(TIMEOUT)
    assert done == [True]
    assert executor._collection is collection      # the spinner may be inside its wait
    executor.spin_once(timeout_sec=0.01)            # shut down: it returns at once


def test_a_removed_node_leaves_the_very_next_wait(lean):
    executor, _, context = lean
    other = rclpy.create_node('lean_gone', context=context)
    try:
        calls = []
        other.create_timer(0.001, lambda: calls.append(1))
        executor.add_node(other)
        assert spin_until(executor, lambda: calls)
        executor.remove_node(other)
        assert other not in executor.get_nodes()
        calls.clear()
        time.sleep(0.01)                            # its timer is due again
        executor.spin_once(timeout_sec=0.05)
        assert calls == []
        spin_idle(executor)
        assert calls == []                          # nor in any later one
    finally:
        other.destroy_node()


def test_a_finished_task_is_let_go(lean):
    executor, _, _ = lean
    task = executor.create_task(lambda: 42)
    assert spin_until(executor, task.done) and task.result() == 42
    executor.spin_once(timeout_sec=0.01)
    assert executor._tasks == []
