"""Tests of the on-board autopilot (quatlos_ros.sim.autopilot, MATH.md §7)."""

import dataclasses
import math

import numpy as np
import pytest

from quatlos_ros.guidance import quaternion
from quatlos_ros.sim import AUVSimulator
from quatlos_ros.sim import vehicle
from quatlos_ros.sim.autopilot import Autopilot, AutopilotGains, Saturation, trim_moment

DT = 0.02
U = 1.5
NU = (U, 0.0, 0.0, 0.0, 0.0)
PLANTS = sorted(vehicle.PLANTS)
#: Gains without the feed-forward terms, so a command is the PID law alone.
BARE = AutopilotGains(restoring_compensation=False, trim_feedforward=False)


def _cmd(attitude, q_desired, nu=NU, surge=U, gains=BARE, params=None):
    return Autopilot(gains, params).update(attitude, nu, q_desired, surge, DT)


def _moments(controls, u=U, params=None):
    """Return the pitch and yaw moments (N m) the commanded fins make at surge ``u``."""
    p = params or vehicle.remus100()
    return (p.M_uuds * u * abs(u) * controls.stern_plane,
            p.N_uudr * u * abs(u) * controls.rudder)


def test_no_attitude_error_centres_the_fins():
    for psi, theta in ((0.0, 0.0), (2.0, 0.0), (-1.0, 0.0)):
        q = quaternion.from_yaw_pitch(psi, theta)
        c = _cmd(q, q)
        assert abs(c.rudder) < 1e-12 and abs(c.stern_plane) < 1e-12


def test_level_with_no_error_holds_the_trim_stern_plane_of_the_buoyant_remus():
    p = vehicle.remus100()
    q = quaternion.IDENTITY
    c = Autopilot(AutopilotGains(), p).update(q, NU, q, U, DT)
    _, trimmed = vehicle.trim(p, U)
    # the feed-forward is the trim's fin moment (taken at 1.5 m/s): here the trim itself
    assert c.stern_plane == pytest.approx(trimmed.stern_plane, rel=1e-9)
    assert trim_moment(p) > 0.0                  # nose-up against the Munk moment
    assert trim_moment(vehicle.plant('mss_remus100')) == pytest.approx(0.0, abs=1e-9)


def test_pitched_attitude_held_with_restoring_compensation_only():
    p = vehicle.remus100()
    theta = 0.3
    q = quaternion.from_yaw_pitch(0.5, theta)
    g = AutopilotGains(trim_feedforward=False)
    c = Autopilot(g, p).update(q, NU, q, U, DT)
    # the commanded fin moment cancels the CG-CB restoring moment z_g W sin(theta)
    assert _moments(c)[0] == pytest.approx(p.z_g * p.weight * math.sin(theta), rel=1e-9)
    assert abs(c.rudder) < 1e-12


@pytest.mark.parametrize('name', PLANTS)
def test_nose_up_error_gives_nose_up_moment_and_starboard_error_gives_starboard_moment(name):
    p = vehicle.plant(name)
    level = quaternion.from_yaw_pitch(0.0, 0.0)

    def moments(qd):
        return _moments(_cmd(level, qd, params=p), params=p)

    assert moments(quaternion.from_yaw_pitch(0.0, 0.05))[0] > 0.0
    assert moments(quaternion.from_yaw_pitch(0.0, -0.05))[0] < 0.0
    assert moments(quaternion.from_yaw_pitch(0.05, 0.0))[1] > 0.0
    assert moments(quaternion.from_yaw_pitch(-0.05, 0.0))[1] < 0.0
    # Prestero's fin signs: nose up is a negative stern plane, starboard a negative rudder
    assert _cmd(level, quaternion.from_yaw_pitch(0.05, 0.05), params=p).stern_plane < 0.0
    assert _cmd(level, quaternion.from_yaw_pitch(0.05, 0.05), params=p).rudder < 0.0


def test_yaw_error_across_pi_turns_the_short_way():
    # at 170 deg, desired -170 deg: 20 deg to starboard through 180, not 340 to port
    q = quaternion.from_yaw_pitch(math.radians(170.0), 0.0)
    qd = quaternion.from_yaw_pitch(math.radians(-170.0), 0.0)
    assert _moments(_cmd(q, qd))[1] > 0.0
    # and the sign of either quaternion does not matter (q and -q: same attitude)
    neg = tuple(-c for c in qd)
    np.testing.assert_allclose(_cmd(q, neg), _cmd(q, qd), atol=1e-12)
    np.testing.assert_allclose(_cmd(tuple(-c for c in q), qd), _cmd(q, qd), atol=1e-12)


@pytest.mark.parametrize('u', [0.8, 1.5, 2.2])
def test_small_errors_give_proportional_moments_at_every_speed(u):
    """The fins are scheduled with u|u|: the same moment per rad of error at any speed."""
    g = BARE
    level = quaternion.from_yaw_pitch(0.0, 0.0)
    nu = (u, 0.0, 0.0, 0.0, 0.0)
    c = _cmd(level, quaternion.from_yaw_pitch(0.0, 0.01), nu=nu, surge=u)
    assert _moments(c, u)[0] == pytest.approx(g.kp_pitch * 0.01, rel=1e-4)
    c = _cmd(level, quaternion.from_yaw_pitch(0.01, 0.0), nu=nu, surge=u)
    assert _moments(c, u)[1] == pytest.approx(g.kp_yaw * 0.01, rel=1e-4)


def test_rate_damping_opposes_rates_and_grows_with_speed():
    q = quaternion.IDENTITY
    g = BARE
    for u in (1.0, 1.5, 2.0):
        c = _cmd(q, q, nu=(u, 0.0, 0.0, 0.02, -0.04), surge=u)
        m_pitch, m_yaw = _moments(c, u)
        assert m_pitch == pytest.approx(-g.kd_pitch * u / g.schedule_speed * 0.02)
        assert m_yaw == pytest.approx(g.kd_yaw * u / g.schedule_speed * 0.04)


