"""What the fault-injection tests share: run a command as a user would, and judge its end.

``run_cli(args)`` runs ``python -m flex_deploy_sim ARGS`` (or any argv with ``argv=``) in a
subprocess and returns a ``Finished`` (exit code, stdout, stderr). ``Finished.assert_clean``
checks what every fault test asks: the exit code, a message that names the culprit, and no
Python traceback anywhere in the output.

``file_size_limit(nbytes)`` is a ``preexec_fn`` that makes every file the child writes stop
growing at ``nbytes`` (``RLIMIT_FSIZE``; the write then fails with ``EFBIG`` as a write to a
full disk fails with ``ENOSPC``): the full-disk faults without root or a small file system.
"""

from dataclasses import dataclass
import os
from pathlib import Path
import resource
import signal
import subprocess
import sys

ROOT = Path(__file__).resolve().parent.parent


def child_env(**extra):
    """Return the environment of a child run: this checkout first on the path, ROS found."""
    env = dict(os.environ)
    rest = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + rest)
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env.update({k: str(v) for k, v in extra.items()})
    return env


def file_size_limit(nbytes):
    """Return a ``preexec_fn`` capping every file the child writes at ``nbytes`` bytes."""

    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return apply


@dataclass
class Finished:
    """How a child run ended: ``returncode``, ``stdout`` and ``stderr`` (text)."""

    returncode: int
    stdout: str
    stderr: str

    @property
    def output(self):
        """Both streams, stdout first."""
        return self.stdout + self.stderr

    def assert_clean(self, returncode, *needles):
        """Assert the exit code, that every needle is in the output, and no traceback.

        The needles name what a user must be told (the file, the key, the value, the limit).
        """
        text = self.output
        assert self.returncode == returncode, (
            f'exit code {self.returncode}, expected {returncode}; output:\n{text[-3000:]}')
        assert 'Traceback' not in text, f'a traceback was printed:\n{text[-3000:]}'
        for needle in needles:
            assert needle in text, f'{needle!r} not in the output:\n{text[-3000:]}'
        return self


def run_cli(args, argv=None, timeout=120, cwd=None, preexec_fn=None, env=None):
    """Run ``python -m flex_deploy_sim *args`` (or ``argv``) and return a ``Finished``."""
    cmd = list(argv) if argv is not None else [sys.executable, '-m', 'flex_deploy_sim',
                                               *map(str, args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          cwd=cwd or ROOT, env=env or child_env(), preexec_fn=preexec_fn)
    return Finished(proc.returncode, proc.stdout, proc.stderr)
