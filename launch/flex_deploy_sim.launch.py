"""Launch sim_node with its parameter file, and optionally attitude_hold and RViz.

``ros2 launch flex_deploy_sim flex_deploy_sim.launch.py [scenario:=NAME] [hold:=true]
[rviz:=true]``: ``sim_node`` with ``config/sim_node.yaml`` (and ``scenario``, default the
default scenario); ``hold:=true`` adds ``attitude_hold`` (the PID controller of the hub, in
the loop through ``~/hub/wrench``; ``wrench_lockstep`` then waits for it); ``rviz:=true``
opens RViz 2 with ``rviz/flex_deploy_sim.rviz`` (rviz2 is not a dependency of the package:
install it to use this).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Return the launch description (module docstring)."""
    share = get_package_share_directory('flex_deploy_sim')
    params = os.path.join(share, 'config', 'sim_node.yaml')
    rviz_config = os.path.join(share, 'rviz', 'flex_deploy_sim.rviz')
    hold = LaunchConfiguration('hold')
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='case1_2bar_L1_iratio5',
                              description='scenario file or bundled name'),
        DeclareLaunchArgument('hold', default_value='false',
                              description='also start attitude_hold, in lockstep'),
        DeclareLaunchArgument('rviz', default_value='false', description='also start RViz 2'),
        Node(package='flex_deploy_sim', executable='sim_node', name='sim_node',
             output='screen',
             parameters=[params, {'scenario': LaunchConfiguration('scenario'),
                                  'wrench_lockstep': hold}]),
        Node(package='flex_deploy_sim', executable='attitude_hold', name='attitude_hold',
             output='screen', condition=IfCondition(hold),
             parameters=[{'use_sim_time': True}]),
        Node(package='rviz2', executable='rviz2', name='rviz2', output='screen',
             arguments=['-d', rviz_config], condition=IfCondition(LaunchConfiguration('rviz'))),
    ])
