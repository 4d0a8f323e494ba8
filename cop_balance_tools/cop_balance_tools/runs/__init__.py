"""How runs come up and are repeated: the resolution of a run's parameters, the process launcher,
the headless closed loop and the studies on it."""
