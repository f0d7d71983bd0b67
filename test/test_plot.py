"""The ``plot`` sub-command: figures of a batch CSV, a ``simulate --mcap`` and a node recording.

Each figure is checked by matplotlib's own objects before it is saved: six axes, each with a
non-empty finite Line2D (or the 'not in this recording' text where an MCAP lacks the data),
y labels with their units, the shared time axis. The curves an MCAP panel derives (hub angle
from the odometry, tip deflection from the bar poses) are compared with the CSV columns of the
same run, which the simulation computes from its state directly: they agree to 1e-12 (only
float64 rounding separates them: the same formulas on the same numbers). Then the PNG is
written and opened with PIL. Bad input prints one ``error:`` line and exits 1.
"""

import csv
import time

from domains import domain_id
from matplotlib.lines import Line2D
import numpy as np
from PIL import Image
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from flex_deploy_sim.recording.recorder import McapRecorder, qos_dict
from flex_deploy_sim.ros import messages
from flex_deploy_sim.studies import batch
from flex_deploy_sim.studies import plot
from flex_deploy_sim.studies.cli import main

SCENARIO = 'case1_2bar_L1_iratio5'
# The node tests' small model (test_node.py SMALL); 30 s at dt = 0.5 s.
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5', 'duration=30']
# Domains 97..99: apart from test_node (13..52), test_node_process (57..96), test_replay
# (100..199) and test_node_reduced (200..231).
DOMAIN_ID = domain_id(97, 3)
TIMEOUT = 60.0          # deadline of the node run [wall s]
N_PANELS = len(plot.PANELS)
# Agreement of a curve an MCAP panel derives with the CSV column of the same run: float64
# rounding of the same formulas on the same numbers (values of order 1e-2 rad, 1 m).
ATOL = 1e-12


def _columns(path):
    with open(path, newline='') as handle:
        rows = list(csv.reader(handle))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """Return the CSV and the MCAP of one ``simulate`` run of Case 1 (20 s), by the CLI."""
    d = tmp_path_factory.mktemp('plot')
    csv_path, mcap_path = d / 'case1.csv', d / 'case1.mcap'
    assert main(['simulate', SCENARIO, '--set', 'duration=20', '--csv', str(csv_path),
                 '--mcap', str(mcap_path), '--quiet']) == 0
    return csv_path, mcap_path


@pytest.fixture(scope='module')
def node_run(tmp_path_factory):
    """Return a recording of ``sim_node`` (small Case 1, 30 s) and the same run's CSV."""
    from flex_deploy_sim.ros.sim_node import SimNode

    d = tmp_path_factory.mktemp('plot_node')
    mcap_path, csv_path = d / 'node.mcap', d / 'node.csv'
    batch.run_batch(SCENARIO, SMALL, csv_path=str(csv_path), quiet=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=ctx)
    node = SimNode(context=ctx, parameter_overrides=[
        Parameter('scenario_overrides', value=SMALL), Parameter('real_time_factor', value=0.0),
        Parameter('publish_period', value=0.5), Parameter('duration', value=30.0),
        Parameter('record_path', value=str(mcap_path))])
    try:
        executor.add_node(node)
        deadline = time.monotonic() + TIMEOUT
        while not node.done:
            assert time.monotonic() < deadline, 'the node did not finish in time'
            executor.spin_once(timeout_sec=0.05)
        assert node.close()
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=ctx)
    return mcap_path, csv_path


def _check_axes(fig, missing=()):
    """Check the panels of ``fig``; return ``{panel key: [Line2D]}``.

    Every panel but those in ``missing`` has a non-empty finite curve; those in ``missing``
    have none and show the 'not in this recording' text. Labels carry SI units.
    """
    axes = fig.get_axes()
    assert len(axes) == N_PANELS
    lines = {}
    for ax, (key, ylabel) in zip(axes, plot.PANELS):
        assert ax.get_ylabel() == ylabel and '[' in ylabel and ylabel.endswith(']')
        curves = [c for c in ax.get_children() if isinstance(c, Line2D) and len(c.get_xdata())]
        if key in missing:
            assert curves == [], key
            assert any(plot.MISSING in t.get_text() for t in ax.texts), key
            continue
        assert curves, key
        for c in curves:
            x, y = np.asarray(c.get_xdata(), float), np.asarray(c.get_ydata(), float)
            assert len(x) == len(y) > 1 and np.isfinite(x).all() and np.isfinite(y).all(), key
        assert any(np.ptp(np.asarray(c.get_ydata(), float)) > 0 for c in curves), key
        lines[key] = curves
    assert axes[-1].get_xlabel() == plot.TIME_LABEL == 'time [s]'
    assert all(ax.get_shared_x_axes().joined(axes[0], ax) for ax in axes)
    return lines


def _check_png(fig, path):
    fig.savefig(path, dpi=50)
    with Image.open(path) as image:
        assert image.format == 'PNG'
        width, height = image.size
    w_in, h_in = fig.get_size_inches()
    assert (width, height) == (round(w_in * 50), round(h_in * 50))


