"""Tests of the mission plot (quatlos_ros.sim.plotting)."""

import numpy as np
import pytest

from quatlos_ros.sim import run_mission, RunSettings, VehicleSetup

pytest.importorskip('matplotlib')


def test_plot_mission_writes_a_non_trivial_png(tmp_path):
    from matplotlib import image

    from quatlos_ros.sim.plotting import plot_mission

    result = run_mission([[0.0, 0.0, 0.0], [60.0, 0.0, 10.0], [60.0, 60.0, 10.0]],
                         vehicle=VehicleSetup(current_ned=(0.1, 0.2, 0.0)))
    out = tmp_path / 'plots' / 'mission.png'
    assert plot_mission(result, str(out)) == str(out)
    assert out.stat().st_size > 50_000                 # many panels with data, not blank
    with open(out, 'rb') as f:
        assert f.read(8) == b'\x89PNG\r\n\x1a\n'
    img = image.imread(str(out))
    assert img.shape[0] > 1000 and img.shape[1] > 1000
    # not a single colour: the plot has lines on it
    assert np.std(img[..., :3]) > 0.05


def test_plot_of_a_run_without_actuator_data_shows_speeds(tmp_path):
    """A run recorded over ROS has no forces (NaN tau): the PNG is still complete."""
    pytest.importorskip('matplotlib')
    import dataclasses

    from matplotlib.image import imread

    from quatlos_ros.sim.plotting import plot_mission

    result = run_mission([[0.0, 0.0, 0.0], [40.0, 0.0, 2.0]],
                         run=RunSettings(max_duration=60.0))
    no_tau = dataclasses.replace(result, tau=np.full_like(result.tau, np.nan))
    png = plot_mission(no_tau, str(tmp_path / 'ros_run.png'))
    image = imread(png)
    assert image.shape[0] > 500 and image.shape[1] > 500
    assert image.std() > 0.05          # not blank


def test_plot_compare_laws_puts_the_runs_side_by_side(tmp_path):
    from matplotlib.image import imread

    from quatlos_ros.guidance import GuidanceConfig
    from quatlos_ros.sim.plotting import plot_compare_laws

    path = [[0.0, 0.0, 2.0], [60.0, 0.0, 2.0], [60.0, 40.0, 4.0]]
    setup = VehicleSetup(current_ned=(0.0, 0.3, 0.0))
    results = [run_mission(path, guidance=GuidanceConfig(law=law, turn_radius=8.0),
                           vehicle=setup, run=RunSettings(velocity_feedback='water'))
               for law in ('los', 'alos')]
    png = plot_compare_laws(results, ['los', 'alos'], str(tmp_path / 'compare.png'))
    image = imread(png)
    assert image.shape[1] > image.shape[0] * 0.8       # two columns
    assert image.std() > 0.05
    with pytest.raises(ValueError, match='one label per result'):
        plot_compare_laws(results, ['los'], str(tmp_path / 'bad.png'))
