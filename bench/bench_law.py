"""
Benchmark 1: the scalar guidance law, quaternion (trig-free) against Euler + conversion.

What the node does per odometry message is one call of :func:`quatlos_ros.guidance.los.coupled` on
plain tuples of floats. Its natural baseline is the Euler law followed by an
Euler-to-quaternion conversion. Variants, all fed the same plain-float inputs and timed in
interleaved, rotated repetitions (ABCD, BCDA, ...) with ``time.perf_counter_ns``:

- ``quaternion``: ``los.coupled`` (the full :class:`~quatlos_ros.guidance.los.LOSCommand`).
- ``euler_convert``: ``quat.from_yaw_pitch(*los.euler_coupled(...))``, the library's Euler
  law and conversion: the desired attitude only, no track errors or LOS point.
- ``euler_full``: the Euler law written in the same inlined style as ``los.coupled`` and
  returning the same ``LOSCommand`` (errors, LOS point, direction, beta, alpha): like with
  like.
- ``euler_angles_inlined``: the leanest Euler path (inlined angles + conversion, attitude
  only), the most favourable case for the Euler form.
- ``quaternion_composed``: ``los.coupled_readable``, the library's readable twin of
  ``los.coupled`` (the same operations through the geometry helpers, equal bit for bit),
  to show what the inlining bought.
- ``noop``: a function with the same signature that does nothing (loop + call overhead).

Ratios are taken per repetition (paired, so drift cancels) and summarised by median and
IQR. Also reported: a cProfile of the composed form and of the Euler path, the cost of the
CPython primitives involved, and static counts of arithmetic ops and calls.
"""

import cProfile
import dis
import gc
import math
import pstats
import random
import sys
import time
import timeit
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import common
from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat
from quatlos_ros.guidance.los import LOSCommand

NAME = 'law'
LOOKAHEAD_H = 8.0
LOOKAHEAD_V = 6.0
_INF = math.inf
_new_command = tuple.__new__

Inputs = List[Tuple[tuple, tuple, tuple, tuple, tuple]]


def make_inputs(n: int, seed: int = 1) -> Inputs:
    """
    Return ``n`` realistic law inputs as plain tuples of floats (what the node passes).

    A segment of 20–200 m with a climb or dive, the vehicle within a few metres of it,
    surge 1–2 m/s with small sway and heave, a zero-roll attitude.
    """
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        a = (rng.uniform(-500, 500), rng.uniform(-500, 500), rng.uniform(0, 50))
        length = rng.uniform(20, 200)
        az, el = rng.uniform(-math.pi, math.pi), rng.uniform(-0.3, 0.3)
        b = (a[0] + length * math.cos(el) * math.cos(az),
             a[1] + length * math.cos(el) * math.sin(az),
             a[2] - length * math.sin(el))
        t = rng.uniform(0.0, 1.0)
        p = (a[0] + t * (b[0] - a[0]) + rng.gauss(0, 5),
             a[1] + t * (b[1] - a[1]) + rng.gauss(0, 5),
             a[2] + t * (b[2] - a[2]) + rng.gauss(0, 2))
        v = (rng.uniform(1.0, 2.0), rng.gauss(0, 0.1), rng.gauss(0, 0.1))
        q = quat.from_yaw_pitch(rng.uniform(-math.pi, math.pi), rng.gauss(0, 0.2))
        out.append((p, a, b, v, q))
    return out


# ----------------------------------------------------------------------- variants

