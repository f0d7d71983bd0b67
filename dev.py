#!/usr/bin/env python3
"""Developer entry point of flex_deploy_sim: ``python3 dev.py run`` and ``python3 dev.py test``.

Both commands first make sure the environment is ready (standard library only, Python 3.11):

1. create the virtual environment ``.venv`` inside the checkout if it is missing;
2. ``pip install -r requirements.txt`` when requirements.txt changed since the last successful
   install (its sha256 is kept in ``.venv/.requirements.sha256``);
3. make the checkout importable from the venv (a ``.pth`` file in its site-packages);
4. set ``AMENT_PREFIX_PATH`` to the venv prefix for child processes, so that
   ``ament_index_python`` finds the ROS 2 packages installed from wheels.

Then ``run`` runs the main job (:func:`main_job`) and ``test`` runs the test suite with pytest
(extra arguments are passed to pytest); the exit code is the job's.
"""

import argparse
import hashlib
import os
from pathlib import Path
import subprocess
import sys
import time
import venv

ROOT = Path(__file__).resolve().parent
VENV = ROOT / '.venv'
REQUIREMENTS = ROOT / 'requirements.txt'
STAMP = VENV / '.requirements.sha256'
PTH_NAME = 'flex_deploy_sim_checkout.pth'
EXPECTED_PYTHON = (3, 11)


def say(message):
    """Print a progress line of dev.py."""
    print(f'[dev.py] {message}', flush=True)


def venv_python_path():
    """Return the path of the venv's Python interpreter."""
    if os.name == 'nt':
        return VENV / 'Scripts' / 'python.exe'
    return VENV / 'bin' / 'python'


def run_checked(cmd, **kwargs):
    """Run ``cmd`` (printing it) and raise SystemExit with its code if it fails."""
    say('$ ' + ' '.join(str(part) for part in cmd))
    result = subprocess.run([str(part) for part in cmd], **kwargs)
    if result.returncode != 0:
        say(f'command failed with exit code {result.returncode}')
        raise SystemExit(result.returncode)
    return result


def ensure_venv():
    """Create ``.venv`` (with pip) if it does not exist or has no interpreter."""
    if venv_python_path().exists():
        say(f'virtual environment: {VENV} (exists)')
        return
    if sys.version_info[:2] != EXPECTED_PYTHON:
        say('warning: requirements.txt is pinned for Python %d.%d, this is %d.%d'
            % (EXPECTED_PYTHON + sys.version_info[:2]))
    say(f'creating virtual environment {VENV} with {sys.executable}')
    venv.EnvBuilder(with_pip=True, clear=VENV.exists()).create(str(VENV))
    STAMP.unlink(missing_ok=True)


def requirements_digest():
    """Return the sha256 (hex) of requirements.txt."""
    return hashlib.sha256(REQUIREMENTS.read_bytes()).hexdigest()


def ensure_requirements(env):
    """Install requirements.txt into the venv unless it is unchanged since the last install."""
    digest = requirements_digest()
    if STAMP.exists() and STAMP.read_text().strip() == digest:
        say('requirements.txt unchanged since the last install: skipping pip')
        return
    say('installing requirements.txt into the virtual environment')
    run_checked([venv_python_path(), '-m', 'pip', 'install', '--disable-pip-version-check',
                 '-r', REQUIREMENTS], env=env, cwd=ROOT)
    STAMP.write_text(digest + '\n')
    say(f'recorded requirements.txt sha256 in {STAMP.relative_to(ROOT)}')


def site_packages(env):
    """Return the venv's site-packages directory (purelib)."""
    out = subprocess.run(
        [str(venv_python_path()), '-c', 'import sysconfig; print(sysconfig.get_path("purelib"))'],
        env=env, check=True, capture_output=True, text=True).stdout
    return Path(out.strip().splitlines()[-1])


def ensure_importable(env):
    """Make the checkout importable from the venv through a ``.pth`` file (idempotent)."""
    pth = site_packages(env) / PTH_NAME
    content = f'{ROOT}\n'
    if pth.exists() and pth.read_text() == content:
        say(f'checkout importable from the venv ({pth.name} present)')
        return
    pth.write_text(content)
    say(f'wrote {pth} -> {ROOT}')


def child_env():
    """Return the environment for child processes: AMENT_PREFIX_PATH is the venv prefix."""
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = str(VENV)
    env.pop('VIRTUAL_ENV', None)
    if env.pop('PYTHONPATH', None) is not None:
        say('ignoring PYTHONPATH of the calling shell (a sourced ROS install would mix '
            'Python versions)')
    return env


