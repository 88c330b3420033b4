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

"""Print the node's orientation and filter state once a second (the demo's console view).

Subscribes to ``imu/rpy`` and ``/diagnostics`` for ``--seconds`` and prints
roll, pitch and yaw in degrees with the calibration state and the gyro
offset the filter removes (deg/s); exits 1 if no orientation arrived.
"""

import argparse
import math
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import qos_profile_sensor_data


def offset_deg_s(text):
    """Turn the diagnostics' ``[x, y, z]`` offset in rad/s into deg/s text ('?' if absent)."""
    if not text:
        return '?'
    values = [math.degrees(float(v)) for v in text.strip(' []').split(',')]
    return ', '.join(f'{v:6.3f}' for v in values)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('watch_orientation')
    latest = {}
    node.create_subscription(Vector3Stamped, 'imu/rpy',
                             lambda msg: latest.update(rpy=msg.vector), qos_profile_sensor_data)
    node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda msg: latest.update({kv.key: kv.value for s in msg.status for kv in s.values}), 10)
    start = time.monotonic()
    next_print = start + 1.0
    print(f'{"t s":>5} {"roll":>8} {"pitch":>8} {"yaw":>8}  calibration  gyro offset deg/s')
    while time.monotonic() - start < args.seconds:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() >= next_print and 'rpy' in latest:
            v = latest['rpy']
            print(f'{time.monotonic() - start:5.1f} {math.degrees(v.x):8.2f} '
                  f'{math.degrees(v.y):8.2f} {math.degrees(v.z):8.2f}  '
                  f'{latest.get("calibration", "?"):<11}  '
                  f'{offset_deg_s(latest.get("gyro offset (rad/s)"))}', flush=True)
            next_print += 1.0
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if 'rpy' in latest else 1


if __name__ == '__main__':
    sys.exit(main())
