"""Records every topic of the graph into a rosbag2 directory (metadata.yaml + zstd MCAP).

Subscriptions take raw CDR (``raw=True``) and hand it to a writer thread through a queue, so the
executor never waits on compression or disk. The contract topics are subscribed at start-up, so
nothing from the first sample on is missed; other topics are discovered periodically. Log times
are the node clock (simulation time with use_sim_time). SIGINT/SIGTERM drain the queue and close
the bag (metadata.yaml is written on close).

Crash safety: the writer closes a chunk and flushes it to the disk every ``flush_period`` (wall
time), so SIGKILL loses at most that much plus what is still queued; ``cop-balance bag recover``
then rebuilds the summary and metadata.yaml. A write error (full disk, file size limit) stops
writing, is logged once with the number of messages that could not be stored, and makes the
node exit non-zero; what was flushed before stays recoverable. Messages the middleware reports
lost (QoS message-lost events) are counted per topic and logged.
"""

import importlib
import queue
import sys
import threading
import time

from cop_balance_msgs_py import NODE_RECORDER, TOPIC_TYPES
from cop_balance_msgs_py.params import ParameterTable, ParamSpec
from cop_balance_msgs_py.qos import qos_for_topic
from cop_balance_msgs_py.runtime import run_node
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cop_balance_controller.bag import BagWriter, known_type, qos_from_rclpy

PARAMS = (
    ParamSpec('bag_path', '', 'directory of the bag to create (must not exist)',
              read_only=True),
    ParamSpec('topics', [''], 'topics to record (empty: every topic of the graph)',
              read_only=True),
    ParamSpec('discovery_period', 0.5, 'period of the topic discovery', 's', (0.01, 60.0),
              read_only=True),
    ParamSpec('flush_period', 0.05, 'close the open chunk and flush it to disk this often '
              '(bounds what a crash loses)', 's', (0.001, 60.0), read_only=True),
)


def message_class(msgtype: str):
    """'pkg/msg/Name' -> the rclpy message class."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


class RecorderNode(Node):

    def __init__(self) -> None:
        super().__init__(NODE_RECORDER)
        self.table = ParameterTable(self, PARAMS, self._check)
        v = self.table.values
        self.only = {t for t in v['topics'] if t}
        self.bag = BagWriter(v['bag_path'])
        self.queue = queue.SimpleQueue()
        self.received = {}
        self.lost = {}        # topic -> messages the middleware reported lost
        self.unwritten = 0    # messages received but not stored (write error)
        self.flush_period = v['flush_period']
        self._subs = {}
        self._thread = threading.Thread(target=self._write_loop, name='bag_writer', daemon=True)
        self.write_error = None
        self._thread.start()
        for topic, msgtype in TOPIC_TYPES.items():
            if not self.only or topic in self.only:
                self._subscribe(topic, msgtype, qos_for_topic(topic), contract=True)
        self.create_timer(v['discovery_period'], self._discover,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'recording to {v["bag_path"]}')

    @staticmethod
    def _check(values) -> None:
        if not values['bag_path']:
            raise ValueError('bag_path must be set')

    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile, contract=False) -> None:
        offered = qos
        # KEEP_ALL on the recorder's side: a reliable writer then waits for the recorder instead
        # of overwriting samples it has not taken yet (bursts, fast replays). The bag keeps the
        # QoS the publishers offer.
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=qos.reliability,
                         durability=qos.durability)
        if not known_type(msgtype):
            self.get_logger().warning(f'not recording {topic}: no definition for {msgtype}')
            self._subs[topic] = None
            return
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f'not recording {topic}: cannot import {msgtype}')
            self._subs[topic] = None
            return
        self.queue.put(('topic', topic, msgtype, [qos_from_rclpy(offered)]))
        self.received[topic] = 0
        put, clock = self.queue.put, self.get_clock()

        def callback(data, topic=topic):
            put(('msg', topic, clock.now().nanoseconds, data))
            self.received[topic] += 1

        def on_lost(info, topic=topic):
            n = info.total_count_change
            self.lost[topic] = self.lost.get(topic, 0) + n
            self.get_logger().warning(f'{topic}: middleware reports {n} messages lost '
                                      f'({self.lost[topic]} in total)')
        events = SubscriptionEventCallbacks(message_lost=on_lost)
        self._subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True,
                                                     event_callbacks=events)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or (self.only and topic not in self.only):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            qos = QoSProfile(depth=1000)
            offered = [i.qos_profile for i in infos]
            if all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered):
                qos.reliability = ReliabilityPolicy.RELIABLE
            else:
                qos.reliability = ReliabilityPolicy.BEST_EFFORT
            if all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered):
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            self._subscribe(topic, types[0], qos)

    def _write_loop(self) -> None:
        period = self.flush_period
        next_flush = time.monotonic() + period
        while True:
            try:
                item = self.queue.get(timeout=period)
            except queue.Empty:
                item = ()
            if item is None:
                break
            if self.write_error is not None:
                self.unwritten += item[0] == 'msg' if item else 0
                continue
            try:
                if item and item[0] == 'msg':
                    self.bag.write(item[1], item[2], item[3])
                elif item:
                    self.bag.add_topic(item[1], item[2], item[3])
                now = time.monotonic()
                if now >= next_flush:
                    self.bag.flush()
                    next_flush = now + period
            except Exception as exc:  # full disk, size limit, ...: stop writing, say so once
                self.write_error = exc
                self.unwritten += 1 if item and item[0] == 'msg' else 0
                self.get_logger().error(
                    f'writing {self.bag.path} failed: {exc}; no further messages are stored '
                    '(what was flushed before is kept: cop-balance bag recover '
                    f'{self.bag.path})')

    def close(self) -> None:
        for sub in self._subs.values():
            if sub is not None:
                self.destroy_subscription(sub)
        self._subs = {}
        self.queue.put(None)
        self._thread.join()
        total = sum(self.bag.counts.values())
        lost = sum(self.lost.values())
        if self.write_error is None:
            try:
                self.bag.close()
            except Exception as exc:
                self.write_error = exc
        if self.write_error is not None:
            self.get_logger().error(
                f'bag {self.bag.path} incomplete: {self.write_error}; {total} messages '
                f'written, {self.unwritten} received but not stored; run cop-balance bag '
                f'recover {self.bag.path}')
            return 1
        self.get_logger().info(f'closed {self.bag.path}: {total} messages '
                               f'({len(self.bag.counts)} topics), {lost} reported lost by the '
                               'middleware')
        return 0


def main(args=None) -> int:
    return run_node(RecorderNode, args, on_shutdown=lambda node: node.close(),
                    drain=lambda node: sum(node.received.values()))


if __name__ == '__main__':
    sys.exit(main())
