"""Small rclpy helpers shared by the nodes: spinning with the fast executor, stamps."""

import math
import os
import signal
import sys
import time
from typing import Any, Callable, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


class Throttle:
    """At most one ``ready()`` a ``period`` [s] of monotonic time, for log lines in a loop.

    rclpy 7.1.6's ``throttle_duration_sec`` looks the caller up with ``inspect`` on every call,
    also when it then logs nothing: about 1.3 ms a call here, more than a 1 kHz cycle, so a
    throttled overrun warning made the next overrun.
    """

    def __init__(self, period: float) -> None:
        self.period = period
        self._next = -math.inf

    def ready(self) -> bool:
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.period
        return True


class Stalls:
    """The stalls of a periodic callback: a run that came more than ``threshold`` [s] after the
    one before means the process stood still (the OS, a publish blocked in the middleware, a
    callback that held the executor), so nothing it could observe meanwhile reached it. The
    runs that did so are counted (``count``, ``longest`` [s]), and a timeout over what others
    sent (a sensor or command timeout) is judged again from ``judge_after``: the resume plus
    that timeout, not over the stall."""

    def __init__(self) -> None:
        self.count = 0
        self.longest = 0.0
        self.judge_after = 0.0
        self._last: Optional[float] = None

    def note(self, now: float, threshold: float, timeout: float) -> Optional[float]:
        """This run at monotonic time ``now`` [s]: the gap [s] since the last run if that was
        a stall, else None."""
        gap = now - self._last if self._last is not None else 0.0
        self._last = now
        if gap <= threshold:
            return None
        self.count += 1
        self.longest = max(self.longest, gap)
        self.judge_after = now + timeout
        return gap


class Refusable:
    """A node that can refuse to start after it was built - e.g. on a robot description that
    arrives on a topic, with gains unstable for that robot: :meth:`refuse` from a callback
    ends :func:`run_node`'s spin, which prints the one line ``error: <reason>`` and exits
    with code 2. (An exception raised in a callback would do the same, but rclpy's executor
    logs it first as a FATAL callback exception with the code's location.)"""

    refusal: Optional[str] = None

    def refuse(self, reason: str) -> None:
        self.refusal = reason


def make_executor():
    """rclpy's EventsExecutor (about 1.6x faster than SingleThreadedExecutor on 7.1.6), or the
    SingleThreadedExecutor when COP_BALANCE_EXECUTOR=single (for side-by-side benchmarks)."""
    choice = os.environ.get('COP_BALANCE_EXECUTOR', 'events')
    if choice == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()
    if choice != 'events':
        raise ValueError(f'COP_BALANCE_EXECUTOR must be events or single, got {choice!r}')
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


#: rclpy 7.1.6's EventsExecutor sometimes fails to hand a callback its argument (seen once in
#: a benchmark run); that one callback is lost (a lockstep sim re-offers its sample).
_LOST_CALLBACK = 'Unable to convert call argument'


def spin(executor, until: Optional[Callable[[], bool]] = None,
         timeout_sec: float = 0.1) -> None:
    """Spin until the context shuts down (or ``until()`` is true, checked at least every
    ``timeout_sec`` [s]).

    A spin_once loop with a constant timeout: EventsExecutor.spin() of rclpy 7.1.6 busy-waits
    at 100 % CPU and does not return on shutdown here, while spin_once returns promptly. The
    executor's known lost-callback error is logged and spinning goes on; any other error ends
    the node with its traceback.
    """
    while rclpy.ok() and not (until is not None and until()):
        try:
            executor.spin_once(timeout_sec=timeout_sec)
        except RuntimeError as exc:
            if not rclpy.ok():
                return                       # shut down while a callback was in flight
            if _LOST_CALLBACK not in str(exc):
                raise
            print(f'executor lost one callback (continuing): {exc}', file=sys.stderr,
                  flush=True)


