"""
PNG plots: one page per mission, missions side by side, heat maps of a sweep.

:func:`plot_mission`: a :class:`quatlos_ros.sim.missions.MissionResult` on one page;
:func:`plot_compare_laws`: one column per run of the same mission (the demo's
``--compare-laws``: one law each); :func:`plot_heatmaps`:
:class:`quatlos_ros.sim.sweep.HeatMap` panels side by side.

Needs matplotlib (the ``plot`` extra, ``pip install .[plot]``); it is imported only when a
plot is made, and only the Agg canvas is used (no pyplot, no display,
no global backend switch).
"""

import math
import os
from typing import Any, Optional, Sequence

import numpy as np


def _require_matplotlib():
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as error:     # pragma: no cover - depends on the installation
        raise ImportError('plotting needs matplotlib: pip install "quatlos_ros[plot]"'
                          ) from error
    return Figure, FigureCanvasAgg


def plot_mission(result: Any, path: str, *, title: Optional[str] = None,
                 dpi: int = 110) -> str:
    """
    Write a one-page PNG of ``result`` to ``path`` and return the path.

    Panels: north-east track with the waypoints and acceptance circles; depth against
    along-path distance; a 3-D view (depth down); cross-track and vertical-track error
    against time; actual and desired pitch; actual and desired yaw; actuator use
    (thrust, pitch and yaw moments, with their limits when known).
    """
    Figure, FigureCanvasAgg = _require_matplotlib()
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)

    r = result
    t = np.asarray(r.t)
    pos = np.asarray(r.position)
    wp = np.asarray(r.waypoints)
    settings = dict(getattr(r, 'settings', {}) or {})
    radius = settings.get('acceptance_radius')

    fig = Figure(figsize=(14.0, 15.0), dpi=dpi)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(4, 2, height_ratios=(1.5, 1.0, 1.0, 1.0), hspace=0.38,
                            wspace=0.22, top=0.94, bottom=0.04, left=0.07, right=0.93)

    # north-east track (x east, y north, as on a chart)
    ax = fig.add_subplot(grid[0, 0])
    ax.plot(wp[:, 1], wp[:, 0], '--', color='0.45', lw=1.2, label='path')
    ax.plot(wp[:, 1], wp[:, 0], 'o', color='tab:red', ms=5, label='waypoints')
    for i, p in enumerate(wp):
        ax.annotate(str(i), (p[1], p[0]), textcoords='offset points', xytext=(4, 4),
                    fontsize=8, color='tab:red')
        if radius:
            a = np.linspace(0.0, 2.0 * math.pi, 60)
            ax.plot(p[1] + radius * np.sin(a), p[0] + radius * np.cos(a), ':',
                    color='tab:red', lw=0.7)
    ax.plot(pos[:, 1], pos[:, 0], color='tab:blue', lw=1.6, label='vehicle')
    ax.plot(pos[0, 1], pos[0, 0], '^', color='tab:green', ms=8, label='start')
    ax.set_xlabel('East (m)')
    ax.set_ylabel('North (m)')
    ax.set_title('Track, north-east')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)

    # 3-D view, depth down
    ax = fig.add_subplot(grid[0, 1], projection='3d')
    ax.plot(wp[:, 1], wp[:, 0], -wp[:, 2], '--o', color='0.45', ms=4, lw=1.0)
    ax.plot(pos[:, 1], pos[:, 0], -pos[:, 2], color='tab:blue', lw=1.4)
    ax.set_xlabel('East (m)')
    ax.set_ylabel('North (m)')
    ax.set_zlabel('-depth (m)')
    ax.set_title('3-D view')

    # depth against along-path distance
    ax = fig.add_subplot(grid[1, 0])
    lengths = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    s_wp = np.concatenate(([0.0], np.cumsum(lengths)))
    ax.plot(s_wp, wp[:, 2], '--o', color='0.45', ms=4, label='path')
    ax.plot(r.along_path_distance, pos[:, 2], color='tab:blue', label='vehicle')
    ax.invert_yaxis()
    ax.set_xlabel('along-path distance (m)')
    ax.set_ylabel('depth (m)')
    ax.set_title('Depth profile')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)

    # track errors
    ax = fig.add_subplot(grid[1, 1])
    ax.plot(t, r.cross_track_error, label='cross-track $y_e$')
    ax.plot(t, r.vertical_track_error, label='vertical-track $z_e$')
    ax.axhline(0.0, color='0.3', lw=0.8)
    _mark_switches(ax, t, r.active_segment)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('error (m)')
    ax.set_title('Track errors')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)

    # pitch and yaw, actual vs desired
    ax = fig.add_subplot(grid[2, 0])
    ax.plot(t, np.degrees(r.theta_d), '--', color='tab:orange', label=r'$\theta_d$')
    ax.plot(t, np.degrees(r.theta), color='tab:blue', label=r'$\theta$')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('pitch (deg, nose up +)')
    ax.set_title('Pitch: actual vs desired')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)

    ax = fig.add_subplot(grid[2, 1])
    psi = np.unwrap(r.psi)
    psi_d = np.unwrap(r.psi_d)
    # put the desired yaw on the same 2 pi branch as the actual one
    psi_d = psi_d + 2.0 * math.pi * np.round((psi[0] - psi_d[0]) / (2.0 * math.pi))
    ax.plot(t, np.degrees(psi_d), '--', color='tab:orange', label=r'$\psi_d$')
    ax.plot(t, np.degrees(psi), color='tab:blue', label=r'$\psi$')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('yaw (deg, from north)')
    ax.set_title('Yaw: actual vs desired')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)

    # actuator use; a run recorded over ROS carries no actuators: show the speeds instead
    ax = fig.add_subplot(grid[3, :])
    tau = np.asarray(r.tau, dtype=float)
    if tau.size and np.isfinite(tau).any():
        _plot_actuators(ax, t, tau, settings)
    else:
        _plot_speeds(ax, t, np.asarray(r.velocity, dtype=float))

    fig.suptitle(title or _headline(r), fontsize=12)
    return _save(fig, path)


