"""omni_humanoid simulation: PyBullet plant, robot model and sensor nodes."""
