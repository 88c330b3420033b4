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

"""The CDR codec against rclpy's serialisation (little endian) and rosbags' (big endian)."""

import random

import pytest

from imu_dcm_fusion.ros import cdr

rclpy_serialization = pytest.importorskip('rclpy.serialization')
sensor_msgs = pytest.importorskip('sensor_msgs.msg')
geometry_msgs = pytest.importorskip('geometry_msgs.msg')

FRAME_IDS = ('', 'a', 'imu', 'imu_link', 'imu_link_7', 'base_link/imu',
             '\u00e9t\u00e9', 'x' * 300)


def random_imu(rng, frame_id):
    msg = sensor_msgs.Imu()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec = rng.randrange(-2 ** 31, 2 ** 31)
    msg.header.stamp.nanosec = rng.randrange(2 ** 32)
    for name in ('orientation', 'angular_velocity', 'linear_acceleration'):
        part = getattr(msg, name)
        for axis in ('x', 'y', 'z', 'w') if name == 'orientation' else ('x', 'y', 'z'):
            setattr(part, axis, rng.uniform(-1e3, 1e3))
        setattr(msg, name + '_covariance', [rng.uniform(-1.0, 1.0) for _ in range(9)])
    return msg


def imu_fields(msg):
    """Return the 37 float64 of an Imu in message order, read through rclpy's objects."""
    o = msg.orientation
    values = [o.x, o.y, o.z, o.w, *msg.orientation_covariance]
    for name in ('angular_velocity', 'linear_acceleration'):
        v = getattr(msg, name)
        values += [v.x, v.y, v.z, *getattr(msg, name + '_covariance')]
    return tuple(values)


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_decode_reads_what_rclpy_serialises(frame_id):
    rng = random.Random(frame_id)
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'unused')
    for _ in range(20):
        msg = random_imu(rng, frame_id)
        sec, nanosec, name, values = codec.decode(rclpy_serialization.serialize_message(msg))
        assert (sec, nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
        assert name == frame_id.encode('utf-8')
        assert values == imu_fields(msg)
        assert values[cdr.IMU_ANGULAR_VELOCITY] == (
            msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z)
        assert values[cdr.IMU_LINEAR_ACCELERATION_COVARIANCE] == tuple(
            msg.linear_acceleration_covariance)


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_rclpy_reads_what_encode_writes(frame_id):
    rng = random.Random(frame_id)
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, frame_id)
    for _ in range(20):
        expected = random_imu(rng, frame_id)
        data = codec.encode(expected.header.stamp.sec, expected.header.stamp.nanosec,
                            imu_fields(expected))
        assert rclpy_serialization.deserialize_message(data, sensor_msgs.Imu) == expected


def test_vector3_stamped_round_trips_through_rclpy():
    codec = cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT, 'imu_link')
    data = codec.encode(12, 345, (0.25, -1.5, 3.0))
    msg = rclpy_serialization.deserialize_message(data, geometry_msgs.Vector3Stamped)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345)
    assert msg.header.frame_id == 'imu_link'
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (0.25, -1.5, 3.0)
    assert codec.decode(rclpy_serialization.serialize_message(msg)) == (
        12, 345, b'imu_link', (0.25, -1.5, 3.0))


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_decode_reads_big_endian_cdr(frame_id):
    typesys = pytest.importorskip('rosbags.typesys')
    store = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    msg = random_imu(random.Random(frame_id), frame_id)
    data = bytes(rclpy_serialization.serialize_message(msg))
    big = bytes(store.serialize_cdr(store.deserialize_cdr(data, 'sensor_msgs/msg/Imu'),
                                    'sensor_msgs/msg/Imu', little_endian=False))
    assert big[:2] == b'\x00\x00'
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, frame_id)
    assert codec.decode(big) == codec.decode(data)


def test_every_truncation_is_malformed_and_trailing_bytes_are_ignored():
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'imu_link')
    data = codec.encode(1, 2, tuple(float(k) for k in range(cdr.IMU_FLOAT64_COUNT)))
    for size in range(len(data)):
        with pytest.raises(cdr.MalformedMessage):
            codec.decode(data[:size])
    assert codec.decode(data + b'\x00' * 8) == codec.decode(data)
    assert codec.decode(memoryview(data)) == codec.decode(data)


@pytest.mark.parametrize('damage, message', [
    (lambda d: d.__setitem__(1, 0x07), 'not plain CDR'),
    (lambda d: d.__setitem__(slice(12, 16), (2 ** 31).to_bytes(4, 'little')), 'NUL-terminated'),
    (lambda d: d.__setitem__(slice(12, 16), bytes(4)), 'NUL-terminated'),
    (lambda d: d.__setitem__(24, ord('x')), 'NUL-terminated'),
])
def test_damaged_headers_are_malformed_with_the_reason(damage, message):
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'imu_link')
    data = bytearray(codec.encode(1, 2, (0.0,) * cdr.IMU_FLOAT64_COUNT))
    damage(data)
    with pytest.raises(cdr.MalformedMessage, match=message):
        codec.decode(bytes(data))
