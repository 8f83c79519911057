"""omni_humanoid control: the thin rclpy control nodes over omni_humanoid_core."""
