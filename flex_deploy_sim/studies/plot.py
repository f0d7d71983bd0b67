"""The ``plot`` sub-command: one figure of any run, from its batch CSV or its MCAP recording.

``python -m flex_deploy_sim plot RUN.csv|RUN.mcap [--out FILE.png] [--show]``

The figure has six panels on a shared time axis [s], top to bottom (:data:`PANELS`):

=================  ==========================  ==============================================
panel              batch CSV (``simulate``)    MCAP (``sim_node`` ``record_path``, ``--mcap``)
=================  ==========================  ==============================================
hub angle [rad]    ``hub_angle``               ``~/hub/odometry``: the hub's rotation about
                                               the deployment axis since the first sample,
                                               unwrapped (below)
hinge angles       ``hinge_<k>``               ``~/joint_states`` ``position``
[rad]
hinge drive        ``hinge_torque_<k>``        ``~/joint_states`` ``effort``
torques [N m]
tip deflection     ``tip_deflection``          derived from ``~/bars/poses``, ``~/hub/odometry``,
[m]                                            ``~/joint_states`` and the recorded scenario
                                               (below); else 'not in this recording'
angular momentum   ``angular_momentum`` (about ``/diagnostics`` key ``angular momentum drift
[kg m^2/s]         the deployment axis) and    [kg m^2/s]``: ``|L - L0|``
                   ``angular_momentum_norm``
energy [J]         ``kinetic_energy``,         not in this recording (the node publishes no
                   ``strain_energy``,          energy, and the velocities of the bar nodes
                   ``energy`` (total)          are not recorded)
=================  ==========================  ==============================================

A panel without data is drawn, empty, with a text saying why ('not in this recording', or
'no hinges in this run'); it is never left out. The title is the run's scenario name: the CSV
file's stem, or the recording's ``scenario`` metadata (its ``name``; else the node parameter
``scenario``; else the file's stem).

What the MCAP panels derive, and how:

- **hub angle**: ``phi_i = phi_{i-1} + log(R_{i-1}^T R_i) . a_B``, ``R`` the hub attitude of
  ``~/hub/odometry`` (a quaternion, in the recording's world frame: N, or LVLH in orbit) and
  ``a_B`` the deployment axis in B (the model's ``deploy_axis_B`` when the recording holds its
  scenario, else ``e_z``), ``phi_0 = 0``. This is how the integrator accumulates
  ``State.hub_angle`` (per step instead of per sample), so for a hub turning about a fixed
  axis (every bundled case) it equals the CSV's ``hub_angle``; it is the rotation about z of
  the hub quaternion relative to the first sample, unwrapped, for the planar cases.
- **tip deflection**: the definition of ``fem.observables.tip_deflection`` applied to the
  recorded poses: ``delta_B = R_hub^T (x_tip - x_hub) - d_tip(theta)`` along
  ``a_B x e_bar`` (normalised), with ``x_hub``, ``R_hub`` from the odometry, ``x_tip`` the
  last pose of ``~/bars/poses`` (the outermost tip node), ``theta`` the recorded hinge angles
  and ``d_tip``, ``e_bar`` the rigid chain's tip offset and outer-bar direction
  (``fem.model.rigid_tip``) of the model built from the recording's scenario metadata. Both
  vectors are in the same world frame, so the result does not depend on which one. Without
  the scenario metadata (or without a hub) the panel says so.

Bad input (a missing file, a file that is neither a CSV nor an MCAP, a CSV without the
columns, an MCAP without the hub odometry and joint states) prints one line ``error: ...`` on
stderr and exits 1, as ``simulate`` does. The figure is drawn on matplotlib's ``Agg`` canvas
(no display needed) and written as PNG; ``--show`` opens it in matplotlib's default
interactive backend instead, which needs a display.
"""

import csv
from dataclasses import dataclass, field
import math
from pathlib import Path
import sys

import numpy as np

from flex_deploy_sim.errors import FlexDeployError

EXIT_BAD_INPUT = 1
"""Exit code for bad input (as ``simulate``)."""

