"""
Benchmark: the vectorised fleet against serial runs, by fleet size (issue 13, item 2).

``run_missions(specs, backend='vectorized')`` against ``backend='serial'`` on the same
specs, both timed in this run, for fleets of 1 to 300 missions: a sweep of lookahead x
current x path (three path lengths, so the missions finish at different times), plain
LOS (the guidance the fleet vectorises). At the target size also a fleet of ILOS / ALOS
missions, whose guidance runs per vehicle (only the physics vectorised). Per size: the
wall time of each (interleaved, :func:`compare`), their ratio (the speed-up), the
largest difference of the final positions and whether the completions agree, and the
peak memory (tracemalloc) of the vectorised run, results included, in a run of its own.

Target: a speed-up of at least 8 at about 100 missions.
"""

from dataclasses import replace
import math
import statistics
import sys
import time
import tracemalloc
from typing import Any, Dict, List, Optional, Sequence

import common

NAME = 'fleet'
SIZES = (1, 10, 30, 100, 300)
QUICK_SIZES = (1, 4)
TARGET_SIZE = 100
TARGET_SPEEDUP = 8.0


def sweep(missions: int, duration: float, law: str = 'los') -> List[Any]:
    """Return ``missions`` specs: lookahead x current x path length, cycled."""
    from quatlos_ros.sim import MissionSpec, RunSettings, VehicleSetup
    paths = ([[0.0, 0.0, 0.0], [60.0, 0.0, 5.0], [60.0, 40.0, 5.0], [0.0, 40.0, 0.0]],
             [[0.0, 0.0, 0.0], [50.0, 0.0, 5.0], [50.0, 30.0, 5.0]],
             [[0.0, 0.0, 0.0], [40.0, 5.0, 3.0]])
    base = MissionSpec(paths[0], run=RunSettings(max_duration=duration))
    specs = []
    for i in range(missions):
        laws = ('ilos', 'alos') if law == 'mixed' else (law,)
        # Sharp corners (turn_radius 0): the plain LOS the fleet vectorises; fillets (the
        # default) run per vehicle like ILOS / ALOS.
        guidance = replace(base.guidance, lookahead_horizontal=(5.0, 8.0, 11.0)[i % 3],
                           law=laws[i % len(laws)], turn_radius=0.0)
        setup = VehicleSetup(current_ned=(0.0, (0.0, 0.1, 0.2, 0.3)[i % 4], 0.0))
        specs.append(replace(base, waypoints=paths[i % len(paths)], guidance=guidance,
                             vehicle=setup))
    return specs


def compare(specs: Sequence[Any], rounds: int = 3) -> Dict[str, Any]:
    """
    Time serial and vectorised runs of ``specs`` interleaved; check they agree.

    The serial run is timed in ``rounds`` parts (its time is the sum), each followed by
    a whole vectorised run (its time is the median), so a change of the machine's load
    falls on both alike. Fleets smaller than ``rounds`` are timed whole, ``rounds`` times.
    """
    import numpy as np
    from quatlos_ros.sim import run_missions
    n = len(specs)
    parts = [specs[lo::rounds] for lo in range(rounds)] if n >= rounds else [specs] * rounds
    serial_s, fleet_s, serial = [], [], []
    for part in parts:
        t0 = time.perf_counter()
        serial.append(run_missions(part))
        serial_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        fleet = run_missions(specs, backend='vectorized')
        fleet_s.append(time.perf_counter() - t0)
    if n >= rounds:
        ordered = [None] * n
        for lo, results in enumerate(serial):
            ordered[lo::rounds] = results
        serial, serial_time = ordered, sum(serial_s)
    else:
        serial, serial_time = serial[0], statistics.median(serial_s)
    vectorized_time = statistics.median(fleet_s)
    differences = [float(np.abs(a.position[-1] - b.position[-1]).max())
                   for a, b in zip(serial, fleet)]
    return {'missions': n,
            'serial_s': serial_time,
            'vectorized_s': vectorized_time,
            'speedup': common.ratio(serial_time, vectorized_time),
            'max_final_position_difference_m': max(differences),
            'same_completions': all((a.completed, a.completion_time)
                                    == (b.completed, b.completion_time)
                                    for a, b in zip(serial, fleet)),
            'completed': sum(a.completed for a in serial),
            'samples': sum(len(a.t) for a in serial)}


def peak_memory(specs: Sequence[Any]) -> int:
    """Return the peak traced memory (bytes) of a vectorised run, its results included."""
    from quatlos_ros.sim import run_missions
    tracemalloc.start()
    try:
        results = run_missions(specs, backend='vectorized')
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    del results
    return int(peak)


def cost_model(points: Sequence[Dict[str, Any]], steps: int,
               smallest: int = 10) -> Optional[Dict[str, Any]]:
    """
    Fit the vectorised wall time per physics step as ``fixed + per_vehicle * missions``.

    Least squares over the fleets of at least ``smallest`` missions (the smaller ones fly
    fewer kinds of mission: still water only at 1); ``steps``: the physics steps of the
    longest mission, which the fleet runs to its end. µs; None with fewer than two sizes.
    """
    used = [p for p in points if p['missions'] >= smallest]
    if len(used) < 2:
        return None
    n = [float(p['missions']) for p in used]
    t = [p['vectorized_s'] / steps * 1e6 for p in used]
    n_mean, t_mean = statistics.fmean(n), statistics.fmean(t)
    slope = (sum((a - n_mean) * (b - t_mean) for a, b in zip(n, t))
             / sum((a - n_mean) ** 2 for a in n))
    return {'fixed_us': t_mean - slope * n_mean, 'per_vehicle_us': slope,
            'from_missions': [p['missions'] for p in used], 'physics_steps': steps}


