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

"""Start two imu_dcm_fusion nodes, one per segment, and the joint_angles node between them.

``ros2 launch imu_dcm_fusion joint_angles.launch.py`` runs the emulated hinge (``source:=sim``):
two emulated MPU-6050s, each with its own clock error, gyro offset and mounting
(config/joint_angles.yaml), on one simulated hinge.  ``source:=mpu6050 bus:=1`` reads two
real chips on one I2C bus, AD0 low (0x68) on the proximal segment and AD0 high (0x69) on the
distal one.  Nodes: ``/proximal/imu_dcm_fusion``, ``/distal/imu_dcm_fusion`` (topics
``/proximal/imu/data``, ``/distal/imu/data``) and ``/joint_angles`` (``/joint_states``,
``/joint/orientation``, services ``/joint_angles/estimate_axis`` and
``/joint_angles/set_reference``).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

# The chip on each segment: its namespace, its I2C address (AD0 low, high), its emulated motion.
SEGMENTS = (('proximal', 0x68, 'hinge_proximal'), ('distal', 0x69, 'hinge_distal'))


def generate_launch_description():
    """Return both IMU nodes and the joint node; arguments ``source``, ``bus``, ``joint_name``."""
    config = os.path.join(get_package_share_directory('imu_dcm_fusion'), 'config')
    imu_params = os.path.join(config, 'imu_dcm_fusion.yaml')
    joint_params = os.path.join(config, 'joint_angles.yaml')
    imu_nodes = [
        Node(package='imu_dcm_fusion', executable='imu_dcm_fusion_node', name='imu_dcm_fusion',
             namespace=namespace, output='screen',
             parameters=[imu_params, joint_params, {
                 'source': LaunchConfiguration('source'),
                 'mpu6050.bus': LaunchConfiguration('bus'),
                 'mpu6050.address': address, 'sim.motion': motion,
                 'frame_id': f'{namespace}_imu_link'}])
        for namespace, address, motion in SEGMENTS]
    return LaunchDescription([
        DeclareLaunchArgument('source', default_value='sim',
                              description='sim (the emulated hinge) or mpu6050 (two chips on '
                              'one bus, 0x68 proximal and 0x69 distal)'),
        DeclareLaunchArgument('bus', default_value='1', description='I2C bus of both chips'),
        DeclareLaunchArgument('joint_name', default_value='joint',
                              description='name of the joint in joint_states'),
        *imu_nodes,
        Node(package='imu_dcm_fusion', executable='joint_angles_node', name='joint_angles',
             output='screen',
             parameters=[joint_params, {'joint_name': LaunchConfiguration('joint_name')}]),
    ])
