"""
Oracle tests: the trig-free quaternion LOS laws against the Euler laws (MATH.md §2–§5).

For each law (horizontal, vertical, coupled), with and without compensation, at least
10,000 random geometries (100,000 with ``QUATLOS_FULL=1``):

- the quaternion law equals the Euler law's ``(psi_d, theta_d)`` converted by scipy
  (``Rotation.from_euler('ZYX', [psi, theta, 0])``), up to sign, to 1e-12;
- its track errors equal ``Ry(pi_v)^T Rz(pi_h)^T (p - p_k)`` built here with numpy trig;
- the Euler laws equal the MATH.md §3/§4 formulae written out here with numpy.

Scalar and batch forms are each checked on every geometry. The worst differences are
printed by the last test and written to ``/tmp/quatlos_oracle.json``.
"""

import json
import math
import os
import time

import numpy as np
import pytest
from quatlos_ros.guidance import batch
from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat
from scipy.spatial.transform import Rotation

FULL = os.environ.get('QUATLOS_FULL', '') not in ('', '0')
N = 100_000 if FULL else 10_000
MIN_SPEED = los.DEFAULT_MIN_SPEED
QUATERNION_TOLERANCE = 1e-12
REPORT_PATH = '/tmp/quatlos_oracle.json'

CASES = [(law, compensated) for law in ('horizontal', 'vertical', 'coupled')
         for compensated in (False, True)]
CASE_IDS = [f'{law}-{"compensated" if c else "uncompensated"}' for law, c in CASES]

RESULTS = {}


def _record(case, key, value):
    name = CASE_IDS[CASES.index(case)]
    RESULTS.setdefault(name, {'geometries': N})[key] = value


@pytest.fixture(scope='module', autouse=True)
def _write_report():
    yield
    with open(REPORT_PATH, 'w') as stream:
        json.dump({'geometries_per_case': N, 'tolerance_quaternion': QUATERNION_TOLERANCE,
                   'cases': RESULTS}, stream, indent=2, sort_keys=True)


# ---------------------------------------------------------------------------------------
# random geometries


def _geometries(law, compensated, seed):
    """Draw N random segments, positions, lookaheads, velocities and attitudes."""
    rng = np.random.default_rng(seed)
    azimuth = rng.uniform(-math.pi, math.pi, N)
    elevation = rng.uniform(-1.45, 1.45, N)  # up to 83 deg; never exactly vertical
    elevation[rng.random(N) < 0.1] = 0.0  # level segments
    length = rng.uniform(2.0, 300.0, N)
    d = length[:, None] * np.column_stack((np.cos(elevation) * np.cos(azimuth),
                                           np.cos(elevation) * np.sin(azimuth),
                                           -np.sin(elevation)))
    wp_from = rng.uniform(-500.0, 500.0, (N, 3))
    wp_to = wp_from + d
    offset = rng.normal(0.0, 20.0, (N, 3))
    offset[rng.random(N) < 0.1] *= 100.0  # some kilometres off the path
    offset[rng.random(N) < 0.05] = 0.0  # some exactly on the line
    position = wp_from + rng.uniform(-0.5, 1.5, N)[:, None] * d + offset
    lookahead_h = rng.uniform(0.5, 40.0, N)
    lookahead_v = rng.uniform(0.5, 40.0, N)
    velocity = attitude = None
    if compensated:
        velocity = np.column_stack((rng.uniform(-0.5, 2.5, N), rng.normal(0.0, 0.4, N),
                                    rng.normal(0.0, 0.4, N)))
        velocity[rng.random(N) < 0.05] *= 0.01  # below min_speed: no compensation
    if law == 'coupled':
        roll = np.where(rng.random(N) < 0.2, rng.uniform(-0.5, 0.5, N), 0.0)
        euler = np.column_stack((rng.uniform(-math.pi, math.pi, N),
                                 rng.uniform(-1.3, 1.3, N), roll))
        attitude = np.roll(Rotation.from_euler('ZYX', euler).as_quat(), 1, axis=1)
    return {'position': position, 'wp_from': wp_from, 'wp_to': wp_to,
            'lookahead_h': lookahead_h, 'lookahead_v': lookahead_v, 'velocity': velocity,
            'attitude': attitude}


_CACHE = {}


def _case_data(case):
    if case not in _CACHE:
        law, compensated = case
        g = _geometries(law, compensated, seed=1000 + CASES.index(case))
        g['expected'] = _oracle(law, g)
        _CACHE[case] = g
    return _CACHE[case]


