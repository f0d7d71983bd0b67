"""The ``simulate`` sub-command: run a scenario without a ROS graph, write a CSV time history.

``python -m flex_deploy_sim simulate SCENARIO [--set KEY=VALUE ...] [--csv FILE] [--quiet]``

It drives the same ``Simulation`` façade as the ROS node. CSV columns (SI units), one row
per output sample (every ``output.decimation`` steps, and t = 0):

=====================  =====================================================================
column                 meaning
=====================  =====================================================================
t                      time [s]
hub_angle              hub rotation about the deployment axis since t = 0, unwrapped [rad]
                       (relative to LVLH in orbit)
hub_rate               hub angular rate about that axis [rad/s]
hinge_<k>              prescribed relative angle of hinge k (1-based) [rad]
hinge_rate_<k>         its rate [rad/s]
hinge_torque_<k>       drive torque of hinge k's motor on the outer bar, about its axis [N m]
hinge_error            largest hinge orientation error [rad]
tip_deflection         elastic deflection of the outermost tip, hub frame [m]
tip_x, tip_y, tip_z    outermost tip position in N [m]
linear_momentum        magnitude of the total linear momentum [kg m/s]
angular_momentum       total angular momentum about the deployment axis (N) [kg m^2/s]
angular_momentum_norm  its magnitude [kg m^2/s]
kinetic_energy         [J]
strain_energy          [J]
energy                 kinetic + strain + gravity-gradient potential [J]
newton_iterations      Newton iterations of the step that produced the row
step_cuts              step halvings of that step
tip_deflection_<bar>   trees only (not chains): the elastic deflection of each bar's tip,
                       hub frame [m] (``observables.tip_deflections``), one per bar by name
=====================  =====================================================================

The run takes ``round(duration / dt)`` steps (``Simulation.steps_for``) and streams: each
row goes to the CSV (and each sample to the MCAP) and into a ``RunSummary`` for the end
summary, so memory stays flat however long the run. Rows and messages reach the files at
least every ``FLUSH_PERIOD`` (1 s) of wall time. A file that cannot be created or written
(an unwritable path, a full disk) stops the run with ``error: ...`` naming the file, the
OS's reason and what the file keeps (the complete rows, the messages of the complete
chunks: both readable), and exit code 1.
"""

import csv
import io
import math
import os
import sys
import time

import numpy as np

from flex_deploy_sim.errors import FlexDeployError, NonFiniteError, RecordingError
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies.common import add_scenario_arguments, open_for_writing


def tip_columns(scenario):
    """Return the bar names whose tip deflections a tree's CSV adds (none for a chain)."""
    return () if scenario.is_chain else tuple(bar.name for bar in scenario.bars)


def csv_header(n_hinges, tip_bars=()):
    """Return the CSV column names for ``n_hinges`` hinges (and a tree's ``tip_bars``).

    A chain's columns are the prefix of a tree's: the per-bar tip deflections of a tree
    (``tip_columns``) come last.
    """
    cols = ['t', 'hub_angle', 'hub_rate']
    cols += [f'hinge_{k + 1}' for k in range(n_hinges)]
    cols += [f'hinge_rate_{k + 1}' for k in range(n_hinges)]
    cols += [f'hinge_torque_{k + 1}' for k in range(n_hinges)]
    cols += ['hinge_error', 'tip_deflection', 'tip_x', 'tip_y', 'tip_z', 'linear_momentum',
             'angular_momentum', 'angular_momentum_norm', 'kinetic_energy', 'strain_energy',
             'energy', 'newton_iterations', 'step_cuts']
    cols += [f'tip_deflection_{name}' for name in tip_bars]
    return cols


def csv_row(sim, obs):
    """Return one CSV row (list of numbers) of an observation."""
    axis_N = sim.model.R0[0] @ sim.model.deploy_axis_B
    tip = obs.node_positions_N[-1]
    L = obs.angular_momentum_N
    return ([obs.t, obs.hub_angle, obs.hub_rate] + list(obs.hinge_angles)
            + list(obs.hinge_rates) + list(obs.hinge_torques)
            + [obs.hinge_error, obs.tip_deflection, tip[0], tip[1], tip[2],
               float(np.linalg.norm(obs.linear_momentum_N)), float(L @ axis_N),
               float(np.linalg.norm(L)), obs.kinetic_energy, obs.strain_energy, obs.energy,
               obs.newton_iterations, obs.step_cuts]
            + ([] if sim.scenario.is_chain else list(obs.tip_deflections)))


