"""check-driver's stream rows from synthetic stamps (driver_check._check_streams, no ROS graph):
one stall of a driver is a warning row, a repeated one fails."""

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from cop_balance_msgs_py import CORNER_NAMES, JOINT_NAMES
from cop_balance_tools.robot_tools.driver_check import _check_streams, Check, print_table

PERIOD_NS = 1_000_000      # 1 kHz
WEIGHT_N = 20.0            # a robot of about 2 kg standing (synthetic)


def streams(gaps_ms):
    """3 s at 1 kHz stamped on the wall clock, with no sample during each gap [ms] (a driver
    that stalled: its next stamp is the wall time it resumed at), every 0.5 s from 1 s."""
    stamps, t = [], 0
    gap_at = {1000 + 500 * k: g for k, g in enumerate(gaps_ms)}
    for k in range(3000):
        stamps.append(t)
        t += PERIOD_NS * gap_at.get(k, 1)
    js, wr = [], {c: [] for c in CORNER_NAMES}
    for s in stamps:
        m = JointState(name=list(JOINT_NAMES), position=[0.0] * 4, velocity=[0.0] * 4,
                       effort=[0.0] * 4)
        js.append((s, m))
        for c in CORNER_NAMES:
            w = WrenchStamped()
            w.header.frame_id = f'{c}_load_cell'
            w.wrench.force.z = WEIGHT_N / 4
            wr[c].append((s, w))
    elapsed = (stamps[-1] - stamps[0]) * 1e-9
    return _check_streams(js, wr, elapsed, 1000.0, WEIGHT_N, 0.3)


def rows(checks, prefix):
    return [c for c in checks if c.name.startswith(prefix)]


def test_one_stall_is_a_warning():
    checks = streams([30])                      # one 30 ms stall
    jst = rows(checks, 'stream /joint_states')[0]
    assert jst.ok and jst.warning and '1 stamp jumps' in jst.detail, jst
    assert all(c.ok for c in checks), checks


def test_a_repeated_stall_fails():
    checks = streams([30, 30])
    for c in rows(checks, 'stream '):
        assert not c.ok and '2 stamp jumps' in c.detail, c


def test_no_stall_no_warning_and_the_table_says_warn(capsys):
    checks = streams([])
    assert all(c.ok and not c.warning for c in checks)
    print_table(streams([30]))
    out = capsys.readouterr().out
    assert 'WARN  stream /joint_states' in out and '0 failed (5 passed with a warning)' in out
    assert isinstance(checks[0], Check)
