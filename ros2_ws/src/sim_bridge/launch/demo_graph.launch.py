"""ros2 launch sim_bridge demo_graph.launch.py: the simulated UR10e with controller, planner
and recorder (for a full ROS 2 Jazzy install; here sim_bridge's `demo` starts the same set)."""

from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    return LaunchDescription([
        Node(package='sim_bridge', executable='sim', name='sim', output='screen'),
        Node(package='hybrid_controller', executable='hybrid_controller',
             name='hybrid_controller', output='screen'),
        Node(package='belt_planner', executable='planner', name='planner', output='screen'),
        Node(package='demo_recorder', executable='recorder', name='recorder', output='screen',
             parameters=[{'output_dir': 'demos'}]),
    ])
