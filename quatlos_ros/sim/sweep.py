"""
``sweep``: fly one mission over a grid of settings, tabulate and rank the runs (ROS-free).

A sweep file (YAML; ``config/sweep_lookahead.yaml`` is an example)::

    sweep:
      name: lookahead                  # default: the file name
      mission: mission_square.yaml     # a mission file (absolute, next to this file, or in
                                       # the package's config/), or inline:
                                       # {waypoints: [[x, y, z], ...], max_sim_time: s}
      base:                            # settings of every run, nested or dotted
        run: {surge_speed: 1.5}
        vehicle.current_ned: [0.0, 0.2, 0.0]
      grid:                            # the cartesian product of these lists
        guidance.lookahead_horizontal: [4.0, 8.0, 16.0]
        vehicle.current_ned: [[0.0, 0.2, 0.0], [0.0, 0.4, 0.0]]
      axes: [guidance.lookahead_horizontal, vehicle.current_ned]   # heat map x, y

Settings are named ``<group>.<field>`` (``guidance.law``, ``vehicle.current_ned``,
``run.surge_speed``, ``vehicle.gains.kp_yaw``): any field of the settings dataclasses
(:mod:`quatlos_ros.sim.grid`). ``run.max_duration`` defaults to the mission's
``max_sim_time``; a grid setting overrides the same base setting.

Every point of the grid is a :class:`MissionSpec` built with :func:`dataclasses.replace`
and flown by :func:`quatlos_ros.sim.missions.run_missions` on an executor: ``serial``,
``processes`` (a ``ProcessPoolExecutor``) or ``dask`` (a loopback ``LocalCluster`` of
``--workers`` one-thread processes, or the cluster at ``--scheduler``). The outputs, in
``--out``: ``<name>.csv`` and ``<name>.md`` (one row per setting: completion, completion
time, RMS / max cross-track, vertical-track and total track error after convergence,
:meth:`MissionResult.track_error_metrics`) and ``<name>.png`` (heat maps of the RMS and
max track error over the two axes; with more grid axes each cell shows the best run over
the others, by :func:`best_key`). The best setting is printed. Exit code 0 when the sweep
ran, 1 when a mission raised, 2 for an invalid sweep file or command line.
"""

import argparse
from concurrent.futures import Executor, Future, ProcessPoolExecutor
import contextlib
import csv
from dataclasses import dataclass, replace
import difflib
import logging
import math
import os
import re
import sys
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from quatlos_ros.sim import mission_file
from quatlos_ros.sim.config import MissionSpec
from quatlos_ros.sim.grid import base_spec, coerce, describe_settings, expand, flatten
from quatlos_ros.sim.grid import format_value, Grid, parse_grid, resolve, SweepError
from quatlos_ros.sim.grid import SweepPoint
from quatlos_ros.sim.missions import MissionResult, run_missions
from quatlos_ros.sim.progress import ProgressBar

#: The keys of a sweep file.
SWEEP_KEYS = ('name', 'mission', 'base', 'grid', 'axes')
EXECUTORS = ('serial', 'processes', 'dask')
#: The only address a local Dask cluster listens on.
LOOPBACK = '127.0.0.1'
#: Bound on connecting to a Dask scheduler and on closing a cluster or client, s.
DASK_TIMEOUT = 30.0
#: The ranking of :func:`best_key`, as printed and written.
CRITERION = ('completed runs first, then the lowest RMS track error sqrt(y_e^2 + z_e^2) '
             'after convergence, then the lowest max track error, then the earliest '
             'completion, then grid order')
#: Per-run figures (key, Markdown header): completion (bool, s), then errors (m).
FIGURES = (
    ('completed', 'completed'),
    ('time_to_complete', 'time to complete (s)'),
    ('convergence_time', 'convergence (s)'),
    ('rms_track_error', 'RMS track (m)'),
    ('max_track_error', 'max track (m)'),
    ('rms_cross_track_error', 'RMS cross-track (m)'),
    ('max_cross_track_error', 'max cross-track (m)'),
    ('rms_vertical_track_error', 'RMS vertical-track (m)'),
    ('max_vertical_track_error', 'max vertical-track (m)'),
)
#: The heat maps: (figure, title).
HEATMAPS = (('rms_track_error', 'RMS track error (m)'),
            ('max_track_error', 'max track error (m)'))


