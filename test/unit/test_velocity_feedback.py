"""
The velocity the closed-loop runner gives the guidance (MATH.md §8.6; sim/missions.py).

``'ground'``: the body velocity over ground; ``'water'``: that minus the current in body
axes, ``nu - R^T v_c`` (scipy's rotation as the oracle), with the current of the moment
when it changes in time; ``'none'``: no velocity at all.
"""

import numpy as np
import pytest
from quatlos_ros.guidance import quaternion
from quatlos_ros.sim import AUVSimulator
from quatlos_ros.sim.missions import _velocity_feedback
from scipy.spatial.transform import Rotation

CURRENT = (0.2, -0.3, 0.1)      # NED m/s: every component non-zero


def _body(attitude, ned):
    """Return the NED vector ``ned`` in the body axes of ``attitude`` (w, x, y, z)."""
    w, x, y, z = attitude
    return Rotation.from_quat([x, y, z, w]).inv().apply(ned)


def _attitudes():
    rng = np.random.default_rng(8)
    return [quaternion.from_yaw_pitch(rng.uniform(-3.1, 3.1), rng.uniform(-1.2, 1.2))
            for _ in range(20)]


def test_water_relative_velocity_is_the_ground_velocity_minus_the_body_axes_current():
    sensed = _velocity_feedback('water', CURRENT)
    for attitude in _attitudes():
        ground = (1.4, -0.2, 0.3)
        expected = np.array(ground) - _body(attitude, CURRENT)
        np.testing.assert_allclose(sensed(ground, attitude), expected, atol=1e-14)


def test_water_relative_velocity_takes_the_current_of_the_moment_when_it_changes():
    # from still water at 0 s to (0, 0.5, 0.1) m/s at 10 s: (0, 0.2, 0.04) at 4 s
    sim = AUVSimulator(current_schedule=[(10.0, 0.0, 0.5, 0.1)])
    sensed = _velocity_feedback('water', (0.0, 0.0, 0.0), sim)
    sim.advance(4.0)
    attitude = quaternion.from_yaw_pitch(0.7, -0.3)
    ground = (1.5, 0.1, -0.05)
    expected = np.array(ground) - _body(attitude, (0.0, 0.2, 0.04))
    np.testing.assert_allclose(sensed(ground, attitude), expected, atol=1e-14)


@pytest.mark.parametrize('current', [CURRENT, (0.0, 0.0, 0.0)])
def test_ground_velocity_is_passed_through_whatever_the_current(current):
    sensed = _velocity_feedback('ground', current)
    ground = (1.4, -0.2, 0.3)
    for attitude in _attitudes()[:3]:
        assert sensed(ground, attitude) is ground


def test_in_still_water_the_water_relative_velocity_is_the_ground_velocity_itself():
    sensed = _velocity_feedback('water', (0.0, -0.0, 0.0))
    ground = (1.4, -0.2, 0.3)
    assert sensed(ground, quaternion.from_yaw_pitch(1.0, 0.2)) is ground


@pytest.mark.parametrize('current', [CURRENT, (0.0, 0.0, 0.0)])
def test_no_velocity_feedback_gives_the_guidance_none(current):
    sensed = _velocity_feedback('none', current)
    assert sensed((1.4, -0.2, 0.3), quaternion.IDENTITY) is None
