"""
The vehicle's limits in both directions: actuator clipping and slew, pitch bound, yaw wrap.

Each limit of the physics step (quatlos_ros.sim.vehicle, MATH.md §7) is driven from both
sides: a limit tested one way only lets a wrong sign or bound on the other through.
"""

import math

import numpy as np
import pytest

from quatlos_ros.sim import vehicle

DT = 0.02


def test_wrap_angle_maps_every_angle_to_the_half_open_interval_minus_pi_to_pi():
    pi = math.pi
    for a, wrapped in ((0.0, 0.0), (pi, pi), (-pi, pi), (3.0 * pi, pi), (-3.0 * pi, pi),
                       (2.0 * pi, 0.0), (-0.5, -0.5), (4.0, 4.0 - 2.0 * pi),
                       (-4.0, 2.0 * pi - 4.0)):
        assert vehicle.wrap_angle(a) == pytest.approx(wrapped, abs=1e-12), a
    rng = np.random.default_rng(4)
    for a in rng.uniform(-50.0, 50.0, 500):
        w = vehicle.wrap_angle(a)
        assert -pi < w <= pi
        assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-12)
        assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-12)


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['to-port', 'to-starboard'])
def test_yaw_is_wrapped_when_the_heading_crosses_pi_either_way(sign):
    s = vehicle.initial_state(psi=sign * (math.pi - 0.01))
    s[9] = sign * 0.5                         # turning through +-pi
    s, _ = vehicle.rk4_step(s, (0.0, 0.0, 0.0), 0.1)
    assert -math.pi < s[4] <= math.pi
    assert sign * s[4] < -3.1                # through pi: on the other side of it


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['nose-up', 'nose-down'])
def test_the_pitch_bound_holds_either_way_and_zeroes_only_the_outward_rate(sign):
    p = vehicle.remus100(max_pitch=math.radians(30.0))
    s = vehicle.initial_state(u=1.5)
    hits = 0
    for _ in range(int(20.0 / DT)):
        s, limited = vehicle.rk4_step(s, (6.0, 0.0, -sign * p.max_fin_angle), DT, p)
        hits += limited
        assert abs(s[3]) <= p.max_pitch
        if limited:
            assert s[3] == sign * p.max_pitch and sign * s[8] <= 0.0   # no outward rate
    assert hits > 0
    # at the bound with a rate back inward: the rate is kept
    s = vehicle.initial_state(theta=sign * p.max_pitch)
    s[8] = -sign * 0.2
    s, limited = vehicle.rk4_step(s, (0.0, 0.0, 0.0), DT, p)
    assert not limited and -sign * s[8] > 0.15


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_ideal_actuators_are_held_at_the_limits_of_a_command_beyond_them(sign):
    p = vehicle.remus100()
    s = vehicle.initial_state(u=1.5, theta=0.1)
    beyond = (sign * 50.0, sign * 1.0, -sign * 1.0)
    at_limits = (p.max_thrust if sign > 0 else -p.max_reverse_thrust,
                 sign * p.max_fin_angle, -sign * p.max_fin_angle)
    a, _ = vehicle.rk4_step(s, beyond, DT, p)
    b, _ = vehicle.rk4_step(s, at_limits, DT, p)
    np.testing.assert_array_equal(a, b)
    inside = (sign * 2.0, sign * 0.1, -sign * 0.1)
    c, _ = vehicle.rk4_step(s, inside, DT, p)
    assert np.max(np.abs(c - b)) > 1e-6        # and a command inside is not clipped


def test_fins_slew_at_the_rate_limit_either_way_and_stop_at_either_maximum():
    p = vehicle.remus100()
    command = (vehicle.nominal_thrust(p, 1.5), -math.radians(30.0), math.radians(30.0))
    t, _, act = vehicle.simulate_actuated(p, command, 1.0, vehicle.initial_state(u=1.5),
                                          dt=0.01, initial_actuators=(command[0], 0.0, 0.0))
    np.testing.assert_allclose(act[:, 1], np.maximum(-p.fin_rate * t, -p.max_fin_angle),
                               atol=1e-12)
    np.testing.assert_allclose(act[:, 2], np.minimum(p.fin_rate * t, p.max_fin_angle),
                               atol=1e-12)


@pytest.mark.parametrize('command', [50.0, -50.0])
def test_thrust_lags_toward_the_clipped_command(command):
    p = vehicle.remus100()
    limit = p.max_thrust if command > 0 else -p.max_reverse_thrust
    t, _, act = vehicle.simulate_actuated(p, (command, 0.0, 0.0), 2.0,
                                          vehicle.initial_state(u=1.0), dt=0.02,
                                          initial_actuators=(1.0, 0.0, 0.0))
    tau = p.thrust_time_constant
    np.testing.assert_allclose(act[:, 0], limit + (1.0 - limit) * np.exp(-t / tau), atol=1e-12)
