"""The MuJoCo backend (cop_balance_sim.mujoco_backend): the same robot standing, the same
closed loop as pybullet within the statics' and the dynamics' tolerances, and the engine
through the nodes."""

import json
from pathlib import Path

import pytest

from cop_balance_sim.mujoco_backend import MujocoBackend
from cop_balance_tools.runs.headless import run_metrics

from doc_pages import run_documented
from robots import ROBOT, WEIGHT

ROOT = Path(__file__).resolve().parents[2]


def test_robot_stands_on_its_feet_with_its_weight():
    b = MujocoBackend()
    try:
        o = b.observe()
        assert sum(o.F) == pytest.approx(WEIGHT, rel=1e-4)
        assert b.total_mass == pytest.approx(ROBOT.total_mass)
        # Symmetric robot, symmetric loads: the right foot mirrors the left.
        assert o.F[0] == pytest.approx(o.F[3], abs=1e-3)
        assert o.F[1] == pytest.approx(o.F[2], abs=1e-3)
        assert o.base_position[2] == pytest.approx(ROBOT.hip_height, abs=1e-3)
        for _ in range(500):                      # no torque, no fall within 0.5 s: the
            o = b.step([0.0] * 4)                 # closed chain stands on friction alone
        assert sum(o.F) == pytest.approx(WEIGHT, rel=1e-3)
    finally:
        b.close()


def test_upright_model_has_no_mujoco_backend():
    from cop_balance_sim.engines import backend_class
    with pytest.raises(ValueError, match='no upright model'):
        backend_class({'engine': 'mujoco', 'plant': 'upright'})


SCENARIOS = {'nominal': {}, 'fx_+0.1Mg': {'external_force_x': 0.1 * ROBOT.M * 9.81},
             'fx_-0.1Mg': {'external_force_x': -0.1 * ROBOT.M * 9.81},
             'slope_+0.05': {'ground_slope': 0.05}}


@pytest.mark.parametrize('scenario', list(SCENARIOS))
def test_engines_agree_on_equilibria_and_settling(scenario):
    # The tolerances: equilibria (phi plateaus, set by statics) within 2 %, settling
    # times within 15 %; headless (test_study.py: headless = nodes within 1 %).
    m = {e: run_metrics([], 10.0, {'cop_balance_sim': {'engine': e, **SCENARIOS[scenario]}})
         for e in ('pybullet', 'mujoco')}
    for key in ('phi_left_plateau', 'phi_right_plateau'):
        assert m['mujoco'][key] == pytest.approx(m['pybullet'][key], rel=0.02), key
    for a, b in zip(m['mujoco']['segments'], m['pybullet']['segments']):
        assert a['settling_time_s'] == pytest.approx(b['settling_time_s'], rel=0.15)
    assert not m['mujoco']['fell'] and m['mujoco']['max_tail_mean_abs_error_mm'] < 0.05


def test_mujoco_engine_through_the_nodes():
    # The documented command (docs/engines.md): the paper scenario, MuJoCo under the nodes.
    run_documented('--out out/mujoco --params-file config/mujoco.yaml')
    out = ROOT / 'out' / 'mujoco'
    m = json.loads((out / 'metrics.json').read_text())
    assert m['samples'] == 10001 and m['desired_changes'] == 3 and not m['fell']
    assert m['max_settling_time_s'] <= 1.0 and m['max_tail_mean_abs_error_mm'] <= 0.5
    assert m['total_force_at_rest_N'] == pytest.approx(WEIGHT, rel=1e-3)
    assert 'engine mujoco' in (out / 'logs' / 'cop_balance_sim.log').read_text()


def test_load_cells_are_the_contact_normal_forces_by_the_lever_rule():
    """The edge cells come from MuJoCo's summed contact wrench of each foot (cfrc_ext), taking
    the contact points on the ground plane. The reference here goes contact by contact:
    mj_contactForce's normal force at each contact point, its moment about the ankle, split
    by the lever rule (what the pybullet backend does with its contact points). The two may
    differ by the friction's moment over the contact points' height in the penetration,
    sum |f_x,i z_i| over the cell spacing: that is the bound, per foot, on a robot swaying under
    random torques and a lateral push, feet rocking onto their edges."""
    import mujoco
    import numpy as np
    from cop_balance_sim.backend import lever
    b = MujocoBackend()
    b.set_external_force(0.1 * WEIGHT, 0.0)
    rng = np.random.default_rng(1)
    m, d = b.model, b.data
    feet = [m.body(n).id for n in ROBOT.foot_links]
    x_RO, x_RI, x_LI, x_LO = ROBOT.cell_x
    spacing = (abs(x_RO - x_RI), abs(x_LO - x_LI))
    worst, checked = 0.0, 0
    try:
        for k in range(600):
            o = b.step(rng.uniform(-1.0, 1.0, 4))
            if k % 20:
                continue
            sums = [[0.0, 0.0], [0.0, 0.0]]
            slack = [1e-9, 1e-9]
            f6 = np.zeros(6)
            for i in range(d.ncon):
                c = d.contact[i]
                body = {m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]}
                j = [j for j, f in enumerate(feet) if f in body][0]
                mujoco.mj_contactForce(m, d, i, f6)       # contact frame: normal, tangents
                frame = c.frame.reshape(3, 3)
                assert frame[0] @ (0.0, 0.0, 1.0) == pytest.approx(1.0)   # normal = world z
                f_x = (frame.T @ f6[:3])[0]
                sums[j][0] += f6[0]
                sums[j][1] += f6[0] * (c.pos[0] - d.xpos[feet[j]][0])
                slack[j] += abs(f_x * c.pos[2]) / spacing[j]
            (RO, RI), (LO, LI) = lever(*sums[0], x_RO, x_RI), lever(*sums[1], x_LO, x_LI)
            bounds = (slack[0], slack[0], slack[1], slack[1])
            for got, ref, bound in zip(o.F, (RO, RI, LI, LO), bounds):
                assert abs(got - ref) <= bound, (k, got, ref, bound)
                worst = max(worst, abs(got - ref))
            checked += 1
        assert checked == 30
        print(f'largest difference {worst:.4f} N')
    finally:
        b.close()
