"""Metrics and the paper's figure from a recorded bag of the contract (no ROS needed).

Times are header stamps relative to the first sensor sample (a sim starts at 0; a hardware
driver stamps with its wall clock). The load-cell readings of a sample are those stamped within
STAMP_TOLERANCE of a period of its joint-state stamp, as the controller groups them.

What is graded is what the robot did, never the controller's estimate: the CoP of the recorded
load-cell forces, eq. (18) (eq. (14) upright) at the description's cell positions, per complete
sample while the controller ran, smoothed by a trailing moving mean over ``smoothing`` s
(SMOOTHING, 20 ms: stated in the metrics as ``cop_smoothing_s``). Where the bag has the sim's
/sim/true_cop (the CoP of the unimpaired forces), the same metrics of it are under ``true``.
The controller's own view (/cop/measured, after its filters) is given under
``controller_view`` for comparison only.

Segments are the intervals between changes of the recorded desired CoP. For each change the
settling time is the last instant at which |P_CoP - P_d| exceeded the tolerance (2 mm), relative
to the change; the stationary error is the mean |P_CoP - P_d| over the last 0.5 s of the segment.
The delay of a change is the time from its stamp to the controller's first step with the new
value (the P_d in its state): one sample when the message comes in time; more when it reaches
the controller late (in lockstep the trajectory node runs outside the loop). Settling times count
from the stamp, so they include it.
"""

import json
import math
from pathlib import Path
from typing import Dict

import numpy as np

from cop_balance_msgs_py import (NODE_SIM, qualified, STATE_JOINT_DESIRED, STATUS_CONTROLLER,
                                 TOPIC_CONTROLLER_STATE, TOPIC_COP_DESIRED, TOPIC_COP_MEASURED,
                                 TOPIC_DIAGNOSTICS, TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES,
                                 TOPIC_ROBOT_DESCRIPTION, TOPIC_TRUE_COP)
from cop_balance_msgs_py.description import load, load_file

from cop_balance_tools.bags.bag import BagError, bag_info, read_decoded
from cop_balance_controller.controller_params import STAMP_TOLERANCE
from cop_balance_controller.sampling import associate
from cop_balance_controller.plants import plant_of_state

TOLERANCE = 0.002        # |P_CoP - P_d| band [m]
SETTLE_LIMIT = 1.0       # settle within this after a change [s]
TAIL = 0.5               # stationary window at the end of a segment [s]
SMOOTHING = 0.02         # trailing moving mean of the cells' CoP [s] (0: none)
#: An edge force at or below this is a foot lifting off that edge [N] (a load cell reads about
#: 0 N unloaded; the sim's lever-rule split gives exactly 0 when the contacts leave that edge).
EDGE_LIFT_N = 0.1


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def group_by_stamp(anchors: np.ndarray, streams, tolerance: float = STAMP_TOLERANCE):
    """The controller's association (sampling.associate, the batch form of its rule) over
    recorded stamps [ns]: the indices of the anchor (joint-state) stamps whose sample is
    complete, and for each load-cell stream the index of the message it took."""
    joints, cells = associate([int(a) for a in anchors],
                              [[int(x) for x in st] for st in streams], tolerance)
    return np.array(joints, dtype=int), [np.array(c, dtype=int) for c in cells]


def cells_cop(F: np.ndarray, cell_world_x) -> np.ndarray:
    """description.cell_cop of each row of F (samples x cells) [m]; NaN where a row carries
    no load."""
    F = np.asarray(F, dtype=float).reshape(-1, len(cell_world_x))
    total = F.sum(axis=1)
    with np.errstate(divide='ignore', invalid='ignore'):
        P = F @ np.asarray(cell_world_x, dtype=float) / total
    P[~(total > 0.0)] = math.nan
    return P


