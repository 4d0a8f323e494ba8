"""Fault-injection helpers: a driver that streams a (fake) standing robot and breaks it on
request, node processes, and the report rows the fault matrix collects."""

import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cop_balance_msgs_py import (CORNER_FRAMES, CORNER_NAMES, JOINT_NAMES, JOINT_OFFSET,
                                 JOINT_SIGN, TOPIC_COMMANDS, TOPIC_CONTROLLER_STATE,
                                 TOPIC_COP_DESIRED, TOPIC_DIAGNOSTICS, TOPIC_FOOT_FORCES,
                                 TOPIC_JOINT_STATES)
from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS, STATUS_QOS
from ros_tools import spin_for, spin_until  # noqa: F401 (re-exported for the fault tests)
from robots import MODEL, publish_description

PHI0 = 0.01  # [rad] sway of the driver's posture
_theta = list(MODEL.initial_theta())
_theta[0] += PHI0
_theta[3] -= PHI0                # phi = (theta_RA - theta_LA) / 2 = PHI0 (eq. 25)
Q_POSE = [(t - o) / s for t, s, o in zip(_theta, JOINT_SIGN, JOINT_OFFSET)]
KP, KD, KF = 81.89, 14.59, 787.5  # the shipped gains (config/cop_balance.yaml)
# Symmetric corner forces put the CoP at 0 (eq. 18); with P_d = 0 there is no integration, so
# every good sample gives the tau_phi of the last (re)start: the controller starts bumplessly
# from the measured effort, which this driver reports as the constant E_MEASURED (unless it
# echoes the commands). So tau_phi is one constant, J^T E_MEASURED (eq. 34), sample after sample.
E_MEASURED = [0.3, -1.0, -1.0, 0.3]
REPORT_ROWS = []


def report(section, row, tried, reaction, passed, **numbers):
    """One row of the fault matrix (written to $COP_BALANCE_FAULT_REPORT at the end), with the
    test it came from: bench/fault_report.py shows the tests that failed (and wrote no row) as
    FAIL rows."""
    test = os.environ.get('PYTEST_CURRENT_TEST', '').split(' ')[0]
    REPORT_ROWS.append({'section': section, 'row': row, 'tried': tried, 'reaction': reaction,
                        'passed': passed, 'test': test, **numbers})


def write_report():
    path = os.environ.get('COP_BALANCE_FAULT_REPORT')
    if path and REPORT_ROWS:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        old = json.loads(Path(path).read_text()) if Path(path).exists() else []
        Path(path).write_text(json.dumps(old + REPORT_ROWS, indent=1))
        REPORT_ROWS.clear()


def node_process(module, *params, log=None):
    """``python -m module --ros-args -p ...`` with its output to ``log`` (a Path)."""
    args = [sys.executable, '-m', module, '--ros-args']
    for p in params:
        args += ['-p', p]
    out = open(log, 'w') if log else subprocess.DEVNULL
    return subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL)


def stop(proc, sig=signal.SIGINT, timeout=20.0):
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def all_finite(values):
    return all(math.isfinite(x) for x in values)


