"""Shared robot and task description: UR10e URDF, task board, kinematics (no rclpy)."""
