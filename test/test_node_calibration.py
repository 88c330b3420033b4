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

"""The node with a calibration file: every sample goes through the sensor model first."""

import math

import pytest

import node_harness as harness

rclpy = pytest.importorskip('rclpy')

GRAVITY = 9.80665
BIAS_Y_M_S2 = 0.6  # 61 mg: a roll of 3.5 deg on a board lying flat


def flat_with_bias(t0_ns, count=300, rate_hz=100):
    """A board at rest, flat, whose accelerometer reads BIAS_Y_M_S2 too much on y."""
    period_ns = 10 ** 9 // rate_hz
    return [harness.imu_message(t0_ns + k * period_ns, (0.01, -0.02, 0.005),
                                (0.0, BIAS_Y_M_S2, GRAVITY)) for k in range(count)]


def roll_deg(start_node, peer, *params_files):
    # No offset learnt by the filter: the published rate shows the calibration alone.
    node = start_node('source:=topic', 'calibration_time:=0.0', 'rest_detection:=false',
                      params_files=params_files)
    peer.wait_connected()
    peer.prime(0)
    assert peer.trigger(peer.reset).success
    out = harness.send_paced(peer, flat_with_bias(10 ** 9))
    roll = math.degrees(peer.rpy[-1].vector.x)
    accel_y = out[-1].linear_acceleration.y
    gyro_x = out[-1].angular_velocity.x
    assert node.interrupt() == 0
    return roll, accel_y, gyro_x


def test_calibration_file_removes_the_accelerometer_bias(start_node, peer, tmp_path):
    calib = tmp_path / 'calib.yaml'
    calib.write_text('/**:\n  ros__parameters:\n    calibration:\n'
                     f'      accel_bias_m_s2: [0.0, {BIAS_Y_M_S2}, 0.0]\n'
                     '      gyro_offset_rad_s: [0.01, -0.02, 0.005]\n')
    raw_roll, raw_accel_y, raw_gyro_x = roll_deg(start_node, peer)
    roll, accel_y, gyro_x = roll_deg(start_node, peer, calib)
    expected = math.degrees(math.atan2(BIAS_Y_M_S2, GRAVITY))
    # Uncalibrated, the bias tilts it and the gyro offset adds a lag on top.
    assert raw_roll > expected - 0.05
    assert abs(roll) < 0.01
    assert raw_accel_y == pytest.approx(BIAS_Y_M_S2, abs=1e-12)
    assert accel_y == pytest.approx(0.0, abs=1e-12)
    assert (raw_gyro_x, gyro_x) == pytest.approx((0.01, 0.0), abs=1e-12)


def test_bad_calibration_file_exits_with_one_clear_error(start_node, tmp_path):
    from imu_dcm_fusion.node import EXIT_BAD_PARAMETERS
    calib = tmp_path / 'calib.yaml'
    calib.write_text('/**:\n  ros__parameters:\n    calibration:\n'
                     '      gyro_scale: [1.0, 9.0, 1.0]\n')
    node = start_node('source:=topic', params_files=[calib])
    assert node.wait(timeout_s=20.0) == EXIT_BAD_PARAMETERS
    assert 'gyro_scale must be within 0.5 and 2' in node.log(), node.log()
