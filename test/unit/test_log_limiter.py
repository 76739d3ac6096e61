"""Tests of the per-kind log limiter of the nodes (no rclpy needed)."""

from log_recorder import LogRecorder

from quatlos_ros.ros.log_limiter import LogLimiter


def test_log_limiter_logs_one_line_per_key_per_period_and_counts_the_rest(monkeypatch):
    clock = [100.0]
    monkeypatch.setattr('quatlos_ros.ros.log_limiter.time.monotonic', lambda: clock[0])
    log = LogRecorder()
    limiter = LogLimiter(log, 5.0)
    assert limiter.warning('path:non_finite', 'bad path 0')
    for i in range(1, 1000):
        assert not limiter.warning('path:non_finite', f'bad path {i}')
    # Another kind of problem is not hidden by the flood of the first.
    assert limiter.error('odometry:invalid', 'bad odometry')
    assert log.lines == [('W', 'bad path 0'), ('E', 'bad odometry')]
    clock[0] += 5.0
    assert limiter.warning('path:non_finite', 'bad path 1000')
    assert log.lines[-1] == ('W', 'bad path 1000 [999 more like it in the last 5 s]')
    assert not limiter.warning('path:non_finite', 'bad path 1001')


def test_each_key_has_its_own_period_for_warnings_and_errors_alike(monkeypatch):
    monkeypatch.setattr('quatlos_ros.ros.log_limiter.time.monotonic', lambda: 50.0)
    log = LogRecorder()
    limiter = LogLimiter(log, 5.0)
    assert limiter.warning('a', 'w a') and limiter.warning('b', 'w b')
    assert limiter.error('c', 'e c') and limiter.error('d', 'e d')
    assert not limiter.error('c', 'e c again')
    assert log.lines == [('W', 'w a'), ('W', 'w b'), ('E', 'e c'), ('E', 'e d')]


def test_a_line_after_a_quiet_period_carries_no_count(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr('quatlos_ros.ros.log_limiter.time.monotonic', lambda: clock[0])
    log = LogRecorder()
    limiter = LogLimiter(log, 1.0)
    for _ in range(3):
        assert limiter.warning('k', 'same')
        clock[0] += 2.0
    assert log.lines == [('W', 'same')] * 3
