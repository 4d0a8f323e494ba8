"""Assembles the sensor streams of one sample (joint states + the load cells) by stamp.

No ROS here. A sample is anchored on its joint-state stamp J. The rule: a load-cell message
belongs to the joint-state stamp nearest to its own, if that is within ``tolerance_ns`` (by
default half a period), one message per stream and sample. A lockstep sim stamps the five
messages of a sample alike; ros2_control's controller manager hands each controller its own
``now()`` in turn, so the broadcasters of one update stamp microseconds apart, in either
order; a driver that stamps each message when it publishes it offsets each stream by its
publishing time, hundreds of microseconds. Any constant offset of a stream under half a
period is thus associated right. With ``period_fraction`` the tolerance follows the period
the joint stamps show (their median gap over the last ``PERIOD_WINDOW``: a skipped message's
double gap does not move it), so a driver at another rate than the nominal one is associated
by the same rule.

Each broadcaster's realtime publisher skips a message while its thread is busy, independently
of the others: such a sample never completes. :meth:`SampleAssembler.pop_newest` hands out the
newest complete sample newer than the last one handed out and drops every older one still
pending: an incomplete one is counted in ``dropped_incomplete``, a complete one (the consumer
fell behind) in ``skipped_stale`` - the consumer acts on the newest sample, never on a backlog.
Each stream sends one message per sample, in stamp order: a joint stamp not newer than the last
one handed out is stale and rejected (``rejected_stale``), and so is a load-cell message not
newer than its own stream's message in that sample (or older than any pending sample could
take). Not "within the tolerance of the last stamp": two updates of a loaded driver can come
closer than that (ros2_control's loop after a late wake-up, a timer catching up), and the
second one's load cells are then its own, not stale. Likewise a sample that holds a stream's
message already takes no second one of that stream: the nearer of two close pending samples
is not robbed by the next update's message. A load-cell message that no joint state came near
(the joint-state broadcaster skipped that sample) waits as an orphan; when it is given up -
not newer than its stream's message in the sample handed out, pushed out by ``max_pending``
newer ones, or at a time-base change - it is counted in ``unmatched``.

The batch form, :func:`associate`, is this rule over recorded stamps (check-driver, the bag
reports, replay-check): every message, in stamp order, through one SampleAssembler, a sample
taken as soon as it is complete - the controller's grouping when it keeps up.

Time-base changes: a complete sample whose stamp is more than ``max_jump_ns`` away from the last
one handed out (a leap forward, or a driver restarted with its clock from zero) is rejected; if
the next complete sample follows it within ``max_jump_ns``, the stream has moved to a new time
base and that sample is handed out (``time_base_changes`` counts it). So one wild stamp costs
one sample, and a restarted driver two, instead of locking the controller out for good.
"""

from collections import deque
import statistics
from typing import Any, Dict, List, Optional, Sequence, Tuple

#: Joint-stamp gaps the measured period is the median of.
PERIOD_WINDOW = 16


