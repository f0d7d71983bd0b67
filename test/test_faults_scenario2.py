"""Fault injection, second round: the hardening issue's scenario, path and output faults.

Each command runs as a user would (``fault_harness.run_cli``) and must end with exit code 1,
a message naming the key (and its valid range), the path and what it is, or the folder and
the OS's reason, and no traceback. The commands start together (a module fixture) and fail
while the scenario is loaded or the output folder checked, before any model is built. Unit
tests check the final guard against non-finite numbers (a step's state, a CSV row), which
must stop a run with the quantity and the time named and keep what was written before.
"""

from concurrent.futures import ThreadPoolExecutor
import math
import os
from pathlib import Path
import stat
import sys

from fault_harness import child_env, run_cli
import numpy as np
import pytest

from flex_deploy_sim.errors import NonFiniteError
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies import batch

WORK = Path(os.environ.get('TMPDIR', '/tmp')) / f'flex_faults_scenario2_{os.getpid()}'
CASE = 'case1_2bar_L1_iratio5'
SHORT = ['--set', 'duration=0.2', '--quiet']

RUNS = {
    'offset': (['simulate', CASE, '--set', 'bars[1].connection.offset=1e308'] + SHORT,
               ['bars[1].connection.offset must be in [-10000, 10000] rad', 'got 1e+308']),
    'direction': (['modes', 'case2_2bar_L1_mratio02', '--set', 'orbit.initial_direction=1e308'],
                  ['orbit.initial_direction must be in [-10000, 10000] rad']),
    'omega': (['simulate', 'part1_hub_beam', '--set', 'loads[0].time_function.omega=1e160',
               '--set', 'duration=0.05', '--quiet'],
              ['loads[0].time_function.omega must be in [-1e+06, 1e+06] rad/s']),
    'axis': (['simulate', CASE, '--set', 'bars[1].connection.axis=[0,0,1e308]'] + SHORT,
             ['bars[1].connection.axis[2] must be in [-1e+06, 1e+06]']),
    'hub_axis': (['simulate', CASE, '--set', 'hub.rotation.axis=[0,0,1e308]'] + SHORT,
                 ['hub.rotation.axis[2] must be in']),
    'position': (['simulate', CASE, '--set', 'hub.position=[1e308,0,0]'] + SHORT,
                 ['hub.position[0] must be in [-1e+09, 1e+09] m']),
    'moment': (['simulate', 'part1_hub_beam', '--set', 'loads[0].moment=[0,0,1e308]',
                '--quiet'], ['loads[0].moment[2] must be in [-1e+12, 1e+12] N m']),
    'negative_index': (['simulate', CASE, '--set', 'bars[-1].elements=3'] + SHORT,
                       ['index -1 is negative', 'bars has 2 entries, 0 to 1']),
    'fifo': (['simulate', '{work}/fifo'], ['fifo', 'is a FIFO (named pipe), not a regular file']),
    'loop': (['simulate', '{work}/loop_a'], ['loop_a', 'is a symbolic link loop']),
    'zero': (['simulate', '/dev/zero'], ["'/dev/zero' is a character device"]),
    'urandom': (['modes', '/dev/urandom'], ["'/dev/urandom' is a character device"]),
    'study_under_file': (['study', 'part1', '--quick', '--out', '{work}/file/out'],
                         ['cannot write into the --out folder', 'Not a directory']),
    'sweep_under_file': (['sweep', 'part1_hub_beam', '--vary', 'duration=0.02,0.03',
                          '--out', '{work}/file/sweep', '--quiet'],
                         ['cannot write into the --out folder', 'Not a directory']),
    'csv_under_file': (['simulate', 'part1_hub_beam', '--set', 'duration=0.02', '--csv',
                        '{work}/file/run.csv', '--quiet'],
                       ['cannot write the CSV file', 'Not a directory']),
    'csv_missing_parent': (['simulate', 'part1_hub_beam', '--set', 'duration=0.02', '--csv',
                            '{work}/missing/run.csv', '--quiet'],
                           ['cannot write the CSV file', 'No such file or directory']),
    'modes_csv_under_file': (['modes', 'part1_hub_beam', '--csv', '{work}/file/modes.csv'],
                             ['{work}/file/modes.csv']),
    # A FIFO nobody reads as an output: named at once (opening it would block for ever).
    'mcap_fifo': (['simulate', 'part1_hub_beam', '--set', 'duration=0.02', '--quiet',
                   '--overwrite', '--mcap', '{work}/fifo.mcap'],
                  ['cannot record to {work}/fifo.mcap: it is a FIFO (named pipe), not a']),
    'csv_fifo': (['simulate', 'part1_hub_beam', '--set', 'duration=0.02', '--quiet', '--csv',
                  '{work}/fifo'],
                 ['cannot write the CSV file {work}/fifo: it is a FIFO (named pipe) that no '
                  'process reads']),
    'plot_fifo': (['plot', '{work}/fifo.mcap'],
                  ['cannot read {work}/fifo.mcap: it is a FIFO (named pipe), not a regular']),
    'plot_zero': (['plot', '/dev/zero'], ['cannot read /dev/zero: it is a character device']),
    'modes_csv_fifo': (['modes', 'part1_hub_beam', '--csv', '{work}/fifo'],
                       ['--csv {work}/fifo: cannot write: it is a FIFO (named pipe) that no']),
}


