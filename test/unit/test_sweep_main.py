"""
The ``sweep`` command in process: its options, its files, its exit codes and messages.

A tiny sweep (a 15 m line flown with two lookaheads) in ``tmp_path``; the process-pool
and Dask runs of the console script are in ``test/system``.
"""

from concurrent.futures import Executor
import contextlib
import csv
import os
import subprocess
import sys

import numpy as np
import pytest
import quatlos_ros
from quatlos_ros.sim import plotting
from quatlos_ros.sim import sweep
from quatlos_ros.sim.grid import SweepError
from quatlos_ros.sim.sweep import SweepRow

MISSION = 'mission:\n  name: line\n  waypoints: [[0, 0, 0], [15, 0, 0]]\n  max_sim_time: 20\n'
SWEEP = ('sweep:\n  name: tiny\n  mission: mission_line.yaml\n'
         '  base: {run.surge_speed: 1.5}\n'
         '  grid:\n    guidance.lookahead_horizontal: [4.0, 8.0]\n'
         '    run.stop_on_complete: [true]\n')
NAMES = ('guidance.lookahead_horizontal', 'run.stop_on_complete')
MD = '.md'
REPORT = 'tiny' + MD                    # the Markdown report of the sweep named tiny
BANNER = ('sweep tiny: 2 missions over guidance.lookahead_horizontal x run.stop_on_complete, '
          'executor {}\n')


@pytest.fixture(autouse=True)
def _in_tmp_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)         # whatever is written by a relative path lands here


@pytest.fixture
def sweep_file(tmp_path):
    pytest.importorskip('yaml')
    (tmp_path / 'mission_line.yaml').write_text(MISSION, encoding='utf-8')
    path = tmp_path / 'tiny.yaml'
    path.write_text(SWEEP, encoding='utf-8')
    return path


class Counting(Executor):
    """Submit to ``inner``, counting the submissions in ``submitted``."""

    def __init__(self, inner, submitted):
        self._inner, self._submitted = inner, submitted

    def submit(self, fn, /, *args, **kwargs):
        self._submitted.append(fn)
        return self._inner.submit(fn, *args, **kwargs)


@pytest.fixture
def executors(monkeypatch):
    """Record every open_executor call (then open the real one) and every submission."""
    opened, submitted = [], []
    real = sweep.open_executor

    @contextlib.contextmanager
    def recording(kind, workers=None, scheduler=None):
        opened.append((kind, workers, scheduler))
        with real(kind, workers, scheduler) as executor:
            yield None if executor is None else Counting(executor, submitted)

    monkeypatch.setattr(sweep, 'open_executor', recording)
    return opened, submitted


# ---------------------------------------------------------------------------------------
# the command line


def test_the_options_default_to_a_serial_sweep_into_out_without_a_forced_bar():
    args = sweep.parse_args(['s.yaml'])
    assert vars(args) == {'file': 's.yaml', 'executor': 'serial', 'workers': None,
                          'scheduler': None, 'out': 'out', 'axes': None, 'progress': None}


def test_every_option_is_read():
    args = sweep.parse_args(['s.yaml', '--executor', 'dask', '--workers', '3', '--scheduler',
                             'tcp://127.0.0.1:8786', '--out', 'o', '--axes', 'a,b',
                             '--progress'])
    assert vars(args) == {'file': 's.yaml', 'executor': 'dask', 'workers': 3,
                          'scheduler': 'tcp://127.0.0.1:8786', 'out': 'o', 'axes': 'a,b',
                          'progress': True}
    assert sweep.parse_args(['s.yaml', '--no-progress']).progress is False
    assert sweep.parse_args(['s.yaml', '--executor', 'processes']).executor == 'processes'


