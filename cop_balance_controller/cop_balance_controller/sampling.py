"""Assembles the five sensor streams of one sample (joint states + four corners) by stamp.

No ROS here. A sample is complete when every source has delivered a value with the same stamp;
it is handed out once, in stamp order. A stamp older than the last one handed out is stale and
rejected; incomplete older stamps are dropped (and counted) once a newer stamp completes.

Time-base changes: a complete sample whose stamp is more than ``max_jump_ns`` away from the last
one handed out (a leap forward, or a driver restarted with its clock from zero) is rejected; if
the next complete sample follows it within ``max_jump_ns``, the stream has moved to a new time
base and that sample is handed out (``time_base_changes`` counts it). So one wild stamp costs
one sample, and a restarted driver two, instead of locking the controller out for good.
"""

from typing import Any, Dict, List, Optional, Tuple


class SampleAssembler:
    """Collects ``n_sources`` values per integer stamp (ns)."""

    def __init__(self, n_sources: int, max_pending: int = 50,
                 max_jump_ns: int = 1_000_000_000) -> None:
        self.n_sources = n_sources
        self.max_pending = max_pending
        self.max_jump_ns = max_jump_ns
        self._pending: Dict[int, List[Any]] = {}
        self.last_stamp: Optional[int] = None
        self._candidate: Optional[int] = None
        self.dropped_incomplete = 0
        self.rejected_stale = 0
        self.rejected_jump = 0
        self.time_base_changes = 0
        self.duplicates = 0

    def add(self, stamp_ns: int, source: int, value: Any) -> Optional[Tuple[int, List[Any]]]:
        """Add one value; returns (stamp, values) when that stamp becomes complete."""
        last = self.last_stamp
        if last is not None and stamp_ns <= last and last - stamp_ns <= self.max_jump_ns:
            self.rejected_stale += 1
            return None
        slot = self._pending.get(stamp_ns)
        if slot is None:
            if len(self._pending) >= self.max_pending:
                oldest = min(self._pending)
                del self._pending[oldest]
                self.dropped_incomplete += 1
            slot = self._pending[stamp_ns] = [None] * self.n_sources
        if slot[source] is not None:
            self.duplicates += 1
        slot[source] = value
        if any(v is None for v in slot):
            return None
        del self._pending[stamp_ns]
        if last is not None and not 0 < stamp_ns - last <= self.max_jump_ns:
            cand = self._candidate
            if cand is None or not 0 < stamp_ns - cand <= self.max_jump_ns:
                self._candidate = stamp_ns
                self.rejected_jump += 1
                return None
            self.time_base_changes += 1
            self._pending.clear()
        self._candidate = None
        older = [s for s in self._pending if s < stamp_ns]
        for s in older:
            del self._pending[s]
        self.dropped_incomplete += len(older)
        self.last_stamp = stamp_ns
        return stamp_ns, slot