def smooth(t: np.ndarray, P: np.ndarray, window: float) -> np.ndarray:
    """Trailing moving mean of P over ``window`` s: at each sample the mean of the finite
    samples stamped in (t - window, t] (NaN where there are none); ``window`` 0: P. Causal, as
    an averaging instrument reads: a centred mean would look across a change of P_d into the
    CoP's swing after it."""
    t, P = np.asarray(t, dtype=float), np.asarray(P, dtype=float)
    if window <= 0.0 or len(P) == 0:
        return P.copy()
    ok = np.isfinite(P)
    csum = np.concatenate(([0.0], np.cumsum(np.where(ok, P, 0.0))))
    ccount = np.concatenate(([0], np.cumsum(ok)))
    lo = np.searchsorted(t, t - window + 1e-9, side='left')
    hi = np.searchsorted(t, t + 1e-9, side='right')
    n = ccount[hi] - ccount[lo]
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(n > 0, (csum[hi] - csum[lo]) / n, math.nan)


def bag_namespace(bag) -> str:
    """The namespace the bag's robot ran in ('/' or e.g. '/robot1'): where its measured CoP,
    else its joint states, were recorded."""
    topics = [t['topic'] for t in bag_info(bag)['topics']]
    for contract_topic in (TOPIC_COP_MEASURED, TOPIC_JOINT_STATES):
        for t in topics:
            if t == contract_topic:
                return '/'
            if t.endswith(contract_topic):
                return t[:-len(contract_topic)]
    return '/'


def read_contract(bag, topics, namespace: str = None):
    """read_decoded of contract topics in the bag's namespace, keyed by the contract names."""
    ns = bag_namespace(bag) if namespace is None else namespace
    data = read_decoded(bag, [qualified(t, ns) for t in topics])
    return {t: data.get(qualified(t, ns), []) for t in topics}


def bag_robot(bag, robot_file=None, descriptions=None):
    """The robot description of a bag: ``robot_file`` if given, else the bag's
    /robot_description (``descriptions``: those messages, already read; BagError when it has
    none)."""
    if robot_file:
        return load_file(robot_file)
    if descriptions is None:
        descriptions = [m for _, m in read_contract(bag, [TOPIC_ROBOT_DESCRIPTION])
                        [TOPIC_ROBOT_DESCRIPTION]]
    if not descriptions:
        raise BagError(f'{bag}: no {TOPIC_ROBOT_DESCRIPTION} recorded; give the robot with '
                       '--robot FILE')
    return load(descriptions[-1].data)


def _header_fields(msgtype: str):
    """What load_series takes of a message of this type: a decoder of the serialized bytes
    (cop_balance_msgs_py.cdr, a few us a message against rosbags' 25-35) and the same tuple from
    a rosbags message, for bytes the contract's decoder refuses; None for other types."""
    from cop_balance_msgs_py import cdr
    if msgtype == 'geometry_msgs/msg/PointStamped':
        return cdr.decode_point_x, lambda m: (_stamp_ns(m), m.point.x)
    if msgtype == 'geometry_msgs/msg/WrenchStamped':
        return cdr.decode_wrench_force_z, lambda m: (_stamp_ns(m), m.wrench.force.z)
    if msgtype == 'sensor_msgs/msg/JointState':
        return cdr.JointStateDecoder(), lambda m: (_stamp_ns(m), tuple(m.name),
                                                   tuple(m.position), tuple(m.velocity),
                                                   tuple(m.effort))
    return None


def _read_series_topics(bag, topics):
    """One pass over the bag: {contract topic: [(log time, fields)]}, the header-stamped types
    as _header_fields tuples (stamp [ns] first), the others as rosbags messages."""
    from cop_balance_msgs_py.cdr import CdrError
    from cop_balance_tools.bags.bag import read_messages, typestore
    ns = bag_namespace(bag)
    names = {qualified(t, ns): t for t in topics}
    ts = typestore()
    fields = {}
    out = {t: [] for t in topics}
    for topic, msgtype, t, data in read_messages(bag, list(names)):
        if topic not in fields:
            fields[topic] = _header_fields(msgtype)
        try:
            if fields[topic] is None:
                value = ts.deserialize_cdr(data, msgtype)
            else:
                fast, slow = fields[topic]
                try:
                    value = fast(data)
                except CdrError:
                    value = slow(ts.deserialize_cdr(data, msgtype))
        except Exception as exc:
            raise BagError(f'{bag}: cannot decode a {msgtype} message on {topic}: {exc}') \
                from None
        out[names[topic]].append((t, value))
    return out


