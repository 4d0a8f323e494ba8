"""CoP feedback balance controller (Ito et al., IFAC 2003) for ROS 2 Jazzy."""
