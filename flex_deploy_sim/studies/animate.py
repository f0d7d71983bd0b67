"""``animate``: a GIF or MP4 of a run, the hub and the bars as they move and deform.

``python -m flex_deploy_sim animate RUN.mcap|SCENARIO --out FILE.gif|FILE.mp4`` draws, frame
by frame, the hub (a square of side 0.1 times the total bar length, as the node's markers
draw it, turning with the hub) and every bar as a line through its nodes, with the time and
the hub angle. The view is the plane normal to the deployment axis at t = 0 (``--view
deploy``, the default: the plane the report's deployments move in) or a plane of the world
frame (``xy``, ``xz``, ``yz``), centred on the hub when there is one.

- From a recording (an MCAP of ``sim_node`` or ``simulate --mcap``, or its bag folder) it
  draws the recorded bar node poses (``~/bars/poses``) with the hub pose of ``~/hub/odometry``
  and the hinge angles of ``~/joint_states`` at the same stamps, in the recording's world
  frame (N, or the orbit frame O in orbit).
- From a scenario (a file or a bundled name, with ``--set`` overrides) it runs the
  simulation through the ``Simulation`` façade and draws its states, in N.

``--scale S`` magnifies the elastic deformation: each node is drawn at ``x_rigid + S (x -
x_rigid)``, where ``x_rigid`` is where a rigid structure with the same hub pose and hinge
angles puts it (``fem.model.RigidPose``, the reference of the tip deflection). It needs a
hub and, for a recording, its scenario metadata; 1 (the default) draws the poses as they are.
A batch CSV holds no node positions and is refused with the reason.

GIFs are written with Pillow (matplotlib's ``PillowWriter``), MP4s with the ffmpeg binary
that ``imageio-ffmpeg`` ships (``FFMpegWriter``; an optional dependency, named when missing).
"""

from dataclasses import dataclass
import math
from pathlib import Path
import sys

import numpy as np

from flex_deploy_sim.errors import FlexDeployError

EXIT_BAD_INPUT = 1
VIEWS = ('deploy', 'xy', 'xz', 'yz')
BAR_COLOURS = ('#1f5fbf', '#d9620b', '#2a9d3c', '#9b3fbf', '#b8860b')
"""Bar k is drawn in colour k modulo 5, narrower from the hub outward (folded bars show)."""
HUB_COLOUR = '#7f7f7f'
LIMITS = {'frames': (2, 5000), 'fps': (1, 60), 'dpi': (20, 600), 'size': (50, 4000)}
MAX_SCALE = 1e6


class AnimateInputError(FlexDeployError, ValueError):
    """The input of ``animate`` cannot be drawn (the message says why)."""


@dataclass
class Frame:
    """One drawn instant: positions in the world frame W [m] (N, or O for an orbit recording).

    ``hub_position_W`` (3,) and ``dcm_WB`` (3, 3): the hub pose (None without a hub);
    ``nodes_W`` (n, 3): every bar node, bar by bar, root to tip; ``hinge_angles`` [rad];
    ``hub_angle`` [rad] about the deployment axis (NaN without a hub).
    """

    t: float
    hub_position_W: np.ndarray
    dcm_WB: np.ndarray
    nodes_W: np.ndarray
    hinge_angles: np.ndarray
    hub_angle: float


@dataclass
class Movie:
    """The frames of a run and what draws them.

    ``model``: the ``Model`` (None for a recording without scenario metadata);
    ``bar_sizes``: nodes per bar, in the order of ``Frame.nodes_W``; ``title``: the
    scenario's name; ``world``: the world frame's name ('N' or 'O').
    """

    frames: list
    model: object
    bar_sizes: list
    title: str
    world: str


# --------------------------------------------------------------------------- the frames