#: The panels, top to bottom: (key, y label with its SI unit).
PANELS = (
    ('hub_angle', 'hub angle [rad]'),
    ('hinge_angles', 'hinge angles [rad]'),
    ('hinge_torques', 'hinge drive torques [N m]'),
    ('hub_torque', 'hub torque [N m]'),
    ('tip_deflection', 'tip deflection [m]'),
    ('angular_momentum', 'angular momentum [kg m$^2$/s]'),
    ('energy', 'energy [J]'),
)
TIME_LABEL = 'time [s]'
MISSING = 'not in this recording'
NO_HINGES = 'no hinges in this run'
FIGSIZE = (8.0, 15.0)
MCAP_MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))

#: Required CSV columns (the hinge columns come in triples ``hinge_k``, ``hinge_rate_k``,
#: ``hinge_torque_k``, k = 1..n, n >= 0).
CSV_COLUMNS = ('t', 'hub_angle', 'tip_deflection', 'angular_momentum', 'angular_momentum_norm',
               'kinetic_energy', 'strain_energy', 'energy')

#: Topic suffixes read from a recording (topics are matched by suffix, so any namespace).
ODOMETRY = '/hub/odometry'
JOINT_STATES = '/joint_states'
POSES = '/bars/poses'
DIAGNOSTICS = '/diagnostics'
WRENCH = '/hub/wrench'
NO_WRENCH_CSV = (f'{MISSING}: a batch run takes no ~/hub/wrench (hub moments of the '
                 'scenario are loads in its file)')
DRIFT_KEY = 'angular momentum drift [kg m^2/s]'


class PlotInputError(FlexDeployError, ValueError):
    """The run to plot cannot be read: missing file, wrong format, missing columns or topics."""


@dataclass
class Series:
    """One curve: ``label``, time ``t`` [s] and values ``y`` (the panel's unit), shape (n,).

    ``marker``: a matplotlib marker for sparse samples (drawn as points, not a line).
    """

    label: str
    t: np.ndarray
    y: np.ndarray
    marker: str = ''


@dataclass
class Panel:
    """One panel: ``key`` and ``ylabel`` (of :data:`PANELS`), its curves, or why it has none.

    ``note``: the text drawn in a panel without curves (e.g. :data:`MISSING`), or an
    explanation shown under the curves (e.g. where the data come from); may be empty.
    """

    key: str
    ylabel: str
    series: list = field(default_factory=list)
    note: str = ''


@dataclass
class Run:
    """A run ready to plot: ``title`` (scenario name), ``source`` path, ``kind`` (csv, mcap).

    ``panels``: one :class:`Panel` per entry of :data:`PANELS`, in that order.
    """

    title: str
    source: str
    kind: str
    panels: list


def _empty_panels():
    return {key: Panel(key, label) for key, label in PANELS}


# --------------------------------------------------------------------------- CSV

def _float(text, path, line, column):
    try:
        return float(text)
    except ValueError:
        raise PlotInputError(f'{path}: line {line}, column {column}: {text!r} is not a '
                             f'number') from None


