"""
Guidance: the waypoint path manager and a LOS law, behind one ROS-free object.

This is what ``guidance_node`` and the closed-loop runner in :mod:`quatlos_ros.sim.missions`
both call, so the node and the simulation can never disagree about the guidance.
"""

from dataclasses import dataclass, fields, replace
import math
from typing import Callable, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from quatlos_ros.guidance import los
from quatlos_ros.guidance import quaternion as quat
from quatlos_ros.guidance.command_filter import CommandFilter
from quatlos_ros.guidance.estimators import (
    DriftEstimate, DriftEstimator, EstimatorGains, LAWS)
from quatlos_ros.guidance.geometry import segment_angles, track_errors
from quatlos_ros.guidance.lookahead import time_varying_lookahead
# END_BEHAVIORS is the path manager's (MATH.md §6); re-exported for the node's parameters.
from quatlos_ros.guidance.path import END_BEHAVIORS
from quatlos_ros.guidance.path import PathManager, PathProgress, PathRejected, PathState

MODES = ('coupled', 'horizontal', 'vertical')
REPRESENTATIONS = ('quaternion', 'euler')


@dataclass(slots=True)
class GuidanceConfig:
    """
    Guidance settings; the node fills it from its ROS parameters.

    Attributes
    ----------
    mode
        'coupled' (3-D), 'horizontal' (heading only, level) or 'vertical'
        (pitch only, heading on the segment azimuth); MATH.md §3.
    lookahead_horizontal
        Delta_h, m, > 0 (with a time-varying lookahead: Delta_h,max, on the path).
    lookahead_vertical
        Delta_v, m, > 0 (likewise Delta_v,max).
    acceptance_radius
        R, m, > 0, radius of the sphere of acceptance (MATH.md §6).
    compensate_sideslip
        subtract beta from the desired heading (MATH.md §4).
    compensate_angle_of_attack
        add alpha to the desired pitch (MATH.md §4).
    end_behavior
        'stop' (hold the last course, level) or 'extrapolate' (keep
        following the last segment's line) after the last waypoint.
    start_from_current_position
        prepend the vehicle's position to a new path.
    select_segment_by_projection
        a new path starts on the segment the vehicle
        projects onto (a restarted node resumes where the vehicle is), not on 0.
    representation
        'quaternion' (the trig-free law) or 'euler' (the Euler law
        converted to a quaternion, for comparison).
    min_speed
        m/s, below it beta = alpha = 0.
    law
        'los' (MATH.md §3), 'ilos' (integral LOS, MATH.md §8.1) or 'alos'
        (adaptive LOS, MATH.md §8.2).
    ilos_kappa_horizontal
        ILOS kappa_h, m/s, >= 0 (0: no integral action).
    ilos_kappa_vertical
        ILOS kappa_v, m/s, >= 0.
    alos_gamma_horizontal
        ALOS adaptation gain gamma_h, 1/(m s), >= 0 (0: no adaptation).
    alos_gamma_vertical
        ALOS gamma_v, 1/(m s), >= 0.
    alos_max_estimate
        bound M of the ALOS projection, rad, > 0 (MATH.md §8.3).
    alos_projection_margin
        epsilon of the projection, rad, > 0: |beta_hat|, |alpha_hat| <= M + epsilon,
        with M + epsilon < pi/2.
    max_integration_step
        s, > 0: the longest step the estimators and the command filter
        integrate over, whatever the gap between two stamps (MATH.md §8.5).
    lookahead_horizontal_min
        Delta_h,min of the time-varying lookahead, m, > 0, at most
        ``lookahead_horizontal`` when the lookahead varies (MATH.md §9.1).
    lookahead_vertical_min
        Delta_v,min, m, likewise.
    lookahead_horizontal_decay
        gamma_Delta of the horizontal lookahead, 1/m², >= 0; 0 = a
        constant lookahead (MATH.md §9.1).
    lookahead_vertical_decay
        gamma_Delta of the vertical lookahead, 1/m², >= 0.
    turn_radius
        R_t, m, >= 0: corners are rounded by circular fillets of this radius
        (MATH.md §9.2); 0 (the default until the node and its system tests follow the
        flown path) keeps them sharp. 10 m measures best on the runner's vehicle.
    command_filter_bandwidth
        omega, rad/s, >= 0: the low-pass filter on the desired attitude
        (MATH.md §9.5); 0 = off.

    """

    mode: str = 'coupled'
    lookahead_horizontal: float = 8.0
    lookahead_vertical: float = 8.0
    acceptance_radius: float = 3.0
    compensate_sideslip: bool = True
    compensate_angle_of_attack: bool = True
    end_behavior: str = 'stop'
    start_from_current_position: bool = False
    select_segment_by_projection: bool = True
    representation: str = 'quaternion'
    min_speed: float = los.DEFAULT_MIN_SPEED
    law: str = 'los'
    ilos_kappa_horizontal: float = 0.38
    ilos_kappa_vertical: float = 0.38
    alos_gamma_horizontal: float = 0.006
    alos_gamma_vertical: float = 0.006
    alos_max_estimate: float = 0.35
    alos_projection_margin: float = 0.02
    max_integration_step: float = 1.0
    lookahead_horizontal_min: float = 4.0
    lookahead_vertical_min: float = 4.0
    lookahead_horizontal_decay: float = 0.0
    lookahead_vertical_decay: float = 0.0
    turn_radius: float = 10.0
    command_filter_bandwidth: float = 0.0

    def validate(self) -> List[str]:
        """Return a human-readable reason for every invalid field (empty when valid)."""
        reasons = []
        for name, allowed in (('mode', MODES), ('end_behavior', END_BEHAVIORS),
                              ('representation', REPRESENTATIONS), ('law', LAWS)):
            value = getattr(self, name)
            if value not in allowed:
                reasons.append(f'{name} must be one of {", ".join(allowed)}; got {value!r}')
        for name in ('lookahead_horizontal', 'lookahead_vertical', 'acceptance_radius',
                     'lookahead_horizontal_min', 'lookahead_vertical_min'):
            value = getattr(self, name)
            if not _is_positive(value):
                reasons.append(f'{name} must be a finite distance > 0 m; got {value!r}')
        for name, unit in (('min_speed', 'speed >= 0 m/s'),
                           ('ilos_kappa_horizontal', 'gain >= 0 m/s'),
                           ('ilos_kappa_vertical', 'gain >= 0 m/s'),
                           ('alos_gamma_horizontal', 'gain >= 0 1/(m s)'),
                           ('alos_gamma_vertical', 'gain >= 0 1/(m s)'),
                           ('lookahead_horizontal_decay', 'rate >= 0 1/m^2'),
                           ('lookahead_vertical_decay', 'rate >= 0 1/m^2'),
                           ('turn_radius', 'distance >= 0 m'),
                           ('command_filter_bandwidth', 'bandwidth >= 0 rad/s')):
            value = getattr(self, name)
            if not _is_non_negative(value):
                reasons.append(f'{name} must be a finite {unit}; got {value!r}')
        for name, unit in (('alos_max_estimate', 'angle > 0 rad'),
                           ('alos_projection_margin', 'angle > 0 rad'),
                           ('max_integration_step', 'time > 0 s')):
            value = getattr(self, name)
            if not _is_positive(value):
                reasons.append(f'{name} must be a finite {unit}; got {value!r}')
        if (_is_positive(self.alos_max_estimate) and _is_positive(self.alos_projection_margin)
                and not self.alos_max_estimate + self.alos_projection_margin < 0.5 * math.pi):
            reasons.append('alos_max_estimate + alos_projection_margin must stay below pi/2 '
                           f'rad; got {self.alos_max_estimate!r} + '
                           f'{self.alos_projection_margin!r}')
        for plane in ('horizontal', 'vertical'):
            top, low = f'lookahead_{plane}', f'lookahead_{plane}_min'
            decay = getattr(self, f'lookahead_{plane}_decay')
            if (_is_non_negative(decay) and decay > 0.0 and _is_positive(getattr(self, top))
                    and _is_positive(getattr(self, low))
                    and getattr(self, low) > getattr(self, top)):
                reasons.append(f'{low} must not exceed {top} when the lookahead varies '
                               f'(lookahead_{plane}_decay > 0); got {getattr(self, low)!r} > '
                               f'{getattr(self, top)!r}')
        for name in ('compensate_sideslip', 'compensate_angle_of_attack',
                     'start_from_current_position', 'select_segment_by_projection'):
            if not isinstance(getattr(self, name), bool):
                reasons.append(f'{name} must be a bool; got {getattr(self, name)!r}')
        return reasons

    @classmethod
    def field_names(cls) -> Tuple[str, ...]:
        """Return the names of the settings, in order: guidance_node's parameter names."""
        return tuple(f.name for f in fields(cls))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_positive(value) -> bool:
    return _is_number(value) and math.isfinite(value) and value > 0.0


