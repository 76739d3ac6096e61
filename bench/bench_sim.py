"""
Benchmark 4: simulation speed without ROS, and where its time goes.

- ROS-free runner (:func:`quatlos_ros.sim.missions.run_mission`) on the default mission
  (``config/mission_default.yaml``): simulated seconds per wall second for one vehicle,
  and for a batch of 100 missions (``run_missions``, one process and two workers).
- Where the time goes: a cProfile of the ROS-free runner (share of time by function).

The two nodes in lockstep over ROS 2 are benchmark 6 (``bench_lockstep.py``).
"""

import cProfile
import os
import pstats
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

import common
import yaml

NAME = 'sim'
QUICK_MISSION = [[0.0, 0.0, 2.0], [30.0, 0.0, 4.0], [30.0, 20.0, 4.0]]


def default_mission() -> List[List[float]]:
    """Return the waypoints of ``config/mission_default.yaml`` (NED m)."""
    path = os.path.join(common.REPO_DIR, 'config', 'mission_default.yaml')
    with open(path, encoding='utf-8') as f:
        return [[float(c) for c in p] for p in yaml.safe_load(f)['mission']['waypoints']]


def single_vehicle(waypoints: List[List[float]], reps: int) -> Dict[str, Any]:
    """Run one mission ``reps`` times; sim s per wall s (whole call and loop only)."""
    from quatlos_ros.sim import run_mission
    call, loop = [], []
    result = None
    for _ in range(reps):
        t0 = time.perf_counter()
        result = run_mission(waypoints)
        wall = time.perf_counter() - t0
        call.append(result.duration / wall)
        loop.append(result.duration / result.wall_time)
    return {'sim_seconds': result.duration, 'completed': bool(result.completed),
            'speed_whole_call': common.summary(call), 'speed_loop_only': common.summary(loop)}


def batch(waypoints: List[List[float]], n: int, workers: int) -> Dict[str, Any]:
    """Run ``n`` missions (a lookahead sweep) with ``run_missions``; aggregate speed."""
    from dataclasses import replace

    from quatlos_ros.sim import MissionSpec, run_missions
    side = max(1, int(round(n ** 0.5)))
    base = MissionSpec(waypoints)
    specs = [replace(base, guidance=replace(base.guidance, lookahead_horizontal=4.0 + i,
                                            lookahead_vertical=4.0 + j))
             for i in range(side) for j in range(max(1, n // side))]
    runner = {'backend': 'serial'} if workers <= 1 else {'backend': 'processes',
                                                         'workers': workers}
    t0 = time.perf_counter()
    results = run_missions(specs, **runner)
    wall = time.perf_counter() - t0
    sim = sum(r.duration for r in results)
    return {'missions': len(results), 'workers': workers, 'wall_s': wall,
            'sim_seconds_total': sim, 'completed': sum(bool(r.completed) for r in results),
            'speed_aggregate': sim / wall, 'speed_per_vehicle': sim / wall / len(results)}


def profile_runner(waypoints: List[List[float]], top: int = 12) -> List[Dict[str, Any]]:
    """Profile (cProfile) one ROS-free mission: the functions with the largest own time."""
    from quatlos_ros.sim import run_mission
    prof = cProfile.Profile()
    prof.enable()
    run_mission(waypoints)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())
    rows = []
    for (filename, line, func), (cc, nc, tt, ct, _callers) in stats.items():
        if func == 'disable':
            continue
        rows.append({'function': f'{os.path.basename(filename)}:{line}({func})',
                     'calls': nc, 'share_own_time': tt / total,
                     'share_cumulative': ct / total})
    rows.sort(key=lambda r: -r['share_own_time'])
    return rows[:top]


def run(quick: bool = False, results_dir: Optional[str] = None) -> Dict[str, Any]:
    """Run benchmark 4, print its table, write ``sim.json``; return the result."""
    waypoints = QUICK_MISSION if quick else default_mission()
    reps, n_batch = (1, 4) if quick else (5, 100)
    single = single_vehicle(waypoints, reps)
    batches = [batch(waypoints, n_batch, 1), batch(waypoints, n_batch, 2)]
    prof = profile_runner(waypoints)
    speed = single['speed_whole_call']['median']
    figures = [
        common.figure('ros_free_speed', 'sim: ROS-free run_mission, one vehicle', speed,
                      'sim s / wall s'),
        common.figure('two_workers_over_serial', 'sim: run_missions, 2 worker processes',
                      batches[1]['speed_aggregate'], 'sim s / wall s',
                      batches[0]['speed_aggregate'], 'serial, one process'),
    ]
    targets = [
        common.target('sim: ROS-free runner, one vehicle, sim s per wall s', speed, 1000.0,
                      '>=', 'ros_free_speed'),
    ]
    result = {
        'params': {'mission': 'quick 3-waypoint' if quick else 'config/mission_default.yaml',
                   'waypoints': waypoints, 'repetitions': reps, 'batch_missions': n_batch,
                   'quick': quick},
        'single_vehicle': single,
        'batch': batches,
        'profile_ros_free': prof,
        'figures': figures,
        'targets': targets,
    }
    path = common.write_result(NAME, result, results_dir)
    rows = [('ROS-free, 1 vehicle (whole call)', single['speed_whole_call']['median'],
             single['speed_whole_call']['p25'], single['speed_whole_call']['p75'],
             'sim s / wall s'),
            ('ROS-free, 1 vehicle (loop only)', single['speed_loop_only']['median'],
             single['speed_loop_only']['p25'], single['speed_loop_only']['p75'],
             'sim s / wall s')]
    for b in batches:
        rows.append((f'ROS-free, batch of {b["missions"]}, {b["workers"]} worker(s)',
                     b['speed_aggregate'], '', '',
                     f'sim s / wall s, all vehicles together ({b["completed"]} completed, '
                     f'{b["wall_s"]:.1f} s wall)'))
    top = prof[0] if prof else None
    if top:
        rows.append((f'largest share (ROS-free): {top["function"]}',
                     top['share_own_time'], '', '', 'of run time'))
    common.print_table('4. Simulation speed (ROS-free)', rows,
                       ('measure', 'median', 'p25', 'p75', 'unit'))
    common.print_targets(targets)
    print(f'  -> {path}')
    result['path'] = path
    return result


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/bench_sim.py [--quick] [--results DIR]``."""
    return common.cli(run, __doc__, argv, nodes=False)


if __name__ == '__main__':
    sys.exit(main())
