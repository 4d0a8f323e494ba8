"""Test isolation: local-only discovery and a ROS domain of this test run's own; the nodes'
Fast DDS profile for the in-process ones too (as cop-balance run sets it)."""

import os

from cop_balance_tools.runs.launcher import ros_environment

os.environ.update(ros_environment())
if 'COP_BALANCE_TEST_DOMAIN' not in os.environ:
    # Parallel runs on one machine must not cross-talk: pick a domain from the pid (1..100).
    os.environ['COP_BALANCE_TEST_DOMAIN'] = str(1 + os.getpid() % 100)
os.environ['ROS_DOMAIN_ID'] = os.environ['COP_BALANCE_TEST_DOMAIN']


import pytest  # noqa: E402

#: The tiers (pytest.ini's markers) are the directories the test modules are in: tests/unit,
#: tests/node, tests/e2e (the modules beside this file are the helpers they share).
#: ``make test-fast`` runs ``-m "not e2e or smoke"``.
TIERS = ('unit', 'node', 'e2e')
#: The one end-to-end test in test-fast: the paper scenario through the real node processes.
SMOKE = ('e2e/test_e2e.py::test_paper_scenario_meets_targets',)


def pytest_sessionfinish(session, exitstatus):
    # The fault tests kill nodes on purpose; each leaves its Fast DDS shared-memory segment in
    # /dev/shm (memory). Remove those of dead processes, as a user would after a crash.
    from cop_balance_tools.runs.launcher import clean_shared_memory
    report = clean_shared_memory()
    if report:
        print(f'\n{report}')


def pytest_collection_modifyitems(config, items):
    outside = sorted({str(i.path) for i in items if i.path.parent.name not in TIERS})
    if outside:
        raise pytest.UsageError(f'test modules outside tests/unit, node, e2e: {outside}')
    for item in items:
        item.add_marker(getattr(pytest.mark, item.path.parent.name))
        if any(item.nodeid.endswith(s) for s in SMOKE):
            item.add_marker(pytest.mark.smoke)


def _fault_matrix():
    """The fault matrix's test files, as bench/fault_report.py declares them (FILES)."""
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / 'bench' / 'fault_report.py'
    spec = importlib.util.spec_from_file_location('fault_report', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return tuple(Path(f).stem for f in module.FILES)


class FaultMatrixOnce:
    """The documented ``.venv/bin/python bench/fault_report.py`` runs the fault matrix (its
    own pytest run of those files) and fails on any failed row. A session that runs the
    documented commands (test_readme.py's test_every_command_runs_as_written, left in after
    ``-m`` / ``-k`` selection) leaves the matrix to it instead of running every fault twice;
    any other selection (``make test-fast``, one file) runs the matrix's tests itself."""

    DOC_TEST = 'e2e/test_readme.py::test_every_command_runs_as_written'

    @pytest.hookimpl(trylast=True)          # after -m / -k deselection
    def pytest_collection_modifyitems(self, config, items):
        if not any(item.nodeid.endswith(self.DOC_TEST) for item in items):
            return
        matrix = _fault_matrix()
        dropped = [i for i in items if i.module.__name__ in matrix]
        if dropped:
            config.hook.pytest_deselected(items=dropped)
            items[:] = [i for i in items if i.module.__name__ not in matrix]


def pytest_configure(config):
    config.pluginmanager.register(FaultMatrixOnce(), 'fault_matrix_once')


@pytest.fixture(scope='session')
def paper():
    """The README's ``make demo`` - the paper scenario through the nodes, 10 s, into out/demo,
    and its animation - run once for every test that checks that run (test_e2e.py, the
    headless comparison of test_study.py): its directory, metrics and printed output."""
    import json
    from pathlib import Path
    from doc_pages import run_documented
    outputs = run_documented('make demo')
    out = Path(__file__).resolve().parents[1] / 'out' / 'demo'
    return out, json.loads((out / 'metrics.json').read_text()), ''.join(outputs.values())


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