def frames_from_scenario(scenario, overrides=(), n_frames=100):
    """Return the :class:`Movie` of running ``scenario`` (``n_frames`` instants, 0 to end).

    The instants are the solver steps nearest to ``k duration / (n_frames - 1)``.
    """
    from flex_deploy_sim.fem.rotations import dcm_from_quat
    from flex_deploy_sim.simulation import Simulation

    sim = Simulation(scenario, list(overrides))
    model = sim.model
    n_steps = sim.steps_for(sim.scenario.duration)
    wanted = sorted({round(k * n_steps / (n_frames - 1)) for k in range(n_frames)})
    has_hub = model.scenario.hub is not None
    frames = []
    for n in wanted:
        while sim.n_steps < n:
            sim.advance()
        obs = sim.observe()
        frames.append(Frame(
            t=float(obs.t), hub_position_W=np.array(obs.hub_position_N) if has_hub else None,
            dcm_WB=dcm_from_quat(np.asarray(obs.hub_quat_NB)) if has_hub else None,
            nodes_W=np.array(obs.node_positions_N, dtype=float),
            hinge_angles=np.array(obs.hinge_angles, dtype=float),
            hub_angle=float(obs.hub_angle) if has_hub else math.nan))
    return Movie(frames, model, [int(n.size) for n in model.bar_nodes],
                 sim.scenario.name, 'N')


