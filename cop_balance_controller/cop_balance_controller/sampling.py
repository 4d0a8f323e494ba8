"""Assembles the five sensor streams of one sample (joint states + four corners) by stamp.

No ROS here. A sample is complete when every source has delivered a value with the same stamp;
it is handed out once, in stamp order. A stamp older than the last one handed out is stale and
rejected; incomplete older stamps are dropped (and counted) once a newer stamp completes.
"""

from typing import Any, Dict, List, Optional, Tuple


class SampleAssembler:
    """Collects ``n_sources`` values per integer stamp (ns)."""

    def __init__(self, n_sources: int, max_pending: int = 50) -> None:
        self.n_sources = n_sources
        self.max_pending = max_pending
        self._pending: Dict[int, List[Any]] = {}
        self.last_stamp: Optional[int] = None
        self.dropped_incomplete = 0
        self.rejected_stale = 0
        self.duplicates = 0

    def add(self, stamp_ns: int, source: int, value: Any) -> Optional[Tuple[int, List[Any]]]:
        """Add one value; returns (stamp, values) when that stamp becomes complete."""
        if self.last_stamp is not None and stamp_ns <= self.last_stamp:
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
        older = [s for s in self._pending if s < stamp_ns]
        for s in older:
            del self._pending[s]
        self.dropped_incomplete += len(older)
        self.last_stamp = stamp_ns
        return stamp_ns, slot
