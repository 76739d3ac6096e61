"""Tests of a sweep's figures, table, best setting, heat maps, progress bar and runner."""

from concurrent.futures import ThreadPoolExecutor
import csv
import io
import math
import random
import threading

from hypothesis import given, strategies as st
import numpy as np
import pytest

from quatlos_ros.sim import grid
from quatlos_ros.sim import MissionResult, MissionSpec, run_missions, RunSettings
from quatlos_ros.sim import progress
from quatlos_ros.sim import sweep
from quatlos_ros.sim.sweep import SweepRow

NAN = math.nan


def synthetic(cross, vertical, completed=True, completion_time=1.0):
    """Return a MissionResult with these track errors (m), sampled at 10 Hz."""
    n = len(cross)
    zeros3 = np.zeros((n, 3))
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return MissionResult(
        t=np.arange(n) * 0.1, position=zeros3, attitude=identity, velocity=np.zeros((n, 5)),
        desired_attitude=identity, cross_track_error=np.array(cross, dtype=float),
        vertical_track_error=np.array(vertical, dtype=float),
        along_track_error=np.full(n, 50.0), active_segment=np.zeros(n, dtype=int),
        los_point=zeros3, distance_to_go=np.zeros(n), tau=zeros3,
        waypoints=np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]), completed=completed,
        completion_time=completion_time if completed else None, duration=(n - 1) * 0.1,
        wall_time=0.01, pitch_limit_count=0)


def row(index, completed=True, rms=1.0, worst=2.0, time=100.0, coords=(0,), **settings):
    figures = {key: NAN for key, _ in sweep.FIGURES}
    figures.update(completed=completed, rms_track_error=rms, max_track_error=worst,
                   time_to_complete=time if completed else None)
    return SweepRow(index, coords, settings or {'run.surge_speed': float(index)}, figures)


# ---------------------------------------------------------------------------------------
# figures of one run


def test_the_track_error_figures_are_the_distance_to_the_line_after_convergence():
    # converged from the second sample (|(0.6, 0.8)| = 1.0 is not below 1 m; 0.3, 0.4 is)
    r = synthetic([3.0, 0.6, 0.3, -0.6, 0.0], [0.0, 0.8, 0.4, 0.8, -0.5])
    f = sweep.figures(r)
    track = np.hypot([0.6, 0.3, -0.6, 0.0], [0.8, 0.4, 0.8, -0.5])[1:]
    assert r.convergence_time == pytest.approx(0.2)
    assert f['rms_track_error'] == pytest.approx(np.sqrt(np.mean(track ** 2)))
    assert f['max_track_error'] == pytest.approx(1.0)
    # the total and its parts over the same samples: rms^2 adds up
    assert f['rms_track_error'] ** 2 == pytest.approx(
        f['rms_cross_track_error'] ** 2 + f['rms_vertical_track_error'] ** 2)
    assert f['max_cross_track_error'] == pytest.approx(0.6)
    assert f['max_vertical_track_error'] == pytest.approx(0.8)
    assert (f['completed'], f['time_to_complete']) == (True, 1.0)
    assert [key for key, _ in sweep.FIGURES] == list(f)


def test_a_run_that_never_converged_has_nan_errors_and_ranks_last():
    f = sweep.figures(synthetic([5.0, 4.0, 3.0], [0.0, 0.0, 0.0], completed=False))
    assert math.isnan(f['rms_track_error']) and math.isnan(f['max_track_error'])
    assert f['completed'] is False and f['time_to_complete'] is None


# ---------------------------------------------------------------------------------------
# the best setting


def test_a_completed_run_beats_any_run_that_did_not_complete():
    rows = [row(0, completed=False, rms=0.1, worst=0.2), row(1, rms=3.0, worst=9.0)]
    assert sweep.best_row(rows).index == 1