def frames_from_recording(path, n_frames=100):
    """Return the :class:`Movie` of an MCAP recording (at most ``n_frames`` of its samples).

    A frame is a ``~/bars/poses`` stamp that ``~/hub/odometry`` and ``~/joint_states`` also
    carry (without a hub: the poses alone). Raises AnimateInputError when the recording has
    no poses.
    """
    from rclpy.serialization import deserialize_message

    from flex_deploy_sim.errors import RecordingError
    from flex_deploy_sim.fem.rotations import dcm_from_quat
    from flex_deploy_sim.recording import recorder
    from flex_deploy_sim.ros.replay import message_class
    from flex_deploy_sim.studies.plot import (_mcap_file, _scenario_model,
                                              hub_angle_from_attitudes, PlotInputError)

    try:
        path = _mcap_file(path)
    except PlotInputError as exc:
        raise AnimateInputError(str(exc)) from None
    suffixes = ('/hub/odometry', '/bars/poses', '/joint_states')
    rows = {s: {} for s in suffixes}
    chosen = {}
    classes = {}
    try:
        meta = recorder.read_metadata(path)
        name, model, why = _scenario_model(meta)
        for topic, msg_type, log_ns, data, _ in recorder.read_messages(path):
            suffix = next((s for s in suffixes if topic.endswith(s)), None)
            if suffix is None or chosen.setdefault(suffix, topic) != topic:
                continue
            if msg_type not in classes:
                classes[msg_type] = message_class(msg_type)
            rows[suffix][int(log_ns)] = deserialize_message(data, classes[msg_type])
    except RecordingError as exc:
        raise AnimateInputError(str(exc)) from None
    world = 'O' if model is not None and model.scenario.orbit is not None else 'N'
    poses, odometry, joints = (rows[s] for s in ('/bars/poses', '/hub/odometry',
                                                 '/joint_states'))
    if not poses:
        raise AnimateInputError(
            f'{path}: no messages on ~/bars/poses (topics recorded: '
            f'{", ".join(sorted(chosen.values())) or "none of the node"}); expected a '
            'recording of sim_node or simulate --mcap')
    has_hub = bool(odometry) and (model is None or model.scenario.hub is not None)
    stamps = sorted(ns for ns in poses if not has_hub or (ns in odometry and ns in joints))
    if not stamps:
        raise AnimateInputError(f'{path}: no ~/bars/poses stamp is also on ~/hub/odometry '
                                'and ~/joint_states')
    pick = np.unique(np.round(np.linspace(0, len(stamps) - 1, min(n_frames, len(stamps)))))
    stamps = [stamps[int(k)] for k in pick]
    axis_B = model.deploy_axis_B if model is not None else np.array([0.0, 0.0, 1.0])
    quats = []
    frames = []
    for ns in stamps:
        nodes = np.array([[p.position.x, p.position.y, p.position.z]
                          for p in poses[ns].poses], dtype=float)
        hub_position = dcm = None
        if has_hub:
            pose = odometry[ns].pose.pose
            q = [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
            quats.append(q)
            hub_position = np.array([pose.position.x, pose.position.y, pose.position.z])
            dcm = dcm_from_quat(np.asarray(q, dtype=float))
        angles = np.array(joints[ns].position, dtype=float) if ns in joints else np.zeros(0)
        frames.append(Frame(ns * 1e-9, hub_position, dcm, nodes, angles, math.nan))
    if has_hub:
        for frame, angle in zip(frames, hub_angle_from_attitudes(np.array(quats), axis_B)):
            frame.hub_angle = float(angle)
    if model is not None and sum(int(n.size) for n in model.bar_nodes) == len(frames[0].nodes_W):
        sizes = [int(n.size) for n in model.bar_nodes]
    else:
        sizes = [len(frames[0].nodes_W)]
        model = None                    # its nodes are not the recording's: draw as recorded
    return Movie(frames, model, sizes, name or Path(path).stem, world)


def scaled_nodes(movie, frame, scale):
    """Return the frame's nodes with the elastic deformation magnified ``scale`` times.

    ``x_rigid + scale (x - x_rigid)`` (module docstring); ``scale`` 1 returns the nodes.
    """
    if scale == 1.0:
        return frame.nodes_W
    from flex_deploy_sim.fem.model import RigidPose
    d_B = RigidPose(movie.model)(frame.hinge_angles)[0][np.concatenate(movie.model.bar_nodes)]
    rigid = frame.hub_position_W + d_B @ frame.dcm_WB.T
    return rigid + scale * (frame.nodes_W - rigid)


# --------------------------------------------------------------------------- drawing

def view_basis(movie, view):
    """Return the (2, 3) rows of the drawing plane's unit vectors in W (module docstring)."""
    eye = np.eye(3)
    if view != 'deploy':
        return eye[['xyz'.index(view[0]), 'xyz'.index(view[1])]]
    first = movie.frames[0]
    if movie.model is None or first.dcm_WB is None:
        return eye[:2]
    normal = first.dcm_WB @ np.asarray(movie.model.deploy_axis_B, dtype=float)
    normal = normal / np.linalg.norm(normal)
    seed = eye[int(np.argmin(np.abs(normal)))]
    u = seed - normal * (seed @ normal)
    u = u / np.linalg.norm(u)
    return np.array([u, np.cross(normal, u)])


def _hub_corners(movie, frame, basis, half):
    """Return the hub square's corners (5, 2), closed, projected on ``basis``."""
    axis_B = (np.asarray(movie.model.deploy_axis_B, dtype=float) if movie.model is not None
              else np.array([0.0, 0.0, 1.0]))
    seed = np.eye(3)[int(np.argmin(np.abs(axis_B)))]
    a = seed - axis_B * (seed @ axis_B)
    a = a / np.linalg.norm(a)
    b = np.cross(axis_B, a)
    corners_B = np.array([a + b, -a + b, -a - b, a - b, a + b]) * half
    return (corners_B @ frame.dcm_WB.T) @ basis.T


class Drawing:
    """A matplotlib figure of a movie that draws any of its frames (``draw(k)``).

    ``size`` [in], ``dpi``; ``scale``: the deformation factor (:func:`scaled_nodes`).
    ``ax``: the axes (data coordinates in m, relative to the hub centre when there is one).
    """

    def __init__(self, movie, scale=1.0, view='deploy', size=(5.0, 5.0), dpi=100):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.movie = movie
        self.scale = float(scale)
        self.basis = view_basis(movie, view)
        self.points = [self._projected(frame) for frame in movie.frames]
        total = float(sum(movie.model.bar_lengths)) if movie.model is not None else max(
            float(np.ptp(self.points[0], axis=0).max()), 1.0)
        self.half_hub = 0.05 * total
        self.fig = Figure(figsize=size, dpi=dpi)
        FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes([0.17, 0.11, 0.78, 0.76])
        every = np.concatenate(self.points + [np.array([[-self.half_hub, -self.half_hub],
                                                        [self.half_hub, self.half_hub]])])
        low, high = every.min(axis=0), every.max(axis=0)
        centre, span = 0.5 * (low + high), 1.08 * float((high - low).max()) + 1e-9
        self.ax.set_xlim(centre[0] - 0.5 * span, centre[0] + 0.5 * span)
        self.ax.set_ylim(centre[1] - 0.5 * span, centre[1] + 0.5 * span)
        self.ax.set_aspect('equal')
        axes = ('u', 'v') if view == 'deploy' else tuple(view)
        origin = 'from the hub centre' if movie.frames[0].hub_position_W is not None else ''
        self.ax.set_xlabel(f'{axes[0]} [m] {origin}'.strip())
        self.ax.set_ylabel(f'{axes[1]} [m]')
        self.ax.grid(True, linewidth=0.3)
        starts = np.cumsum([0] + movie.bar_sizes[:-1])
        self.bars = [self.ax.plot([], [], '-', color=BAR_COLOURS[k % len(BAR_COLOURS)],
                                  linewidth=max(3.5 - 1.0 * k, 1.5), marker='o',
                                  markevery=[-1], markersize=4.0)[0]
                     for k in range(len(starts))]
        self.slices = [slice(int(s), int(s) + n) for s, n in zip(starts, movie.bar_sizes)]
        self.hub = self.ax.fill([0.0], [0.0], color=HUB_COLOUR)[0]
        self.text = self.ax.set_title('', fontsize=9, loc='left')
        scale_note = f', deformation x{self.scale:g}' if self.scale != 1.0 else ''
        self.fig.suptitle(f'{movie.title} (world frame {movie.world}{scale_note})',
                          fontsize=10)

    def _projected(self, frame):
        nodes = scaled_nodes(self.movie, frame, self.scale)
        if frame.hub_position_W is not None:
            nodes = nodes - frame.hub_position_W
        return nodes @ self.basis.T

    def draw(self, k):
        """Draw frame ``k``; return its projected nodes (n, 2) in data coordinates [m]."""
        frame = self.movie.frames[k]
        points = self.points[k]
        for line, rows in zip(self.bars, self.slices):
            line.set_data(points[rows, 0], points[rows, 1])
        if frame.dcm_WB is not None:
            self.hub.set_xy(_hub_corners(self.movie, frame, self.basis, self.half_hub))
            self.hub.set_visible(True)
        else:
            self.hub.set_visible(False)
        angle = ('' if math.isnan(frame.hub_angle) else
                 f'   hub angle {frame.hub_angle:+.4f} rad ({math.degrees(frame.hub_angle):+.2f} '
                 'deg)')
        self.text.set_text(f't = {frame.t:.2f} s{angle}')
        return points

    def image(self, k):
        """Return frame ``k`` rendered as an RGBA array (rows from the top)."""
        self.draw(k)
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba()).copy()

    def pixel(self, point):
        """Return the (column, row) of a data point in :meth:`image`'s array."""
        x, y = self.ax.transData.transform(np.asarray(point, dtype=float))
        height = self.fig.canvas.get_width_height()[1]
        return int(round(x)), int(round(height - y))