class SampleAssembler:
    """Groups the joint states (source 0) and ``n_sources - 1`` load cells by stamp [ns]."""

    def __init__(self, n_sources: int, tolerance_ns: int, max_pending: int = 50,
                 max_jump_ns: int = 1_000_000_000,
                 period_fraction: Optional[float] = None) -> None:
        if tolerance_ns < 0:
            raise ValueError('tolerance_ns must be >= 0')
        if period_fraction is not None and not 0.0 <= period_fraction <= 0.5:
            raise ValueError('period_fraction must be within [0, 0.5]')
        self.n_sources = n_sources
        self.tolerance_ns = int(tolerance_ns)
        self.period_fraction = period_fraction
        self.period_ns: Optional[int] = None      # measured from the joint stamps
        self._gaps: deque = deque(maxlen=PERIOD_WINDOW)
        self._last_joint: Optional[int] = None
        self.max_pending = max_pending
        self.max_jump_ns = max_jump_ns
        self._groups: Dict[int, List[Any]] = {}      # joint stamp -> values (None: missing)
        self._stamps: Dict[int, List[Optional[int]]] = {}   # joint stamp -> each message's
        self._used: List[Optional[int]] = [None] * n_sources  # stamps in the last handed out
        self._complete: List[int] = []                # stamps of complete groups
        self._orphans: List[List[Tuple[int, Any]]] = [[] for _ in range(n_sources)]
        self.last_stamp: Optional[int] = None
        self._candidate: Optional[int] = None
        self.dropped_incomplete = 0
        self.skipped_stale = 0
        self.rejected_stale = 0
        self.rejected_jump = 0
        self.time_base_changes = 0
        self.duplicates = 0
        self.unmatched = 0

    def add(self, source: int, stamp_ns: int, value: Any) -> bool:
        """Add one stream's value; True when a complete sample is ready (:meth:`pop_newest`)."""
        if self._is_stale(source, stamp_ns):
            self.rejected_stale += 1
            return bool(self._complete)
        if source == 0:
            self._add_joints(stamp_ns, value)
        else:
            self._add_corner(source, stamp_ns, value)
        return bool(self._complete)

    def _is_stale(self, source: int, stamp: int) -> bool:
        """Not newer than what the sample handed out last holds of this stream (a joint stamp:
        than that sample), or older than any pending sample could take; a stamp more than
        max_jump_ns back is not stale but a new time base (pop_newest)."""
        last = self.last_stamp
        if last is None or last - stamp > self.max_jump_ns:
            return False
        if source == 0:
            return stamp <= last
        used = self._used[source]
        return (used is not None and stamp <= used) or stamp < last - self.tolerance_ns

    def _measure_period(self, stamp: int) -> None:
        """The tolerance from the joint stamps' period (``period_fraction`` set)."""
        last, self._last_joint = self._last_joint, stamp
        if last is None or stamp <= last:   # the first, reordered, or a new time base
            return
        self._gaps.append(stamp - last)
        if len(self._gaps) == PERIOD_WINDOW:
            self.period_ns = int(statistics.median(self._gaps))
            self.tolerance_ns = int(self.period_fraction * self.period_ns)
            self._gaps.clear()

    def _add_joints(self, stamp: int, value: Any) -> None:
        if self.period_fraction is not None:
            self._measure_period(stamp)
        group = self._groups.get(stamp)
        if group is not None:
            self.duplicates += 1
            group[0] = value
            return
        if len(self._groups) >= self.max_pending:      # the consumer has not popped for long
            oldest = min(self._groups)
            self._remove(oldest)
            if oldest in self._complete:
                self._discard_complete(oldest)
                self.skipped_stale += 1
            else:
                self.dropped_incomplete += 1
        group = self._groups[stamp] = [value] + [None] * (self.n_sources - 1)
        stamps = self._stamps[stamp] = [stamp] + [None] * (self.n_sources - 1)
        for k in range(1, self.n_sources):
            orphans = self._orphans[k]
            if not orphans:
                continue
            near = [i for i, (s, _) in enumerate(orphans) if abs(s - stamp) <= self.tolerance_ns]
            if near:
                i = min(near, key=lambda i: abs(orphans[i][0] - stamp))
                stamps[k], group[k] = orphans.pop(i)
        self._check_complete(stamp, group)

    def _add_corner(self, source: int, stamp: int, value: Any) -> None:
        groups = self._groups
        if stamp in groups and groups[stamp][source] is None:   # stamped alike (a sim)
            near = [stamp]
        else:
            # One message of a stream per sample: a group that has this stream's already
            # does not take another (it is the next update's).
            near = [j for j in groups if abs(stamp - j) <= self.tolerance_ns
                    and groups[j][source] is None]
        if not near:
            orphans = self._orphans[source]
            if len(orphans) >= self.max_pending:
                del orphans[0]
                self.unmatched += 1
            orphans.append((stamp, value))
            return
        j = min(near, key=lambda j: abs(stamp - j))
        groups[j][source] = value
        self._stamps[j][source] = stamp
        self._check_complete(j, groups[j])

    def _remove(self, stamp: int) -> List[Any]:
        """The group of joint stamp ``stamp``, taken out."""
        self._stamps.pop(stamp, None)
        return self._groups.pop(stamp)

    def _check_complete(self, stamp: int, group: List[Any]) -> None:
        if None not in group and stamp not in self._complete:
            self._complete.append(stamp)

    def _discard_complete(self, stamp: int) -> None:
        if stamp in self._complete:
            self._complete.remove(stamp)

    def pop_newest(self) -> Optional[Tuple[int, List[Any]]]:
        """(stamp, values) of the newest complete sample, or None; older pending ones are
        dropped and counted (module docstring)."""
        if not self._complete:
            return None
        stamp = max(self._complete)
        last = self.last_stamp
        if last is not None and not 0 < stamp - last <= self.max_jump_ns:
            cand = self._candidate
            if cand is None or not 0 < stamp - cand <= self.max_jump_ns:
                self._candidate = stamp
                self.rejected_jump += 1
                self._remove(stamp)
                self._discard_complete(stamp)
                return None
            self.time_base_changes += 1
            self._groups = {stamp: self._groups[stamp]}
            self._stamps = {stamp: self._stamps[stamp]}
            self._complete = [stamp]
            self.unmatched += sum(len(o) for o in self._orphans)
            self._orphans = [[] for _ in range(self.n_sources)]
        self._candidate = None
        self._used = self._stamps[stamp]
        values = self._remove(stamp)
        for s in [s for s in self._groups if s < stamp]:
            self._remove(s)
            if s in self._complete:
                self.skipped_stale += 1
            else:
                self.dropped_incomplete += 1
        self._complete = [s for s in self._complete if s > stamp]
        # Orphans this sample's messages outdate (their joint state never came), or that no
        # pending sample could take, are given up.
        floor = stamp - self.tolerance_ns
        for k, o in enumerate(self._orphans):
            if o:
                kept = [(s, v) for s, v in o if s > self._used[k] and s >= floor]
                self.unmatched += len(o) - len(kept)
                o[:] = kept
        self.last_stamp = stamp
        return stamp, values


