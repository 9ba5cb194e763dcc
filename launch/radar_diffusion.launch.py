"""Launch radar_diffusion_node with the installed parameter file (full ROS 2 installs).

ros2 launch radar_diffusion_ros radar_diffusion.launch.py
ros2 launch radar_diffusion_ros radar_diffusion.launch.py params_file:=/path/to/my.yaml with_bridge:=true
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    share = get_package_share_directory("radar_diffusion_ros")
    params_file = LaunchConfiguration("params_file")
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "params_file",
                default_value=os.path.join(share, "config", "radar_diffusion.yaml"),
                description="radar_diffusion_node parameters",
            ),
            DeclareLaunchArgument("with_bridge", default_value="false", description="also start dca1000_bridge"),
            DeclareLaunchArgument(
                "bridge_params_file",
                default_value=os.path.join(share, "config", "dca1000_bridge.yaml"),
                description="dca1000_bridge parameters",
            ),
            Node(
                package="radar_diffusion_ros",
                executable="dca1000_bridge",
                name="dca1000_bridge",
                parameters=[LaunchConfiguration("bridge_params_file")],
                output="screen",
                condition=IfCondition(LaunchConfiguration("with_bridge")),
            ),
            Node(
                package="radar_diffusion_ros",
                executable="radar_diffusion_node",
                name="radar_diffusion_node",
                parameters=[params_file],
                output="screen",
            ),
        ]
    )