def _ydata(lines, key, i=0):
    line = lines[key][i]
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


def test_csv_figure_has_every_panel_with_the_csv_data(runs, tmp_path):
    """Six panels with data; each curve is its CSV column; the PNG is written."""
    csv_path, _ = runs
    col = _columns(csv_path)
    fig = plot.build_figure(csv_path)
    assert fig.get_suptitle() == 'case1'
    lines = _check_axes(fig, missing=('hub_torque',))
    for key, name in (('hub_angle', 'hub_angle'), ('hinge_angles', 'hinge_1'),
                      ('hinge_torques', 'hinge_torque_1'), ('tip_deflection', 'tip_deflection'),
                      ('angular_momentum', 'angular_momentum')):
        t, y = _ydata(lines, key)
        np.testing.assert_array_equal(t, col['t'])
        np.testing.assert_array_equal(y, col[name])
    assert len(lines['energy']) == 3
    np.testing.assert_array_equal(_ydata(lines, 'energy', 2)[1], col['energy'])
    _check_png(fig, tmp_path / 'csv.png')


def test_simulate_mcap_figure_matches_the_csv_of_the_same_run(runs, tmp_path):
    """MCAP: the derived hub angle and tip deflection equal the CSV's; energy is missing."""
    csv_path, mcap_path = runs
    col = _columns(csv_path)
    fig = plot.build_figure(mcap_path)
    assert fig.get_suptitle() == SCENARIO          # from the recorded scenario metadata
    lines = _check_axes(fig, missing=('energy', 'hub_torque'))
    for key, name in (('hub_angle', 'hub_angle'), ('tip_deflection', 'tip_deflection'),
                      ('hinge_angles', 'hinge_1'), ('hinge_torques', 'hinge_torque_1')):
        t, y = _ydata(lines, key)
        np.testing.assert_allclose(t, col['t'], rtol=0, atol=1e-12)
        np.testing.assert_allclose(y, col[name], rtol=0, atol=ATOL, err_msg=key)
    assert np.abs(col['hub_angle']).max() > 1e-3 and np.abs(col['tip_deflection']).max() > 1e-2
    # The run starts at rest (L0 = 0), so the recorded drift |L - L0| is |L| of the CSV.
    t, drift = _ydata(lines, 'angular_momentum')
    np.testing.assert_allclose(drift, col['angular_momentum_norm'], rtol=1e-12, atol=1e-18)
    _check_png(fig, tmp_path / 'mcap.png')


def test_node_recording_plots_and_agrees_with_the_batch_csv(node_run, tmp_path):
    """A recording of sim_node: five panels with data, hub angle and tip as the batch CSV."""
    mcap_path, csv_path = node_run
    col = _columns(csv_path)
    run = plot.read_run(mcap_path)
    assert run.kind == 'mcap' and run.title == SCENARIO
    fig = plot.build_figure(run)
    lines = _check_axes(fig, missing=('energy', 'hub_torque'))
    for key, name in (('hub_angle', 'hub_angle'), ('tip_deflection', 'tip_deflection'),
                      ('hinge_angles', 'hinge_1')):
        t, y = _ydata(lines, key)
        assert t[0] == 0.0 and t[-1] == 30.0 and len(t) == len(col['t'])
        np.testing.assert_allclose(y, col[name], rtol=0, atol=ATOL, err_msg=key)
    _check_png(fig, tmp_path / 'node.png')
    out = tmp_path / 'node_cli.png'
    assert main(['plot', str(mcap_path), '--out', str(out)]) == 0
    with Image.open(out) as image:
        assert image.size == tuple(round(v * 100) for v in plot.FIGSIZE)


def test_cli_writes_next_to_the_run_by_default(runs, tmp_path, capsys):
    """Without --out the PNG goes next to the run, named after it."""
    csv_path, _ = runs
    copy = tmp_path / 'copy.csv'
    copy.write_bytes(csv_path.read_bytes())
    assert main(['plot', str(copy)]) == 0
    assert (tmp_path / 'copy.png').is_file()
    assert 'figure written to' in capsys.readouterr().out