def _is_non_negative(value) -> bool:
    return _is_number(value) and math.isfinite(value) and value >= 0.0


class GuidanceOutput(NamedTuple):
    """
    One guidance step: the command and the state it was made in.

    ``quaternion`` is the command (filtered when the command filter is on,
    ``law_quaternion`` the law's own); the track errors are measured from the path flown
    (a fillet while ``turning``); ``track_from`` / ``track_to`` the straight line the law
    followed (the segment, or the fillet's tangent, MATH.md §9.3); ``lookahead_*`` the
    Delta in force (m); ``drift_estimate`` the estimator states (MATH.md §8).
    """

    quaternion: quat.Quaternion
    along_track_error: float
    cross_track_error: float
    vertical_track_error: float
    los_point: Tuple[float, float, float]
    segment: int
    num_segments: int
    state: PathState
    distance_to_go: float
    switched: bool
    wp_from: Tuple[float, float, float]
    wp_to: Tuple[float, float, float]
    drift_estimate: DriftEstimate = DriftEstimate()
    lookahead_horizontal: float = 0.0
    lookahead_vertical: float = 0.0
    turning: bool = False
    track_from: Optional[Tuple[float, float, float]] = None
    track_to: Optional[Tuple[float, float, float]] = None
    law_quaternion: Optional[quat.Quaternion] = None


