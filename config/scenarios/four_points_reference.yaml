# four_points with the time-optimal reference (docs/equations.md "A time-optimal reference")
# for either controller: the same route, goals and seed.
name: four_points_reference
initial_pose: {x: 0.0, y: 0.0, yaw: 0.0}
goals: [[1.0, 0.5], [2.0, 2.0], [0.5, 3.0], [-1.0, 1.0]]   # metres, in odom
tolerance: 0.01                # m: a goal counts as reached within this distance
timeout: 120.0                 # s of sim time for the whole route
controller: cascade            # cascade | pid
seed: 0                        # seeds every noise source
sensor_noise: default          # default (config/sensors.yaml) | none
params: {"/**": {reference_trajectory: true}}
