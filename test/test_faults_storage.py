"""Fault injection on long runs and storage (issue 12, "Runs and memory" and "Storage").

Each test runs a fault as a user meets it (``fault_harness``: the batch command in a child
process, files capped with ``RLIMIT_FSIZE`` so that a write fails with EFBIG as on a full
disk, ``/dev/full`` for ENOSPC, a SIGKILL) and checks the exit code, a message naming the
file and the OS's reason, no traceback, and what was kept (CSV rows, MCAP messages equal in
number to what the command reported).

The scenario is the Part I hub and beam as a rigid body at dt = 0.5 s (1 to 8 ms a sample
with the recording): cheap enough that a run of thousands of samples takes seconds.
"""

import csv
from dataclasses import replace
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from fault_harness import child_env, file_size_limit, run_cli
from mcap.reader import make_reader
import pytest
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from flex_deploy_sim.errors import RecordingError, ScenarioError
from flex_deploy_sim.recording import recorder
from flex_deploy_sim.recording.recorder import McapRecorder
from flex_deploy_sim.recording.recover import recover
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.solver.integrators import StepReport
from flex_deploy_sim.studies.batch import csv_header

CASE = 'part1_hub_beam'
RIGID = ['--set', 'model=rigid', '--set', 'solver.dt=0.5']
N_HINGES = 0


def _simulate(*args, **kwargs):
    return run_cli(['simulate', CASE, *RIGID, *map(str, args)], **kwargs)


def _csv_rows(path):
    """Return the data rows of a CSV time history (floats), checking the header."""
    with open(path, newline='') as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == csv_header(N_HINGES)
    return [[float(v) for v in row] for row in rows[1:]]


def _kept_messages(text):
    """Return ``(kept, accepted)`` from '<kept> of <accepted> messages reached the file'."""
    match = re.search(r'(\d+) of (\d+) messages reached the file', text)
    assert match, f'no count of the messages kept in:\n{text}'
    return int(match.group(1)), int(match.group(2))


# -- runs: steps counted as integers ---------------------------------------------------------

class _SummingStepper:
    """A stand-in integrator that only moves time on as the real ones do: ``t + dt``."""

    def reset(self):
        """Nothing to forget."""

    def step(self, state, dt, inputs):
        """Return the state at ``state.t + dt`` (a float sum) and a converged report."""
        new = replace(state, t=state.t + dt, step_index=state.step_index + 1)
        return new, StepReport(True, state.t, dt, 1, 0, ((0.0,),))


def test_an_hour_at_a_tenth_of_a_second_takes_36000_steps_and_ends_at_3600_s():
    """``duration: 3600`` at dt 0.1: 36,000 steps, t = 3600 exactly, two samples.

    The float sum of 36,000 steps of 0.1 falls 2e-9 s short of 3600 (checked here), more
    than the old end test's 1e-9 dt: it took a 36,001st step. The integrator is replaced by
    one that only adds dt (the time bookkeeping under test is the façade's).
    """
    sim = Simulation(CASE, ['model=rigid', 'duration=3600', 'solver.dt=0.1',
                            'output.decimation=36000'])
    summed = 0.0
    for _ in range(36000):
        summed += 0.1
    assert 3600.0 - summed > 1e-9 * 0.1
    sim.stepper = _SummingStepper()
    samples = []
    last = sim.run(samples.append)
    assert sim.n_steps == 36000 == sim.steps_for(3600.0)
    assert sim.t == 3600.0 and last.t == 3600.0 and sim.finished
    assert [o.t for o in samples] == [0.0, 3600.0]
    sim.run()                                    # already there: no further step
    assert sim.n_steps == 36000
    sim.reset()
    assert sim.n_steps == 0 and not sim.finished


def test_steps_for_rounds_whole_durations_and_covers_the_others():
    """Whole multiples of dt round; others take the next step; an overflow is refused."""
    sim = Simulation(CASE, ['model=rigid', 'solver.dt=0.1'])
    assert sim.steps_for(3600.0) == 36000 and sim.steps_for(0.3) == 3
    assert sim.steps_for(1.05) == 11 and sim.steps_for(0.0) == 0
    assert sim.time_at(36000) == 3600.0
    with pytest.raises(ScenarioError, match=r'1e\+308 s is not a finite number of steps'):
        sim.steps_for(1e308)


# -- memory stays flat -----------------------------------------------------------------------

_PEAK_RSS = ('import resource, sys\n'
             'from flex_deploy_sim.studies.cli import main\n'
             'code = main(sys.argv[1:])\n'
             'print("peak RSS kB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n'
             'sys.exit(code)\n')


