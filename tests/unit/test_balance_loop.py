"""balance_loop.BalanceLoop, rule by rule, against the law stepped by hand (the node and the
headless runs step this object; tests/node/test_nodes.py feeds both one sequence); and
simulated_robot.SimulatedRobot against its backend and impairments composed by hand."""

import math

import pytest

from cop_balance_controller.balance_loop import BalanceLoop, MAX_DT
from cop_balance_controller.cop_feedback import CopBalanceController
from cop_balance_msgs_py import JOINT_OFFSET, JOINT_SIGN
from cop_balance_sim.backend import PybulletBackend, SimConfig
from cop_balance_sim.impairments import Actuators, ImpairmentConfig, Sensors
from cop_balance_sim.simulated_robot import SimulatedRobot

from robots import controller_params, MODEL, WEIGHT

Q = [(t - o) / s for t, s, o in zip(MODEL.initial_theta(), JOINT_SIGN, JOINT_OFFSET)]
Q_DOT = [0.01, -0.02, 0.02, -0.01]
EFFORT = [0.4, -0.2, 0.3, -0.1]
LOADED = (0.3 * WEIGHT, 0.2 * WEIGHT, 0.25 * WEIGHT, 0.25 * WEIGHT)   # CoP off the middle
UNLOADED = (1.0,) * 4            # 4 N < min_total_force (5 N, the declared default)
MS = 1_000_000


def pair():
    """A loop and a law to step by hand, alike."""
    return BalanceLoop(CopBalanceController(controller_params()), 1e-3, 4), \
        CopBalanceController(controller_params())


def test_first_sample_restarts_and_holds_the_present_cop():
    loop, law = pair()
    got = loop.step(5 * MS, Q, Q_DOT, EFFORT, LOADED)
    law.restart_from(Q, Q_DOT, EFFORT)
    want = law.step(1e-3, Q, Q_DOT, LOADED, law.cop(LOADED))
    assert got.tau == want.tau and got.restarted and got.dt == 1e-3
    assert got.P_d_requested == pytest.approx(law.cop(LOADED)) and got.P_d_requested != 0.0
    assert loop.restarts == 1 and not loop.need_restart


def test_dt_is_the_stamp_gap_up_to_max_dt():
    loop, _ = pair()
    loop.set_desired(0.01)
    stamps = [0, 2 * MS, 2 * MS, 2 * MS + int(MAX_DT * 1e9), 2 * MS + int(3 * MAX_DT * 1e9)]
    dts = [loop.step(s, Q, Q_DOT, EFFORT, LOADED).dt for s in stamps]
    # The first: nominal; a gap; a stamp that does not advance: nominal; MAX_DT; a pause.
    assert dts == pytest.approx([1e-3, 2e-3, 1e-3, MAX_DT, 1e-3])


def test_low_load_then_a_bumpless_restart_once_loaded():
    loop, law = pair()
    loop.set_desired(0.02)
    loop.step(0, Q, Q_DOT, EFFORT, LOADED)
    low = loop.step(MS, Q, Q_DOT, EFFORT, UNLOADED)
    assert low.result.status == 'low_load' and loop.need_restart and not low.restarted
    assert dict((c.key, c.present) for c in low.conditions)['low_load']
    back = loop.step(2 * MS, Q, Q_DOT, EFFORT, LOADED)
    law.restart_from(Q, Q_DOT, EFFORT)
    assert back.restarted and back.tau == law.step(1e-3, Q, Q_DOT, LOADED, 0.02).tau
    assert loop.restarts == 2


def test_request_restart_restarts_on_the_next_loaded_sample():
    loop, law = pair()
    loop.set_desired(0.0)
    for k in range(20):
        loop.step(k * MS, Q, Q_DOT, EFFORT, LOADED)
    loop.request_restart()
    got = loop.step(20 * MS, Q, Q_DOT, EFFORT, LOADED)
    law.restart_from(Q, Q_DOT, EFFORT)
    assert got.restarted and got.tau == law.step(1e-3, Q, Q_DOT, LOADED, 0.0).tau


def test_invalid_sample_gets_zero_effort_and_its_condition():
    loop, _ = pair()
    got = loop.step(0, Q, [math.nan] * 4, EFFORT, LOADED)
    assert got.tau == (0.0,) * 4 and got.result.status == 'invalid_input'
    present = {c.key for c in got.conditions if c.present}
    assert present == {'invalid_input'}, got.conditions


def test_non_finite_command_is_never_returned():
    class Broken(CopBalanceController):
        def step(self, *a):
            return super().step(*a)._replace(tau=(math.inf, 0.0, 0.0, 0.0))
    loop = BalanceLoop(Broken(controller_params()), 1e-3, 4)
    assert loop.step(0, Q, Q_DOT, EFFORT, LOADED).tau == (0.0,) * 4
    assert loop.nonfinite_commands == 1


def test_desired_cop_clamped_is_a_condition():
    loop, _ = pair()
    loop.set_desired(0.5)                # far outside the +/-0.097 m polygon
    got = loop.step(0, Q, Q_DOT, EFFORT, LOADED)
    c = {c.key: c for c in got.conditions}['desired_clamped']
    assert c.present and got.result.P_d < 0.5 and '+0.5000 m' in c.text


@pytest.mark.parametrize('config', [ImpairmentConfig(), ImpairmentConfig(
    load_cell_noise_std=0.05, sensor_delay=0.003, command_delay=0.002,
    actuator_time_constant=0.01, encoder_resolution=1e-3, noise_seed=4)])
def test_simulated_robot_is_the_backend_behind_the_impairments(config):
    """Against a second backend with Sensors and Actuators composed by hand (the sim node's
    order: hold until the first command, the actuators start from the holding torque)."""
    dt = 1e-3
    robot = SimulatedRobot(PybulletBackend(SimConfig()), config, dt, 4)
    backend = PybulletBackend(SimConfig())
    sensors, actuators = Sensors(config, dt, 4), Actuators(config, dt, 4)
    try:
        assert robot.truth == backend.observe()
        assert robot.measured == (sensors.measure(backend.observe()) if not config.ideal
                                  else backend.observe())
        commands = [None] * 3 + [[0.5 * math.sin(0.05 * k)] * 4 for k in range(200)]
        for cmd in commands:
            truth, measured = robot.step(cmd)
            if cmd is None:
                want = backend.hold()
                actuators.reset(want.effort)
            else:
                want = backend.step(actuators.torque(cmd) if not config.ideal else cmd)
            assert truth == want
            assert measured == (want if config.ideal else sensors.measure(want))
    finally:
        robot.close()
        backend.close()