def test_fins_and_thrust_saturate_at_their_limits_with_a_flag_each():
    p = vehicle.remus100()
    q = quaternion.from_yaw_pitch(0.0, 0.0)
    for sign in (1.0, -1.0):
        ap = Autopilot(BARE, p)
        c = ap.update(q, NU, quaternion.from_yaw_pitch(0.0, sign * 0.6), sign * 50.0, DT)
        assert c.stern_plane == pytest.approx(-sign * p.max_fin_angle)
        assert c.rudder == pytest.approx(0.0, abs=1e-12)
        limit = p.max_thrust if sign > 0 else p.max_reverse_thrust
        assert c.thrust == pytest.approx(sign * limit)
        assert ap.saturated == Saturation(thrust=True, rudder=False, stern_plane=True)
        c = ap.update(q, NU, quaternion.from_yaw_pitch(sign * 2.5, 0.0), U, DT)
        assert c.rudder == pytest.approx(-sign * p.max_fin_angle)
        assert ap.saturated == Saturation(thrust=False, rudder=True, stern_plane=False)
        assert ap.saturation_counts == [1, 1, 1]
        ap.update(q, NU, q, U, DT)
        assert ap.saturated == Saturation()


def test_the_tighter_of_the_gain_and_plant_thrust_limits_applies():
    p = vehicle.remus100()
    q = quaternion.IDENTITY
    c = _cmd(q, q, surge=50.0, gains=dataclasses.replace(BARE, max_surge_force=4.0), params=p)
    assert c.thrust == 4.0
    c = _cmd(q, q, surge=50.0, params=p)
    assert c.thrust == p.max_thrust


def test_surge_integrator_does_not_wind_up_while_saturated():
    p = vehicle.remus100()
    ap = Autopilot(AutopilotGains(), p)
    q = quaternion.from_yaw_pitch(0.0, 0.0)
    rest = (0.0, 0.0, 0.0, 0.0, 0.0)
    for _ in range(int(100.0 / DT)):                   # 100 s at full thrust, u stuck at 0
        c = ap.update(q, rest, q, 10.0, DT)
        assert c.thrust == pytest.approx(p.max_thrust)
    # a naive integrator would hold 10 m/s * 100 s = 1000 m here
    assert abs(ap.surge_integral) < 1.0
    # at the set-point the output leaves saturation at once: feed-forward drag only
    c = ap.update(q, NU, q, U, DT)
    assert c.thrust == pytest.approx(vehicle.nominal_thrust(p, U), abs=1.0)


def test_pitch_integrator_does_not_wind_up_while_the_stern_plane_is_saturated():
    ap = Autopilot(AutopilotGains(), vehicle.remus100())
    level = quaternion.IDENTITY
    up = quaternion.from_yaw_pitch(0.0, 0.5)
    for _ in range(int(100.0 / DT)):                   # 100 s asking for 29 deg nose up
        ap.update(level, NU, up, U, DT)
        assert ap.saturated.stern_plane
    assert abs(ap.pitch_integral) < 0.5                # a naive one: 50 rad s


def _hold(sim, q_desired, surge, seconds):
    sim.set_command(q_desired, surge)
    sim.advance(seconds)
    return sim


def test_integral_action_removes_surge_error_without_feedforward():
    g = AutopilotGains(surge_feedforward=False)
    sim = AUVSimulator(gains=g, initial_state=vehicle.initial_state(u=1.0))
    _hold(sim, quaternion.IDENTITY, 1.5, 150.0)
    # proportional action alone would leave drag / kp = 3.6 N / 20 N s/m = 0.18 m/s
    assert sim.nu[0] == pytest.approx(1.5, abs=0.01)


@pytest.mark.parametrize('name', PLANTS)
def test_surge_setpoint_reached_with_feedforward(name):
    sim = AUVSimulator(params=vehicle.plant(name), initial_state=vehicle.initial_state(u=1.0))
    _hold(sim, quaternion.IDENTITY, 1.5, 40.0)
    assert sim.nu[0] == pytest.approx(1.5, abs=0.005)


def test_pitch_integral_holds_the_buoyant_remus_level_without_the_trim_feedforward():
    """B - W = 7 N: only a standing stern-plane angle holds the pitch; the integral finds it."""
    def level_error(gains):
        sim = AUVSimulator(gains=gains, initial_state=vehicle.initial_state(u=U))
        _hold(sim, quaternion.IDENTITY, U, 120.0)
        return abs(quaternion.to_yaw_pitch(sim.attitude)[1])

    with_integral = level_error(AutopilotGains(trim_feedforward=False))
    proportional = level_error(AutopilotGains(trim_feedforward=False, ki_pitch=0.0))
    assert with_integral < math.radians(0.05)
    assert proportional > math.radians(3.0)


@pytest.mark.parametrize('name', PLANTS)
def test_pitch_step_settles_on_the_vehicle(name):
    sim = AUVSimulator(params=vehicle.plant(name), initial_state=vehicle.initial_state(u=U))
    qd = quaternion.from_yaw_pitch(0.0, math.radians(20.0))
    _hold(sim, qd, U, 40.0)
    psi, theta = quaternion.to_yaw_pitch(sim.attitude)
    assert math.degrees(theta) == pytest.approx(20.0, abs=0.3)
    assert abs(psi) < 1e-6


@pytest.mark.parametrize('name', PLANTS)
def test_yaw_step_settles_while_pitched(name):
    """Body-axis yaw error + psi' = r/cos(theta): heading still converges when pitched."""
    s0 = vehicle.initial_state(u=U, theta=math.radians(-25.0))
    sim = AUVSimulator(params=vehicle.plant(name), initial_state=s0)
    qd = quaternion.from_yaw_pitch(math.radians(60.0), math.radians(-25.0))
    _hold(sim, qd, U, 40.0)
    psi, theta = quaternion.to_yaw_pitch(sim.attitude)
    assert math.degrees(psi) == pytest.approx(60.0, abs=0.3)
    assert math.degrees(theta) == pytest.approx(-25.0, abs=0.3)