class Interrupts:
    """SIGINT and SIGTERM for a command-line tool that calls rclpy in a loop, raised at the
    tool's own safe points: the handler only notes the signal, :meth:`check` raises it -
    SIGINT as KeyboardInterrupt, SIGTERM as rclpy's ExternalShutdownException (what rclpy's
    own handler makes of it).

    Python's default handler raises KeyboardInterrupt wherever the main thread is; inside one
    of rclpy's pybind11 calls it comes out as a TypeError ("Unable to convert function return
    value") or a RuntimeError ("Unable to convert call argument"), and rclpy's own handler
    shuts the context down under the tool ("publisher's context is invalid"). For use with
    ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``, as a ``with`` block::

        with Interrupts() as interrupts:
            while ...:
                interrupts.check()
                ...
    """

    def __init__(self) -> None:
        self.received = []
        self._previous = {}

    def __enter__(self) -> 'Interrupts':
        self._previous = {s: signal.signal(s, self._note)
                          for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc) -> bool:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        if exc[0] is None:
            self.check()                 # a signal noted after the last check
        return False

    def _note(self, signum, frame) -> None:
        self.received.append(signum)

    def check(self) -> None:
        if not self.received:
            return
        if self.received[0] == signal.SIGINT:
            raise KeyboardInterrupt
        raise ExternalShutdownException()


class PolledEvents:
    """QoS events of subscriptions, read when :meth:`poll` is called (e.g. from a timer)
    instead of by the executor.

    rmw_fastrtps_cpp 8.4.3 (Jazzy) deadlocks when an event is taken while Fast DDS reports the
    next one (ros2/rmw_fastrtps#890): Fast DDS's receive thread holds the DataReader's mutex
    and waits for rmw's event mutex, while ``take_event`` holds the event mutex and asks the
    DataReader for its status. rclpy's EventsExecutor registers a callback per event (so rmw
    listens for it) and takes the event once per notification, also after an earlier take has
    emptied it: a burst of lost messages wedged a recorder for good (its bag stopped, the node
    had to be killed). Events read here get no callback, so rmw does not listen for them and
    the receive thread never takes the event mutex; a poll takes an event only when the wait
    set says it is ready, as the wait-set executors do.

    :meth:`add` takes a subscription and a map from rclpy's ``QoSSubscriptionEventType`` to the
    function that gets the event's info (e.g. ``QoSMessageLostInfo``). Create the subscription
    with ``SubscriptionEventCallbacks(use_default_callbacks=False)`` so rclpy does not register
    its own incompatible-QoS handler with the executor. Uses rclpy's wait set
    (``_rclpy.WaitSet``, rclpy 7.1.6) as its executors do; a poll of 20 subscriptions' two
    events takes about 0.2 ms (one wait set for all: one per subscription took 1.2 ms).
    """

    def __init__(self, context) -> None:
        from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
        self._context = context
        self._group = MutuallyExclusiveCallbackGroup()   # no node's: no executor sees it
        self._handlers = []
        self._wait_set = None

    def add(self, subscription, callbacks: dict) -> None:
        from rclpy.event_handler import EventHandler
        self._handlers += [EventHandler(callback_group=self._group, callback=cb,
                                        event_type=kind, parent_impl=subscription.handle)
                           for kind, cb in callbacks.items()]
        self._wait_set = None

    def poll(self) -> None:
        """Hand each ready event to its callback (returns at once when none is ready)."""
        if not self._handlers:
            return
        if self._wait_set is None:
            from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
            self._wait_set = _rclpy.WaitSet(0, 0, 0, 0, 0, len(self._handlers),
                                            self._context.handle)
        ws = self._wait_set
        ws.clear_entities()
        for h in self._handlers:
            h.add_to_wait_set(ws)
        ws.wait(0)
        for h in self._handlers:
            if h.is_ready(ws):
                info = h.take_data()
                if info is not None:
                    h.callback(info)

    def destroy(self) -> None:
        for h in self._handlers:
            h.destroy()
        self._handlers, self._wait_set = [], None


def take(subscription):
    """The next message ``subscription`` holds - raw CDR bytes for a ``raw=True`` one - with
    its message info, or None: taken outside the executor (for a depth-1 reader no executor
    spins, the newest)."""
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type, subscription.raw)


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int, stamp) -> None:
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def decode_raw(buf: bytes, fast: Callable[[bytes], Any], msg_type,
               from_msg: Callable[[Any], Any]) -> Any:
    """``fast(buf)`` (a cop_balance_msgs_py.cdr reader), or for bytes it does not take (another
    encoding, e.g. XCDR2) ``from_msg`` of rclpy's deserialized ``msg_type``. Raises the fast
    reader's CdrError when neither reads them (truncated or foreign bytes)."""
    from cop_balance_msgs_py.cdr import CdrError
    from rclpy.serialization import deserialize_message
    try:
        return fast(buf)
    except CdrError as exc:
        try:
            msg = deserialize_message(buf, msg_type)
        except Exception:
            raise exc from None
        return from_msg(msg)


