# Ablation 00: Table 1 as printed: the paper's K in the loops and the observer, equal-weight fusion, printed feedbacks 1-2, lambda 1, no limits, eq 46 relative only.
# docs/ablation.md. Run: .venv/bin/omni-humanoid run config/ablation/00_literal.yaml --lockstep --rtf 0
name: ablation_00_literal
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
    kinematics_mode: paper
    feedback_form: printed
    horizon_s: 0.1
    limit_mode: none
    decel_fraction: 0.0
    cross_track_horizon_s: 0.0
    convergence_floor: false
    convergence_eps_rel: 0.005
    reach_fraction: 0.5
  velocity_loop:
    kinematics_mode: paper
    feedback_form: printed
    horizon_s: 0.02
    limit_mode: none
  acceleration_loop:
    kinematics_mode: paper
    limit_mode: none
    accel_gain: 1.0
    yaw_acceleration_feedback: measured
  fusion_observer:
    kinematics_mode: paper
    fusion_mode: paper
    gyro_bias_time_constant_s: 0.0
    encoder_rate_stride: 1
    odometry_lag_compensation: false
    encoder_missed_pulse_probability: 0.0
    odometry_roller_phase: false
