"""Tests of the ``sweep`` sub-command (flex_deploy_sim.studies.sweep).

The runs are a coarse Case 1 (2 bars of 1 element, dt = 0.2 s, 20 s, deployment over 8 or
12 s): about 0.1 s each. The reference of every number is a direct ``run_batch`` of the same
overrides in this process (the sweep must reproduce it exactly: same code, same inputs).
"""

import csv
import io
import json
import os

import numpy as np
import pytest

from flex_deploy_sim import __version__
from flex_deploy_sim.errors import FlexDeployError, ScenarioError
from flex_deploy_sim.scenario.loader import load_scenario
from flex_deploy_sim.studies import cli
from flex_deploy_sim.studies import sweep
from flex_deploy_sim.studies.batch import csv_header, run_batch

SCENARIO = 'case1_2bar_L1_iratio5'
SETS = ('duration=20', 'bars.0.elements=1', 'bars.1.elements=1', 'solver.dt=0.2')
VARY = ('bars.1.connection.schedule.duration=8,12',
        'hub.inertia=[1.0e6, 1.0e6, 1.0e6],[2.0e6, 2.0e6, 2.0e6]')
COMBOS = [('8', '[1.0e6, 1.0e6, 1.0e6]'), ('8', '[2.0e6, 2.0e6, 2.0e6]'),
          ('12', '[1.0e6, 1.0e6, 1.0e6]'), ('12', '[2.0e6, 2.0e6, 2.0e6]')]
KEYS = ('bars.1.connection.schedule.duration', 'hub.inertia')


# Deployment over 10 s: 2 Newton iterations without step cuts fail within the 20 s.
FAIL_SETS = SETS + ('bars.1.connection.schedule.duration=10', 'solver.max_step_cuts=0')


def _overrides(values):
    return list(SETS) + [f'{k}={v}' for k, v in zip(KEYS, values)]


def _summary(out):
    with open(out / 'summary.csv', newline='') as handle:
        return list(csv.DictReader(handle))


def _files(out):
    """Return {relative path: bytes} of every file a sweep wrote."""
    found = {}
    for root, _, names in os.walk(out):
        for name in names:
            path = os.path.join(root, name)
            with open(path, 'rb') as handle:
                found[os.path.relpath(path, out)] = handle.read()
    return found


def _num(cell):
    return float(cell) if cell != '' else None


@pytest.fixture(scope='module')
def local_sweep(tmp_path_factory):
    """Run a 2 x 2 sweep with rigid companions over a local pool of 2 processes."""
    out = tmp_path_factory.mktemp('sweep_local')
    stream = io.StringIO()
    result = sweep.run_sweep(SCENARIO, list(VARY), out, SETS, jobs=2, rigid=True,
                             quiet=True, stream=stream)
    return out, result, stream.getvalue()


def test_parse_vary_splits_outside_brackets():
    """Commas inside flow values do not split; the values stay as typed."""
    assert sweep.parse_vary(['hub.inertia=[1, 2, 3],[4, 5, 6]', 'solver.dt=0.1, 0.2']) == (
        ('hub.inertia', ('[1, 2, 3]', '[4, 5, 6]')), ('solver.dt', ('0.1', '0.2')))
    assert sweep.parse_vary(["name='a,b',c"]) == (('name', ("'a,b'", 'c')),)
    for bad in (['solver.dt'], ['=1'], ['solver.dt='], ['solver.dt=0.1,,0.2'],
                ['solver..dt=1'], ['solver.dt=[1,'], ['solver.dt=1', 'solver.dt=2'], []):
        with pytest.raises(ScenarioError):
            sweep.parse_vary(bad)


def test_digest_keys_the_full_scenario():
    """Equal validated scenarios share a digest whatever the spelling; any change moves it."""
    a = load_scenario(SCENARIO, ['solver.dt=0.1'])
    b = load_scenario(SCENARIO, ['solver.dt=1.0e-1'])
    c = load_scenario(SCENARIO, ['solver.dt=0.1', 'bars.1.section.E=6.9e10'])
    assert sweep.scenario_digest(a) == sweep.scenario_digest(b)
    assert sweep.scenario_digest(a) != sweep.scenario_digest(c)
    assert len(sweep.scenario_digest(a)) == 16
    int(sweep.scenario_digest(a), 16)