def ensure_environment():
    """Prepare the venv and return the environment for child processes."""
    if not REQUIREMENTS.is_file():
        say(f'missing {REQUIREMENTS}')
        raise SystemExit(1)
    env = child_env()
    ensure_venv()
    ensure_requirements(env)
    ensure_importable(env)
    say(f'AMENT_PREFIX_PATH={env["AMENT_PREFIX_PATH"]}')
    return env


def main_job(venv_python, env):
    """Run the main job with ``venv_python`` in ``env``; return its exit code.

    The simulation node on the default scenario (``config/sim_node.yaml``), as fast as
    possible, until the scenario's duration, recording everything to
    ``runs/main_<time>.mcap``; then a summary of the recording and its animation,
    ``runs/main_<time>.gif``.
    """
    scenario = 'case1_2bar_L1_iratio5'
    probe = subprocess.run(
        [str(venv_python), '-c', 'from flex_deploy_sim.scenario.loader import load_scenario; '
         f'print(load_scenario({scenario!r}).duration)'],
        env=env, cwd=ROOT, capture_output=True, text=True)
    if probe.returncode != 0:
        print(probe.stderr, file=sys.stderr)
        return probe.returncode
    duration = float(probe.stdout.strip())
    runs = ROOT / 'runs'
    runs.mkdir(exist_ok=True)
    path = runs / time.strftime('main_%Y%m%d_%H%M%S.mcap')
    cmd = [str(venv_python), '-m', 'flex_deploy_sim.ros.sim_node', '--ros-args',
           '--params-file', str(ROOT / 'config' / 'sim_node.yaml'),
           '-p', f'scenario:={scenario}', '-p', f'duration:={duration!r}',
           '-p', 'real_time_factor:=0.0', '-p', f'record_path:={path}']
    say(f'main job: sim_node on {scenario} to t = {duration:g} s, recording to {path}')
    say('$ ' + ' '.join(cmd))
    node_env = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    t0 = time.perf_counter()
    result = subprocess.run(cmd, env=node_env, cwd=ROOT)
    wall = time.perf_counter() - t0
    if result.returncode != 0:
        say(f'sim_node failed with exit code {result.returncode}')
        return result.returncode
    say(f'sim_node finished in {wall:.1f} s wall ({duration / wall:.1f}x real time)')
    code = subprocess.run([str(venv_python), '-m', 'flex_deploy_sim', 'summary', str(path)],
                          env=env, cwd=ROOT).returncode
    if code != 0:
        return code
    movie = path.with_suffix('.gif')
    say(f'drawing the recording into {movie} (deformation magnified 10 times)')
    return subprocess.run([str(venv_python), '-m', 'flex_deploy_sim', 'animate', str(path),
                           '--out', str(movie), '--scale', '10', '--size', '360',
                           '--dpi', '72'], env=env, cwd=ROOT).returncode


MAX_TEST_WORKERS = 2
"""The test suite's processes at most (``run_tests``): the node tests pace against wall time."""


def run_tests(venv_python, env, extra):
    """Run pytest (on ``test/`` unless ``extra`` names test paths); return its exit code."""
    extra = list(extra)
    names_paths = any(not arg.startswith('-') and (ROOT / arg.split('::')[0]).exists()
                      for arg in extra)
    cmd = [str(venv_python), '-m', 'pytest', '-q'] + ([] if names_paths else ['test']) + extra
    if not names_paths and not any(arg.startswith(('-n', '--numprocesses')) or 'xdist' in arg
                                   for arg in extra):
        # The whole suite on every core (pytest-xdist), a test file per worker at a time:
        # a file's module fixtures stay in one process, and test/domains.py keeps the
        # workers' ROS domains apart.
        workers = min(os.cpu_count() or 1, MAX_TEST_WORKERS)
        if workers > 1:
            cmd += ['-n', str(workers), '--dist', 'loadfile']
    say('$ ' + ' '.join(cmd))
    return subprocess.run(cmd, env=env, cwd=ROOT).returncode


def main(argv=None):
    """Parse the command line and run ``run`` or ``test``; return the exit code."""
    parser = argparse.ArgumentParser(
        prog='python3 dev.py',
        description='Set up the venv in .venv and run the main job or the test suite.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    sub.add_parser('run', help='set up the environment and run the main job')
    sub.add_parser('test', help='set up the environment and run the test suite; the '
                                'arguments after "test" go to pytest unchanged')
    argv = list(sys.argv[1:] if argv is None else argv)
    pytest_args = []
    if argv[:1] == ['test']:
        argv, pytest_args = argv[:1], argv[1:]
    args = parser.parse_args(argv)
    env = ensure_environment()
    if args.command == 'run':
        code = main_job(venv_python_path(), env)
    else:
        code = run_tests(venv_python_path(), env, pytest_args)
    say(f'{args.command} finished with exit code {code}')
    return code


if __name__ == '__main__':
    sys.exit(main())