class _Progress:
    """A progress bar on a terminal (tqdm when installed), silent otherwise."""

    def __init__(self, total, enabled):
        self.bar = None
        if enabled and sys.stderr.isatty():
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=total, unit='sim s', file=sys.stderr,
                                bar_format='{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}]')
            except ImportError:
                self.bar = None
        self.last = 0.0

    def update(self, t):
        if self.bar is not None:
            self.bar.update(t - self.last)
            self.last = t

    def close(self):
        if self.bar is not None:
            self.bar.close()


UNDEFINED_COLUMNS = ('tip_deflection',)
"""Columns that are NaN where they have no meaning (no hub: ``observables.tip_deflection``)."""


def check_finite_row(row, header):
    """Raise NonFiniteError naming the first non-finite value of ``row`` (column and time).

    NaN is allowed in ``UNDEFINED_COLUMNS``, an infinity nowhere.
    """
    for name, value in zip(header, row):
        value = float(value)
        if math.isfinite(value) or (math.isnan(value) and (
                name in UNDEFINED_COLUMNS or name.startswith('tip_deflection_'))):
            continue
        t = float(row[0])
        raise NonFiniteError(f'the run gave a non-finite {name} ({value!r}) at t = {t:.6g} s; '
                             f'the run stops there, the samples before it are kept',
                             quantity=name, t=t)


def _nan_max(a, b):
    """Return the larger of two floats, NaN if either is NaN (as ``numpy.max`` would)."""
    if math.isnan(a) or math.isnan(b):
        return math.nan
    return a if a >= b else b


def _nan_min(a, b):
    """Return the smaller of two floats, NaN if either is NaN (as ``numpy.min`` would)."""
    if math.isnan(a) or math.isnan(b):
        return math.nan
    return a if a <= b else b


class RunSummary:
    """What the end-of-run summary needs, kept as the rows go by (constant memory).

    ``add(row)`` takes each CSV row (``csv_row``) in order. Attributes: ``rows`` (rows
    seen), ``last`` (the last row), the hub angle's ``hub_min`` and ``hub_max`` [rad], the
    peak ``|tip deflection|`` (``tip_peak`` [m], signed, at ``tip_peak_t`` [s]; None when
    no tip deflection was finite), ``torque_peak`` (per hinge, peak ``|torque|`` [N m]),
    ``bar_tip_peak`` (a tree's: per bar, peak ``|tip deflection|`` [m], NaN if never finite),
    ``hinge_error_max`` [rad], and ``newton_mean``, the mean Newton iterations of the rows
    after the first. NaN propagates into the extremes as in numpy.
    """

    def __init__(self, n_hinges):
        self.n_hinges = int(n_hinges)
        n = self.n_hinges
        self._torque = slice(3 + 2 * n, 3 + 3 * n)
        self._hinge_error = 3 + 3 * n
        self._tip = 4 + 3 * n
        self._newton = len(csv_header(n)) - 2
        # A tree's per-bar tip deflections follow the chain's columns (``csv_header``).
        self._bar_tips = len(csv_header(n))
        self.bar_tip_peak = []
        self.rows = 0
        self.last = None
        self.hub_min = math.inf
        self.hub_max = -math.inf
        self.tip_peak = None
        self.tip_peak_t = None
        self._tip_abs = -math.inf
        self._tip_finite = False
        self.torque_peak = [-math.inf] * n
        self.hinge_error_max = -math.inf
        self._newton_sum = 0.0

    def add(self, row):
        """Take one CSV row (a sequence of numbers in ``csv_header`` order)."""
        hub = float(row[1])
        self.hub_min = _nan_min(self.hub_min, hub)
        self.hub_max = _nan_max(self.hub_max, hub)
        tip = float(row[self._tip])
        if not math.isnan(tip):
            self._tip_finite = self._tip_finite or math.isfinite(tip)
            if abs(tip) > self._tip_abs:
                self._tip_abs = abs(tip)
                self.tip_peak, self.tip_peak_t = tip, float(row[0])
        for j, tq in enumerate(row[self._torque]):
            self.torque_peak[j] = _nan_max(self.torque_peak[j], abs(float(tq)))
        self.hinge_error_max = _nan_max(self.hinge_error_max, float(row[self._hinge_error]))
        if self.rows:
            self._newton_sum += float(row[self._newton])
        tips = row[self._bar_tips:]
        if not self.bar_tip_peak:
            self.bar_tip_peak = [math.nan] * len(tips)
        for j, v in enumerate(tips):
            v = abs(float(v))
            if not math.isnan(v) and not v <= self.bar_tip_peak[j]:
                self.bar_tip_peak[j] = v
        self.rows += 1
        self.last = row

    @property
    def tip_finite(self):
        """True when some row's tip deflection was finite."""
        return self._tip_finite

    @property
    def newton_mean(self):
        """Mean Newton iterations per row after the first (NaN with fewer than two rows)."""
        return self._newton_sum / (self.rows - 1) if self.rows > 1 else math.nan

    @classmethod
    def of_rows(cls, n_hinges, rows):
        """Return the summary of a list of rows."""
        summary = cls(n_hinges)
        for row in rows:
            summary.add(row)
        return summary


