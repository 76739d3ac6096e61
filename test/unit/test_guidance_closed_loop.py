"""
Closed-loop goals of the guidance for real missions (MATH.md §7, §8–§9).

On the runner's vehicle (Prestero's REMUS 100, 7 N light, MATH.md §7) at 1.5 m/s, with
the default settings unless a test says otherwise: corners, lawnmower turns, an unseen
current, a buoyant vehicle, the demo mission on both plants, and Fossen's MSS reference
scenario. The corner goals are flown on 10 m fillets (:data:`FILLETS`), the turn radius
that measures best; the default stays 0 (sharp corners) until the node and its system
tests follow the flown path (MATH.md §9.2).

Each test flies missions of a few hundred seconds of simulated time (under a second to
three seconds of wall time) and checks a figure against the goal. The figures measured
when the thresholds were set are in each docstring; "before" is the autopilot without its
reference-rate feed-forward (MATH.md §7.12) and the earlier ALOS / ILOS gains.
"""

import math

import numpy as np
import pytest

from quatlos_ros.guidance import GuidanceConfig
from quatlos_ros.sim import run_mission, RunSettings, vehicle, VehicleSetup
from quatlos_ros.sim.autopilot import AutopilotGains


def _zigzag(legs=6, length=60.0, depth=10.0):
    """60 m legs alternately north and east: 90° corners to starboard and to port."""
    points = [(0.0, 0.0, depth)]
    for i in range(legs):
        x, y, _ = points[-1]
        points.append((x + length, y, depth) if i % 2 == 0 else (x, y + length, depth))
    return points


def _lawnmower(lines=5, length=100.0, spacing=20.0, depth=10.0):
    """Survey lines north and south, 20 m apart: each turn two 90° corners 20 m apart."""
    points = []
    for i in range(lines):
        start, end = (0.0, length) if i % 2 == 0 else (length, 0.0)
        points += [(start, i * spacing, depth), (end, i * spacing, depth)]
    return points


LONG_LINE = [(0.0, 0.0, 10.0), (800.0, 0.0, 10.0)]
STEADY = 200.0          # s: the steady part of a 300 s run on LONG_LINE
#: The default settings with 10 m fillets: the measured best turn radius (MATH.md §9.2).
FILLETS = GuidanceConfig(turn_radius=10.0)
#: The demo's mission, config/mission_default.yaml (the unit tests read no YAML).
DEMO = [(0.0, 0.0, 2.0), (80.0, 0.0, 6.0), (80.0, 40.0, 6.0), (0.0, 40.0, 10.0),
        (0.0, 80.0, 10.0)]


def test_fillets_of_10_m_meet_the_corner_goal_on_a_zigzag():
    """
    90° corners on 10 m fillets: RMS 0.14 m, max 0.33 m (goal 0.6 / 2 m).

    The other settings the defaults, with the autopilot's reference-rate feed-forward
    (MATH.md §7.12); without it 0.56 / 1.23 m. Sharp corners (the default turn radius):
    1.67 / 4.45 m.
    """
    rounded = run_mission(_zigzag(), guidance=FILLETS)
    sharp = run_mission(_zigzag(), guidance=GuidanceConfig(turn_radius=0.0))
    assert rounded.completed and sharp.completed
    assert rounded.rms_cross_track_error <= 0.6
    assert rounded.max_cross_track_error <= 2.0
    assert sharp.max_cross_track_error > 4.0 * rounded.max_cross_track_error


def _new_line_errors(r):
    """Return per new survey line the largest |y_e| from 10 m after its start on (m)."""
    worst = []
    for line in range(2, int(r.active_segment.max()) + 1, 2):
        on = (r.active_segment == line) & (r.along_track_error >= 10.0)
        assert np.any(on), line
        worst.append(float(np.max(np.abs(r.cross_track_error[on]))))
    return worst


def test_a_lawnmower_is_on_its_new_line_10_m_after_the_turn_on_10_m_fillets():
    """
    Within 0.25 m of each new line from 10 m after its start on (goal 0.5 m).

    The other settings the defaults. Each turn is two 90° corners 20 m apart: two fillets
    capped at 10 m (half the short leg), a half circle. Without the autopilot's
    reference-rate feed-forward the heading lags on the arcs by K_d r / K_p and the
    lookahead turns that into an outward offset (1.23 m); sharp corners: 2.2 m.
    """
    r = run_mission(_lawnmower(), guidance=FILLETS)
    lagging = run_mission(_lawnmower(), guidance=FILLETS, vehicle=VehicleSetup(
        gains=AutopilotGains(rate_feedforward=False)))
    assert r.completed and lagging.completed
    assert max(_new_line_errors(r)) < 0.5
    assert max(_new_line_errors(lagging)) > 2.0 * max(_new_line_errors(r))


