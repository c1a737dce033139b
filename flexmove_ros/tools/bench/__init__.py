"""Benchmarks, each measuring its subject beside a baseline in the same run, on an isolated local ROS
domain (``flexmove bench ...``):

- ``stream`` (``bench.stream``): the setpoint stream's rate, lateness and CPU against an rclpy timer
  publisher and a bare paced loop;
- ``plan`` (``bench.plan``): plan_move round trips (default path, every-setpoint path, optimal) and the
  encoding of ``planned_trajectory`` against rclpy messages;
- ``accel`` (``bench.accel``): the accelerometer's UDP source, loss, latency and CPU per rate;
- ``monitor`` (``bench.monitor``): the streaming filter and the monitor node's throughput;
- ``profiles`` (``bench.profiles``): every profile's duration and worst-case residual over the band,
  as ratios to the optimal move and the shortest qualifying sine.

``bench.common`` holds what they share, ``bench.roles`` the helper processes they start.
"""
