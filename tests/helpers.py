"""Shared test helpers: core + pybullet without ROS, bag checks with an independent reader."""

from pathlib import Path

import numpy as np

from cop_balance_controller.cop_feedback import CopBalanceController
from cop_balance_msgs_py import (CORNER_NAMES, JOINT_OFFSET, JOINT_SIGN, TOPIC_COP_MEASURED,
                                 TOPIC_FOOT_FORCES)
from cop_balance_sim.backend import PybulletBackend, SimConfig

from robots import controller_params, ROBOT


def theta_of(q):
    """Paper angles from URDF joint angles (the contract mapping)."""
    return np.asarray(JOINT_SIGN) * np.asarray(q) + np.asarray(JOINT_OFFSET)


def closed_loop(schedule, duration, F_ext=(0.0, 0.0), slope=0.0, **gains):
    """Run core + pybullet for ``duration`` s; returns arrays and the backend (still open)."""
    backend = PybulletBackend(SimConfig())  # the shipped robot
    backend.set_external_force(*F_ext)
    backend.set_ground_slope(slope)
    ctrl = CopBalanceController(controller_params(**gains))
    obs = backend.observe()
    log = {k: [] for k in ('t', 'P', 'P_d', 'phi', 'F_all', 'base', 'feet', 'orn', 'theta')}
    for _ in range(int(round(duration / backend.config.time_step))):
        P_d = schedule(obs.t)
        r = ctrl.step(backend.config.time_step, obs.q, obs.q_dot, obs.F, P_d)
        for k, v in (('t', obs.t), ('P', r.P_cop), ('P_d', r.P_d), ('phi', r.coordinate),
                     ('F_all', r.F_all), ('base', obs.base_position), ('feet', obs.foot_positions),
                     ('orn', obs.base_orientation), ('theta', theta_of(obs.q))):
            log[k].append(v)
        obs = backend.step(r.tau)
    return {k: np.asarray(v) for k, v in log.items()}, backend


def assert_targets(m, context=''):
    """The paper's targets on a run's metrics; ``context`` (the run's figures) goes into a
    failure's message."""
    assert not m['fell'], context
    assert m['desired_changes'] >= 1, context
    for seg in m['segments']:
        if seg['is_change']:
            assert seg['settling_time_s'] <= 1.0, (seg, context)
            assert seg['tail_mean_abs_error_mm'] <= 0.5, (seg, context)
            if seg['max_abs_error_after_1s_mm'] is not None:
                assert seg['max_abs_error_after_1s_mm'] <= 2.0, (seg, context)


def read_independently(bag_dir):
    """All messages of the bag's MCAP through mcap_ros2 (not rosbags, which wrote it)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    mcap_files = list(Path(bag_dir).glob('*.mcap'))
    assert len(mcap_files) == 1
    per_topic = {}
    with open(mcap_files[0], 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        compressions = {c.compression for c in summary.chunk_indexes}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            per_topic.setdefault(channel.topic, []).append(decoded)
    return per_topic, compressions


def cop_from_recorded_wrenches(msgs, x_f=ROBOT.x_f, l_f=ROBOT.l_f, topic=TOPIC_COP_MEASURED):
    """Largest |eq. (18) from the recorded wrenches - the recorded CoP on ``topic``
    (/cop/measured, or the sim's /sim/true_cop)| [m], and how many stamps were compared."""
    def stamp(msg):
        return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    forces = {c: {stamp(w): w.wrench.force.z for w in msgs[TOPIC_FOOT_FORCES[c]]}
              for c in CORNER_NAMES}
    worst = 0.0
    for cop in msgs[topic]:
        s = stamp(cop)
        F_RO, F_RI, F_LI, F_LO = (forces[c][s] for c in CORNER_NAMES)
        F_all = F_RO + F_RI + F_LI + F_LO
        P = ((F_LO - F_RO) * (x_f + l_f) + (F_LI - F_RI) * (x_f - l_f)) / F_all  # eq. (18)
        worst = max(worst, abs(P - cop.point.x))
    return worst, len(msgs[topic])


def running_argvs():
    """{pid: argv} of every running process (from /proc; a process that ends meanwhile is left
    out)."""
    found = {}
    for d in Path('/proc').iterdir():
        if d.name.isdigit():
            try:
                found[int(d.name)] = (d / 'cmdline').read_bytes().decode(errors='replace') \
                    .split('\0')
            except OSError:
                pass
    return found
