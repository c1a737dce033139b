# Geometry, admissible region and limits of the Orthoglide, shared by every flexmove_ros node.
# These defaults make the reference move (0.41 m along x through the isotropic point) legal;
# replace them with your own machine's values.  SI units: m, m/s, m/s^2, m/s^3.
/**:
  ros__parameters:
    robot:
      leg_length: 0.5                         # m, parallelogram leg length
      workspace_min: [-0.25, -0.25, -0.25]    # m, Cartesian box of the platform
      workspace_max: [0.25, 0.25, 0.25]
      stroke_min: [0.1, 0.1, 0.1]             # m, actuator travel
      stroke_max: [0.8, 0.8, 0.8]
      transmission_min: 0.5                   # bounds on velocity transmission factors
      transmission_max: 2.0                   #   (singular values of J^-1)
    limits:
      max_velocity: 1.0                       # m/s, platform
      max_acceleration: 10.0                  # m/s^2, platform
      max_jerk: 200.0                         # m/s^3, platform
      actuator_max_velocity: 1.2              # m/s, each actuator
      actuator_max_acceleration: 12.0         # m/s^2, each actuator
