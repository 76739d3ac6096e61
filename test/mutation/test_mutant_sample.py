"""
A fixed sample of mutants of the ROS-free core, each of which the unit tests must kill.

``make test-full`` only (``QUATLOS_FULL=1``); the whole mutation run is ``make mutation``
(docs/mutation-testing.md). One mutant per important rule: each is a real bug a test must
catch, named by what it breaks. A mutant is given by its content, a source snippet and its
replacement, not by a tool's numbering, so the sample survives refactors: the snippet is
looked for in every ``.py`` file under ``where`` and must occur exactly once. When it no
longer does (the code was rewritten or moved out of ``where``), the test fails and asks for
the sample to be updated; it never silently drops a mutant.

Each mutant is applied to a fresh copy of the package and the unit tests in a temporary
folder, and its tests run in a subprocess with the copy first on ``sys.path`` (a check
asserts that the copy, not an installed package, is what the tests import). A mutant is
killed when pytest reports failing tests (exit code 1); an import or collection error
(exit code 2 or more) is a broken sample entry, not a kill.
"""

from dataclasses import dataclass
import os
import shutil
import subprocess
import sys
from typing import Tuple

import paths
import pytest

FULL = os.environ.get('QUATLOS_FULL', '') not in ('', '0')
pytestmark = pytest.mark.skipif(not FULL, reason='mutant sample: make test-full')

REPO = paths.REPO
TIMEOUT = 600.0   # s per pytest run; a mutant that loops is a kill by timeout below


@dataclass(frozen=True)
class Mutant:
    """One bug: where it goes, the snippet it replaces, and the tests that must catch it."""

    rule: str
    where: str
    snippet: str
    replacement: str
    tests: Tuple[str, ...]


SWITCHING = ('test/unit/test_switching_rules.py', 'test/unit/test_path.py')
LAWS = ('test/unit/test_los_properties.py', 'test/unit/test_vertical_segment_laws.py',
        'test/unit/test_los_oracle.py')