def _peak_rss_kb(tmp_path, duration):
    """Run ``simulate --csv --mcap`` over ``duration`` [s] in a child; return its peak RSS.

    Checks the summary's step count (``duration / dt``, to t = duration), the CSV's rows
    (one per step and t = 0) and that the recording holds every sample.
    """
    steps = round(duration / 0.5)
    table, path = tmp_path / f'{duration}.csv', tmp_path / f'{duration}.mcap'
    finished = run_cli(None, argv=[
        sys.executable, '-c', _PEAK_RSS, 'simulate', CASE, *RIGID, '--set',
        f'duration={duration}', '--csv', table, '--mcap', path]).assert_clean(
            0, 'peak RSS kB', f'{steps} steps to t = {duration:g} s')
    rows = _csv_rows(table)
    assert len(rows) == steps + 1 and rows[-1][0] == duration
    clock = [t for topic, _, t, _, _ in recorder.read_messages(path, topics=['/clock'])]
    assert len(clock) == steps + 1
    return int(re.search(r'peak RSS kB (\d+)', finished.stdout).group(1))


def test_a_ten_times_longer_batch_run_needs_no_more_memory(tmp_path):
    """1,500 samples (CSV and MCAP) peak within 10 % and 2.5 MB of 150 samples.

    Before, every observation and row was kept: the old code peaked 4.2 MB higher in the
    long run here (225.4 to 229.6 MB, measured; now 225.55 to 225.60 MB). The 10 % of the
    issue alone would take 7,000 samples to catch that, hence the absolute bound.
    """
    short = _peak_rss_kb(tmp_path, 75.0)
    long = _peak_rss_kb(tmp_path, 750.0)
    assert long <= 1.10 * short, (short, long)
    assert long - short < 2.5 * 1024, (short, long)


# -- storage faults --------------------------------------------------------------------------

def test_mcap_on_a_full_disk_fails_naming_the_file_and_keeps_what_was_written(tmp_path):
    """Files capped at 1 MiB: exit 1, the file and 'File too large'; the messages kept.

    The command stops at the failed write; the MCAP holds exactly the messages it reports
    kept (read back), a prefix of the run's samples in time order; the CSV, closed too,
    holds every sample computed (each is written there first).
    """
    path, table = tmp_path / 'full.mcap', tmp_path / 'full.csv'
    finished = _simulate('--set', 'duration=2000', '--mcap', path, '--csv', table,
                         preexec_fn=file_size_limit(1024 * 1024))
    finished.assert_clean(1, str(path), 'File too large')
    kept, accepted = _kept_messages(finished.stderr)
    messages = list(recorder.read_messages(path))
    assert 0 < kept == len(messages) < accepted
    clock = [t for topic, _, t, _, _ in messages if topic == '/clock']
    assert clock == sorted(clock) and clock[0] == 0
    rows = _csv_rows(table)
    assert 0.5 * len(rows) >= clock[-1] * 1e-9 and len(rows) < 4001


def test_csv_on_a_full_disk_fails_naming_the_file_and_keeps_whole_rows(tmp_path):
    """CSV capped at 256 KiB: exit 1, the file, the reason; its rows are complete and counted."""
    table = tmp_path / 'full.csv'
    finished = _simulate('--set', 'duration=2000', '--csv', table,
                         preexec_fn=file_size_limit(256 * 1024))
    finished.assert_clean(1, str(table), 'File too large')
    kept = int(re.search(r'keeps its first (\d+) rows', finished.stderr).group(1))
    rows = _csv_rows(table)
    assert 0 < kept == len(rows) < 4001
    assert [r[0] for r in rows] == [0.5 * k for k in range(kept)]


@pytest.mark.parametrize('where, reason', [('missing', 'No such file or directory'),
                                           ('/dev/full', 'No space left on device')])
def test_csv_on_an_unwritable_path_fails_before_the_run(tmp_path, where, reason):
    """No traceback; the path and the OS's reason; the fresh MCAP of the run is removed."""
    table = tmp_path / 'no' / 'such' / 'dir.csv' if where == 'missing' else Path(where)
    path = tmp_path / 'run.mcap'
    _simulate('--csv', table, '--mcap', path).assert_clean(1, str(table), reason)
    assert not path.exists()


def test_mcap_on_an_unwritable_path_names_it(tmp_path):
    """A recording path under a regular file: exit 1, the path and why."""
    blocker = tmp_path / 'file'
    blocker.write_text('')
    path = blocker / 'run.mcap'
    _simulate('--mcap', path).assert_clean(1, str(path), 'not a directory')


