"""Fig. 4 of ``study part1`` drawn from synthetic runs, without running the study.

The figure must say where a curve leaves its axis (``_off_scale_note``), mark a run that
stopped early, and be redrawn from the CSVs of a study folder (``redraw_figures``).
"""

import numpy as np
import pytest

from flex_deploy_sim.studies import part1


def _run(t, tip):
    return part1.Run(t, tip, np.zeros_like(t), 0.0, '', '')


def _results(cases):
    """Return runs of every basis: one diverging, one failing half-way, the others close."""
    results = {}
    for case in cases:
        t = np.arange(0.0, case.duration + 1e-9, 0.01)
        full = np.sin(2.0 * np.pi * t / case.duration)
        runs = {'full': _run(t, full)}
        for i, b in enumerate(part1.BASES):
            runs[b.key] = _run(t, full * (1.0 + 1e-3 * (i + 1) * t))
        runs['floating3'] = _run(t, full * np.exp(3.0 * t / case.duration))
        half = len(t) // 2
        runs['modes5_body'] = _run(t[:half], full[:half] + 0.2)
        results[case.key] = runs
    return results


def test_off_scale_note_names_the_first_time_out():
    t = np.arange(0.0, 1.0, 0.01)
    y = 10.0 * t
    note = part1._off_scale_note('basis', t, y, 2.55)
    assert note.startswith('basis: off scale after t = 0.26 s')
    assert '(max |tip| 9.9 m)' in note
    assert part1._off_scale_note('basis', t, y, 20.0) == ''


def test_beyond_figure_draws_notes_and_failures(tmp_path, monkeypatch):
    cases = part1.cases(quick=True)
    texts = []
    import matplotlib.axes
    original = matplotlib.axes.Axes.text

    def spy(self, x, y, s, *args, **kwargs):
        texts.append(s)
        return original(self, x, y, s, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, 'text', spy)
    path = tmp_path / 'fig4.png'
    part1._beyond_figure(path, 'title', cases, _results(cases))
    assert path.read_bytes().startswith(b'\x89PNG')
    joined = '\n'.join(texts)
    name = part1.BEYOND['floating3'][0]
    # exp(3 t / T) passes 3 x the peak (times 1.08) at t / T = ln(3.24) / 3 = 0.39
    assert f'{name}: off scale after t = ' in joined
    assert f"{part1.BEYOND['modes5_body'][0]}: step failed at t = 0.49 s" in joined


def test_every_fig4_basis_has_a_style():
    keys = {b.key for b in part1.BASES if b.figure == 'fig4'}
    assert set(part1.BEYOND) == keys
    assert set(part1.BEYOND_TIP) <= keys


def test_redraw_from_csv(tmp_path):
    cases = part1.cases(quick=True)
    for key, runs in _results(cases).items():
        for basis, r in runs.items():
            part1.write_csv(tmp_path / 'csv' / f'{key}__{basis}.csv', r)
    part1.redraw_figures(tmp_path, quick=True)
    for name, _ in part1.FIGURES.values():
        assert (tmp_path / name).read_bytes().startswith(b'\x89PNG')
    loaded = part1.load_results(tmp_path, cases)
    assert len(loaded[cases[0].key]['modes5_body'].t) < len(loaded[cases[0].key]['full'].t)
    assert loaded[cases[0].key]['full'].tip[25] == pytest.approx(1.0, rel=1e-9)


def test_below_note_says_how_long_a_curve_is_under_the_axis():
    t = np.arange(0.0, 10.0, 0.01)
    e = 1e-8 * np.exp(2.0 * t)
    assert part1._below_note('b', t, e, 1e-6, 1.0) == 'b: under 1e-06 until t = 2.31 s'
    assert part1._below_note('b', t, e, 1e-7, 1.2) == ''
    assert part1._below_note('b', t, e * 0.0, 1e-6, 1.0).startswith('b: under 1e-06 throughout')
