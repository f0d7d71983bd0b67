"""The ``sweep`` sub-command: run the product of values of scenario keys, locally or on Dask.

``python -m flex_deploy_sim sweep SCENARIO --vary KEY=V1,V2,... [--vary ...] [--set KEY=VALUE]
[--out DIR] [--jobs N] [--scheduler ADDRESS] [--rigid] [--retry-failed] [--quiet]``

``KEY`` is a dotted scenario key, as for ``simulate --set`` (``solver.dt``,
``bars[1].connection.schedule.duration``); each value is a YAML scalar or flow value (commas
inside ``[...]``, ``{...}`` or quotes do not split). The sweep runs every combination of the
values, the first ``--vary`` varying slowest (``itertools.product`` order), with the ``--set``
overrides applied to every run.

Outputs in ``DIR`` (default ``sweep_<scenario>``):

- ``runs/<digest>.csv``: the run's time history, the ``simulate`` CSV
  (:func:`flex_deploy_sim.studies.batch.csv_header`; for a failed step, the rows up to it);
- ``runs/<digest>.json``: the run's result record (status, error, key numbers, the full
  scenario), written after the CSV; both are written atomically (temporary file, rename);
- ``summary.csv`` and ``summary.md``: one row per combination, in product order (see
  :data:`SUMMARY_COLUMNS` for the columns and their units).

``digest`` (:func:`scenario_digest`) is the first 16 hex digits of the SHA-256 of the run's
full validated scenario (``Scenario.to_dict()`` as JSON with sorted keys) and the package
version. A run whose CSV and record exist is not computed again (resume); a run that failed
with a package error (``FlexDeployError``: it is deterministic) counts as done unless
``--retry-failed``. A combination whose scenario does not validate (``ScenarioError``) is a
failed row without a digest; nothing runs for it.

Backends: ``--jobs 1`` runs in this process; otherwise a ``ProcessPoolExecutor`` of ``--jobs``
processes (default ``os.cpu_count()``). ``--scheduler ADDRESS`` submits the runs to an
existing Dask distributed cluster (the optional extra ``flex_deploy_sim[dask]``); the workers
need the same flex_deploy_sim version installed, nothing else: each task carries its validated
scenario and returns its record and CSV text, and this process writes every file, so ``--out``
need not be on a shared filesystem.

Exit code: 0 when every run succeeded, 3 when the sweep finished with failed runs (see the
summary), 1 on bad input (nothing runs).
"""

from concurrent.futures import as_completed, ProcessPoolExecutor
import csv
from dataclasses import dataclass, field
import hashlib
import io
import itertools
import json
import math
import multiprocessing
import os
from pathlib import Path
import sys
import tempfile
from typing import Optional

import numpy as np

from flex_deploy_sim import __version__
from flex_deploy_sim.errors import FlexDeployError, ScenarioError
from flex_deploy_sim.scenario.loader import _parse_yaml, _split_key, Hinge, load_scenario
from flex_deploy_sim.studies.batch import csv_header, run_batch, tip_columns
from flex_deploy_sim.studies.common import add_scenario_arguments, prepare_output_dir

EXIT_FAILED_RUNS = 3
"""Exit code of a sweep that finished with at least one failed run."""

NUMBER_COLUMNS = (
    ('t_deploy_end', 's', "end of deployment: the last hinge schedule's end (or the end of "
     'the run), clipped to the run'),
    ('hub_angle_deploy_end', 'rad', 'hub angle at t_deploy_end (linear interpolation)'),
    ('hub_angle_range_after', 'rad', 'max - min of the hub angle over [t_deploy_end, end]'),
    ('hub_angle_final', 'rad', 'hub angle at the end of the run'),
    ('peak_tip_deflection', 'm', 'max |tip deflection| over the run'),
)
"""Key numbers of one run: (column, unit, meaning)."""

