"""The graph check of `cop-balance run` (commands/run.py refuse_another_system), on a stand-in
for the monitor node's graph: rcl lists a node once per participant that has it, so two
processes with one node name give that name twice (checked with two rclpy processes)."""

import pytest

from cop_balance_tools.commands.run import refuse_another_system


class Graph:
    def __init__(self, *names):
        self.names = list(names)

    def get_node_names_and_namespaces(self):
        return self.names


def test_nodes_of_this_run_and_of_other_namespaces_pass():
    g = Graph(('cop_balance_recorder', '/'), ('cop_balance_controller', '/'),
              ('cop_balance_trajectory', '/'), ('cop_balance_controller', '/robot2'),
              ('cop_balance_sim', '/robot2'), ('cop_balance_run_monitor', '/'))
    refuse_another_system(g, '/', {'cop_balance_controller': 1, 'cop_balance_trajectory': 1,
                                   'cop_balance_sim': 0})


def test_a_second_controller_or_a_sim_this_run_did_not_start_is_refused():
    g = Graph(('cop_balance_controller', '/r'), ('cop_balance_controller', '/r'),
              ('cop_balance_sim', '/r'), ('cop_balance_recorder', '/r'),
              ('cop_balance_recorder', '/r'))
    with pytest.raises(RuntimeError) as err:
        refuse_another_system(g, '/r', {'cop_balance_controller': 1, 'cop_balance_sim': 0})
    text = str(err.value)
    assert 'namespace /r: the graph shows 1 cop_balance_controller, 1 cop_balance_sim this ' \
        'run did not start' in text
    # A second recorder only reads: not named.
    assert 'recorder' not in text and '--namespace NS or another ROS_DOMAIN_ID' in text


def test_a_start_that_times_out_names_what_the_graph_lacks_and_the_logs(tmp_path):
    # Two runs' nodes in one folder ended in "timed out waiting for controller, trajectory,
    # recorder and markers", which said nothing of which. The start condition (run's
    # not_shown) names each node the graph lacks with its log and each short count, and
    # wait_until's timeout carries that and the logs' folder.
    from cop_balance_tools.commands.run import not_shown
    from cop_balance_tools.runs.launcher import wait_until
    g = Graph(('cop_balance_controller', '/r1'), ('cop_balance_trajectory', '/r1'),
              ('cop_balance_markers', '/r2'))
    counts = {'/r1/joint_states': 1, '/r1/clock': 3}
    needs = [('/r1/joint_states', 'readers', counts.get, 3),
             ('/r1/clock', 'readers', counts.get, 3)]
    nodes = [(n, '/r1') for n in ('cop_balance_controller', 'cop_balance_trajectory',
                                  'cop_balance_recorder', 'cop_balance_markers')]
    logs = tmp_path / 'logs'
    said = not_shown(g, nodes, needs, logs)
    assert said == [f'cop_balance_recorder not in the graph (its log: '
                    f'{logs / "cop_balance_recorder.log"})',
                    f'cop_balance_markers not in the graph (its log: '
                    f'{logs / "cop_balance_markers.log"})',
                    '/r1/joint_states: 1 of 3 readers']

    class Alive:                       # a node process that keeps running
        log_path = logs / 'cop_balance_controller.log'

        def alive(self):
            return True
    with pytest.raises(TimeoutError) as err:
        wait_until(lambda: not not_shown(g, nodes, needs, logs), 0.0, [Alive()],
                   'the nodes', explain=lambda: '; '.join(not_shown(g, nodes, needs, logs)))
    text = str(err.value)
    assert text.startswith('timed out after 0 s waiting for the nodes: cop_balance_recorder '
                           'not in the graph') and text.endswith(f'(node logs: {logs})'), text
