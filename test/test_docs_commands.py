"""Every command the README and the tutorial show runs as written.

Each fenced ``bash`` block of ``README.md`` and ``docs/tutorial.md`` is run with ``bash -e``
in one scratch directory per page (the tutorial's blocks build on each other), with the
venv's ``python`` first on ``PATH``, as a reader who activated the venv runs them. A block
preceded by a ``<!-- not run: REASON -->`` line is skipped; the reasons allowed are a real
ROS install, the test suite itself, or a command run by another test (named). Where a page
says what a command prints, the stable part is checked here.
"""

import os
from pathlib import Path
import re
import subprocess
import sys

from domains import domain_id
import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r'((?:<!-- not run:[^>]*-->\n)?)```bash\n(.*?)```', re.S)
DOMAIN_ID = domain_id(10, 3)
ALLOWED_REASONS = ('needs a real ROS 2 Jazzy install', 'the test suite itself',
                   'test/test_docs_commands.py')


def blocks(page):
    """Return ``[(skip reason or None, script)]`` of a page's ``bash`` blocks."""
    text = (ROOT / page).read_text(encoding='utf-8')
    out = []
    for mark, body in BLOCK.findall(text):
        reason = re.sub(r'^<!-- not run:\s*|\s*-->\s*$', '', mark.strip()) or None
        out.append((reason, body))
    return out


def _env():
    env = dict(os.environ)
    bin_dir = str(Path(sys.executable).parent)
    env.update(PATH=bin_dir + os.pathsep + env.get('PATH', ''), PYTHONPATH=str(ROOT),
               ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               MPLBACKEND='Agg')
    env.setdefault('AMENT_PREFIX_PATH', str(Path(sys.executable).parents[1]))
    return env


def _run(script, cwd, timeout=600):
    proc = subprocess.run(['bash', '-e', '-c', script], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f'{script}\nstdout:\n{proc.stdout[-3000:]}\n' \
                                 f'stderr:\n{proc.stderr[-3000:]}'
    return proc.stdout


@pytest.mark.parametrize('page', ['README.md', 'docs/tutorial.md'])
def test_every_skipped_block_says_why(page):
    """Only a real ROS install, the suite itself, or a command run here may be skipped."""
    found = blocks(page)
    assert found
    for reason, body in found:
        if reason is not None:
            assert any(r in reason for r in ALLOWED_REASONS), (reason, body)


def test_the_tutorial_runs_as_written(tmp_path):
    """Sections 1 to 6 in order: files, figures, the recorded and re-simulated deployment."""
    out = ''
    for reason, body in blocks('docs/tutorial.md'):
        assert reason is None, reason
        out += _run(body, tmp_path)
    t = tmp_path / 'tutorial'
    for name in ('boom.csv', 'boom.mcap', 'boom.png', 'boom.gif', 'boom_fast.png',
                 'sweep/summary.md', 'wings/wings.md', 'part1_strain.csv', 'deploy.mcap',
                 'resim.mcap', 'resim.png'):
        assert (t / name).stat().st_size > 0, name
    assert '3 runs, 3 ok, 0 failed' in (t / 'sweep' / 'summary.md').read_text()
    # The commanded hinge reached 1 rad (the summary of the recording says so).
    assert 'bar2_hinge is moving' in out
    assert re.search(r'bar2_hinge: final angle 1\.0000\d\d rad', out), out[-2000:]


def test_the_readme_commands_run_as_written(tmp_path):
    """The batch command block; and ``python3 dev.py run``, the main job (its summary)."""
    for reason, body in blocks('README.md'):
        if reason is None:
            _run(body, tmp_path)
    assert (tmp_path / 'case1.png').stat().st_size > 0
    out = subprocess.run([sys.executable, str(ROOT / 'dev.py'), 'run'], cwd=ROOT,
                         env=_env(), capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    text = out.stdout + out.stderr
    assert 'sim time 0 s to 200 s' in text and 'bar2_hinge: final angle 3.141593 rad' in text
    for line in text.splitlines():
        match = re.search(r'(runs/main_\S+\.(?:mcap|gif))', line)
        if match:
            (ROOT / match.group(1)).unlink(missing_ok=True)
