"""Records every topic of the graph into a rosbag2 directory (metadata.yaml + zstd MCAP).

Subscriptions take raw CDR (``raw=True``) and hand it to a writer thread through a queue, so the
executor never waits on compression or disk. The contract topics are subscribed at start-up, so
nothing from the first sample on is missed; other topics are discovered periodically. Log times
are the node clock (simulation time with use_sim_time). SIGINT/SIGTERM drain the queue and close
the bag (metadata.yaml is written on close).
"""

import importlib
import queue
import sys
import threading

from cop_balance_msgs_py import NODE_RECORDER, TOPIC_TYPES
from cop_balance_msgs_py.params import ParameterTable, ParamSpec
from cop_balance_msgs_py.qos import qos_for_topic
from cop_balance_msgs_py.runtime import run_node
from rclpy.clock import Clock, ClockType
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
        self._subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)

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
        while True:
            item = self.queue.get()
            if item is None:
                break
            try:
                if item[0] == 'msg':
                    self.bag.write(item[1], item[2], item[3])
                else:
                    self.bag.add_topic(item[1], item[2], item[3])
            except Exception as exc:  # keep draining; report once
                if self.write_error is None:
                    self.write_error = exc
                    print(f'recorder: write failed: {exc}', file=sys.stderr, flush=True)

    def close(self) -> None:
        for sub in self._subs.values():
            if sub is not None:
                self.destroy_subscription(sub)
        self._subs = {}
        self.queue.put(None)
        self._thread.join()
        self.bag.close()
        total = sum(self.bag.counts.values())
        self.get_logger().info(f'closed {self.bag.path}: {total} messages '
                               f'({len(self.bag.counts)} topics)')


def main(args=None) -> int:
    return run_node(RecorderNode, args, on_shutdown=lambda node: node.close())


if __name__ == '__main__':
    sys.exit(main())
