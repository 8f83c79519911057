# The paper's Fig. 10 kind of route: four straight segments of different slopes.
name: four_points
initial_pose: {x: 0.0, y: 0.0, yaw: 0.0}
goals: [[1.0, 0.5], [2.0, 2.0], [0.5, 3.0], [-1.0, 1.0]]   # metres, in odom
tolerance: 0.01                # m: a goal counts as reached within this distance
timeout: 120.0                 # s of sim time for the whole route
controller: cascade            # cascade | pid
seed: 0                        # seeds every noise source
sensor_noise: default          # default (config/sensors.yaml) | none
params: {}                     # optional overrides: {node_name: {param: value}}
