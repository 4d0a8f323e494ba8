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
