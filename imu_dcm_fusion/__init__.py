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

"""PI-corrected quaternion orientation filter for 6-axis IMUs (MPU6050), with a ROS 2 node.

Five wings, each importing only those beneath it (docs/architecture.md): :mod:`.core` (the
filter and its math), :mod:`.device` (the chips and their emulation), :mod:`.calibration`,
:mod:`.offline` (the tools on recordings) and :mod:`.ros` (the node, the only wing with rclpy).
"""
