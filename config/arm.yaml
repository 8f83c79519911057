# Parameters of arm_controller.
# Written by `omni-humanoid params` from the nodes' declarations: edit the
# defaults there, not here (test_config_files.py checks this file is current).
arm_controller:
  ros__parameters:
    # Command rate of /arm_cmd (sim time). Range [1, 500].
    rate_hz: 50.0
    # Prop. 1 step fraction per iteration, in (0, 1]. Range [0.01, 1].
    gain: 0.5
    # Damped least-squares lambda (m). Range [1e-05, 1].
    damping_m: 0.01
    # Largest accepted |point.y|: the arm moves in its x-z plane only. Range [0, 0.1].
    plane_tolerance_m: 0.001
    # An arm has arrived when every joint is this close to its goal. Range [1e-05, 0.5].
    arrived_rad: 0.002