def plot_compare_laws(results: Sequence[Any], labels: Sequence[str], path: str, *,
                      title: Optional[str] = None, dpi: int = 110) -> str:
    """
    Write runs of one mission side by side as a PNG to ``path`` and return the path.

    One column per result (a :class:`quatlos_ros.sim.missions.MissionResult`), headed by
    its label and the RMS / max of its errors over the whole run (as plotted): the
    north-east track over the path flown (``flown_path``, else the waypoints) on equal
    axes; the cross-track and the vertical-track error against time, on one scale per row
    for every column.
    """
    from quatlos_ros.sim.missions import error_statistics
    Figure, FigureCanvasAgg = _require_matplotlib()
    n = len(results)
    if n == 0 or n != len(labels):
        raise ValueError(f'need one label per result and at least one result, got {n} '
                         f'results and {len(labels)} labels')
    fig = Figure(figsize=(4.6 * n + 0.8, 11.0), dpi=dpi)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, n, height_ratios=(1.6, 1.0, 1.0), hspace=0.35, wspace=0.28,
                            top=0.9, bottom=0.06, left=0.07, right=0.98)
    tracks = [fig.add_subplot(grid[0, k]) for k in range(n)]
    cross = [fig.add_subplot(grid[1, k]) for k in range(n)]
    vertical = [fig.add_subplot(grid[2, k]) for k in range(n)]
    for k, (r, label) in enumerate(zip(results, labels)):
        pos = np.asarray(r.position)
        wp = np.asarray(r.waypoints)
        flown = getattr(r, 'flown_path', None)
        line = np.asarray(flown) if flown is not None and len(flown) >= 2 else wp
        ax = tracks[k]
        ax.plot(line[:, 1], line[:, 0], '--', color='0.45', lw=1.2, label='path flown')
        ax.plot(wp[:, 1], wp[:, 0], 'o', color='tab:red', ms=4, label='waypoints')
        ax.plot(pos[:, 1], pos[:, 0], color='tab:blue', lw=1.4, label='vehicle')
        ax.set_xlabel('East (m)')
        ax.set_ylabel('North (m)')
        ax.set_aspect('equal', adjustable='datalim')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=7)
        y_e = error_statistics(r.cross_track_error)
        z_e = error_statistics(r.vertical_track_error)
        if y_e['samples'] and z_e['samples']:
            label = (f"{label}\ny_e RMS {y_e['rms']:.2f} m, max {y_e['max']:.2f} m\n"
                     f"z_e RMS {z_e['rms']:.2f} m, max {z_e['max']:.2f} m")
        ax.set_title(label, fontsize=10)
        t = np.asarray(r.t)
        for axes, values, name in ((cross, r.cross_track_error, 'cross-track $y_e$ (m)'),
                                   (vertical, r.vertical_track_error,
                                    'vertical-track $z_e$ (m)')):
            ax = axes[k]
            ax.plot(t, values, color='tab:blue', lw=1.0)
            ax.axhline(0.0, color='0.3', lw=0.8)
            _mark_switches(ax, t, r.active_segment)
            ax.set_xlabel('time (s)')
            ax.set_ylabel(name)
            ax.grid(True, alpha=0.3)
    for axes in (cross, vertical):
        low = min(ax.get_ylim()[0] for ax in axes)
        high = max(ax.get_ylim()[1] for ax in axes)
        for ax in axes:
            ax.set_ylim(low, high)
    fig.suptitle(title or 'quatlos_ros: one mission, side by side', fontsize=12)
    return _save(fig, path)


