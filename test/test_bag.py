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

"""rosbag2 bags: round trips with the CSV, replay, and clear errors on bad bags."""

import numpy as np
import pytest

from imu_dcm_fusion import cli
from imu_dcm_fusion.core import filter_settings, motions, quaternion, recording, simulator
from imu_dcm_fusion.offline import bag, recording_csv, report

pytest.importorskip('rosbags')

from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


@pytest.fixture(scope='module')
def swings():
    motion = motions.SwingMotion(repetitions=1, period_s=2.0, rest_s=2.0)
    errors = simulator.SensorErrors(gyro_bias_rad_s=(0.01, -0.02, 0.005))
    return simulator.simulate(motion, 100.0, motion.duration_s, errors, seed=3)


def write_imu_bag(path, rec, topic, storage='mcap', stamp_offset_ns=0, zero_stamps=False):
    """Write ``rec`` as sensor_msgs/Imu with rosbags directly, not through bag.py."""
    types = TYPESTORE.types
    with Writer(path, version=9, storage_plugin=PLUGINS[storage]) as writer:
        connection = writer.add_connection(topic, bag.IMU_TYPE, typestore=TYPESTORE)
        for k in range(len(rec)):
            log_ns = stamp_offset_ns + int(round(rec.time_s[k] * 1e9))
            sec, nanosec = divmod(0 if zero_stamps else log_ns, 1_000_000_000)
            w, a = rec.gyro_rad_s[k], rec.accel_m_s2[k]
            msg = types[bag.IMU_TYPE](
                header=types['std_msgs/msg/Header'](
                    stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                    frame_id='imu'),
                orientation=types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=np.r_[-1.0, np.zeros(8)],
                angular_velocity=types['geometry_msgs/msg/Vector3'](x=w[0], y=w[1], z=w[2]),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=types['geometry_msgs/msg/Vector3'](x=a[0], y=a[1], z=a[2]),
                linear_acceleration_covariance=np.zeros(9))
            writer.write(connection, log_ns, TYPESTORE.serialize_cdr(msg, bag.IMU_TYPE))


def assert_same_samples(a, b):
    assert len(a) == len(b)
    np.testing.assert_allclose(a.time_s, b.time_s, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.gyro_rad_s, b.gyro_rad_s)
    np.testing.assert_array_equal(a.accel_m_s2, b.accel_m_s2)


@pytest.mark.parametrize('storage', bag.STORAGES)
def test_csv_to_bag_to_csv_keeps_every_sample(tmp_path, swings, storage):
    recording_csv.write_csv(swings, tmp_path / 'in.csv')
    from_csv = recording_csv.read_csv(tmp_path / 'in.csv')
    bag.write_bag(tmp_path / 'bag', from_csv, storage=storage)
    from_bag = bag.read_recording(tmp_path / 'bag')
    recording_csv.write_csv(from_bag, tmp_path / 'out.csv.gz')
    back = recording_csv.read_csv(tmp_path / 'out.csv.gz')
    assert_same_samples(back, from_csv)
    assert_same_samples(from_bag, from_csv)
    # A window cuts the bag's own stamps too.
    cut = report.window(from_bag, 2.0)
    assert len(cut.stamp_ns) == len(cut) == np.sum(from_bag.time_s <= 2.0)
    # The storage file alone is a bag too.
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    (storage_file,) = (tmp_path / 'bag').glob('*' + suffix)
    assert bag.is_bag(storage_file)
    assert_same_samples(bag.read_bag(storage_file), from_csv)


def test_bag_written_by_rosbags_replays_like_the_csv(tmp_path, swings):
    recording_csv.write_csv(swings, tmp_path / 'in.csv')
    write_imu_bag(tmp_path / 'bag', swings, '/sensors/imu')
    assert cli.main(['replay', str(tmp_path / 'in.csv'), str(tmp_path / 'csv_out.csv')]) == 0
    assert cli.main(['replay', str(tmp_path / 'bag'), str(tmp_path / 'bag_out.csv'),
                     '--topic', 'sensors/imu']) == 0
    from_csv = np.loadtxt(tmp_path / 'csv_out.csv', delimiter=',', skiprows=1)
    from_bag = np.loadtxt(tmp_path / 'bag_out.csv', delimiter=',', skiprows=1)
    # Bags stamp in integer ns: k * 0.01 s comes back as k * 10**7 / 10**9, which
    # may differ in the last bit, and so may the estimates.  (A CSV with at most
    # nine decimals, like BROAD's, comes back bit for bit: see the BROAD test.)
    np.testing.assert_allclose(from_bag, from_csv, rtol=0, atol=1e-10)
    header = (tmp_path / 'csv_out.csv').read_text().splitlines()[0].split(',')
    assert header == list(bag.ESTIMATE_COLUMNS)


