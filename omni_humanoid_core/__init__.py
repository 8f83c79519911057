"""The pure-numpy core: kinematics, numerics, observers, control laws (no rclpy/pybullet)."""
