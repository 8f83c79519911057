# omni-humanoid sweep --params config/sweep/reference_roller_phase.yaml: the time-optimal
# reference (as reference.yaml) with the observer's odometry taken from the roller each
# wheel stands on (fusion_observer odometry_roller_phase, off by default; docs/equations.md,
# "the long tracks").
/**: {reference_trajectory: true}
fusion_observer: {odometry_roller_phase: true}