RIGID_COLUMNS = (
    ('rigid_digest', '', 'digest of the rigid-bar companion run (--rigid)'),
    ('diff_deploy_end', 'rad', 'elastic minus rigid hub angle at t_deploy_end (--rigid)'),
    ('diff_final', 'rad', 'elastic minus rigid hub angle at the end (--rigid)'),
)
"""Columns added by ``--rigid`` (scenarios with hinges only)."""

SUMMARY_COLUMNS = (('run', '', '1-based index in product order'),
                   ('<KEY>', '', 'the varied values, one column per --vary, as given'),
                   ('digest', '', "the run's digest: runs/<digest>.csv, runs/<digest>.json"),
                   ('status', '', 'ok or failed'),
                   ('error', '', 'the error message of a failed run')) + NUMBER_COLUMNS + (
    ('peak_hinge_torque_<k>', 'N m', 'max |drive torque| of hinge k over the run'),) + \
    RIGID_COLUMNS
"""The summary's columns, in order: (column, unit, meaning)."""


# ----------------------------------------------------------------------------------------------
# Parsing and planning
# ----------------------------------------------------------------------------------------------

def _split_values(text):
    """Split ``text`` at the commas outside brackets, braces and quotes; return the items."""
    items, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = None
        elif ch in '\'"':
            quote = ch
        elif ch in '[{':
            depth += 1
        elif ch in ']}':
            depth -= 1
        elif ch == ',' and depth == 0:
            items.append(text[start:i].strip())
            start = i + 1
    items.append(text[start:].strip())
    return items


def parse_vary(items):
    """Return ``((key, (value_text, ...)), ...)`` of ``--vary KEY=V1,V2,...`` strings.

    Raises:
        ScenarioError: an item is not KEY=V1,..., its key is not a dotted key path or is
            repeated, a value is empty or is not valid YAML, or there is no item.
    """
    if not items:
        raise ScenarioError('sweep needs at least one --vary KEY=V1,V2,...')
    out, seen = [], set()
    for item in items:
        if not isinstance(item, str) or '=' not in item:
            raise ScenarioError(f'--vary must be KEY=V1,V2,..., got {item!r}')
        key, text = (part.strip() for part in item.split('=', 1))
        if not key:
            raise ScenarioError(f'--vary {item!r}: the key is empty')
        _split_key(key)
        if key in seen:
            raise ScenarioError(f'--vary {key}: the key is varied twice')
        seen.add(key)
        values = _split_values(text)
        if any(not v for v in values):
            raise ScenarioError(f'--vary {item!r}: empty value (values are separated by '
                                f'commas: KEY=V1,V2,...)')
        for v in values:
            _parse_yaml(v, f'--vary {key} value {v!r}')
        out.append((key, tuple(values)))
    return tuple(out)


def scenario_digest(scenario):
    """Return the run key of a validated Scenario: 16 hex digits (str).

    The SHA-256 of ``{'scenario': scenario.to_dict(), 'version': __version__}`` as JSON with
    sorted keys.
    """
    text = json.dumps({'scenario': scenario.to_dict(), 'version': __version__},
                      sort_keys=True, default=float)
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]


def n_hinges(scenario):
    """Return the number of hinge connections of a Scenario."""
    return sum(isinstance(bar.connection, Hinge) for bar in scenario.bars)


def deployment_end(scenario):
    """Return the end of deployment [s]: the latest end of a hinge schedule, in the run.

    A schedule with a ``start`` and a ``duration`` ends at their sum; without such a schedule
    (no hinges, or holds only) it is the scenario's duration. Clipped to the duration.
    """
    ends = [bar.connection.schedule.start + bar.connection.schedule.duration
            for bar in scenario.bars if isinstance(bar.connection, Hinge)
            and hasattr(bar.connection.schedule, 'start')
            and hasattr(bar.connection.schedule, 'duration')]
    return min(max(ends), scenario.duration) if ends else scenario.duration


