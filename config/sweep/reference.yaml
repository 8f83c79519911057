# omni-humanoid sweep --params config/sweep/reference.yaml: the time-optimal reference
# (docs/equations.md "A time-optimal reference") for both controllers.
/**: {reference_trajectory: true}
