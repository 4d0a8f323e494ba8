"""The committed sample bags (paper scenario, F_x = 0 and F_x = 0.1 M g) read back with both
readers and still show the paper's result."""

from pathlib import Path

import pytest

from cop_balance_tools.reports.analysis import compute_metrics, load_series

from helpers import assert_targets, cop_from_recorded_wrenches, read_independently

BAGS = Path(__file__).resolve().parents[2] / 'bags'


@pytest.fixture(scope='module')
def metrics():
    return {name: compute_metrics(load_series(BAGS / name))
            for name in ('paper_fx0', 'paper_fx0.1Mg')}


@pytest.mark.parametrize('name', ['paper_fx0', 'paper_fx0.1Mg'])
def test_sample_bag_meets_targets_and_reproduces_cop(metrics, name):
    assert_targets(metrics[name])
    msgs, compressions = read_independently(BAGS / name)
    assert compressions == {'zstd'}
    assert cop_from_recorded_wrenches(msgs)[0] < 1e-12


def test_sample_bags_show_fig4_bias(metrics):
    # phi mirrors without force (within 5 %) and is biased against F_x = +0.1 M g (to the left).
    assert metrics['paper_fx0']['phi_asymmetry'] < 0.05
    for side in ('phi_left_plateau', 'phi_right_plateau'):
        assert metrics['paper_fx0.1Mg'][side] < metrics['paper_fx0'][side] - 0.02


def test_report_shows_the_smallest_edge_force(metrics):
    # The sample bag's smallest corner force, found independently from the mcap_ros2 reading:
    # the report names it (about 1 N on the right outer edge while the CoP is to the right),
    # and it is not a lifted edge.
    msgs, _ = read_independently(BAGS / 'paper_fx0')
    from cop_balance_msgs_py import CORNER_NAMES, TOPIC_FOOT_FORCES
    lows = {c: min(w.wrench.force.z for w in msgs[TOPIC_FOOT_FORCES[c]]) for c in CORNER_NAMES}
    corner = min(lows, key=lows.get)
    m = metrics['paper_fx0']
    assert m['min_edge'] == corner == 'right_outer'
    assert m['min_edge_force_N'] == pytest.approx(lows[corner], abs=1e-9)
    assert 0.5 < m['min_edge_force_N'] < m['min_foot_load_N'] / 5
    assert not m['edge_lifted']


def test_report_flags_an_edge_lifting_off(tmp_path):
    # The same series with the left inner edge unloaded for 10 samples (its load moved to the
    # left outer edge, so the totals and the CoP stay plausible): the foot stands on one edge.
    import numpy as np
    from cop_balance_tools.reports.analysis import plot
    s = load_series(BAGS / 'paper_fx0')
    s['F'] = s['F'].copy()
    s['F'][5000:5010, 3] += s['F'][5000:5010, 2]
    s['F'][5000:5010, 2] = 0.0
    m = compute_metrics(s)
    assert m['edge_lifted'] and m['min_edge'] == 'left_inner'
    assert m['min_edge_force_N'] == 0.0
    assert m['min_edge_time_s'] == pytest.approx(float(s['t_force'][5000]))
    assert not m['fell']     # the foot loads alone do not show it
    plot(s, tmp_path / 'cop.png')
    assert (tmp_path / 'cop.png').stat().st_size > 10000
    assert np.all(s['F'] >= 0.0)


def test_a_resent_sample_counts_once(monkeypatch):
    # A lockstep sim that waited resend_period for a command publishes the pending sample
    # again (same stamp, same values) and the recorder stores both: the cells' series and the
    # metrics hold it once, as the sim's truth does.
    from cop_balance_msgs_py import TOPIC_JOINT_STATES, TOPIC_TRUE_COP
    from cop_balance_msgs_py import TOPIC_FOOT_FORCES as CELLS
    from cop_balance_tools.reports import analysis
    before = compute_metrics(load_series(BAGS / 'paper_fx0'))
    read = analysis._read_series_topics
    resends = []

    def resent(bag, topics):
        data = read(bag, topics)
        for t in (TOPIC_JOINT_STATES, TOPIC_TRUE_COP, *CELLS.values()):
            if data.get(t):
                data[t].insert(5001, data[t][5000])
                resends.append(t)
        return data
    monkeypatch.setattr(analysis, '_read_series_topics', resent)
    after = compute_metrics(load_series(BAGS / 'paper_fx0'))
    assert len(resends) == 6      # the premise: joint states, four cells, the sim's truth
    assert after['samples'] == before['samples'] == 10001   # 10 s at 1 kHz and t = 0
    for key in ('max_settling_time_s', 'max_tail_mean_abs_error_mm', 'min_edge_force_N'):
        assert after[key] == before[key], key


def test_series_from_the_contract_decoders_equal_rosbags_decoding(monkeypatch):
    # load_series decodes the header-stamped streams with cop_balance_msgs_py.cdr (rosbags
    # only for bytes those refuse): the sample bag's series are the same when every message
    # goes through rosbags instead.
    import numpy as np
    from cop_balance_msgs_py.cdr import CdrError
    from cop_balance_tools.reports import analysis
    fast = load_series(BAGS / 'paper_fx0')
    fields = analysis._header_fields
    refused = []

    def refuse(buf):
        refused.append(len(buf))
        raise CdrError('refused by the test')

    def rosbags_only(msgtype):
        got = fields(msgtype)
        return None if got is None else (refuse, got[1])
    monkeypatch.setattr(analysis, '_header_fields', rosbags_only)
    slow = load_series(BAGS / 'paper_fx0')
    # joint states, the four cells, /cop/measured and the controller state: 10001 each
    assert len(refused) > 7 * 10000
    assert set(fast) == set(slow)
    for key, value in fast.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, slow[key], err_msg=key)
        elif key not in ('robot', 'plant'):
            assert value == slow[key], key