def test_csv_without_hinges_says_so(runs, tmp_path):
    """A run without hinge columns keeps both hinge panels, each with a text."""
    csv_path, _ = runs
    col = _columns(csv_path)
    keep = [c for c in col if not c.startswith('hinge_') or c == 'hinge_error']
    path = tmp_path / 'nohinge.csv'
    with open(path, 'w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow(keep)
        writer.writerows(zip(*(col[c] for c in keep)))
    fig = plot.build_figure(path)
    axes = fig.get_axes()
    assert len(axes) == N_PANELS
    for i in (1, 2):
        assert not axes[i].get_lines()
        assert [t.get_text() for t in axes[i].texts] == [plot.NO_HINGES]
    assert axes[0].get_lines()


def _mcap_with_only_clock(path):
    rec = McapRecorder(path)
    rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock', qos_dict())
    rec.write('/clock', serialize_message(messages.clock(0)), 0)
    assert rec.close()


@pytest.mark.parametrize('case', ['missing', 'binary', 'text', 'columns', 'header_only',
                                  'not_numbers', 'fake_mcap', 'no_topics'])
def test_bad_input_prints_one_error_line_and_exits_1(runs, tmp_path, capsys, case):
    """Each bad input: exit code 1, one stderr line ``error: ...`` naming the problem."""
    csv_path, _ = runs
    path = tmp_path / {'binary': 'x.bin', 'fake_mcap': 'x.mcap', 'no_topics': 'c.mcap'}.get(
        case, 'x.csv')
    expected = {'missing': 'no such file', 'binary': 'neither a CSV',
                'text': 'missing column', 'columns': 'missing column(s) hub_angle',
                'header_only': 'no data rows', 'not_numbers': 'is not a number',
                'fake_mcap': 'not an MCAP file', 'no_topics': 'no messages on'}[case]
    header = csv_path.read_text().splitlines()[0]
    if case == 'binary':
        path.write_bytes(bytes(range(256)) * 4)
    elif case == 'text':
        path.write_text('hello\nworld\n')
    elif case == 'columns':
        path.write_text(header.replace('hub_angle,', '') + '\n')
    elif case == 'header_only':
        path.write_text(header + '\n')
    elif case == 'not_numbers':
        path.write_text(header + '\n' + ','.join(['x'] * len(header.split(','))) + '\n')
    elif case == 'fake_mcap':
        path.write_text(header + '\n')
    elif case == 'no_topics':
        _mcap_with_only_clock(path)
    out = tmp_path / 'out.png'
    assert main(['plot', str(path), '--out', str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('error: ') and expected in err[0], err
    assert not out.exists()


def test_show_without_a_display_is_an_error_after_saving(runs, tmp_path, capsys, monkeypatch):
    """--show on a non-interactive backend: the --out file is written, then exit 1."""
    import matplotlib

    monkeypatch.setattr(matplotlib, 'get_backend', lambda: 'agg')
    csv_path, _ = runs
    out = tmp_path / 'shown.png'
    assert main(['plot', str(csv_path), '--out', str(out), '--show']) == 1
    assert out.is_file()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('error: --show needs a display')


def _wrench(frame_id, torque_z):
    from geometry_msgs.msg import WrenchStamped
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    msg.wrench.torque.z = torque_z
    return serialize_message(msg)


def test_hub_torque_panel_holds_the_commands_the_node_took(tmp_path):
    """Recorded ~/hub/wrench commands as the node holds them, about the deployment axis.

    A synthetic recording (metadata of the node: hub frame 'hub', world 'world',
    wrench_timeout 0.5 s): the hub turned by 90 deg about z (the deployment axis) at all
    times; 5 N m about z in the hub frame at 1 s, a NaN command at 2 s (rejected by the
    node: no change), -3 N m about world z at 3 s (the same axis: -3), 7 N m in a frame
    'map' (rejected) at 3.2 s. Expected, exactly: 0 until 1 s, 5 until 1.5 s (timeout), 0
    until 3 s, -3 until 3.5 s, then 0 to the end (5 s).
    """
    from nav_msgs.msg import Odometry
    path = tmp_path / 'wrench.mcap'
    meta = {'parameters': {'hub_frame_id': 'hub', 'frame_id': 'world',
                           'wrench_timeout': '0.5'}}
    rec = McapRecorder(path, metadata=meta)
    rec.add_topic('/sim_node/hub/odometry', 'nav_msgs/msg/Odometry')
    rec.add_topic('/sim_node/joint_states', 'sensor_msgs/msg/JointState')
    rec.add_topic('/sim_node/hub/wrench', 'geometry_msgs/msg/WrenchStamped')
    from sensor_msgs.msg import JointState
    for k in range(11):
        odom = Odometry()
        odom.pose.pose.orientation.z = odom.pose.pose.orientation.w = 2 ** -0.5
        rec.write('/sim_node/hub/odometry', serialize_message(odom), k * 500_000_000)
        rec.write('/sim_node/joint_states', serialize_message(JointState()), k * 500_000_000)
    for t, frame, tz in ((1.0, 'hub', 5.0), (2.0, 'hub', float('nan')),
                         (3.0, 'world', -3.0), (3.2, 'map', 7.0)):
        rec.write('/sim_node/hub/wrench', _wrench(frame, tz), int(t * 1e9))
    assert rec.close()
    run = plot.read_run(path)
    panel = {p.key: p for p in run.panels}['hub_torque']
    (series,) = panel.series
    expected = [(0.0, 0.0), (1.0, 0.0), (1.0, 5.0), (1.5, 5.0), (1.5, 0.0), (3.0, 0.0),
                (3.0, -3.0), (3.5, -3.0), (3.5, 0.0), (5.0, 0.0)]
    np.testing.assert_allclose(np.column_stack([series.t, series.y]), expected, atol=1e-12)