def _unseen_current(law):
    return run_mission(LONG_LINE, guidance=GuidanceConfig(law=law),
                       vehicle=VehicleSetup(current_ned=(0.0, 0.4, 0.0)),
                       run=RunSettings(velocity_feedback='water', max_duration=300.0,
                                       stop_on_complete=False))


@pytest.mark.parametrize('law', ['ilos', 'alos'])
def test_ilos_and_alos_hold_the_line_in_an_unseen_cross_current(law):
    """0.4 m/s across, water-relative velocity: steady |y_e| 4e-6 (ILOS), 1e-6 m (ALOS)."""
    r = _unseen_current(law)
    steady = r.t > STEADY
    assert np.max(np.abs(r.cross_track_error[steady])) < 0.2
    # Both laws end up turning the vehicle upstream by the crab angle (MATH.md §8.6).
    v = r.velocity[steady].mean(axis=0)
    crab = math.atan2(v[1], v[0])
    cfg = GuidanceConfig()
    beta_hat, _, y_int, _ = r.drift_estimate[-1]
    if law == 'alos':
        assert beta_hat == pytest.approx(crab, abs=2e-3)
    else:
        assert math.atan(cfg.ilos_kappa_horizontal * y_int / cfg.lookahead_horizontal) == \
            pytest.approx(crab, abs=2e-3)


def test_plain_los_in_an_unseen_cross_current_settles_at_lookahead_times_tan_crab_angle():
    """MATH.md (8.17): y_ss = Δ_h tan β_c; measured 2.064 m = 8 m x tan 14.5°."""
    r = _unseen_current('los')
    steady = r.t > STEADY
    u, v = r.velocity[steady, 0].mean(), r.velocity[steady, 1].mean()
    y_ss = GuidanceConfig().lookahead_horizontal * v / u
    assert np.mean(r.cross_track_error[steady]) == pytest.approx(y_ss, rel=0.01)
    assert np.ptp(r.cross_track_error[steady]) < 1e-3
    # beta_c from the current: the nose points into the water flow, whose velocity is the
    # ground velocity (along the path, north) minus the current (0.4 m/s east).
    assert math.atan2(v, u) == pytest.approx(math.atan2(0.4, math.hypot(u, v)), rel=0.01)


def test_alos_holds_the_depth_of_a_positively_buoyant_vehicle():
    """
    Prestero's REMUS (7 N light) on a level leg, the law given no velocity: |z_e| 5e-7 m.

    Level flight needs the trim's angle of attack alpha_t (pitch = alpha_t, flight path
    level). The autopilot holds the commanded pitch, so plain LOS settles where
    atan(z_e / Delta_v) = alpha_t: z_e = Delta_v tan(alpha_t) = -0.36 m (MATH.md §8.3).
    ALOS estimates alpha_t itself and holds the line (goal |z_e| < 0.1 m).
    """
    params = vehicle.remus100()
    assert params.buoyancy - params.weight == pytest.approx(7.0)
    trim_state, _ = vehicle.trim(params, 1.5)
    alpha_t = math.atan2(trim_state[7], trim_state[5])          # w, u at the trim
    run = RunSettings(max_duration=300.0, stop_on_complete=False, velocity_feedback='none')
    setup = VehicleSetup(params=params)
    alos = run_mission(LONG_LINE, guidance=GuidanceConfig(law='alos'), vehicle=setup,
                       run=run)
    plain = run_mission(LONG_LINE, vehicle=setup, run=run)
    late = alos.t > STEADY
    assert np.max(np.abs(alos.vertical_track_error[late])) < 0.1
    assert alos.drift_estimate[-1, 1] == pytest.approx(alpha_t, rel=0.02)
    expected = GuidanceConfig().lookahead_vertical * math.tan(alpha_t)
    assert np.abs(expected) > 0.3
    np.testing.assert_allclose(plain.vertical_track_error[late], expected, rtol=0.02)


@pytest.mark.parametrize('plant, rms, largest', [('remus100', 0.6, 2.0),
                                                 ('mss_remus100', 4.0, 8.0)])