def read_csv_run(path):
    """Return the :class:`Run` of a batch CSV (``simulate --csv``; ``batch.csv_header``).

    Raises:
        PlotInputError: the file is not such a CSV (missing columns, no rows, not numbers).
    """
    path = Path(path)
    try:
        with open(path, newline='', encoding='utf-8') as handle:
            rows = list(csv.reader(handle))
    except UnicodeDecodeError:
        raise PlotInputError(f'{path}: neither a CSV (not text) nor an MCAP file') from None
    except OSError as exc:
        raise PlotInputError(f'cannot read {path}: {exc.strerror or exc}') from None
    if not rows:
        raise PlotInputError(f'{path}: empty file; expected the CSV of simulate --csv')
    header = [name.strip() for name in rows[0]]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise PlotInputError(
            f'{path}: not a run CSV of simulate --csv: missing column(s) {", ".join(missing)} '
            f'(has {", ".join(header[:8])}{", ..." if len(header) > 8 else ""})')
    n_hinges = 0
    while f'hinge_{n_hinges + 1}' in header:
        n_hinges += 1
    lacking = [f'hinge_torque_{k + 1}' for k in range(n_hinges)
               if f'hinge_torque_{k + 1}' not in header]
    if lacking:
        raise PlotInputError(f'{path}: missing column(s) {", ".join(lacking)}')
    body = [r for r in rows[1:] if r]
    if not body:
        raise PlotInputError(f'{path}: no data rows after the header')
    index = {name: i for i, name in enumerate(header)}
    wanted = list(CSV_COLUMNS) + [f'hinge_{k + 1}' for k in range(n_hinges)] + [
        f'hinge_torque_{k + 1}' for k in range(n_hinges)]
    col = {}
    for name in wanted:
        i = index[name]
        values = []
        for line, row in enumerate(body, start=2):
            if i >= len(row):
                raise PlotInputError(f'{path}: line {line} has {len(row)} values, the header '
                                     f'{len(header)}')
            values.append(_float(row[i], path, line, name))
        col[name] = np.array(values)
    t = col['t']
    panels = _empty_panels()
    panels['hub_angle'].series.append(Series('hub angle', t, col['hub_angle']))
    for k in range(n_hinges):
        panels['hinge_angles'].series.append(Series(f'hinge {k + 1}', t, col[f'hinge_{k + 1}']))
        panels['hinge_torques'].series.append(
            Series(f'hinge {k + 1}', t, col[f'hinge_torque_{k + 1}']))
    if not n_hinges:
        panels['hinge_angles'].note = panels['hinge_torques'].note = NO_HINGES
    tip = col['tip_deflection']
    if np.isfinite(tip).any():
        panels['tip_deflection'].series.append(Series('tip deflection (hub frame)', t, tip))
    else:
        panels['tip_deflection'].note = 'not defined for this run (no hub)'
    panels['angular_momentum'].series += [
        Series('about the deployment axis', t, col['angular_momentum']),
        Series('magnitude |L|', t, col['angular_momentum_norm'])]
    panels['hub_torque'].note = NO_WRENCH_CSV
    panels['energy'].series += [
        Series('kinetic', t, col['kinetic_energy']),
        Series('strain', t, col['strain_energy']),
        Series('total (incl. gravity gradient)', t, col['energy'])]
    return Run(path.stem, str(path), 'csv', [panels[key] for key, _ in PANELS])


# --------------------------------------------------------------------------- MCAP

def _mcap_file(path):
    """Return the .mcap file of ``path``: the file, or the one in a rosbag2 folder."""
    path = Path(path)
    if not path.is_dir():
        return path
    named = path / f'{path.name}_0.mcap'
    if named.is_file():
        return named
    found = sorted(path.glob('*.mcap'))
    if len(found) == 1:
        return found[0]
    raise PlotInputError(f'{path}: a folder with {len(found)} .mcap files; name one')


def _scenario_model(meta):
    """Return ``(scenario name or None, model or None, why no model)`` of recording metadata."""
    import yaml

    from flex_deploy_sim.fem.model import build_model
    from flex_deploy_sim.scenario.loader import scenario_from_dict

    name = meta.get('parameters', {}).get('scenario') or None
    text = meta.get('scenario', {}).get('yaml')
    if not text:
        return name, None, 'the recording holds no scenario metadata'
    try:
        data = yaml.safe_load(text)
        name = data.get('name') or name
        return name, build_model(scenario_from_dict(data)), ''
    except (FlexDeployError, yaml.YAMLError, AttributeError, TypeError, ValueError) as exc:
        return name, None, f'its scenario metadata does not load ({exc})'


