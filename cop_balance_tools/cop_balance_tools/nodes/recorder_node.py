"""Records every topic of the graph into a rosbag2 directory (metadata.yaml + zstd MCAP).

Subscriptions take raw CDR (``raw=True``) and hand it to a writer thread through a queue, so the
executor never waits on compression or disk. The contract topics are subscribed at start-up, so
nothing from the first sample on is missed; other topics are discovered periodically. As
rosbag2 does, a topic's entry in the bag lists the QoS each of its publishers offers (one entry
per publisher), read from the graph when its first message arrives (a topic without messages:
when the bag closes).
SIGINT/SIGTERM drain the queue and close the bag (metadata.yaml is written on close).

Log times are the node clock at reception, as rosbag2's: with use_sim_time the newest /clock
received, which the recorder reads from the /clock stream it records (its node clock follows).
rclpy's time source would add a second, best-effort /clock subscription to the process; that
reader cost the lockstep loop about 5 % of its rate on 2 cores. Only when /clock is not among
the recorded topics does the time source keep its own. use_sim_time is fixed while recording.

Crash safety: the writer closes a chunk and flushes it to the disk every ``flush_period`` (wall
time), so SIGKILL loses at most that much plus what is still queued; ``cop-balance bag recover``
then rebuilds the summary and metadata.yaml. A write error (full disk, file size limit) stops
writing, is logged once with the number of messages that could not be stored, and makes the
node exit non-zero; what was flushed before stays recoverable. Messages the middleware reports
lost (QoS message-lost events, read every EVENTS_PERIOD: runtime.PolledEvents) are counted
per topic and logged.

Status: a DiagnosticStatus (contract.STATUS_RECORDER) on /diagnostics once a second and
whenever the publishers its readers have matched change: the bag, messages received and lost,
and per topic the matched publishers (contract.MATCHED_WRITERS), so a launcher can tell when
every sample from now on will reach the bag.
"""

import importlib
import queue
import sys
import threading
import time

from cop_balance_msgs_py import (MATCHED_WRITERS, NODE_RECORDER, relative, STATUS_RECORDER,
                                 TOPIC_CLOCK, TOPIC_DIAGNOSTICS, TOPIC_TYPES)
from cop_balance_msgs_py.cdr import CdrError, decode_clock
from cop_balance_msgs_py.params import ParameterTable, ParamSpec
from cop_balance_msgs_py.qos import qos_for_topic, STATUS_QOS
from cop_balance_msgs_py.runtime import decode_raw, PolledEvents, run_node, stamp_to_ns
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import QoSSubscriptionEventType, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_policy_name_from_kind, QoSProfile,
                       ReliabilityPolicy)
from rclpy.time import Time
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock as ClockMsg

from cop_balance_tools.bags.bag import BagWriter, known_type, qos_from_rclpy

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


BATCH_PERIOD = 0.005  # [s] the writer thread takes the queue's messages this often
MATCH_PERIOD = 0.05   # [s] the readers' matched publishers are looked at this often
STATUS_PERIOD = 1.0   # [s] the status goes out at least this often
EVENTS_PERIOD = 0.2   # [s] the readers' QoS events (lost messages) are read this often