def load_series(bag, robot_file=None) -> Dict[str, np.ndarray]:
    """Time series of the contract topics, on header stamps [s], and the bag's robot."""
    topics = [TOPIC_COP_MEASURED, TOPIC_COP_DESIRED, TOPIC_CONTROLLER_STATE, TOPIC_JOINT_STATES,
              TOPIC_DIAGNOSTICS, TOPIC_TRUE_COP, *TOPIC_FOOT_FORCES.values(),
              TOPIC_ROBOT_DESCRIPTION]
    data = {t: [v for _, v in series] for t, series in _read_series_topics(bag, topics).items()}
    out: Dict[str, np.ndarray] = {}
    out['robot'] = bag_robot(bag, robot_file, data[TOPIC_ROBOT_DESCRIPTION])
    # Header-stamped messages are tuples here: (stamp [ns], ...) - PointStamped (stamp, x),
    # WrenchStamped (stamp, force.z), JointState (stamp, names, position, velocity, effort).
    first = [series[0][0]
             for t in (TOPIC_JOINT_STATES, *TOPIC_FOOT_FORCES.values(), TOPIC_COP_MEASURED)
             if (series := data[t])]
    t0 = min(first) if first else 0

    def times(series) -> np.ndarray:
        return (np.array([m[0] for m in series], dtype=np.int64) - t0) * 1e-9
    out['t0_ns'] = np.array(t0)
    cop = data[TOPIC_COP_MEASURED]
    out['t_cop'] = times(cop)
    out['P_cop'] = np.array([x for _, x in cop])
    des = data[TOPIC_COP_DESIRED]
    out['t_des'] = times(des)
    out['P_des'] = np.array([x for _, x in des])
    st = data[TOPIC_CONTROLLER_STATE]
    # The plant model the bag was recorded with, by the names of its controller state.
    plant = plant_of_state(list(st[0][1]) if st else [])
    out['plant'] = plant
    key = plant.streams.state_names[0]
    index = [state_names.index(key) for _, state_names, _, _, _ in st]
    out['t_state'] = times(st)
    out['coordinate'] = np.array([m[2][i] for m, i in zip(st, index)])
    out['generalized_force'] = np.array([m[4][i] for m, i in zip(st, index)])
    # The P_d each step used (NaN in states without it).
    out['P_used'] = np.array([position[state_names.index(STATE_JOINT_DESIRED)]
                              if STATE_JOINT_DESIRED in state_names else math.nan
                              for _, state_names, position, _, _ in st])
    names = plant.streams.corners
    corners = [data.get(TOPIC_FOOT_FORCES[c], []) for c in names]
    joints = data[TOPIC_JOINT_STATES]
    # One sample per stamp: a lockstep sim that waited for a command offers the pending sample
    # again (same stamp, same values), which the bag holds too.
    anchors = list(dict.fromkeys(m[0] for m in (joints or corners[0])))
    idx, picks = group_by_stamp(anchors, [[m[0] for m in c] for c in corners])
    out['t_force'] = (np.asarray(anchors, dtype=np.int64)[idx] - t0) * 1e-9 if len(idx) \
        else np.array([])
    out['F'] = np.array([[corners[k][j][1] for k, j in enumerate(row)]
                         for row in zip(*picks)]).reshape(-1, len(names))
    # The sim's truth, one per stamp (a lockstep sim offers a pending sample again).
    true = dict(data[TOPIC_TRUE_COP])
    stamps = sorted(true)
    out['t_true'] = (np.array(stamps, dtype=np.int64) - t0) * 1e-9 if stamps else np.array([])
    out['P_true'] = np.array([true[k] for k in stamps], dtype=float)
    out['n_joint_states'] = np.array(len(joints))
    out['t_joints'] = times(joints)
    out['effort'] = np.array([effort for _, _, _, _, effort in joints]).reshape(len(joints), -1)
    # Positions in the robot description's joint order (a driver may order them otherwise).
    names = list(out['robot'].joint_names)
    try:
        out['q'] = np.array([[position[list(js).index(n)] for n in names]
                             for _, js, position, _, _ in joints]).reshape(len(joints), len(names))
    except ValueError:        # joints the description does not name: no positions to draw
        out['q'] = None
    # The last status of each node on /diagnostics: the sim's real-time timing (deadline
    # misses, command latency) and the controller's sample counters.
    last = {}
    for msg in data[TOPIC_DIAGNOSTICS]:
        for status in msg.status:
            last[status.name] = {kv.key: kv.value for kv in status.values}
    out['diagnostics'] = last
    return out