@pytest.mark.parametrize('name', PLANTS)
def test_autopilot_stabilises_the_vehicle_at_top_speed(name):
    # open loop the REMUS's sway-yaw and heave-pitch modes grow (see test_vehicle_validation)
    s0 = vehicle.initial_state(u=2.3, theta=math.radians(5.0))
    sim = AUVSimulator(params=vehicle.plant(name), initial_state=s0)
    _hold(sim, quaternion.IDENTITY, 2.3, 60.0)
    psi, theta = quaternion.to_yaw_pitch(sim.attitude)
    assert abs(math.degrees(theta)) < 0.1 and abs(math.degrees(psi)) < 0.1
    assert sim.nu[0] == pytest.approx(2.3, abs=0.01)


@pytest.mark.parametrize('theta_d', [70.0, -70.0])
def test_desired_pitch_is_limited_to_max_pitch_command_both_ways(theta_d):
    # 15 deg: the buoyant REMUS holds climbs up to about 22 deg at 1.5 m/s (trim within
    # the 13.6 deg stern plane), dives to any angle
    g = AutopilotGains(max_pitch_command=math.radians(15.0))
    sim = AUVSimulator(gains=g, initial_state=vehicle.initial_state(u=U))
    _hold(sim, quaternion.from_yaw_pitch(0.4, math.radians(theta_d)), U, 40.0)
    psi, theta = quaternion.to_yaw_pitch(sim.attitude)
    assert math.degrees(theta) == pytest.approx(math.copysign(15.0, theta_d), abs=0.5)
    assert psi == pytest.approx(0.4, abs=0.01)


def test_simulator_reports_saturation_per_actuator():
    sim = AUVSimulator(initial_state=vehicle.initial_state(u=U))
    _hold(sim, quaternion.from_yaw_pitch(math.radians(120.0), 0.0), U, 2.0)
    assert sim.saturation.rudder and not sim.saturation.thrust
    counts = sim.saturation_counts
    assert counts[1] > 0.5 * 100 and counts[0] == 0
    assert abs(sim.actuators.rudder) <= sim.params.max_fin_angle
    assert abs(sim.actuator_command.rudder) == pytest.approx(sim.params.max_fin_angle)
    sim.reset()
    assert sim.saturation == Saturation() and sim.saturation_counts == (0, 0, 0)


def test_a_plant_without_a_level_trim_still_builds_and_flies_without_feedforward():
    p = vehicle.remus100(buoyancy=600.0)           # 300 N light: no level trim at 1.5 m/s
    with pytest.raises(ValueError, match='trim'):
        vehicle.trim(p, U)
    assert trim_moment(p) == 0.0
    sim = AUVSimulator(params=p, initial_state=vehicle.initial_state(u=U))
    assert sim.actuators == (vehicle.nominal_thrust(p, U), 0.0, 0.0)
    _hold(sim, quaternion.IDENTITY, U, 5.0)
    assert np.all(np.isfinite(sim.state)) and sim.position[2] < -1.0    # it floats up


@pytest.mark.parametrize('change', [{'kp_pitch': -1.0}, {'max_surge_force': math.nan},
                                    {'max_pitch_command': 2.0}, {'schedule_speed': 0.0},
                                    {'max_reference_rate': 0.0},
                                    {'max_reference_interval': 0.0}])
def test_invalid_gains_are_rejected(change):
    with pytest.raises(ValueError):
        Autopilot(dataclasses.replace(AutopilotGains(), **change))


def test_update_returns_the_three_actuator_commands():
    c = _cmd(quaternion.IDENTITY, quaternion.IDENTITY)
    assert isinstance(c, vehicle.Controls) and len(c) == 3
    assert c._fields == vehicle.ACTUATOR_NAMES


@pytest.mark.parametrize('attitude, q_desired, nu', [
    ((1.0, 0.0, 0.0), quaternion.IDENTITY, NU),
    (quaternion.IDENTITY, (1.0, 0.0, 0.0, 0.0, 0.0), NU),
    (quaternion.IDENTITY, quaternion.IDENTITY, NU[:4]),
], ids=['attitude', 'q_desired', 'nu'])
def test_update_refuses_any_one_wrong_length_with_the_reason(attitude, q_desired, nu):
    with pytest.raises(ValueError) as refused:
        Autopilot(BARE).update(attitude, nu, q_desired, U, DT)
    assert str(refused.value) == 'attitude and q_desired need 4 components, nu needs 5'


@pytest.mark.parametrize('limit, q_desired, at_limit', [
    # Nose straight up or down: no heading in the command, so the limit steers north, as
    # the laws do without a heading (MATH.md §2).
    (30.0, (0.5, -0.5, 0.5, 0.5), (0.0, 30.0)),
    (30.0, (0.5, 0.5, -0.5, 0.5), (0.0, -30.0)),
    # A hair beyond a tiny limit: cos(theta_d) rounds to 1, the heading is still kept.
    (1e-7, quaternion.from_yaw_pitch(1.0, math.radians(2e-7)), (math.degrees(1.0), 1e-7)),
], ids=['straight-up', 'straight-down', 'tiny-limit'])
def test_a_pitch_command_without_a_clear_heading_is_limited_with_the_heading_it_has(
        limit, q_desired, at_limit):
    g = dataclasses.replace(BARE, max_pitch_command=math.radians(limit))
    p = vehicle.remus100(max_fin_angle=math.radians(89.0))
    attitude = quaternion.from_yaw_pitch(0.4, 0.1)
    nu = (U, 0.0, 0.0, 0.05, -0.02)
    limited = quaternion.from_yaw_pitch(*np.radians(at_limit))
    np.testing.assert_allclose(_cmd(attitude, q_desired, nu, gains=g, params=p),
                               _cmd(attitude, limited, nu, gains=g, params=p), atol=1e-12)


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['nose-up', 'nose-down'])
def test_pitch_command_beyond_the_limit_acts_as_the_limit_itself(sign):
    # The limit keeps the sign and the heading of the command: +-70 deg asked at a 30 deg
    # limit gives the fins of +-30 deg, for any current attitude and rates (fins almost
    # unbounded here, so that no fin saturates and hides the difference).
    g = dataclasses.replace(BARE, max_pitch_command=math.radians(30.0))
    p = vehicle.remus100(max_fin_angle=math.radians(89.0))
    rng = np.random.default_rng(21 if sign > 0 else 22)
    for _ in range(50):
        attitude = quaternion.from_yaw_pitch(rng.uniform(-3.0, 3.0), rng.uniform(-0.5, 0.5))
        nu = (U, 0.0, 0.0, rng.normal(0.0, 0.1), rng.normal(0.0, 0.1))
        yaw = rng.uniform(-3.0, 3.0)
        beyond = quaternion.from_yaw_pitch(yaw, sign * math.radians(rng.uniform(31.0, 89.0)))
        at_limit = quaternion.from_yaw_pitch(yaw, sign * math.radians(30.0))
        inside = quaternion.from_yaw_pitch(yaw, sign * math.radians(20.0))
        limited = _cmd(attitude, at_limit, nu, gains=g, params=p)
        np.testing.assert_allclose(_cmd(attitude, beyond, nu, gains=g, params=p), limited,
                                   atol=1e-9)
        assert _cmd(attitude, inside, nu, gains=g, params=p).stern_plane != pytest.approx(
            limited.stern_plane, abs=1e-6)


