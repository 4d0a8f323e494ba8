"""Counting helpers for replay tests."""

from cop_balance_tools.bags.bag import read_messages
from cop_balance_msgs_py.cdr import header_stamp_ns
from cop_balance_msgs_py import SENSOR_TOPICS


def complete_samples_after(bag, start_s: float) -> int:
    """Samples whose five sensor messages all have a log time >= start_s after the first."""
    msgs = list(read_messages(bag, SENSOR_TOPICS))
    t0 = min(t for _, _, t, _ in msgs) + int(start_s * 1e9)
    per_stamp = {}
    for topic, _, t, data in msgs:
        if t >= t0:
            per_stamp.setdefault(header_stamp_ns(data), set()).add(topic)
    return sum(1 for topics in per_stamp.values() if len(topics) == len(SENSOR_TOPICS))
