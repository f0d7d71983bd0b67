"""The ``animate`` command: frames from a scenario and from a recording, pixels, files, errors.

The scenario is Case 1 cut down to one element per bar, dt = 0.5 s and 60 s (the outer bar
unfolds from lying on the inner one). Checks:

- the frames hold the simulation's own node positions (an independent run through the
  façade, equal bit for bit), and a recording of the same run gives the same frames (the
  poses are float64 in the file: equal to 1e-12 m);
- the drawn pixels: at every frame, the pixel where the axes' transform puts each bar's tip
  has that bar's colour (within 3 px, as the line is antialiased), and the hub is drawn
  grey at the centre;
- ``--scale`` magnifies the deformation: a rigid model is unchanged by it (1e-9 m), an
  elastic one is offset from its rigid pose exactly ``scale`` times as far (1e-9 relative);
- the GIF holds the frames (read back with Pillow), the MP4 starts with its ``ftyp`` box;
- refusals: a CSV, a FIFO, ``--scale`` without a hub, an unknown suffix, out-of-range
  options, each one line and exit code 1.
"""

import os

from matplotlib.colors import to_rgb
import numpy as np
from PIL import Image
import pytest

from flex_deploy_sim.fem.rotations import dcm_from_quat
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies import animate, cli
from flex_deploy_sim.studies.batch import stream_batch

CASE = 'case1_2bar_L1_iratio5'
SMALL = ['bars[0].elements=1', 'bars[1].elements=1', 'solver.dt=0.5', 'duration=60.0']
FRAMES = 7


@pytest.fixture(scope='module')
def movie():
    return animate.frames_from_scenario(CASE, SMALL, FRAMES)


def test_frames_are_the_simulations_states(movie):
    """Frame k is the state at the step nearest k T / (n - 1), as the façade gives it."""
    sim = Simulation(CASE, SMALL)
    steps = [round(k * 120 / (FRAMES - 1)) for k in range(FRAMES)]      # 60 s / 0.5 s
    assert [f.t for f in movie.frames] == [0.5 * n for n in steps]
    for frame, n in zip(movie.frames, steps):
        while sim.n_steps < n:
            sim.advance()
        obs = sim.observe()
        assert np.array_equal(frame.nodes_W, obs.node_positions_N)
        assert np.array_equal(frame.hub_position_W, obs.hub_position_N)
        assert np.array_equal(frame.dcm_WB, dcm_from_quat(np.asarray(obs.hub_quat_NB)))
        assert frame.hub_angle == obs.hub_angle
    assert movie.bar_sizes == [3, 3]


def test_a_recording_gives_the_same_frames(movie, tmp_path):
    """A ``simulate --mcap`` of the run: every sample a frame, these equal to the run's."""
    path = tmp_path / 'run.mcap'
    stream_batch(CASE, SMALL, quiet=True, mcap_path=path)
    recorded = animate.frames_from_recording(path, 1000)
    by_time = {round(f.t, 6): f for f in recorded.frames}
    assert recorded.world == 'N' and recorded.bar_sizes == movie.bar_sizes
    for frame in movie.frames:
        other = by_time[round(frame.t, 6)]
        assert np.max(np.abs(other.nodes_W - frame.nodes_W)) <= 1e-12
        assert np.max(np.abs(other.dcm_WB - frame.dcm_WB)) <= 1e-12
        assert np.array_equal(other.hinge_angles, frame.hinge_angles)
        assert other.hub_angle == pytest.approx(frame.hub_angle, abs=1e-12)


def _near(image, pixel, colour, radius=3, tol=0.12):
    """Return True if a pixel within ``radius`` of ``pixel`` has ``colour`` (RGB in 0..1)."""
    col, row = pixel
    patch = image[max(row - radius, 0):row + radius + 1, max(col - radius, 0):col + radius + 1,
                  :3] / 255.0
    return bool(np.min(np.linalg.norm(patch - np.array(colour), axis=2)) <= tol)


