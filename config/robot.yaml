# omni_humanoid robot description: the single source of truth for every dimension.
# The PyBullet model (plant), the kinematics core, the observer and every controller
# read this file. Units are in the key names. Angles in degrees here, radians in code.
base:
  # Mecanum wheels in the paper's radial layout (Fig. 4): wheel k sits at angle
  # alpha_k about the base centre, counter-clockwise from +x (REP-103), at distance L.
  wheel_names: [wheel_fl, wheel_rl, wheel_rr, wheel_fr]
  wheel_angles_deg: [45.0, 135.0, 225.0, 315.0]
  wheel_center_distance_m: 0.25      # L
  wheel_radius_m: 0.05               # r: hub axis to the outer envelope of the rollers
  wheel_width_m: 0.045
  wheel_mass_kg: 0.5                 # hub only; rollers below
  # Passive rollers on free joints. The roller axis at the ground contact makes this
  # angle with the wheel axle; it is also the angle between the wheel's rolling
  # direction and its drive direction beta_k, so the effective radius is r*sin(angle).
  roller_angle_deg: 45.0
  rollers_per_wheel: 10
  roller_mass_kg: 0.04
  # Roller collision shape (plant): one sphere per roller, centred on the roller axis.
  # Large overlapping spheres keep the envelope round (see docs/plant.md).
  roller_radius_m: 0.045
  roller_friction: 1.0               # Coulomb coefficient of the roller tread
  roller_joint_damping_nms: 0.0      # passive roller bearings: free
  # Compliant rubber tread: lets all four wheels share the load on a rigid chassis
  # without a suspension (static sag about 0.3 mm).
  roller_contact_stiffness_n_m: 2.0e5
  roller_contact_damping_n_s_m: 2000.0
  chassis_size_m: [0.46, 0.24, 0.08]  # x (length), y (width), z (height)
  chassis_mass_kg: 12.0
  chassis_bottom_height_m: 0.07      # above the floor
  max_wheel_speed_rad_s: 30.0        # motor limit, applied by the plant
  max_wheel_torque_nm: 4.0           # motor torque limit, applied by the plant
  # Odometry calibration (x, y, yaw): the plant's realised body motion over the geometric
  # model's, measured by `python -m omni_humanoid_sim.calibrate`; test_calibration.py
  # re-measures it. The lateral gain is lowest: rollers off the bottom tilt their axes.
  body_axis_gains: [0.9974, 0.9771, 0.9890]
  # Direction table of the observer's odometry (odometry_correction.OdometryCorrection): for
  # travel in a body direction (deg, counter-clockwise from +x), the realised over the gain-
  # corrected translation as a scale and a rotation (deg), interpolated in between.
  # Measured by the same command, with the heading held; rows [direction, scale, rotation].
  # -x goes 0.3 % further than +x, and the diagonals turn by 0.1-0.2 deg.
  odometry_direction_table_deg:
    - [  0.0, 1.00011, +0.0013]
    - [ 15.0, 1.00034, +0.0009]
    - [ 30.0, 0.99984, +0.0281]
    - [ 45.0, 0.99999, +0.2055]
    - [ 60.0, 1.00021, +0.0805]
    - [ 75.0, 1.00053, +0.0921]
    - [ 90.0, 1.00005, +0.1030]
    - [105.0, 1.00110, +0.0590]
    - [120.0, 1.00157, +0.0522]
    - [135.0, 1.00187, -0.1057]
    - [150.0, 1.00214, +0.0426]
    - [165.0, 1.00291, +0.0353]
    - [180.0, 1.00292, -0.0024]
    - [195.0, 1.00290, -0.0360]
    - [210.0, 1.00210, -0.0445]
    - [225.0, 1.00186, +0.1156]
    - [240.0, 1.00156, -0.0543]
    - [255.0, 1.00109, -0.0589]
    - [270.0, 1.00004, -0.1021]
    - [285.0, 1.00044, -0.0920]
    - [300.0, 1.00018, -0.0786]
    - [315.0, 1.00003, -0.2035]
    - [330.0, 0.99981, -0.0259]
    - [345.0, 1.00034, +0.0014]
  # The same table for the odometry of roller_phase.RollerPhaseForward, which follows the
  # roller each wheel stands on (fusion_observer's odometry_roller_phase), fitted on the same
  # moves by the same command. It differs from the table above on the diagonals, where two
  # wheels turn slowly and the constant map misreads their rollers' tilt.
  odometry_roller_phase_direction_table_deg:
    - [  0.0, 1.00012, +0.0013]
    - [ 15.0, 1.00037, +0.0013]
    - [ 30.0, 0.99992, +0.0304]
    - [ 45.0, 1.00009, +0.1252]
    - [ 60.0, 1.00033, +0.0860]
    - [ 75.0, 1.00060, +0.0930]
    - [ 90.0, 1.00011, +0.1035]
    - [105.0, 1.00119, +0.0582]
    - [120.0, 1.00168, +0.0458]
    - [135.0, 1.00197, +0.0030]
    - [150.0, 1.00221, +0.0408]
    - [165.0, 1.00294, +0.0348]
    - [180.0, 1.00293, -0.0023]
    - [195.0, 1.00292, -0.0357]
    - [210.0, 1.00217, -0.0427]
    - [225.0, 1.00195, +0.0077]
    - [240.0, 1.00167, -0.0478]
    - [255.0, 1.00117, -0.0580]
    - [270.0, 1.00010, -0.1025]
    - [285.0, 1.00052, -0.0926]
    - [300.0, 1.00029, -0.0842]
    - [315.0, 1.00013, -0.1227]
    - [330.0, 0.99989, -0.0281]
    - [345.0, 1.00037, +0.0009]
  # The body trails the position its wheels report by this much motion (s): the compliant
  # tread shears under the traction (3.6 mm at 0.4 m/s), and gives it back when the base
  # stops, so the rest-to-rest gains and table above cannot see it. Fitted over moves in
  # 8 directions by the same calibration; the observer subtracts it times its velocity.
  odometry_lag_s: 0.0090
trunk:
  height_m: 0.45
  radius_m: 0.09
  mass_kg: 6.0
  yaw_joint: trunk_yaw               # the trunk's yaw joint (held at 0 by the plant)
  shoulder_height_m: 0.40            # shoulder axes above the trunk base
  shoulder_offset_y_m: 0.14          # left arm at +y, right arm at -y
  max_yaw_torque_nm: 50.0            # servo holding the trunk yaw at 0 (plant)
arms:
  names: [left_arm, right_arm]
  # Planar 3-joint arm in pitch (eqs 1-2): shoulder theta0, elbow theta1, wrist theta2.
  joint_suffixes: [shoulder, elbow, wrist]
  link_lengths_m: [0.25, 0.22, 0.10]   # l1, l2, l3
  link_masses_kg: [0.6, 0.45, 0.2]
  link_radius_m: 0.025
  # Gear trains of Def. 1 (eqs 3-5): theta0 = phi0, theta1 = (n6/n8) phi6,
  # theta2 = (n1/n5) phi1. Teeth counts.
  gear_teeth: {n1: 20, n5: 40, n6: 24, n8: 32}
  joint_limits_rad: [[-3.1, 3.1], [-2.6, 2.6], [-2.0, 2.0]]
  max_joint_torque_nm: 20.0
  max_joint_speed_rad_s: 2.0         # arm position servos (plant)