def euler_full(position, wp_from, wp_to, lookahead_h, lookahead_v, velocity=None,
               attitude=None, *, min_speed=los.DEFAULT_MIN_SPEED, compensate_sideslip=True,
               compensate_angle_of_attack=True) -> LOSCommand:
    """
    Evaluate the Euler coupled law and return the same ``LOSCommand`` as ``los.coupled``.

    Written like ``los.coupled`` (inlined, locals), with trig: pi_h, pi_v by atan2,
    their cos / sin, theta by asin, beta and alpha by atan2, the lookahead angles by atan,
    and the quaternion by the half-angle cos / sin of ``quat.from_yaw_pitch`` (MATH.md §3).
    """
    cos, sin, atan2 = math.cos, math.sin, math.atan2
    delta_h = float(lookahead_h)
    if not 0.0 < delta_h < _INF:
        raise ValueError('lookahead_h must be a finite distance > 0 m')
    delta_v = float(lookahead_v)
    if not 0.0 < delta_v < _INF:
        raise ValueError('lookahead_v must be a finite distance > 0 m')
    ax = float(wp_from[0])
    ay = float(wp_from[1])
    az = float(wp_from[2])
    dx = float(wp_to[0]) - ax
    dy = float(wp_to[1]) - ay
    dz = float(wp_to[2]) - az
    pi_h = atan2(dy, dx)
    pi_v = atan2(-dz, math.hypot(dx, dy))
    cph, sph, cpv, spv = cos(pi_h), sin(pi_h), cos(pi_v), sin(pi_v)
    rx = float(position[0]) - ax
    ry = float(position[1]) - ay
    rz = float(position[2]) - az
    a = cph * rx + sph * ry
    x_e = cpv * a - spv * rz
    y_e = -sph * rx + cph * ry
    z_e = spv * a + cpv * rz
    beta = alpha = 0.0
    if velocity is not None:
        u = float(velocity[0])
        v = float(velocity[1])
        w = float(velocity[2])
        if compensate_sideslip:
            if attitude is None:
                theta = 0.0
            else:
                qw, qx, qy, qz = attitude
                theta = math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qx * qz))))
            u_h = u * cos(theta) + w * sin(theta)
            if math.hypot(u_h, v) >= min_speed and (u_h or v):
                beta = atan2(v, u_h)
        if compensate_angle_of_attack:
            if math.hypot(u, w) >= min_speed and (u or w):
                alpha = atan2(w, u)
    psi_d = pi_h - beta + math.atan(-y_e / delta_h)
    theta_d = pi_v + alpha + math.atan(z_e / delta_v)
    cp, sp = cos(0.5 * psi_d), sin(0.5 * psi_d)
    ct, st = cos(0.5 * theta_d), sin(0.5 * theta_d)
    qw, qx, qy, qz = cp * ct, -sp * st, cp * st, sp * ct
    if qw < 0.0:
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    t_x, t_y, t_z = cpv * cph, cpv * sph, -spv
    dist = x_e + delta_h
    return _new_command(LOSCommand, ((qw, qx, qy, qz), x_e, y_e, z_e,
                                     (ax + dist * t_x, ay + dist * t_y, az + dist * t_z),
                                     (t_x, t_y, t_z), beta, alpha))


def euler_angles_inlined(position, wp_from, wp_to, lookahead_h, lookahead_v,
                         velocity=None, attitude=None, *, min_speed=los.DEFAULT_MIN_SPEED
                         ) -> quat.Quaternion:
    """Return only the Euler law's desired attitude, inlined: the leanest Euler path."""
    cos, sin, atan2 = math.cos, math.sin, math.atan2
    delta_h = float(lookahead_h)
    delta_v = float(lookahead_v)
    ax = float(wp_from[0])
    ay = float(wp_from[1])
    az = float(wp_from[2])
    dx = float(wp_to[0]) - ax
    dy = float(wp_to[1]) - ay
    dz = float(wp_to[2]) - az
    pi_h = atan2(dy, dx)
    pi_v = atan2(-dz, math.hypot(dx, dy))
    cph, sph, cpv, spv = cos(pi_h), sin(pi_h), cos(pi_v), sin(pi_v)
    rx = float(position[0]) - ax
    ry = float(position[1]) - ay
    rz = float(position[2]) - az
    y_e = -sph * rx + cph * ry
    z_e = spv * (cph * rx + sph * ry) + cpv * rz
    beta = alpha = 0.0
    if velocity is not None:
        u = float(velocity[0])
        v = float(velocity[1])
        w = float(velocity[2])
        theta = 0.0
        if attitude is not None:
            qw, qx, qy, qz = attitude
            theta = math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qx * qz))))
        u_h = u * cos(theta) + w * sin(theta)
        if math.hypot(u_h, v) >= min_speed:
            beta = atan2(v, u_h)
        if math.hypot(u, w) >= min_speed:
            alpha = atan2(w, u)
    psi_d = pi_h - beta + math.atan(-y_e / delta_h)
    theta_d = pi_v + alpha + math.atan(z_e / delta_v)
    cp, sp = cos(0.5 * psi_d), sin(0.5 * psi_d)
    ct, st = cos(0.5 * theta_d), sin(0.5 * theta_d)
    if cp * ct < 0.0:
        return (-cp * ct, sp * st, -cp * st, -sp * ct)
    return (cp * ct, -sp * st, cp * st, sp * ct)


