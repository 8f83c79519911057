"""omni_humanoid control: the pure-numpy core and the thin rclpy control nodes."""
