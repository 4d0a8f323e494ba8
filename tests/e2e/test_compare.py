"""`cop-balance compare` as docs/laws.md runs it: every law in every scenario through the nodes,
the page's table held to what it measures."""

import json
from pathlib import Path
import subprocess

import pytest

from cop_balance_controller.plants import PLANTS
from doc_pages import doc_table, run_documented
from helpers import assert_targets

ROOT = Path(__file__).resolve().parents[2]


# 21 runs of 10 s through the nodes in lockstep: 5-10 min on 2 cores, longer than the suite's
# per-test limit (pytest.ini).
@pytest.mark.timeout(1800)
def test_compare_runs_every_law_through_the_nodes():
    # The documented command (docs/laws.md): every law in every scenario through the nodes,
    # lockstep and seeded. The baselines meet settle <= 1.0 s and steady <= 2 mm in the nominal
    # scenario (the paper's three changes of P_d in 10 s), so a bad number elsewhere is the
    # disturbance.
    run_documented('cop-balance compare -o out/compare')
    out = ROOT / 'out' / 'compare'
    rows = json.loads((out / 'comparison.json').read_text())
    laws = list(PLANTS['double_support'].LAWS)
    assert sorted({r['law'] for r in rows}) == sorted(laws)
    # Every figure below is from a complete recording (a starved recorder loses messages and
    # says how many: then the run, not the law, is what a mismatch shows).
    assert not [(r['law'], r['scenario'], r['recorder_lost']) for r in rows
                if r.get('recorder_lost')], 'incomplete recordings'
    for r in rows:
        assert set(r) >= {'law', 'scenario', 'settle_s', 'steady_mm', 'max_excursion_mm',
                          'fell', 'min_edge_force_N', 'effort_rms_Nm'}
        assert r['effort_rms_Nm'] > 0.0
        log = (out / r['law'] / r['scenario'] / 'logs' / 'cop_balance_controller.log')
        assert f'law {r["law"]}' in log.read_text()
        if r['scenario'] == 'nominal':
            assert not r['fell'] and r['settle_s'] <= 1.0 and r['steady_mm'] <= 2.0, r
            assert r['min_edge_force_N'] > 0.1
            m = json.loads((out / r['law'] / 'nominal' / 'metrics.json').read_text())
            assert m['desired_changes'] == 3
    assert (out / 'comparison.png').stat().st_size > 10000
    # The paper's law meets the paper's targets under the disturbances the sim models (these
    # runs are the conditions of Fig. 4 and beyond: F_x = +/-0.1 M g, +0.2 M g, a slope).
    for scenario in ('nominal', 'fx_+0.1Mg', 'fx_-0.1Mg', 'fx_+0.2Mg', 'slope_+0.05'):
        assert_targets(json.loads((out / 'cop_feedback' / scenario / 'metrics.json')
                                  .read_text()))
    # docs/laws.md's table is what the command measures (lockstep and seeded: the same
    # figures up to the trajectory's timing on a loaded machine, a few ms of settling, 0.1 mm
    # where the error is large).
    measured = {(r['law'], r['scenario']): r for r in rows}
    table = doc_table('law | scenario')
    assert {(r['law'], r['scenario']) for r in table} == set(measured)
    for row in table:
        m = measured[(row['law'], row['scenario'])]
        for key in ('settle_s', 'settle_true_s'):
            assert float(row[key]) == pytest.approx(m[key], abs=0.03), (row, key)
        for key in ('steady_mm', 'steady_true_mm'):
            assert float(row[key]) == pytest.approx(m[key], abs=0.1, rel=0.05), (row, key)
        assert (row['fell'] == 'yes') == m['fell'], row
    # A baseline's bag replays into a fresh controller with the run's scenario file: the law
    # (its plan clock, its damping state) is a function of the recorded samples.
    run = out / 'zmp_stabilizer' / 'nominal'
    p = subprocess.run([str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'replay-check',
                        str(run / 'bag'), '--params-file', str(run / 'scenario.yaml')],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0 and 'OK' in p.stdout, p.stdout + p.stderr