def euler_convert(position, wp_from, wp_to, lookahead_h, lookahead_v, velocity=None,
                  attitude=None) -> quat.Quaternion:
    """Return ``quat.from_yaw_pitch(*los.euler_coupled(...))`` (the library's Euler path)."""
    return quat.from_yaw_pitch(*los.euler_coupled(position, wp_from, wp_to, lookahead_h,
                                                  lookahead_v, velocity, attitude))


def noop(position, wp_from, wp_to, lookahead_h, lookahead_v, velocity=None,
         attitude=None) -> None:
    """Do nothing: the loop and call overhead every variant also pays."""


VARIANTS: Dict[str, Callable] = {
    'quaternion': los.coupled,
    'euler_convert': euler_convert,
    'euler_full': euler_full,
    'euler_angles_inlined': euler_angles_inlined,
    'quaternion_composed': los.coupled_readable,
    'noop': noop,
}


def _timed_block(func: Callable, inputs: Inputs, inner: int) -> int:
    """Return the ns to evaluate ``func`` on every input ``inner`` times."""
    dh, dv = LOOKAHEAD_H, LOOKAHEAD_V
    clock = time.perf_counter_ns
    t0 = clock()
    for _ in range(inner):
        for p, a, b, v, q in inputs:
            func(p, a, b, dh, dv, v, q)
    return clock() - t0


def check_agreement(inputs: Inputs) -> Dict[str, float]:
    """
    Return the largest differences between the variants on ``inputs``.

    The comparison is only fair if every variant computes the same thing: the attitudes
    agree to rounding (up to sign, all are made w >= 0) and the full Euler result carries
    the same track errors and LOS point.
    """
    worst = {'quaternion_vs_euler_convert': 0.0, 'quaternion_vs_euler_full': 0.0,
             'quaternion_vs_euler_angles_inlined': 0.0, 'errors_vs_euler_full': 0.0,
             'quaternion_vs_composed': 0.0}
    for p, a, b, v, q in inputs:
        args = (p, a, b, LOOKAHEAD_H, LOOKAHEAD_V, v, q)
        ref = los.coupled(*args)
        full = euler_full(*args)
        for key, other in (('quaternion_vs_euler_convert', euler_convert(*args)),
                           ('quaternion_vs_euler_full', full.quaternion),
                           ('quaternion_vs_euler_angles_inlined',
                            euler_angles_inlined(*args))):
            diff = max(abs(x - y) for x, y in zip(ref.quaternion, other))
            worst[key] = max(worst[key], diff)
        fields_ref = (ref.along_track_error, ref.cross_track_error,
                      ref.vertical_track_error) + ref.los_point
        fields_full = (full.along_track_error, full.cross_track_error,
                       full.vertical_track_error) + full.los_point
        worst['errors_vs_euler_full'] = max(
            worst['errors_vs_euler_full'],
            max(abs(x - y) for x, y in zip(fields_ref, fields_full)))
        if los.coupled_readable(*args) != ref:
            worst['quaternion_vs_composed'] = math.inf
    return worst