def write_movie(drawing, out, fps=20):
    """Write every frame of ``drawing`` to ``out`` (.gif or .mp4); return the frame count.

    Raises AnimateInputError for another suffix or an MP4 without imageio-ffmpeg.
    """
    from matplotlib import animation

    suffix = Path(out).suffix.lower()
    if suffix == '.gif':
        writer = animation.PillowWriter(fps=fps)
    elif suffix == '.mp4':
        try:
            import imageio_ffmpeg
        except ImportError:
            raise AnimateInputError('an MP4 needs the imageio-ffmpeg package (pip install '
                                    'imageio-ffmpeg); a .gif needs nothing more') from None
        import matplotlib
        matplotlib.rcParams['animation.ffmpeg_path'] = imageio_ffmpeg.get_ffmpeg_exe()
        writer = animation.FFMpegWriter(fps=fps, codec='libx264',
                                        extra_args=['-pix_fmt', 'yuv420p'])
    else:
        raise AnimateInputError(f'--out {out}: the suffix must be .gif or .mp4')
    with writer.saving(drawing.fig, str(out), drawing.fig.dpi):
        for k in range(len(drawing.movie.frames)):
            drawing.draw(k)
            writer.grab_frame()
    return len(drawing.movie.frames)


# --------------------------------------------------------------------------- the command

