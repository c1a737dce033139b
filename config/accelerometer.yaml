# Parameters of the accelerometer node:  accelerometer --ros-args --params-file config/accelerometer.yaml
# The FA101 calibration below is a placeholder: replace it with your sensor's calibration sheet.
accelerometer:
  ros__parameters:
    source: simulated            # simulated | udp | csv
    frame_id: accelerometer
    axis: x                      # the sensor's measuring axis in the Imu message: x | y | z
    rate_hz: 1500.0              # Hz, sample rate of the simulated source
    stale_after_s: 0.5           # s without a sample before diagnostics report stale data
    diagnostics_period: 1.0      # s
    sensitivity_v_per_g: 1.0     # V/g, FA101 calibration
    offset_v: 0.0                # V at 0 g
    range_g: 5.0                 # g, measuring range (beyond: flagged saturated)
    udp:
      bind_address: 127.0.0.1
      port: 5601
      allowed_sender: ""         # if set, datagrams from any other address are dropped
    csv:
      path: ""                   # time [s] + volts or m/s^2, header line
      loop: false
    sim:
      follow: joint_trajectory   # what the virtual robot obeys: joint_trajectory (the setpoint stream) |
                                 # planned_trajectory (whole moves, for a machine that cannot stream)
      servo_bandwidth_hz: 50.0   # Hz, -3 dB of each actuator's position loop (critically damped)
      feed_forward: false        # true: the setpoints' velocities and accelerations feed the loops too
      joint_names: [actuator_x, actuator_y, actuator_z]  # the actuators x, y, z in the setpoints
      home: [0.0, 0.0, 0.0]      # m, platform position the simulated robot is at when the node starts
      joint_states_rate_hz: 50.0 # Hz, the simulated drive's joint_states (its actual positions); 0 = none
      natural_frequency: 0.0     # rad/s: one linear mode of this k; 0 = the beam below, its first `modes` modes
      modes: 3                   # bending modes of the beam simulated (1..6)
      large_deflection: true     # the beam's first three modes at large deflection (elastica)
      tip_mass: 0.09             # kg
      beam:
        length: 0.305            # m
        width: 0.013             # m
        thickness: 0.0005        # m
        youngs_modulus: 2.1e11   # Pa
        density: 7850.0          # kg/m^3
        tip_inertia: 0.0         # kg m^2, the tip mass's rotary inertia about its centre
      damping_ratio: 0.005
      direction: [1.0, 0.0, 0.0] # the beam's flexible axis in the robot frame
      noise_std: 0.002           # m/s^2, white sensor noise
      bias: 0.0                  # m/s^2
      quantize: false            # through the 16-bit +-10 V ADC
      seed: 0