def test_both_plants_fly_the_demo_mission_on_10_m_fillets(plant, rms, largest):
    """
    config/mission_default.yaml's waypoints (40 m and 80 m legs, 90° corners, dives).

    Prestero's REMUS: RMS / max cross-track 0.13 / 0.33 m, vertical 0.041 / 0.19 m (sharp
    corners: 1.57 / 4.53 m). The MSS plant, whose full-rudder circle is 31 m across,
    cannot fly the 10 m fillets: 3.07 / 7.29 m (sharp corners 6.78 / 14.32 m).
    """
    r = run_mission(DEMO, guidance=FILLETS,
                    vehicle=VehicleSetup(params=vehicle.plant(plant)))
    assert r.completed
    assert r.rms_cross_track_error < rms and r.max_cross_track_error < largest
    assert r.max_vertical_track_error < 0.5


# --------------------------------------------------------------------------------------
# Fossen's MSS SIMremus100, ControlFlag 4 (3-D ALOS): their waypoints, gains, switching
# radius, current and run length. The current as MSS's: 0.5 m/s towards 150° with 0.1 m/s
# downwards; from 500 s it veers first-order (rate 0.1 1/s) to 160°, from 800 s it grows
# (rate 0.05 1/s) to 0.65 m/s; here breakpoints every 2 s / 4 s along those exponentials
# (VehicleSetup.current_schedule), without MSS's random walk. No velocity is given to the
# law, as in MSS's ALOS3D; surge 2 m/s for MSS's 1300 rpm (about 2.1 m/s through the water);
# the corners sharp, switching on the 5 m sphere (and the along-track rule, MATH.md §6.2);
# after the last waypoint on along the last line to MSS's T_final = 1400 s.

MSS_WAYPOINTS = list(zip((0.0, -20.0, -100.0, 0.0, 200.0, 200.0, 400.0),
                         (0.0, 200.0, 600.0, 950.0, 1300.0, 1800.0, 2200.0),
                         (0.0, 10.0, 100.0, 100.0, 50.0, 50.0, 50.0)))


def _mss_current(t):
    """Return the current of MSS at time ``t`` (s), NED m/s, without its noise."""
    beta, speed = math.radians(150.0), 0.5
    if t > 500.0:
        beta = math.radians(160.0 - 10.0 * math.exp(-0.1 * (t - 500.0)))
    if t > 800.0:
        speed = 0.65 - 0.15 * math.exp(-0.05 * (t - 800.0))
    return speed * math.cos(beta), speed * math.sin(beta), 0.1


MSS_SCHEDULE = tuple((t,) + _mss_current(t) for t in
                     [500.0 + 2.0 * k for k in range(51)] + [800.0 + 4.0 * k for k in range(51)])


def _mss(law):
    guidance = GuidanceConfig(law=law, lookahead_horizontal=20.0, lookahead_vertical=20.0,
                              acceptance_radius=5.0, alos_gamma_horizontal=0.001,
                              alos_gamma_vertical=0.001, alos_max_estimate=math.radians(20),
                              turn_radius=0.0, end_behavior='extrapolate')
    return run_mission(MSS_WAYPOINTS, guidance=guidance,
                       vehicle=VehicleSetup(current_ned=_mss_current(0.0),
                                            current_schedule=MSS_SCHEDULE),
                       run=RunSettings(surge_speed=2.0, velocity_feedback='none',
                                       max_duration=1400.0, stop_on_complete=False))


def test_the_mss_reference_scenario_alos_against_plain_los():
    """
    ALOS against plain LOS on the MSS reference scenario, with MSS's figures.

    Over the 1400 s: ALOS RMS cross-track 0.65 m, vertical 0.20 m; plain LOS 5.28 m and
    0.47 m. MSS reports 0.31 m and 0.08 m for ALOS, 5.4 m for LOS. ALOS's RMS here is the
    first leg's: its estimate starts at 0 and, with gamma = 0.001, takes about 100 s to
    reach the 12° crab angle (2.3 m RMS over those 100 s); after the first leg 0.24 m. With
    MSS's current held constant (0.5 m/s, 150°) LOS's RMS would be 4.77 m.
    """
    alos, plain = _mss('alos'), _mss('los')
    assert alos.completed and plain.completed
    assert alos.rms_cross_track_error < 1.0
    assert plain.rms_cross_track_error > 4.0 * alos.rms_cross_track_error
    later = alos.active_segment >= 1
    assert np.sqrt(np.mean(alos.cross_track_error[later] ** 2)) < 0.31
    assert alos.rms_vertical_track_error < 0.5 * plain.rms_vertical_track_error