def desired_at(t: np.ndarray, t_des: np.ndarray, P_des: np.ndarray) -> np.ndarray:
    """Zero-order hold of the streamed desired CoP at times t (before the first: the first)."""
    idx = np.searchsorted(t_des, t + 1e-9, side='right') - 1
    return P_des[np.clip(idx, 0, len(P_des) - 1)]


def _effort_rms(s: Dict[str, np.ndarray], t_end: float):
    effort = s.get('effort')
    if effort is None or not effort.size:
        return None
    return float(np.sqrt(np.mean(effort[s['t_joints'] <= t_end + 1e-9] ** 2)))


def _desired_delay(s: Dict[str, np.ndarray], a: float):
    """From a change of P_d stamped ``a`` [s] to the controller's first step with a P_d other
    than the one before it [s] (module docstring); None when no state shows the change."""
    t, used = s['t_state'], s['P_used']
    before = used[t < a - 1e-9]
    if not len(before):
        return None
    after = np.nonzero((t >= a - 1e-9) & (np.abs(used - before[-1]) > 1e-12))[0]
    return round(float(t[after[0]] - a), 9) if len(after) else None


#: The keys of a CoP's tracking metrics (compute_metrics; also under 'true', 'controller_view').
TRACKING_KEYS = ('samples', 'duration_s', 'segments', 'max_settling_time_s',
                 'all_settled_within_1s', 'max_tail_mean_abs_error_mm',
                 'max_abs_error_after_settling_mm', 'max_excursion_mm')


def tracking(t: np.ndarray, P: np.ndarray, s: Dict[str, np.ndarray],
             tolerance: float = TOLERANCE) -> Dict:
    """How a CoP series P [m] at stamps t [s] tracked the recorded desired CoP: per segment
    (module docstring) and over all changes (TRACKING_KEYS). NaN samples (no load) count as
    outside the band."""
    P_d = desired_at(t, s['t_des'], s['P_des'])
    change_idx = np.nonzero(np.abs(np.diff(s['P_des'])) > 1e-12)[0] + 1
    changes = [float(s['t_des'][i]) for i in change_idx]
    end = float(t[-1])
    bounds = [float(t[0])] + [c for c in changes if c > t[0]] + [end]
    segments = []
    for k in range(len(bounds) - 1):
        a, b = bounds[k], bounds[k + 1]
        # Each segment runs from its change up to the next one; the last one up to and with
        # the final sample.
        upper = b - 1e-9 if k < len(bounds) - 2 else end + 1e-9
        m = (t >= a - 1e-9) & (t < upper)
        if not np.any(m):
            continue
        err = np.abs(P[m] - P_d[m])
        err[~np.isfinite(err)] = math.inf
        tt = t[m]
        outside = np.nonzero(err > tolerance)[0]
        settle = float(tt[outside[-1]] - a + (tt[1] - tt[0] if len(tt) > 1 else 0.0)) \
            if len(outside) else 0.0
        tail = tt >= b - TAIL
        phi_m = (s['t_state'] >= max(a, b - TAIL)) & (s['t_state'] < upper)
        # How far the CoP goes outside the interval between the previous and the new P_d
        # after a change: the wrong-way swing (the non-minimum-phase zero) or the overshoot.
        if k > 0 and np.any(t < a - 1e-9):
            prev = float(P_d[t < a - 1e-9][-1])
            lo, hi = min(prev, float(P_d[m][-1])), max(prev, float(P_d[m][-1]))
            out = np.maximum(lo - P[m], P[m] - hi)
            excursion = float(np.nanmax(out.clip(min=0.0))) if np.any(np.isfinite(out)) \
                else math.inf
        else:
            excursion = None
        segments.append({
            'start': round(a, 6), 'end': round(min(b, float(t[-1])), 6),
            'desired_delay_s': _desired_delay(s, a) if k > 0 else None,
            'P_d': float(P_d[m][-1]),
            'max_excursion_mm': None if excursion is None else excursion * 1e3,
            'is_change': k > 0,
            'settling_time_s': settle,
            'settled_within_1s': bool(k == 0 or settle <= SETTLE_LIMIT),
            'tail_mean_abs_error_mm': float(np.mean(err[tail]) * 1e3) if np.any(tail) else None,
            'max_abs_error_after_1s_mm': float(np.max(err[tt >= a + SETTLE_LIMIT]) * 1e3)
            if np.any(tt >= a + SETTLE_LIMIT) else None,
            'phi_tail_mean': float(np.mean(s['coordinate'][phi_m])) if np.any(phi_m)
            else None,
        })
    changed = [g for g in segments if g['is_change']]
    return {
        'samples': int(len(t)),
        'duration_s': float(t[-1] - t[0]),
        'segments': segments,
        'max_settling_time_s': max((g['settling_time_s'] for g in changed), default=0.0),
        'all_settled_within_1s': all(g['settled_within_1s'] for g in segments),
        'max_tail_mean_abs_error_mm': max((g['tail_mean_abs_error_mm'] or 0.0
                                           for g in changed), default=0.0),
        'max_abs_error_after_settling_mm': max((g['max_abs_error_after_1s_mm'] or 0.0
                                                for g in changed), default=0.0),
        'max_excursion_mm': max((g['max_excursion_mm'] or 0.0 for g in changed),
                                default=0.0),
    }


