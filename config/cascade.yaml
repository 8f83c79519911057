# Parameters of the control nodes (usable with --ros-args --params-file). The `/**`
# block is shared by position_loop, velocity_loop, acceleration_loop and pid_baseline,
# so the cascade and the baseline run with the same rates and limits. Every value here
# equals the node's declared default (test_config_files.py checks it).
/**:
  ros__parameters:
    kinematics_mode: physical
    position_rate_hz: 10.0
    velocity_rate_hz: 50.0
    acceleration_rate_hz: 250.0
    max_velocity: [0.4, 0.4, 1.0]          # x m/s, y m/s, yaw rad/s
    max_acceleration: [0.8, 0.8, 2.0]      # x m/s^2, y m/s^2, yaw rad/s^2
    stale_timeout_s: 0.2
position_loop:
  ros__parameters:
    horizon_s: 0.8                         # tau_position of Table 1 feedback 1
    decel_fraction: 0.7
    cross_track_horizon_s: 0.3             # back onto the segment faster (0 = off)
    goal_tolerance_m: 0.01
    convergence_eps_rel: 0.0
    reach_fraction: 0.5                    # announce reached within 0.5 x tolerance
    workspace: [-10.0, 10.0, -10.0, 10.0]
    hold_initial_heading: true
velocity_loop:
  ros__parameters:
    horizon_s: 0.15                        # tau_velocity of Table 1 feedback 2
acceleration_loop:
  ros__parameters:
    accel_gain: 0.05                       # relaxation of eq 44 (1 = literal)
pid_baseline:
  ros__parameters:
    rate_hz: 50.0
    kp: 1.2
    ki: 0.1
    kd: 0.05
    integral_limit: 0.05
    goal_tolerance_m: 0.01
    convergence_eps_rel: 0.0
    reach_fraction: 0.5
    workspace: [-10.0, 10.0, -10.0, 10.0]
