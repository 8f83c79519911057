# Default sensor noise: the encoders and imu nodes' built-in defaults are exactly these
# values (test/test_sensors.py checks it), so `ros2 run omni_humanoid imu` alone already
# gives noisy sensors. Set `noise_free: true` for exact sensors (quantisation remains).
# All noise is drawn from numpy Generators seeded by `seed` (docs/plant.md).
encoders:
  ros__parameters:
    pulses_per_rev: 2048             # R of eq 18
    rate_hz: 250.0                   # /encoders rate (sim time); at most /sim/joint_states'
    missed_pulse_probability: 0.001  # each pulse lost with this probability
    dropout_probability: 0.002       # each /encoders sample lost with this probability
    seed: 0
    noise_free: false
imu:
  ros__parameters:
    rate_hz: 250.0                   # /imu rate (sim time); at most /sim/ground_truth's
    gyro_bias_rad_s: 0.005           # constant yaw-rate bias
    gyro_noise_std_rad_s: 0.01       # white, each axis
    accel_noise_std_m_s2: 0.05       # white, each axis
    yaw_noise_std_rad: 0.01          # absolute yaw ("inclinometer", compass-like)
    gravity: 9.81
    seed: 0
    noise_free: false
