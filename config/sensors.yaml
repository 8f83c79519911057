# Default sensor noise: the encoders and imu nodes' defaults, so `ros2 run
# omni_humanoid imu` alone already gives noisy sensors. Set `noise_free: true` for
# exact sensors (quantisation remains). All noise is drawn from numpy Generators
# seeded by `seed` (docs/plant.md).
# Written by `omni-humanoid params` from the nodes' declarations: edit the
# defaults there, not here (test_config_files.py checks this file is current).
encoders:
  ros__parameters:
    # Encoder pulses per wheel revolution, R (eq 18). Range [1, 10000000].
    pulses_per_rev: 2048
    # /encoders rate in sim time (Hz); at most the joint-state rate. Range [1, 10000].
    rate_hz: 250.0
    # Probability that a pulse is not counted. Range [0, 0.5].
    missed_pulse_probability: 0.001
    # Probability that a sample is not published. Range [0, 0.5].
    dropout_probability: 0.002
    # Seed of the noise generator. Range [0, 2147483647].
    seed: 0
    # True: no missed pulses and no dropouts (quantisation only).
    noise_free: false
imu:
  ros__parameters:
    # /imu rate in sim time (Hz); at most the ground-truth rate. Range [1, 10000].
    rate_hz: 250.0
    # Constant bias of the yaw-rate gyro (rad/s). Range [-1, 1].
    gyro_bias_rad_s: 0.005
    # Gyro white noise std, each axis (rad/s). Range [0, 10].
    gyro_noise_std_rad_s: 0.01
    # Accelerometer white noise std, each axis (m/s^2). Range [0, 100].
    accel_noise_std_m_s2: 0.05
    # Absolute-yaw white noise std (rad). Range [0, 3.14].
    yaw_noise_std_rad: 0.01
    # Gravity magnitude (m/s^2). Range [0, 100].
    gravity: 9.81
    # Seed of the noise generator. Range [0, 2147483647].
    seed: 0
    # True: no bias and no noise on any output.
    noise_free: false