@pytest.mark.parametrize('rows, best', [
    ([row(0, rms=2.0), row(1, rms=1.0)], 1),                       # lowest RMS
    ([row(0, rms=1.0, worst=3.0), row(1, rms=1.0, worst=2.0)], 1),  # then lowest max
    ([row(0, time=90.0), row(1, time=80.0)], 1),                   # then earliest completion
    ([row(0), row(1)], 0),                                         # then grid order
    ([row(0, rms=NAN, worst=NAN), row(1, rms=5.0)], 1),            # no samples: last
    ([row(0, completed=False, rms=NAN), row(1, completed=False, rms=4.0)], 1),
])
def test_the_best_run_follows_the_documented_criterion(rows, best):
    assert sweep.best_row(rows).index == best
    assert sweep.best_row(rows[::-1]).index == best


@given(st.lists(st.tuples(st.booleans(), st.one_of(st.just(NAN), st.floats(0.0, 10.0)),
                          st.floats(0.0, 10.0)), min_size=1, max_size=12),
       st.randoms(use_true_random=False))
def test_the_best_run_does_not_depend_on_the_order_of_the_rows(specs, rnd):
    rows = [row(i, completed=c, rms=r, worst=w) for i, (c, r, w) in enumerate(specs)]
    best = sweep.best_row(rows)
    shuffled = list(rows)
    rnd.shuffle(shuffled)
    assert sweep.best_row(shuffled) is best
    completed = [r for r in rows if r.figures['completed']]
    if completed:
        assert best.figures['completed']
        finite = [r.figures['rms_track_error'] for r in completed
                  if math.isfinite(r.figures['rms_track_error'])]
        if finite:
            assert best.figures['rms_track_error'] == min(finite)


def test_no_rows_have_no_best():
    with pytest.raises(ValueError, match='no runs to rank'):
        sweep.best_row([])


# ---------------------------------------------------------------------------------------
# the table