# ------------------------------------------------------------------ reference rate


def _run_for(ap, attitude, q_desired, seconds, nu=NU):
    """Run ``ap`` for ``seconds`` of control periods on a fixed state; return the last."""
    for _ in range(int(round(seconds / DT))):
        c = ap.update(attitude, nu, q_desired, U, DT)
    return c


def _two_set_points(a, b, gains=BARE, attitude=None):
    """Return an autopilot given set-point ``a``, run 0.1 s (at ``attitude``), then ``b``."""
    ap = Autopilot(gains)
    ap.set_reference(a)
    _run_for(ap, a if attitude is None else attitude, a, 0.1)
    ap.set_reference(b)
    return ap


def test_a_turning_set_point_leaves_its_own_rate_undamped():
    """MATH.md (7.16)-(7.17): the rate damping acts on r - r_r and q - q_r only."""
    a = quaternion.from_yaw_pitch(0.3, 0.1)
    b = quaternion.from_yaw_pitch(0.3 + 0.005, 0.1 + 0.0025)   # 0.1 s later
    ap = _two_set_points(a, b)
    q_d, r_d = ap.reference_rate
    # omega_d = 2 vec(a* ⊗ b) / h in the desired body axes: r_d = psi' cos(theta), q_d = theta'
    assert r_d == pytest.approx(0.05 * math.cos(0.10125), rel=1e-3)
    assert q_d == pytest.approx(0.025, rel=1e-3)
    nu = (U, 0.0, 0.0, q_d, r_d)          # the vehicle turns with the set-point, on it
    c = ap.update(b, nu, b, U, DT)
    assert abs(c.rudder) < 1e-12 and abs(c.stern_plane) < 1e-12
    plain = _two_set_points(a, b, dataclasses.replace(BARE, rate_feedforward=False))
    assert plain.reference_rate == (0.0, 0.0)
    m_pitch, m_yaw = _moments(plain.update(b, nu, b, U, DT))
    assert m_yaw == pytest.approx(-BARE.kd_yaw * r_d)
    assert m_pitch == pytest.approx(-BARE.kd_pitch * q_d)


def test_no_reference_rate_from_the_first_set_point_a_jump_or_a_long_gap():
    a, b = quaternion.from_yaw_pitch(0.0, 0.0), quaternion.from_yaw_pitch(0.01, 0.0)
    ap = Autopilot(BARE)
    ap.set_reference(a)
    assert ap.reference_rate == (0.0, 0.0)              # nothing to difference
    _run_for(ap, a, a, 0.1)
    ap.set_reference(quaternion.from_yaw_pitch(1.0, 0.0))   # 10 rad/s: a new path
    assert ap.reference_rate == (0.0, 0.0)
    _run_for(ap, a, a, 2.0)                             # beyond max_reference_interval
    ap.set_reference(b)
    assert ap.reference_rate == (0.0, 0.0)
    _run_for(ap, a, a, 0.1)
    ap.set_reference(a)                                 # back by 0.01 rad in 0.1 s
    assert ap.reference_rate[1] == pytest.approx(-0.1, rel=1e-4)
    ap.reset()
    assert ap.reference_rate == (0.0, 0.0)


def test_a_repeated_set_point_is_no_sample_and_the_rate_expires_after_two_intervals():
    """A re-applied command (a surge update) keeps the rate; a held one ends it."""
    a, b = quaternion.from_yaw_pitch(0.0, 0.0), quaternion.from_yaw_pitch(0.01, 0.0)
    ap = _two_set_points(a, b)
    rate = ap.reference_rate
    assert rate[1] == pytest.approx(0.1, rel=1e-4)
    _run_for(ap, b, b, 0.1)
    ap.set_reference(b)                                 # the same set-point again
    assert ap.reference_rate == rate
    _run_for(ap, b, b, 0.08)                            # 0.18 s < 2 x 0.1 s
    assert ap.reference_rate == rate
    _run_for(ap, b, b, 0.04)
    assert ap.reference_rate == (0.0, 0.0)


def test_a_set_point_given_before_any_time_passed_replaces_the_newest():
    a, b = quaternion.from_yaw_pitch(0.0, 0.0), quaternion.from_yaw_pitch(0.01, 0.0)
    ap = Autopilot(BARE)
    ap.set_reference(a)
    _run_for(ap, a, a, 0.1)
    ap.set_reference(quaternion.from_yaw_pitch(0.005, 0.0))
    ap.set_reference(b)                                 # same instant: replaces it
    assert ap.reference_rate[1] == pytest.approx(0.1, rel=1e-4)


