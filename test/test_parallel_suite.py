"""The suite on two processes: ``dev.py test``'s pytest-xdist command and the ROS domains.

``dev.run_tests`` adds ``-n 2 --dist loadfile`` for the whole suite on a machine with two or
more cores, and runs named test paths (or an explicit ``-n``) as given. ``domains.domain_id``
keeps every file in its own range and, under xdist, gives worker ``k`` of ``N`` only the
domains equal to ``k`` modulo ``N``: two workers never share one, whatever two ranges they
draw from.
"""

import subprocess
import sys

import dev
from domains import domain_id
import pytest


def _command(monkeypatch, extra, cores):
    seen = []
    monkeypatch.setattr(dev.os, 'cpu_count', lambda: cores)
    monkeypatch.setattr(dev, 'say', lambda message: None)
    monkeypatch.setattr(dev.subprocess, 'run',
                        lambda cmd, **kw: seen.append(cmd) or subprocess.CompletedProcess(cmd, 0))
    assert dev.run_tests(sys.executable, {}, extra) == 0
    return seen[0]


def test_the_whole_suite_runs_on_two_workers_a_file_each(monkeypatch):
    cmd = _command(monkeypatch, [], 8)
    assert cmd[-4:] == ['-n', '2', '--dist', 'loadfile'] and 'test' in cmd
    assert '-n' not in _command(monkeypatch, [], 1)
    assert '-n' not in _command(monkeypatch, ['test/test_strain.py'], 8)
    assert _command(monkeypatch, ['-n', '0'], 8).count('-n') == 1
    assert '-n' not in _command(monkeypatch, ['-p', 'no:xdist'], 8)


@pytest.mark.parametrize('first, count', [(10, 3), (97, 40), (200, 32), (231, 2), (0, 3)])
def test_two_workers_never_share_a_domain(monkeypatch, first, count):
    monkeypatch.setenv('PYTEST_XDIST_WORKER_COUNT', '2')
    seen = {}
    for worker in ('gw0', 'gw1'):
        monkeypatch.setenv('PYTEST_XDIST_WORKER', worker)
        for pid in range(60):
            monkeypatch.setattr('os.getpid', lambda pid=pid: pid)
            d = domain_id(first, count)
            assert first <= d < first + count
            assert d % 2 == int(worker[2:])
            seen.setdefault(worker, set()).add(d)
    assert not seen['gw0'] & seen['gw1']


def test_one_process_keeps_the_pid_rule(monkeypatch):
    monkeypatch.delenv('PYTEST_XDIST_WORKER', raising=False)
    monkeypatch.delenv('PYTEST_XDIST_WORKER_COUNT', raising=False)
    monkeypatch.setattr('os.getpid', lambda: 1234)
    assert domain_id(13, 40) == 13 + 1234 % 40