class FaultDriver(Node):
    """Streams the contract at ``rate`` Hz (system-time stamps) like a robot standing in the
    posture Q_POSE with 10 N on each corner, reports E_MEASURED (or, with ``echo``, the last
    command) as measured effort, and collects the controller's outputs. ``inject(fault)``
    breaks the next sample."""

    def __init__(self, rate=200.0):
        super().__init__('fault_driver')
        self.pub_js = self.create_publisher(JointState, TOPIC_JOINT_STATES, SENSOR_QOS)
        self.pub_description = publish_description(self)   # as robot_state_publisher
        self.pub_w = [self.create_publisher(WrenchStamped, TOPIC_FOOT_FORCES[c], SENSOR_QOS)
                      for c in CORNER_NAMES]
        self.pub_des = self.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS)
        self.commands = []        # (wall, [4 efforts])
        self.states = {}          # stamp ns -> (tau_phi, integral, P_d used)
        self.state_order = []
        self.diags = []           # (wall, level, message, {key: value})
        self.create_subscription(Float64MultiArray, TOPIC_COMMANDS, self._on_cmd, COMMAND_QOS)
        self.create_subscription(JointState, TOPIC_CONTROLLER_STATE, self._on_state, STATUS_QOS)
        self.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS, self._on_diag, STATUS_QOS)
        self.effort = list(E_MEASURED)
        self.echo = False
        self.forces = [10.0] * 4
        self.q_dot = [0.0] * 4
        self.silent = set()       # streams not published: 'joint_states' or a corner name
        self.fault = None
        self.injected = None      # stamp of the broken sample
        self.published = []       # (wall, stamp) of every sample sent
        self.streaming = True
        self._stamp = 0
        self.create_timer(1.0 / rate, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def matched(self):
        return (self.pub_js.get_subscription_count() >= 1
                and all(p.get_subscription_count() >= 1 for p in self.pub_w)
                and self.pub_des.get_subscription_count() >= 1
                and self.count_publishers(TOPIC_COMMANDS) >= 1
                and self.count_publishers(TOPIC_DIAGNOSTICS) >= 1)

    def _on_cmd(self, msg):
        data = list(msg.data)
        self.commands.append((time.monotonic(), data))
        if self.echo and len(data) == 4 and all_finite(data):
            self.effort = data

    def _on_state(self, msg):
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.states[ns] = (msg.effort[0], msg.position[1], msg.position[2])
        self.state_order.append(ns)

    def _on_diag(self, msg):
        for st in msg.status:
            level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
            self.diags.append((time.monotonic(), level, st.message,
                               {kv.key: kv.value for kv in st.values}))

    def desired(self, x):
        m = PointStamped()
        m.point.x = float(x)
        self.pub_des.publish(m)

    def inject(self, fault):
        self.injected = None
        self.fault = fault

    def tick(self):
        if not self.streaming:
            return
        stamp = max(self.get_clock().now().nanoseconds // 1000 * 1000, self._stamp + 1000)
        self._stamp = stamp
        fault, self.fault = self.fault, None
        js_stamp = w_stamp = stamp
        names = list(JOINT_NAMES)
        pos, vel, eff = list(Q_POSE), list(self.q_dot), list(self.effort)
        forces = list(self.forces)
        corner_stamp = [stamp] * 4
        if fault == 'nan_position':
            pos[1] = math.nan
        elif fault == 'inf_velocity':
            vel[0] = math.inf
        elif fault == 'huge_velocity':
            vel[2] = 1e12
        elif fault == 'nan_force':
            forces[1] = math.nan
        elif fault == 'huge_force':
            forces[2] = 1e30
        elif fault == 'negative_force':
            forces[3] = -5.0
        elif fault == 'missing_joint':
            names[3] = 'left_knee'
        elif fault == 'extra_joint':
            names.append('head_pan')
            pos.append(0.3)
            vel.append(0.0)
            eff.append(0.0)
        elif fault == 'duplicate_name':
            names[2] = names[1]
        elif fault == 'mismatched_lengths':
            vel = vel[:3]
        elif fault == 'stamp_backwards':
            # 20 ms before: older than the last. Never the stamp of a sample sent before (the
            # test tells the broken sample by its stamp; ticks exactly 20 ms apart made one
            # local suite run see an earlier good sample as "computed").
            sent = {s for _, s in self.published[-100:]}
            js_stamp = stamp - 20_000_000
            while js_stamp in sent:
                js_stamp -= 1000
            w_stamp = js_stamp
            corner_stamp = [w_stamp] * 4
        elif fault == 'corner_stamp_far':
            corner_stamp[2] = stamp + 3600 * 10**9    # one corner an hour ahead
        elif fault == 'all_stamps_far':
            js_stamp = stamp + 3600 * 10**9
            corner_stamp = [js_stamp] * 4
        elif fault == 'desired_nan':
            self.desired(math.nan)
        if fault is not None:
            self.injected = js_stamp
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(js_stamp, 1_000_000_000)
        js.name, js.position, js.velocity, js.effort = names, pos, vel, eff
        if fault == 'truncated_bytes':   # CDR cut inside the position array: unreadable
            self.pub_js.publish(serialize_message(js)[:100])
        elif 'joint_states' not in self.silent:
            self.pub_js.publish(js)
        for k, (pub, frame) in enumerate(zip(self.pub_w, CORNER_FRAMES)):
            if CORNER_NAMES[k] in self.silent:
                continue
            w = WrenchStamped()
            w.header.frame_id = frame
            w.header.stamp.sec, w.header.stamp.nanosec = divmod(corner_stamp[k], 1_000_000_000)
            w.wrench.force.z = forces[k]
            pub.publish(w)
        self.published.append((time.monotonic(), js_stamp))

    # -- reading what came back ----------------------------------------------------------
    def last_diag(self):
        return self.diags[-1] if self.diags else (0.0, 0, '', {})

    def counter(self, key, diag=None):
        d = diag or self.last_diag()
        return int(d[3].get(key, '0'))