def _while_controller_ran(s: Dict[str, np.ndarray], t: np.ndarray) -> np.ndarray:
    """Mask of the stamps t [s] within the controller's first and last state (all of them in a
    bag without states)."""
    if not len(s['t_state']):
        return np.ones(len(t), dtype=bool)
    return (t >= s['t_state'][0] - 1e-9) & (t <= s['t_state'][-1] + 1e-9)


def cell_series(s: Dict[str, np.ndarray], smoothing: float = SMOOTHING):
    """(t, P): the CoP of the recorded load cells (eq. 18) while the controller ran, smoothed
    (module docstring)."""
    ran = _while_controller_ran(s, s['t_force'])
    t, F = s['t_force'][ran], s['F'][ran]
    P = cells_cop(F, s['robot'].cell_world_x) if len(F) else np.array([])
    return t, smooth(t, P, smoothing)


def true_series(s: Dict[str, np.ndarray], smoothing: float = SMOOTHING):
    """(t, P): the sim's true CoP (/sim/true_cop) over the cells' samples, smoothed alike;
    None when the bag has none."""
    t, P = s.get('t_true', np.array([])), s.get('P_true', np.array([]))
    if not len(t):
        return None
    ran = _while_controller_ran(s, t)
    t, P = t[ran], P[ran]
    return (t, smooth(t, P, smoothing)) if len(t) else None


def bias_implied_offset(s: Dict[str, np.ndarray], segments, bias, scale) -> float:
    """The largest stationary offset [mm] of the true CoP from P_d that cells with this
    ``bias`` [N] and ``scale`` error (fraction, 0.02 = 2 % high) imply, over the change
    segments: with the cells' CoP held at P_d, the true forces are (F - bias) / (1 + scale) of
    the cells' mean forces F over each segment's tail, and their CoP lies that far off. What a
    controller that sees only these cells cannot do better than."""
    x = s['robot'].cell_world_x
    bias, scale = np.asarray(bias, dtype=float), np.asarray(scale, dtype=float)
    worst = 0.0
    for g in segments:
        if not g['is_change']:
            continue
        tail = (s['t_force'] >= g['end'] - TAIL) & (s['t_force'] <= g['end'])
        if not np.any(tail):
            continue
        F = s['F'][tail].mean(axis=0)
        offset = cells_cop(F[None], x)[0] - cells_cop(((F - bias) / (1.0 + scale))[None], x)[0]
        worst = max(worst, abs(offset) * 1e3)
    return worst