def test_a_clipped_pitch_command_feeds_no_pitch_rate_forward():
    g = dataclasses.replace(BARE, max_pitch_command=math.radians(15.0))
    a = quaternion.from_yaw_pitch(0.0, math.radians(30.0))
    b = quaternion.from_yaw_pitch(0.0, math.radians(30.5))
    clipped = quaternion.from_yaw_pitch(0.0, math.radians(15.0))
    nu = (U, 0.0, 0.0, 0.05, 0.0)
    ap = _two_set_points(a, b, g, attitude=clipped)
    assert ap.reference_rate[0] > 0.05
    m_pitch, _ = _moments(ap.update(clipped, nu, b, U, DT))
    assert m_pitch == pytest.approx(-g.kd_pitch * 0.05)      # damped as if q_d = 0


def test_the_simulator_feeds_each_command_to_the_reference_rate():
    """Both command paths, at the simulator's time: the ROS node's and the runner's."""
    a, b = quaternion.from_yaw_pitch(0.0, 0.0), quaternion.from_yaw_pitch(0.02, 0.0)
    checked, unchecked = AUVSimulator(), AUVSimulator()
    checked.set_command(a, U)
    unchecked.set_command_unchecked(a, U)
    for sim in (checked, unchecked):
        sim.advance(0.1)
    checked.set_command(b, U)
    unchecked.set_command_unchecked(b, U)
    assert checked.autopilot.reference_rate == unchecked.autopilot.reference_rate
    assert checked.autopilot.reference_rate[1] == pytest.approx(0.2, rel=1e-4)
    checked.reset()
    assert checked.autopilot.reference_rate == (0.0, 0.0)


# ------------------------------------------------------------------ limits, both signs


def test_mirrored_yaw_errors_and_rates_give_mirrored_rudders_at_any_pitch():
    for psi in (0.0, 1.0, -2.5):
        for theta in (0.0, 0.4, -0.6):
            attitude = quaternion.from_yaw_pitch(psi, theta)
            for delta, r in ((0.05, 0.02), (0.3, -0.1), (0.01, 0.0)):
                port = _cmd(attitude, quaternion.from_yaw_pitch(psi - delta, theta),
                            nu=(U, 0.0, 0.0, 0.0, -r))
                starboard = _cmd(attitude, quaternion.from_yaw_pitch(psi + delta, theta),
                                 nu=(U, 0.0, 0.0, 0.0, r))
                assert starboard.rudder == pytest.approx(-port.rudder, rel=1e-9, abs=1e-15)
                assert starboard.rudder != 0.0
                assert starboard.stern_plane == pytest.approx(port.stern_plane, abs=1e-12)


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['ahead', 'astern'])
def test_thrust_saturated_either_way_integrates_only_the_error_that_leads_out(sign):
    p = vehicle.remus100()
    q = quaternion.IDENTITY
    steps = 50
    # driven into the limit by its error: the integrator holds
    ap = Autopilot(BARE, p)
    for _ in range(steps):
        c = ap.update(q, (0.0, 0.0, 0.0, 0.0, 0.0), q, sign * 10.0, DT)
    limit = p.max_thrust if sign > 0 else -p.max_reverse_thrust
    assert c.thrust == limit and ap.saturated.thrust
    assert ap.surge_integral == 0.0
    # held in the limit by the drag feed-forward at 3 m/s, 0.2 m/s faster than asked:
    # the error points out of the limit and is integrated
    ap = Autopilot(BARE, p)
    nu = (sign * 3.2, 0.0, 0.0, 0.0, 0.0)
    for _ in range(steps):
        c = ap.update(q, nu, q, sign * 3.0, DT)
    assert c.thrust == limit and ap.saturated.thrust
    assert ap.surge_integral == pytest.approx(-sign * 0.2 * DT * steps, rel=1e-9)


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['nose-up', 'nose-down'])
def test_stern_plane_saturated_either_way_integrates_only_the_error_that_leads_out(sign):
    p = vehicle.remus100()
    level = quaternion.IDENTITY
    steps = 50
    # a pitch error beyond the fins: saturated, the integrator holds
    ap = Autopilot(BARE, p)
    for _ in range(steps):
        c = ap.update(level, NU, quaternion.from_yaw_pitch(0.0, sign * 0.6), U, DT)
    assert c.stern_plane == -sign * p.max_fin_angle and ap.saturated.stern_plane
    assert ap.pitch_integral == 0.0
    # a small error the other way, the fins saturated by the rate damping of a fast
    # pitch rate: that error is integrated, 2 vec(q_d)_y per second
    ap = Autopilot(BARE, p)
    q_d = quaternion.from_yaw_pitch(0.0, -sign * 0.01)
    for _ in range(steps):
        c = ap.update(level, (U, 0.0, 0.0, -sign * 2.0, 0.0), q_d, U, DT)
    assert c.stern_plane == -sign * p.max_fin_angle and ap.saturated.stern_plane
    assert ap.pitch_integral == pytest.approx(2.0 * q_d[2] * DT * steps, rel=1e-9)


def test_a_yaw_error_of_exactly_half_a_turn_is_taken_to_starboard():
    # w_e = 0 exactly: s = +1 (MATH.md §7), e = 2 (0, 0, 1); q and -q alike
    # (40 N m asked: the rudder at its starboard stop)
    for q_d in ((0.0, 0.0, 0.0, 1.0), (-0.0, 0.0, 0.0, 1.0)):
        c = _cmd(quaternion.IDENTITY, q_d)
        assert c.rudder == pytest.approx(-vehicle.remus100().max_fin_angle)
        assert _moments(c)[1] > 0.0


