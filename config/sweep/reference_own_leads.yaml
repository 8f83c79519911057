# omni-humanoid sweep --params config/sweep/reference_own_leads.yaml: the time-optimal
# reference (as reference.yaml) with each controller's feed-forward lead at the value with
# which it tracked the reference most closely against its estimate on four_points (README
# "Which controller tracks the reference"): the shipped 30 ms for the cascade, 20 ms for
# the PID (the shipped 30 ms was chosen on the cascade's lag, and the PID shares it).
/**: {reference_trajectory: true}
pid_baseline: {reference_lead_s: 0.02}