class Guidance:
    """
    Path following: path manager (MATH.md §6, §9) + LOS law (MATH.md §3, §5, §8).

    Usage::

        g = Guidance(GuidanceConfig(mode='coupled', law='alos'))
        g.set_path([[0, 0, 0], [100, 0, 10]], position=(0, 0, 0))
        out = g.step(position, velocity=(u, v, w), attitude=(qw, qx, qy, qz), stamp=t)

    ``stamp`` (s) is the odometry time of the sample; the estimators of 'ilos' / 'alos'
    and the command filter integrate on the steps between stamps (MATH.md §8.5).
    """

    def __init__(self, config: Optional[GuidanceConfig] = None) -> None:
        config = GuidanceConfig() if config is None else replace(config)
        reasons = config.validate()
        if reasons:
            raise ValueError('; '.join(reasons))
        self._config = config
        self._path = PathManager(config.acceptance_radius, config.end_behavior,
                                 planar=config.mode == 'horizontal',
                                 turn_radius=config.turn_radius)
        self._unanchored: Optional[np.ndarray] = None   # path given before any position
        self._estimator = DriftEstimator(_gains(config))
        self._filter: Optional[CommandFilter] = None
        self._stamp: Optional[float] = None             # newest accepted stamp, s
        self._previous: Optional[Tuple[float, float, float, float]] = None
        self._apply(config)

    def _apply(self, config: GuidanceConfig) -> None:
        """Bind the law, the lookahead and the filter of ``config`` (validated)."""
        self._config = config
        self._law = _make_law(config, self._estimator)
        self._varying_lookahead = (config.lookahead_horizontal_decay > 0.0
                                   or config.lookahead_vertical_decay > 0.0)
        self._planes = (config.mode != 'vertical', config.mode != 'horizontal')
        bandwidth = config.command_filter_bandwidth
        if bandwidth == 0.0:
            self._filter = None
        elif self._filter is None:
            self._filter = CommandFilter(bandwidth)
        else:
            self._filter.bandwidth = bandwidth

    @property
    def config(self) -> GuidanceConfig:
        """Return a copy of the settings in force."""
        return replace(self._config)

    def check(self, config: GuidanceConfig) -> List[str]:
        """
        Return why :meth:`configure` would refuse ``config`` (empty: it would accept it).

        Pure: nothing changes. Beyond :meth:`GuidanceConfig.validate`, the acceptance
        radius must stay below the current path's shortest segment (MATH.md §6).
        """
        reasons = config.validate()
        waypoints = self._path.waypoints
        if not reasons and len(waypoints) >= 2:
            d = np.diff(waypoints, axis=0)
            shortest = float(np.sqrt(np.sum(d * d, axis=1)).min())
            if config.acceptance_radius >= shortest:
                reasons.append(f'acceptance radius {config.acceptance_radius:g} m must be '
                               'smaller than the shortest segment of the current path '
                               f'({shortest:.6g} m)')
        return reasons

    def configure(self, config: GuidanceConfig) -> None:
        """
        Apply new settings, or raise ``ValueError`` with the reasons and keep the old.

        At run time: the path, the segment and the filter state are kept; a new turn
        radius rounds the current path anew. The estimator states are kept across new
        gains (bumpless, MATH.md §8.5) and reset by a change of ``law``.
        """
        config = replace(config)
        reasons = config.validate()
        if reasons:
            raise ValueError('; '.join(reasons))
        # The radius is checked against the current path's shortest segment (MATH.md §6);
        # the other two cannot fail once validate() has passed.
        self._path.acceptance_radius = config.acceptance_radius
        self._path.end_behavior = config.end_behavior
        self._path.planar = config.mode == 'horizontal'
        self._path.turn_radius = config.turn_radius
        self._estimator.configure(_gains(config))
        self._apply(config)

    def set_path(self, waypoints, position: Optional[Sequence[float]] = None) -> List[str]:
        """
        Replace the path; return its warnings. Raise ``PathRejected``, old path kept.

        The warnings name merged waypoints and fillets made smaller than ``turn_radius``
        (MATH.md §6.4, §9.2). A new path resets the estimators, the command filter and the
        stamps (MATH.md §8.5). Without a position (no odometry yet, e.g. a node restarted
        mid-mission) the path starts on segment 0 and is anchored on the first
        :meth:`step`: the segment is then picked by projection, or the position
        prepended, as the settings ask (MATH.md §6).
        """
        warnings = self._set_path(waypoints, position)
        self._unanchored = np.array(waypoints, dtype=float) if position is None else None
        self._restart()
        return warnings

    def _set_path(self, waypoints, position) -> List[str]:
        cfg = self._config
        return self._path.set_path(
            waypoints, position,
            start_from_current_position=cfg.start_from_current_position,
            select_by_projection=cfg.select_segment_by_projection)

    def _anchor(self, position: Sequence[float]) -> None:
        waypoints, self._unanchored = self._unanchored, None
        cfg = self._config
        if cfg.start_from_current_position:
            try:
                self._set_path(waypoints, position)
            except PathRejected:
                # Prepending made a segment shorter than R: follow the path as given.
                pass
        elif cfg.select_segment_by_projection:
            try:
                self._path.start_at(position)      # the path as built: no second build
            except ValueError:
                pass                               # a non-finite position: as given

    def _restart(self) -> None:
        """Forget the estimates, the filter state and the stamps (MATH.md §8.5)."""
        self._estimator.reset()
        if self._filter is not None:
            self._filter.reset()
        self._stamp = None
        self._previous = None

    def reset(self) -> None:
        """Drop the path and go idle; the estimators, filter and stamps restart."""
        self._path.reset()
        self._unanchored = None
        self._restart()

    @property
    def state(self) -> PathState:
        """Idle, following or complete."""
        return self._path.state

    @property
    def progress(self) -> Optional[PathProgress]:
        """Last path progress, or None without a path."""
        return self._path.progress

    @property
    def waypoints(self):
        """Return the path in use, (N, 3) NED m (a copy), or None."""
        return self._path.waypoints

    @property
    def drift_estimate(self) -> DriftEstimate:
        """Return the estimator states (MATH.md §8), read-only; zeros for plain LOS."""
        return self._estimator.estimate

    def flown_path(self, spacing: float = 1.0) -> np.ndarray:
        """
        Return the path flown as a polyline (M, 3), NED m; (0, 3) without a path.

        The waypoints with each fillet drawn by points at most ``spacing`` m apart
        (MATH.md §9.2): what markers and plots draw.
        """
        return self._path.flown_path(spacing)

    def _step_size(self, stamp: float) -> float:
        """
        Return the step (s) from the newest accepted stamp to ``stamp`` (MATH.md §8.5).

        0 for the first stamp and for a duplicate or out-of-order one (ignored: the
        newest stays), capped at ``max_integration_step``.
        """
        t = float(stamp)
        if not math.isfinite(t):
            raise ValueError(f'stamp must be a finite time in s, got {stamp!r}')
        last = self._stamp
        if last is None:
            self._stamp = t
            return 0.0
        if not t > last:
            return 0.0
        self._stamp = t
        return min(t - last, self._config.max_integration_step)

    def step(self, position: Sequence[float], velocity: Optional[Sequence[float]] = None,
             attitude: Optional[Sequence[float]] = None,
             stamp: Optional[float] = None) -> Optional[GuidanceOutput]:
        """
        Advance the path manager and evaluate the law; None while idle.

        Parameters
        ----------
        position
            vehicle position, NED m.
        velocity
            body velocity (u, v, w), m/s, or None (no compensation).
        attitude
            current attitude (w, x, y, z), or None (level).
        stamp
            time of the sample, s (e.g. the odometry stamp, sec + 1e-9 nanosec), or
            None: nothing is integrated (the estimates hold) and the command filter is
            bypassed (MATH.md §8.5).

        """
        if self._path.state is PathState.IDLE:
            return None
        if self._unanchored is not None:
            self._anchor(position)
        h = 0.0 if stamp is None else self._step_size(stamp)
        cfg = self._config
        previous = self._previous
        if h > 0.0 and previous is not None:
            horizontal, vertical = self._planes
            self._estimator.integrate(h, *previous, horizontal=horizontal, vertical=vertical)
        progress = self._path.update(position)
        track_from, track_to = progress.track_from, progress.track_to
        d_h, d_v = cfg.lookahead_horizontal, cfg.lookahead_vertical
        if self._varying_lookahead:
            d_h, d_v = self._lookaheads(position, track_from, track_to, attitude)
        cmd = self._law(position, track_from, track_to, velocity, attitude, d_h, d_v)
        complete = progress.state is PathState.COMPLETE
        stop = complete and cfg.end_behavior == 'stop'
        # The estimators integrate on straight lines only (MATH.md §8.5): on a fillet the
        # error is the turn's transient, not a drift, and after 'stop' there is no line.
        self._previous = (None if stop or progress.turning else
                          (cmd.cross_track_error, cmd.vertical_track_error, d_h, d_v))
        law_q = q = cmd.quaternion
        if stop:
            law_q = q = _hold_course(progress.wp_from, progress.wp_to, attitude)
        if self._filter is not None:
            if stamp is None:
                self._filter.reset()        # no time: bypassed, restarting on the command
            q = self._filter.step(q, h)
        along = progress.along_track_error if progress.turning else cmd.along_track_error
        return GuidanceOutput(q, along, cmd.cross_track_error,
                              cmd.vertical_track_error, cmd.los_point, progress.segment,
                              progress.num_segments, progress.state,
                              progress.distance_to_go, progress.switched,
                              progress.wp_from, progress.wp_to,
                              self._estimator.estimate, d_h, d_v, progress.turning,
                              track_from, track_to, law_q)

    def _lookaheads(self, position, track_from, track_to, attitude) -> Tuple[float, float]:
        """Return (Delta_h, Delta_v) of the time-varying lookahead (MATH.md §9.1)."""
        cfg = self._config
        c_h, s_h, c_v, s_v = segment_angles(track_from, track_to, attitude)
        _, y_e, z_e = track_errors(position, track_from, c_h, s_h, c_v, s_v)
        return (time_varying_lookahead(y_e, cfg.lookahead_horizontal,
                                       cfg.lookahead_horizontal_min,
                                       cfg.lookahead_horizontal_decay),
                time_varying_lookahead(z_e, cfg.lookahead_vertical,
                                       cfg.lookahead_vertical_min,
                                       cfg.lookahead_vertical_decay))