def wait_for_acks(node: Node, timeout: float = 3.0) -> list:
    """Wait until the readers of every reliable publisher of ``node`` have acknowledged all it
    sent (at most ``timeout`` s in all); returns the topics still unacknowledged.

    A writer's unacknowledged samples die with it: without this, a recorder that lags behind
    (a loaded machine) lost the tail of the run when the sim stopped - 33000 of 75000
    messages in a run with the recorder at low CPU priority and the others pinned."""
    import time
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy
    deadline = time.monotonic() + timeout
    pending = []
    for pub in list(node.publishers):
        if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
            continue
        left = max(deadline - time.monotonic(), 0.0)
        try:
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                pending.append(pub.topic_name)
        except Exception as exc:   # a publisher already gone: nothing left to wait for
            print(f'wait for acknowledgements on {pub.topic_name}: {exc}', file=sys.stderr)
    if pending:
        node.get_logger().warning(f'stopping: readers of {pending} did not acknowledge '
                                  f'everything within {timeout} s')
    return pending


def run_node(factory: Callable[[], Node], args=None,
             on_shutdown: Optional[Callable[[Node], None]] = None,
             drain: Optional[Callable[[Node], int]] = None) -> int:
    """init, build the node, spin until SIGINT/SIGTERM, clean up; returns an exit code.

    The signals only set a flag: spinning ends, then the node waits (bounded) until its
    reliable publishers' readers have acknowledged everything (:func:`wait_for_acks`), then
    ``on_shutdown`` runs (e.g. to close a bag) before the node is destroyed and the context
    shuts down; a non-zero int ``on_shutdown`` returns becomes the exit code. SIGUSR1 prints
    the stack of every thread to stderr (for a node that hangs).

    With ``drain`` (a counter of messages handled, e.g. the recorder's), the node first keeps
    spinning until the counter has not moved for 0.3 s (at most 10 s), so what the middleware
    already holds for it (acknowledged, not yet taken) is handled.
    """
    import faulthandler
    from rclpy.signals import SignalHandlerOptions
    stop = []
    # SIGUSR1 prints every thread's stack to stderr (the node's log under cop-balance run):
    # the launcher asks for it before it kills a node that does not stop.
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy.init(args=args if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    node = None
    code = 0
    executor = make_executor()

    try:
        try:
            node = factory()
        except (ValueError, OSError) as exc:  # a bad parameter set or bag path at start-up
            print(f'error: {exc}', file=sys.stderr)
            return 2
        executor.add_node(node)
        # A node whose ``done`` turns true ends as on SIGINT (e.g. the sim's exit_at_end); one
        # that refuses to start (Refusable) ends with its reason and code 2.
        spin(executor, until=lambda: bool(stop) or getattr(node, 'done', False)
             or getattr(node, 'refusal', None) is not None)
        if getattr(node, 'refusal', None) is not None:
            print(f'error: {node.refusal}', file=sys.stderr, flush=True)
            return 2
        if drain is not None and rclpy.ok():
            last, still_since, give_up = drain(node), time.monotonic(), time.monotonic() + 10.0
            while time.monotonic() - still_since < 0.3 and time.monotonic() < give_up:
                executor.spin_once(timeout_sec=0.05)
                now = drain(node)
                if now != last:
                    last, still_since = now, time.monotonic()
        if rclpy.ok():
            wait_for_acks(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None and on_shutdown is not None:
            rc = on_shutdown(node)
            if isinstance(rc, int) and rc and not code:
                code = rc  # e.g. the recorder could not complete its bag
        # rclpy's order: the executor lets go of the node's entities while node and context
        # exist, then the node, then the context. Left to the garbage collector, the
        # EventsExecutor tore its callbacks down after the context had shut down, and the
        # controller hung there once in 21 compare runs (its stack: event_handler.__exit__
        # under main, after its summary line), killed after 20 s, the run failed.
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
