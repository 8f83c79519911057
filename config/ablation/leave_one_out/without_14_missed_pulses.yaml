# The shipped defaults without change 14 (missed_pulses): the missed pulses not compensated.
# docs/ablation.md. Run: .venv/bin/omni-humanoid run config/ablation/leave_one_out/without_14_missed_pulses.yaml --lockstep --rtf 0
name: without_14_missed_pulses
initial_pose:
  x: 0.0
  y: 0.0
  yaw: 0.0
goals:
- - 1.0
  - 0.5
- - 2.0
  - 2.0
- - 0.5
  - 3.0
- - -1.0
  - 1.0
tolerance: 0.01
timeout: 60.0
controller: cascade
seed: 0
sensor_noise: default
params:
  position_loop:
    kinematics_mode: physical
    feedback_form: horizon
    horizon_s: 0.8
    limit_mode: scale
    decel_fraction: 0.7
    cross_track_horizon_s: 0.3
    convergence_floor: true
    convergence_eps_rel: 0.0
    reach_fraction: 0.4
  velocity_loop:
    kinematics_mode: physical
    feedback_form: horizon
    horizon_s: 0.15
    limit_mode: scale
  acceleration_loop:
    kinematics_mode: physical
    limit_mode: scale
    accel_gain: 0.1
    yaw_acceleration_feedback: command
  fusion_observer:
    kinematics_mode: physical
    fusion_mode: filter
    gyro_bias_time_constant_s: 1.0
    encoder_rate_stride: 3
    odometry_lag_compensation: true
    encoder_missed_pulse_probability: 0.0
    odometry_roller_phase: true