def _gains(cfg: GuidanceConfig) -> EstimatorGains:
    """Return the estimator's view of the settings (MATH.md §8)."""
    return EstimatorGains(cfg.law, cfg.ilos_kappa_horizontal, cfg.ilos_kappa_vertical,
                          cfg.alos_gamma_horizontal, cfg.alos_gamma_vertical,
                          cfg.alos_max_estimate, cfg.alos_projection_margin)


Law = Callable[..., los.LOSCommand]


def _make_law(cfg: GuidanceConfig, estimator: DriftEstimator) -> Law:
    """
    Bind the settings into ``law(position, wp_from, wp_to, velocity, attitude, d_h, d_v)``.

    Done once per configuration, so a step only calls the law (MATH.md §3, §5, §8) with
    the lookaheads in force; 'ilos' and 'alos' read the estimator's states at each call.
    With representation 'euler' the quaternion is the Euler law's, converted (the oracle
    form), with the ALOS estimates as angles.
    """
    name = cfg.law
    kappa_h, kappa_v = cfg.ilos_kappa_horizontal, cfg.ilos_kappa_vertical

    def memory(euler: bool) -> dict:
        """Return the estimator keywords of the coupled laws (none for plain LOS)."""
        if name == 'ilos':
            e = estimator.estimate
            return {'kappa_h': kappa_h, 'kappa_v': kappa_v, 'y_int': e.y_int,
                    'z_int': e.z_int}
        if name == 'alos':
            if euler:
                e = estimator.estimate
                return {'beta_hat': e.beta_hat, 'alpha_hat': e.alpha_hat}
            return {'beta_hat': estimator.beta_hat_cos_sin,
                    'alpha_hat': estimator.alpha_hat_cos_sin}
        return {}

    if cfg.mode == 'coupled':
        kwargs = {'min_speed': cfg.min_speed,
                  'compensate_sideslip': cfg.compensate_sideslip,
                  'compensate_angle_of_attack': cfg.compensate_angle_of_attack}
        coupled = {'los': los.coupled, 'ilos': los.coupled_ilos,
                   'alos': los.coupled_alos}[name]
        if name == 'los':
            def law(position, wp_from, wp_to, velocity, attitude, d_h, d_v):
                return los.coupled(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                                   **kwargs)
        else:
            def law(position, wp_from, wp_to, velocity, attitude, d_h, d_v):
                return coupled(position, wp_from, wp_to, d_h, d_v, velocity, attitude,
                               **kwargs, **memory(False))

        def euler(position, wp_from, wp_to, velocity, attitude, d_h, d_v):
            return los.euler_coupled(position, wp_from, wp_to, d_h, d_v, velocity,
                                     attitude, **kwargs, **memory(True))
    else:
        horizontal = cfg.mode == 'horizontal'
        if horizontal:
            plane, plane_euler, compensate = (los.horizontal, los.euler_horizontal,
                                              cfg.compensate_sideslip)
        else:
            plane, plane_euler, compensate = (los.vertical, los.euler_vertical,
                                              cfg.compensate_angle_of_attack)
        min_speed = cfg.min_speed

        def plane_memory(euler: bool) -> dict:
            """Return the estimator keywords of the plane laws, for the plane steered."""
            full = memory(euler)
            if name == 'ilos':
                return ({'kappa': kappa_h, 'y_int': full['y_int']} if horizontal else
                        {'kappa': kappa_v, 'z_int': full['z_int']})
            if name == 'alos':
                return ({'beta_hat': full['beta_hat']} if horizontal else
                        {'alpha_hat': full['alpha_hat']})
            return full

        def law(position, wp_from, wp_to, velocity, attitude, d_h, d_v):
            return plane(position, wp_from, wp_to, d_h if horizontal else d_v, velocity,
                         min_speed=min_speed, compensate=compensate, attitude=attitude,
                         **plane_memory(False))

        def euler(position, wp_from, wp_to, velocity, attitude, d_h, d_v):
            return plane_euler(position, wp_from, wp_to, d_h if horizontal else d_v,
                               velocity, min_speed=min_speed, compensate=compensate,
                               attitude=attitude, **plane_memory(True))
    if cfg.representation == 'quaternion':
        return law

    def euler_law(position, wp_from, wp_to, velocity, attitude, d_h, d_v):
        cmd = law(position, wp_from, wp_to, velocity, attitude, d_h, d_v)
        return cmd._replace(quaternion=quat.from_yaw_pitch(
            *euler(position, wp_from, wp_to, velocity, attitude, d_h, d_v)))
    return euler_law


def _hold_course(wp_from, wp_to, attitude) -> quat.Quaternion:
    """
    Level attitude on the last segment's azimuth (end behaviour 'stop', MATH.md §6).

    The azimuth the laws use (MATH.md §2): a vertical last segment holds the vehicle's
    heading, or north without an attitude.
    """
    c_h, s_h, _, _ = segment_angles(wp_from, wp_to, attitude)
    return quat.from_cos_sin(c_h, s_h, 1.0, 0.0)