def associate(joint_stamps: Sequence[int], cell_stamps: Sequence[Sequence[int]],
              period_fraction: float, period_ns: Optional[int] = None,
              max_jump_ns: int = 1_000_000_000) -> Tuple[List[int], List[List[int]]]:
    """The batch form of the rule (module docstring) over recorded stamps [ns]: the indices
    of the joint stamps whose sample completes, and per load-cell stream the index of the
    message that sample took. The messages go through one :class:`SampleAssembler` in stamp
    order (a joint state before load cells stamped alike, as a sim sends them), each sample
    taken when complete. The tolerance starts at ``period_fraction`` of ``period_ns`` (default:
    the median of the first PERIOD_WINDOW joint-stamp gaps, the period the online form
    measures first) and then follows the joint stamps as online."""
    if period_ns is None:
        ordered = sorted(joint_stamps)[:PERIOD_WINDOW + 1]
        gaps = [b - a for a, b in zip(ordered, ordered[1:]) if b > a]
        period_ns = int(statistics.median(gaps)) if gaps else 1_000_000
    streams = [joint_stamps, *cell_stamps]
    a = SampleAssembler(len(streams), int(period_fraction * period_ns),
                        max_jump_ns=max_jump_ns, period_fraction=period_fraction)
    messages = sorted((int(s), source, i) for source, stamps in enumerate(streams)
                      for i, s in enumerate(stamps))
    joints: List[int] = []
    cells: List[List[int]] = [[] for _ in cell_stamps]
    for stamp, source, i in messages:
        if a.add(source, stamp, i):
            done = a.pop_newest()
            if done is not None:
                joints.append(done[1][0])
                for k, j in enumerate(done[1][1:]):
                    cells[k].append(j)
    return joints, cells
