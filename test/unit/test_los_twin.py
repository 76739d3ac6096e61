"""
The inlined hot path ``los.coupled`` equals its readable twin ``los.coupled_readable``.

``coupled`` is ``coupled_readable`` with the geometry helpers inlined (MATH.md §2–§5), the
same operations in the same order, so the two agree **bitwise**: every float of the
``LOSCommand`` has the same bits (signed zeros included) and the same type, and invalid
input raises the same ``ValueError``. No tolerance is needed because no rounding step is
reordered; a difference of one ulp means the two have drifted apart.

Every branch of ``coupled`` is reached by a named example below; a test traces
``coupled`` while they run and fails if any line of it was never executed (a line
check: the two sides of one condition on one line, such as ``speed < min_speed or
speed == 0.0``, each have their own named example). A hypothesis property then draws
inputs across all the branches at once.
"""

import dis
import inspect
import math
import os
import struct
import sys

from hypothesis import given, settings, strategies as st
import pytest

from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat

_SOUTH_EAST = (-100.0, 10.0, 0.0)   # azimuth ~174°: cos psi_d < 0, sin psi_d > 0
_SOUTH_WEST = (-100.0, -10.0, 0.0)  # azimuth ~-174°: cos psi_d < 0, sin psi_d < 0
_LEVEL = quat.from_yaw_pitch(0.3, 0.1)

#: name -> (position, wp_from, wp_to, lookahead_h, lookahead_v, velocity, attitude, kwargs)
BRANCH_CASES = {
    'no velocity, no attitude':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0, None, None, {}),
    'no velocity, attitude given':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0, None, _LEVEL, {}),
    'velocity, no attitude (level sideslip)':
        ((3.0, -4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (1.5, 0.2, -0.1), None, {}),
    'velocity and attitude':
        ((3.0, -4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (1.5, 0.2, -0.1), _LEVEL, {}),
    'vertical segment, no attitude (north)':
        ((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 30.0), 8.0, 6.0,
         (1.0, 0.1, 0.1), None, {}),
    'vertical segment, heading from the attitude':
        ((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, -30.0), 8.0, 6.0,
         (1.0, 0.1, 0.1), quat.from_yaw_pitch(2.5, -1.2), {}),
    'speed below min_speed':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (0.01, 0.02, 0.01), _LEVEL, {}),
    'speed exactly zero with min_speed zero':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (0.0, 0.0, 0.0), _LEVEL, {'min_speed': 0.0}),
    'speed exactly min_speed is compensated':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (0.0, 0.05, 0.0), None, {}),
    'sideslip compensation off':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (1.5, 0.2, -0.1), _LEVEL, {'compensate_sideslip': False}),
    'angle-of-attack compensation off':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (1.5, 0.2, -0.1), _LEVEL, {'compensate_angle_of_attack': False}),
    'both compensations off':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (1.5, 0.2, -0.1), _LEVEL, {'compensate_sideslip': False,
                                    'compensate_angle_of_attack': False}),
    'cos psi_d < 0, sin psi_d > 0':
        ((-20.0, 2.0, 0.0), (0.0, 0.0, 0.0), _SOUTH_EAST, 8.0, 6.0, None, None, {}),
    'cos psi_d < 0, sin psi_d < 0':
        ((-20.0, -2.0, 0.0), (0.0, 0.0, 0.0), _SOUTH_WEST, 8.0, 6.0, None, None, {}),
    'cos theta_d < 0, sin theta_d > 0 (steep climb, below the path)':
        ((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), (5.0, 0.0, -60.0), 8.0, 6.0, None, None, {}),
    'cos theta_d < 0, sin theta_d < 0 (steep dive, above the path)':
        ((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), (5.0, 0.0, 60.0), 8.0, 6.0, None, None, {}),
    'sin theta > 1 from a non-unit attitude is clamped':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (1.5, 0.2, -0.1), (1.2, 0.0, 1.2, 0.0), {}),
    'sin theta < -1 from a non-unit attitude is clamped':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, 6.0,
         (1.5, 0.2, -0.1), (1.2, 0.0, -1.2, 0.0), {}),
    'invalid lookahead_h raises':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 0.0, 6.0, None, None, {}),
    'invalid lookahead_v raises':
        ((3.0, 4.0, 5.0), (0.0, 0.0, 0.0), (50.0, 20.0, 10.0), 8.0, math.inf, None, None,
         {}),
    'coincident waypoints raise':
        ((3.0, 4.0, 5.0), (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 8.0, 6.0, None, None, {}),
}

# The guard `if qw < 0.0: n = -n` (make w >= 0, MATH.md §5.4) never fires: both half-angle
# branches give cos(psi/2) >= 0 and cos(theta/2) >= 0, so w = their product is >= 0.
# It is kept because quat.from_cos_sin, which the twin calls, has it.
_UNREACHABLE = {'n = -n'}