SAMPLE = [
    Mutant('along-track switching boundary (>= becomes >)', 'quatlos_ros/guidance',
           '                           >= length - radius)',
           '                           > length - radius)', SWITCHING),
    Mutant('planar switching boundary (>= becomes >)', 'quatlos_ros/guidance',
           '(py - ay) * uhy >= length_h - radius\n',
           '(py - ay) * uhy > length_h - radius\n', SWITCHING),
    Mutant('3-D switching drops the depth term', 'quatlos_ros/guidance',
           'hit = ((px - ax) * ux + (py - ay) * uy + (pz - az) * uz',
           'hit = ((px - ax) * ux + (py - ay) * uy', SWITCHING),
    Mutant('one switch per update at most', 'quatlos_ros/guidance',
           '                k += 1\n                self._row = g.row(k)\n',
           '                k += 1\n                self._row = g.row(k)\n'
           '                break\n', SWITCHING),
    Mutant('planar distance to go adds the 3-D lengths of later segments',
           'quatlos_ros/guidance',
           'to_go = max(xh1 - along, 0.0) + rest_h',
           'to_go = max(xh1 - along, 0.0) + rest', SWITCHING),
    Mutant('segment selection projects on the line instead of the segment',
           'quatlos_ros/guidance', 't = np.clip(t, 0.0, 1.0)', 't = t', SWITCHING),
    Mutant('coupled law on a vertical segment ignores the heading', 'quatlos_ros/guidance',
           '        s_h = dy / l_h\n    elif attitude is not None:\n',
           '        s_h = dy / l_h\n    elif False:\n', LAWS),
    Mutant('coupled law adds the sideslip instead of subtracting it', 'quatlos_ros/guidance',
           'c_psi, s_psi = c_psi * c_b + s_psi * s_b, s_psi * c_b - c_psi * s_b',
           'c_psi, s_psi = c_psi * c_b - s_psi * s_b, s_psi * c_b + c_psi * s_b', LAWS),
    Mutant('coupled lookahead steers away from the path', 'quatlos_ros/guidance',
           '    s_phi = -y_e / d_h\n', '    s_phi = y_e / d_h\n', LAWS),
    Mutant('coupled vertical-track error pitches the wrong way', 'quatlos_ros/guidance',
           '    s_t = z_e / d_v\n', '    s_t = -z_e / d_v\n', LAWS),
    Mutant('batch forms drop the short last chunk', 'quatlos_ros/guidance',
           'los_point = np.empty((n, 3))\n        for lo in range(0, n, BATCH_CHUNK):',
           'los_point = np.empty((n, 3))\n        for lo in range(0, n - BATCH_CHUNK + 1, '
           'BATCH_CHUNK):', LAWS),
    Mutant('zero-roll attitude from cos/sin misses the final normalisation',
           'quatlos_ros/guidance',
           '    n = math.sqrt(w * w + x * x + y * y + z * z)\n'
           '    return (w / n, x / n, y / n, z / n)\n',
           '    return (w, x, y, z)\n', ('test/unit/test_quaternion.py',)),
    Mutant('half angle loses the sign of sin a past 90 degrees', 'quatlos_ros/guidance',
           '    if s < 0.0:\n        hs = -hs\n', '', ('test/unit/test_quaternion.py',)),
    Mutant('guidance drops the measured velocity (no compensation)', 'quatlos_ros/guidance',
           'cmd = self._law(position, track_from, track_to, velocity, attitude, d_h, d_v)',
           'cmd = self._law(position, track_from, track_to, None, attitude, d_h, d_v)',
           ('test/unit/test_guidance.py',)),
    Mutant("end behaviour 'stop' keeps steering instead of holding the course",
           'quatlos_ros/guidance',
           'law_q = q = _hold_course(progress.wp_from, progress.wp_to, attitude)',
           'law_q = q = cmd.quaternion', ('test/unit/test_guidance.py',)),
    Mutant('pitch-command limit clips nose-down commands to the nose-up maximum',
           'quatlos_ros/sim',
           'st = self._sin_max_pitch if sd > 0.0 else -self._sin_max_pitch',
           'st = self._sin_max_pitch', ('test/unit/test_autopilot.py',)),
    # The laws with memory, corners, lookahead, command filter, current (issues 10, 11).
    Mutant('ALOS projection never freezes the estimate at the outer bound',
           'quatlos_ros/guidance', '    if c >= 1.0:\n        return 0.0\n', '',
           ('test/unit/test_estimators.py',)),
    Mutant('ILOS loses its anti-windup (the corrected error in the denominator)',
           'quatlos_ros/guidance',
           'return lookahead * error / (lookahead * lookahead + corrected * corrected)',
           'return lookahead * error / (lookahead * lookahead + error * error)',
           ('test/unit/test_estimators.py',)),
    Mutant('command filter by forward Euler (gain omega h, overshoots)',
           'quatlos_ros/guidance', 'gain = wh / (1.0 + wh)', 'gain = wh',
           ('test/unit/test_command_filter.py',)),
    Mutant('time-varying lookahead grows off the path instead of shrinking',
           'quatlos_ros/guidance', 'math.exp(-decay * error * error)',
           'math.exp(decay * error * error)', ('test/unit/test_guidance_memory.py',)),
    Mutant('fillet tangent turns the wrong way', 'quatlos_ros/guidance',
           'ty = sign * ex / stretch', 'ty = -sign * ex / stretch',
           ('test/unit/test_fillets.py',)),
    Mutant('current schedule steps at breakpoints instead of interpolating',
           'quatlos_ros/sim', 'a = (t - t0) / (t1 - t0)', 'a = 0.0',
           ('test/unit/test_current.py',)),
    Mutant('autopilot damps the yaw rate without the reference rate',
           'quatlos_ros/sim', '* au * (r - r_ref)', '* au * r',
           ('test/unit/test_autopilot.py',)),
    # The vehicle's integration and actuators, the vectorised fleet (issues 10, 13).
    Mutant('RK4 weights the middle stages 1 instead of 2 (surge)', 'quatlos_ros/sim',
           'x5 + h6 * (a5 + 2.0 * (b5 + c5) + d5_)', 'x5 + h6 * (a5 + (b5 + c5) + d5_)',
           ('test/unit/test_vehicle.py',)),
    Mutant('fins ignore their rate limit', 'quatlos_ros/sim', 'lim = rate * h',
           'lim = math.inf', ('test/unit/test_vehicle.py',)),
    Mutant('thrust lag takes the whole-step decay at the mid stages', 'quatlos_ros/sim',
           'Tm = Tc + e * lag[2]', 'Tm = Tc + e * lag[1]', ('test/unit/test_vehicle.py',)),
    Mutant('strip cross-flow moment with the wrong sign', 'quatlos_ros/sim',
           'return c * cubes, c * ((p ** 4 + m ** 4) / 4.0 - t * cubes)',
           'return c * cubes, -c * ((p ** 4 + m ** 4) / 4.0 - t * cubes)',
           ('test/unit/test_vehicle.py',)),
    Mutant('vectorised fleet switches without the acceptance radius', 'quatlos_ros/sim',
           'hit = following & (along >= self.length[cols] - self.radius[cols])',
           'hit = following & (along >= self.length[cols])', ('test/unit/test_fleet.py',)),
]


