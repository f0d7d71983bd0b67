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
