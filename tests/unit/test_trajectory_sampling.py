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


MS = 1_000_000


def offer(a, stamp, source, value):
    """One message into the assembler, and the sample it completes (the controller's use)."""
    return a.pop_newest() if a.add(source, stamp, value) else None


def test_assembler_completes_once_per_stamp():
    a = SampleAssembler(3, tolerance_ns=0)
    assert offer(a, 10, 0, 'q') is None
    assert offer(a, 10, 2, 'f2') is None
    assert offer(a, 10, 1, 'f1') == (10, ['q', 'f1', 'f2'])
    # A late duplicate of a handed-out stamp is stale.
    assert offer(a, 10, 0, 'q') is None and a.rejected_stale == 1


def test_assembler_drops_incomplete_older_stamps():
    a = SampleAssembler(2, tolerance_ns=0)
    offer(a, 1, 0, 'a')            # stamp 1 never completes
    assert offer(a, 2, 0, 'b') is None
    assert offer(a, 2, 1, 'c') == (2, ['b', 'c'])
    assert a.dropped_incomplete == 1
    assert offer(a, 1, 1, 'late') is None and a.rejected_stale == 1


def test_assembler_rejects_one_wild_stamp_and_follows_a_new_time_base():
    # max_jump 1 s (1e9 ns). Samples at 1, 2 ms; one set stamped +1 h is rejected (one sample
    # lost), the stream continues at 3 ms; then the driver restarts its clock at 0: the first
    # sample there is rejected, the second (1 ms later) accepted as the new time base.
    a = SampleAssembler(2, tolerance_ns=0)
    ms = MS

    def full(stamp):
        offer(a, stamp, 0, 'j')
        return offer(a, stamp, 1, 'f')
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


def test_assembler_groups_stamps_near_the_joint_stamp():
    # ros2_control: each broadcaster stamps one update with its own now(), microseconds apart
    # and in either order (a corner may come before the joint states). Tolerance 0.3 ms of a
    # 1 ms period: the five messages of one update group, those of the next update do not.
    a = SampleAssembler(5, tolerance_ns=300_000)
    J = 1000 * MS
    assert offer(a, J - 4_000, 3, 'c3') is None        # stamped before the joint states
    assert offer(a, J, 0, 'q') is None
    assert offer(a, J + 3_000, 1, 'c1') is None
    assert offer(a, J + 6_000, 2, 'c2') is None
    assert offer(a, J + 9_000, 4, 'c4') == (J, ['q', 'c1', 'c2', 'c3', 'c4'])
    # Next update, 1 ms later: a corner 0.7 ms from it belongs to neither (dropped, unused).
    K = J + MS
    for k, dt in enumerate((0, 2_000, 5_000, 8_000)):
        assert offer(a, K + dt, k, f'x{k}') is None
    assert offer(a, K + 700_000, 4, 'far') is None
    assert offer(a, K + 11_000, 4, 'x4') == (K, ['x0', 'x1', 'x2', 'x3', 'x4'])


def test_assembler_hands_out_the_newest_complete_sample_and_counts_the_rest():
    # A broadcaster skipped its message of sample 1 (never complete: dropped_incomplete);
    # samples 2 and 3 arrive together (a backlog): only 3 is handed out, 2 is counted as
    # skipped_stale.
    a = SampleAssembler(3, tolerance_ns=300_000)
    for stamp in (1 * MS, 2 * MS, 3 * MS):
        a.add(0, stamp, f'q{stamp // MS}')
        if stamp != 1 * MS:
            a.add(1, stamp + 1_000, 'f')
        a.add(2, stamp + 2_000, 'g')
    assert a.pop_newest() == (3 * MS, ['q3', 'f', 'g'])
    assert a.pop_newest() is None
    assert (a.dropped_incomplete, a.skipped_stale) == (1, 1)


def test_assembler_counts_what_max_pending_pushes_out_as_pop_newest_would():
    # A consumer that does not pop (a controller standing still) while the stream goes on:
    # the oldest pending sample goes at max_pending, counted as the backlog pop_newest would
    # have dropped - complete ones skipped_stale, incomplete ones dropped_incomplete.
    a = SampleAssembler(2, tolerance_ns=0, max_pending=3)
    for stamp in (1, 2, 3, 4):
        a.add(0, stamp, 'q')
        if stamp % 2:                          # 1 and 3 complete, 2 and 4 never do
            a.add(1, stamp, 'f')
    assert (a.skipped_stale, a.dropped_incomplete) == (1, 0)      # 1 pushed out by 4
    a.add(0, 5, 'q')
    assert (a.skipped_stale, a.dropped_incomplete) == (1, 1)      # 2 pushed out by 5
    assert a.pop_newest() == (3, ['q', 'f'])


