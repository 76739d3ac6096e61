"""
Benchmark 2: the guidance law in batch (numpy) over many samples.

``los.coupled_batch`` over N samples (1e6 at full size) along one segment, with
velocities and attitudes (both compensations on): evaluations per second for one call
over all N (warm median, and the first, cold call) against its baseline, the Euler batch
law + batch conversion (``los.euler_coupled_batch`` then
``quaternion.from_yaw_pitch_batch``) over the same arrays in the same run, interleaved;
the target is a speed ratio >= 1 (issue 13, item 4). Also the scalar law's rate, and the
peak of numpy's allocations during one call (tracemalloc traces numpy's buffers).

The chunk sweep: the batch forms evaluate ``batch.BATCH_CHUNK`` rows at a time; the
sweep times ``coupled_batch`` at 1e4, 1e5 and 1e6 rows for chunk sizes from 1 Ki to
256 Ki rows (interleaved, the Euler baseline in the same rounds), which is where the
constant's value comes from.
"""

import gc
import math
import sys
import time
import tracemalloc
from typing import Any, Callable, Dict, List, Optional, Sequence

import common
import numpy as np
from quatlos_ros.guidance import batch
from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat

NAME = 'batch'
WP_FROM = np.array([0.0, 0.0, 2.0])
WP_TO = np.array([400.0, 150.0, 40.0])
SWEEP_CHUNKS = [1024, 2048, 4096, 8192, 16384, 32768, 65536, 131072, 262144]
SWEEP_ROWS = [10_000, 100_000, 1_000_000]


def make_inputs(n: int, seed: int = 2) -> Dict[str, np.ndarray]:
    """Return positions (n, 3) near the segment, body velocities (n, 3), attitudes (n, 4)."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, 1.0, n)
    positions = WP_FROM + t[:, None] * (WP_TO - WP_FROM) + rng.normal(0.0, 5.0, (n, 3))
    velocities = np.column_stack((rng.uniform(1.0, 2.0, n), rng.normal(0.0, 0.1, n),
                                  rng.normal(0.0, 0.1, n)))
    attitudes = quat.from_yaw_pitch_batch(rng.uniform(-math.pi, math.pi, n),
                                          rng.normal(0.0, 0.2, n))
    return {'positions': positions, 'velocities': velocities, 'attitudes': attitudes}


def quaternion_batch(data: Dict[str, np.ndarray]) -> los.LOSBatch:
    """Evaluate the quaternion law on all samples in one call."""
    return los.coupled_batch(data['positions'], WP_FROM, WP_TO, 8.0, 6.0,
                             data['velocities'], data['attitudes'])


def euler_batch(data: Dict[str, np.ndarray]) -> np.ndarray:
    """Evaluate the Euler batch law and convert to quaternions (the natural baseline)."""
    psi, theta = los.euler_coupled_batch(data['positions'], WP_FROM, WP_TO, 8.0, 6.0,
                                         data['velocities'], data['attitudes'])
    return quat.from_yaw_pitch_batch(psi, theta)


VARIANTS: Dict[str, Callable] = {
    'quaternion_one_call': quaternion_batch,
    'euler_convert_one_call': euler_batch,
}


def _time(func: Callable, data: Dict[str, np.ndarray]) -> float:
    t0 = time.perf_counter_ns()
    func(data)
    return (time.perf_counter_ns() - t0) * 1e-9


def peak_memory(func: Callable, data: Dict[str, np.ndarray]) -> int:
    """Return the peak bytes numpy allocated during ``func(data)`` (inputs excluded)."""
    gc.collect()
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        result = func(data)
        peak = tracemalloc.get_traced_memory()[1] - base
        del result
    finally:
        tracemalloc.stop()
    return peak


def scalar_rate(data: Dict[str, np.ndarray], n: int) -> float:
    """Return the scalar law's evaluations per second on ``n`` samples (plain floats)."""
    rows = list(zip(map(tuple, data['positions'][:n].tolist()),
                    map(tuple, data['velocities'][:n].tolist()),
                    map(tuple, data['attitudes'][:n].tolist())))
    a, b = tuple(WP_FROM.tolist()), tuple(WP_TO.tolist())
    coupled = los.coupled
    t0 = time.perf_counter_ns()
    for p, v, q in rows:
        coupled(p, a, b, 8.0, 6.0, v, q)
    return n / ((time.perf_counter_ns() - t0) * 1e-9)


