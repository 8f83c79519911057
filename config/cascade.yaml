# Parameters of the control nodes. The `/**` block is read by position_loop,
# velocity_loop, acceleration_loop and pid_baseline (the goal parameters by
# position_loop and pid_baseline), so the cascade and the baseline run with the
# same rates, limits and goal rules.
# Written by `omni-humanoid params` from the nodes' declarations: edit the
# defaults there, not here (test_config_files.py checks this file is current).
/**:
  ros__parameters:
    # Base model: 'physical' (derived from the roller geometry) or 'paper' (eqs 9-10 as
    # printed).
    kinematics_mode: physical
    # Position loop (Prop. 5) rate in sim time. Range [1, 100].
    position_rate_hz: 10.0
    # Velocity loop (Prop. 6) rate in sim time. Range [2, 500].
    velocity_rate_hz: 50.0
    # Acceleration loop (Prop. 7) rate in sim time; at least 200 Hz. Range [1, 1000].
    acceleration_rate_hz: 250.0
    # Per-axis velocity limits (x m/s, y m/s, yaw rad/s).
    max_velocity: [0.4, 0.4, 1.0]
    # Per-axis acceleration limits (x m/s^2, y m/s^2, yaw rad/s^2).
    max_acceleration: [0.8, 0.8, 2.0]
    # How the limits apply: 'scale' shrinks the whole vector (its direction is kept), 'clip'
    # saturates each axis, 'none' applies no limit (Table 1 as printed).
    limit_mode: scale
    # Feedbacks 1 (position_loop) and 2 (velocity_loop): 'horizon' is (prediction -
    # observation) / horizon_s; 'printed' is Table 1's (3 x_t - 4 x_{t-1} + x_{t-2}) / dt of
    # the observations alone.
    feedback_form: horizon
    # Drive along a time-optimal, jerk-limited reference per segment (Ruckig), its velocity
    # and acceleration fed forward to the inner loops; false: the paper's goal error alone
    # (Table 1 as printed).
    reference_trajectory: false
    # Per-axis jerk limits of the reference (x m/s^3, y m/s^3, yaw rad/s^3).
    max_jerk: [8.0, 8.0, 20.0]
    # Share of max_velocity and max_acceleration the reference plans with, so that the loops
    # have headroom to close a tracking error. Range [0.1, 1].
    reference_fraction: 0.9
    # The reference's velocity and acceleration are fed forward this much ahead of its pose,
    # against the lag of the inner loops and the plant (about 30 ms measured on
    # four_points). Range [0, 0.2].
    reference_lead_s: 0.03
    # With reference_trajectory: pass every point of a /goal_path but the last without
    # stopping, at waypoint_speed_fraction of the speed the limits allow along the bisector
    # of the two segments, times cos(turn / 2); /goal_point goals stop.
    pass_waypoints: false
    # pass_waypoints: the share of the bisector's speed limit a waypoint is passed with.
    # Range [0, 1].
    waypoint_speed_fraction: 0.5
    # A tracking error beyond this re-plans the reference from the estimate. Range [0.005,
    # 1].
    replan_error_m: 0.05
    # An input older than this (sim time) is stale: outputs go to zero. Range [0.01, 5].
    stale_timeout_s: 0.2
    # Rate of /observer/odom and /observer/accel in sim time: the sensors' rate
    # (config/sensors.yaml). Range [1, 10000].
    observer_rate_hz: 250.0
    # Free-running: the longest wall time a due tick waits for its inputs before it runs
    # with the newest ones there are (lockstep waits without a limit). Range [0, 1].
    input_grace_s: 0.005
    # Each input follows the publisher its stream started with (by its sequence numbers) and
    # drops the messages of any other (foreign_publisher); after this many in a row of one
    # other publisher, none of the followed one between them, that one is followed (a
    # restarted node). Range [1, 100000].
    publisher_handover_messages: 25
    # The goal tolerance (m): a goal is announced reached when the estimate is within
    # reach_fraction of it (eq 46's floor), leaving the rest to the observer's error. Range
    # [0.0001, 1].
    goal_tolerance_m: 0.01
    # Relative term of eq 46: reached when |e| < reach_fraction tol + eps_rel |goal| (0:
    # off, the absolute floor alone). Range [0, 0.1].
    convergence_eps_rel: 0.0
    # Eq 46 with its absolute floor, reach_fraction x goal_tolerance_m (docs/equations.md,
    # Def. 4); false: eq 46 as printed, |e| / |goal| < convergence_eps_rel, which never
    # holds for a goal at the origin.
    convergence_floor: true
    # Announce a goal reached when the estimate is within this fraction of goal_tolerance_m,
    # leaving the rest of the tolerance to the observer's error. Range [0.05, 1].
    reach_fraction: 0.4
    # Hold the first observed yaw as the heading reference (else heading_ref_rad; omni-
    # humanoid run sets the scenario's initial yaw, which the first observed yaw misses by
    # the compass noise of one sample).
    hold_initial_heading: true
    # Accepted goal bounds in odom: [x_min, x_max, y_min, y_max] (m).
    workspace: [-10.0, 10.0, -10.0, 10.0]
    # A /goal_pose (a goal with a heading) is reached only once the estimated yaw is also
    # within this of its heading (rad; 0.035 is 2 deg). Range [0.001, 0.5].
    heading_tolerance_rad: 0.035
    # A /cmd_vel or /cmd_vel_stamped command holds this long (s of sim time); after it the
    # velocity reference ramps to rest at max_acceleration. Range [0.05, 5].
    cmd_vel_timeout_s: 0.5
    # A velocity command component beyond its max_velocity by up to this share is clamped to
    # the limit; beyond that the command is rejected. Range [0, 1].
    cmd_vel_margin: 0.1
position_loop:
  ros__parameters:
    # tau_position: feedback 1 asks to close the pose error over this time. Range [0.05,
    # 10].
    horizon_s: 0.8
    # tau_position with a reference (reference_trajectory): the error to the reference's
    # pose is closed over this time (the reference feeds its velocity forward, so the
    # feedback only closes the tracking error). Range [0.05, 10].
    reference_horizon_s: 0.15
    # Share of max_acceleration the approach profile brakes with (0: no approach profile,
    # the paper's). Range [0, 1].
    decel_fraction: 0.7
    # Close the error across the straight segment over this time (0: off, the paper's plain
    # goal error). Range [0, 10].
    cross_track_horizon_s: 0.3
velocity_loop:
  ros__parameters:
    # tau_velocity: feedback 2 asks to close the velocity error over this time. Range
    # [0.005, 5].
    horizon_s: 0.15
acceleration_loop:
  ros__parameters:
    # Relaxation of step 3's successive approximation (eq 44); 1 is literal. Low, because
    # the accelerometer feedback carries the rollers' vibration; the acceleration follows
    # its reference with a time constant of about 4 ms / gain. Range [0.001, 1].
    accel_gain: 0.1
    # u''_hat of step 3 (eq 44) for yaw, which the IMU does not measure (/observer/accel's
    # yaw is 0): 'command' takes the loop's own previous command, 'measured' the published 0
    # (Table 1 as printed: the integrator never closes).
    yaw_acceleration_feedback: command
    # Anti-wind-up: the integrated velocity command stays within max_acceleration x this of
    # the observed velocity, so a plant that does not follow (e.g. before its /wheel_cmd
    # subscription has matched) cannot wind it up into a lurch. 0.1 m/s with the default
    # limits; normal runs stay within 0.025 m/s and 0.05 rad/s of it. Range [0.01, 10].
    windup_horizon_s: 0.125
pid_baseline:
  ros__parameters:
    # PID tick rate in sim time (Hz). Range [5, 1000].
    rate_hz: 50.0
    # Proportional gain (1/s). Range [0.01, 50].
    kp: 1.2
    # Integral gain (1/s^2). Range [0, 50].
    ki: 0.1
    # Derivative gain on the measurement (dimensionless). Range [0, 10].
    kd: 0.05
    # Clamp of each axis' error integral (m s). Range [0, 10].
    integral_limit: 0.05