def size_for_speedup(points: Sequence[Dict[str, Any]], target: float) -> Optional[float]:
    """
    Return the fleet size at which the speed-up first reaches ``target``, else None.

    Interpolated linearly in log size and log speed-up between the two measured sizes
    around it (the measured size itself when one meets it exactly).
    """
    ordered = sorted(points, key=lambda p: p['missions'])
    for lo, hi in zip(ordered, ordered[1:]):
        if lo['speedup'] >= target:
            return float(lo['missions'])
        if hi['speedup'] >= target:
            f = ((math.log(target) - math.log(lo['speedup']))
                 / (math.log(hi['speedup']) - math.log(lo['speedup'])))
            return math.exp(math.log(lo['missions'])
                            + f * (math.log(hi['missions']) - math.log(lo['missions'])))
    if ordered and ordered[-1]['speedup'] >= target:
        return float(ordered[-1]['missions'])
    return None


def _figure(key: str, description: str, value: Optional[float], unit: str,
            baseline: Optional[float], baseline_description: str) -> Dict[str, Any]:
    """Return a headline figure with the baseline measured in the same run."""
    return {'key': key, 'description': description, 'value': value, 'unit': unit,
            'baseline': baseline, 'baseline_description': baseline_description,
            'ratio': common.ratio(value, baseline) if baseline is not None else None}


def run(quick: bool = False, results_dir: Optional[str] = None) -> Dict[str, Any]:
    """Run the benchmark; write and return its result document."""
    sizes = QUICK_SIZES if quick else SIZES
    duration = 10.0 if quick else 60.0
    points = []
    for n in sizes:
        specs = sweep(n, duration)
        point = compare(specs)
        point['memory_bytes'] = peak_memory(specs)
        point['memory_bytes_per_mission'] = point['memory_bytes'] / n
        points.append(point)
        print(f'  {n} missions: speed-up {point["speedup"]:.2f}', file=sys.stderr)
    largest = sizes[-1] if quick else TARGET_SIZE
    mixed = compare(sweep(largest, duration, law='mixed'))
    at_target = next((p for p in points if p['missions'] == largest), points[-1])
    figures = [
        _figure('speedup_at_target_size',
                f'vectorised fleet of {largest} plain-LOS missions, throughput',
                largest / at_target['vectorized_s'], 'missions/s',
                largest / at_target['serial_s'], 'the same missions run serially'),
        _figure('speedup_per_vehicle_guidance',
                f'vectorised fleet of {largest} ILOS / ALOS missions (guidance per '
                'vehicle), throughput', largest / mixed['vectorized_s'], 'missions/s',
                largest / mixed['serial_s'], 'the same missions run serially'),
        _figure('memory_per_mission_largest',
                f'peak memory per mission, fleet of {points[-1]["missions"]}',
                points[-1]['memory_bytes_per_mission'], 'B',
                points[0]['memory_bytes_per_mission'],
                f'the same, fleet of {points[0]["missions"]}'),
    ]
    targets = [common.target(
        f'fleet: speed-up over serial at {largest} missions', at_target['speedup'],
        TARGET_SPEEDUP, '>=')]
    from quatlos_ros.sim import VehicleSetup
    steps = int(round(duration * VehicleSetup().physics_rate))
    cost = cost_model(points, steps)
    size_at_target = size_for_speedup(points, TARGET_SPEEDUP)
    result = {
        'params': {'sizes': list(sizes), 'max_duration_s': duration, 'quick': quick,
                   'guidance': 'plain LOS, lookahead x current x path length'},
        'speedup_vs_fleet_size': points,
        'cost_per_physics_step_us': cost,
        'fleet_size_for_target_speedup': size_at_target,
        'per_vehicle_guidance': mixed,
        'figures': figures,
        'targets': targets,
    }
    path = common.write_result(NAME, result, results_dir)
    rows = [(p['missions'], p['serial_s'], p['vectorized_s'], p['speedup'],
             p['memory_bytes'], p['max_final_position_difference_m'],
             p['same_completions']) for p in points]
    rows.append((f'{mixed["missions"]} ILOS/ALOS', mixed['serial_s'], mixed['vectorized_s'],
                 mixed['speedup'], None, mixed['max_final_position_difference_m'],
                 mixed['same_completions']))
    common.print_table('Vectorised fleet against serial runs', rows,
                       ('missions', 'serial s', 'vectorized s', 'speed-up', 'peak B',
                        'max |dp| m', 'same completions'))
    if cost is not None:
        print(f"  vectorised cost per physics step: {cost['fixed_us']:.0f} µs fixed + "
              f"{cost['per_vehicle_us']:.2f} µs per vehicle (fit over "
              f"{cost['from_missions']} missions)")
    print('  speed-up of ' + f'{TARGET_SPEEDUP:g} reached at ' + (
        f'about {size_at_target:.0f} missions' if size_at_target is not None
        else 'none of the sizes measured'))
    common.print_targets(targets)
    print(f'  -> {path}')
    result['path'] = path
    return result


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/bench_fleet.py [--quick] [--results DIR]``."""
    return common.cli(run, __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