def test_written_count_is_what_reached_the_file(tmp_path):
    """``message_count`` counts what ``write`` accepted, ``written_count`` what is in the file.

    With chunks by size only, 50 small messages stay in memory (0 in the file, as read back);
    ``flush()`` writes them; a chunk of 1 KiB is written as it fills; ``flush_if_due()``
    writes a chunk once its first message is ``flush_period`` old.
    """
    path = tmp_path / 'counts.mcap'
    rec = McapRecorder(path, flush_period=0)
    rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    for i in range(50):
        assert rec.write('/clock', bytes(16), i)
    assert (rec.message_count, rec.written_count, rec.pending_count) == (50, 0, 50)
    assert list(recorder.read_messages(path)) == []
    assert rec.flush()
    assert (rec.written_count, rec.pending_count) == (50, 0)
    assert len(list(recorder.read_messages(path))) == 50
    assert rec.close() and rec.written_count == rec.message_count == 50
    small = McapRecorder(tmp_path / 'small.mcap', chunk_size=1024, flush_period=0)
    small.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    for i in range(100):
        small.write('/clock', bytes(16), i)
    assert 0 < small.written_count < 100
    assert len(list(recorder.read_messages(small.path))) == small.written_count
    small.close()
    timed = McapRecorder(tmp_path / 'timed.mcap', flush_period=0.05)
    timed.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    timed.write('/clock', bytes(16), 0)
    assert timed.flush_if_due() and timed.written_count == 0      # not yet 0.05 s old
    time.sleep(0.06)
    assert timed.flush_if_due() and timed.written_count == 1      # a paused writer's timer
    timed.close()
    with pytest.raises(RecordingError, match='flush_period'):
        McapRecorder(tmp_path / 'bad.mcap', flush_period=-1.0)


_RECORD_UNTIL_KILLED = (
    'import sys, time\n'
    'from rclpy.serialization import serialize_message\n'
    'from std_msgs.msg import String\n'
    'from flex_deploy_sim.recording.recorder import McapRecorder\n'
    'rec = McapRecorder(sys.argv[1], flush_period=float(sys.argv[2]))\n'
    'rec.add_topic("/tick", "std_msgs/msg/String")\n'
    'print("recording", flush=True)\n'
    'i = 0\n'
    'while True:\n'
    '    rec.write("/tick", serialize_message(String(data=str(i))), time.monotonic_ns())\n'
    '    i += 1\n'
    '    time.sleep(0.005)\n')


def test_sigkill_loses_at_most_the_flush_period(tmp_path):
    """A recorder killed with SIGKILL keeps every message older than flush_period (+0.7 s).

    ``recover`` rewrites the killed file into one mcap's indexed reader opens, with them all.

    Messages every 5 ms, stamped with the (system-wide) monotonic clock; chunks of 768 KiB
    would take minutes to fill, so without the flush period nothing would be kept.
    """
    path, period, margin = tmp_path / 'killed.mcap', 0.3, 0.7
    proc = subprocess.Popen([sys.executable, '-c', _RECORD_UNTIL_KILLED, str(path),
                             str(period)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=child_env())
    try:
        assert proc.stdout.readline().strip() == 'recording', proc.stderr.read()
        time.sleep(2.0)
        killed_ns = time.monotonic_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    messages = list(recorder.read_messages(path))
    values = [deserialize_message(data, String).data for _, _, _, data, _ in messages]
    assert values == [str(i) for i in range(len(values))] and values
    lost_s = (killed_ns - messages[-1][2]) * 1e-9
    assert lost_s <= period + margin, lost_s
    # mcap's indexed reader cannot open the killed file; recover makes one that it reads.
    with open(path, 'rb') as stream, pytest.raises(Exception):
        list(make_reader(stream).iter_messages())
    recovered = tmp_path / 'recovered.mcap'
    assert recover(path, recovered).message_count == len(messages)
    with open(recovered, 'rb') as stream:
        got = [deserialize_message(m.data, String).data
               for _, _, m in make_reader(stream).iter_messages()]
    assert got == values


def test_a_file_cut_anywhere_reads_as_a_prefix(tmp_path):
    """Non-strict reading of a file cut at any byte gives its first messages, no error."""
    path = tmp_path / 'whole.mcap'
    with McapRecorder(path, chunk_size=512, flush_period=0) as rec:
        rec.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        for i in range(60):
            rec.write('/clock', i.to_bytes(16, 'little'), i)
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    counts = []
    for size in range(8, len(data), 37):
        cut.write_bytes(data[:size])
        got = [t for _, _, t, _, _ in recorder.read_messages(cut)]
        assert got == list(range(len(got)))
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] > 50
