"""bench/estimation.py, docs/sensors.md's estimation table: rows of it re-measured (headless, the
same code the bench runs) against what the page prints, within the run-to-run spread; and
the claim the table makes - the observer holds the targets where the filter-only design fails."""

from pathlib import Path
import importlib.util

import pytest

from doc_pages import doc_table

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location('estimation', ROOT / 'bench' / 'estimation.py')
estimation = importlib.util.module_from_spec(spec)
spec.loader.exec_module(estimation)


def readme_row(varied: str, value: str) -> dict:
    row, = [r for r in doc_table('varied') if r['varied'] == varied and r['value'] == value]
    return row


@pytest.mark.parametrize('design', ['filters', 'observer'])
def test_upper_levels_row_is_what_the_bench_measures(design):
    """Cell noise 0.1 N, the other levels at the upper ones: the page's row. The headless
    loop with its seeded noise repeats itself to the last digit on one machine; the bounds
    allow for another machine's floating point."""
    m = estimation.run({'load_cell_noise_std': 0.1}, design)
    row = readme_row('cell noise [N]', '0.1')
    assert float(row[f'{design} settle_s']) == pytest.approx(m['settle_s'], abs=0.02)
    assert float(row[f'{design} steady_mm']) == pytest.approx(m['steady_mm'], abs=0.02)
    assert float(row[f'{design} true_steady_mm']) == pytest.approx(m['true_steady_mm'],
                                                                   abs=0.02)
    assert float(row[f'{design} implied_mm']) == pytest.approx(m['implied_mm'], abs=0.02)
    assert float(row[f'{design} true_settle_s']) == pytest.approx(m['true_settle_s'], abs=0.02)
    assert (row[f'{design} ok'] == 'yes') == m['ok']
    # What the table shows: at 0.1 N the filter-only design misses the settling target, the
    # observer meets it with a stationary error well inside 0.5 mm.
    if design == 'filters':
        assert not m['ok'] and m['settle_s'] > 1.0
    else:
        assert m['ok'] and m['settle_s'] < 0.8 and m['steady_mm'] < 0.4
        assert m['true_settle_s'] < 1.0   # the truth settles too: the cells imply 0.89 mm


def test_observer_at_the_worst_noise_of_the_table():
    m = estimation.run({'load_cell_noise_std': 0.2}, 'observer')
    assert m['ok'], m
    assert float(readme_row('cell noise [N]', '0.2')['observer settle_s']) == pytest.approx(
        m['settle_s'], abs=0.02)