def _as_nobody():
    """``preexec_fn``: drop root (which ignores permissions) to nobody, so 0o555 is read-only.

    The child runs without numba (``FLEX_DEPLOY_SIM_NO_JIT``): nobody may not write the
    compiled-kernel cache, and the command fails before any kernel would run.
    """
    if os.geteuid() == 0:
        os.setgid(65534)
        os.setuid(65534)


def _others_can_enter(path):
    """Return True if every folder above ``path`` lets other users through (o+x)."""
    return all(d.stat().st_mode & stat.S_IXOTH for d in Path(path).resolve().parents)


#: The read-only case needs a child that is not root (root writes anywhere); dropped to
#: nobody, it must still reach the interpreter and this checkout. A checkout under a folder
#: only its owner may enter (``mktemp -d`` gives 0o700) cannot be run that way.
NOBODY_CAN_RUN = os.geteuid() != 0 or (_others_can_enter(sys.executable)
                                       and _others_can_enter(__file__))


@pytest.fixture(scope='module')
def ran():
    """Start every command of RUNS at once; return name -> a function giving its Finished."""
    WORK.mkdir(parents=True, exist_ok=True)
    os.chmod(WORK, 0o755)
    os.mkfifo(WORK / 'fifo')
    os.mkfifo(WORK / 'fifo.mcap')
    os.symlink(WORK / 'loop_b', WORK / 'loop_a')
    os.symlink(WORK / 'loop_a', WORK / 'loop_b')
    (WORK / 'file').write_text('a regular file\n')
    (WORK / 'readonly').mkdir()
    os.chmod(WORK / 'readonly', 0o555)
    pool = ThreadPoolExecutor(max_workers=3)
    futures = {name: pool.submit(run_cli, [a.format(work=WORK) for a in args], timeout=60)
               for name, (args, _) in RUNS.items()}
    if NOBODY_CAN_RUN:
        futures['readonly'] = pool.submit(
            run_cli, ['study', 'part1', '--quick', '--out', f'{WORK}/readonly/out'],
            timeout=60, preexec_fn=_as_nobody, cwd='/tmp',
            env=child_env(FLEX_DEPLOY_SIM_NO_JIT='1'))
    yield {name: f.result for name, f in futures.items()}
    pool.shutdown(wait=True)
    os.chmod(WORK / 'readonly', 0o755)
    for path in sorted(WORK.rglob('*'), reverse=True):
        if path.is_dir() and not path.is_symlink():
            path.rmdir()
        else:
            path.unlink()
    WORK.rmdir()


@pytest.mark.parametrize('name', sorted(RUNS))
def test_fault_fails_cleanly_naming_the_culprit(ran, name):
    """Exit 1, the key and its range (or the path and what it is), no traceback."""
    needles = [n.format(work=WORK) for n in RUNS[name][1]]
    ran[name]().assert_clean(1, *needles)


@pytest.mark.skipif(not NOBODY_CAN_RUN, reason='root, in a checkout other users cannot '
                    'enter: no unprivileged child can run it (the in-process test below runs)')
def test_read_only_output_folder_is_refused_before_the_study_runs(ran):
    """``study part1 --out`` in a folder nobody may write: one line naming it and the reason."""
    ran['readonly']().assert_clean(1, f'{WORK}/readonly/out', 'Permission denied')


def test_an_output_folder_that_refuses_a_file_is_one_line(tmp_path, monkeypatch, capsys):
    """In process: the folder's probe file is refused (EACCES): exit 1, folder and reason."""
    import errno
    import tempfile

    from flex_deploy_sim.studies.cli import main

    def refused(*args, **kwargs):
        raise PermissionError(errno.EACCES, 'Permission denied', str(tmp_path / 'out'))

    monkeypatch.setattr(tempfile, 'mkstemp', refused)
    assert main(['study', 'part1', '--quick', '--out', str(tmp_path / 'out')]) == 1
    err = capsys.readouterr().err
    assert err == (f"error: cannot write into the --out folder '{tmp_path / 'out'}': "
                   'Permission denied\n')


# ----------------------------------------------------------------------------------------------
# The final guard against non-finite numbers
# ----------------------------------------------------------------------------------------------