def test_replay_into_a_bag_publishes_orientation_and_euler(tmp_path, swings):
    start_ns = 1_700_000_000_123_456_789
    write_imu_bag(tmp_path / 'in', swings, bag.DEFAULT_TOPIC, stamp_offset_ns=start_ns)
    assert cli.main(['replay', str(tmp_path / 'in'), str(tmp_path / 'out'),
                     '--storage', 'sqlite3', '--kp', '0.5']) == 0
    rec = bag.read_bag(tmp_path / 'in')
    expected = report.estimate(rec, filter_settings.FilterSettings(kp=0.5))
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / 'out') as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {bag.DEFAULT_TOPIC: bag.IMU_TYPE, bag.ORIENTATION_TOPIC: bag.IMU_TYPE,
                          bag.EULER_TOPIC: bag.EULER_TYPE}
        fused = [c for c in reader.connections if c.topic == bag.ORIENTATION_TOPIC]
        rpy = [c for c in reader.connections if c.topic == bag.EULER_TOPIC]
        q, stamps = [], []
        for _, _, raw in reader.messages(connections=fused):
            msg = TYPESTORE.deserialize_cdr(raw, bag.IMU_TYPE)
            q.append([msg.orientation.w, msg.orientation.x, msg.orientation.y,
                      msg.orientation.z])
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        euler = [[m.vector.x, m.vector.y, m.vector.z] for m in (
            TYPESTORE.deserialize_cdr(raw, bag.EULER_TYPE)
            for _, _, raw in reader.messages(connections=rpy))]
    np.testing.assert_array_equal(q, expected)
    # The original stamps, to the nanosecond, so that outputs match inputs by stamp.
    np.testing.assert_array_equal(stamps, rec.stamp_ns)
    assert stamps[0] == start_ns
    np.testing.assert_allclose(euler, quaternion.to_euler(expected), atol=1e-12)


def test_zero_header_stamps_fall_back_to_log_time(tmp_path, swings):
    write_imu_bag(tmp_path / 'bag', swings, bag.DEFAULT_TOPIC, stamp_offset_ns=5_000_000_000,
                  zero_stamps=True)
    rec = bag.read_bag(tmp_path / 'bag')
    np.testing.assert_allclose(rec.time_s, swings.time_s + 5.0, rtol=0, atol=1e-9)


def test_missing_topic_names_bag_topic_and_the_imu_topics_it_has(tmp_path, swings):
    write_imu_bag(tmp_path / 'bag', swings, '/other/imu')
    with pytest.raises(bag.BagError, match=r"bag: no topic '/imu/data_raw'.*: /other/imu"):
        bag.read_bag(tmp_path / 'bag')


def test_wrong_message_type_is_named(tmp_path):
    with Writer(tmp_path / 'bag', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(bag.DEFAULT_TOPIC, bag.EULER_TYPE,
                                           typestore=TYPESTORE)
        types = TYPESTORE.types
        msg = types[bag.EULER_TYPE](
            header=types['std_msgs/msg/Header'](
                stamp=types['builtin_interfaces/msg/Time'](sec=1, nanosec=0), frame_id=''),
            vector=types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0))
        writer.write(connection, 1, TYPESTORE.serialize_cdr(msg, bag.EULER_TYPE))
    with pytest.raises(bag.BagError, match=r"bag: topic '/imu/data_raw' has type "
                                           r'geometry_msgs/msg/Vector3Stamped, expected '
                                           r'sensor_msgs/msg/Imu'):
        bag.read_bag(tmp_path / 'bag')