# ---------------------------------------------------------------------------------------
# independent oracle (MATH.md §2–§4 with numpy trig; scipy for the quaternion)


def _rz(angle):
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(angle), np.ones_like(angle)
    return np.stack((np.stack((c, -s, z), -1), np.stack((s, c, z), -1),
                     np.stack((z, z, o), -1)), -2)


def _ry(angle):
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(angle), np.ones_like(angle)
    return np.stack((np.stack((c, z, s), -1), np.stack((z, o, z), -1),
                     np.stack((-s, z, c), -1)), -2)


def _oracle(law, g):
    """Return the MATH.md §2–§4 quantities computed independently with numpy."""
    d = g['wp_to'] - g['wp_from']
    pi_h = np.arctan2(d[:, 1], d[:, 0])
    pi_v = np.arctan2(-d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    r = g['position'] - g['wp_from']
    # [x_e, y_e, z_e] = Ry(pi_v)^T Rz(pi_h)^T r, with the matrices built explicitly.
    rotation = np.einsum('nji,njk->nik', _ry(pi_v), np.transpose(_rz(pi_h), (0, 2, 1)))
    errors = np.einsum('nij,nj->ni', rotation, r)
    errors_h = np.einsum('nij,nj->ni', np.transpose(_rz(pi_h), (0, 2, 1)), r)
    beta = np.zeros(N)
    alpha = np.zeros(N)
    vel = g['velocity']
    if vel is not None:
        u, v, w = vel.T
        if law == 'horizontal':
            beta = np.where(np.hypot(u, v) >= MIN_SPEED, np.arctan2(v, u), 0.0)
        elif law == 'coupled':
            theta = Rotation.from_quat(np.roll(g['attitude'], -1, axis=1)).as_euler('ZYX')[:, 1]
            u_h = u * np.cos(theta) + w * np.sin(theta)
            beta = np.where(np.hypot(u_h, v) >= MIN_SPEED, np.arctan2(v, u_h), 0.0)
        if law in ('vertical', 'coupled'):
            alpha = np.where(np.hypot(u, w) >= MIN_SPEED, np.arctan2(w, u), 0.0)
    if law == 'horizontal':
        psi = pi_h + np.arctan(-errors_h[:, 1] / g['lookahead_h']) - beta
        theta_d = np.zeros(N)
        along = errors_h[:, 0]
        los_direction = np.column_stack((np.cos(pi_h), np.sin(pi_h), np.zeros(N)))
        los_point = g['wp_from'] + (along + g['lookahead_h'])[:, None] * los_direction
        los_point[:, 2] = g['position'][:, 2]
        track = np.column_stack((errors_h[:, 0], errors_h[:, 1], np.zeros(N)))
    else:
        lookahead = g['lookahead_v'] if law == 'vertical' else g['lookahead_h']
        psi = pi_h
        if law == 'coupled':
            psi = pi_h - beta + np.arctan(-errors[:, 1] / g['lookahead_h'])
        theta_d = pi_v + alpha + np.arctan(errors[:, 2] / g['lookahead_v'])
        los_point = g['wp_from'] + ((errors[:, 0] + lookahead)
                                    / np.linalg.norm(d, axis=1))[:, None] * d
        track = errors
    euler = np.column_stack((psi, theta_d, np.zeros(N)))
    quaternion = np.roll(Rotation.from_euler('ZYX', euler).as_quat(), 1, axis=1)
    return {'psi': psi, 'theta': theta_d, 'quaternion': quaternion, 'track': track,
            'los_point': los_point}


def _sign_free_difference(q, reference):
    """Return the per-row max |q - reference| minimised over the sign of q."""
    return np.minimum(np.abs(q - reference).max(axis=1), np.abs(q + reference).max(axis=1))


def _wrapped(angle):
    return np.abs(np.angle(np.exp(1j * angle)))


def _row(g, key, i):
    a = g[key]
    return None if a is None else a[i].tolist()


# ---------------------------------------------------------------------------------------
# scalar laws


def _run_scalar(law, compensated, g):
    q = np.empty((N, 4))
    track = np.empty((N, 3))
    los_point = np.empty((N, 3))
    angles = np.empty((N, 2))
    p, a, b = g['position'].tolist(), g['wp_from'].tolist(), g['wp_to'].tolist()
    dh, dv = g['lookahead_h'].tolist(), g['lookahead_v'].tolist()
    start = time.perf_counter()
    for i in range(N):
        velocity, attitude = _row(g, 'velocity', i), _row(g, 'attitude', i)
        if law == 'horizontal':
            cmd = los.horizontal(p[i], a[i], b[i], dh[i], velocity)
        elif law == 'vertical':
            cmd = los.vertical(p[i], a[i], b[i], dv[i], velocity)
        else:
            cmd = los.coupled(p[i], a[i], b[i], dh[i], dv[i], velocity, attitude)
        q[i] = cmd.quaternion
        track[i] = (cmd.along_track_error, cmd.cross_track_error, cmd.vertical_track_error)
        los_point[i] = cmd.los_point
    elapsed = time.perf_counter() - start
    for i in range(N):
        velocity, attitude = _row(g, 'velocity', i), _row(g, 'attitude', i)
        if law == 'horizontal':
            angles[i] = los.euler_horizontal(p[i], a[i], b[i], dh[i], velocity)
        elif law == 'vertical':
            angles[i] = los.euler_vertical(p[i], a[i], b[i], dv[i], velocity)
        else:
            angles[i] = los.euler_coupled(p[i], a[i], b[i], dh[i], dv[i], velocity, attitude)
    return q, track, los_point, angles, elapsed


@pytest.mark.parametrize('case', CASES, ids=CASE_IDS)
def test_scalar_law_matches_euler_oracle(case):
    law, compensated = case
    g = _case_data(case)
    expected = g['expected']
    q, track, los_point, angles, elapsed = _run_scalar(law, compensated, g)
    _record(case, 'scalar_us_per_call', 1e6 * elapsed / N)

    # Unit norm and canonical sign.
    assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() <= 1e-14
    assert np.all(q[:, 0] >= 0.0)

    # Quaternion law vs the Euler law converted by scipy.
    worst_q = float(_sign_free_difference(q, expected['quaternion']).max())
    _record(case, 'scalar_quaternion_vs_oracle', worst_q)
    assert worst_q <= QUATERNION_TOLERANCE

    # Quaternion law vs the package's own Euler law converted by scipy.
    euler = np.column_stack((angles, np.zeros(N)))
    from_euler = np.roll(Rotation.from_euler('ZYX', euler).as_quat(), 1, axis=1)
    worst_e = float(_sign_free_difference(q, from_euler).max())
    _record(case, 'scalar_quaternion_vs_package_euler_law', worst_e)
    assert worst_e <= QUATERNION_TOLERANCE

    # Track errors and LOS point vs the rotation-matrix construction (relative to scale).
    scale = 1.0 + np.linalg.norm(g['position'] - g['wp_from'], axis=1)
    worst_t = float((np.abs(track - expected['track']).max(axis=1) / scale).max())
    _record(case, 'scalar_track_errors_vs_oracle_rel', worst_t)
    assert worst_t <= 1e-13
    if law == 'horizontal':
        assert np.all(track[:, 2] == 0.0)
    worst_l = float((np.abs(los_point - expected['los_point']).max(axis=1) / scale).max())
    _record(case, 'scalar_los_point_vs_oracle_rel', worst_l)
    assert worst_l <= 1e-12

    # The package's Euler law vs MATH.md §3 written out here.
    worst_psi = float(_wrapped(angles[:, 0] - expected['psi']).max())
    worst_theta = float(_wrapped(angles[:, 1] - expected['theta']).max())
    _record(case, 'euler_law_psi_vs_math_md', worst_psi)
    _record(case, 'euler_law_theta_vs_math_md', worst_theta)
    assert worst_psi <= 1e-12 and worst_theta <= 1e-12


# ---------------------------------------------------------------------------------------
# batch laws


CHUNKS = 20  # the batch forms take one lookahead per call: one per chunk


def _run_batch(law, g):
    q = np.empty((N, 4))
    track = np.empty((N, 3))
    los_point = np.empty((N, 3))
    angles = np.empty((N, 2))
    for rows in np.array_split(np.arange(N), CHUNKS):
        dh, dv = g['lookahead_h'][rows[0]], g['lookahead_v'][rows[0]]
        sub = {k: (None if v is None else v[rows]) for k, v in g.items() if k != 'expected'}
        if law == 'horizontal':
            out = los.horizontal_batch(sub['position'], sub['wp_from'], sub['wp_to'], dh,
                                       sub['velocity'])
        elif law == 'vertical':
            out = los.vertical_batch(sub['position'], sub['wp_from'], sub['wp_to'], dv,
                                     sub['velocity'])
        else:
            out = los.coupled_batch(sub['position'], sub['wp_from'], sub['wp_to'], dh, dv,
                                    sub['velocity'], sub['attitude'])
            angles[rows] = np.column_stack(los.euler_coupled_batch(
                sub['position'], sub['wp_from'], sub['wp_to'], dh, dv, sub['velocity'],
                sub['attitude']))
        q[rows] = out.quaternion
        track[rows] = np.column_stack((out.along_track_error, out.cross_track_error,
                                       out.vertical_track_error))
        los_point[rows] = out.los_point
    return q, track, los_point, angles


def _chunked(g):
    """Return a copy of g with each chunk's lookaheads set to the chunk's first value."""
    h = dict(g)
    h['lookahead_h'] = g['lookahead_h'].copy()
    h['lookahead_v'] = g['lookahead_v'].copy()
    for rows in np.array_split(np.arange(N), CHUNKS):
        h['lookahead_h'][rows] = g['lookahead_h'][rows[0]]
        h['lookahead_v'][rows] = g['lookahead_v'][rows[0]]
    return h


@pytest.mark.parametrize('case', CASES, ids=CASE_IDS)
def test_batch_law_matches_euler_oracle(case):
    law, compensated = case
    g = _chunked(_case_data(case))
    expected = _oracle(law, g)
    q, track, los_point, angles = _run_batch(law, g)

    assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() <= 1e-14
    assert np.all(q[:, 0] >= 0.0)
    worst_q = float(_sign_free_difference(q, expected['quaternion']).max())
    _record(case, 'batch_quaternion_vs_oracle', worst_q)
    assert worst_q <= QUATERNION_TOLERANCE

    scale = 1.0 + np.linalg.norm(g['position'] - g['wp_from'], axis=1)
    worst_t = float((np.abs(track - expected['track']).max(axis=1) / scale).max())
    _record(case, 'batch_track_errors_vs_oracle_rel', worst_t)
    assert worst_t <= 1e-13
    worst_l = float((np.abs(los_point - expected['los_point']).max(axis=1) / scale).max())
    _record(case, 'batch_los_point_vs_oracle_rel', worst_l)
    assert worst_l <= 1e-12

    if law == 'coupled':
        worst_psi = float(_wrapped(angles[:, 0] - expected['psi']).max())
        worst_theta = float(_wrapped(angles[:, 1] - expected['theta']).max())
        _record(case, 'batch_euler_law_psi_vs_math_md', worst_psi)
        _record(case, 'batch_euler_law_theta_vs_math_md', worst_theta)
        assert worst_psi <= 1e-12 and worst_theta <= 1e-12


@pytest.mark.parametrize('case', CASES, ids=CASE_IDS)
def test_batch_equals_scalar(case):
    law, compensated = case
    g = _chunked(_case_data(case))
    q_batch, track_batch, _, _ = _run_batch(law, g)
    q_scalar, track_scalar, _, _, _ = _run_scalar(law, compensated, g)
    worst = float(_sign_free_difference(q_batch, q_scalar).max())
    _record(case, 'batch_vs_scalar_quaternion', worst)
    assert worst <= 1e-13
    scale = 1.0 + np.linalg.norm(g['position'] - g['wp_from'], axis=1)
    assert (np.abs(track_batch - track_scalar).max(axis=1) / scale).max() <= 1e-14


def test_compensation_switched_off_equals_no_velocity():
    g = _case_data(('coupled', True))
    n = 2000
    for i in range(n):
        args = (g['position'][i].tolist(), g['wp_from'][i].tolist(), g['wp_to'][i].tolist(),
                g['lookahead_h'][i], g['lookahead_v'][i])
        velocity, attitude = g['velocity'][i].tolist(), g['attitude'][i].tolist()
        off = los.coupled(*args, velocity, attitude, compensate_sideslip=False,
                          compensate_angle_of_attack=False)
        none = los.coupled(*args, None, attitude)
        assert off.quaternion == none.quaternion
        assert off.sideslip == 0.0 and off.angle_of_attack == 0.0
        h_off = los.horizontal(args[0], args[1], args[2], args[3], velocity, compensate=False)
        assert h_off.quaternion == los.horizontal(*args[:4]).quaternion
        v_off = los.vertical(args[0], args[1], args[2], args[4], velocity, compensate=False)
        assert v_off.quaternion == los.vertical(args[0], args[1], args[2], args[4]).quaternion


def test_zz_oracle_summary(capsys):
    """Print the worst differences per case (for the record) and write the JSON report."""
    with open(REPORT_PATH, 'w') as stream:
        json.dump({'geometries_per_case': N, 'tolerance_quaternion': QUATERNION_TOLERANCE,
                   'cases': RESULTS}, stream, indent=2, sort_keys=True)
    with capsys.disabled():
        print(f'\nLOS oracle: {N} geometries per case (report: {REPORT_PATH})')
        for name in sorted(RESULTS):
            values = ', '.join(f'{k}={v:.3g}' for k, v in sorted(RESULTS[name].items()))
            print(f'  {name}: {values}')
    assert RESULTS, 'no oracle results recorded (run the whole module)'


def test_batch_forms_in_chunks_equal_one_pass(monkeypatch):
    """Chunked evaluation (BATCH_CHUNK rows at a time) gives exactly the one-pass result."""
    rng = np.random.default_rng(11)
    n = 2500
    positions = rng.normal(0.0, 50.0, (n, 3))
    wp_from = rng.normal(0.0, 50.0, (n, 3))
    wp_to = wp_from + rng.normal(0.0, 50.0, (n, 3))
    velocities = rng.normal(0.0, 1.0, (n, 3))
    attitudes = quat.from_yaw_pitch_batch(rng.uniform(-3, 3, n), rng.uniform(-1.4, 1.4, n))
    calls = [
        (los.coupled_batch, (positions, wp_from, wp_to, 7.0, 9.0, velocities, attitudes)),
        (los.horizontal_batch, (positions, wp_from[0], wp_to[0], 7.0, velocities)),
        (los.vertical_batch, (positions, wp_from, wp_to, 9.0, velocities)),
        (los.euler_coupled_batch, (positions, wp_from, wp_to, 7.0, 9.0, velocities,
                                   attitudes)),
    ]
    whole = [law(*args) for law, args in calls]
    monkeypatch.setattr(batch, 'BATCH_CHUNK', 1000)      # 3 chunks, the last one short
    for (law, args), ref in zip(calls, whole):
        got = law(*args)
        assert type(got) is type(ref)
        for a, b in zip(got, ref):
            np.testing.assert_array_equal(a, b)


def test_rows_of_the_short_last_chunk_equal_the_scalar_laws():
    """Past BATCH_CHUNK rows, the last (short) chunk gets the same law as the first rows."""
    rng = np.random.default_rng(12)
    n = batch.BATCH_CHUNK + 37
    positions = rng.normal(0.0, 50.0, (n, 3))
    wp_from = rng.normal(0.0, 50.0, (n, 3))
    wp_to = wp_from + rng.normal(0.0, 50.0, (n, 3))
    velocities = rng.normal(0.0, 1.0, (n, 3))
    attitudes = quat.from_yaw_pitch_batch(rng.uniform(-3, 3, n), rng.uniform(-1.4, 1.4, n))
    coupled = los.coupled_batch(positions, wp_from, wp_to, 7.0, 9.0, velocities, attitudes)
    horizontal = los.horizontal_batch(positions, wp_from, wp_to, 7.0, velocities)
    vertical = los.vertical_batch(positions, wp_from, wp_to, 9.0, velocities)
    psi, theta = los.euler_coupled_batch(positions, wp_from, wp_to, 7.0, 9.0, velocities,
                                         attitudes)
    for i in [0, 1, batch.BATCH_CHUNK - 1, batch.BATCH_CHUNK, n - 2, n - 1]:
        args = (positions[i].tolist(), wp_from[i].tolist(), wp_to[i].tolist())
        vel, att = velocities[i].tolist(), attitudes[i].tolist()
        for rows, cmd in ((coupled, los.coupled(*args, 7.0, 9.0, vel, att)),
                          (horizontal, los.horizontal(*args, 7.0, vel)),
                          (vertical, los.vertical(*args, 9.0, vel))):
            assert _sign_free_difference(rows.quaternion[i:i + 1],
                                         np.array([cmd.quaternion]))[0] <= 1e-13
            np.testing.assert_allclose(rows.cross_track_error[i], cmd.cross_track_error,
                                       rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(rows.los_point[i], cmd.los_point, rtol=1e-12,
                                       atol=1e-10)
        assert (psi[i], theta[i]) == pytest.approx(
            los.euler_coupled(*args, 7.0, 9.0, vel, att), abs=1e-12)
