"""
The LOS laws on a vertical segment, off the line: the track frame takes the vehicle's heading.

A vertical segment has no azimuth; MATH.md §2 uses the vehicle's current heading as
``pi_h`` (north when no attitude is known). On the line the heading cannot be seen (every
cross-track error is zero), so these tests put the vehicle off the line, ahead of or
behind it and to either side, at any heading and pitch, and compare every law, scalar and
batch, with the Euler form of MATH.md §2–§3 written out here with ``pi_h = psi`` and
converted by scipy's ``Rotation``.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat
from scipy.spatial.transform import Rotation

TOLERANCE = 1e-9


def _reference(position, wp_from, wp_to, psi, delta_h, delta_v):
    """Return (x_e, y_e, z_e, q_horizontal, q_vertical, q_coupled) with pi_h = psi."""
    dz = wp_to[2] - wp_from[2]
    pi_v = math.atan2(-dz, 0.0)                       # -90 deg diving, +90 deg climbing
    rx, ry, rz = (p - a for p, a in zip(position, wp_from))
    a = math.cos(psi) * rx + math.sin(psi) * ry
    x_e = math.cos(pi_v) * a - math.sin(pi_v) * rz
    y_e = -math.sin(psi) * rx + math.cos(psi) * ry
    z_e = math.sin(pi_v) * a + math.cos(pi_v) * rz
    psi_d = psi + math.atan(-y_e / delta_h)
    theta_d = pi_v + math.atan(z_e / delta_v)

    def q(yaw, pitch):
        x, y, z, w = Rotation.from_euler('ZYX', [yaw, pitch, 0.0]).as_quat()
        return (w, x, y, z)
    return x_e, y_e, z_e, q(psi_d, 0.0), q(psi, theta_d), q(psi_d, theta_d)


def _sign_free(p, q):
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    return min(np.abs(p - q).max(), np.abs(p + q).max())


offset = st.floats(-30.0, 30.0)


@settings(max_examples=300)
@given(st.floats(-math.pi, math.pi), st.floats(-1.3, 1.3), offset, offset,
       st.floats(-20.0, 40.0), st.sampled_from([1.0, -1.0]), st.floats(1.0, 30.0),
       st.floats(1.0, 30.0))
def test_every_law_on_a_vertical_segment_uses_the_vehicle_heading_off_the_line(
        psi, pitch, ahead, starboard, travelled, direction, delta_h, delta_v):
    wp_from = (4.0, -6.0, 10.0)
    wp_to = (4.0, -6.0, 10.0 + direction * 25.0)
    # `ahead` m along the vehicle's heading and `starboard` m to its right of the line.
    position = (wp_from[0] + ahead * math.cos(psi) - starboard * math.sin(psi),
                wp_from[1] + ahead * math.sin(psi) + starboard * math.cos(psi),
                wp_from[2] + direction * travelled)
    attitude = quat.from_yaw_pitch(psi, pitch)
    x_e, y_e, z_e, q_h, q_v, q_c = _reference(position, wp_from, wp_to, psi, delta_h,
                                              delta_v)
    assert y_e == pytest.approx(starboard, abs=1e-9)
    laws = {
        'horizontal': (los.horizontal(position, wp_from, wp_to, delta_h, attitude=attitude),
                       q_h),
        'vertical': (los.vertical(position, wp_from, wp_to, delta_v, attitude=attitude), q_v),
        'coupled': (los.coupled(position, wp_from, wp_to, delta_h, delta_v, None, attitude),
                    q_c),
    }
    for name, (cmd, expected) in laws.items():
        assert cmd.cross_track_error == pytest.approx(y_e, abs=1e-9), name
        assert _sign_free(cmd.quaternion, expected) <= TOLERANCE, name
        if name != 'horizontal':
            assert cmd.along_track_error == pytest.approx(x_e, abs=1e-9), name
            assert cmd.vertical_track_error == pytest.approx(z_e, abs=1e-9), name
    rows = np.array([position, position])
    attitudes = np.array([attitude, attitude])
    batches = {
        'horizontal': (los.horizontal_batch(rows, wp_from, wp_to, delta_h,
                                            attitudes=attitudes), q_h),
        'vertical': (los.vertical_batch(rows, wp_from, wp_to, delta_v, attitudes=attitudes),
                     q_v),
        'coupled': (los.coupled_batch(rows, wp_from, wp_to, delta_h, delta_v, None,
                                      attitudes), q_c),
    }
    for name, (batch, expected) in batches.items():
        np.testing.assert_allclose(batch.cross_track_error, [y_e, y_e], atol=1e-9)
        for row in batch.quaternion:
            assert _sign_free(row, expected) <= TOLERANCE, name


@pytest.mark.parametrize('direction', [1.0, -1.0], ids=['dive', 'climb'])
def test_a_vertical_segment_without_attitude_is_framed_facing_north(direction):
    wp_from, wp_to = (0.0, 0.0, 0.0), (0.0, 0.0, direction * 20.0)
    position = (3.0, -2.0, direction * 5.0)          # 3 m north, 2 m west (port of north)
    _, y_e, _, q_h, q_v, q_c = _reference(position, wp_from, wp_to, 0.0, 8.0, 6.0)
    assert y_e == -2.0
    for cmd, expected in ((los.horizontal(position, wp_from, wp_to, 8.0), q_h),
                          (los.vertical(position, wp_from, wp_to, 6.0), q_v),
                          (los.coupled(position, wp_from, wp_to, 8.0, 6.0), q_c)):
        assert cmd.cross_track_error == y_e
        assert _sign_free(cmd.quaternion, expected) <= TOLERANCE
    batch = los.coupled_batch(np.array([position]), wp_from, wp_to, 8.0, 6.0)
    assert batch.cross_track_error[0] == y_e
    assert _sign_free(batch.quaternion[0], q_c) <= TOLERANCE
