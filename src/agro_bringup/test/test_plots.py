"""The throw plot is a real PNG with the four panels, for one run and for --compare."""
from agro_bringup import metrics
from agro_bringup.plots import plot_throw
import matplotlib.image
import pytest

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def _check_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 10_000
    image = matplotlib.image.imread(str(path))
    assert image.ndim == 3 and image.shape[0] > 500 and image.shape[1] > 500
    return image


def test_single_run_png(tmp_path, synthetic_throw):
    series = metrics.series_from_messages(synthetic_throw().messages)
    out = plot_throw({'controlled': series}, tmp_path / 'plots' / 'throw.png')
    assert out == str(tmp_path / 'plots' / 'throw.png')
    _check_png(tmp_path / 'plots' / 'throw.png')


def test_compare_png_differs_from_single(tmp_path, synthetic_throw):
    on = metrics.series_from_messages(synthetic_throw(controlled=True).messages)
    off = metrics.series_from_messages(synthetic_throw(controlled=False).messages)
    plot_throw({'controlled': on}, tmp_path / 'one.png')
    plot_throw({'controlled': on, 'uncontrolled': off}, tmp_path / 'two.png',
               title='compare')
    one = _check_png(tmp_path / 'one.png')
    two = _check_png(tmp_path / 'two.png')
    assert one.shape == two.shape and (one != two).any()


def test_imu_only_bag_still_plots(tmp_path, synthetic_throw):
    """A robot bag may hold only the IMU: the torque panels say 'no data'."""
    throw = synthetic_throw(with_touchdown_event=False)
    imu_only = [m for m in throw.messages if m[0] == '/imu/data']
    series = metrics.series_from_messages(imu_only)
    _check_png(tmp_path / plot_throw({'robot': series}, tmp_path / 'imu.png'))


def test_no_runs_or_no_imu_is_a_value_error(tmp_path):
    with pytest.raises(ValueError):
        plot_throw({}, tmp_path / 'x.png')
    with pytest.raises(ValueError, match='no IMU'):
        plot_throw({'empty': metrics.ThrowSeries()}, tmp_path / 'x.png')


@pytest.mark.parametrize('scenario', ['ledge', 'drop', 'drive-off'])
def test_the_title_of_the_main_job_reads_whole(synthetic_throw, scenario):
    """Keep every line of the throw plot's title inside the figure.

    `./agro throw` titles the plot with the scenario's description, wider than the
    figure on one line: every line of it lies inside the figure.
    """
    from agro_bringup.plots import draw_throw
    from agro_sim.scenarios import get_scenario
    import matplotlib.pyplot as plt
    sc = get_scenario(scenario)
    title = f'AGRO {sc.name}: {sc.description}'
    series = metrics.series_from_messages(synthetic_throw().messages)
    fig = draw_throw({'controlled': series, 'uncontrolled': series}, title=title)
    try:
        fig.canvas.draw()
        box = fig._suptitle.get_window_extent(fig.canvas.get_renderer())
        assert box.x0 >= 0 and box.x1 <= fig.bbox.width, (box, fig.bbox)
        assert box.y1 <= fig.bbox.height
        assert fig._suptitle.get_text().replace('\n', ' ') == title
    finally:
        plt.close(fig)


def test_each_wheel_steering_and_speed_against_its_limit(synthetic_throw):
    """Check the steering and wheel-speed panels and their limits.

    Issue 13: the steering angle of each wheel against the servo range, its speed against
    the no-load speed, for every run.
    """
    import matplotlib.pyplot as plt
    import numpy as np
    from sensor_msgs.msg import JointState
    from agro_bringup.plots import draw_throw
    from agro_bringup.param_files import robot_params as load_robot_params
    from agro_common.robot_model import WHEEL_NAMES
    robot = load_robot_params()
    messages = list(synthetic_throw().messages)
    t0 = messages[0][2]
    for k in range(50):
        messages.append(('/steering/state', JointState(
            name=list(WHEEL_NAMES), position=[0.785 - 0.01 * k, -0.785, 0.785, -0.785]),
            t0 + k * 10_000_000))
    runs = {'off': metrics.series_from_messages(messages),
            'pd': metrics.series_from_messages(messages)}
    assert runs['off'].steering_rad.shape == (50, 4)
    fig = draw_throw(runs, robot=robot)
    try:
        steer, speed = fig.axes[4], fig.axes[5]
        assert 'steering' in steer.get_title() and 'speed' in speed.get_title()
        assert len(steer.get_legend_handles_labels()[1]) == 2 * len(WHEEL_NAMES)

        def levels(ax):
            return {round(float(line.get_ydata()[0]), 6) for line in ax.lines
                    if len(set(np.asarray(line.get_ydata(), dtype=float))) == 1}
        assert round(float(np.degrees(robot.steering_max_rad)), 6) in levels(steer)
        assert round(float(np.degrees(robot.steering_min_rad)), 6) in levels(steer)
        assert round(robot.motor_no_load_speed_rad_s, 6) in levels(speed)
    finally:
        plt.close(fig)
