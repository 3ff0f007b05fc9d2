"""ros2 launch belt_bringup cell.launch.py [params_file:=...] [output_dir:=out/graph]: the
simulated cell's node graph on a full ROS 2 Jazzy install: the same executables with the same
parameter files as `bringup` starts here (both from belt_bringup.cell_graph.cell_nodes)."""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from belt_bringup.cell_graph import cell_nodes


def graph_actions(context, *args, **kwargs):
    params_file = LaunchConfiguration('params_file').perform(context)
    output_dir = Path(LaunchConfiguration('output_dir').perform(context))
    return [Node(package=spec.package, executable=spec.executable, name=spec.executable,
                 parameters=[*map(str, spec.parameter_files), spec.parameters],
                 output='screen')
            for spec in cell_nodes(output_dir, Path(params_file) if params_file else None)]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value='',
                              description="the cell's parameter file (empty: the installed "
                                          'cell.yaml)'),
        DeclareLaunchArgument('output_dir', default_value='out/graph'),
        OpaqueFunction(function=graph_actions),
    ])