def test_assembler_counts_cell_messages_whose_joint_state_never_came():
    # The joint-state broadcaster skipped samples 2 and 3: their cell messages wait as orphans
    # and are given up, counted in `unmatched`, when sample 4 is handed out (older than it);
    # one pushed out by max_pending newer orphans, and the orphans a time-base change drops,
    # count too. Nothing else counts them: no joint state, no pending sample.
    a = SampleAssembler(3, tolerance_ns=0, max_pending=2)
    for stamp in (1, 2, 3, 4):
        if stamp in (1, 4):
            a.add(0, stamp, 'q')
        a.add(1, stamp, 'f')
        a.add(2, stamp, 'g')
    assert a.pop_newest() == (4, ['q', 'f', 'g'])
    assert (a.unmatched, a.dropped_incomplete, a.skipped_stale) == (4, 0, 1)
    for stamp in (5, 6, 7):                      # stream 1 only, no joint states
        a.add(1, stamp, 'f')
    assert a.unmatched == 5                      # 5 pushed out by 7 (max_pending 2)
    big = 10 * 1_000_000_000                     # a new time base: 6 and 7 go with the old one
    for stamp in (big, big + 1):
        for source, v in ((0, 'q'), (1, 'f'), (2, 'g')):
            a.add(source, stamp, v)
        a.pop_newest()
    assert a.time_base_changes == 1 and a.unmatched == 7


def test_assembler_rejects_a_negative_tolerance():
    with pytest.raises(ValueError, match='tolerance'):
        SampleAssembler(2, tolerance_ns=-1)


def test_assembler_associates_streams_stamped_at_publish_time():
    # A driver that stamps each message when it publishes it: joint states at the cycle's
    # start, the four wrenches 120, 240, 360 and 450 us later, each message arriving when it
    # is published (in stamp order, across cycles). Half a period of a 1 ms period: each
    # load cell goes to the nearest joint stamp, so every cycle completes - with 0.3 of a
    # period (the former rule) the 360 and 450 us streams never found their sample.
    offsets = (0, 120_000, 240_000, 360_000, 450_000)
    for fraction, complete in ((0.5, 20), (0.3, 0)):
        a = SampleAssembler(5, tolerance_ns=int(fraction * MS))
        done = []
        for cycle in range(20):
            J = (100 + cycle) * MS
            for k, off in enumerate(offsets):
                got = offer(a, J + off, k, (cycle, k))
                if got:
                    done.append(got)
        assert len(done) == complete
        if complete:
            assert all(stamp == (100 + c) * MS and values == [(c, k) for k in range(5)]
                       for c, (stamp, values) in enumerate(done))


