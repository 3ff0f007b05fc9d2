"""PyBullet UR10e, task board and belt, bridged to ROS topics like the UR ROS 2 driver."""
