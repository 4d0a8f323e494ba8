"""The theorem of section 2 checked in simulation: gain sets just inside and just outside each of
conditions (5)-(7), the predicted outcome (poles of the linearized loop) and the simulated one
(pybullet body-on-foot model with the upright core), with the dominant pole's real part against
the growth or decay rate measured from the simulated lean.

The conditions are not independent: with (6) true, (7) implies (5); near the boundary of (6)
(7) needs K_p far above A L. So each gain set is chosen so that the condition it is about is
the one that is (just) crossed, and the table lists all three.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Tuple

import numpy as np

from cop_balance_msgs_py.contract import G, NODE_CONTROLLER, NODE_SIM
from cop_balance_sim.robots import default_robot

from cop_balance_controller.upright import theorem_report, theta_f, upright_gains

# The shipped model, from its description (upright_biped.urdf).
ROBOT = default_robot('upright')
M, m = ROBOT.M, ROBOT.m
L, I, l = ROBOT.L, ROBOT.I, ROBOT.l
A0 = M * G


@dataclass(frozen=True)
class GainSet:
    name: str
    kp: float
    kd: float
    kf: float


def gain_sets(margin_in: float = 1.25, margin_out: float = 0.85) -> List[GainSet]:
    """Six sets: for each condition one gain scaled to ``margin_in`` / ``margin_out`` times its
    boundary value, the others chosen so that they do not decide the outcome."""
    kp0, kd0, kf0 = upright_gains(I, L, l, A0, 4.0)
    AL = A0 * L
    sets = []
    # (5) K_p > A L: a small K_f puts the (7) boundary just above A L, so (5) decides.
    kf5 = 0.1 * kf0
    kp7_at_kf5 = l * kd0 * AL / (l * kd0 - I * kf5)
    assert kp7_at_kf5 < 1.05 * AL
    sets += [GainSet('(5) inside', 1.15 * AL, kd0, kf5),
             GainSet('(5) outside', 0.9 * AL, kd0, kf5)]
    # (6) (l / I) K_d > K_f: K_d around I K_f / l with K_p high enough for (7) inside. Inside
    # by 1.5 here: at 1.25 the decay is 0.07 1/s, below what the contact model itself damps.
    kd6 = I * kf0 / l
    in6 = 1.5
    kp6 = 1.25 * AL * in6 / (in6 - 1.0)
    sets += [GainSet('(6) inside', kp6, in6 * kd6, kf0),
             GainSet('(6) outside', kp6, margin_out * kd6, kf0)]
    # (7) (K_d l - K_f I) K_p > K_d l A L: K_p around its boundary at the shipped K_d, K_f.
    kp7 = l * kd0 * AL / (l * kd0 - I * kf0)
    sets += [GainSet('(7) inside', margin_in * kp7, kd0, kf0),
             GainSet('(7) outside', margin_out * kp7, kd0, kf0)]
    return sets


def predict(g: GainSet, A: float = A0) -> Dict:
    r = theorem_report(A, L, I, l, g.kp, g.kd, g.kf)
    return {'conditions': r['conditions'], 'dominant': r['worst'],
            'stable': r['max_real'] < 0.0}


def simulate(g: GainSet, duration: float = 8.0, delta: float = 0.01, F_x: float = 0.0,
             F_y: float = 0.0) -> Dict[str, np.ndarray]:
    """The closed loop the nodes run (headless: the upright sim backend and law with
    config/upright.yaml, gains ``g``, the integral limit opened up) from theta_f + delta
    (settled there, zero torque, bumpless start); stops early once |theta - theta_f| > 0.15 rad
    or an end load falls below 2 % of the total (the foot would tip: the linear model ends
    there)."""
    from cop_balance_tools.runs.headless import parameter_values, run
    from cop_balance_tools.runs.resolve import config_dir
    th_f = theta_f(M, G, F_x, F_y)
    values = parameter_values([config_dir() / 'upright.yaml'], {
        NODE_SIM: {'theta0': th_f + delta, 'external_force_x': F_x, 'external_force_y': F_y},
        NODE_CONTROLLER: {'kp': g.kp, 'kd': g.kd, 'kf': g.kf, 'integral_limit': 1e3}})

    def tipping(obs) -> bool:
        return abs(obs.q[0] - th_f) > 0.15 or min(obs.F) < 0.02 * sum(obs.F)
    s = run(values, duration, stop=tipping)
    return {'t': s['t_joints'], 'theta': s['q'][:, 0], 'F_H': s['F'][:, 0],
            'F_T': s['F'][:, 1], 'theta_f': th_f}


def measured_rate(t: np.ndarray, x: np.ndarray, t_start: float = 1.0,
                  floor: float = 1e-6) -> Optional[float]:
    """Growth (> 0) or decay (< 0) rate [1/s] of |x| from t_start on: a straight line through
    log of its peaks (oscillating) or of |x| itself (monotonic), where |x| > floor."""
    keep = (t >= t_start) & (np.abs(x) > floor)
    t, x = t[keep], x[keep]
    if len(t) < 50:
        return None
    a = np.abs(x)
    peaks = np.nonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]))[0] + 1
    if len(peaks) >= 3:
        tt, yy = t[peaks], np.log(a[peaks])
    else:
        tt, yy = t, np.log(a)
    return float(np.polyfit(tt, yy, 1)[0])


def outcome(run: Dict[str, np.ndarray], duration: float) -> Tuple[str, float, float]:
    """'diverges' when the run had to stop (tipping, |theta - theta_f| > 0.15 rad) or the lean's
    envelope grows, else 'converges'; final |theta - theta_f| [rad] and |F_H - F_T| / total."""
    e = run['theta'] - run['theta_f']
    imbalance = abs(run['F_H'][-1] - run['F_T'][-1]) / (run['F_H'][-1] + run['F_T'][-1])
    rate = measured_rate(run['t'], e)
    stopped = run['t'][-1] < duration - 0.01
    grew = stopped or (rate is not None and rate > 0.0)
    return ('diverges' if grew else 'converges'), float(abs(e[-1])), float(imbalance)


def table(duration: float = 8.0) -> List[Dict]:
    rows = []
    for g in gain_sets():
        p = predict(g)
        run = simulate(g, duration)
        verdict, err, imbalance = outcome(run, duration)
        rate = measured_rate(run['t'], run['theta'] - run['theta_f'])
        dom = p['dominant']
        rows.append({'set': g.name, 'kp': g.kp, 'kd': g.kd, 'kf': g.kf,
                     'conditions': p['conditions'], 'predicted': 'converges' if p['stable']
                     else 'diverges', 'dominant_pole': dom, 'simulated': verdict,
                     'measured_rate': rate, 'final_error_rad': err,
                     'final_imbalance': imbalance,
                     'rate_error': (abs(rate - dom.real) / abs(dom.real)
                                    if rate is not None and dom.real != 0 else math.nan),
                     'sim_time_s': float(run['t'][-1])})
    return rows
