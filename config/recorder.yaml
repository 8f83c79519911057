# Parameters of the recorder (docs/recording.md); `output` is given per run.
# Written by `omni-humanoid params` from the nodes' declarations: edit the
# defaults there, not here (test_config_files.py checks this file is current).
recorder:
  ros__parameters:
    # Topics to record, each a name from the package's topic table (default: all).
    topics: [/clock, /sim/ground_truth, /sim/joint_states, /encoders, /imu, /observer/odom, /observer/accel, /cascade/wheel_rate_ref, /cascade/reference, /cascade/predicted_pose, /cascade/velocity_ref, /cascade/accel_ref, /cascade/accel_cmd, /wheel_cmd, /arm_target, /arm_cmd, /goal_point, /goal_path, /goal_pose, /cmd_vel, /cmd_vel_stamped, /goal_reached, /diagnostics, /odom, /robot_description, /joint_states]
    # MCAP chunk size in bytes before a chunk is closed. Range [4096, 67108864].
    chunk_size_bytes: 786432
    # Take every waiting message this often (s of wall time); the subscriptions' queues hold
    # what arrives in between. Range [0.001, 1].
    poll_period_s: 0.02
    # Close the open chunk and flush to the OS this often (s): the most a SIGKILL loses.
    # Range [0.05, 60].
    flush_period_s: 1.0
    # MCAP chunk compression: none, lz4 or zstd.
    compression: none
    # Subscription history depth of best-effort topics (messages). Range [1, 1000000].
    queue_depth: 1000
    # Split the bag (ros2 bag record --max-bag-size): a message starts a new storage file
    # once the current one holds this many bytes (closed chunks); 0: no splitting, else at
    # least 1024. Range [0, 1000000000000].
    max_bag_size: 0
    # Split the bag (ros2 bag record --max-bag-duration): a message logged more than this
    # many seconds after the current storage file's first starts a new file; 0: no splitting
    # by time. Range [0, 10000000].
    max_bag_duration: 0
    # Lockstep: hold each message until /clock is this far past its stamp (s of sim time),
    # then write in stamp order (docs/recording.md); a SIGKILL loses this much more. Range
    # [0.02, 60].
    lockstep_hold_s: 1.0
    # Write /tf and /tf_static (tf2_msgs/TFMessage) into the bag, built from each recorded
    # /observer/odom, /sim/ground_truth and /joint_states (each moving joint of the URDF) by
    # the frames modules (when one is recorded); /tf_static once, before the first message.
    tf: true