@pytest.mark.parametrize('u', [-0.5, 0.0, 0.3])
def test_at_and_below_the_minimum_schedule_speed_either_way_the_fins_act_as_at_it_ahead(u):
    g = BARE
    assert g.min_schedule_speed == 0.5
    level = quaternion.IDENTITY
    q_d = quaternion.from_yaw_pitch(0.02, 0.01)
    nu = (u, 0.0, 0.0, 0.01, -0.02)
    slow, at_minimum = _cmd(level, q_d, nu=nu, surge=u), _cmd(level, q_d, nu=(0.5,) + nu[1:])
    assert (slow.rudder, slow.stern_plane) == (at_minimum.rudder, at_minimum.stern_plane)
    astern = _cmd(level, q_d, nu=(-0.6,) + nu[1:])       # beyond it astern: reversed fins
    assert astern.rudder * at_minimum.rudder < 0.0


@pytest.mark.parametrize('field, value, problems', [
    ('max_surge_force', 0.0, ['max_surge_force must be > 0']),
    ('min_schedule_speed', 0.0, ['min_schedule_speed must be > 0']),
    ('schedule_speed', 0.0, ['schedule_speed must be > 0']),
    ('max_reference_rate', 0.0, ['max_reference_rate must be > 0']),
    ('max_reference_interval', 0.0, ['max_reference_interval must be > 0']),
    ('max_pitch_command', 0.0, ['max_pitch_command must be in (0, pi/2) rad']),
    ('max_pitch_command', 0.5 * math.pi, ['max_pitch_command must be in (0, pi/2) rad']),
    ('kd_yaw', math.inf, ['kd_yaw must be finite (got inf)']),
    ('ki_surge', -1.0, ['ki_surge must be >= 0 (got -1.0)']),
])
def test_each_gain_rule_gives_its_reason_at_its_bound(field, value, problems):
    assert dataclasses.replace(AutopilotGains(), **{field: value}).validate() == problems


def test_small_positive_limits_and_speeds_are_valid_gains():
    g = dataclasses.replace(AutopilotGains(), max_surge_force=0.5, min_schedule_speed=0.1,
                            schedule_speed=0.8, max_reference_rate=0.01,
                            max_reference_interval=0.05, max_pitch_command=1e-3)
    assert g.validate() == []
    assert Autopilot(g).gains is g


def test_invalid_gains_are_refused_with_every_reason():
    g = dataclasses.replace(AutopilotGains(), kp_pitch=-1.0, max_surge_force=0.0)
    with pytest.raises(ValueError) as refused:
        Autopilot(g)
    assert str(refused.value) == ('invalid autopilot gains: kp_pitch must be >= 0 (got -1.0); '
                                  'max_surge_force must be > 0')


def test_the_surge_feedforward_is_the_linear_and_quadratic_drag_at_the_set_point():
    p = vehicle.remus100(X_u=-5.0)                 # a linear drag too (Prestero has none)
    q = quaternion.IDENTITY
    for u_d in (1.2, -0.4):
        nu = (u_d, 0.0, 0.0, 0.0, 0.0)             # on the set-point: no PI action yet
        c = Autopilot(BARE, p).update(q, nu, q, u_d, DT)
        assert c.thrust == pytest.approx(-(p.X_u + p.X_uu * abs(u_d)) * u_d, rel=1e-12)
        plain = dataclasses.replace(BARE, surge_feedforward=False)
        assert Autopilot(plain, p).update(q, nu, q, u_d, DT).thrust == 0.0


def test_the_restoring_compensation_has_every_cg_and_cb_term():
    p = vehicle.remus100(x_g=0.01, x_b=0.003, z_b=-0.002, max_fin_angle=math.radians(60.0))
    g = AutopilotGains(trim_feedforward=False)
    for theta in (0.3, -0.5):
        q = quaternion.from_yaw_pitch(0.2, theta)
        c = Autopilot(g, p).update(q, NU, q, U, DT)
        expected = ((p.z_g * p.weight - p.z_b * p.buoyancy) * math.sin(theta)
                    + (p.x_g * p.weight - p.x_b * p.buoyancy) * math.cos(theta))
        assert _moments(c, params=p)[0] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize('changes', [
    {'z_g': 0.0, 'x_g': 0.01},                      # the CG ahead of the CB only
    {'z_g': 0.004, 'weight': 250.0, 'buoyancy': 250.0},   # z_g W = 1 N m exactly
], ids=['cg-ahead', 'one-newton-metre'])
def test_the_restoring_compensation_applies_to_any_restoring_moment(changes):
    p = vehicle.remus100(**changes)
    g = AutopilotGains(trim_feedforward=False)
    theta = 0.3
    q = quaternion.from_yaw_pitch(0.0, theta)
    c = Autopilot(g, p).update(q, NU, q, U, DT)
    expected = (p.z_g * p.weight * math.sin(theta) + p.x_g * p.weight * math.cos(theta))
    assert expected != 0.0
    assert _moments(c, params=p)[0] == pytest.approx(expected, rel=1e-9)


def test_an_autopilot_without_arguments_has_the_default_gains_and_plant():
    ap = Autopilot()
    assert ap.gains == AutopilotGains() and ap.params == vehicle.VehicleParameters()


def test_control_before_the_first_set_point_gives_no_reference_rate_from_it():
    """The simulator runs the autopilot before any command arrives: no rate from that."""
    a, b = quaternion.from_yaw_pitch(0.0, 0.0), quaternion.from_yaw_pitch(0.01, 0.0)
    ap = Autopilot(BARE)
    _run_for(ap, a, a, 0.1)
    ap.set_reference(b)
    assert ap.reference_rate == (0.0, 0.0)
    ap.reset()
    _run_for(ap, a, a, 0.1)
    ap.set_reference(b)
    assert ap.reference_rate == (0.0, 0.0)


def test_the_reference_rate_takes_the_short_way_whatever_the_sign_of_the_set_point():
    # heading about 180 deg and pitched 40 deg: every component of the quaternions counts
    a = quaternion.from_yaw_pitch(3.1, 0.7)
    b = quaternion.from_yaw_pitch(3.1 + 0.01, 0.7 + 0.004)
    rate = _two_set_points(a, b).reference_rate
    flipped = _two_set_points(a, tuple(-c for c in b)).reference_rate
    assert rate == pytest.approx(flipped, rel=1e-12, abs=1e-15)
    assert rate[0] == pytest.approx(0.04, rel=1e-3)             # theta' = 0.004 rad / 0.1 s
    assert rate[1] == pytest.approx(0.1 * math.cos(0.702), rel=1e-3)