@pytest.fixture
def rows():
    settings = [{'guidance.lookahead_horizontal': d, 'vehicle.current_ned': c}
                for d in (4.0, 8.0) for c in ((0.0, 0.2, 0.0), (0.0, 0.4, 0.0))]
    figures = [sweep.figures(synthetic([0.5, 0.1 * k, -0.2], [0.1, 0.0, 0.05 * k],
                                       completed=k != 2, completion_time=50.0 + k))
               for k in range(4)]
    return [SweepRow(k, (k // 2, k % 2), s, f)
            for k, (s, f) in enumerate(zip(settings, figures))]


def test_the_csv_has_one_row_per_setting_with_figures_in_full_precision(tmp_path, rows):
    names = ('guidance.lookahead_horizontal', 'vehicle.current_ned')
    path = sweep.write_csv(rows, names, str(tmp_path / 'table.csv'))
    with open(path, newline='') as f:
        table = list(csv.DictReader(f))
    assert len(table) == 4
    assert list(table[0]) == ['index', *names, *(key for key, _ in sweep.FIGURES)]
    for line, r in zip(table, rows):
        assert int(line['index']) == r.index
        assert line['vehicle.current_ned'] == grid.format_value(r.settings['vehicle.current_ned'])
        assert line['completed'] == ('true' if r.figures['completed'] else 'false')
        for key in ('rms_track_error', 'max_cross_track_error', 'rms_vertical_track_error'):
            assert float(line[key]) == r.figures[key]               # bitwise
    assert table[2]['time_to_complete'] == ''                        # did not complete


def test_the_markdown_table_lines_up_and_bolds_the_best(rows):
    names = ('guidance.lookahead_horizontal', 'vehicle.current_ned')
    best = sweep.best_row(rows)
    lines = sweep.markdown_table(rows, names, best).splitlines()
    assert len(lines) == 2 + len(rows)
    widths = {line.count('|') for line in lines}
    assert widths == {len(names) + len(sweep.FIGURES) + 2}
    assert lines[0].startswith('| # | guidance.lookahead_horizontal | vehicle.current_ned |')
    assert [line for line in lines if line.startswith(f'| **{best.index}** |')]
    assert '| 8 | [0, 0.2, 0] | no |' in lines[2 + 2]


def test_the_best_line_names_the_setting_and_its_figures(rows):
    text = sweep.describe_best(rows[1])
    assert text.startswith('#1 guidance.lookahead_horizontal=4, vehicle.current_ned=[0, '
                           '0.4, 0]: completed at 51.0 s, RMS track error ')
    assert 'not completed' in sweep.describe_best(rows[2])


# ---------------------------------------------------------------------------------------
# heat maps


def test_a_heat_map_over_two_of_three_axes_shows_the_best_over_the_third():
    g = grid.Grid(('a', 'b', 'c'), ((1.0, 2.0), ('x', 'y', 'z'), (True, False)))
    rnd = random.Random(3)
    rows = []
    for index, coords in enumerate(np.ndindex(2, 3, 2)):
        settings = {n: g.values[k][c] for k, (n, c) in enumerate(zip(g.names, coords))}
        rows.append(row(index, completed=rnd.random() < 0.7, rms=rnd.uniform(0.5, 3.0),
                        coords=tuple(coords), **settings))
    m = sweep.heatmap(rows, g, ('b', 'a'), 'rms_track_error', 'RMS')
    assert (m.x_name, m.y_name, m.x_labels, m.y_labels) == ('b', 'a', ('x', 'y', 'z'),
                                                            ('1', '2'))
    assert m.values.shape == m.completed.shape == (2, 3)
    assert m.note == 'best over c'
    for j in range(2):
        for i in range(3):
            cell = [r for r in rows if r.coords[0] == j and r.coords[1] == i]
            chosen = sweep.best_row(cell)
            assert m.values[j, i] == chosen.figures['rms_track_error']
            assert m.completed[j, i] == chosen.figures['completed']
    overall = sweep.best_row(rows)
    assert m.best == (overall.coords[0], overall.coords[1])


def test_a_heat_map_of_one_axis_is_one_row():
    g = grid.Grid(('a',), ((1.0, 2.0, 3.0),))
    rows = [row(i, rms=3.0 - i, coords=(i,)) for i in range(3)]
    m = sweep.heatmap(rows, g, ('a',), 'rms_track_error', 'RMS')
    assert m.values.tolist() == [[3.0, 2.0, 1.0]]
    assert (m.y_labels, m.best, m.note) == (('',), (0, 2), '')


def test_the_heat_map_png_is_drawn(tmp_path, rows):
    pytest.importorskip('matplotlib')
    from matplotlib import image

    from quatlos_ros.sim.plotting import plot_heatmaps

    g = grid.Grid(('guidance.lookahead_horizontal', 'vehicle.current_ned'),
                  ((4.0, 8.0), ((0.0, 0.2, 0.0), (0.0, 0.4, 0.0))))
    maps = [sweep.heatmap(rows, g, g.names, key, title) for key, title in sweep.HEATMAPS]
    path = plot_heatmaps(maps, str(tmp_path / 'maps' / 'sweep.png'), title='test')
    img = image.imread(path)
    assert img.shape[1] > img.shape[0] > 200
    assert np.std(img[..., :3]) > 0.05


# ---------------------------------------------------------------------------------------
# the progress bar


def test_the_progress_text_has_count_percentage_rate_and_eta():
    assert progress.format_progress(12, 40, 4.0) == (
        '[#######-----------------]  12/40   30%  3.0 missions/s  ETA 0:09')
    assert progress.format_progress(0, 5, 0.0, width=10) == (
        '[----------]  0/5    0%  - missions/s  ETA --:--')
    assert progress.format_progress(5, 5, 2.0, width=4).startswith('[####]  5/5  100%')


@pytest.mark.parametrize('seconds, text', [
    (0.4, '0:00'), (9.6, '0:10'), (61.0, '1:01'), (3725.0, '1:02:05'), (NAN, '--:--'),
    (math.inf, '--:--'), (-1.0, '--:--')])
def test_durations_read_as_minutes_and_seconds(seconds, text):
    assert progress.format_duration(seconds) == text


class Clock:
    """A settable clock for the bar."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_the_bar_redraws_in_place_at_most_every_interval_and_on_the_last_mission():
    out, clock = io.StringIO(), Clock()
    bar = progress.ProgressBar(4, out, enabled=True, clock=clock, min_interval=1.0)
    clock.now += 0.5
    bar.advance()                       # within the interval: not drawn
    clock.now += 1.0
    bar.advance()                       # drawn
    bar.advance()                       # too soon
    clock.now += 0.1
    bar.advance()                       # the last: always drawn
    bar.close()
    frames = out.getvalue().split('\r')[1:]
    assert [f.split()[1] for f in frames] == ['0/4', '2/4', '4/4']
    assert 'ETA 0:02' in frames[1]      # 2 done in 1.5 s: 1.33/s, 2 to go
    assert frames[-1].endswith('\n')
    bar.close()
    assert out.getvalue().count('\n') == 1


def test_the_bar_is_silent_unless_the_stream_is_a_terminal_or_asked_for():
    out = io.StringIO()
    with progress.ProgressBar(3, out) as bar:
        for _ in range(3):
            bar.advance()
    assert out.getvalue() == ''

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty = Terminal()
    with progress.ProgressBar(1, tty) as bar:
        bar.advance()
    assert '1/1' in tty.getvalue()


def test_the_bar_counts_every_mission_finished_on_other_threads():
    out = io.StringIO()
    bar = progress.ProgressBar(800, out, enabled=True, min_interval=0.0)
    threads = [threading.Thread(target=lambda: [bar.advance() for _ in range(100)])
               for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=10.0)
    assert bar.done == 800
    assert out.getvalue().split('\r')[-1].split()[1] == '800/800'


# ---------------------------------------------------------------------------------------
# flying the points


SHORT = [[0.0, 0.0, 0.0], [30.0, 0.0, 3.0], [30.0, 20.0, 3.0]]


def test_flying_on_an_executor_calls_back_once_per_mission_with_the_serial_results():
    base = MissionSpec(SHORT, run=RunSettings(max_duration=60.0))
    points = grid.expand(base, grid.parse_grid({'guidance.lookahead_horizontal': [4, 10],
                                                'run.surge_speed': [1.0, 1.5]}))
    specs = [p.spec for p in points]
    serial = run_missions(specs)
    for executor in (None, ThreadPoolExecutor(max_workers=2)):
        calls = []
        results = sweep.fly(specs, executor, lambda: calls.append(1))
        if executor is not None:
            executor.shutdown(wait=True)
        assert len(calls) == len(specs)
        for r, e in zip(results, serial):
            assert r.spec == e.spec
            np.testing.assert_array_equal(r.position, e.position)
            assert (r.completed, r.completion_time) == (e.completed, e.completion_time)


@pytest.mark.parametrize('done, total, elapsed, text', [
    (0, 5, 3.0, '[------------------------]  0/5    0%  - missions/s  ETA --:--'),
    (2, 5, 0.0, '[##########--------------]  2/5   40%  - missions/s  ETA --:--'),
    (1, 4, 0.5, '[######------------------]  1/4   25%  2.0 missions/s  ETA 0:02'),
    (1, 4, 2.0, '[######------------------]  1/4   25%  0.5 missions/s  ETA 0:06'),
    (0, 0, 1.0, '[########################]  0/0  100%  - missions/s  ETA --:--'),
    (3, 3, 1.5, '[########################]  3/3  100%  2.0 missions/s  ETA 0:00'),
    (1, 4, math.inf, '[######------------------]  1/4   25%  0.0 missions/s  ETA --:--'),
])
def test_the_rate_and_eta_are_known_once_a_mission_has_finished_in_measurable_time(
        done, total, elapsed, text):
    assert progress.format_progress(done, total, elapsed) == text


def test_no_time_left_reads_as_zero():
    assert progress.format_duration(0.0) == '0:00'


def test_the_bar_draws_the_first_frame_at_once_and_each_one_from_the_line_start():
    out, clock = io.StringIO(), Clock()
    progress.ProgressBar(2, out, enabled=True, clock=clock)
    assert out.getvalue() == '\r' + progress.format_progress(0, 2, 0.0)


def test_the_bar_redraws_once_the_default_interval_of_a_fifth_of_a_second_has_passed():
    out, clock = io.StringIO(), Clock()
    bar = progress.ProgressBar(4, out, enabled=True, clock=clock)
    clock.now += 0.125
    bar.advance()                       # within 0.2 s of the first frame: not drawn
    clock.now += 0.125
    bar.advance()                       # 0.25 s: drawn
    assert [f.split()[1] for f in out.getvalue().split('\r')[1:]] == ['0/4', '2/4']


def test_the_bar_redraws_when_exactly_the_interval_has_passed():
    out, clock = io.StringIO(), Clock()
    bar = progress.ProgressBar(4, out, enabled=True, clock=clock, min_interval=0.25)
    clock.now += 0.25
    bar.advance()
    assert out.getvalue().split('\r')[-1].split()[1] == '1/4'


def test_the_bar_is_silent_on_a_stream_that_cannot_say_it_is_a_terminal():
    class Sink:
        def __init__(self):
            self.text = ''

        def write(self, text):
            self.text += text

        def flush(self):
            pass

    sink = Sink()
    with progress.ProgressBar(2, sink) as bar:
        bar.advance(2)
    assert sink.text == ''


def test_the_bar_is_drawn_on_stderr_by_default(capsys):
    with progress.ProgressBar(1, enabled=True) as bar:
        bar.advance()
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.startswith('\r[') and '1/1' in captured.err
    assert captured.err.endswith('\n')


# ---------------------------------------------------------------------------------------
# the cells of the table and the best line


@pytest.mark.parametrize('value, digits, text', [
    (True, 3, 'yes'), (False, 3, 'no'), (True, None, 'true'), (False, None, 'false'),
    (None, 3, ''), (None, None, ''), (0.1234567, 3, '0.123'), (0.1234567, 1, '0.1'),
    (0.1234567, None, '0.1234567'), (2.0, 3, '2.000'), (NAN, 3, 'nan'), (NAN, None, 'nan'),
    (math.inf, 3, 'inf'), (-math.inf, None, '-inf'), (7, 3, '7'), (7, None, '7'),
])
def test_a_figure_is_written_in_its_table_cell_as(value, digits, text):
    assert sweep._cell(value, digits) == text


def test_the_markdown_table_has_a_header_an_alignment_line_and_rounded_rows(rows):
    names = ('guidance.lookahead_horizontal', 'vehicle.current_ned')
    rows = rows[:2]
    rows[1].figures.update(rms_track_error=0.12345, time_to_complete=NAN)
    lines = sweep.markdown_table(rows, names).splitlines()
    assert lines[0] == ('| # | guidance.lookahead_horizontal | vehicle.current_ned | '
                        + ' | '.join(label for _, label in sweep.FIGURES) + ' |')
    assert lines[1] == '|---:|:---|:---|' + '|'.join(['---:'] * len(sweep.FIGURES)) + '|'
    f = rows[1].figures
    assert lines[3] == ('| 1 | 4 | [0, 0.4, 0] | yes | nan | '
                        f'{f["convergence_time"]:.3f} | 0.123 | '
                        + ' | '.join(f'{f[key]:.3f}' for key, _ in sweep.FIGURES[4:]) + ' |')
    assert '**' not in ''.join(lines)                         # no best: nothing in bold
    table = sweep.markdown_table(rows, names, rows[1], digits=1).splitlines()
    assert table[2].startswith('| 0 | 4 | [0, 0.2, 0] | yes | 50.0 | ')
    assert table[3].startswith('| **1** | 4 | [0, 0.4, 0] | yes | nan | ')
    assert sweep.markdown_table(rows, names).endswith(' |\n')


def test_the_best_line_gives_the_errors_to_the_millimetre():
    best = row(3, rms=1.23456, worst=2.34567, time=61.25, **{'run.surge_speed': 1.5})
    assert sweep.describe_best(best) == ('#3 run.surge_speed=1.5: completed at 61.2 s, RMS '
                                         'track error 1.235 m, max 2.346 m')
    failed = row(4, completed=False, rms=NAN, worst=NAN, **{'run.surge_speed': 1.0})
    assert sweep.describe_best(failed) == ('#4 run.surge_speed=1: not completed, RMS track '
                                           'error nan m, max nan m')


def test_no_rows_have_no_best_in_those_words():
    with pytest.raises(ValueError) as error:
        sweep.best_row([])
    assert str(error.value) == 'no runs to rank'


def test_a_run_that_never_converged_gives_its_figures_without_numpy_warnings():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        f = sweep.figures(synthetic([5.0, 4.0, 3.0], [0.0, 0.0, 0.0], completed=False))
    assert math.isnan(f['rms_track_error'])


def test_the_rows_pair_each_grid_point_with_its_result():
    base = MissionSpec(SHORT, run=RunSettings(max_duration=60.0))
    points = grid.expand(base, grid.parse_grid({'guidance.lookahead_horizontal': [4, 10],
                                                'run.surge_speed': [1.0, 1.5]}))
    results = [synthetic([0.5, 0.1 * k], [0.0, 0.0], completion_time=10.0 + k)
               for k in range(len(points))]
    rows = sweep.make_rows(points, results)
    assert len(rows) == 4
    for p, r, result in zip(points, rows, results):
        assert (r.index, r.coords, r.settings) == (p.index, p.coords, p.settings)
        assert r.figures == sweep.figures(result)


# ---------------------------------------------------------------------------------------
# the heat map's data


def test_a_heat_map_holds_floats_and_bools_with_its_title_and_nan_where_no_run_is():
    g = grid.Grid(('a', 'b'), ((1.0, 2.0), ('x', 'y')))
    rows = [row(0, rms=1.5, coords=(0, 0)), row(1, completed=False, rms=0.5, coords=(0, 1)),
            row(2, rms=2.5, coords=(1, 1))]                     # no run at a=2, b=x
    m = sweep.heatmap(rows, g, ('a', 'b'), 'rms_track_error', 'RMS (m)')
    assert m.title == 'RMS (m)'
    assert (m.x_name, m.y_name, m.note) == ('a', 'b', '')
    assert m.values.dtype == float and m.completed.dtype == bool
    assert m.values[0, 0] == 1.5 and m.values[1, 0] == 0.5 and m.values[1, 1] == 2.5
    assert math.isnan(m.values[0, 1])
    assert m.completed.tolist() == [[True, False], [False, True]]
    assert m.best == (0, 0)


def test_a_heat_map_of_one_axis_has_no_y_name_and_the_note_names_every_other_axis():
    g = grid.Grid(('a', 'b', 'c'), ((1.0, 2.0), ('x',), (True, False)))
    rows = [row(i, rms=1.0 + i, coords=c) for i, c in enumerate(np.ndindex(2, 1, 2))]
    m = sweep.heatmap(rows, g, ('a',), 'max_track_error', 'max')
    assert (m.y_name, m.y_labels, m.note) == ('', ('',), 'best over b, c')
    assert m.values.shape == (1, 2)


def test_the_notifying_executor_passes_every_argument_on():
    calls = []
    with ThreadPoolExecutor(max_workers=1) as pool:
        executor = sweep._Notifying(pool, lambda: calls.append(1))
        future = executor.submit(lambda a, b=0: a + b, 2, b=3)
        assert future.result(timeout=10.0) == 5
    assert calls == [1]