def compute_metrics(s: Dict[str, np.ndarray], tolerance: float = TOLERANCE,
                    smoothing: float = SMOOTHING, cell_errors=None) -> Dict:
    """The metrics of a run (module docstring): tracking of the cells' CoP, the truth's where
    there is one, the forces, phi, and what the nodes reported. ``cell_errors``: the cells'
    (bias [N], scale error) where known (a sim's parameters): the true figures then give the
    offset they imply (:func:`bias_implied_offset`; for as many cells as the plant has)."""
    t, P = cell_series(s, smoothing)
    if len(t) == 0 or len(s['t_des']) == 0:
        raise ValueError('bag has no complete load-cell samples or no /cop/desired messages')
    track = tracking(t, P, s, tolerance)
    segments = track['segments']
    changes = [g['start'] for g in segments if g['is_change']]
    # (A segment with no controller state, a run ending just after a change, has no plateau.)
    lefts = [g['phi_tail_mean'] for g in segments if g['is_change'] and g['P_d'] > 0
             and g['phi_tail_mean'] is not None]
    rights = [g['phi_tail_mean'] for g in segments if g['is_change'] and g['P_d'] < 0
              and g['phi_tail_mean'] is not None]
    symmetry = None
    if lefts and rights:
        l_mean, r_mean = float(np.mean(lefts)), float(np.mean(rights))
        # (A robot that did not sway - a mock hardware's constant joints - has no asymmetry.)
        if max(abs(l_mean), abs(r_mean)) > 0.0:
            symmetry = abs(l_mean + r_mean) / max(abs(l_mean), abs(r_mean))
    # The forces while the controller ran (a hardware driver streams on after it stops).
    t_force = s['t_force']
    active = t_force <= float(t[-1]) + 1e-9
    F, t_force = s['F'][active], t_force[active]
    F_all = F.sum(axis=1) if len(F) else np.array([])
    rest = t_force < (changes[0] if changes else float(t_force[-1]) + 1)
    rest &= t_force >= min(0.2, changes[0] / 2 if changes else 0.2)
    plant = s['plant']
    weight = s['robot'].weight   # [N], from the robot description
    min_foot = plant.min_foot_load(F) if len(F) else math.nan
    # The smallest edge (corner) force: a foot rolling onto one edge shows here long before the
    # foot's total load drops.
    names = plant.streams.corners
    edge = np.unravel_index(int(np.argmin(F)), F.shape) if len(F) else None
    min_edge = float(F[edge]) if edge is not None else math.nan
    extra = plant.extra_metrics(s, F, F_all, t_force, s['t_state'])
    truth = true_series(s, smoothing)
    if truth is not None:
        extra['true'] = {k: v for k, v in tracking(*truth, s, tolerance).items()
                         if k in TRACKING_KEYS}
        if cell_errors is not None and all(len(e) == len(names) for e in cell_errors):
            extra['true']['bias_implied_offset_mm'] = bias_implied_offset(s, segments,
                                                                          *cell_errors)
    if len(s['t_cop']):
        view = tracking(s['t_cop'], s['P_cop'], s, tolerance)
        extra['controller_view'] = {k: v for k, v in view.items()
                                    if k in TRACKING_KEYS and k != 'segments'}
    timing = s.get('diagnostics', {}).get(f'{NODE_SIM}: timing')
    if timing:
        extra['realtime'] = {k: float(timing[k]) for k in (
            'commanded_steps', 'deadline_misses', 'miss_rate', 'latency_p50_ms',
            'latency_p99_ms', 'latency_max_ms', 'stalls', 'longest_stall_s') if k in timing}
    ctrl = s.get('diagnostics', {}).get(STATUS_CONTROLLER)
    if ctrl:
        extra['controller_samples'] = {k: int(ctrl[k]) for k in (
            'samples', 'dropped_incomplete', 'skipped_stale_samples', 'rejected_stale_stamps',
            'unmatched_cell_messages')
            if k in ctrl}
    return {
        'cop_source': 'load cells: eq. (18) of the recorded corner forces',
        'cop_smoothing_s': smoothing,
        **track,
        'desired_changes': len(changes),
        # RMS of the applied joint efforts (/joint_states) while the controller ran [N m].
        'effort_rms_Nm': _effort_rms(s, float(t[-1])),
        'phi_left_plateau': float(np.mean(lefts)) if lefts else None,
        'phi_right_plateau': float(np.mean(rights)) if rights else None,
        'phi_asymmetry': symmetry,
        'total_force_at_rest_N': float(np.mean(F_all[rest])) if np.any(rest) else None,
        'total_force_error_at_rest_pct': float(abs(np.mean(F_all[rest]) - weight)
                                               / weight * 100) if np.any(rest) else None,
        'min_foot_load_N': min_foot,
        'min_edge_force_N': min_edge,
        'min_edge': names[edge[1]] if edge is not None else None,
        'min_edge_time_s': float(t_force[edge[0]]) if edge is not None else None,
        'edge_lifted': bool(edge is None or min_edge <= EDGE_LIFT_N),
        'robot': s['robot'].name,
        'robot_weight_N': weight,
        'fell': bool(len(F) == 0 or min_foot < 1.0 or np.min(F_all) < 0.5 * weight),
        **extra,
    }


