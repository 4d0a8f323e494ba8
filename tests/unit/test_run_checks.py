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