@pytest.mark.parametrize('yaw_rate, taken', [(0.45, True), (0.7, False)])
def test_a_set_point_rate_up_to_max_reference_rate_is_taken_and_above_it_is_a_jump(
        yaw_rate, taken):
    a = quaternion.from_yaw_pitch(0.0, 0.0)
    b = quaternion.from_yaw_pitch(yaw_rate * 0.1, 0.0)          # 0.1 s later
    r_d = _two_set_points(a, b).reference_rate[1]
    assert r_d == (pytest.approx(yaw_rate, rel=1e-3) if taken else 0.0)


def test_set_points_exactly_max_reference_interval_apart_still_give_a_rate():
    a, b = quaternion.from_yaw_pitch(0.0, 0.0), quaternion.from_yaw_pitch(0.1, 0.0)
    ap = Autopilot(BARE)
    ap.set_reference(a)
    for _ in range(4):                                          # 4 x 0.25 s = 1 s exactly
        ap.update(a, NU, a, U, 0.25)
    ap.set_reference(b)
    assert ap.reference_rate[1] == pytest.approx(0.1, rel=1e-3)


def test_a_set_point_turning_through_180_deg_gives_the_rate_of_its_turn():
    # heading 179.9 deg, then 180.1 deg: the canonical quaternions (w >= 0) lie on opposite
    # sides, (0.001, 0, 0, 1) and (0.001, 0, 0, -1) nearly, their product q_base . q_d < 0
    a = quaternion.from_yaw_pitch(math.pi - 0.002, 0.0)
    b = quaternion.from_yaw_pitch(-math.pi + 0.002, 0.0)
    assert a[3] * b[3] < 0.0 < a[0] * b[0]
    assert _two_set_points(a, b).reference_rate[1] == pytest.approx(0.04, rel=1e-6)


def test_a_set_point_rate_of_exactly_max_reference_rate_is_taken():
    a, b = quaternion.from_yaw_pitch(0.0, 0.0), quaternion.from_yaw_pitch(0.03, 0.0)
    r_d = _two_set_points(a, b).reference_rate[1]                  # 0.3 rad/s, no pitch rate
    at_limit = dataclasses.replace(BARE, max_reference_rate=abs(r_d))
    assert _two_set_points(a, b, at_limit).reference_rate == (0.0, r_d)


def test_set_points_half_a_turn_apart_give_a_starboard_rate_when_the_limit_allows():
    # q_base . q_d = 0 exactly: the short way is taken as +1, as in the attitude error
    wide = dataclasses.replace(BARE, max_reference_rate=100.0)
    rate = _two_set_points(quaternion.IDENTITY, (0.0, 0.0, 0.0, 1.0), wide).reference_rate
    assert rate == (0.0, pytest.approx(2.0 / 0.1, rel=1e-9))


def test_a_plant_without_fins_gets_centred_fin_commands():
    p = vehicle.remus100(Y_uudr=0.0, N_uudr=0.0, Z_uuds=0.0, M_uuds=0.0)
    attitude = quaternion.from_yaw_pitch(0.3, 0.2)
    c = Autopilot(BARE, p).update(attitude, NU, quaternion.from_yaw_pitch(-0.2, -0.1), U, DT)
    assert (c.rudder, c.stern_plane) == (0.0, 0.0)


def test_straight_up_the_restoring_compensation_has_no_cosine_term():
    # nose straight up: sin(theta) rounds to 1 or just above, cos(theta) is taken as 0
    p = vehicle.remus100(x_g=0.01, max_fin_angle=math.radians(80.0))
    up = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)
    c = Autopilot(AutopilotGains(trim_feedforward=False), p).update(up, NU, up, U, DT)
    bgz = p.z_g * p.weight - p.z_b * p.buoyancy
    assert _moments(c, params=p)[0] == pytest.approx(bgz, rel=1e-9)


def test_thrust_held_at_its_limit_by_the_feedforward_does_not_integrate_a_small_error_into_it():
    p = vehicle.remus100()
    q = quaternion.IDENTITY
    ap = Autopilot(BARE, p)
    for _ in range(20):                 # 0.5 m/s slow, the drag at 3 m/s beyond the limit
        c = ap.update(q, (2.5, 0.0, 0.0, 0.0, 0.0), q, 3.0, DT)
    assert c.thrust == p.max_thrust and ap.surge_integral == 0.0


@pytest.mark.parametrize('u', [0.5, 0.2, -0.3])
def test_at_and_below_the_minimum_schedule_speed_the_moment_per_rad_is_held(u):
    level = quaternion.IDENTITY
    c = _cmd(level, quaternion.from_yaw_pitch(0.01, 0.0), nu=(u, 0.0, 0.0, 0.0, 0.0), surge=u)
    # the fins scheduled as at 0.5 m/s ahead: the moment there is kp times the error
    assert _moments(c, u=0.5)[1] == pytest.approx(BARE.kp_yaw * 0.01, rel=1e-4)


def test_a_reference_rate_holds_through_exactly_two_intervals_and_ends_after():
    a, b = quaternion.from_yaw_pitch(0.0, 0.0), quaternion.from_yaw_pitch(0.05, 0.0)
    ap = Autopilot(BARE)
    ap.set_reference(a)
    for _ in range(2):
        ap.update(a, NU, a, U, 0.25)                    # 0.5 s between the set-points
    ap.set_reference(b)
    rate = ap.reference_rate
    for _ in range(4):
        ap.update(b, NU, b, U, 0.25)                    # 1 s: exactly two intervals
    assert ap.reference_rate == rate and rate[1] > 0.0
    ap.update(b, NU, b, U, 0.25)
    assert ap.reference_rate == (0.0, 0.0)


