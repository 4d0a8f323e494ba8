"""Desired-CoP schedule and the same-stamp sample assembler."""

import pytest

from cop_balance_controller.sampling import SampleAssembler
from cop_balance_controller.trajectory import PAPER_POSITIONS, PAPER_TIMES, Schedule


def test_paper_schedule_left_right_left():
    s = Schedule(PAPER_TIMES, PAPER_POSITIONS)
    assert [s(t) for t in (0.0, 0.49, 0.5, 3.4, 3.5, 6.5, 10.0)] == \
        [0.0, 0.0, 0.04, 0.04, -0.04, 0.04, 0.04]


def test_ramp_interpolates_linearly():
    # From 0 to 0.04 over 0.2 s starting at t = 1: halfway at t = 1.1 -> 0.02.
    s = Schedule([0.0, 1.0], [0.0, 0.04], ramp=0.2)
    assert s(1.1) == pytest.approx(0.02)
    assert s(1.2) == pytest.approx(0.04)
    assert s(0.9) == 0.0


@pytest.mark.parametrize('times,positions,ramp,match', [
    ([0.0, 1.0], [0.0], 0.0, 'same'),
    ([1.0, 0.5], [0.0, 0.01], 0.0, 'non-decreasing'),
    ([0.0, 1.0], [0.0, 0.5], 0.0, 'within'),
    ([0.0, 1.0], [0.0, float('nan')], 0.0, 'finite'),
    ([0.0, 0.1], [0.0, 0.01], 0.5, 'ramp_time'),
])
def test_schedule_rejects_bad_input(times, positions, ramp, match):
    with pytest.raises(ValueError, match=match):
        Schedule(times, positions, ramp)


def test_assembler_completes_once_per_stamp():
    a = SampleAssembler(3)
    assert a.add(10, 0, 'q') is None
    assert a.add(10, 2, 'f2') is None
    assert a.add(10, 1, 'f1') == (10, ['q', 'f1', 'f2'])
    # A late duplicate of a handed-out stamp is stale.
    assert a.add(10, 0, 'q') is None and a.rejected_stale == 1


def test_assembler_drops_incomplete_older_stamps():
    a = SampleAssembler(2)
    a.add(1, 0, 'a')            # stamp 1 never completes
    assert a.add(2, 0, 'b') is None
    assert a.add(2, 1, 'c') == (2, ['b', 'c'])
    assert a.dropped_incomplete == 1
    assert a.add(1, 1, 'late') is None and a.rejected_stale == 1


def test_assembler_rejects_one_wild_stamp_and_follows_a_new_time_base():
    # max_jump 1 s (1e9 ns). Samples at 1, 2 ms; one set stamped +1 h is rejected (one sample
    # lost), the stream continues at 3 ms; then the driver restarts its clock at 0: the first
    # sample there is rejected, the second (1 ms later) accepted as the new time base.
    a = SampleAssembler(2)
    ms = 1_000_000

    def full(stamp):
        a.add(stamp, 0, 'j')
        return a.add(stamp, 1, 'f')
    assert full(1 * ms)[0] == 1 * ms
    assert full(2 * ms)[0] == 2 * ms
    assert full(3600 * 1000 * ms) is None
    assert full(3 * ms)[0] == 3 * ms
    assert a.rejected_jump == 1 and a.time_base_changes == 0
    # Restart of the driver clock: 3 ms -> 0.5 ms is only 2.5 ms back, so stale...
    assert full(ms // 2) is None and a.rejected_stale == 2  # both messages of the set
    # ...but a restart after a long run (last at 3 ms here, so move the run on to 10 s first).
    assert full(10_000 * ms) is None       # a 10 s leap: rejected,
    assert full(10_001 * ms)[0] == 10_001 * ms   # and confirmed by the next sample
    assert full(1 * ms) is None            # driver restarted at t = 1 ms: rejected once
    assert full(2 * ms)[0] == 2 * ms       # new time base
    assert a.time_base_changes == 2 and a.rejected_jump == 3