def _os_reason(exc):
    """Return the OS's reason of an OSError (``strerror``), or its text."""
    return (getattr(exc, 'strerror', None) or str(exc)) or type(exc).__name__


def _storage_error(message, exc):
    """Return a RecordingError with ``message`` and the errno of ``exc``."""
    err = RecordingError(message)
    err.errno = getattr(exc, 'errno', None)
    return err


class CsvOutput:
    """The CSV time history, written as it goes; a failed write keeps the complete rows.

    Rows are buffered and written to the file (unbuffered, so straight to the OS) once 64 KiB
    are buffered or ``flush_period`` wall seconds after the oldest buffered row. A write
    that fails (a full disk, EFBIG) cuts the file back to its last complete row and raises
    RecordingError naming the file, the OS's reason and the rows kept.

    Args:
        path: the CSV file (created or replaced).
        header: the column names, written first.
        flush_period: [wall s], see above; 0 writes by buffer size only.

    Attributes:
        rows: data rows in the file (after the header).
    """

    BLOCK = 64 * 1024

    def __init__(self, path, header, flush_period=1.0):
        self.path = str(path)
        self.flush_period = float(flush_period)
        self.rows = 0
        try:
            self._file = open_for_writing(path)
        except OSError as exc:
            raise _storage_error(f'cannot write the CSV file {self.path}: '
                                 f'{_os_reason(exc)}', exc) from None
        self._size = 0
        self._buffer = io.StringIO()
        self._writer = csv.writer(self._buffer)
        self._buffered_rows = 0
        self._since = None
        self._writer.writerow(header)
        self.flush()

    def write(self, row):
        """Add one row of numbers (written as ``repr`` of floats)."""
        self._writer.writerow([repr(float(v)) for v in row])
        self._buffered_rows += 1
        now = time.monotonic()
        if self._since is None:
            self._since = now
        if self._buffer.tell() >= self.BLOCK or (
                self.flush_period and now - self._since >= self.flush_period):
            self.flush()

    def flush(self):
        """Write the buffered rows to the file; raise RecordingError if that fails."""
        data = self._buffer.getvalue().encode('utf-8')
        self._buffer.seek(0)
        self._buffer.truncate()
        rows, self._buffered_rows, self._since = self._buffered_rows, 0, None
        if not data:
            return
        view = memoryview(data)
        try:
            while view:
                view = view[self._file.write(view):]
        except OSError as exc:
            try:
                self._file.truncate(self._size)     # no partial row at the end
            except OSError:
                pass
            self._close_file()
            raise _storage_error(
                f'cannot write the CSV file {self.path}: {_os_reason(exc)}; the file keeps '
                f'its first {self.rows} rows (of {self.rows + rows} computed)', exc) from None
        self._size += len(data)
        self.rows += rows

    def _close_file(self):
        try:
            self._file.close()
        except OSError:
            pass

    def close(self):
        """Write what is buffered and close the file; raise RecordingError if that fails."""
        if self._file.closed:
            return
        try:
            self.flush()
        finally:
            self._close_file()


