# fusion_observer parameters (usable with --ros-args --params-file). Every value equals
# the node's declared default (test_config_files.py checks it).
fusion_observer:
  ros__parameters:
    kinematics_mode: physical
    fusion_mode: filter                    # filter (recursive) | variance (inverse-variance) | paper (eqs 26-27)
    initial_pose: [0.0, 0.0, 0.0]          # x m, y m, yaw rad
    yaw_encoder_std_rad: 0.05              # drifts with slip
    yaw_absolute_std_rad: 0.01
    yaw_gyro_std_rad: 0.05                 # variance/paper: drifts with the residual bias
    rate_encoder_std: 0.02
    rate_absolute_std: 0.5
    rate_gyro_std: 0.01
    position_std_m: 0.01
    velocity_std_m_s: 0.01
    stale_timeout_s: 0.2
    gyro_bias_time_constant_s: 1.0         # variance/paper: zero-velocity bias update; 0 = off
    yaw_process_std_rad_sqrt_s: 0.005      # filter mode: yaw process noise
    bias_process_std_rad_s_sqrt_s: 0.001   # filter mode: gyro-bias random walk
    encoder_rate_stride: 3                 # eq 19 on samples 12 ms apart
