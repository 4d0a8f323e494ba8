"""The committed sample bags (paper scenario, F_x = 0 and F_x = 0.1 M g) read back with both
readers and still show the paper's result."""

from pathlib import Path

import pytest

from cop_balance_controller.analysis import compute_metrics, load_series

from helpers import assert_targets, cop_from_recorded_wrenches, read_independently

BAGS = Path(__file__).resolve().parents[1] / 'bags'


@pytest.fixture(scope='module')
def metrics():
    return {name: compute_metrics(load_series(BAGS / name))
            for name in ('paper_fx0', 'paper_fx0.1Mg')}


@pytest.mark.parametrize('name', ['paper_fx0', 'paper_fx0.1Mg'])
def test_sample_bag_meets_targets_and_reproduces_cop(metrics, name):
    assert_targets(metrics[name])
    msgs, compressions = read_independently(BAGS / name)
    assert compressions == {'zstd'}
    assert cop_from_recorded_wrenches(msgs) < 1e-12


def test_sample_bags_show_fig4_bias(metrics):
    # phi mirrors without force (within 5 %) and is biased against F_x = +0.1 M g (to the left).
    assert metrics['paper_fx0']['phi_asymmetry'] < 0.05
    for side in ('phi_left_plateau', 'phi_right_plateau'):
        assert metrics['paper_fx0.1Mg'][side] < metrics['paper_fx0'][side] - 0.02