#: Wall seconds after which the CSV rows and the MCAP messages are in the file at the latest.
FLUSH_PERIOD = 1.0


def stream_batch(scenario, overrides=None, csv_path=None, quiet=False, mcap_path=None,
                 overwrite=False, on_row=None, flush_period=FLUSH_PERIOD):
    """Run a scenario to its end, streaming rows to the CSV (and the MCAP); keep nothing else.

    Memory stays flat however long the run: each sample goes to the files (and to
    ``on_row(row)`` if given) and into a ``RunSummary``. Returns ``(simulation, summary)``.

    ``mcap_path``: record every sample to this MCAP file as ``sim_node`` would (its topics,
    stamped with sim time), through ``flex_deploy_sim.ros.outputs`` (rclpy is imported only
    then); an existing file there is kept and the run refused unless ``overwrite``.
    ``flush_period`` [wall s]: rows and messages reach the files at least this often.

    Raises:
        ScenarioError: the scenario or an override is invalid.
        ConvergenceError: a step failed; the rows and messages up to the last converged
            step have been written first. Its ``NonFiniteError`` kind: a step or a sample
            gave a non-finite number (named with its time); nothing non-finite is written.
        RecordingError: a file cannot be created or written (unwritable path, full disk);
            the message names the file, the OS's reason and what the file keeps (the rows
            and messages before the failure). The run stops there; both files are closed.
    """
    sim = Simulation(scenario, overrides)
    n_hinges = len(sim.model.hinges)
    summary = RunSummary(n_hinges)
    recording = None
    if mcap_path:
        from flex_deploy_sim.ros.outputs import BatchRecording
        recording = BatchRecording(sim, mcap_path, {'scenario_overrides': list(overrides or [])},
                                   overwrite=overwrite, flush_period=flush_period)
    try:
        header = csv_header(n_hinges, tip_columns(sim.scenario))
        table = CsvOutput(csv_path, header, flush_period) if csv_path else None
    except RecordingError:
        if recording is not None:       # created by this run, holding no sample: remove it
            recording.close()
            _remove(recording.path)
        raise
    progress = _Progress(sim.scenario.duration, not quiet)

    def on_sample(obs):
        row = csv_row(sim, obs)
        check_finite_row(row, header)
        summary.add(row)
        if on_row is not None:
            on_row(row)
        if table is not None:
            table.write(row)
        if recording is not None:
            recording.sample(obs)
        progress.update(obs.t)

    failure = None
    try:
        sim.run(on_sample)
    except BaseException as exc:
        failure = exc
        raise
    finally:
        progress.close()
        _close_outputs(table, recording, failure)
    return sim, summary


def _remove(path):
    try:
        os.remove(path)
    except (OSError, TypeError):
        pass


def _close_outputs(table, recording, failure):
    """Close the CSV and the recording; raise what went wrong unless ``failure`` is raised.

    A closing error while another exception (``failure``) propagates is added to it as a
    note (``__notes__``), which the command prints too.
    """
    errors = []
    if table is not None:
        try:
            table.close()
        except RecordingError as exc:
            errors.append(exc)
    if recording is not None:
        stopped = recording.error is not None
        if not recording.close() and not (stopped and isinstance(failure, RecordingError)):
            errors.append(RecordingError(recording.failure()))
    if not errors:
        return
    if failure is None:
        first = errors.pop(0)
        for exc in errors:
            first.add_note(str(exc))
        raise first
    for exc in errors:
        if exc is not failure and str(exc) not in str(failure):
            failure.add_note(str(exc))


def run_batch(scenario, overrides=None, csv_path=None, quiet=False, out=sys.stdout,
              mcap_path=None, overwrite=False):
    """Run a scenario to its end like ``stream_batch``; return ``(simulation, rows)``.

    ``rows``: every CSV row (``csv_row``) in a list, for callers that want the whole time
    history in memory (studies, tests; it grows with the run). The batch command itself
    keeps none (``stream_batch``). Raises as ``stream_batch`` does.
    """
    rows = []
    sim, _ = stream_batch(scenario, overrides, csv_path, quiet, mcap_path, overwrite,
                          on_row=rows.append)
    return sim, rows


