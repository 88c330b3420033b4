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

"""The installed node on each emulated chip: it streams, logs the part and its temperature."""

import pytest

from imu_dcm_fusion.device import clock as stamp_clock
import node_harness as harness

pytest.importorskip('rclpy')

# WHO_AM_I -> part name the node logs and shows (registers.PROFILES, docs/driver.md).
PARTS = {0x68: 'MPU-6050/MPU-6000', 0x70: 'MPU-6500', 0x71: 'MPU-9250', 0x72: 'MPU-6050 clone',
         0x73: 'MPU-9255', 0x74: 'MPU-6515', 0x98: 'ICM-20689-like MPU-6050 clone'}


def watch_temperature(peer):
    """Subscribe the peer to imu/temperature; return the list the messages go to."""
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import Temperature
    received = []
    peer.temperature_sub = peer.node.create_subscription(
        Temperature, 'imu/temperature', received.append, QoSProfile(depth=100))
    return received


@pytest.mark.parametrize('who_am_i', sorted(PARTS))
def test_sim_streams_on_each_listed_id_and_names_the_part(start_node, peer, who_am_i):
    node = start_node(f'sim.who_am_i:={who_am_i}', 'sim.motion:=static',
                      'diagnostics_period_s:=0.2')
    peer.wait_connected(raw=False)
    harness.wait_for(lambda: len(peer.imu) >= 100, 20.0, '100 samples on imu/data')
    status, values = peer.wait_diagnostics(
        lambda status, values: values.get('device chip') == PARTS[who_am_i], 20.0,
        f'{PARTS[who_am_i]} on /diagnostics')
    assert values['device who_am_i'] == f'0x{who_am_i:02X}'
    assert f'WHO_AM_I 0x{who_am_i:02X}' in node.log()
    assert PARTS[who_am_i] in node.log()
    assert node.interrupt() == 0


def test_unknown_id_runs_with_the_override(start_node, peer):
    # Quoted: unquoted, ROS would read 0x55 as an integer, not the string the list is.
    node = start_node('sim.who_am_i:=85', 'mpu6050.accept_who_am_i:="0x55"', 'sim.chip:=mpu6500',
                      'mpu6050.chip:=mpu6500', 'sim.motion:=static')
    peer.wait_connected(raw=False)
    harness.wait_for(lambda: len(peer.imu) >= 100, 20.0, '100 samples on imu/data')
    assert 'MPU-6500 (WHO_AM_I 0x55, profile mpu6500' in node.log()
    assert node.interrupt() == 0


def test_imu_temperature_publishes_about_once_a_second_in_the_imu_frame(start_node, peer):
    received = watch_temperature(peer)
    node = start_node('sim.chip:=mpu6500', 'sim.motion:=static', 'diagnostics_period_s:=0.5')
    peer.wait_connected(raw=False)
    harness.wait_for(lambda: len(received) >= 4, 20.0, '4 messages on imu/temperature')
    # The emulator's die sits at 25 deg C; the MPU-6500 scale is 333.87 LSB/deg C.
    assert all(abs(m.temperature - 25.0) <= 0.5 / 333.87 for m in received)
    assert all(m.header.frame_id == 'imu_link' for m in received)
    stamps = [harness.stamp_ns(m) for m in received]
    gaps_s = [(b - a) * 1e-9 for a, b in zip(stamps, stamps[1:])]
    # By the sample stamps, 1 s of device time apart; their shift onto ROS time slews by at
    # most MAX_SLEW of the device time (a starved poll's clock reading), so the gap may too.
    assert all(1.0 - stamp_clock.MAX_SLEW <= gap <= 1.5 for gap in gaps_s), gaps_s
    _, values = peer.wait_diagnostics(lambda status, values: 'device temperature_c' in values,
                                      20.0, 'the temperature on /diagnostics')
    assert float(values['device temperature_c']) == pytest.approx(25.0, abs=0.01)
    assert node.interrupt() == 0
