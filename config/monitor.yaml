# Parameters of the monitor node:  monitor --ros-args --params-file config/monitor.yaml
monitor:
  ros__parameters:
    axis: x                    # component of the Imu's linear_acceleration
    filter:
      order: 4                 # Butterworth order (the paper's)
      cutoff_hz: 20.0          # Hz (the paper's)
    natural_frequency: 5.78    # rad/s, k of a move without a planned_move record (else the move's own k)
    sensor_direction: [1.0, 0.0, 0.0]  # the sensor axis' direction in the robot frame (motion check)
    window_s: 0.0              # s after each move's end; 0 = window_periods natural periods
    window_periods: 3.0
    threshold_mm: 0.5          # mm; amplitude above it is WARN
    min_fit_quality: 0.8       # R^2 of the damped-sinusoid fit below which k and zeta are NaN
    mode1_ratio: 5.0           # the window filtered again (zero-phase) at 5 k: the residual of mode 1 alone
                               # (mode 2 of the paper's beam, 19.9 Hz, sits on the 20 Hz cut-off); 0 = off
    stale_after_s: 3.0         # s past a window's end to wait for its samples before reporting ERROR
    estimate:                  # the object's oscillation state (object_state), a Kalman filter on the mode
      rate_hz: 50.0            # Hz, object_state's rate
      accel_noise_std: 0.0     # m/s^2, the accelerometer's white noise; 0 = measured from the first 1500 raw samples
      input_noise_std: 0.05    # m/s^2, how far the base's acceleration may stray from the plan at rest
      input_noise_ratio: 0.2   # and this fraction of the planned acceleration beyond (the servos lag)
      damping_ratio: 0.005     # until a planned_move record gives the object's
      max_consistency: 5.0     # mean normalised innovation beyond which the estimate is not published