def _save(fig: Any, path: str) -> str:
    """Write ``fig`` as a PNG to ``path`` (making its folder); return the path."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, format='png')
    return path


def _mark_switches(ax, t, segment) -> None:
    seg = np.asarray(segment)
    for i in np.flatnonzero(np.diff(seg) != 0):
        ax.axvline(t[i + 1], color='0.6', lw=0.6, ls=':')


def _headline(r) -> str:
    try:
        s = r.summary()
    except Exception:        # a result-like object without a summary
        return 'quatlos_ros mission'
    settings = getattr(r, 'settings', {}) or {}
    parts = [
        f"{settings.get('mode', '?')} / {settings.get('representation', '?')}",
        'completed' if s['completed'] else 'NOT completed',
        f"t = {s['duration']:.1f} s",
        f"RMS y_e = {s['rms_cross_track_error']:.2f} m (max {s['max_cross_track_error']:.2f})",
        f"RMS z_e = {s['rms_vertical_track_error']:.2f} m "
        f"(max {s['max_vertical_track_error']:.2f})",
    ]
    return 'quatlos_ros mission: ' + ', '.join(parts)


def _plot_actuators(ax, t, tau, settings):
    """Thrust and fin angles (rudder, stern plane) with their limits, on twin axes."""
    limits = settings.get('actuator_limits') or {}
    ax.plot(t, tau[:, 0], color='tab:green', label='thrust (N)')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('thrust (N)', color='tab:green')
    ax2 = ax.twinx()
    ax2.plot(t, np.degrees(tau[:, 1]), color='tab:brown', label='rudder (deg)')
    ax2.plot(t, np.degrees(tau[:, 2]), color='tab:purple', label='stern plane (deg)')
    ax2.set_ylabel('fin angle (deg)')
    if 'max_fin_angle' in limits:
        lim = np.degrees(limits['max_fin_angle'])
        ax2.axhline(lim, color='0.4', ls=':', lw=0.8)
        ax2.axhline(-lim, color='0.4', ls=':', lw=0.8)
    if 'max_thrust' in limits:
        ax.axhline(limits['max_thrust'], color='tab:green', ls=':', lw=0.8)
    ax.set_title('Actuators (dotted: limits)')
    ax.grid(True, alpha=0.3)
    lines = ax.get_lines()[:1] + ax2.get_lines()[:2]
    ax.legend(lines, [ln.get_label() for ln in lines], loc='upper right', fontsize=8)


def _plot_speeds(ax, t, velocity):
    """Body velocities u, v, w when no actuator forces were recorded."""
    for k, (name, color) in enumerate((('surge u', 'tab:green'), ('sway v', 'tab:purple'),
                                       ('heave w', 'tab:brown'))):
        if velocity.ndim == 2 and velocity.shape[1] > k:
            ax.plot(t, velocity[:, k], color=color, label=f'{name} (m/s)')
    ax.set_xlabel('time (s)')
    ax.set_ylabel('speed (m/s)')
    ax.set_title('Body velocity (actuator forces not recorded in this run)')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper right', fontsize=8)


def plot_heatmaps(maps: Sequence[Any], path: str, *, title: Optional[str] = None,
                  dpi: int = 110) -> str:
    """
    Write heat maps side by side as a PNG to ``path`` and return the path.

    Each of ``maps`` (a :class:`quatlos_ros.sim.sweep.HeatMap`) is one panel: its
    ``values`` over ``x_labels`` x ``y_labels``, every cell annotated, cells of runs that
    did not complete hatched and marked "n/c", the best run's cell outlined.
    """
    Figure, FigureCanvasAgg = _require_matplotlib()
    from matplotlib.patches import Rectangle

    nx = max(len(m.x_labels) for m in maps)
    ny = max(len(m.y_labels) for m in maps)
    fig = Figure(figsize=(len(maps) * (2.6 + 1.0 * nx), 2.2 + 0.7 * ny), dpi=dpi)
    FigureCanvasAgg(fig)
    for k, m in enumerate(maps):
        ax = fig.add_subplot(1, len(maps), k + 1)
        values = np.ma.masked_invalid(np.asarray(m.values, dtype=float))
        image = ax.imshow(values, cmap='viridis', origin='lower', aspect='auto')
        fig.colorbar(image, ax=ax, fraction=0.08, pad=0.03)
        finite = values.compressed()
        middle = float(np.mean([finite.min(), finite.max()])) if finite.size else 0.0
        for j in range(values.shape[0]):
            for i in range(values.shape[1]):
                v = m.values[j][i]
                text = 'n/a' if not math.isfinite(v) else f'{v:.3g}'
                if not m.completed[j][i]:
                    text += '\nn/c'
                    ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1.0, 1.0, fill=False,
                                           hatch='//', edgecolor='0.6', lw=0.0))
                dark = math.isfinite(v) and v < middle
                ax.text(i, j, text, ha='center', va='center', fontsize=8,
                        color='white' if dark else 'black')
        j, i = m.best
        ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1.0, 1.0, fill=False,
                               edgecolor='tab:red', lw=2.5, clip_on=False))
        ax.set_xticks(range(len(m.x_labels)), m.x_labels, fontsize=8)
        ax.set_yticks(range(len(m.y_labels)), m.y_labels, fontsize=8)
        ax.set_xlabel(m.x_name)
        ax.set_ylabel(m.y_name)
        ax.set_title(m.title + (f'\n({m.note})' if m.note else ''), fontsize=10)
    fig.suptitle((title + '; ' if title else '') + 'red: best run, n/c: not completed',
                 fontsize=11)
    fig.tight_layout()
    return _save(fig, path)