def _with_chunk(chunk: int, func: Callable, data: Dict[str, np.ndarray]) -> float:
    saved = batch.BATCH_CHUNK
    batch.BATCH_CHUNK = chunk
    try:
        return _time(func, data)
    finally:
        batch.BATCH_CHUNK = saved


def chunk_sweep(rows: Sequence[int], chunks: Sequence[int], reps: int,
                data: Dict[str, np.ndarray]) -> Dict[str, Any]:
    """
    Time ``coupled_batch`` per chunk size at each row count; the Euler baseline alongside.

    Per row count, every repetition runs each chunk size once (the order rotated) and the
    baseline once; rates are medians over the repetitions, speed ratios are paired with
    the baseline of the same repetition.
    """
    out: Dict[str, Any] = {}
    for n in rows:
        sub = {k: v[:n] for k, v in data.items()}
        seconds = {c: [] for c in chunks}
        baseline = []
        for rep in range(reps):
            k = rep % len(chunks)
            for c in list(chunks[k:]) + list(chunks[:k]):
                seconds[c].append(_with_chunk(c, quaternion_batch, sub))
            baseline.append(_time(euler_batch, sub))
        rates = {c: common.summary([n / s for s in v]) for c, v in seconds.items()}
        best = max(chunks, key=lambda c: rates[c]['median'])
        out[str(n)] = {
            'evals_per_s': {str(c): r for c, r in rates.items()},
            'speed_over_euler_convert': {
                str(c): common.summary([b / s for b, s in zip(baseline, v)])['median']
                for c, v in seconds.items()},
            'baseline_evals_per_s': common.summary([n / s for s in baseline]),
            'best_chunk': best,
            'rate_at_chosen_over_best': common.ratio(
                rates[batch.BATCH_CHUNK]['median'], rates[best]['median'])
            if batch.BATCH_CHUNK in rates else None,
        }
    return out


