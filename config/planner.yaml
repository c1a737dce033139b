# Parameters of the planner node:  planner --ros-args --params-file config/planner.yaml
# (robot geometry and limits: config/orthoglide.yaml, loaded as defaults)
planner:
  ros__parameters:
    frame_id: world              # frame of plan_move's start/goal and of the returned path
    profile: sine                # sine (the paper's) | rigid (time-optimal, ignores flexibility) |
                                 # zv | mzv | zvd | ei | 2hump_ei (rigid move + input shaper) | auto
    natural_frequency: 5.78      # rad/s, the object's first natural frequency k
    damping_ratio: 0.0           # the object's damping, used by the shapers and auto
    frequency_uncertainty: 0.05  # auto: the true k lies anywhere in k (1 +- this)
    residual_tolerance_mm: 1.0   # auto: largest residual accepted over that band
    periods: 0.0                 # n; 0 = smallest n >= 2 within every limit; non-integer: comparison runs
    auto_tune: false             # step k and zeta towards what the monitor identifies after each move
    tune:                        # how auto_tune weighs the evidence
      min_fit_quality: 0.9       # R^2 of the monitor's fit needed to act
      min_amplitude_mm: 0.05     # residual needed to identify from
      max_step: 0.1              # at most 10 % change per move
    rate_hz: 1500.0              # Hz, control rate of the setpoint stream
    auto_execute: true           # start streaming as soon as a plan succeeds
    max_duration: 60.0           # s; a longer move is refused
    max_skip: 2                  # setpoints a tick may skip to catch up after a stall (steps <= 1 + max_skip ticks)
    lookahead_points: 1          # setpoints after its own in each stream message, one per tick
    lookahead_tail_points: 11    # and 11 more, 15 ticks apart: a stall under 110 ms changes nothing
    lookahead_tail_step: 15      # ticks
    max_stall: 0.25              # s; a move whose stream falls more behind ends, holding its last setpoint
    start_tolerance: 0.001       # m, how far a move's first setpoint may be from the measured position
    min_distance: 1.0e-6         # m; a goal closer to the start is refused (nothing to move)
    joint_states_timeout: 0.5    # s; older joint_states do not tell where the robot is
    start_delay: 0.05            # s, from the plan to the first setpoint
    path_rate_hz: 100.0          # Hz, plan_move's path: setpoints at this rate and the last (>= rate_hz: all)
    joint_names: [actuator_x, actuator_y, actuator_z]
    home: [0.0, 0.0, 0.0]        # m, the robot's position at start-up, used only with start_at_home
    start_unchecked: false       # UNSAFE when true: request.start taken on the caller's word without joint_states
    start_at_home: false         # true: until the first joint_states or move, plans start at home
    realtime_priority: 10        # SCHED_FIFO priority of the stream (0 = off; refused = logged, runs without)
    diagnostics_period: 1.0      # s
    beam:                        # the carried beam: optimal plans for its modes with modes > 0
      modes: 0                   # 0 = one linear mode of participation 1; 3: the beam's first three modes
                                 # (mode 1's participation, modes below bound_below_hz bounded, large deflection);
                                 # a plan then takes seconds of CPU, too slow for cancel_oscillation's plan_margin
      large_deflection: true     # correct for, and verify on, the first three modes at large deflection
      bound_below_hz: 40.0       # Hz, higher modes below this are bounded: twice the monitor's 20 Hz cut-off
      length: 0.305              # m, the paper's steel beam
      width: 0.013               # m
      thickness: 0.0005          # m
      youngs_modulus: 2.1e+11    # Pa
      density: 7850.0            # kg/m^3
      tip_mass: 0.09             # kg
      tip_inertia: 0.0           # kg m^2
      max_deflection_mm: 180.0   # mm of tip swing from the platform (the large-deflection model's reach: 184 mm)
      max_stress_mpa: 250.0      # MPa at the root's surface (about the yield of a mild steel)
    cancel_oscillation: false    # optimal/auto start from the monitor's object_state, the object ending at rest
    cancel:
      max_age: 0.2               # s; older object_state is not used
      max_std_mm: 0.5            # mm; a less precise estimate is not used
      min_amplitude_mm: 0.05     # mm; a smaller swing counts as at rest
      plan_margin: 0.3           # s after start_delay: a move from the object's state starts then
    settle:
      frequency_uncertainty: 0.05  # the settle leaves the object still for every k in k (1 +- this); 0 = at k only
