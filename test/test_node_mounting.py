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

"""The installed node with a mounting: body outputs, imu/rpy of the body, ~/level, no gravity.

A level robot carries a board mounted nearly upside down and turned a
quarter; the samples are what that board reads (gravity through the true
mounting, MPU-6050-like noise), published in real time.
"""

import math
import random
import threading
import time

import pytest

from imu_dcm_fusion.core import mounting, quaternion_scalar
from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
import node_harness as harness

rclpy = pytest.importorskip('rclpy')

GRAVITY = STANDARD_GRAVITY_M_S2
TRUE_MOUNTING = (175.0, 3.0, 90.0)  # what ~/level must find (yaw as configured)


def rpy_deg(msg):
    o = msg.orientation
    return [math.degrees(a) for a in quaternion_scalar.euler_zyx((o.w, o.x, o.y, o.z))]


def test_body_outputs_and_level_through_the_node(start_node, peer):
    from geometry_msgs.msg import AccelWithCovarianceStamped
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import Imu
    from std_srvs.srv import Trigger
    node = start_node('source:=topic', 'body_frame_id:=base_link', 'mounting.roll_deg:=180.0',
                      'mounting.yaw_deg:=90.0', 'publish_linear_acceleration:=true',
                      'level_time_s:=1.0')
    body, linear = [], []
    peer.node.create_subscription(Imu, 'body/imu/data', body.append, 1000)
    peer.node.create_subscription(AccelWithCovarianceStamped, 'imu/linear_acceleration',
                                  linear.append, 1000)
    level = peer.node.create_client(Trigger, '/imu_dcm_fusion/level')
    peer.wait_connected()
    assert level.wait_for_service(timeout_sec=20.0)
    up_in_sensor = quaternion_scalar.rotate_back(mounting.Mounting(*TRUE_MOUNTING).r_bs,
                                                 0.0, 0.0, GRAVITY)
    rng = random.Random(1)
    stop = threading.Event()

    def stream():
        while not stop.is_set():
            peer.raw.publish(harness.imu_message(
                time.time_ns(), [rng.gauss(0.0, 0.001) for _ in range(3)],
                [a + rng.gauss(0.0, 0.04) for a in up_in_sensor]))
            stop.wait(0.005)

    feeder = threading.Thread(target=stream, daemon=True)
    feeder.start()
    try:
        harness.wait_for(lambda: len(body) >= 200 and len(linear) >= 200, 20.0,
                         'body/imu/data and imu/linear_acceleration')
        # Configured (180, 0, 90) against the true (175, 3, 90): the body reads tilted by
        # the difference (its axes swapped by the quarter turn).
        roll, pitch, _ = rpy_deg(body[-1])
        assert sorted([abs(roll), abs(pitch)]) == pytest.approx([3.0, 5.0], abs=0.5), (
            roll, pitch)
        assert body[-1].header.frame_id == 'base_link'
        assert peer.imu[-1].header.frame_id == 'imu_link'  # imu/data stays the sensor's
        assert peer.rpy[-1].header.frame_id == 'base_link'  # imu/rpy is the body's
        response = peer.trigger(level, timeout_s=20.0)
        assert response.success, response.message
        values = peer.call(peer.params.get_parameters(
            ['mounting.roll_deg', 'mounting.pitch_deg', 'mounting.yaw_deg'])).values
        learnt = [v.double_value for v in values]
        assert learnt == pytest.approx(list(TRUE_MOUNTING), abs=0.2), learnt
        since = len(body)
        harness.wait_for(lambda: len(body) >= since + 200, 20.0, 'body output after ~/level')
        for msg in body[-100:]:
            roll, pitch, _ = rpy_deg(msg)
            assert abs(roll) < 0.3 and abs(pitch) < 0.3, (roll, pitch)
        for msg in peer.rpy[-100:]:
            assert abs(msg.vector.x) < math.radians(0.3) and abs(msg.vector.y) < math.radians(0.3)
        # At rest, nothing but noise is left once gravity is removed.
        a = linear[-1].accel.accel.linear
        assert math.sqrt(a.x ** 2 + a.y ** 2 + a.z ** 2) < 0.5
        assert linear[-1].header.frame_id == 'imu_link'
        # A mounting set live takes effect at once.
        result = peer.call(peer.params.set_parameters([Parameter('mounting.yaw_deg',
                                                                 value=0.0)]))
        assert result.results[0].successful
    finally:
        stop.set()
        feeder.join()
    assert node.interrupt() == 0, node.log()
