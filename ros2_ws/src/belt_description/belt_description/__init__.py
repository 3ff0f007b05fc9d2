"""The robot and task description: UR10e URDF, robot configuration, task board (no rclpy)."""