@dataclass
class Point:
    """One combination of the varied values and its runs (digests None when invalid)."""

    index: int
    values: tuple
    overrides: tuple
    digest: Optional[str] = None
    rigid_digest: Optional[str] = None
    hinges: int = 0
    error: Optional[str] = None
    rigid_error: Optional[str] = None


def plan_sweep(scenario, vary, sets=(), rigid=False):
    """Validate every combination; return ``(points, runs)``.

    ``scenario``: a bundled name or a file; ``vary`` as returned by :func:`parse_vary`;
    ``sets``: 'KEY=VALUE' overrides applied to every run. ``points``: the :class:`Point` of
    each combination in product order. ``runs``: dict digest -> Scenario of the distinct runs
    (the rigid companions too with ``rigid``), in order of first use.

    Raises:
        ScenarioError: the scenario itself (with ``sets``, without the varied values) is
            invalid. A combination that does not validate is a Point with ``error``.
    """
    load_scenario(scenario, list(sets))
    keys = [key for key, _ in vary]
    points, runs = [], {}
    for i, values in enumerate(itertools.product(*(vals for _, vals in vary))):
        overrides = tuple(sets) + tuple(f'{k}={v}' for k, v in zip(keys, values))
        point = Point(i + 1, values, overrides)
        try:
            sc = load_scenario(scenario, list(overrides))
        except ScenarioError as exc:
            point.error = str(exc)
            points.append(point)
            continue
        point.digest = scenario_digest(sc)
        point.hinges = n_hinges(sc)
        runs.setdefault(point.digest, sc)
        if rigid and point.hinges:
            try:
                rsc = load_scenario(scenario, list(overrides) + ['model=rigid'])
            except ScenarioError as exc:
                point.rigid_error = str(exc)
            else:
                point.rigid_digest = scenario_digest(rsc)
                runs.setdefault(point.rigid_digest, rsc)
        points.append(point)
    return points, runs


# ----------------------------------------------------------------------------------------------
# One run (executed by a local process, this process or a Dask worker)
# ----------------------------------------------------------------------------------------------

def _finite_or_none(value):
    """Return ``float(value)``, or None when it is not finite (JSON has no NaN)."""
    value = float(value)
    return value if math.isfinite(value) else None


def key_numbers(scenario, rows):
    """Return the key numbers of a run of ``scenario`` from its CSV ``rows`` (list of lists).

    A dict: ``t_deploy_end`` [s], ``hub_angle_deploy_end`` [rad] (linear interpolation),
    ``hub_angle_range_after`` [rad] (max - min over [t_deploy_end, end], the interpolated
    value included), ``hub_angle_final`` [rad], ``peak_tip_deflection`` [m] (max |.|),
    ``peak_hinge_torque`` (list, one per hinge) [N m]; None where not finite.
    """
    cols = csv_header(n_hinges(scenario), tip_columns(scenario))
    data = np.array(rows, dtype=float).reshape(len(rows), len(cols))
    t = data[:, cols.index('t')]
    hub = data[:, cols.index('hub_angle')]
    t_dep = min(deployment_end(scenario), float(t[-1]))
    at_dep = float(np.interp(t_dep, t, hub))
    after = np.append(hub[t >= t_dep], at_dep)
    tip = np.abs(data[:, cols.index('tip_deflection')])
    peak_tip = float(np.nanmax(tip)) if np.isfinite(tip).any() else math.nan
    torques = [float(np.nanmax(np.abs(data[:, cols.index(f'hinge_torque_{k + 1}')])))
               for k in range(n_hinges(scenario))]
    return {'t_deploy_end': _finite_or_none(t_dep),
            'hub_angle_deploy_end': _finite_or_none(at_dep),
            'hub_angle_range_after': _finite_or_none(after.max() - after.min()),
            'hub_angle_final': _finite_or_none(hub[-1]),
            'peak_tip_deflection': _finite_or_none(peak_tip),
            'peak_hinge_torque': [_finite_or_none(v) for v in torques]}


