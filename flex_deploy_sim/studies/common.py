"""What the study sub-commands share: running one into a folder and saying what it wrote."""

import sys
import time

from flex_deploy_sim.errors import FlexDeployError


def study_command(tag, study, outputs):
    """Return the ``func`` of a ``study`` sub-command.

    Args:
        tag: the study's name in the progress lines (``part1``).
        study: ``study(out_dir, quick=...)``, which writes the study into ``out_dir``.
        outputs: what it writes, for the closing line.

    The returned function runs ``study(args.out, quick=args.quick)`` and returns 0, or prints
    ``error: ...`` on stderr and returns 1 on a ``FlexDeployError`` (as ``simulate`` does).
    """
    def run(args):
        start = time.perf_counter()
        try:
            study(args.out, quick=args.quick)
        except FlexDeployError as exc:
            print(f'error: {exc}', file=sys.stderr)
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
