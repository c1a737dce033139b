"""The command-line tools on top of the nodes: the ``flexmove`` command (``cli``), the demo, the session
report, calibration, the benchmarks (``bench``), and what they share (child processes, a ROS client,
figures)."""