def compute_run(task):
    """Run one task ``(digest, Scenario)``; return ``(record, csv_text)``.

    ``record`` (dict): ``digest``, ``version`` (of the process that ran it), ``name``,
    ``status`` ('ok' or 'failed'), ``error`` (str or None), ``persist`` (False for an error
    that is not the package's, e.g. a crash: not saved, so a resume retries it), ``hinges``,
    ``numbers`` (:func:`key_numbers`, None when failed) and ``scenario`` (``to_dict()``).
    ``csv_text``: the ``simulate`` CSV of the run (up to a failed step), '' if none.
    """
    digest, scenario = task
    record = {'digest': digest, 'version': __version__, 'name': scenario.name,
              'status': 'ok', 'error': None, 'persist': True, 'hinges': n_hinges(scenario),
              'numbers': None, 'scenario': scenario.to_dict()}
    with tempfile.TemporaryDirectory(prefix='flex_deploy_sweep_') as tmp:
        path = os.path.join(tmp, f'{digest}.csv')
        try:
            _, rows = run_batch(scenario, csv_path=path, quiet=True, out=io.StringIO())
            record['numbers'] = key_numbers(scenario, rows)
        except FlexDeployError as exc:
            record.update(status='failed', error=f'{type(exc).__name__}: {exc}')
        except Exception as exc:  # noqa: B902 - reported in the summary, not persisted
            record.update(status='failed', error=f'{type(exc).__name__}: {exc}',
                          persist=False)
        try:
            with open(path, encoding='utf-8', newline='') as handle:
                text = handle.read()  # as written: the csv module's \r\n line ends
        except OSError:
            text = ''
    return record, text


# ----------------------------------------------------------------------------------------------
# The sweep
# ----------------------------------------------------------------------------------------------

def _write_atomic(path, text):
    """Write ``text`` to ``path`` through a temporary file in its directory and a rename."""
    tmp = path.with_name(f'{path.name}.tmp-{os.getpid()}')
    tmp.write_text(text, encoding='utf-8', newline='')
    os.replace(tmp, path)


def _record_text(record):
    """Return the JSON text of a record as saved (``persist`` dropped)."""
    saved = {k: v for k, v in record.items() if k != 'persist'}
    return json.dumps(saved, sort_keys=True, indent=1) + '\n'


def _load_record(runs_dir, digest):
    """Return the saved record of ``digest`` if its CSV and record exist and match, else None."""
    csv_path = runs_dir / f'{digest}.csv'
    json_path = runs_dir / f'{digest}.json'
    if not (csv_path.is_file() and json_path.is_file()):
        return None
    try:
        record = json.loads(json_path.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get('digest') != digest \
            or record.get('version') != __version__:
        return None
    return record


class _Progress:
    """A progress bar over runs on a terminal (tqdm), silent otherwise."""

    def __init__(self, total, enabled):
        self.bar = None
        if enabled and total and sys.stderr.isatty():
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=total, unit='run', file=sys.stderr)
            except ImportError:
                self.bar = None

    def update(self):
        if self.bar is not None:
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _crash_record(digest, scenario, exc):
    """Return the record of a task whose execution itself failed (worker lost, pickling)."""
    return {'digest': digest, 'version': __version__, 'name': scenario.name,
            'status': 'failed', 'error': f'{type(exc).__name__}: {exc}', 'persist': False,
            'hinges': n_hinges(scenario), 'numbers': None, 'scenario': scenario.to_dict()}


def _run_local(tasks, jobs, on_result):
    """Run ``tasks`` in this process (jobs 1) or a local process pool."""
    if jobs <= 1 or len(tasks) <= 1:
        for task in tasks:
            on_result(task, compute_run(task))
        return
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context('forkserver' if 'forkserver' in methods else None)
    with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=context) as pool:
        futures = {pool.submit(compute_run, task): task for task in tasks}
        try:
            for future in as_completed(futures):
                task = futures[future]
                try:
                    result = future.result()
                except Exception as exc:  # noqa: B902 - a lost worker fails its run only
                    result = (_crash_record(*task, exc), '')
                on_result(task, result)
        except KeyboardInterrupt:
            for future in futures:
                future.cancel()
            raise