def hub_angle_from_attitudes(quats, axis_B=(0.0, 0.0, 1.0)):
    """Return the unwrapped hub angle [rad], shape (n,), of hub attitudes ``quats`` (n, 4).

    ``quats``: [x, y, z, w] of the hub frame B in the world frame, one per sample;
    ``axis_B``: the deployment axis in B (unit). ``phi_0 = 0``; ``phi_i = phi_{i-1} +
    log(R_{i-1}^T R_i) . axis_B``, the integrator's accumulation of ``State.hub_angle``.
    """
    from flex_deploy_sim.fem.rotations import dcm_from_quat, log_so3_numpy

    q = np.asarray(quats, dtype=float).reshape(-1, 4)
    if len(q) < 2:
        return np.zeros(len(q))
    R = dcm_from_quat(q)
    rel = np.swapaxes(R[:-1], 1, 2) @ R[1:]
    turns = log_so3_numpy(rel) @ np.asarray(axis_B, dtype=float)
    return np.concatenate([[0.0], np.cumsum(turns)])


def tip_deflection_from_poses(model, hub_position, hub_quat, tip_position, hinge_angles):
    """Return the tip deflection [m] of ``fem.observables.tip_deflection`` from poses.

    ``hub_position`` (3,) [m], ``hub_quat`` (4,) [x, y, z, w], ``tip_position`` (3,) [m]: the
    hub pose and the outermost tip node in one world frame; ``hinge_angles`` (n_hinges,)
    [rad]. NaN without a hub or when the outer bar lies along the deployment axis.
    """
    from flex_deploy_sim.fem.model import rigid_tip
    from flex_deploy_sim.fem.rotations import dcm_from_quat

    if not model.has_hub:
        return float('nan')
    d_tip, Q_tip = rigid_tip(model, np.asarray(hinge_angles, dtype=float))
    R_hub = dcm_from_quat(np.asarray(hub_quat, dtype=float))
    delta_B = R_hub.T @ (np.asarray(tip_position, float) - np.asarray(hub_position, float))
    delta_B = delta_B - d_tip
    perp = np.cross(model.deploy_axis_B, Q_tip[:, 0])
    norm = float(np.linalg.norm(perp))
    if norm < 1e-12:
        return float('nan')
    return float(delta_B @ perp / norm)


def _topic_for(topics_seen, suffix):
    for topic in topics_seen:
        if topic.endswith(suffix):
            return topic
    return None