def test_a_step_to_a_non_finite_state_fails_and_keeps_the_last_state(monkeypatch):
    """A converged step whose velocities hold a NaN: NonFiniteError naming them and the time."""
    sim = Simulation('part1_hub_beam', ['duration=0.05'])
    sim.advance()
    before = sim.state
    real_step = sim.stepper.step

    def poisoned(state, dt, inputs):
        new, report = real_step(state, dt, inputs)
        v = np.array(new.v)
        v[-1, 1] = math.nan
        return _with(new, v=v), report

    monkeypatch.setattr(sim.stepper, 'step', poisoned)
    with pytest.raises(NonFiniteError) as err:
        sim.advance()
    assert err.value.quantity == 'v' and 'node velocities' in str(err.value)
    assert 't = 0.02 s' in str(err.value)
    assert sim.state is before and sim.n_steps == 1


def _with(state, **fields):
    s = object.__new__(type(state))
    s.__dict__.update(state.__dict__)
    s.__dict__.update(fields)
    return s


def test_a_non_finite_sample_stops_the_batch_and_keeps_the_rows_before(monkeypatch, tmp_path):
    """The third CSV row's energy is infinite: the run fails naming it; two rows are kept."""
    real_row = batch.csv_row
    count = [0]

    def row(sim, obs):
        out = real_row(sim, obs)
        count[0] += 1
        if count[0] == 3:
            out[batch.csv_header(len(sim.model.hinges)).index('energy')] = math.inf
        return out

    monkeypatch.setattr(batch, 'csv_row', row)
    path = tmp_path / 'run.csv'
    with pytest.raises(NonFiniteError) as err:
        batch.stream_batch('part1_hub_beam', ['duration=0.05'], csv_path=path, quiet=True)
    assert 'non-finite energy (inf) at t = 0.02 s' in str(err.value)
    lines = path.read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith('t,') and lines[2].startswith('0.01,')


def test_tip_deflection_may_be_nan_without_a_hub():
    """A NaN tip_deflection means 'not defined' (no hub): not a failure."""
    header = batch.csv_header(0)
    row = [0.0] * len(header)
    row[header.index('tip_deflection')] = math.nan
    batch.check_finite_row(row, header)
    row[header.index('tip_deflection')] = math.inf
    with pytest.raises(NonFiniteError):
        batch.check_finite_row(row, header)


# ----------------------------------------------------------------------------------------------
# Reduced models refuse what they do not model, when the scenario is loaded
# ----------------------------------------------------------------------------------------------

PROJECTED = ['reduced.method=projected', 'reduced.modes={rigid: 1, bending: 2}']


@pytest.mark.parametrize('name, method, key', [
    ('case1_2bar_L1_iratio5', PROJECTED, 'bars[1].connection.type'),
    ('case1_2bar_L1_iratio5', ['reduced.method=floating'], 'bars[1].connection.type'),
    ('case2_2bar_L1_mratio02', PROJECTED, 'orbit'),
    ('case2_2bar_L1_mratio02', ['reduced.method=floating'], 'orbit'),
    ('spinup_kane', PROJECTED, 'hub.rotation.mode'),
    ('spinup_kane', ['reduced.method=floating'], 'hub.rotation.mode'),
])
def test_a_reduced_block_on_a_scenario_it_does_not_model_is_refused(name, method, key):
    """Hinged bars, an orbit, a prescribed hub rotation: refused at load time, key named.

    The projected basis on case1_2bar_L1_iratio5 used to run and report a peak hinge torque
    about 200 times the full model's.
    """
    from flex_deploy_sim.errors import ScenarioError
    from flex_deploy_sim.scenario.loader import load_scenario
    with pytest.raises(ScenarioError) as err:
        load_scenario(name, method)
    assert err.value.key == key and key in str(err.value)


def test_floating_stepper_takes_the_bending_alias_and_names_an_unknown_kind():
    """``kinds=['bending']`` (bench_floating --kinds bending) is bending_in_plane."""
    from flex_deploy_sim.reduced.floating import FloatingStepper
    sim = Simulation('part1_hub_beam',
                     ['reduced.method=floating', 'reduced.n_modes=2', 'bars[0].elements=4'])
    args = (sim.model, sim.scenario.reduced, sim.scenario.solver)
    alias = FloatingStepper(*args, kinds=['bending'], nonlinearity='linear')
    full = FloatingStepper(*args, kinds=['bending_in_plane'], nonlinearity='linear')
    assert alias.modes.kinds == full.modes.kinds
    assert np.array_equal(alias.modes.frequencies, full.modes.frequencies)
    with pytest.raises(ValueError, match='mode kinds must be among .*got twisting'):
        FloatingStepper(*args, kinds=['twisting'], nonlinearity='linear')
