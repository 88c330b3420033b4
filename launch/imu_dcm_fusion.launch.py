# Copyright 2026 The imu_dcm_fusion authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Start imu_dcm_fusion_node with config/imu_dcm_fusion.yaml.

``ros2 launch imu_dcm_fusion imu_dcm_fusion.launch.py source:=topic namespace:=robot
name:=front_imu`` starts one node ``/robot/front_imu``: topics ``/robot/imu/data``,
services ``/robot/front_imu/calibrate``; the parameter file's ``/**`` section reaches it
under any name.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Return the node with the package's parameter file; ``source``, ``namespace``, ``name``."""
    params = os.path.join(get_package_share_directory('imu_dcm_fusion'), 'config',
                          'imu_dcm_fusion.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('source', default_value='sim',
                              description='sim, mpu6050 or topic'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node and its topics'),
        DeclareLaunchArgument('name', default_value='imu_dcm_fusion',
                              description='name of the node (its services are ~/...)'),
        Node(package='imu_dcm_fusion', executable='imu_dcm_fusion_node',
             name=LaunchConfiguration('name'), namespace=LaunchConfiguration('namespace'),
             output='screen',
             parameters=[params, {'source': LaunchConfiguration('source')}]),
    ])