def measure(inputs: Inputs, reps: int, inner: int) -> Dict[str, List[float]]:
    """Time every variant in ``reps`` rotated, interleaved repetitions; ns per evaluation."""
    names = list(VARIANTS)
    per_eval = {name: [] for name in names}
    evals = inner * len(inputs)
    for name in names:                       # warm-up (specialising interpreter, caches)
        _timed_block(VARIANTS[name], inputs, 1)
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for rep in range(reps):
            k = rep % len(names)
            for name in names[k:] + names[:k]:
                per_eval[name].append(_timed_block(VARIANTS[name], inputs, inner) / evals)
    finally:
        if gc_was_enabled:
            gc.enable()
    return per_eval


def _paired(per_eval: Dict[str, List[float]], a: str, b: str,
            net: bool = False) -> Dict[str, float]:
    """Summarise the per-repetition ratio a / b (net: loop overhead subtracted first)."""
    base = per_eval['noop'] if net else [0.0] * len(per_eval[a])
    return common.summary([common.ratio(x - o, y - o)
                           for x, y, o in zip(per_eval[a], per_eval[b], base)])


def primitive_costs(number: int) -> Dict[str, float]:
    """Return the ns of CPython primitives the two forms are made of (empty loop removed)."""
    setup = ('import math\nfrom quatlos_ros.guidance.los import LOSCommand\nx = 0.7\ny = 1.3\n'
             't = (0.5, 0.5, 0.5, 0.5)\np = (1.0, 2.0, 3.0)\nn = tuple.__new__\n'
             'def f(a, b, c):\n    return a\n')
    stmts = {
        'float_multiply_add': 'x * y + x',
        'float_of_float': 'float(x)',
        'index_and_float': 'float(p[1])',
        'math_sqrt': 'math.sqrt(x)',
        'math_atan2': 'math.atan2(y, x)',
        'math_atan': 'math.atan(x)',
        'math_asin': 'math.asin(x)',
        'math_cos': 'math.cos(x)',
        'math_hypot': 'math.hypot(x, y)',
        'python_call_3_args': 'f(x, y, x)',
        'namedtuple_new_8_fields': 'LOSCommand(t, x, y, x, p, p, x, y)',
        'tuple_new_8_fields': 'n(LOSCommand, (t, x, y, x, p, p, x, y))',
        'build_tuple_3': '(x, y, x)',
    }
    empty = min(timeit.repeat('pass', setup=setup, number=number, repeat=5))
    out = {}
    for name, stmt in stmts.items():
        best = min(timeit.repeat(stmt, setup=setup, number=number, repeat=5))
        out[name] = max(0.0, (best - empty) / number * 1e9)
    return out


def op_counts() -> Dict[str, Dict[str, int]]:
    """Count arithmetic ops and calls in each variant's bytecode (static, one path)."""
    counts = {}
    for name in ('quaternion', 'euler_full', 'euler_angles_inlined'):
        ins = list(dis.get_instructions(VARIANTS[name]))
        counts[name] = {
            'binary_ops': sum(1 for i in ins if i.opname == 'BINARY_OP'),
            'unary_negations': sum(1 for i in ins if i.opname == 'UNARY_NEGATIVE'),
            'calls': sum(1 for i in ins if i.opname in ('CALL', 'CALL_FUNCTION',
                                                        'CALL_METHOD')),
            'bytecode_instructions': len(ins),
        }
    return counts


def profile(inputs: Inputs, loops: int) -> Dict[str, List[Dict[str, Any]]]:
    """Profile (cProfile) the composed quaternion form and the Euler path: time shares."""
    out = {}
    for name in ('quaternion_composed', 'euler_convert', 'quaternion'):
        func = VARIANTS[name]
        prof = cProfile.Profile()
        prof.enable()
        _timed_block(func, inputs, loops)
        prof.disable()
        stats = pstats.Stats(prof)
        rows = []
        total = sum(v[2] for v in stats.stats.values())
        for (filename, line, fname), (cc, nc, tt, ct, _callers) in stats.stats.items():
            if fname in ('_timed_block', 'disable') or nc == 0:
                continue
            rows.append({'function': fname, 'calls_per_eval': nc / (loops * len(inputs)),
                         'share_of_time': tt / total if total else 0.0})
        rows.sort(key=lambda r: -r['share_of_time'])
        out[name] = rows[:10]
    return out