def test_a_pitched_yaw_error_just_short_of_half_a_turn_is_taken_the_short_way():
    for theta in (0.5, -0.7):
        q = quaternion.from_yaw_pitch(math.radians(5.0), theta)
        port = _cmd(q, quaternion.from_yaw_pitch(math.radians(5.0 - 175.0), theta))
        starboard = _cmd(q, quaternion.from_yaw_pitch(math.radians(5.0 + 175.0), theta))
        assert _moments(port)[1] < 0.0 < _moments(starboard)[1]


@pytest.mark.parametrize('name', PLANTS)
def test_the_derived_constants_are_the_gains_on_the_plant(name):
    p = vehicle.plant(name)
    g = AutopilotGains(kd_pitch=12.0, kd_yaw=30.0, schedule_speed=2.0, min_schedule_speed=0.4,
                       max_surge_force=25.0, max_reverse_force=1e9,
                       max_pitch_command=math.radians(30.0))
    c = Autopilot(g, p).constants
    assert c.kd_pitch == 6.0 and c.kd_yaw == 15.0
    assert c.trim_moment == trim_moment(p)
    assert c.restoring_z == p.z_g * p.weight - p.z_b * p.buoyancy
    assert c.restoring_x == p.x_g * p.weight - p.x_b * p.buoyancy
    assert c.restoring == (c.restoring_z != 0.0 or c.restoring_x != 0.0)
    assert c.min_schedule_speed == 0.4
    assert c.max_thrust == min(25.0, p.max_thrust)
    assert c.min_thrust == -p.max_reverse_thrust
    assert c.sin_max_pitch == math.sin(math.radians(30.0))
    bare = Autopilot(BARE, p).constants
    assert (bare.trim_moment, bare.restoring_z, bare.restoring_x) == (0.0, 0.0, 0.0)
    assert not bare.restoring
    assert Autopilot(dataclasses.replace(BARE, max_reverse_force=2.0), p).constants \
        .min_thrust == -min(2.0, p.max_reverse_thrust)


def test_restoring_compensation_is_on_with_either_arm_alone():
    p = vehicle.remus100()
    z_only = vehicle.remus100(x_g=p.x_b, z_g=p.z_b + 0.01, weight=p.buoyancy)
    x_only = vehicle.remus100(x_g=p.x_b + 0.01, z_g=p.z_b, weight=p.buoyancy)
    level = vehicle.remus100(x_g=p.x_b, z_g=p.z_b, weight=p.buoyancy)
    assert Autopilot(params=z_only).constants.restoring
    assert Autopilot(params=x_only).constants.restoring
    assert not Autopilot(params=level).constants.restoring


@pytest.mark.parametrize('name', PLANTS)
def test_the_thrust_feedforward_is_the_drag_at_the_set_point(name):
    p = vehicle.plant(name)
    ap = Autopilot(params=p)
    for u_d in (1.5, -0.8, 0.0):
        assert ap.thrust_feedforward(u_d) == (-p.X_u - p.X_uu * abs(u_d)) * u_d
    assert Autopilot(dataclasses.replace(BARE, surge_feedforward=False),
                     p).thrust_feedforward(1.5) == 0.0
    # it is what the thrust command holds with no surge error and no integral
    thrust, _, _ = ap.update_fast((1.0, 0.0, 0.0, 0.0), 1.2, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0),
                                  1.2, DT)
    assert thrust == ap.thrust_feedforward(1.2)


def test_clip_pitch_keeps_a_set_point_inside_and_clips_one_beyond_keeping_its_yaw():
    ap = Autopilot(dataclasses.replace(BARE, max_pitch_command=math.radians(30.0)))
    inside = quaternion.from_yaw_pitch(0.7, math.radians(29.0))
    assert ap.clip_pitch(inside) == tuple(inside)
    for pitch in (50.0, -50.0, 89.0, -89.0):
        clipped = ap.clip_pitch(quaternion.from_yaw_pitch(0.7, math.radians(pitch)))
        expected = quaternion.from_yaw_pitch(0.7, math.copysign(math.radians(30.0), pitch))
        np.testing.assert_allclose(clipped, expected, rtol=0.0, atol=1e-15)
        assert all(type(c) is float for c in clipped)
    # straight up: no yaw to keep, north
    np.testing.assert_allclose(ap.clip_pitch(quaternion.from_yaw_pitch(0.0, 0.5 * math.pi)),
                               quaternion.from_yaw_pitch(0.0, math.radians(30.0)), atol=1e-15)


def test_clip_pitch_reads_the_pitch_at_any_yaw():
    ap = Autopilot(dataclasses.replace(BARE, max_pitch_command=math.radians(30.0)))
    for psi in (1.5, 2.5, -1.6, math.pi):       # cos(psi) small or negative
        for pitch in (50.0, -50.0):
            clipped = ap.clip_pitch(quaternion.from_yaw_pitch(psi, math.radians(pitch)))
            expected = quaternion.from_yaw_pitch(psi, math.copysign(math.radians(30.0), pitch))
            assert abs(float(np.dot(clipped, expected))) == pytest.approx(1.0, abs=1e-15)
        inside = quaternion.from_yaw_pitch(psi, math.radians(-29.0))
        assert ap.clip_pitch(inside) == tuple(inside)


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_a_set_point_exactly_at_the_pitch_limit_is_flown_as_given(sign):
    # a pitch whose sin(theta) = 2 (w y - x z) round-trips through asin / sin exactly, and
    # whose clipped twin differs in the last bits: at the limit it is not clipped
    for k in range(1, 2000):
        q = quaternion.from_yaw_pitch(0.3, sign * (0.2 + k * 1e-4))
        sd = 2.0 * (q[0] * q[2] - q[1] * q[3])
        limit = math.asin(abs(sd))
        ap = Autopilot(dataclasses.replace(BARE, max_pitch_command=limit))
        if math.sin(limit) != abs(sd):
            continue
        beyond = ap._limit_pitch(*q, sd)
        if beyond != tuple(q):
            break
    else:
        pytest.fail('no pitch at the limit found')
    assert ap.clip_pitch(q) == tuple(q)