def _is_recording(source):
    """Return True if ``source`` is an MCAP file (by its magic) or a folder; refuse a CSV."""
    from flex_deploy_sim.recording.scan import MAGIC

    p = Path(source)
    if p.is_dir():
        return True
    if not p.exists():
        return False                    # a bundled scenario name (or a missing file)
    from flex_deploy_sim.studies.common import file_head
    if file_head(p, len(MAGIC), AnimateInputError) == MAGIC:
        return True
    if p.suffix.lower() == '.csv':
        raise AnimateInputError(f'{p}: a batch CSV holds no node positions; animate the '
                                'MCAP of the run (simulate --mcap) or its scenario')
    return False


def _check_output(out):
    """Refuse ``--out`` before any work: a suffix other than .gif or .mp4, a missing folder."""
    path = Path(out)
    if path.suffix.lower() not in ('.gif', '.mp4'):
        raise AnimateInputError(f'--out {out}: the suffix must be .gif or .mp4')
    folder = path.parent if str(path.parent) else Path('.')
    if not folder.is_dir():
        raise AnimateInputError(f'--out {out}: the folder {str(folder)!r} does not exist')


def _bounded(name, value, kind=int):
    low, high = LIMITS[name]
    if not low <= value <= high:
        raise AnimateInputError(f'--{name} must be in {low}..{high}, got {value}')
    return kind(value)


def _cmd_animate(args):
    from flex_deploy_sim.studies.common import os_reason

    try:
        n_frames = _bounded('frames', args.frames)
        fps = _bounded('fps', args.fps)
        dpi = _bounded('dpi', args.dpi)
        pixels = _bounded('size', args.size)
        if not (math.isfinite(args.scale) and 0.0 <= args.scale <= MAX_SCALE):
            raise AnimateInputError(f'--scale must be a finite number in [0, {MAX_SCALE:g}], '
                                    f'got {args.scale!r}')
        _check_output(args.out)
        if _is_recording(args.source):
            if args.set:
                raise AnimateInputError('--set applies to a scenario, not to a recording')
            movie = frames_from_recording(args.source, n_frames)
        else:
            movie = frames_from_scenario(args.source, args.set, n_frames)
        if args.scale != 1.0 and (movie.model is None or movie.frames[0].dcm_WB is None):
            raise AnimateInputError('--scale needs a hub and the scenario (a recording without '
                                    'scenario metadata, or a structure without a hub, is '
                                    'drawn as it is: --scale 1)')
        size = pixels / dpi
        drawing = Drawing(movie, args.scale, args.view, (size, size), dpi)
        count = write_movie(drawing, args.out, fps)
    except FlexDeployError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f'error: cannot write {args.out}: {os_reason(exc)}', file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f'[animate] wrote {count} frames ({movie.frames[0].t:g} to {movie.frames[-1].t:g} s '
          f'of {movie.title}) to {args.out}')
    return 0


def add_parser(subparsers):
    """Register the ``animate`` sub-command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        'animate', help='a GIF or MP4 of a run: the hub and the bars moving and deforming',
        description='Draw a recording (MCAP of sim_node or simulate --mcap) or a scenario '
                    '(run here) frame by frame: the hub, the bars, the time and the hub angle.')
    p.add_argument('source', metavar='RUN.mcap|SCENARIO',
                   help='an MCAP recording (or its bag folder), or a scenario file or bundled '
                        'name')
    p.add_argument('--out', required=True, metavar='FILE.gif|FILE.mp4',
                   help='the animation to write (GIF by Pillow, MP4 by imageio-ffmpeg)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override a scenario key (a scenario only; repeatable)')
    p.add_argument('--scale', type=float, default=1.0,
                   help='magnify the elastic deformation this many times (default 1)')
    p.add_argument('--frames', type=int, default=100,
                   help='frames, evenly spread over the run (default 100; 2..5000)')
    p.add_argument('--fps', type=int, default=20, help='frames per second (default 20)')
    p.add_argument('--dpi', type=int, default=100, help='dots per inch (default 100)')
    p.add_argument('--size', type=int, default=500, help='width and height [px] (default 500)')
    p.add_argument('--view', choices=VIEWS, default='deploy',
                   help='drawing plane: normal to the deployment axis (default) or a plane '
                        'of the world frame')
    p.set_defaults(func=_cmd_animate)