def read_mcap_run(path):
    """Return the :class:`Run` of an MCAP recording of ``sim_node`` or ``simulate --mcap``.

    Raises:
        PlotInputError: not an MCAP file, or no hub odometry or joint states in it.
    """
    from rclpy.serialization import deserialize_message

    from flex_deploy_sim.errors import RecordingError
    from flex_deploy_sim.recording import recorder
    from flex_deploy_sim.ros.replay import message_class

    path = _mcap_file(path)
    try:
        meta = recorder.read_metadata(path)
        name, model, why = _scenario_model(meta)
        axis_B = model.deploy_axis_B if model is not None else np.array([0.0, 0.0, 1.0])
        chosen = {}
        odom, joints, poses, drift, wrenches = [], [], {}, [], []
        classes = {}

        def decode(msg_type, data):
            if msg_type not in classes:
                classes[msg_type] = message_class(msg_type)
            return deserialize_message(data, classes[msg_type])

        for topic, msg_type, log_ns, data, _ in recorder.read_messages(path):
            for suffix in (ODOMETRY, JOINT_STATES, POSES, DIAGNOSTICS, WRENCH):
                if topic.endswith(suffix):
                    chosen.setdefault(suffix, topic)
                    break
            else:
                continue
            if chosen[suffix] != topic:
                continue                    # a second node's topic: keep the first one's
            t = log_ns / 1e9
            if suffix == ODOMETRY:
                p = decode(msg_type, data).pose.pose
                odom.append((t, p.position.x, p.position.y, p.position.z, p.orientation.x,
                             p.orientation.y, p.orientation.z, p.orientation.w))
            elif suffix == JOINT_STATES:
                msg = decode(msg_type, data)
                joints.append((t, list(msg.name), list(msg.position), list(msg.effort)))
            elif suffix == POSES and model is not None:
                msg = decode(msg_type, data)
                if msg.poses:
                    tip = msg.poses[-1].position
                    poses[log_ns] = (tip.x, tip.y, tip.z)
            elif suffix == WRENCH:
                msg = decode(msg_type, data)
                tq = msg.wrench.torque
                wrenches.append((t, msg.header.frame_id, (tq.x, tq.y, tq.z)))
            elif suffix == DIAGNOSTICS:
                for status in decode(msg_type, data).status:
                    for kv in status.values:
                        if kv.key == DRIFT_KEY:
                            try:
                                drift.append((t, float(kv.value)))
                            except ValueError:
                                pass
    except RecordingError as exc:
        raise PlotInputError(str(exc)) from None
    except FlexDeployError as exc:           # a message type that is not installed
        raise PlotInputError(f'{path}: {exc}') from None
    lacking = [s for s, rows in ((ODOMETRY, odom), (JOINT_STATES, joints)) if not rows]
    if lacking:
        raise PlotInputError(
            f'{path}: no messages on ~{" or ~".join(lacking)} (topics recorded: '
            f'{", ".join(sorted(chosen.values())) or "none of the node"}); expected a '
            f'recording of sim_node or simulate --mcap')
    panels = _empty_panels()
    od = np.array(odom, dtype=float)
    panels['hub_angle'].series.append(
        Series('hub angle (from ~/hub/odometry)', od[:, 0],
               hub_angle_from_attitudes(od[:, 4:8], axis_B)))
    _joint_panels(panels, joints)
    _tip_panel(panels['tip_deflection'], model, why, od, joints, poses)
    _hub_torque_panel(panels['hub_torque'], meta, axis_B, od, wrenches)
    if drift:
        d = np.array(drift, dtype=float)
        panels['angular_momentum'].series.append(
            Series('drift |L - L0|, as /diagnostics sampled it', d[:, 0], d[:, 1], 'o'))
        panels['angular_momentum'].note = (
            f'{len(d)} points, one per recorded /diagnostics status (sim_node: every '
            'diagnostics_period of wall time); the momentum itself is not recorded')
    else:
        panels['angular_momentum'].note = f'{MISSING} (no /diagnostics momentum drift)'
    panels['energy'].note = (f'{MISSING} (the node publishes no energy; '
                             f'bar node velocities are not recorded)')
    return Run(name or path.stem, str(path), 'mcap', [panels[key] for key, _ in PANELS])


def held_hub_torque(meta, axis_B, odometry, wrenches, t_end):
    """Return ``(t, torque)``: the hub torque about the deployment axis [N m] the node held.

    ``meta``: the recording's metadata (the node's ``parameters``: ``frame_id``,
    ``hub_frame_id``, ``wrench_timeout``); ``odometry`` rows ``(t, x, y, z, qx, qy, qz,
    qw)``; ``wrenches``: ``(t, frame_id, torque (3,))`` of every recorded ``~/hub/wrench``.
    Only the commands the node takes count: finite, in the hub frame or the world frame,
    within ``hub_wrench.MAX_WRENCH`` (a rejected one is recorded too, and changes nothing).
    A world-frame torque is projected on the deployment axis turned to the world frame by
    the hub attitude of the latest odometry sample at or before it. Each is held until the
    next one, or drops to zero after ``wrench_timeout`` when that is > 0. The result is a
    step curve (two points per change) from 0 to ``t_end``.
    """
    from flex_deploy_sim.fem.rotations import dcm_from_quat
    from flex_deploy_sim.ros.hub_wrench import MAX_WRENCH

    params = meta.get('parameters', {})
    hub_frame, world_frame = params.get('hub_frame_id', 'hub'), params.get('frame_id', 'world')
    try:
        timeout = max(float(params.get('wrench_timeout', 0.0)), 0.0)
    except ValueError:
        timeout = 0.0
    od_t = odometry[:, 0]
    held = []
    for t, frame_id, torque in wrenches:
        tau = np.asarray(torque, dtype=float)
        if not (np.isfinite(tau).all() and np.abs(tau).max() <= MAX_WRENCH):
            continue
        if frame_id == hub_frame:
            value = float(tau @ axis_B)
        elif frame_id == world_frame:
            row = odometry[max(int(np.searchsorted(od_t, t, side='right')) - 1, 0)]
            value = float(tau @ (dcm_from_quat(row[4:8]) @ axis_B))
        else:
            continue
        held.append((t, value))
    ts, ys = [0.0], [0.0]
    for k, (t, value) in enumerate(held):
        ts += [t, t]
        ys += [ys[-1], value]
        end = held[k + 1][0] if k + 1 < len(held) else t_end
        if timeout > 0.0 and t + timeout < end:
            ts += [t + timeout, t + timeout]
            ys += [value, 0.0]
    ts.append(max(t_end, ts[-1]))
    ys.append(ys[-1])
    return np.array(ts), np.array(ys)


