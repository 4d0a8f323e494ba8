"""The tools' ROS nodes: the MCAP recorder, the markers node and the start gate wait_matched (each
a console script)."""
