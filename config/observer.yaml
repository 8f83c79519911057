# Parameters of fusion_observer.
# Written by `omni-humanoid params` from the nodes' declarations: edit the
# defaults there, not here (test_config_files.py checks this file is current).
fusion_observer:
  ros__parameters:
    # Base model: 'physical' (with robot.yaml's calibrated axis gains and odometry direction
    # table) or 'paper' (eqs 9-10 as printed, uncalibrated).
    kinematics_mode: physical
    # 'filter' (default): eq 26 made recursive, a Kalman filter of yaw and gyro bias on the
    # gyro and the absolute yaw; 'variance': inverse-variance weights; 'paper': equal
    # weights (eqs 26-27 as printed).
    fusion_mode: filter
    # Start pose in odom: [x m, y m, yaw rad].
    initial_pose: [0.0, 0.0, 0.0]
    # Encoder yaw std (rad): it drifts with roller slip, so over a run it is worth less than
    # the compass. Range [1e-06, 10].
    yaw_encoder_std_rad: 0.05
    # Absolute-yaw (compass) std (rad). Range [1e-06, 10].
    yaw_absolute_std_rad: 0.01
    # Integrated-gyro yaw std (rad): it drifts with the bias left after the zero-velocity
    # update. Range [1e-06, 10].
    yaw_gyro_std_rad: 0.05
    # Encoder yaw-rate std (rad/s). Range [1e-06, 10].
    rate_encoder_std: 0.02
    # Std of the absolute yaw's derivative (rad/s). Range [1e-06, 100].
    rate_absolute_std: 0.5
    # Gyro rate std (rad/s). Range [1e-06, 10].
    rate_gyro_std: 0.01
    # Reported x/y std (m); position variance is not modelled. Range [1e-06, 10].
    position_std_m: 0.01
    # Reported vx/vy std (m/s). Range [1e-06, 10].
    velocity_std_m_s: 0.01
    # A sensor silent this long (sim time) is stale; without fresh encoders no odometry is
    # published, so the loops stop the robot (12 samples at 250 Hz: a single dropout is not
    # a fault). Range [0.01, 5].
    stale_timeout_s: 0.05
    # Zero-velocity update of the gyro bias while the encoders show the base at rest (time
    # constant, s), in fusion modes variance and paper (filter estimates the bias itself); 0
    # integrates the raw gyro as the paper does. Range [0, 100].
    gyro_bias_time_constant_s: 1.0
    # fusion_mode 'filter': the yaw's process noise (gyro noise, rad/sqrt(s)); smaller
    # trusts the gyro longer. Range [1e-05, 1].
    yaw_process_std_rad_sqrt_s: 0.005
    # fusion_mode 'filter': random walk of the gyro bias (rad/s/sqrt(s)). Range [1e-06, 1].
    bias_process_std_rad_s_sqrt_s: 0.001
    # Free-running: the longest wall time a sample waits for the other sensor (lockstep
    # waits without a limit). Range [0, 1].
    input_grace_s: 0.005
    # An encoder sample implying a wheel speed above this times the motor limit (robot.yaml
    # max_wheel_speed_rad_s) is rejected; samples continuing from such a jump are a counter
    # reset and re-baseline the odometry. Range [1, 100].
    encoder_rate_margin: 1.5
    # A sensor sample stamped more than this after the newest one taken is held (stamp_jump)
    # and taken only when the next sample continues from it: one stamp far in the future is
    # never used (docs/faults.md, stray and foreign samples). Range [0.01, 60].
    stream_max_gap_s: 0.25
    # Each sensor topic follows the publisher its stream started with (by its sequence
    # numbers) and drops the samples of any other (foreign_publisher); after this many
    # samples in a row of one other publisher, none of the followed one between them, that
    # one is followed (a restarted driver). Range [1, 100000].
    publisher_handover_samples: 25
    # Samples between the three points of eq 19 for the published velocity (1 = consecutive;
    # 3 = 12 ms at 250 Hz, three times less quantisation noise). Range [1, 50].
    encoder_rate_stride: 3
    # Report the odometry's position less robot.yaml's odometry_lag_s times the velocity:
    # the body trails its wheels by about 9 ms of motion (the tread's shear; docs/plant.md
    # "Traction lag"). Physical kinematics only.
    odometry_lag_compensation: true
    # Take the odometry's translation from the roller each wheel stands on
    # (roller_phase.RollerPhaseForward) and correct it by robot.yaml's
    # odometry_roller_phase_direction_table_deg: on a diagonal the two slow wheels' rollers
    # make the lateral error swing by 8-9 mm, which this follows (docs/equations.md, "the
    # long tracks"). false: the constant map and odometry_direction_table_deg. Physical
    # kinematics only.
    odometry_roller_phase: true
    # The encoders' missed_pulse_probability (config/sensors.yaml: 0.001), compensated: the
    # wheel angles are divided by 1 - p, the share of the motion the encoders count on
    # average. Set it with the encoders' (0: none; omni-humanoid run sets 0 when the
    # scenario's sensor_noise is none). Range [0, 0.5].
    encoder_missed_pulse_probability: 0.001