# ---------------------------------------------------------------------------------------
# the sweep file


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the mission, the base settings, the grid, the heat-map axes."""

    name: str
    mission: Dict[str, Any]
    base: Dict[str, Any]
    grid: Grid
    axes: Tuple[str, ...]

    def base_spec(self) -> MissionSpec:
        """Return the mission with the base settings (``SweepError`` if they are invalid)."""
        settings = {'run.max_duration': self.mission['max_sim_time'], **self.base}
        return base_spec(self.mission['waypoints'], settings)

    def points(self) -> List[SweepPoint]:
        """Return every point of the grid, validated."""
        return expand(self.base_spec(), self.grid)


def choose_axes(grid: Grid, axes: Optional[Sequence[str]]) -> Tuple[str, ...]:
    """Return the heat-map axes: ``axes`` (one or two grid settings), else the first two."""
    if axes is None:
        return grid.names[:2]
    if isinstance(axes, str) or not isinstance(axes, (list, tuple)) or not 1 <= len(axes) <= 2:
        raise SweepError(f'axes must be a list of one or two grid settings, got {axes!r}')
    for name in axes:
        if name not in grid.names:
            raise SweepError(f'axes: {name!r} is not a grid setting (the grid has '
                             f'{", ".join(grid.names)})')
    if len(set(axes)) != len(axes):
        raise SweepError(f'axes must be two different settings, got {list(axes)!r}')
    return tuple(axes)


def _mission(value: Any, folder: str) -> Dict[str, Any]:
    """Return the mission of a sweep: a file's (found as the module doc says) or inline."""
    if isinstance(value, str):
        candidates = [value] if os.path.isabs(value) else [
            os.path.join(folder, value), mission_file.package_config_file(value)]
        for path in candidates:
            if os.path.isfile(path):
                try:
                    return mission_file.load_mission(path)
                except mission_file.MissionFileError as error:
                    raise SweepError(str(error)) from None
        raise SweepError(f'mission file {value!r} not found (looked for '
                         f'{", ".join(candidates)})')
    if isinstance(value, Mapping):
        try:
            return mission_file.parse_mission(value, 'mission')
        except mission_file.MissionFileError as error:
            raise SweepError(str(error)) from None
    raise SweepError('mission must be a mission file name or a mapping with waypoints, '
                     f'got {value!r}')


def sweep_from_mapping(data: Any, source: str = 'sweep', folder: str = '.') -> Sweep:
    """
    Return the :class:`Sweep` of a sweep file's contents; ``SweepError`` if invalid.

    ``source`` (the file) starts every error message; a mission file is looked for in
    ``folder`` (the sweep file's) first.
    """
    try:
        return _sweep(data, source, folder)
    except ValueError as error:         # SweepError, and the mission file's own reasons
        raise SweepError(f'{source}: {error}') from None


