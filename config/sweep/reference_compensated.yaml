# omni-humanoid sweep --params config/sweep/reference_compensated.yaml: the time-optimal
# reference (as reference.yaml) with the observer's two odometry compensations, off by
# default: the tread's lag (robot.yaml odometry_lag_s) and the encoders' missed pulses
# (sensors.yaml's missed_pulse_probability). docs/plant.md "Traction lag".
/**: {reference_trajectory: true}
fusion_observer: {odometry_lag_compensation: true, encoder_missed_pulse_probability: 0.001}