def _evaluate(law, case):
    """Return ``law``'s LOSCommand for ``case``, or the ValueError it raises."""
    position, wp_from, wp_to, delta_h, delta_v, velocity, attitude, kwargs = case
    try:
        return law(position, wp_from, wp_to, delta_h, delta_v, velocity, attitude, **kwargs)
    except ValueError as error:
        return error


def _fingerprint(result):
    """Every float of a LOSCommand as (type, bits), or the error's type and message."""
    if isinstance(result, Exception):
        return type(result), str(result)
    assert type(result) is los.LOSCommand
    values = [*result.quaternion, result.along_track_error, result.cross_track_error,
              result.vertical_track_error, *result.los_point, *result.path_direction,
              *result.sideslip_cos_sin, *result.angle_of_attack_cos_sin]
    return tuple((type(x), struct.pack('<d', x)) for x in values)


def _assert_twins_agree(case):
    fast = _evaluate(los.coupled, case)
    readable = _evaluate(los.coupled_readable, case)
    assert _fingerprint(fast) == _fingerprint(readable), (fast, readable)
    return fast


@pytest.mark.parametrize('name', list(BRANCH_CASES))
def test_coupled_equals_its_readable_twin_bitwise_on_each_branch(name):
    _assert_twins_agree(BRANCH_CASES[name])


# A check of the examples, not of the law: under mutmut (docs/mutation-testing.md)
# `los.coupled` is a trampoline to the original or a mutant, so there is no one code object
# to trace, and a mutant would fail this test for running different lines, not for being
# wrong.
@pytest.mark.skipif('MUTANT_UNDER_TEST' in os.environ,
                    reason='traces the code of los.coupled, a trampoline under mutmut')
def test_branch_cases_reach_every_line_of_the_inlined_law():
    code = los.coupled.__code__
    executed = set()

    def tracer(frame, event, arg):
        if frame.f_code is not code:
            return None

        def lines(frame, event, arg):
            if event == 'line':
                executed.add(frame.f_lineno)
            return lines
        return lines

    previous = sys.gettrace()
    sys.settrace(tracer)
    try:
        for case in BRANCH_CASES.values():
            _evaluate(los.coupled, case)
    finally:
        sys.settrace(previous)
    # Every line that holds bytecode of the body (the def line itself excluded).
    body = {line for _, line in dis.findlinestarts(code) if line and line > code.co_firstlineno}
    source = inspect.getsource(los.coupled).splitlines()
    missed = {n: source[n - code.co_firstlineno].strip() for n in sorted(body - executed)}
    assert set(missed.values()) == _UNREACHABLE, f'lines never run: {missed}'


# ---------------------------------------------------------------------------------------
# random inputs over every branch

finite = st.floats(-1e4, 1e4, allow_nan=False)
point = st.tuples(finite, finite, finite)
speed_component = st.one_of(st.floats(-3.0, 3.0), st.sampled_from([0.0, -0.0, 0.01, 0.05]))
velocities = st.one_of(st.none(), st.just((0.0, 0.0, 0.0)),
                       st.tuples(speed_component, speed_component, speed_component))
unit_attitudes = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5)).map(
    lambda angles: quat.from_yaw_pitch(*angles))
# Non-unit and rolled quaternions: |2 (w y - x z)| may exceed 1 (the clamp branch).
raw_attitudes = st.tuples(*[st.floats(-1.5, 1.5)] * 4)
attitudes = st.one_of(st.none(), unit_attitudes, raw_attitudes)
lookaheads = st.one_of(st.floats(1e-3, 1e3), st.sampled_from([0.0, -1.0, math.inf]))


@st.composite
def segments(draw):
    """Draw (wp_from, wp_to): general, vertical (l_h = 0), steep or coincident."""
    wp_from = draw(point)
    kind = draw(st.sampled_from(['general', 'vertical', 'steep', 'coincident']))
    if kind == 'coincident':
        return wp_from, wp_from
    if kind == 'vertical':
        d = (0.0, 0.0, draw(st.floats(1e-3, 1e3)) * draw(st.sampled_from([-1.0, 1.0])))
    elif kind == 'steep':
        d = (draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0)),
             draw(st.floats(-100.0, 100.0)))
    else:
        d = draw(point)
    return wp_from, tuple(a + b for a, b in zip(wp_from, d))


@settings(max_examples=2000, deadline=None)
@given(segments(), point, lookaheads, lookaheads, velocities, attitudes,
       st.sampled_from([los.DEFAULT_MIN_SPEED, 0.0, 1.0]), st.booleans(), st.booleans())
def test_coupled_equals_its_readable_twin_bitwise_on_random_inputs(
        segment, offset, delta_h, delta_v, velocity, attitude, min_speed, sideslip,
        angle_of_attack):
    wp_from, wp_to = segment
    position = tuple(a + b for a, b in zip(wp_from, offset))
    _assert_twins_agree((position, wp_from, wp_to, delta_h, delta_v, velocity, attitude,
                         {'min_speed': min_speed, 'compensate_sideslip': sideslip,
                          'compensate_angle_of_attack': angle_of_attack}))
