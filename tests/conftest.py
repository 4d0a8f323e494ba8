"""Test isolation: local-only discovery and a ROS domain of this test run's own; the nodes'
Fast DDS profile for the in-process ones too (as cop-balance run sets it)."""

import os

from cop_balance_tools.launcher import ros_environment

os.environ.update(ros_environment())
if 'COP_BALANCE_TEST_DOMAIN' not in os.environ:
    # Parallel runs on one machine must not cross-talk: pick a domain from the pid (1..100).
    os.environ['COP_BALANCE_TEST_DOMAIN'] = str(1 + os.getpid() % 100)
os.environ['ROS_DOMAIN_ID'] = os.environ['COP_BALANCE_TEST_DOMAIN']


import pytest  # noqa: E402

#: Each test module's tier (pytest.ini's markers): which part it covers and what it costs.
#: ``make test-fast`` runs ``-m "not e2e or smoke"``; a new module must be given a tier here.
TIERS = {
    'unit': ('test_bags', 'test_baselines', 'test_cdr', 'test_core', 'test_estimation',
             'test_driver_check_rows', 'test_metrics', 'test_model', 'test_observer',
             'test_progress', 'test_realtime_settings', 'test_sim', 'test_trajectory_sampling',
             'test_upright'),
    'node': ('test_faults', 'test_isolation', 'test_nodes', 'test_params'),
    'e2e': ('test_animate', 'test_check_driver', 'test_e2e', 'test_faults_recording',
            'test_faults_sim', 'test_hardware_swap', 'test_impairments', 'test_markers',
            'test_middleware', 'test_mujoco', 'test_packaging', 'test_readme', 'test_replay',
            'test_robots', 'test_ros2_tools', 'test_section5', 'test_study', 'test_two_hosts',
            'test_upright_ros'),
}
#: The one end-to-end test in test-fast: the paper scenario through the real node processes.
SMOKE = ('test_e2e.py::test_paper_scenario_meets_targets',)


def pytest_collection_modifyitems(config, items):
    tier_of = {m: t for t, mods in TIERS.items() for m in mods}
    missing = sorted({i.module.__name__ for i in items} - set(tier_of))
    if missing:
        raise pytest.UsageError(f'tests/conftest.py TIERS gives no tier to {missing}')
    for item in items:
        item.add_marker(getattr(pytest.mark, tier_of[item.module.__name__]))
        if any(item.nodeid.endswith(s) or item.nodeid.split('/')[-1] == s for s in SMOKE):
            item.add_marker(pytest.mark.smoke)


@pytest.fixture
def ros():
    """rclpy initialized (wall time) with a SingleThreadedExecutor; shut down afterwards."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=false'])
    executor = SingleThreadedExecutor()
    yield executor
    executor.shutdown()
    rclpy.try_shutdown()