@pytest.mark.parametrize('storage', bag.STORAGES)
def test_truncated_bag_gives_a_clear_error(tmp_path, swings, storage, capsys):
    bag.write_bag(tmp_path / 'bag', swings, storage=storage)
    (storage_file,) = [p for p in (tmp_path / 'bag').iterdir() if p.name != 'metadata.yaml']
    data = storage_file.read_bytes()
    storage_file.write_bytes(data[:len(data) // 2])
    with pytest.raises(bag.BagError, match=r"bag: cannot read topic '/imu/data_raw'"):
        bag.read_bag(tmp_path / 'bag')
    assert cli.main(['report', str(tmp_path / 'bag')]) == 2
    assert "cannot read topic '/imu/data_raw'" in capsys.readouterr().err


def test_stamps_that_do_not_increase_are_an_error(tmp_path, swings):
    rec = recording.Recording(time_s=np.array([0.0, 0.01, 0.01]),
                              gyro_rad_s=swings.gyro_rad_s[:3], accel_m_s2=swings.accel_m_s2[:3])
    bag.write_bag(tmp_path / 'dup', rec)
    with pytest.raises(bag.BagError, match=r'message 2 is not later'):
        bag.read_bag(tmp_path / 'dup')


def test_missing_bag_and_existing_output_are_errors(tmp_path, swings):
    with pytest.raises(bag.BagError, match='nothing.mcap'):
        bag.read_recording(tmp_path / 'nothing.mcap')
    bag.write_bag(tmp_path / 'bag', swings)
    with pytest.raises(bag.BagError, match='exists already'):
        bag.write_bag(tmp_path / 'bag', swings)


def test_broad_trial_through_a_bag_replays_like_the_csv(tmp_path, broad_files):
    rec = recording_csv.read_csv(broad_files[0])
    bag.write_bag(tmp_path / 'bag', rec)
    from_bag = bag.read_recording(tmp_path / 'bag')
    assert_same_samples(from_bag, rec)
    np.testing.assert_array_equal(report.estimate(from_bag, filter_settings.FilterSettings()),
                                  report.estimate(rec, filter_settings.FilterSettings()))


def write_temperature_topic(path, stamps_ns, values_c):
    """Add a bag of ``sensor_msgs/Temperature`` alone, written with rosbags directly."""
    types = TYPESTORE.types
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(bag.TEMPERATURE_TOPIC, bag.TEMPERATURE_TYPE,
                                           typestore=TYPESTORE)
        for stamp_ns, value_c in zip(stamps_ns, values_c):
            sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
            msg = types[bag.TEMPERATURE_TYPE](
                header=types['std_msgs/msg/Header'](
                    stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                    frame_id='imu'),
                temperature=float(value_c), variance=0.0)
            writer.write(connection, int(stamp_ns), TYPESTORE.serialize_cdr(
                msg, bag.TEMPERATURE_TYPE))


@pytest.mark.parametrize('storage', bag.STORAGES)
def test_temperature_round_trips_through_csv_and_bag(tmp_path, swings, storage):
    warm = report.window(swings, 3.0)
    warm.temperature_c = 30.0 + 0.37 * warm.time_s + np.sin(warm.time_s) / 7.0
    recording_csv.write_csv(warm, tmp_path / 'in.csv')
    bag.write_bag(tmp_path / 'bag', recording_csv.read_csv(tmp_path / 'in.csv'), storage=storage)
    from_bag = bag.read_recording(tmp_path / 'bag')
    np.testing.assert_array_equal(from_bag.temperature_c, warm.temperature_c)
    recording_csv.write_csv(from_bag, tmp_path / 'out.csv')
    np.testing.assert_array_equal(recording_csv.read_csv(tmp_path / 'out.csv').temperature_c,
                                  warm.temperature_c)
    # A window cuts the temperatures with the samples.
    assert len(report.window(from_bag, 1.0).temperature_c) == np.sum(from_bag.time_s <= 1.0)


def test_bag_without_temperature_reads_none(tmp_path, swings):
    write_imu_bag(tmp_path / 'bag', swings, bag.DEFAULT_TOPIC)
    assert bag.read_bag(tmp_path / 'bag').temperature_c is None


def test_temperature_at_1_hz_is_interpolated_at_each_sample(tmp_path, swings):
    # The Imu topic and a 1 Hz temperature topic, as the node publishes them.
    start_ns = 1_700_000_000_000_000_000
    write_imu_bag(tmp_path / 'imu', swings, bag.DEFAULT_TOPIC, stamp_offset_ns=start_ns)
    when_s = np.arange(0.5, 4.0, 1.0)
    write_temperature_topic(tmp_path / 'temp', start_ns + np.round(when_s * 1e9), 20.0 + when_s)
    imu = bag.read_bag(tmp_path / 'imu')
    # One bag holding both topics: copy the temperature messages into the Imu bag's storage.
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / 'imu') as imu_reader, Reader(tmp_path / 'temp') as temp_reader, \
            Writer(tmp_path / 'both', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for reader in (imu_reader, temp_reader):
            for c in reader.connections:
                connections[c.topic] = writer.add_connection(c.topic, c.msgtype,
                                                             typestore=TYPESTORE)
            for c, log_ns, raw in reader.messages():
                writer.write(connections[c.topic], log_ns, raw)
    both = bag.read_bag(tmp_path / 'both')
    t = both.time_s - start_ns / 1e9
    expected = 20.0 + np.clip(t, when_s[0], when_s[-1])
    np.testing.assert_allclose(both.temperature_c, expected, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(both.gyro_rad_s, imu.gyro_rad_s)


def test_temperature_topic_of_another_type_is_named(tmp_path, swings):
    write_imu_bag(tmp_path / 'bag', swings, bag.DEFAULT_TOPIC)
    with pytest.raises(bag.BagError, match=r"topic '/imu/data_raw' has type .*expected "
                                           r'sensor_msgs/msg/Temperature'):
        bag.read_bag(tmp_path / 'bag', temperature_topic=bag.DEFAULT_TOPIC)


@pytest.mark.parametrize('storage', bag.STORAGES)
def test_magnetic_field_round_trips_through_csv_and_bag(tmp_path, swings, storage):
    """A field on every second sample: the gaps stay gaps."""
    rec = report.window(swings, 3.0)
    rec.mag_t = np.random.default_rng(7).normal(0.0, 30e-6, (len(rec), 3))
    rec.mag_t[1::2] = np.nan
    bag.write_bag(tmp_path / 'bag', rec, storage=storage)
    from_bag = bag.read_recording(tmp_path / 'bag')
    np.testing.assert_array_equal(from_bag.mag_t, rec.mag_t)
    recording_csv.write_csv(from_bag, tmp_path / 'out.csv')
    np.testing.assert_array_equal(recording_csv.read_csv(tmp_path / 'out.csv').mag_t, rec.mag_t)


def test_a_slower_magnetometer_gives_each_field_to_the_next_imu_sample(tmp_path, swings):
    """Fields at a quarter of the IMU rate, stamped between samples, in the same bag."""
    types = TYPESTORE.types
    stamps_ns = np.round(swings.time_s * 1e9).astype(np.int64)
    field_ns = stamps_ns[::4] + 3_000_000  # 3 ms after every fourth sample
    fields = np.random.default_rng(8).normal(0.0, 30e-6, (len(field_ns), 3))
    write_imu_bag(tmp_path / 'imu', swings, bag.DEFAULT_TOPIC)
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / 'imu') as reader, \
            Writer(tmp_path / 'both', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        (source,) = reader.connections
        imu = writer.add_connection(source.topic, source.msgtype, typestore=TYPESTORE)
        for _, log_ns, raw in reader.messages():
            writer.write(imu, log_ns, raw)
        mag = writer.add_connection(bag.MAG_TOPIC, bag.MAG_TYPE, typestore=TYPESTORE)
        for when_ns, value in zip(field_ns, fields):
            sec, nanosec = divmod(int(when_ns), 1_000_000_000)
            msg = types[bag.MAG_TYPE](
                header=types['std_msgs/msg/Header'](
                    stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                    frame_id='imu'),
                magnetic_field=types['geometry_msgs/msg/Vector3'](
                    x=value[0], y=value[1], z=value[2]),
                magnetic_field_covariance=np.zeros(9))
            writer.write(mag, int(when_ns), TYPESTORE.serialize_cdr(msg, bag.MAG_TYPE))
    rec = bag.read_bag(tmp_path / 'both')
    has = np.flatnonzero(np.all(np.isfinite(rec.mag_t), axis=1))
    # The oracle: the first IMU sample stamped at or after each field (none after the last).
    expected = np.searchsorted(stamps_ns, field_ns, side='left')
    kept = expected < len(stamps_ns)
    np.testing.assert_array_equal(has, expected[kept])
    np.testing.assert_array_equal(rec.mag_t[has], fields[kept])
    assert bag.read_bag(tmp_path / 'imu').mag_t is None
    with pytest.raises(bag.BagError, match='expected sensor_msgs/msg/MagneticField'):
        bag.read_bag(tmp_path / 'both', mag_topic=bag.DEFAULT_TOPIC)