def _hub_torque_panel(panel, meta, axis_B, od, wrenches):
    if not wrenches:
        panel.note = f'{MISSING} (no ~/hub/wrench commands)'
        return
    t, y = held_hub_torque(meta, axis_B, od, wrenches, float(od[-1, 0]))
    panel.series.append(Series('about the deployment axis, held from each ~/hub/wrench', t, y))


def _joint_panels(panels, joints):
    names = joints[0][1]
    if not names:
        panels['hinge_angles'].note = panels['hinge_torques'].note = NO_HINGES
        return
    rows = [j for j in joints if j[1] == names and len(j[2]) == len(names)]
    t = np.array([j[0] for j in rows])
    position = np.array([j[2] for j in rows], dtype=float)
    for k, name in enumerate(names):
        panels['hinge_angles'].series.append(Series(name, t, position[:, k]))
    effort_rows = [j for j in rows if len(j[3]) == len(names)]
    if not effort_rows:
        panels['hinge_torques'].note = f'{MISSING} (joint states without effort)'
        return
    te = np.array([j[0] for j in effort_rows])
    effort = np.array([j[3] for j in effort_rows], dtype=float)
    for k, name in enumerate(names):
        panels['hinge_torques'].series.append(Series(name, te, effort[:, k]))


def _tip_panel(panel, model, why, od, joints, poses):
    if model is None:
        panel.note = f'{MISSING} ({why})'
        return
    if not model.has_hub:
        panel.note = 'not defined for this run (no hub)'
        return
    hub = {round(row[0] * 1e9): row for row in od}
    angles = {round(j[0] * 1e9): j[2] for j in joints}
    t, y = [], []
    n_h = len(model.hinges)
    for ns, tip in poses.items():
        row, theta = hub.get(ns), angles.get(ns)
        if row is None or theta is None or len(theta) != n_h:
            continue
        t.append(ns / 1e9)
        y.append(tip_deflection_from_poses(model, row[1:4], row[4:8], tip, theta))
    if not t:
        panel.note = f'{MISSING} (no ~/bars/poses with matching odometry and joint states)'
        return
    panel.series.append(Series('tip deflection (from ~/bars/poses)', np.array(t), np.array(y)))


# --------------------------------------------------------------------------- reading and drawing

def read_run(path):
    """Return the :class:`Run` of ``path``: an MCAP recording (by its magic) or a batch CSV.

    Raises:
        PlotInputError: the file is missing, of neither kind, or lacks what a run has.
    """
    p = Path(path)
    if not p.exists():
        raise PlotInputError(f'no such file: {p}')
    if p.is_dir():
        return read_mcap_run(p)
    from flex_deploy_sim.studies.common import file_head
    if file_head(p, len(MCAP_MAGIC), PlotInputError) == MCAP_MAGIC:
        return read_mcap_run(p)
    if p.suffix.lower() == '.mcap':
        raise PlotInputError(f'{p}: not an MCAP file (no MCAP magic at its start)')
    return read_csv_run(p)