def run(quick: bool = False, results_dir: Optional[str] = None) -> Dict[str, Any]:
    """Run benchmark 1, print its table, write ``law.json``; return the result."""
    n_inputs, inner, reps = (20, 5, 3) if quick else (200, 30, 40)
    inputs = make_inputs(n_inputs)
    agreement = check_agreement(inputs)
    per_eval = measure(inputs, reps, inner)
    timings = {name: common.summary(values) for name, values in per_eval.items()}
    ratios = {
        'quaternion_over_euler_convert': _paired(per_eval, 'quaternion', 'euler_convert'),
        'quaternion_over_euler_full': _paired(per_eval, 'quaternion', 'euler_full'),
        'quaternion_over_euler_angles_inlined': _paired(per_eval, 'quaternion',
                                                        'euler_angles_inlined'),
        'composed_over_quaternion': _paired(per_eval, 'quaternion_composed', 'quaternion'),
        'net_quaternion_over_euler_convert': _paired(per_eval, 'quaternion',
                                                     'euler_convert', net=True),
        'net_quaternion_over_euler_full': _paired(per_eval, 'quaternion', 'euler_full',
                                                  net=True),
        'net_quaternion_over_euler_angles_inlined': _paired(
            per_eval, 'quaternion', 'euler_angles_inlined', net=True),
    }
    primitives = primitive_costs(2000 if quick else 200000)
    prof = profile(inputs, 1 if quick else 20)
    figures = [
        common.figure('time_over_euler_convert', 'law: scalar los.coupled, time per evaluation',
                      timings['quaternion']['median'], 'ns', timings['euler_convert']['median'],
                      'los.euler_coupled + quaternion.from_yaw_pitch',
                      ratios['quaternion_over_euler_convert']['median']),
        common.figure('time_over_euler_full', 'law: scalar los.coupled against a like-for-like '
                      'Euler law', timings['quaternion']['median'], 'ns',
                      timings['euler_full']['median'],
                      'inlined Euler law returning the same LOSCommand',
                      ratios['quaternion_over_euler_full']['median']),
    ]
    targets = [common.target('law: quaternion / (Euler + conversion), ns per evaluation',
                             ratios['quaternion_over_euler_convert']['median'], 1.0, '<=',
                             'time_over_euler_convert'),
               common.target('law: quaternion / Euler returning the same LOSCommand',
                             ratios['quaternion_over_euler_full']['median'], 1.0, '<=',
                             'time_over_euler_full')]
    result = {
        'params': {'inputs': n_inputs, 'inner_loops': inner, 'repetitions': reps,
                   'lookahead_h': LOOKAHEAD_H, 'lookahead_v': LOOKAHEAD_V,
                   'input_type': 'tuples of Python floats', 'quick': quick},
        'ns_per_eval': timings,
        'ratios': ratios,
        'agreement_max_abs_diff': agreement,
        'primitive_ns': primitives,
        'op_counts': op_counts(),
        'profile': prof,
        'figures': figures,
        'targets': targets,
    }
    path = common.write_result(NAME, result, results_dir)
    rows = [(name, t['median'], t['p25'], t['p75'], 'ns/eval') for name, t in timings.items()]
    rows += [(name, r['median'], r['p25'], r['p75'], 'ratio') for name, r in ratios.items()]
    common.print_table('1. Guidance law, scalar CPython (same plain-float inputs, '
                       'interleaved repetitions)', rows,
                       ('variant', 'median', 'p25', 'p75', 'unit'))
    common.print_targets(targets)
    print(f'  -> {path}')
    result['path'] = path
    return result


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Command line: ``python bench/bench_law.py [--quick] [--results DIR]``."""
    return common.cli(run, __doc__, argv, nodes=False)


if __name__ == '__main__':
    sys.exit(main())