def test_local_sweep_equals_direct_runs(local_sweep, tmp_path):
    """Rows in product order; each CSV and number equals a direct run_batch of its overrides."""
    out, result, printed = local_sweep
    assert printed.splitlines()[0] == '0 runs done, 8 to do'
    assert result.ok and len(result.computed) == 8
    rows = _summary(out)
    assert [(r[KEYS[0]], r[KEYS[1]]) for r in rows] == COMBOS
    assert [r['run'] for r in rows] == ['1', '2', '3', '4']
    for row, values in zip(rows, COMBOS):
        assert row['status'] == 'ok' and row['error'] == ''
        direct = {}
        for model, digest in (('elastic', row['digest']), ('rigid', row['rigid_digest'])):
            overrides = _overrides(values) + (['model=rigid'] if model == 'rigid' else [])
            scenario = load_scenario(SCENARIO, overrides)
            assert sweep.scenario_digest(scenario) == digest
            path = tmp_path / f'{model}.csv'
            _, data = run_batch(SCENARIO, overrides, csv_path=path, quiet=True)
            assert (out / 'runs' / f'{digest}.csv').read_bytes() == path.read_bytes()
            numbers = sweep.key_numbers(scenario, data)
            record = json.loads((out / 'runs' / f'{digest}.json').read_text())
            assert record['status'] == 'ok' and record['version'] == __version__
            assert record['numbers'] == numbers
            direct[model] = (numbers, np.array(data, dtype=float))
        numbers, data = direct['elastic']
        cols = csv_header(1)
        t, hub = data[:, cols.index('t')], data[:, cols.index('hub_angle')]
        # The numbers against the time history itself: the deployment ends at the hinge
        # schedule's duration (start 0), a multiple of dt, so the interpolated hub angle is
        # the sample there (t accumulates in steps of 0.2 s: 1e-9 s of drift at most).
        t_dep = float(values[0])
        k = int(np.argmin(np.abs(t - t_dep)))
        assert abs(t[k] - t_dep) < 1e-9
        assert _num(row['t_deploy_end']) == t_dep
        rate = data[k, cols.index('hub_rate')]
        assert abs(_num(row['hub_angle_deploy_end']) - hub[k]) <= 1e-9 * (1.0 + abs(rate))
        assert _num(row['hub_angle_final']) == hub[-1]
        assert _num(row['hub_angle_range_after']) == pytest.approx(
            hub[k:].max() - hub[k:].min(), abs=1e-9)
        assert _num(row['peak_hinge_torque_1']) == np.abs(
            data[:, cols.index('hinge_torque_1')]).max()
        assert _num(row['peak_tip_deflection']) == np.abs(
            data[:, cols.index('tip_deflection')]).max()
        rigid = direct['rigid'][0]
        assert _num(row['diff_final']) == numbers['hub_angle_final'] - rigid['hub_angle_final']
        assert _num(row['diff_deploy_end']) == (numbers['hub_angle_deploy_end']
                                                - rigid['hub_angle_deploy_end'])
    md = (out / 'summary.md').read_text()
    assert md.count('| ok |') == 4 and 'hub_angle_final [rad]' in md


def test_dask_cluster_gives_the_same_files(local_sweep, tmp_path):
    """A LocalCluster of 2 worker processes writes the local sweep's files, bit for bit."""
    distributed = pytest.importorskip('distributed')
    out, _, _ = local_sweep
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        stream = io.StringIO()
        result = sweep.run_sweep(SCENARIO, list(VARY), tmp_path, SETS, rigid=True,
                                 scheduler=cluster.scheduler_address, quiet=True,
                                 stream=stream)
    assert stream.getvalue().splitlines()[0] == '0 runs done, 8 to do'
    assert len(result.computed) == 8
    local, remote = _files(out), _files(tmp_path)
    assert sorted(local) == sorted(remote)
    assert len(local) == 2 + 2 * 8
    for name in local:
        assert remote[name] == local[name], name


