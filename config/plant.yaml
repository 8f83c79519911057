# Parameters of the plant (PyBullet physics; docs/plant.md).
# Written by `omni-humanoid params` from the nodes' declarations: edit the
# defaults there, not here (test_config_files.py checks this file is current).
plant:
  ros__parameters:
    # Fixed physics step (s); 1/500 keeps 4x real time (docs/plant.md). Range [0.0001,
    # 0.01].
    time_step: 0.002
    # Constraint-solver iterations per step (docs/plant.md). Range [1, 200].
    solver_iterations: 30
    # Real-time factor to pace sim time at; 0 = as fast as possible. Range [0, 100].
    rtf: 1.0
    # /clock rate in sim time (Hz): the slower loops and the PID wake on it. Range [1,
    # 10000].
    clock_rate_hz: 50.0
    # /sim/joint_states rate in sim time (Hz). Range [1, 10000].
    joint_state_rate_hz: 250.0
    # /joint_states rate in sim time (Hz): every joint of the URDF, the 40 rollers included,
    # for a display. Range [1, 10000].
    display_rate_hz: 10.0
    # /sim/ground_truth rate in sim time (Hz). Range [1, 10000].
    ground_truth_rate_hz: 250.0
    # Sim time (s) without a valid /wheel_cmd before the wheels stop; also the accepted
    # stamp window around sim time. Range [0.01, 10].
    command_timeout: 0.2
    # /wheel_cmd follows the publisher that sent the first command (by its sequence numbers)
    # and rejects the commands of any other (foreign_publisher); after this many in a row of
    # one other publisher, none of the followed one between them, that one is followed (a
    # restarted controller). Range [1, 100000].
    publisher_handover_commands: 25
    # Start pose in odom: [x m, y m, yaw rad].
    initial_pose: [0.0, 0.0, 0.0]
    # Floor friction coefficient. Range [0.01, 10].
    ground_friction: 1.0
    # Gravity magnitude (m/s^2). Range [0, 100].
    gravity: 9.81
    # Wall time between /diagnostics (s). Range [0.1, 60].
    diagnostics_period: 1.0
    # Lockstep: the rate of the /wheel_cmd producer (the acceleration loop, or the PID's
    # rate_hz); the plant waits for its command at each of its ticks. Range [1, 10000].
    lockstep_command_rate_hz: 250.0
    # Lockstep: wall time to wait for a tick's /wheel_cmd (or for the recorder) before the
    # plant reports it and ends the run (exit code 1). Range [0.1, 3600].
    lockstep_timeout_s: 5.0
    # Lockstep with lockstep_wait_for_recorder: how far (s of sim time) the plant may step
    # past the recorder's progress; at most (history depth 100 - 1) / the fastest stream's
    # rate (0.396 s at 250 Hz). Range [0.01, 0.396].
    lockstep_recorder_window_s: 0.2
