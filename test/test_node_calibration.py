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
    """Return a board at rest, flat, whose accelerometer reads BIAS_Y_M_S2 too much on y."""
    period_ns = 10 ** 9 // rate_hz
    return [harness.imu_message(t0_ns + k * period_ns, (0.01, -0.02, 0.005),
                                (0.0, BIAS_Y_M_S2, GRAVITY)) for k in range(count)]


def roll_deg(start_node, peer, *params_files):
    # No offset learnt by the filter (no start window, rest or in-motion estimate): the
    # published rate shows the calibration alone.
    node = start_node('source:=topic', 'calibration_time:=0.0', 'rest_detection:=false',
                      'offset_in_motion:=false', params_files=params_files)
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
    from imu_dcm_fusion.ros.node import EXIT_BAD_PARAMETERS
    calib = tmp_path / 'calib.yaml'
    calib.write_text('/**:\n  ros__parameters:\n    calibration:\n'
                     '      gyro_scale: [1.0, 9.0, 1.0]\n')
    node = start_node('source:=topic', params_files=[calib])
    assert node.wait(timeout_s=20.0) == EXIT_BAD_PARAMETERS
    assert 'gyro_scale must be within 0.5 and 2' in node.log(), node.log()


OFFSET_RAD_S = (0.02, -0.01, 0.03)


def at_rest(t0_ns, seconds, rate_hz=100):
    period_ns = 10 ** 9 // rate_hz
    return [harness.imu_message(t0_ns + k * period_ns, OFFSET_RAD_S, (0.0, 0.0, GRAVITY))
            for k in range(int(seconds * rate_hz))]


def turning(t0_ns, seconds, rate_hz=100):
    """Lying flat, turning about the vertical from the first sample; return messages and yaw."""
    period_ns = 10 ** 9 // rate_hz
    rates = [0.5 * math.sin(2.0 * math.pi * 0.2 * k / rate_hz)
             for k in range(int(seconds * rate_hz))]
    messages = [harness.imu_message(t0_ns + k * period_ns,
                                    (OFFSET_RAD_S[0], OFFSET_RAD_S[1], OFFSET_RAD_S[2] + r),
                                    (0.0, 0.0, GRAVITY)) for k, r in enumerate(rates)]
    return messages, math.degrees(sum(rates[1:]) / rate_hz)


def yaw_error_after_turning(start_node, peer, state_file):
    node = start_node('source:=topic', f'state_file:={state_file}')
    peer.wait_connected()
    # Not stamp 0, which means a stamp never set (the receive time is used): the turn's
    # stamps would then jump back and reset the filter, stored offset and all.
    peer.prime(1)
    messages, yaw_true_deg = turning(2 * 10 ** 8, 30.0)
    harness.send_paced(peer, messages)
    yaw_deg = math.degrees(peer.rpy[-1].vector.z)
    _, values = peer.wait_diagnostics(lambda status, values: True, 10.0, 'diagnostics',
                                      since=len(peer.diagnostics))
    assert node.interrupt() == 0
    return abs((yaw_deg - yaw_true_deg + 180.0) % 360.0 - 180.0), values


def test_node_restarted_while_moving_uses_the_stored_offset(start_node, peer, tmp_path):
    import json
    state_file = tmp_path / 'ros' / 'state.json'
    node = start_node('source:=topic', f'state_file:={state_file}')
    peer.wait_connected()
    peer.prime(0)
    assert peer.trigger(peer.reset).success
    harness.send_paced(peer, at_rest(2 * 10 ** 8, 4.0))
    _, values = peer.wait_diagnostics(
        lambda status, values: values.get('gyro offset origin') in ('start calibration', 'rest'),
        10.0, 'an offset learnt at rest')
    assert values['state file'] == str(state_file)
    assert node.interrupt() == 0
    stored = json.loads(state_file.read_text())
    assert stored['offset_rad_s'] == pytest.approx(OFFSET_RAD_S, abs=1e-6)

    # Restarted while turning: the start window aborts, the stored offset stays.
    with_store, values = yaw_error_after_turning(start_node, peer, state_file)
    assert values['gyro offset origin'].startswith('state file')
    assert float(values['gyro offset age (s)']) >= 0.0
    without, values = yaw_error_after_turning(start_node, peer, tmp_path / 'fresh.json')
    assert values['gyro offset origin'] == 'none'
    # 30 s: below 1 deg/min with the stored offset; the offset times the time without it.
    assert with_store < 0.5
    assert without == pytest.approx(math.degrees(OFFSET_RAD_S[2]) * 30.0, rel=0.2)


def test_corrupt_state_file_is_warned_about_and_ignored(start_node, peer, tmp_path):
    state_file = tmp_path / 'state.json'
    state_file.write_text('{"format": "imu_dcm_fusion gyro offset 1", "node": "/other"}')
    node = start_node('source:=topic', f'state_file:={state_file}')
    peer.wait_connected()
    peer.prime(0)
    _, values = peer.wait_diagnostics(lambda status, values: True, 10.0, 'diagnostics',
                                      since=len(peer.diagnostics))
    assert values['gyro offset origin'] in ('none', 'start calibration', 'rest')
    assert "ignored: learnt by node '/other'" in node.log(), node.log()
    assert node.interrupt() == 0