def test_assembler_tolerance_follows_the_joint_stamps_period():
    # Nominal 1 kHz (0.5 ms of tolerance), a driver at 500 Hz whose last wrench is stamped
    # 0.9 ms after its joint states: once 16 joint gaps of 2 ms are seen, the tolerance is
    # half of 2 ms and the samples complete. A skipped joint-state message (a 4 ms gap) does
    # not move the median period.
    a = SampleAssembler(2, tolerance_ns=MS // 2, period_fraction=0.5)
    done = []
    for cycle in range(40):
        J = (100 + 2 * cycle) * MS
        if cycle != 5:
            a.add(0, J, 'q')
        if a.add(1, J + 900_000, 'f'):
            done.append(a.pop_newest()[0])
    assert a.period_ns == 2 * MS and a.tolerance_ns == MS
    assert done and done[0] <= (100 + 2 * 18) * MS      # from the 17th joint message on
    assert done == [(100 + 2 * c) * MS for c in range((done[0] // MS - 100) // 2, 40)]


def test_assembler_rejects_a_period_fraction_over_one_half():
    with pytest.raises(ValueError, match='period_fraction'):
        SampleAssembler(2, tolerance_ns=0, period_fraction=0.6)


def test_assembler_takes_two_updates_closer_than_the_tolerance():
    # A loaded driver's updates can come closer than half a period: ros2_control_node's loop
    # (controller_manager/src/sleeping_policies.cpp) sleeps until the next period and starts
    # it at once when it woke late, an rclpy timer catches up. 1 ms period (tolerance
    # 0.5 ms), updates at J, J + 0.2 ms, J + 1.2 ms; the load cells stamped 4-40 us before the
    # joint states (the genuine broadcasters' order) and arriving before them. Each update is
    # its own sample: none of its cells is taken for stale (they are newer than their
    # stream's message in the sample handed out) or given to the other update. (Measured with
    # the in-process fault driver under two busy loops: 212 of 4216 gaps under half a period,
    # 311 cells rejected as stale and a 'stamps' WARN half of the time.)
    a = SampleAssembler(5, tolerance_ns=MS // 2)
    done = []
    for J in (100 * MS, 100 * MS + 200_000, 101 * MS + 200_000):
        for k, before in enumerate((4_000, 20_000, 30_000, 40_000), start=1):
            got = offer(a, J - before, k, (J, k))
            assert got is None
        got = offer(a, J, 0, (J, 0))
        done.append(got)
    assert [d[0] for d in done] == [100 * MS, 100 * MS + 200_000, 101 * MS + 200_000]
    assert all(values == [(J, k) for k in range(5)] for J, values in done)
    assert (a.rejected_stale, a.dropped_incomplete, a.unmatched, a.duplicates) == (0, 0, 0, 0)


def test_assembler_gives_a_pending_sample_one_message_per_stream():
    # Two updates 0.3 ms apart, the first still missing one cell when the second's cells come
    # (nearest to the first, which has them already): they go to the second, not over the
    # first's; a late repeat of a cell of the sample handed out is stale.
    a = SampleAssembler(3, tolerance_ns=MS // 2)
    J, K = 100 * MS, 100 * MS + 300_000
    offer(a, J, 0, 'qJ')
    offer(a, J + 1_000, 1, 'fJ')
    assert offer(a, K - 200_000, 1, 'fK') is None         # nearer J, but J has stream 1
    offer(a, K, 0, 'qK')
    assert offer(a, J + 2_000, 2, 'gJ') == (J, ['qJ', 'fJ', 'gJ'])
    assert offer(a, K + 2_000, 2, 'gK') == (K, ['qK', 'fK', 'gK'])
    assert offer(a, K + 2_000, 2, 'gK again') is None and a.rejected_stale == 1


def genuine_streams(cycles=2000, seed=7):
    """Stamps [ns] of the five streams of a genuine controller manager at 1 kHz, each with its
    (cycle, stream) tag, in stamp order: the broadcasters' offsets and spread as measured
    with the genuine stack (tests/ros2_control_driver.py's GENUINE_OFFSETS_US, SPREAD_US,
    SPREAD_CAP_US), each message skipped with probability 0.01 (realtime_tools'
    RealtimePublisher: a failed try-lock), and every 100 cycles a 5 ms overrun with
    ``overruns.manage: false`` (ros2_control_node, sleeping_policies.cpp): the loop then
    sleeps until the missed cycles' times, which have passed, so those cycles run back to
    back, each update's now() about 40 us after the previous one's."""
    import random
    from ros2_control_driver import GENUINE_OFFSETS_US, SPREAD_CAP_US, SPREAD_US
    rnd = random.Random(seed)
    t, messages = 100 * MS, []
    for cycle in range(cycles):
        if cycle % 100 == 50:
            t += 5 * MS
        for stream, offset in enumerate(GENUINE_OFFSETS_US):
            spread = min(rnd.expovariate(1.0 / SPREAD_US), SPREAD_CAP_US) if offset else 0.0
            if rnd.random() >= 0.01:
                messages.append((t + int(1000 * (offset - spread)), stream, (cycle, stream)))
        late = 0 < cycle % 100 - 50 <= 5
        t += 40_000 if late or cycle % 100 == 50 else MS
    return sorted(messages)


def test_check_driver_and_the_reports_associate_as_the_controller_does():
    """The batch form (analysis.group_by_stamp: what check-driver, replay-check and the
    reports call) and the controller's online assembler (fed in stamp order, a sample taken
    when complete, as the node does) group the genuine controller manager's streams alike:
    the same samples of the same messages - through the back-to-back cycles too, where the
    former batch rule (each joint stamp's nearest message of each stream within half the
    whole run's median period) gave two samples the same message. Outside the bursts every
    sample holds its own update's messages; inside them a broadcaster's spread can stamp the
    next update's message nearer (40 us apart, offsets down to -31 us): both forms then take
    the same one."""
    from cop_balance_tools.reports.analysis import group_by_stamp
    messages = genuine_streams()
    online = SampleAssembler(5, tolerance_ns=MS // 2, period_fraction=0.5)
    taken = [got for stamp, stream, tag in messages
             if (got := offer(online, stamp, stream, tag)) is not None]

    def own(values):
        return values == [(values[0][0], k) for k in range(5)]

    def in_burst(cycle):
        return 50 <= cycle % 100 <= 57
    assert all(own(values) for _, values in taken if not in_burst(values[0][0]))
    streams = [[(s, tag) for s, k, tag in messages if k == stream] for stream in range(5)]
    idx, picks = group_by_stamp([s for s, _ in streams[0]],
                                [[s for s, _ in st] for st in streams[1:]])
    batch = [[streams[0][i][1]] + [streams[k + 1][p[n]][1] for k, p in enumerate(picks)]
             for n, i in enumerate(idx)]
    assert batch == [values for _, values in taken]
    # Outside the bursts, every update none of whose five messages was skipped is a sample.
    tags = {tag for _, _, tag in messages}
    whole = [c for c in range(2000) if all((c, k) in tags for k in range(5))
             and not in_burst(c)]
    assert [values[0][0] for _, values in taken if not in_burst(values[0][0])] == whole
