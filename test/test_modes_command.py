"""The ``modes`` sub-command end to end (``studies.cli.main``, output captured).

Reference: CASES.md, Part I: the first bending frequency of part1_hub_beam (L = 36 m, the
report's two 3-node elements, hub translation fixed) is 8.77 rad/s.
"""

import csv

import numpy as np

from flex_deploy_sim.fem import mode_kinds as mk
from flex_deploy_sim.simulation import Simulation
from flex_deploy_sim.studies import modes_command
from flex_deploy_sim.studies.cli import main


def _rows(out):
    """Return the table rows of the printed output: (number, omega, f, kind, share)."""
    rows = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 5 and parts[0].isdigit():
            rows.append((int(parts[0]), float(parts[1]), float(parts[2]), parts[3],
                         float(parts[4])))
    return rows


def test_modes_prints_the_reports_first_bending_frequency(capsys):
    """Default: 10 modes at t = 0, 3 rigid first, then the 8.77 rad/s bending pair."""
    assert main(['modes', 'part1_hub_beam']) == 0
    out = capsys.readouterr().out
    assert 'part1_hub_beam at t = 0 s' in out
    rows = _rows(out)
    assert [r[0] for r in rows] == list(range(1, 11))
    assert [r[3] for r in rows[:3]] == ['rigid'] * 3
    assert all(r[1] == 0.0 for r in rows[:3])
    number, omega, f_hz, kind, share = rows[3]
    assert kind == 'bending_in_plane' and share > 0.99
    assert abs(omega - 8.77) < 0.005                              # CASES.md, Part I
    assert abs(f_hz - omega / (2 * np.pi)) < 1e-4
    assert rows[4][3] == 'bending_out_of_plane' and rows[4][4] > 0.99
    assert abs(rows[4][1] - omega) < 1e-4                         # the degenerate partner


def test_modes_csv_holds_every_kinds_share(capsys, tmp_path):
    """--csv: the header, one row per mode, shares summing to 1, the printed frequencies."""
    path = tmp_path / 'modes.csv'
    assert main(['modes', 'part1_hub_beam', '--n', '6', '--csv', str(path)]) == 0
    printed = _rows(capsys.readouterr().out)
    with open(path, newline='') as handle:
        table = list(csv.reader(handle))
    assert tuple(table[0]) == modes_command.CSV_HEADER
    body = [dict(zip(table[0], row)) for row in table[1:]]
    assert len(body) == 6
    for row, shown in zip(body, printed):
        assert int(row['mode']) == shown[0] and row['kind'] == shown[3]
        assert abs(float(row['omega']) - shown[1]) < 1e-4
        total = sum(float(row[k]) for k in mk.MOTION_KINDS)
        assert abs(total - 1.0) < 1e-12
        assert float(row['t']) == 0.0
    assert abs(float(body[3]['omega']) - 8.77) < 0.005
    assert float(body[3]['bending_in_plane']) > 0.99
    assert float(body[0]['rigid']) > 1.0 - 1e-12


def test_modes_at_a_later_time_are_those_of_the_simulated_state(capsys):
    """--at 1.0: the table of the state after simulating 1 s (same as all_modes there)."""
    assert main(['modes', 'part1_hub_beam', '--at', '1.0', '--n', '6']) == 0
    out = capsys.readouterr().out
    assert 'at t = 1 s' in out
    rows = _rows(out)
    sim = Simulation('part1_hub_beam')
    sim.run(until=1.0)
    omega, _, kinds = mk.all_modes(sim.model, sim.state, 6)
    assert [r[3] for r in rows] == [k.kind for k in kinds]
    assert np.allclose([r[1] for r in rows], omega, atol=1e-4)
    assert [r[3] for r in rows[:3]] == ['rigid'] * 3
    assert abs(rows[4][1] - 8.7723) > 0.01                       # not t = 0's modes


def test_modes_set_override_changes_the_model(capsys):
    """--set like simulate's: CASES.md's converged reading, 8.77 rad/s at L = 35.63 m.

    16 elements (195 free dofs) are converged to 1e-5 (32 elements give the same 4 digits);
    CASES.md gives 8.77, so |omega - 8.77| < 0.005.
    """
    assert main(['modes', 'part1_hub_beam', '--set', 'bars[0].elements=16', '--set',
                 'bars[0].length=35.63', '--n', '4']) == 0
    out = capsys.readouterr().out
    assert '195 free dofs' in out
    row = _rows(out)[3]
    assert row[3] == 'bending_in_plane' and abs(row[1] - 8.77) < 0.005


def _error(capsys, argv):
    """Run a failing command; return its stderr (after checking exit code 1, one line)."""
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert captured.out == ''
    err = captured.err.strip()
    assert err.startswith('error: ') and '\n' not in err
    return err


def test_modes_bad_input_exits_1_with_one_line(capsys):
    """Unknown scenario, bad --set, --n < 1, --at < 0 and an --at that does not converge."""
    err = _error(capsys, ['modes', 'no_such_case'])
    assert 'no_such_case' in err and 'part1_hub_beam' in err
    err = _error(capsys, ['modes', 'part1_hub_beam', '--set', 'solver.dt=-1'])
    assert 'solver.dt' in err and '-1' in err
    err = _error(capsys, ['modes', 'part1_hub_beam', '--set', 'nonsense'])
    assert 'KEY=VALUE' in err
    err = _error(capsys, ['modes', 'part1_hub_beam', '--n', '0'])
    assert '--n' in err and '0' in err
    err = _error(capsys, ['modes', 'part1_hub_beam', '--at', '-1'])
    assert '--at' in err and '-1' in err
    err = _error(capsys, ['modes', 'part1_hub_beam', '--at', '0.5', '--set',
                          'solver.max_iterations=1', '--set', 'solver.max_step_cuts=0',
                          '--set', 'solver.residual_tol=1e-14'])
    assert 'did not converge' in err and '--at 0.5' in err
