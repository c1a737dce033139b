"""Start the planner, the accelerometer and the monitor, and optionally the recorder, with the package's
config files.

    ros2 launch flexmove_ros flexmove.launch.py                         # the simulated robot and sensor
    ros2 launch flexmove_ros flexmove.launch.py use_sim_rig:=false      # an FA101 on UDP (config/accelerometer.yaml)
    ros2 launch flexmove_ros flexmove.launch.py record:=true bag:=session/bag

Each node reads config/orthoglide.yaml (the robot's geometry and limits) and its own file
(config/<node>.yaml); arguments on the command line of ``ros2 launch`` override neither: edit a copy of
the files and pass it with ``config_dir:=<its folder>``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node

PACKAGE = "flexmove_ros"
NODES = ("planner", "accelerometer", "monitor")


def generate_launch_description():
    share_config = os.path.join(get_package_share_directory(PACKAGE), "config")
    config_dir = LaunchConfiguration("config_dir")
    use_sim_rig = LaunchConfiguration("use_sim_rig")

    def files(node):
        return [
            PathJoinSubstitution([config_dir, "orthoglide.yaml"]),
            PathJoinSubstitution([config_dir, f"{node}.yaml"]),
        ]

    # the accelerometer's source: the simulated rig (robot and beam) or the sensor on UDP
    source = {"source": PythonExpression(["'simulated' if '", use_sim_rig, "'.lower() == 'true' else 'udp'"])}
    nodes = [
        Node(package=PACKAGE, executable="planner", name="planner", output="screen", parameters=files("planner")),
        Node(
            package=PACKAGE,
            executable="accelerometer",
            name="accelerometer",
            output="screen",
            parameters=[*files("accelerometer"), source],
        ),
        Node(package=PACKAGE, executable="monitor", name="monitor", output="screen", parameters=files("monitor")),
        Node(
            package=PACKAGE,
            executable="recorder",
            name="recorder",
            output="screen",
            parameters=[{"out": LaunchConfiguration("bag")}],
            condition=IfCondition(LaunchConfiguration("record")),
        ),
    ]
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "use_sim_rig",
                default_value="true",
                description="true: the accelerometer node simulates the robot and the beam (no hardware); "
                "false: it reads the FA101 on UDP",
            ),
            DeclareLaunchArgument("record", default_value="false", description="also start the recorder"),
            DeclareLaunchArgument(
                "bag", default_value="", description="the recorder's bag folder; '' = flexmove_session/<time>/bag"
            ),
            DeclareLaunchArgument(
                "config_dir", default_value=share_config, description="the folder of the nodes' parameter files"
            ),
            *nodes,
        ]
    )