def plot(s: Dict[str, np.ndarray], path, title: str = '', smoothing: float = SMOOTHING) -> None:
    """Desired CoP vs the CoP of the load cells (Figs. 2-3; the truth and the controller's view
    where recorded), phi (Fig. 4) and the edge forces."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(8, 8), sharex=True,
                                        gridspec_kw={'height_ratios': (3, 2, 2)})
    t, P = cell_series(s, smoothing)
    ax1.plot(t, desired_at(t, s['t_des'], s['P_des']) * 100, 'k--', label='desired $P_d$')
    ax1.plot(t, P * 100, 'C0', label=f'$P_{{CoP}}$ of the load cells ({smoothing * 1e3:g} ms '
             'mean)')
    truth = true_series(s, smoothing)
    if truth is not None:
        ax1.plot(truth[0], truth[1] * 100, 'C2', lw=0.8, label='true $P_{CoP}$ (sim)')
    if len(s['t_cop']):
        ax1.plot(s['t_cop'], s['P_cop'] * 100, 'C3', lw=0.6, alpha=0.7,
                 label="controller's estimate")
    plant = s['plant']
    ax1.set_ylabel(plant.cop_axis)
    ax1.legend(loc='lower right')
    ax1.grid(True, alpha=0.3)
    ax1.set_title(title or plant.title)
    ax2.plot(s['t_state'], s['coordinate'], 'C1', label=plant.coordinate_label)
    ax2.set_ylabel(rf'$\{plant.coordinate}$ [rad]')
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc='lower right')
    names = plant.streams.corners
    F = s['F']
    for k, name in enumerate(names):
        ax3.plot(s['t_force'], F[:, k] if len(F) else [], lw=0.8, label=name)
    if len(F):
        i, k = np.unravel_index(int(np.argmin(F)), F.shape)
        lifted = F[i, k] <= EDGE_LIFT_N
        ax3.plot(s['t_force'][i], F[i, k], 'rv' if lifted else 'kv', ms=8,
                 label=f'min {F[i, k]:.2f} N ({names[k]})' + (': EDGE LIFTED' if lifted else ''))
    ax3.axhline(0.0, color='k', lw=0.5)
    ax3.set_ylabel('edge force [N]')
    ax3.set_xlabel('time [s]')
    ax3.grid(True, alpha=0.3)
    ax3.legend(loc='upper right', fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(bag, out_dir, title: str = '', extra=None, robot_file=None,
                 smoothing: float = SMOOTHING, cell_errors=None, series=None) -> Dict:
    """metrics.json and cop.png for a bag, into out_dir; returns the metrics. ``series``: the
    bag's :func:`load_series`, where the caller has read it already (reading a 10 s bag is
    most of a report's time)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    s = series if series is not None else load_series(bag, robot_file)
    metrics = compute_metrics(s, smoothing=smoothing, cell_errors=cell_errors)
    metrics['bag'] = str(bag)
    metrics.update(extra or {})
    (out_dir / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n')
    plot(s, out_dir / 'cop.png', title, smoothing)
    return metrics
