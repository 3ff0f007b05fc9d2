"""ros2 launch sim_bridge experiment.launch.py [output_dir:=out/graph]: the experiment's node
graph on a full ROS 2 Jazzy install: the same executables with the same parameters as
`bringup` starts here (both from sim_bridge.experiment_config.graph_nodes)."""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from sim_bridge.experiment_config import graph_nodes, load_experiment_config


def graph_actions(context, *args, **kwargs):
    config = load_experiment_config(LaunchConfiguration('config').perform(context) or None)
    output_dir = Path(LaunchConfiguration('output_dir').perform(context))
    return [Node(package=spec.package, executable=spec.executable, name=spec.executable,
                 parameters=[spec.parameters], output='screen')
            for spec in graph_nodes(config, output_dir)]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('config', default_value='',
                              description='experiment YAML (empty: the installed one)'),
        DeclareLaunchArgument('output_dir', default_value='out/graph'),
        OpaqueFunction(function=graph_actions),
    ])
