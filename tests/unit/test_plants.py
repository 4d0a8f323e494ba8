"""cop_balance_controller.plants: the plant models the node asks (never a name switch): their
gain design, schedule, derived parameters and the registry's look-up by a bag's state."""

import math

import numpy as np
import pytest

from cop_balance_controller.model import closed_loop_poles, linearize
from cop_balance_controller.plants import Hardware, plant_of_state, PLANTS

from robots import ROBOT, UPRIGHT

BIPED = PLANTS['double_support']


def test_designed_gains_put_a_triple_pole_at_the_design_pole():
    """default_gains: a triple pole at -DESIGN_POLE / sqrt(L / g) on the linear model at
    phi = 0 (8.0 1/s for the shipped robot's leg length); the gains are rounded to 6 digits,
    which moves a triple root by about (1e-6)^(1/3) = 1 %."""
    pole, gains = BIPED.default_gains(ROBOT)
    assert pole == pytest.approx(BIPED.DESIGN_POLE / math.sqrt(ROBOT.L / 9.81), rel=1e-3)
    assert pole == pytest.approx(8.0, abs=0.01)
    poles = closed_loop_poles(linearize(BIPED.reduced_model(ROBOT), 0.0), *gains)
    np.testing.assert_allclose(sorted(p.real for p in poles), [-pole] * 3, rtol=0.05)
    assert max(abs(p.imag) for p in poles) < 0.05 * pole
    # The node's check of the same gains on the loop it runs: stable.
    values = {'kp': gains[0], 'kd': gains[1], 'kf': gains[2], 'ankle_effort_limit': 0.0,
              'hip_effort_limit': 0.0}
    from cop_balance_controller.controller_params import PARAMS
    from cop_balance_msgs_py.paramspec import defaults
    params = BIPED.law_params({**defaults(PARAMS), **values}, ROBOT)
    report = BIPED.stability(params, Hardware.of(defaults(PARAMS)), ROBOT, 0.0)
    assert report.max_real < 0.0 and len(report.poles) == 3


def test_the_schedule_scales_the_papers_to_the_support_polygon():
    times, positions = BIPED.schedule(ROBOT)
    assert times == (0.0, 0.5, 3.5, 6.5)
    half = ROBOT.x_f + ROBOT.l_f
    assert positions == pytest.approx((0.0, 0.315 * half, -0.315 * half, 0.315 * half),
                                      abs=1e-6)
    assert abs(positions[1]) < half


def test_derived_parameters_are_the_descriptions():
    d = BIPED.derived(ROBOT)
    assert d == {'x_f': ROBOT.x_f, 'l_f': ROBOT.l_f, 'L': ROBOT.L, 'l_B': ROBOT.l_B,
                 'robot_mass': ROBOT.total_mass}
    assert {s.name for s in BIPED.derived_specs} == set(d)
    assert all(s.read_only for s in BIPED.derived_specs)
    u = PLANTS['upright'].derived(UPRIGHT)
    assert {s.name for s in PLANTS['upright'].derived_specs} == set(u)


def test_a_bags_state_names_its_plant():
    for plant in PLANTS.values():
        assert plant_of_state(list(plant.streams.state_names) + ['left_hip']) is plant
    assert plant_of_state([]) is BIPED          # a bag without a controller state


def test_min_foot_load_is_the_lighter_foot():
    F = np.array([[10.0, 12.0, 13.0, 14.0], [5.0, 30.0, 1.0, 2.0]])
    assert BIPED.min_foot_load(F) == 3.0