def build_figure(run, figure=None):
    """Return the matplotlib ``Figure`` of a run: one panel per :data:`PANELS` entry.

    ``run``: a :class:`Run` or a path (read with :func:`read_run`). ``figure``: a Figure to
    draw on (e.g. one made by ``pyplot.figure`` for ``--show``); default a new Figure on the
    ``Agg`` canvas, not registered with pyplot. Panels share the time axis [s]; a panel
    without curves shows its note (e.g. 'not in this recording').
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not isinstance(run, Run):
        run = read_run(run)
    if figure is None:
        figure = Figure(figsize=FIGSIZE, layout='constrained')
        FigureCanvasAgg(figure)
    axes = figure.subplots(len(run.panels), 1, sharex=True, squeeze=False)[:, 0]
    t_max = max((float(np.nanmax(s.t)) for p in run.panels for s in p.series if len(s.t)),
                default=1.0)
    for ax, panel in zip(axes, run.panels):
        for s in panel.series:
            if s.marker:
                ax.plot(s.t, s.y, s.marker, label=s.label, markersize=3.0)
            else:
                ax.plot(s.t, s.y, label=s.label, linewidth=1.0)
        ax.set_ylabel(panel.ylabel)
        ax.grid(True, linewidth=0.3)
        if panel.series:
            if len(panel.series) > 1 or panel.key == 'tip_deflection' or run.kind == 'mcap':
                ax.legend(loc='best', fontsize='small')
            if panel.note:
                ax.set_title(panel.note, fontsize='x-small', color='0.4', loc='left')
        else:
            ax.text(0.5, 0.5, panel.note or MISSING, transform=ax.transAxes, ha='center',
                    va='center', color='0.4', wrap=True)
            ax.set_yticks([])
    axes[-1].set_xlabel(TIME_LABEL)
    axes[-1].set_xlim(0.0, t_max if t_max > 0 else 1.0)
    figure.suptitle(run.title)
    return figure


def default_output(path):
    """Return the PNG written when no ``--out`` is given: the run's path with ``.png``."""
    return Path(path).with_suffix('.png')


def _cmd_plot(args):
    try:
        run = read_run(args.run)
    except PlotInputError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    out = args.out if args.out or args.show else default_output(args.run)
    if out:
        fig = build_figure(run)
        try:
            fig.savefig(out, dpi=args.dpi)
        except (OSError, ValueError) as exc:
            print(f'error: cannot write {out}: {exc}', file=sys.stderr)
            return EXIT_BAD_INPUT
        print(f'figure written to {out}')
    if args.show:
        import matplotlib
        import matplotlib.pyplot as plt

        backend = matplotlib.get_backend().lower()
        if backend in ('agg', 'pdf', 'ps', 'svg', 'cairo', 'template', 'pgf'):
            print(f'error: --show needs a display (matplotlib chose the non-interactive '
                  f'{backend!r} backend); write the figure with --out FILE.png instead',
                  file=sys.stderr)
            return EXIT_BAD_INPUT
        build_figure(run, plt.figure(figsize=FIGSIZE, layout='constrained'))
        plt.show()
    return 0


def _dpi(text):
    value = float(text)
    if not (math.isfinite(value) and 10.0 <= value <= 1000.0):
        raise ValueError(text)
    return value


def add_parser(subparsers):
    """Register the ``plot`` sub-command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        'plot', help='plot a run (batch CSV or MCAP recording) as one PNG figure',
        description='Draw a run: hub angle, hinge angles and drive torques, tip deflection, '
                    'angular momentum and energy against time, one labelled panel each. '
                    'Panels a recording lacks say "not in this recording".')
    p.add_argument('run', metavar='RUN.csv|RUN.mcap',
                   help='the CSV of simulate --csv, or an MCAP of sim_node / simulate --mcap')
    p.add_argument('--out', metavar='FILE.png',
                   help='write the figure here (default: RUN with .png, unless --show)')
    p.add_argument('--show', action='store_true',
                   help="open the figure in matplotlib's interactive backend (needs a display)")
    p.add_argument('--dpi', type=_dpi, default=100.0, help='resolution of the PNG; default 100')
    p.set_defaults(func=_cmd_plot)
    return p