def _import_distributed():
    """Return the ``distributed`` module, or raise FlexDeployError saying how to install it."""
    try:
        import distributed
    except ImportError as exc:
        raise FlexDeployError(
            '--scheduler needs the optional Dask backend, which is not installed: '
            'pip install flex_deploy_sim[dask] (or pip install distributed in the '
            f'environment that runs flex_deploy_sim) ({exc})') from exc
    return distributed


def _connect(scheduler):
    """Return a ``distributed.Client`` of the scheduler at address ``scheduler``."""
    distributed = _import_distributed()
    try:
        return distributed.Client(scheduler, timeout='30s')
    except (OSError, TimeoutError, ValueError) as exc:
        raise FlexDeployError(f'cannot connect to the Dask scheduler {scheduler!r}: '
                              f'{exc}') from exc


def _run_dask(tasks, client, on_result):
    """Submit ``tasks`` through the Dask ``client``; collect the results as they finish."""
    distributed = _import_distributed()
    futures = {}
    for task in tasks:
        future = client.submit(compute_run, task, pure=False,
                               key=f'flex_deploy_sim-run-{task[0]}-{os.getpid()}')
        futures[future.key] = (future, task)
    for future in distributed.as_completed([f for f, _ in futures.values()]):
        task = futures[future.key][1]
        try:
            result = future.result()
        except Exception as exc:  # noqa: B902 - a lost worker fails its run only
            result = (_crash_record(*task, exc), '')
        on_result(task, result)
        future.release()


@dataclass
class SweepResult:
    """What a sweep did: its summary rows, the runs found done and those computed."""

    out: Path
    points: list
    records: dict
    n_done: int
    n_todo: int
    computed: list = field(default_factory=list)

    @property
    def ok(self):
        """True when every combination's runs succeeded."""
        return all(_row_status(p, self.records)[0] == 'ok' for p in self.points)


def _row_status(point, records):
    """Return ``(status, error)`` of a combination."""
    if point.error:
        return 'failed', point.error
    record = records.get(point.digest)
    if record is None:
        return 'failed', 'not run'
    if record['status'] != 'ok':
        return 'failed', record['error']
    if point.rigid_error:
        return 'failed', f'rigid run: {point.rigid_error}'
    if point.rigid_digest:
        rigid = records.get(point.rigid_digest)
        if rigid is None or rigid['status'] != 'ok':
            return 'failed', f'rigid run: {rigid["error"] if rigid else "not run"}'
    return 'ok', ''


def _summary_table(points, records, keys, rigid):
    """Return ``(header, rows)`` of the summary: rows of cells (str, float or None)."""
    hinges = max([p.hinges for p in points] + [0])
    header = ['run'] + list(keys) + ['digest', 'status', 'error']
    header += [name for name, _, _ in NUMBER_COLUMNS]
    header += [f'peak_hinge_torque_{k + 1}' for k in range(hinges)]
    if rigid and hinges:
        header += [name for name, _, _ in RIGID_COLUMNS]
    rows = []
    for p in points:
        status, error = _row_status(p, records)
        row = [p.index] + list(p.values) + [p.digest or '', status, error]
        record = records.get(p.digest) if p.digest else None
        numbers = record['numbers'] if record and record['status'] == 'ok' else None
        row += [numbers[name] if numbers else None for name, _, _ in NUMBER_COLUMNS]
        torques = numbers['peak_hinge_torque'] if numbers else []
        row += [torques[k] if k < len(torques) else None for k in range(hinges)]
        if rigid and hinges:
            rec = records.get(p.rigid_digest) if p.rigid_digest else None
            rnum = rec['numbers'] if rec and rec['status'] == 'ok' else None
            row.append(p.rigid_digest or '')
            for name in ('hub_angle_deploy_end', 'hub_angle_final'):
                ok = numbers and rnum and numbers[name] is not None \
                    and rnum[name] is not None
                row.append(numbers[name] - rnum[name] if ok else None)
        rows.append(row)
    return header, rows


