"""Tools for a robot and its driver: the URDF writer, the driver check and the parameter client of
running nodes."""