def _summary(sim, summary, wall, csv_path):
    """Return the end-of-run text of a ``RunSummary`` (or of a list of rows)."""
    n_hinges = len(sim.model.hinges)
    if not isinstance(summary, RunSummary):
        summary = RunSummary.of_rows(n_hinges, summary)
    cols = csv_header(n_hinges)
    last = dict(zip(cols, summary.last))
    reduced = sim.scenario.reduced
    scheme = sim.scenario.solver.scheme if reduced is None else f'reduced.method {reduced.method}'
    lines = [
        f'scenario {sim.scenario.name} ({sim.scenario.model}, {scheme}, '
        f'dt = {sim.dt:g} s): {sim.n_steps} steps to t = {sim.t:g} s in {wall:.2f} s wall '
        f'({sim.t / max(wall, 1e-9):.1f}x real time)',
    ]
    if reduced is not None:
        lines.append(f'  {sim.basis_description()}')
    lines.append(f'  final hub angle {last["hub_angle"]:+.6f} rad; range '
                 f'[{summary.hub_min:+.6f}, {summary.hub_max:+.6f}] rad')
    if summary.tip_finite:
        lines.append(f'  peak |tip deflection| {summary.tip_peak:+.6g} m at '
                     f't = {summary.tip_peak_t:g} s')
    for j in range(n_hinges):
        lines.append(f'  hinge {j + 1} ({sim.model.hinge_names[j]}): final angle '
                     f'{last[f"hinge_{j + 1}"]:.6f} rad, peak |torque| '
                     f'{summary.torque_peak[j]:.6g} N m')
    hs = getattr(sim.state, 'hinges', None)
    for k in (sim.model.driven_hinges if hs is not None else ()):
        h = sim.model.hinges[k]
        ev = [e for e in hs.events if e.hinge == k]
        state = (f'latched at t = {ev[0].t:.6g} s, rate then {ev[0].rate:.6g} rad/s, '
                 f'impact loss {ev[0].energy_lost:.6g} J, peak |torque| since '
                 f'{hs.peak_latched[k]:.6g} N m' if ev else
                 'not latched' if h.drive.latch is not None else 'no latch')
        lines.append(f'  {h.name} ({h.drive.kind}): {state}; damper/friction work '
                     f'{hs.dissipated[k]:.6g} J, motor work {hs.motor_work[k]:.6g} J')
    if summary.bar_tip_peak:
        lines.append('  peak |tip deflection| per bar: ' + ', '.join(
            f'{name} {v:.6g} m' for name, v in zip(tip_columns(sim.scenario),
                                                   summary.bar_tip_peak)))
    lines.append(f'  largest hinge error {summary.hinge_error_max:.3g} rad; Newton iterations '
                 f'per sample mean {summary.newton_mean:.2f}' if summary.rows > 1 else '')
    if csv_path:
        lines.append(f'  CSV written to {csv_path}')
    return '\n'.join(line for line in lines if line)


def _cmd_simulate(args):
    t0 = time.perf_counter()
    try:
        sim, summary = stream_batch(args.scenario, args.set, args.csv, args.quiet,
                                    mcap_path=args.mcap, overwrite=args.overwrite)
    except FlexDeployError as exc:
        print(f'error: {exc}', file=sys.stderr)
        for note in getattr(exc, '__notes__', ()):
            print(f'error: {note}', file=sys.stderr)
        return 1
    if not args.quiet:
        print(_summary(sim, summary, time.perf_counter() - t0, args.csv))
    return 0


def add_parser(subparsers):
    """Register the ``simulate`` sub-command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        'simulate', help='run a scenario without ROS and write a CSV time history',
        description='Run a scenario file or bundled scenario to its end.')
    add_scenario_arguments(p, 'override a scenario key by its dotted path, e.g. model=rigid or '
                              'solver.dt=0.05 (repeatable)')
    p.add_argument('--csv', metavar='FILE', help='write the time history to FILE')
    p.add_argument('--mcap', metavar='FILE',
                   help='also record the run to FILE (MCAP, the topics of sim_node); an '
                        'existing FILE is kept and the run refused, unless --overwrite')
    p.add_argument('--overwrite', action='store_true',
                   help='let --mcap replace an existing recording')
    p.add_argument('--quiet', action='store_true', help='no progress bar and no summary')
    p.set_defaults(func=_cmd_simulate)
    return p
