"""rosbag2 bags without rosbag2_py: writing and reading them, playing them back and replaying the
controller against them."""