def message_class(msgtype: str):
    """'pkg/msg/Name' -> the rclpy message class."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def detach_time_source(node: Node) -> None:
    """Stop rclpy's time source of ``node`` from subscribing /clock: the recorder sets its clock
    from the /clock it records. rclpy has no public API for this; it uses ``Node._time_source``
    (rclpy 7.1.6), and tests/node/test_nodes.py checks that the recorder then has one /clock
    subscription only, so a change in rclpy fails there instead of doubling the readers."""
    node._time_source.detach_node()


class RecorderNode(Node):

    def __init__(self, **node_kwargs) -> None:
        super().__init__(NODE_RECORDER, **node_kwargs)
        self.table = ParameterTable(self, PARAMS, self._check)
        v = self.table.values
        self._check(v)
        self.only = {self.resolve_topic_name(t) for t in v['topics'] if t}
        # In a namespace the recorder records that namespace's topics (one robot of several);
        # in the root namespace every topic of the graph.
        ns = self.get_namespace()
        self._prefix = '' if ns == '/' else ns.rstrip('/') + '/'
        self._clock_topic = self.resolve_topic_name(relative(TOPIC_CLOCK))
        self.bag = BagWriter(v['bag_path'])
        self.queue = queue.SimpleQueue()
        self.received = {}
        self.lost = {}        # topic -> messages the middleware reported lost
        self.unwritten = 0    # messages received but not stored (write error)
        self.flush_period = v['flush_period']
        self._subs = {}
        self._events = PolledEvents(self.context)   # message lost, incompatible QoS
        self._types = {}      # topic -> message type of the subscribed topics
        # Log times from the recorded /clock (module docstring); the node clock follows it.
        self._clock_ns = 0
        self._clock_backup = None
        self._clock_from_stream = bool(self.get_parameter('use_sim_time').value) and \
            (not self.only or self._clock_topic in self.only)
        if self._clock_from_stream:
            detach_time_source(self)
        self.add_on_set_parameters_callback(self._fixed_time_base)
        self._thread = threading.Thread(target=self._write_loop, name='bag_writer', daemon=True)
        self.write_error = None
        self._thread.start()
        for topic, msgtype in TOPIC_TYPES.items():
            name = self.resolve_topic_name(relative(topic))
            if not self.only or name in self.only:
                self._subscribe(name, msgtype, qos_for_topic(topic), contract=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(v['discovery_period'], self._discover, clock=steady)
        self._pub_diag = self.create_publisher(DiagnosticArray, relative(TOPIC_DIAGNOSTICS),
                                               STATUS_QOS)
        self._matched = None
        self._status_due = 0.0
        self.create_timer(MATCH_PERIOD, self._report, clock=steady)
        self.create_timer(EVENTS_PERIOD, self._events.poll, clock=steady)
        self.get_logger().info(f'recording to {v["bag_path"]}')

    def _fixed_time_base(self, params) -> SetParametersResult:
        now = self.get_parameter('use_sim_time').value
        if any(p.name == 'use_sim_time' and p.value != now for p in params):
            return SetParametersResult(successful=False, reason='use_sim_time is fixed while '
                                       'recording (log times must not change time base)')
        return SetParametersResult(successful=True)

    def _on_clock(self, data) -> None:
        try:
            ns = decode_raw(data, decode_clock, ClockMsg, lambda m: stamp_to_ns(m.clock))
        except CdrError:
            return  # recorded as it came; the log time stays where it was
        self._clock_ns = ns
        self.get_clock().set_ros_time_override(Time(nanoseconds=ns))

    @staticmethod
    def _check(values) -> None:
        if not values['bag_path']:
            raise ValueError('bag_path must be set')

    def _subscribe(self, topic: str, msgtype: str, qos: QoSProfile, contract=False) -> None:
        # KEEP_ALL on the recorder's side: a reliable writer then waits for the recorder instead
        # of overwriting samples it has not taken yet (bursts, fast replays). The bag keeps the
        # QoS the publishers offer (_announce).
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
        self._types[topic] = msgtype
        self.received[topic] = 0
        put, clock, received = self.queue.put, self.get_clock(), self.received
        announce = self._announce
        if not self._clock_from_stream:
            def callback(data, topic=topic):
                if not received[topic]:
                    announce(topic)
                put(('msg', topic, clock.now().nanoseconds, data))
                received[topic] += 1
        elif topic == self._clock_topic:
            def callback(data, topic=topic):
                if not received[topic]:
                    announce(topic)
                self._on_clock(data)
                put(('msg', topic, self._clock_ns, data))
                received[topic] += 1
        else:
            def callback(data, topic=topic):
                if not received[topic]:
                    announce(topic)
                put(('msg', topic, self._clock_ns, data))
                received[topic] += 1

        def on_lost(info, topic=topic):
            n = info.total_count_change
            self.lost[topic] = self.lost.get(topic, 0) + n
            self.get_logger().warning(f'{topic}: middleware reports {n} messages lost '
                                      f'({self.lost[topic]} in total)')

        def on_incompatible(info, topic=topic):
            policy = qos_policy_name_from_kind(info.last_policy_kind)
            self.get_logger().error(
                f'{topic}: a publisher offers QoS incompatible with the recording ({policy}); '
                'its messages are not recorded')
            if topic == self._clock_topic and self._clock_from_stream and \
                    self._clock_backup is None:
                # A best-effort /clock (another simulator, rosbag2's player): the log times
                # still follow it, through a best-effort reader like rclpy's time source.
                self.get_logger().warning('log times follow that /clock through a '
                                          'best-effort reader')
                self._clock_backup = self.create_subscription(
                    ClockMsg, self._clock_topic, self._on_clock,
                    QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True,
                    event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        # The QoS events are polled (runtime.PolledEvents: the executor's way of taking them
        # deadlocks rmw_fastrtps 8.4.3 under a burst of lost messages).
        sub = self.create_subscription(
            cls, topic, callback, qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self._subs[topic] = sub
        self._events.add(sub, {
            QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST: on_lost,
            QoSSubscriptionEventType.RCL_SUBSCRIPTION_REQUESTED_INCOMPATIBLE_QOS:
                on_incompatible})

    def _announce(self, topic: str) -> None:
        """The bag's entry for ``topic``: its type and each publisher's offered QoS."""
        offered = [qos_from_rclpy(i.qos_profile)
                   for i in self.get_publishers_info_by_topic(topic)]
        self.queue.put(('topic', topic, self._types[topic], offered))

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or (self.only and topic not in self.only) or \
                    not topic.startswith(self._prefix):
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

    def _report(self) -> None:
        """The status (module docstring), when the matched publishers changed or it is due."""
        matched = {t: s.get_publisher_count() for t, s in self._subs.items() if s is not None}
        now = time.monotonic()
        if matched == self._matched and now < self._status_due:
            return
        self._matched = matched
        self._status_due = now + STATUS_PERIOD
        lost = sum(self.lost.values())
        st = DiagnosticStatus()
        st.name = STATUS_RECORDER
        st.hardware_id = 'cop_balance'
        if self.write_error is not None:
            st.level = DiagnosticStatus.ERROR
            st.message = f'writing failed: {self.write_error}'
        elif lost:
            st.level = DiagnosticStatus.WARN
            st.message = f'the middleware reports {lost} messages lost'
        else:
            st.level = DiagnosticStatus.OK
            st.message = f'recording {len(matched)} topics'
        values = {'bag': self.bag.path, 'received': sum(self.received.values()), 'lost': lost,
                  **{MATCHED_WRITERS + t: n for t, n in sorted(matched.items())}}
        st.values = [KeyValue(key=k, value=str(x)) for k, x in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [st]
        self._pub_diag.publish(msg)

    def _write_loop(self) -> None:
        period = self.flush_period
        next_flush = time.monotonic() + period
        get = self.queue.get_nowait
        while True:
            # Wake up every BATCH_PERIOD and take what has come: a wake-up (and a handover of
            # the interpreter lock) per message cost 0.75 s of system time per 10 s run of the
            # 1 kHz graph, against 0.30 s batched.
            time.sleep(BATCH_PERIOD)
            while True:
                try:
                    item = get()
                except queue.Empty:
                    break
                if item is None:
                    return
                self._write(item)
            now = time.monotonic()
            if now >= next_flush and self.write_error is None:
                try:
                    self.bag.flush()
                except Exception as exc:
                    self._failed(exc)
                next_flush = now + period

    def _write(self, item) -> None:
        is_msg = item[0] == 'msg'
        if self.write_error is not None:
            self.unwritten += is_msg
            return
        try:
            if is_msg:
                self.bag.write(item[1], item[2], item[3])
            else:
                self.bag.add_topic(item[1], item[2], item[3])
        except Exception as exc:  # full disk, size limit, ...: stop writing, say so once
            self.unwritten += is_msg
            self._failed(exc)

    def _failed(self, exc) -> None:
        self.write_error = exc
        self.get_logger().error(
            f'writing {self.bag.path} failed: {exc}; no further messages are stored '
            f'(what was flushed before is kept: cop-balance bag recover {self.bag.path})')

    def close(self) -> None:
        # Called once spinning has ended, so no callback adds to the queue any more; the
        # subscriptions go with the node, after the bag is complete.
        for topic, n in self.received.items():
            if not n:          # subscribed, nothing came: still listed, as rosbag2 does
                self._announce(topic)
        self._events.poll()      # losses reported since the last poll
        self._events.destroy()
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
