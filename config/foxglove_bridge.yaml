# Parameters of foxglove_bridge, the live view (README "View it live"); it binds
# 127.0.0.1 unless `host` says otherwise (docs/security.md).
# Written by `omni-humanoid params` from the nodes' declarations: edit the
# defaults there, not here (test_config_files.py checks this file is current).
foxglove_bridge:
  ros__parameters:
    # Interface the websocket server binds (an IP address); foxglove-sdk has no
    # authentication, so anything but a loopback address exposes every topic, the TF and the
    # URDF to whoever reaches it (docs/security.md).
    host: 127.0.0.1
    # TCP port of the websocket server (0: any free port). Range [0, 65535].
    port: 8765
    # Take and forward every waiting message this often (s of wall time). Range [0.001, 1].
    poll_period_s: 0.02
    # Subscription history depth (best effort, keep last: the bridge may drop, the control
    # chain never waits for it) (messages). Range [1, 10000].
    queue_depth: 10
    # Send /tf_static and the newest /robot_description and /goal_path again this often, for
    # clients that connect late (s of wall time). Range [0.1, 60].
    latched_period_s: 1.0