def _csv_cell(value):
    """Return the summary CSV text of a cell (floats with repr: exact)."""
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _md_cell(value):
    """Return the Markdown text of a cell (floats to 6 significant digits)."""
    if value is None:
        return ''
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value).replace('|', '\\|').replace('\n', ' ')


def _write_summary(out, scenario, sets, header, rows):
    """Write ``summary.csv`` and ``summary.md`` in ``out`` (atomically)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator='\n')
    writer.writerow(header)
    for row in rows:
        writer.writerow([_csv_cell(v) for v in row])
    _write_atomic(out / 'summary.csv', buf.getvalue())
    units = {name: unit for name, unit, _ in NUMBER_COLUMNS + RIGID_COLUMNS}
    units.update({h: 'N m' for h in header if h.startswith('peak_hinge_torque_')})
    cells = [f'{h} [{units[h]}]' if units.get(h) else h for h in header]
    n_ok = sum(row[header.index('status')] == 'ok' for row in rows)
    lines = [f'# Sweep of {scenario}', '',
             f'flex_deploy_sim {__version__}; {len(rows)} runs, {n_ok} ok, '
             f'{len(rows) - n_ok} failed.',
             'Fixed overrides: ' + (', '.join(f'`{s}`' for s in sets) if sets else 'none') + '.',
             '', '| ' + ' | '.join(cells) + ' |', '|' + '---|' * len(cells)]
    lines += ['| ' + ' | '.join(_md_cell(v) for v in row) + ' |' for row in rows]
    _write_atomic(out / 'summary.md', '\n'.join(lines) + '\n')


def run_sweep(scenario, vary, out=None, sets=(), jobs=None, scheduler=None, rigid=False,
              retry_failed=False, quiet=False, stream=None):
    """Run a sweep; write its runs and summary in ``out``; return a :class:`SweepResult`.

    ``scenario``: bundled name or file; ``vary``: :func:`parse_vary` output or a list of
    'KEY=V1,V2,...' strings; ``out``: directory (default ``sweep_<scenario stem>``);
    ``sets``: 'KEY=VALUE' overrides of every run; ``jobs``: local processes (default
    ``os.cpu_count()``; 1 runs in this process); ``scheduler``: a Dask scheduler address
    (then ``jobs`` is unused); ``rigid``: add a rigid-bar companion run per combination of a
    scenario with hinges (the ``diff_*`` columns); ``retry_failed``: recompute runs saved as
    failed; ``stream``: where the 'N runs done, M to do' line goes (default stdout).

    Raises:
        ScenarioError: bad ``vary`` or an invalid base scenario (nothing has run).
        FlexDeployError: the Dask backend is missing or its scheduler unreachable.
    """
    stream = sys.stdout if stream is None else stream
    if vary and isinstance(vary[0], str):
        vary = parse_vary(vary)
    elif not vary:
        vary = parse_vary(vary)
    sets = tuple(sets or ())
    points, runs = plan_sweep(scenario, vary, sets, rigid)
    client = _connect(scheduler) if scheduler else None
    try:
        return _sweep(scenario, vary, points, runs, out, sets, jobs, client, rigid,
                      retry_failed, quiet, stream)
    finally:
        if client is not None:
            client.close()


def _sweep(scenario, vary, points, runs, out, sets, jobs, client, rigid, retry_failed, quiet,
           stream):
    """Run the planned sweep (see :func:`run_sweep`); return its SweepResult."""
    out = Path(out if out is not None else f'sweep_{Path(str(scenario)).stem}')
    runs_dir = prepare_output_dir(out / 'runs')
    records = {}
    todo = []
    for digest, sc in runs.items():
        record = _load_record(runs_dir, digest)
        if record is not None and (record['status'] == 'ok' or not retry_failed):
            records[digest] = record
        else:
            todo.append((digest, sc))
    n_invalid = sum(p.error is not None for p in points)
    print(f'{len(records)} runs done, {len(todo)} to do'
          + (f' ({n_invalid} of {len(points)} combinations invalid)' if n_invalid else ''),
          file=stream, flush=True)
    result = SweepResult(out, points, records, len(records), len(todo))
    progress = _Progress(len(todo), not quiet)

    def on_result(task, outcome):
        record, text = outcome
        digest = task[0]
        if record.get('version') != __version__:
            record = _crash_record(digest, task[1], FlexDeployError(
                f'the worker runs flex_deploy_sim {record.get("version")}, this process '
                f'{__version__}'))
        if record['persist']:
            _write_atomic(runs_dir / f'{digest}.csv', text)
            _write_atomic(runs_dir / f'{digest}.json', _record_text(record))
        records[digest] = json.loads(_record_text(record))
        result.computed.append(digest)
        progress.update()

    try:
        if client is not None:
            _run_dask(todo, client, on_result)
        else:
            _run_local(todo, jobs or os.cpu_count() or 1, on_result)
    finally:
        progress.close()
    header, rows = _summary_table(points, records, [k for k, _ in vary], rigid)
    _write_summary(out, scenario, sets, header, rows)
    return result


def _cmd_sweep(args):
    """Run the sweep of the parsed arguments; return the exit code."""
    if args.jobs is not None and args.jobs < 1:
        print(f'error: --jobs must be >= 1, got {args.jobs}', file=sys.stderr)
        return 1
    try:
        vary = parse_vary(args.vary)
        result = run_sweep(args.scenario, vary, args.out, args.set, args.jobs,
                           args.scheduler, args.rigid, args.retry_failed, args.quiet)
    except FlexDeployError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    if not args.quiet:
        n_failed = sum(_row_status(p, result.records)[0] != 'ok' for p in result.points)
        print(f'{len(result.points)} combinations, {n_failed} failed; computed '
              f'{len(result.computed)} runs; summary: {result.out / "summary.md"}')
    return 0 if result.ok else EXIT_FAILED_RUNS


def add_parser(subparsers):
    """Register the ``sweep`` sub-command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        'sweep', help='run the product of values of scenario keys (locally or on Dask)',
        description='Run every combination of the --vary values of a scenario; write each '
                    "run's CSV and a summary table (CSV and Markdown).")
    add_scenario_arguments(p, 'override a scenario key in every run (repeatable)')
    p.add_argument('--vary', action='append', default=[], metavar='KEY=V1,V2,...',
                   help='a dotted scenario key (as for simulate --set) and its values, '
                        'YAML, comma-separated (repeatable: the product is run)')
    p.add_argument('--out', metavar='DIR',
                   help='output directory (default sweep_<scenario>); a sweep started again '
                        'with the same DIR computes only the runs not yet done')
    p.add_argument('--jobs', type=int, metavar='N',
                   help='local processes (default: the number of cores; 1: in this process)')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='run on the Dask distributed cluster of this scheduler, e.g. '
                        'tcp://host:8786 (needs pip install flex_deploy_sim[dask])')
    p.add_argument('--rigid', action='store_true',
                   help='also run each combination with model=rigid (scenarios with hinges) '
                        'and report the elastic-minus-rigid hub angle')
    p.add_argument('--retry-failed', action='store_true',
                   help='recompute runs that a previous sweep saved as failed')
    p.add_argument('--quiet', action='store_true', help='no progress bar and no final line')
    p.set_defaults(func=_cmd_sweep)
    return p
