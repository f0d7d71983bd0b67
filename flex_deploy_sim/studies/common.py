"""What the study sub-commands share: running one into a folder and saying what it wrote."""

import errno
import os
from pathlib import Path
import stat
import sys
import tempfile
import time

from flex_deploy_sim.errors import FlexDeployError, RecordingError


def os_reason(exc):
    """Return the OS's reason of an OSError (``strerror``), or its text."""
    return (getattr(exc, 'strerror', None) or str(exc)) or type(exc).__name__


def open_for_writing(path, text=False):
    """Open ``path`` for writing (created or truncated) without waiting on a FIFO.

    A regular file, ``/dev/null`` or a FIFO that a process reads (``--csv >(gzip > x.gz)``)
    is opened as ``open(path, 'w')`` would; a FIFO that nobody reads, which would block the
    open for ever, raises OSError ``ENXIO`` with a reason saying so. ``text``: a text file
    (newline='', for csv), else binary and unbuffered.
    """
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NONBLOCK, 0o666)
    except OSError as exc:
        if exc.errno == errno.ENXIO:
            raise OSError(errno.ENXIO, 'it is a FIFO (named pipe) that no process reads',
                          str(path)) from None
        raise
    os.set_blocking(fd, True)
    if text:
        return open(fd, 'w', newline='', encoding='utf-8')
    return open(fd, 'wb', buffering=0)


def file_head(path, n, error):
    """Return the first ``n`` bytes of the regular file ``path``, or raise ``error(message)``.

    A FIFO or a device is refused without being opened (a FIFO would block the open,
    /dev/zero never ends); an unreadable file names the OS's reason.
    """
    from flex_deploy_sim.resources import file_kind

    mode = os.stat(path).st_mode
    if not stat.S_ISREG(mode):
        raise error(f'cannot read {path}: it is {file_kind(mode)}, not a regular file')
    try:
        with open(path, 'rb') as handle:
            return handle.read(n)
    except OSError as exc:
        raise error(f'cannot read {path}: {exc.strerror or exc}') from None


def prepare_output_dir(path, option='--out'):
    """Create the output folder ``path`` (with its parents), check it takes a file; return it.

    Raises:
        RecordingError: the folder cannot be created or written (read-only, a path under a
            regular file, a regular file in its place): one line naming the option, the path
            and the OS's reason.
    """
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix='.flex_deploy_sim_probe_', dir=out)
        os.close(fd)
        os.remove(probe)
    except OSError as exc:
        raise RecordingError(f'cannot write into the {option} folder {str(path)!r}: '
                             f'{os_reason(exc)}') from None
    return out


def study_command(tag, study, outputs):
    """Return the ``func`` of a ``study`` sub-command.

    Args:
        tag: the study's name in the progress lines (``part1``).
        study: ``study(out_dir, quick=...)``, which writes the study into ``out_dir``.
        outputs: what it writes, for the closing line.

    The returned function checks that ``args.out`` can be written (``prepare_output_dir``),
    runs ``study(args.out, quick=args.quick)`` and returns 0, or prints ``error: ...`` on
    stderr and returns 1 on a ``FlexDeployError`` (as ``simulate`` does) or a file that
    cannot be written on the way.
    """
    def run(args):
        start = time.perf_counter()
        try:
            prepare_output_dir(args.out)
            study(args.out, quick=args.quick)
        except FlexDeployError as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 1
        except OSError as exc:
            where = f' {exc.filename}' if getattr(exc, 'filename', None) else ''
            print(f'error: cannot write{where} (--out {args.out}): {os_reason(exc)}',
                  file=sys.stderr)
            return 1
        print(f'[{tag}] wrote {outputs} into {args.out} in '
              f'{time.perf_counter() - start:.0f} s')
        return 0
    return run


def save_small_png(fig, path, dpi=100, colours=64):
    """Save a matplotlib figure as a small PNG: ``dpi``, a ``colours``-colour palette.

    Line plots lose nothing visible to the palette; the files are a few tens of kB, small
    enough to commit (``docs/``).
    """
    import io

    from PIL import Image
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format='png')
    buf.seek(0)
    Image.open(buf).convert('RGB').quantize(colours).save(path, optimize=True)


def add_scenario_arguments(parser, set_help='override a scenario key by its dotted path, '
                           'e.g. model=rigid or bars[0].elements=8 (repeatable)'):
    """Add the ``SCENARIO`` argument and the repeatable ``--set KEY=VALUE`` to ``parser``."""
    parser.add_argument('scenario', help='scenario file path or bundled scenario name')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help=set_help)


def panel_grid(n, panel_size, margins):
    """Return ``(plt, fig, axes)``: a headless (Agg) figure of ``n`` panels in two columns.

    ``panel_size`` (width, height) [in] of one panel; ``margins`` (width, height) [in] added
    to the figure for the legend and titles; ``axes`` is (rows, cols), never squeezed.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(panel_size[0] * cols + margins[0],
                                                  panel_size[1] * rows + margins[1]),
                             squeeze=False)
    return plt, fig, axes