@pytest.mark.parametrize('argv, needle', [
    ([], 'the following arguments are required: file'),
    (['s.yaml', '--executor', 'cluster'], "invalid choice: 'cluster'"),
    (['s.yaml', '--workers', 'two'], "invalid int value: 'two'"),
    (['s.yaml', '--progress=yes'], 'ignored explicit argument'),
    (['s.yaml', 't.yaml'], 'unrecognized arguments: t.yaml'),
])
def test_an_invalid_command_line_exits_2_with_the_usage_of_sweep(capsys, argv, needle):
    with pytest.raises(SystemExit) as exit_:
        sweep.parse_args(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith('usage: sweep [-h] [--executor {serial,processes,dask}] '
                          '[--workers WORKERS]')
    assert needle in err


# ---------------------------------------------------------------------------------------
# reading the sweep file


def test_a_sweep_file_is_read_with_its_mission_next_to_it(sweep_file, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path.parent)
    s = sweep.load_sweep(str(sweep_file))
    assert (s.name, s.grid.names, s.axes) == ('tiny', NAMES, NAMES)
    assert s.mission['file'] == str(tmp_path / 'mission_line.yaml')
    assert s.base == {'run.surge_speed': 1.5}
    rel = os.path.join(tmp_path.name, 'tiny.yaml')
    (tmp_path / 'tiny.yaml').write_text(SWEEP.replace('  name: tiny\n', ''))
    assert sweep.load_sweep(rel).name == 'tiny'             # named after the file


def test_an_unreadable_sweep_file_is_refused_with_the_reason(tmp_path):
    pytest.importorskip('yaml')
    path = tmp_path / 'none.yaml'
    with pytest.raises(SweepError) as error:
        sweep.load_sweep(str(path))
    assert str(error.value) == f'cannot read {path}: No such file or directory'


def test_a_sweep_file_that_is_not_yaml_or_not_valid_is_refused_naming_it(tmp_path):
    pytest.importorskip('yaml')
    path = tmp_path / 'bad.yaml'
    path.write_text('sweep: [unclosed\n')
    with pytest.raises(SweepError) as error:
        sweep.load_sweep(str(path))
    assert str(error.value).startswith(f'{path}: not valid YAML: ')
    path.write_text('sweep: {grid: {run.surge_speed: [1.0]}}\n')
    with pytest.raises(SweepError) as error:
        sweep.load_sweep(str(path))
    assert str(error.value) == f'{path}: no mission'


# ---------------------------------------------------------------------------------------
# the files written


def _rows():
    rows = []
    for k, (d, flag) in enumerate([(4.0, True), (8.0, True)]):
        figures = {key: 0.1 * (k + 1) + 0.01 * i for i, (key, _) in enumerate(sweep.FIGURES)}
        figures.update(completed=True, rms_track_error=0.5 - 0.2 * k)
        rows.append(SweepRow(k, (k, 0), {NAMES[0]: d, NAMES[1]: flag}, figures))
    return rows


def _sweep(mission):
    return sweep.sweep_from_mapping({'name': 'tiny', 'mission': mission,
                                     'grid': {NAMES[0]: [4.0, 8.0], NAMES[1]: [True]}},
                                    'tiny.yaml')


def test_the_report_states_the_mission_the_grid_the_base_and_the_best(tmp_path, monkeypatch,
                                                                      capsys):
    monkeypatch.setitem(sys.modules, 'quatlos_ros.sim.plotting', None)   # no heat map
    s = _sweep({'name': 'line', 'waypoints': [[0, 0, 0], [15, 0, 0], [15, 5, 0]]})
    rows = _rows()
    out = tmp_path / 'a' / 'b'
    assert sweep.write_outputs(s, rows, str(out)) == [str(out / 'tiny.csv'),
                                                      str(out / REPORT)]
    assert sweep.write_outputs(s, rows, str(out))[1] == str(out / REPORT)   # again
    assert capsys.readouterr().err.startswith('sweep: no heat map: ')
    text = (out / REPORT).read_text(encoding='utf-8')
    assert text == (
        '# Sweep tiny\n\n'
        'Mission line: 3 waypoints. 2 runs over guidance.lookahead_horizontal x '
        'run.stop_on_complete. Base settings: none (the defaults).\n\n'
        f'Best ({sweep.CRITERION}): {sweep.describe_best(rows[1])}.\n\n'
        'Errors count from convergence (the first sample with sqrt(y_e^2 + z_e^2) below '
        "the run's convergence threshold); track = sqrt(y_e^2 + z_e^2).\n\n"
        + sweep.markdown_table(rows, NAMES, rows[1]))
    with open(out / 'tiny.csv', newline='', encoding='utf-8') as f:
        table = list(csv.reader(f))
    assert table[0] == ['index', *NAMES, *(key for key, _ in sweep.FIGURES)]
    assert [line[:3] for line in table[1:]] == [['0', '4', 'true'], ['1', '8', 'true']]


def test_the_report_names_the_mission_file_and_the_base_settings(tmp_path, monkeypatch):
    pytest.importorskip('yaml')
    monkeypatch.setitem(sys.modules, 'quatlos_ros.sim.plotting', None)
    (tmp_path / 'mission_line.yaml').write_text(MISSION)
    s = sweep.sweep_from_mapping({'name': 'tiny', 'mission': 'mission_line.yaml',
                                  'base': {'run.surge_speed': 1.5, 'guidance.law': 'ilos'},
                                  'grid': {NAMES[0]: [4.0, 8.0], NAMES[1]: [True]}},
                                 'tiny.yaml', str(tmp_path))
    sweep.write_outputs(s, _rows(), str(tmp_path))
    lines = (tmp_path / REPORT).read_text().splitlines()
    assert lines[2] == (f"Mission line ({tmp_path / 'mission_line.yaml'}): 2 waypoints. 2 runs "
                        'over guidance.lookahead_horizontal x run.stop_on_complete. Base '
                        'settings: run.surge_speed=1.5, guidance.law=ilos.')


def test_the_heat_maps_are_drawn_from_the_rows_over_the_sweeps_axes(tmp_path, monkeypatch):
    pytest.importorskip('matplotlib')
    drawn = []
    real = plotting.plot_heatmaps

    def recording(maps, path, **options):
        drawn.append((maps, path, options))
        return real(maps, path, **options)

    monkeypatch.setattr(plotting, 'plot_heatmaps', recording)
    s = sweep.sweep_from_mapping({'name': 'tiny', 'mission': {'waypoints': [[0, 0, 0],
                                                                            [9, 0, 0]]},
                                  'grid': {NAMES[0]: [4.0, 8.0], NAMES[1]: [True]},
                                  'axes': [NAMES[1], NAMES[0]]}, 'tiny.yaml')
    rows = _rows()
    written = sweep.write_outputs(s, rows, str(tmp_path))
    assert written[2] == str(tmp_path / 'tiny.png') and os.path.getsize(written[2]) > 1000
    [(maps, path, options)] = drawn
    assert (path, options) == (str(tmp_path / 'tiny.png'), {'title': 'Sweep tiny'})
    assert len(maps) == len(sweep.HEATMAPS)
    for m, (key, title) in zip(maps, sweep.HEATMAPS):
        expected = sweep.heatmap(rows, s.grid, (NAMES[1], NAMES[0]), key, title)
        assert (m.title, m.x_name, m.y_name, m.best) == (title, NAMES[1], NAMES[0],
                                                         expected.best)
        np.testing.assert_array_equal(m.values, expected.values)
        assert m.values[1, 0] == rows[1].figures[key]


#: Read a mission file and write a sweep's outputs to ``folder``, all with non-ASCII text.
WRITE_FERRY = (
    'from quatlos_ros.sim import mission_file, sweep\n'
    "m = mission_file.load_mission('mission_ferry.yaml')\n"
    "s = sweep.sweep_from_mapping({'name': 'ferry', 'mission': m['file'],\n"
    "                              'grid': {'vehicle.params.name': ['Rémus']}}, 'x.yaml')\n"
    'f = dict.fromkeys((k for k, _ in sweep.FIGURES), 1.0)\n'
    "f['completed'] = True\n"
    "row = sweep.SweepRow(0, (0,), {'vehicle.params.name': 'Rémus'}, f)\n"
    'sweep.write_outputs(s, [row], folder)\n')


def test_the_files_read_and_written_are_utf_8_whatever_the_locale(tmp_path, monkeypatch):
    pytest.importorskip('yaml')
    monkeypatch.setitem(sys.modules, 'quatlos_ros.sim.plotting', None)   # no heat map
    (tmp_path / 'mission_ferry.yaml').write_bytes(
        'name: Überfahrt\nwaypoints: [[0, 0, 0], [9, 0, 0]]\n'.encode('utf-8'))
    exec(WRITE_FERRY, {'folder': str(tmp_path / 'here')})          # this process's locale
    script = tmp_path / 'write.py'          # Python source is UTF-8 whatever the locale
    script.write_bytes(('import locale, sys\n'
                        "sys.modules['quatlos_ros.sim.plotting'] = None\n"
                        'print(locale.getencoding())\n'
                        "folder = 'ascii'\n" + WRITE_FERRY).encode('utf-8'))
    env = dict(os.environ, LC_ALL='C', LANG='C', PYTHONUTF8='0', PYTHONCOERCECLOCALE='0',
               PYTHONPATH=os.path.dirname(os.path.dirname(quatlos_ros.__file__)))
    proc = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                          timeout=60, cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr.decode('utf-8', 'replace')[-2000:]
    for folder in ('here', 'ascii'):
        assert 'Überfahrt' in (tmp_path / folder / ('ferry' + MD)).read_bytes().decode('utf-8')
        assert 'Rémus' in (tmp_path / folder / 'ferry.csv').read_bytes().decode('utf-8')
    if proc.stdout.decode().strip().lower().replace('-', '') == 'utf8':
        pytest.skip('the C locale is UTF-8 here: the ASCII run proved nothing')


# ---------------------------------------------------------------------------------------
# the whole command


def test_a_tiny_sweep_writes_its_files_and_prints_the_best(sweep_file, tmp_path, capsys,
                                                           executors):
    out = tmp_path / 'out'
    assert sweep.main([str(sweep_file), '--out', str(out), '--progress']) == 0
    captured = capsys.readouterr()
    with open(out / 'tiny.csv', newline='', encoding='utf-8') as f:
        table = list(csv.DictReader(f))
    assert [line[NAMES[0]] for line in table] == ['4', '8']
    assert all(line['completed'] == 'true' for line in table)
    best = min(range(2), key=lambda k: float(table[k]['rms_track_error']))
    printed = captured.out.splitlines()
    written = [str(out / 'tiny.csv'), str(out / REPORT)]
    if os.path.exists(out / 'tiny.png'):
        written.append(str(out / 'tiny.png'))
    assert printed[:-1] == [f'wrote {path}' for path in written]
    assert printed[-1].startswith(f'best ({sweep.CRITERION}): #{best} '
                                  f'guidance.lookahead_horizontal={table[best][NAMES[0]]}, '
                                  'run.stop_on_complete=true: completed at ')
    assert printed[-1][len('best (') + len(sweep.CRITERION) + 3:] in (
        out / REPORT).read_text()
    frames = captured.err.split('\r')
    assert frames[0] == BANNER.format('serial')
    assert [f.split()[1] for f in frames[1:]] == ['0/2', '2/2']
    assert frames[-1].endswith('\n') and 'sweep: no heat map' not in captured.err
    assert executors == (([('serial', None, None)]), [])


def test_the_command_line_is_sys_argv_by_default(sweep_file, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, 'argv', ['sweep', str(sweep_file), '--out', str(tmp_path / 'o'),
                                      '--no-progress'])
    assert sweep.main() == 0
    assert os.path.isfile(tmp_path / 'o' / 'tiny.csv')
    assert capsys.readouterr().err == BANNER.format('serial')


def test_the_missions_fly_on_the_executor_asked_for(sweep_file, tmp_path, capsys, executors):
    argv = [str(sweep_file), '--out', str(tmp_path), '--executor', 'processes', '--workers',
            '1', '--no-progress']
    assert sweep.main(argv) == 0
    opened, submitted = executors
    assert opened == [('processes', 1, None)]
    assert len(submitted) == 2
    assert capsys.readouterr().err == BANNER.format('processes')


def test_the_axes_option_replaces_the_files_axes(sweep_file, tmp_path, monkeypatch):
    seen = []
    real = sweep.write_outputs
    monkeypatch.setattr(sweep, 'write_outputs', lambda s, rows, out: seen.append(s.axes)
                        or real(s, rows, out))
    argv = [str(sweep_file), '--out', str(tmp_path), '--axes',
            ' run.stop_on_complete , guidance.lookahead_horizontal']
    assert sweep.main(argv) == 0
    assert sweep.main(argv[:3]) == 0
    assert seen == [(NAMES[1], NAMES[0]), NAMES]


@pytest.mark.parametrize('options, message', [
    (['--axes', 'run.surge_speed'], "axes: 'run.surge_speed' is not a grid setting (the grid "
                                    'has guidance.lookahead_horizontal, run.stop_on_complete)'),
    (['--axes', 'run.stop_on_complete;guidance.lookahead_horizontal'],
     "axes: 'run.stop_on_complete;guidance.lookahead_horizontal' is not a grid setting"),
    (['--workers', '2'], 'workers apply to the processes executor and to a local Dask '
                         'cluster only'),
    (['--executor', 'processes', '--workers', '0'], 'workers must be a whole number >= 1, '
                                                    'got 0'),
    (['--executor', 'processes', '--scheduler', 'tcp://127.0.0.1:1'],
     'a scheduler address needs the dask executor'),
])
def test_invalid_options_exit_2_before_any_mission_flies(sweep_file, tmp_path, capsys,
                                                         executors, options, message):
    assert sweep.main([str(sweep_file), '--out', str(tmp_path / 'o')] + options) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(f'sweep: {message}')
    assert captured.err.count('\n') == 1 and captured.out == ''
    assert executors == ([], []) and not os.path.exists(tmp_path / 'o')


def test_an_invalid_sweep_file_exits_2_naming_it(tmp_path, capsys):
    pytest.importorskip('yaml')
    path = tmp_path / 'bad.yaml'
    path.write_text('sweep: {mission: {waypoints: [[0, 0, 0], [9, 0, 0]]}}\n')
    assert sweep.main([str(path)]) == 2
    captured = capsys.readouterr()
    assert (captured.out, captured.err) == ('', f'sweep: {path}: no grid\n')


def test_without_dask_the_dask_executor_exits_2_saying_what_to_install(sweep_file, tmp_path,
                                                                       monkeypatch, capsys,
                                                                       executors):
    monkeypatch.setitem(sys.modules, 'distributed', None)
    argv = [str(sweep_file), '--out', str(tmp_path / 'o'), '--executor', 'dask',
            '--scheduler', 'tcp://127.0.0.1:1']
    assert sweep.main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err == (BANNER.format('dask') + 'sweep: --executor dask needs '
                            'dask.distributed: pip install "quatlos_ros[sweep]"\n')
    assert captured.out == '' and executors[0] == [('dask', None, 'tcp://127.0.0.1:1')]


@pytest.mark.parametrize('error, code, message', [
    (RuntimeError('boom'), 1, "sweep: a mission failed: RuntimeError('boom')\n"),
    (KeyboardInterrupt(), 130, 'sweep: interrupted\n'),
])
def test_a_mission_that_fails_or_an_interrupt_exits_with_its_code(sweep_file, tmp_path,
                                                                  monkeypatch, capsys, error,
                                                                  code, message):
    def fail(specs, executor=None):
        raise error

    monkeypatch.setattr(sweep, 'run_missions', fail)
    assert sweep.main([str(sweep_file), '--out', str(tmp_path / 'o'), '--no-progress']) == code
    captured = capsys.readouterr()
    assert (captured.out, captured.err) == ('', BANNER.format('serial') + message)
    assert not os.path.exists(tmp_path / 'o')


def test_the_help_describes_the_command_and_every_option(capsys):
    """``sweep --help`` prints the description and each option's text (a user reads them)."""
    with pytest.raises(SystemExit) as done:
        sweep.parse_args(['--help'])
    assert done.value.code == 0
    printed = ' '.join(capsys.readouterr().out.split())      # argparse re-wraps the lines
    for name, text in sweep._HELP.items():
        assert ' '.join(text.split()) in printed, name
    for option in ('--executor', '--workers', '--scheduler', '--out', '--axes',
                   '--progress', '--no-progress'):
        assert option in printed