def _sweep(data: Any, source: str, folder: str) -> Sweep:
    if isinstance(data, Mapping) and 'sweep' in data and len(data) == 1:
        data = data['sweep']
    if not isinstance(data, Mapping):
        raise SweepError('a sweep must be a mapping with mission and grid')
    for key in data:
        if key not in SWEEP_KEYS:
            close = difflib.get_close_matches(str(key), SWEEP_KEYS, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ''
            raise SweepError(f'unknown key {key!r}{hint} (a sweep has '
                             f'{", ".join(SWEEP_KEYS)})')
    for key in ('mission', 'grid'):
        if key not in data:
            raise SweepError(f'no {key}')
    name = data.get('name', os.path.splitext(os.path.basename(source))[0])
    if not (isinstance(name, str) and re.fullmatch(r'[\w.-]+', name) and name.strip('.')):
        raise SweepError(f'name must be a file name (letters, digits, _ . -), got {name!r}')
    mission = _mission(data['mission'], folder)
    grid = parse_grid(data['grid'])
    base = {key: coerce(value, resolve(key)[1], f'base {key}')
            for key, value in flatten(data.get('base'), 'base').items()}
    return Sweep(name, mission, base, grid, choose_axes(grid, data.get('axes')))


def load_sweep(path: str) -> Sweep:
    """Read a sweep file (``SweepError`` naming the file for an invalid one)."""
    try:
        data = mission_file.load_yaml(path)
    except OSError as error:
        raise SweepError(f'cannot read {path}: {error.strerror or error}') from None
    except ValueError as error:
        raise SweepError(str(error)) from None
    return sweep_from_mapping(data, path, os.path.dirname(os.path.abspath(path)))


# ---------------------------------------------------------------------------------------
# running


def local_cluster_options(workers: Optional[int] = None) -> Dict[str, Any]:
    """
    Return the ``dask.distributed.LocalCluster`` keywords of ``--executor dask``.

    ``workers`` processes (default one per CPU) of one thread each (a mission is pure
    Python: threads would share the GIL). Loopback only: the scheduler, the nannies and
    the workers listen on 127.0.0.1 (``host``). No dashboard; the scheduler's small HTTP
    server (health, metrics), which it starts even then, gets an ephemeral loopback port
    instead of the fixed 8787. A worker that cannot reach the scheduler within
    :data:`DASK_TIMEOUT` s gives up (a bounded start).
    """
    return {'n_workers': workers or os.cpu_count() or 1, 'threads_per_worker': 1,
            'processes': True, 'host': LOOPBACK, 'dashboard_address': None,
            'worker_dashboard_address': None,
            'scheduler_kwargs': {'dashboard_address': f'{LOOPBACK}:0'},
            'death_timeout': DASK_TIMEOUT, 'silence_logs': logging.ERROR}


@contextlib.contextmanager
def dask_executor(workers: Optional[int] = None,
                  scheduler: Optional[str] = None) -> Iterator[Executor]:
    """
    Yield the ``concurrent.futures`` executor of a Dask client; close what it opened.

    On the cluster at ``scheduler`` (e.g. ``tcp://127.0.0.1:8786``; its workers need
    quatlos_ros installed), else on a :func:`local_cluster_options` ``LocalCluster``.
    """
    try:
        import distributed
    except ImportError:
        raise SweepError('--executor dask needs dask.distributed: '
                         'pip install "quatlos_ros[sweep]"') from None
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = distributed.LocalCluster(**local_cluster_options(workers))
            stack.callback(cluster.close, timeout=DASK_TIMEOUT)
        client = distributed.Client(scheduler or cluster, timeout=DASK_TIMEOUT)
        stack.callback(client.close, timeout=DASK_TIMEOUT)
        yield client.get_executor()


def check_executor(kind: str, workers: Optional[int] = None,
                   scheduler: Optional[str] = None) -> None:
    """Raise ``SweepError`` unless ``kind``, ``workers`` and ``scheduler`` go together."""
    if kind not in EXECUTORS:
        raise SweepError(f'executor must be one of {", ".join(EXECUTORS)}, got {kind!r}')
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise SweepError(f'workers must be a whole number >= 1, got {workers!r}')
    if scheduler is not None and kind != 'dask':
        raise SweepError('a scheduler address needs the dask executor')
    if workers is not None and (kind == 'serial' or scheduler is not None):
        raise SweepError('workers apply to the processes executor and to a local Dask '
                         'cluster only')


@contextlib.contextmanager
def open_executor(kind: str, workers: Optional[int] = None,
                  scheduler: Optional[str] = None) -> Iterator[Optional[Executor]]:
    """Yield the executor of ``kind`` (None for ``serial``); ``SweepError`` for bad options."""
    check_executor(kind, workers, scheduler)
    if kind == 'serial':
        yield None
    elif kind == 'processes':
        with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
            yield pool
    else:
        with dask_executor(workers, scheduler) as executor:
            yield executor


class _Notifying(Executor):
    """An executor that submits to ``inner`` and calls ``on_done()`` as each task ends."""

    def __init__(self, inner: Executor, on_done: Callable[[], None]) -> None:
        self._inner = inner
        self._on_done = on_done

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Submit to the inner executor; ``on_done`` runs when the task has ended."""
        future = self._inner.submit(fn, *args, **kwargs)
        future.add_done_callback(lambda f: f.cancelled() or self._on_done())
        return future


def fly(specs: Sequence[MissionSpec], executor: Optional[Executor] = None,
        on_done: Optional[Callable[[], None]] = None) -> List[MissionResult]:
    """
    Fly ``specs`` with :func:`run_missions`, in this process or on ``executor``.

    ``on_done()`` is called once per finished mission (the progress bar), from the
    thread that saw it finish.
    """
    if executor is None:
        results = []
        for spec in specs:
            results.extend(run_missions([spec]))
            if on_done is not None:
                on_done()
        return results
    if on_done is not None:
        executor = _Notifying(executor, on_done)
    return run_missions(specs, executor=executor)


# the table, the best setting, the heat maps


@dataclass(frozen=True)
class SweepRow:
    """One run of the sweep: its grid point and its figures (:data:`FIGURES`)."""

    index: int
    coords: Tuple[int, ...]
    settings: Dict[str, Any]
    figures: Dict[str, Any]


def figures(result: MissionResult) -> Dict[str, Any]:
    """
    Return the :data:`FIGURES` of one run (m, s; NaN for errors with no samples).

    Errors count from convergence (:meth:`MissionResult.track_error_metrics`); the track
    error is the distance to the path line, ``sqrt(y_e² + z_e²)``.
    """
    summary = result.summary()
    track = np.asarray(result.track_error)[result.converged]
    rms = float(np.sqrt(np.mean(track * track))) if track.size else math.nan
    worst = float(track.max()) if track.size else math.nan
    values = dict(summary, rms_track_error=rms, max_track_error=worst)
    return {key: values[key] for key, _ in FIGURES}


def make_rows(points: Sequence[SweepPoint],
              results: Sequence[MissionResult]) -> List[SweepRow]:
    """Return one :class:`SweepRow` per grid point and its result."""
    return [SweepRow(p.index, p.coords, p.settings, figures(r))
            for p, r in zip(points, results)]


def _lowest(value: Any) -> float:
    return math.inf if value is None or not math.isfinite(value) else float(value)


def best_key(row: SweepRow) -> Tuple:
    """Return the sort key of :data:`CRITERION` (lower is better)."""
    f = row.figures
    return (not f['completed'], _lowest(f['rms_track_error']), _lowest(f['max_track_error']),
            _lowest(f['time_to_complete']), row.index)


def best_row(rows: Sequence[SweepRow]) -> SweepRow:
    """Return the best row by :data:`CRITERION`; ``ValueError`` for no rows."""
    if not rows:
        raise ValueError('no runs to rank')
    return min(rows, key=best_key)


def _cell(value: Any, digits: Optional[int]) -> str:
    """Return a figure for a table: ``digits`` decimals, yes / no (None: in full, true)."""
    if isinstance(value, bool):
        if digits is None:
            return format_value(value)
        return 'yes' if value else 'no'
    if value is None:
        return ''
    if isinstance(value, float):        # nan, inf and -inf read the same either way
        return repr(value) if digits is None else f'{value:.{digits}f}'
    return str(value)


def write_csv(rows: Sequence[SweepRow], names: Sequence[str], path: str) -> str:
    """Write the table as CSV (index, the settings, :data:`FIGURES`; full precision)."""
    with open(path, 'w', newline='', encoding='utf-8') as f:
        out = csv.writer(f)
        out.writerow(['index', *names, *(key for key, _ in FIGURES)])
        for row in rows:
            out.writerow([row.index, *(format_value(row.settings[n]) for n in names),
                          *(_cell(row.figures[key], None) for key, _ in FIGURES)])
    return path


def markdown_table(rows: Sequence[SweepRow], names: Sequence[str],
                   best: Optional[SweepRow] = None, digits: int = 3) -> str:
    """Return the table in Markdown, the best row's index in bold."""
    header = ['#', *names, *(label for _, label in FIGURES)]
    lines = ['| ' + ' | '.join(header) + ' |',
             '|' + '|'.join(['---:'] + [':---'] * len(names) + ['---:'] * len(FIGURES)) + '|']
    for row in rows:
        index = f'**{row.index}**' if best is not None and row.index == best.index else \
            str(row.index)
        cells = [index, *(format_value(row.settings[n]) for n in names),
                 *(_cell(row.figures[key], digits) for key, _ in FIGURES)]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def describe_best(row: SweepRow) -> str:
    """Return one line: the setting and its headline figures."""
    f = row.figures
    outcome = (f'completed at {f["time_to_complete"]:.1f} s' if f['completed']
               else 'not completed')
    return (f'#{row.index} {describe_settings(row.settings)}: {outcome}, RMS track error '
            f'{_cell(f["rms_track_error"], 3)} m, max {_cell(f["max_track_error"], 3)} m')


@dataclass(frozen=True)
class HeatMap:
    """
    One figure over two grid axes: ``values[j, i]`` at ``y_labels[j]``, ``x_labels[i]``.

    A cell holds the best run (:func:`best_key`) among those with that pair of values
    (with more than two grid axes: the best over the others); ``completed[j, i]`` says
    whether that run completed, ``best`` is the cell of the best run overall.
    """

    title: str
    x_name: str
    y_name: str
    x_labels: Tuple[str, ...]
    y_labels: Tuple[str, ...]
    values: np.ndarray
    completed: np.ndarray
    best: Tuple[int, int]
    note: str = ''


def heatmap(rows: Sequence[SweepRow], grid: Grid, axes: Sequence[str], key: str,
            title: str) -> HeatMap:
    """Return the :class:`HeatMap` of figure ``key`` over ``axes`` (one or two grid axes)."""
    positions = [grid.names.index(a) for a in axes]
    x = positions[0]
    y = positions[1] if len(positions) > 1 else None
    nx = len(grid.values[x])
    ny = len(grid.values[y]) if y is not None else 1
    chosen: Dict[Tuple[int, int], SweepRow] = {}
    for row in rows:
        cell = (row.coords[y] if y is not None else 0, row.coords[x])
        if cell not in chosen or best_key(row) < best_key(chosen[cell]):
            chosen[cell] = row
    values = np.full((ny, nx), math.nan)
    completed = np.zeros((ny, nx), dtype=bool)
    for (j, i), row in chosen.items():
        values[j, i] = row.figures[key]
        completed[j, i] = bool(row.figures['completed'])
    overall = best_row(rows)
    best = (overall.coords[y] if y is not None else 0, overall.coords[x])
    others = [n for n in grid.names if n not in axes]
    return HeatMap(
        title=title, x_name=axes[0], y_name=axes[1] if y is not None else '',
        x_labels=tuple(format_value(v) for v in grid.values[x]),
        y_labels=tuple(format_value(v) for v in grid.values[y]) if y is not None else ('',),
        values=values, completed=completed, best=best,
        note=f'best over {", ".join(others)}' if others else '')


# ---------------------------------------------------------------------------------------
# the command


def write_outputs(sweep: Sweep, rows: Sequence[SweepRow], out: str) -> List[str]:
    """Write ``<name>.csv``, ``<name>.md`` and (with matplotlib) ``<name>.png`` to ``out``."""
    os.makedirs(out, exist_ok=True)
    stem = os.path.join(out, sweep.name)
    names = sweep.grid.names
    best = best_row(rows)
    written = [write_csv(rows, names, stem + '.csv')]
    mission = sweep.mission
    source = f' ({mission["file"]})' if 'file' in mission else ''
    base = describe_settings(sweep.base) or 'none (the defaults)'
    text = (f'# Sweep {sweep.name}\n\n'
            f'Mission {mission["name"]}{source}: {len(mission["waypoints"])} waypoints. '
            f'{len(rows)} runs over {" x ".join(names)}. Base settings: {base}.\n\n'
            f'Best ({CRITERION}): {describe_best(best)}.\n\n'
            'Errors count from convergence (the first sample with sqrt(y_e^2 + z_e^2) '
            "below the run's convergence threshold); track = sqrt(y_e^2 + z_e^2).\n\n"
            + markdown_table(rows, names, best))
    with open(stem + '.md', 'w', encoding='utf-8') as f:
        f.write(text)
    written.append(stem + '.md')
    try:
        from quatlos_ros.sim.plotting import plot_heatmaps
        maps = [heatmap(rows, sweep.grid, sweep.axes, key, title) for key, title in HEATMAPS]
        written.append(plot_heatmaps(maps, stem + '.png', title=f'Sweep {sweep.name}'))
    except ImportError as error:
        print(f'sweep: no heat map: {error}', file=sys.stderr)
    return written


#: The command line's texts: read by a user, never acted on. At module level, so mutation
#: testing (which mutates function bodies) leaves them alone and mutates the options.
_HELP = {
    'description': 'Fly a mission over a grid of settings (a sweep YAML); write a CSV / '
                   'Markdown table and a heat map of the track errors, print the best.',
    'file': 'sweep YAML (e.g. config/sweep_lookahead.yaml)',
    'executor': 'where the missions fly (default: serial)',
    'workers': 'processes of the processes executor or of a local Dask cluster (default: '
               'one per CPU)',
    'scheduler': 'address of a running Dask scheduler, e.g. tcp://127.0.0.1:8786 (with '
                 '--executor dask)',
    'out': 'output folder (default: out)',
    'axes': 'heat-map axes, one or two grid settings separated by a comma (default: the '
            "file's axes, else the first two grid settings)",
    'progress': 'progress bar on stderr (default: when stderr is a terminal)',
}


def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(prog='sweep', description=_HELP['description'])
    parser.add_argument('file', help=_HELP['file'])
    parser.add_argument('--executor', choices=EXECUTORS, default='serial',
                        help=_HELP['executor'])
    parser.add_argument('--workers', type=int, default=None, help=_HELP['workers'])
    parser.add_argument('--scheduler', default=None, help=_HELP['scheduler'])
    parser.add_argument('--out', default='out', help=_HELP['out'])
    parser.add_argument('--axes', default=None, help=_HELP['axes'])
    parser.add_argument('--progress', action=argparse.BooleanOptionalAction, default=None,
                        help=_HELP['progress'])
    return parser.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run a sweep; return 0 when it ran, 1 when a mission failed, 2 for invalid input."""
    args = parse_args(argv)             # None: argparse reads sys.argv[1:]
    try:
        sweep = load_sweep(args.file)
        if args.axes is not None:
            sweep = replace(sweep, axes=choose_axes(
                sweep.grid, [a.strip() for a in args.axes.split(',')]))
        points = sweep.points()
        check_executor(args.executor, args.workers, args.scheduler)
    except SweepError as error:
        print(f'sweep: {error}', file=sys.stderr)
        return 2
    print(f'sweep {sweep.name}: {len(points)} missions over {" x ".join(sweep.grid.names)}'
          f', executor {args.executor}', file=sys.stderr)
    try:
        with open_executor(args.executor, args.workers, args.scheduler) as executor, \
                ProgressBar(len(points), sys.stderr, enabled=args.progress) as bar:
            results = fly([p.spec for p in points], executor, bar.advance)
    except SweepError as error:         # no dask
        print(f'sweep: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('sweep: interrupted', file=sys.stderr)
        return 130
    except Exception as error:  # noqa: B902 - a mission's own error: report, exit 1
        print(f'sweep: a mission failed: {error!r}', file=sys.stderr)
        return 1
    rows = make_rows(points, results)
    for path in write_outputs(sweep, rows, args.out):
        print(f'wrote {path}')
    print(f'best ({CRITERION}): {describe_best(best_row(rows))}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