def run(quick: bool = False, results_dir: Optional[str] = None) -> Dict[str, Any]:
    """Run benchmark 2, print its table, write ``batch.json``; return the result."""
    if quick:
        n, reps, n_scalar = 10_000, 3, 2_000
        sweep_rows, sweep_chunks, sweep_reps = [1_000, 10_000], [1024, 4096, 16384], 2
    else:
        n, reps, n_scalar = 1_000_000, 9, 50_000
        sweep_rows, sweep_chunks, sweep_reps = SWEEP_ROWS, SWEEP_CHUNKS, 5
    data = make_inputs(max(n, *sweep_rows))
    main_data = {k: v[:n] for k, v in data.items()}
    input_bytes = sum(a.nbytes for a in main_data.values())
    # Agreement: the baseline computes the same attitudes.
    check = slice(0, min(n, 10_000))
    sub = {k: v[check] for k, v in main_data.items()}
    agreement = float(np.max(np.abs(quaternion_batch(sub).quaternion - euler_batch(sub))))
    cold = _time(quaternion_batch, main_data)
    seconds = {name: [] for name in VARIANTS}
    names = list(VARIANTS)
    for rep in range(reps):
        order = names if rep % 2 == 0 else names[::-1]
        for name in order:
            seconds[name].append(_time(VARIANTS[name], main_data))
    rate = {name: common.summary([n / s for s in values]) for name, values in seconds.items()}
    speed = common.summary([common.ratio(b, a) for a, b in
                            zip(seconds['quaternion_one_call'],
                                seconds['euler_convert_one_call'])])
    sweep = chunk_sweep(sweep_rows, sweep_chunks, sweep_reps, data)
    peaks = {name: peak_memory(VARIANTS[name], main_data) for name in VARIANTS}
    scalar = scalar_rate(main_data, n_scalar)
    q_rate = rate['quaternion_one_call']['median']
    figures = [
        common.figure('speed_over_euler_convert',
                      f'batch: los.coupled_batch speed, {n:,} rows', q_rate, 'evals/s',
                      rate['euler_convert_one_call']['median'],
                      'los.euler_coupled_batch + quaternion.from_yaw_pitch_batch',
                      speed['median']),
        common.figure('batch_over_scalar', 'batch: los.coupled_batch over scalar los.coupled',
                      q_rate, 'evals/s', scalar, 'scalar los.coupled on plain floats'),
        common.figure('peak_bytes_per_row', 'batch: peak numpy memory per row',
                      peaks['quaternion_one_call'] / n, 'B',
                      peaks['euler_convert_one_call'] / n, 'Euler batch + conversion'),
    ]
    targets = [
        common.target(f'batch: quaternion law speed / (Euler batch law + conversion), '
                      f'{n:,} rows, same run', speed['median'], 1.0, '>=',
                      'speed_over_euler_convert'),
        common.target(f'batch: quaternion law evaluations per second (one call, {n:,} '
                      'rows; absolute, machine-dependent)', q_rate, 5e6, '>='),
    ]
    result = {
        'params': {'samples': n, 'repetitions': reps, 'chunk': batch.BATCH_CHUNK,
                   'quick': quick, 'input_bytes': input_bytes,
                   'sweep_rows': sweep_rows, 'sweep_chunks': sweep_chunks,
                   'sweep_repetitions': sweep_reps},
        'evals_per_s': rate,
        'cold_first_call_evals_per_s': n / cold,
        'quaternion_over_euler_speed': speed,
        'chunk_sweep': sweep,
        'scalar_evals_per_s': scalar,
        'batch_over_scalar_speed': common.ratio(q_rate, scalar),
        'peak_bytes': peaks,
        'peak_bytes_per_sample': {k: v / n for k, v in peaks.items()},
        'agreement_max_abs_diff': agreement,
        'figures': figures,
        'targets': targets,
    }
    path = common.write_result(NAME, result, results_dir)
    rows = [(f'{name} rate', r['median'] / 1e6, r['p25'] / 1e6, r['p75'] / 1e6,
             'M evals/s') for name, r in rate.items()]
    rows += [('quaternion first call (cold) rate', n / cold / 1e6, '', '', 'M evals/s'),
             ('scalar los.coupled rate', scalar / 1e6, '', '', 'M evals/s'),
             ('speed quaternion / euler_convert', speed['median'], speed['p25'],
              speed['p75'], 'ratio (paired per repetition)'),
             ('speed batch / scalar', result['batch_over_scalar_speed'], '', '', 'ratio')]
    rows += [(f'{name} peak memory', peaks[name] / 2 ** 20, '', '',
              f'MiB ({peaks[name] / n:.0f} B/sample)') for name in VARIANTS]
    common.print_table(f'2. Guidance law, numpy batch over {n:,} samples '
                       f'(BATCH_CHUNK {batch.BATCH_CHUNK:,})', rows,
                       ('measure', 'median', 'p25', 'p75', 'unit'))
    sweep_table = []
    for c in sweep_chunks:
        row: List[Any] = [f'{c:,}']
        for rows_n in sweep_rows:
            s = sweep[str(rows_n)]
            row.append(f'{s["evals_per_s"][str(c)]["median"] / 1e6:.2f} '
                       f'({s["speed_over_euler_convert"][str(c)]:.2f}x)')
        sweep_table.append(row)
    sweep_table.append(['best'] + [f'{sweep[str(r)]["best_chunk"]:,}' for r in sweep_rows])
    common.print_table('   chunk sweep: M evals/s (speed over Euler + conversion)',
                       sweep_table, ['chunk rows'] + [f'{r:,} rows' for r in sweep_rows])
    common.print_targets(targets)
    print(f'  -> {path}')
    result['path'] = path
    return result


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/bench_batch.py [--quick] [--results DIR]``."""
    return common.cli(run, __doc__, argv, nodes=False)


if __name__ == '__main__':
    sys.exit(main())
