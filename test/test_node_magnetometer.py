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

"""The installed node with a magnetometer: each emulated part on imu/mag, and imu/mag in."""

import numpy as np
import pytest

import node_harness as harness

pytest.importorskip('rclpy')

# sim.magnetometer -> (sim.chip, the part's name on /diagnostics).
PARTS = {'ak8963': ('mpu9250', 'AK8963'), 'hmc5883l': ('mpu6050', 'HMC5883L'),
         'qmc5883l': ('mpu6050', 'QMC5883L')}
# The emulator's world field (ENU, 50 uT, dip 65 deg), seen by a board lying flat.
FIELD_T = (0.0, 50e-6 * np.cos(np.radians(65.0)), -50e-6 * np.sin(np.radians(65.0)))


def watch_mag(peer):
    """Subscribe the peer to imu/mag; return the list the messages go to."""
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import MagneticField
    received = []
    peer.mag_sub = peer.node.create_subscription(MagneticField, 'imu/mag', received.append,
                                                 QoSProfile(depth=10000))
    return received


@pytest.mark.parametrize('part', sorted(PARTS))
def test_sim_streams_each_magnetometer_part_on_imu_mag(start_node, peer, part):
    chip, name = PARTS[part]
    received = watch_mag(peer)
    node = start_node(f'sim.chip:={chip}', f'sim.magnetometer:={part}', 'sim.motion:=static',
                      'diagnostics_period_s:=0.2')
    peer.wait_connected(raw=False)
    harness.wait_for(lambda: len(received) >= 200, 30.0, '200 messages on imu/mag')
    stamps = [harness.stamp_ns(m) for m in received]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert all(m.header.frame_id == 'imu_link' for m in received)
    field_t = np.array([[m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z]
                        for m in received])
    assert np.mean(field_t, axis=0) == pytest.approx(FIELD_T, abs=0.3e-6)  # tesla, IMU frame
    _, values = peer.wait_diagnostics(
        lambda status, values: values.get('device magnetometer') == name
        and int(values.get('fields used', 0)) > 0, 20.0, f'{name} on /diagnostics')
    assert f'magnetometer {name} at' in node.log()
    assert len(peer.imu) > 0
    assert node.interrupt() == 0


def test_an_mpu9250_without_its_ak8963_runs_six_axis_with_one_warning(start_node, peer):
    received = watch_mag(peer)
    node = start_node('sim.chip:=mpu9250', 'sim.magnetometer:=none', 'sim.motion:=static',
                      'diagnostics_period_s:=0.2')
    peer.wait_connected(raw=False)
    harness.wait_for(lambda: len(peer.imu) >= 200, 30.0, '200 samples on imu/data')
    _, values = peer.wait_diagnostics(
        lambda status, values: 'MPU-6500 die' in values.get('device magnetometer', ''), 20.0,
        'the missing AK8963 on /diagnostics')
    assert node.log().count('no AK8963 answers') == 1
    assert received == []
    cov = np.reshape(peer.imu[-1].orientation_covariance, (3, 3))
    assert cov[2, 2] == pytest.approx(np.pi ** 2 / 3)  # no heading
    assert node.interrupt() == 0


def test_topic_mode_publishes_every_imu_sample_with_imu_mag_at_a_quarter_rate(
        start_node, peer):
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import MagneticField
    mag_pub = peer.node.create_publisher(MagneticField, 'imu/mag', QoSProfile(depth=10000))
    node = start_node('source:=topic', 'diagnostics_period_s:=0.2')
    peer.wait_connected()
    harness.wait_for(lambda: mag_pub.get_subscription_count() > 0, 20.0,
                     'the node to subscribe imu/mag')
    peer.prime(0)
    assert peer.trigger(peer.reset).success
    t0_ns = 10 ** 9
    period_ns = 5_000_000
    messages = [harness.imu_message(t0_ns + k * period_ns, (0.0, 0.0, 0.1),
                                    (0.0, 0.0, 9.80665)) for k in range(2000)]
    sent_fields = 0
    base = len(peer.imu)
    for k, msg in enumerate(messages):
        if k - (len(peer.imu) - base) >= 50:
            harness.wait_for(lambda: k - (len(peer.imu) - base) < 50, 120.0,
                             'imu/data to keep up')
        if k % 4 == 0:
            field = MagneticField()
            field.header.stamp = msg.header.stamp
            field.header.frame_id = 'imu_link'
            field.magnetic_field.x, field.magnetic_field.y, field.magnetic_field.z = FIELD_T
            mag_pub.publish(field)
            sent_fields += 1
        peer.raw.publish(msg)
    harness.wait_for(lambda: len(peer.imu) - base >= len(messages), 20.0, 'every output')
    out = peer.imu[base:]
    assert [harness.stamp_ns(m) for m in out] == [harness.stamp_ns(m) for m in messages]
    _, values = peer.wait_diagnostics(
        lambda status, values: int(values.get('fields', 0)) >= sent_fields, 20.0,
        'the fields counted on /diagnostics')
    assert int(values['fields used']) > 0.9 * sent_fields
    assert node.interrupt() == 0


def test_topic_mode_without_any_imu_mag_publisher_outputs_from_the_first_sample(
        start_node, peer):
    node = start_node('source:=topic')
    peer.wait_connected()
    peer.prime(0)
    assert peer.trigger(peer.reset).success  # the filter starts again from nothing
    messages = [harness.imu_message(10 ** 9 + k * 5_000_000, (0.0, 0.0, 0.0),
                                    (0.0, 0.0, 9.80665)) for k in range(100)]
    out = harness.send_paced(peer, messages)
    assert [harness.stamp_ns(m) for m in out] == [harness.stamp_ns(m) for m in messages]
    assert node.interrupt() == 0