def _locate(mutant: Mutant):
    """Return the one file holding the snippet; fail, naming the mutant, otherwise."""
    root = os.path.join(REPO, mutant.where)
    hits = []
    for folder, _, names in os.walk(root):
        for name in sorted(names):
            if name.endswith('.py'):
                path = os.path.join(folder, name)
                with open(path, encoding='utf-8') as f:
                    count = f.read().count(mutant.snippet)
                hits += [os.path.relpath(path, REPO)] * count
    if len(hits) != 1:
        where = 'nowhere' if not hits else ', '.join(hits)
        pytest.fail(f'mutant sample out of date: the snippet of "{mutant.rule}" is found '
                    f'{len(hits)} times under {mutant.where} ({where}), not once. Update '
                    f'SAMPLE in {os.path.relpath(__file__, REPO)} to the current code: the '
                    f'same bug, written against it.')
    return hits[0]


def _pytest(copy: str, tests):
    # Default-size suites: the sample asks whether a mutant is caught, not how precisely.
    env = dict(os.environ, PYTHONPATH=copy, PYTHONDONTWRITEBYTECODE='1', QUATLOS_FULL='0')
    return subprocess.run(
        [sys.executable, '-m', 'pytest', *tests, '-x', '-q', '-p', 'no:cacheprovider',
         '--hypothesis-profile=mutation'],
        cwd=copy, env=env, capture_output=True, text=True, timeout=TIMEOUT)


@pytest.fixture(scope='module')
def copy(tmp_path_factory):
    """Return a clean copy of the package and the unit tests; the sample passes on it."""
    root = str(tmp_path_factory.mktemp('mutant-sample'))
    ignore = shutil.ignore_patterns('__pycache__', '*.pyc')
    shutil.copytree(os.path.join(REPO, 'quatlos_ros'), os.path.join(root, 'quatlos_ros'),
                    ignore=ignore)
    os.makedirs(os.path.join(root, 'test'))
    for name in ('conftest.py', 'paths.py'):
        shutil.copy2(os.path.join(REPO, 'test', name), os.path.join(root, 'test', name))
    shutil.copytree(os.path.join(REPO, 'test', 'unit'), os.path.join(root, 'test', 'unit'),
                    ignore=ignore)
    shutil.copy2(os.path.join(REPO, 'pytest.ini'), os.path.join(root, 'pytest.ini'))
    probe = subprocess.run(
        [sys.executable, '-c', 'import quatlos_ros.guidance.path as m; print(m.__file__)'],
        cwd=root, env=dict(os.environ, PYTHONPATH=root), capture_output=True, text=True,
        timeout=60.0)
    assert probe.stdout.strip().startswith(root), (
        f'the tests would import {probe.stdout.strip()!r}, not the copy in {root}')
    tests = sorted({t for m in SAMPLE for t in m.tests})
    clean = _pytest(root, tests)
    assert clean.returncode == 0, f'the sample tests fail on the unmutated code:\n' \
                                  f'{clean.stdout[-3000:]}{clean.stderr[-2000:]}'
    return root


@pytest.mark.parametrize('mutant', SAMPLE, ids=[m.rule for m in SAMPLE])
def test_the_unit_tests_kill_the_mutant(copy, mutant):
    relative = _locate(mutant)
    target = os.path.join(copy, relative)
    with open(target, encoding='utf-8') as f:
        original = f.read()
    assert original.count(mutant.snippet) == 1, f'{relative} changed under the copy'
    try:
        with open(target, 'w', encoding='utf-8') as f:
            f.write(original.replace(mutant.snippet, mutant.replacement))
        try:
            result = _pytest(copy, mutant.tests)
        except subprocess.TimeoutExpired:
            return   # the mutant hangs the tests: killed by timeout
    finally:
        with open(target, 'w', encoding='utf-8') as f:
            f.write(original)
    assert result.returncode != 0, (
        f'mutant survived: "{mutant.rule}" ({relative}) passes {", ".join(mutant.tests)}')
    assert result.returncode == 1, (
        f'"{mutant.rule}" breaks collection or imports (exit {result.returncode}), it is '
        f'not a test kill: fix the sample entry\n{result.stdout[-3000:]}{result.stderr[-2000:]}')