def test_missing_distributed_is_a_clear_error(monkeypatch, tmp_path, capsys):
    """--scheduler without distributed: one-line error, exit 1, nothing written."""
    monkeypatch.setitem(__import__('sys').modules, 'distributed', None)
    with pytest.raises(FlexDeployError, match=r'flex_deploy_sim\[dask\]'):
        sweep.run_sweep(SCENARIO, ['solver.dt=0.2'], tmp_path / 'a', scheduler='tcp://x:1')
    code = cli.main(['sweep', SCENARIO, '--vary', 'solver.dt=0.2', '--out',
                     str(tmp_path / 'b'), '--scheduler', 'tcp://x:1'])
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1 and 'pip install' in err
    assert not (tmp_path / 'a').exists() and not (tmp_path / 'b').exists()


def test_bad_vary_is_one_line_error_before_running(tmp_path, capsys):
    """A --vary without '=' exits 1 with one line on stderr and creates nothing."""
    out = tmp_path / 'never'
    code = cli.main(['sweep', SCENARIO, '--vary', 'solver.dt', '--out', str(out)])
    err = capsys.readouterr().err
    assert code == 1 and err.startswith('error: ') and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_failed_runs_are_reported_and_the_others_finish(tmp_path, capsys):
    """A value that fails validation and one whose step fails: reported; the good one done."""
    out = tmp_path / 'sweep'
    code = cli.main(['sweep', SCENARIO, '--vary', 'solver.max_iterations=25,2,-1',
                     '--out', str(out), '--jobs', '2', '--quiet']
                    + [a for s in FAIL_SETS for a in ('--set', s)])
    assert code == sweep.EXIT_FAILED_RUNS
    assert capsys.readouterr().out.splitlines()[0] == (
        '0 runs done, 2 to do (1 of 3 combinations invalid)')
    good, diverged, invalid = _summary(out)
    assert good['status'] == 'ok' and _num(good['hub_angle_final']) is not None
    assert diverged['status'] == 'failed' and diverged['error'].startswith('ConvergenceError')
    assert diverged['hub_angle_final'] == ''
    assert invalid['status'] == 'failed' and invalid['digest'] == ''
    assert 'solver.max_iterations' in invalid['error'] and '-1' in invalid['error']
    # The diverged run keeps its history up to the failed step (t = 0 and >= 1 step).
    lines = (out / 'runs' / f'{diverged["digest"]}.csv').read_text().splitlines()
    assert lines[0] == ','.join(csv_header(1)) and len(lines) >= 3
    # A deterministic failure counts as done; --retry-failed recomputes it.
    result = sweep.run_sweep(SCENARIO, ['solver.max_iterations=25,2,-1'], out,
                             FAIL_SETS, jobs=1, quiet=True,
                             stream=io.StringIO())
    assert result.computed == []
    result = sweep.run_sweep(SCENARIO, ['solver.max_iterations=25,2,-1'], out,
                             FAIL_SETS, jobs=1, quiet=True,
                             retry_failed=True, stream=io.StringIO())
    assert result.computed == [diverged['digest']]


def test_resume_computes_only_missing_runs(tmp_path, monkeypatch):
    """A finished sweep computes nothing again; a deleted run is the only one recomputed."""
    calls = []
    real = sweep.compute_run

    def counting(task):
        calls.append(task[0])
        return real(task)

    monkeypatch.setattr(sweep, 'compute_run', counting)

    def again():
        stream = io.StringIO()
        sweep.run_sweep(SCENARIO, list(VARY), tmp_path, SETS, jobs=1, quiet=True,
                        stream=stream)
        return stream.getvalue().splitlines()[0]

    assert again() == '0 runs done, 4 to do'
    assert len(calls) == 4
    first = _files(tmp_path)
    mtimes = {p: os.stat(tmp_path / p).st_mtime_ns for p in first if p.startswith('runs')}
    calls.clear()
    assert again() == '4 runs done, 0 to do'
    assert calls == []
    assert _files(tmp_path) == first
    assert {p: os.stat(tmp_path / p).st_mtime_ns for p in mtimes} == mtimes
    # Deleting one run's CSV (or its record) makes it, and only it, to do again.
    digests = [r['digest'] for r in _summary(tmp_path)]
    os.remove(tmp_path / 'runs' / f'{digests[2]}.csv')
    os.remove(tmp_path / 'runs' / f'{digests[1]}.json')
    assert again() == '2 runs done, 2 to do'
    assert sorted(calls) == sorted([digests[1], digests[2]])
    assert _files(tmp_path) == first