def test_every_bar_tip_is_drawn_where_its_pose_puts_it(movie):
    """At each frame, bar k's colour at the pixel of its tip, the hub's grey inside the hub."""
    drawing = animate.Drawing(movie, size=(4.0, 4.0), dpi=80)
    moved = 0
    for k in range(FRAMES):
        image = drawing.image(k)
        points = drawing.points[k]
        ends = np.cumsum(movie.bar_sizes) - 1
        for bar, end in enumerate(ends):
            colour = to_rgb(animate.BAR_COLOURS[bar])
            assert _near(image, drawing.pixel(points[end]), colour), (k, bar)
        grey = to_rgb(animate.HUB_COLOUR)          # inside the hub square, off the bars
        assert any(_near(image, drawing.pixel(0.6 * c), grey, radius=1)
                   for c in drawing.hub.get_xy()[:4])
        moved += not np.allclose(points[-1], drawing.points[0][-1])
    assert moved == FRAMES - 1                   # the outer tip moves from frame to frame
    # Frame 0: folded, the outer tip (node 5) back at the hinge-free end near the hub.
    first = drawing.points[0]
    assert np.linalg.norm(first[-1]) < 0.2 * np.linalg.norm(first[2])


def test_scale_magnifies_only_the_deformation(movie):
    """Rigid bars: unchanged at any scale; elastic: offset from rigid scaled exactly."""
    rigid = animate.frames_from_scenario(CASE, SMALL + ['model=rigid'], 3)
    for frame in rigid.frames:
        assert np.max(np.abs(animate.scaled_nodes(rigid, frame, 50.0) - frame.nodes_W)) <= 1e-9
    frame = movie.frames[3]
    once = animate.scaled_nodes(movie, frame, 1.0)
    assert once is frame.nodes_W
    reference = animate.scaled_nodes(movie, frame, 0.0)          # the rigid pose itself
    ten = animate.scaled_nodes(movie, frame, 10.0)
    offset = np.linalg.norm(frame.nodes_W - reference, axis=1)
    assert offset.max() > 1e-3                                   # it does deform
    assert np.allclose(np.linalg.norm(ten - reference, axis=1), 10.0 * offset, rtol=1e-9,
                       atol=1e-12)


def test_gif_and_mp4_are_written(movie, tmp_path, capsys):
    """The GIF holds one image per frame at the asked size; the MP4 is an ISO media file."""
    drawing = animate.Drawing(movie, size=(2.0, 2.0), dpi=60)
    gif = tmp_path / 'run.gif'
    assert animate.write_movie(drawing, gif, fps=10) == FRAMES
    with Image.open(gif) as image:
        assert image.n_frames == FRAMES and image.size == (120, 120)
    mp4 = tmp_path / 'run.mp4'
    assert cli.main(['animate', CASE, '--out', str(mp4), '--frames', '4', '--size', '96',
                     '--dpi', '48'] + [a for s in SMALL for a in ('--set', s)]) == 0
    assert mp4.read_bytes()[4:8] == b'ftyp'
    assert 'wrote 4 frames' in capsys.readouterr().out


@pytest.mark.parametrize('args, message', [
    (['{tmp}/run.csv'], 'a batch CSV holds no node positions'),
    (['{tmp}/fifo'], 'it is a FIFO (named pipe), not a regular file'),
    (['flying_spaghetti', '--scale', '5'], '--scale needs a hub and the scenario'),
    ([CASE, '--frames', '1'], '--frames must be in 2..5000, got 1'),
    ([CASE, '--scale', 'nan'], '--scale must be a finite number'),
    ([CASE, '--out-suffix', '/missing/x.gif'], "the folder '{tmp}/out/missing' does not exist"),
    ([CASE, '--set', 'duration=1', '--frames', '2', '--out-suffix', '.avi'],
     'the suffix must be .gif or .mp4'),
])
def test_bad_input_is_one_line_and_exit_1(tmp_path, capsys, args, message):
    (tmp_path / 'run.csv').write_text('t,hub_angle\n0,0\n')
    os.mkfifo(tmp_path / 'fifo')
    argv = [a.format(tmp=tmp_path) for a in args]
    out = str(tmp_path / 'out.gif')
    if '--out-suffix' in argv:
        i = argv.index('--out-suffix')
        out = str(tmp_path / f'out{argv[i + 1]}')
        del argv[i:i + 2]
    assert cli.main(['animate', *argv, '--out', out]) == 1
    err = capsys.readouterr().err
    assert err.startswith('error: ') and message.format(tmp=tmp_path) in err
    assert err.count('\n') == 1
