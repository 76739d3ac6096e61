"""Tests of run_missions: backends, any concurrent.futures.Executor, results as serial."""

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace
import time

import numpy as np
import pytest

from quatlos_ros.guidance import GuidanceConfig
from quatlos_ros.sim import MissionSpec, run_mission, run_missions, RunSettings, vehicle
from quatlos_ros.sim import VehicleSetup

SHORT = [[0.0, 0.0, 0.0], [40.0, 0.0, 5.0], [40.0, 30.0, 5.0]]


@pytest.fixture(scope='module')
def sweep():
    """Return a small sweep of lookahead x current, built with dataclasses.replace."""
    base = MissionSpec(SHORT, run=RunSettings(max_duration=80.0))
    return [replace(base, guidance=replace(base.guidance, lookahead_horizontal=d),
                    vehicle=replace(base.vehicle, current_ned=(0.0, c, 0.0)))
            for d in (4.0, 12.0) for c in (0.0, 0.2)]


@pytest.fixture(scope='module')
def serial(sweep):
    return run_missions(sweep)


def _assert_identical(results, expected):
    assert len(results) == len(expected)
    for r, e in zip(results, expected):
        assert r.spec == e.spec
        np.testing.assert_array_equal(r.t, e.t)
        np.testing.assert_array_equal(r.position, e.position)      # bitwise
        np.testing.assert_array_equal(r.attitude, e.attitude)
        np.testing.assert_array_equal(r.tau, e.tau)
        assert (r.completed, r.completion_time) == (e.completed, e.completion_time)


def test_serial_results_are_in_order_and_equal_single_runs(sweep, serial):
    assert [r.spec for r in serial] == sweep
    assert len({r.position[-1].tobytes() for r in serial}) == len(sweep)   # all differ
    one = sweep[3]
    single = run_mission(one.waypoints, guidance=one.guidance, vehicle=one.vehicle,
                         run=one.run)
    _assert_identical([serial[3]], [single])


def test_a_two_worker_process_pool_executor_gives_the_serial_results(sweep, serial):
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = run_missions(sweep, executor=pool)
    _assert_identical(results, serial)


def test_a_thread_pool_executor_gives_the_serial_results(sweep, serial):
    with ThreadPoolExecutor(max_workers=2) as pool:
        _assert_identical(run_missions(sweep, executor=pool), serial)


def test_the_processes_backend_gives_the_serial_results(sweep, serial):
    _assert_identical(run_missions(sweep, backend='processes', workers=2), serial)


def test_no_missions_give_no_results():
    assert run_missions([]) == []
    assert run_missions([], backend='processes', workers=1) == []


def test_an_unknown_backend_is_refused_listing_the_supported_ones(sweep):
    with pytest.raises(ValueError, match="backend must be one of 'serial', 'processes', "
                                         "'vectorized'; got 'gpu'"):
        run_missions(sweep, backend='gpu')


@pytest.mark.parametrize('kwargs, match', [
    ({'backend': 'processes', 'executor': 'pool'}, 'leave backend and workers unset'),
    ({'workers': 2, 'executor': 'pool'}, 'leave backend and workers unset'),
    ({'workers': 2}, "workers applies to backend='processes' only"),
    ({'backend': 'processes', 'workers': 0}, 'workers must be a whole number >= 1'),
    ({'backend': 'processes', 'workers': 1.5}, 'workers must be a whole number >= 1'),
])
def test_inconsistent_runner_options_are_refused(sweep, kwargs, match):
    if kwargs.get('executor') == 'pool':
        with ThreadPoolExecutor(max_workers=1) as pool:
            with pytest.raises(ValueError, match=match):
                run_missions(sweep, **dict(kwargs, executor=pool))
    else:
        with pytest.raises(ValueError, match=match):
            run_missions(sweep, **kwargs)


def test_an_entry_that_is_not_a_mission_spec_is_refused_by_index(sweep):
    with pytest.raises(ValueError, match=r'specs\[1\] must be a MissionSpec, got dict'):
        run_missions([sweep[0], {'waypoints': SHORT}])


def test_a_failing_mission_raises_and_the_rest_are_cancelled(monkeypatch, sweep):
    from quatlos_ros.sim import missions
    calls = []

    def fly(spec):
        calls.append(spec)
        if spec.guidance.mode == 'vertical':
            raise RuntimeError('mission failed')
        time.sleep(0.01)            # a mission takes a while: the queue is still full
        return None

    monkeypatch.setattr(missions, '_fly', fly)
    bad = replace(sweep[0], guidance=GuidanceConfig(mode='vertical'))
    with ThreadPoolExecutor(max_workers=1) as pool:
        with pytest.raises(RuntimeError, match='mission failed'):
            run_missions([bad] + sweep * 50, executor=pool)
    assert len(calls) < 1 + len(sweep) * 50      # not every queued mission was flown


def test_initial_conditions_sweep_in_processes_matches_serial():
    starts = [vehicle.initial_state((0.0, y0, 0.0), u=1.5) for y0 in (-10.0, 10.0)]
    specs = [MissionSpec(SHORT, vehicle=VehicleSetup(initial_state=s0)) for s0 in starts]
    _assert_identical(run_missions(specs, backend='processes', workers=2),
                      run_missions(specs))


@pytest.mark.parametrize('workers, cpus, expected', [
    (None, 3, 3),         # one process per CPU by default
    (None, None, 1),      # the CPU count unknown: one
    (2, 3, 2),            # as asked
])
def test_the_processes_backend_sizes_its_pool_as_asked_or_one_per_cpu(
        monkeypatch, workers, cpus, expected):
    import concurrent.futures
    from quatlos_ros.sim import missions
    sizes = []

    class RecordingPool(ThreadPoolExecutor):
        """A pool that records the size it was asked for and flies on one thread."""

        def __init__(self, max_workers=None):
            sizes.append(max_workers)
            super().__init__(max_workers=1)

    monkeypatch.setattr(concurrent.futures, 'ProcessPoolExecutor', RecordingPool)
    monkeypatch.setattr(missions.os, 'cpu_count', lambda: cpus)
    spec = MissionSpec(SHORT, run=RunSettings(max_duration=1.0))
    results = run_missions([spec], backend='processes', workers=workers)
    assert sizes == [expected]
    assert results[0].spec == spec and results[0].t.size == 11
