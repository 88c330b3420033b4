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

"""Recordings in rosbag2 bags, estimates out to bags or CSV, and dispatch on the path.

Bags are read and written with the pure-Python ``rosbags`` library and its
ROS 2 Jazzy typestore, so no ROS install is needed; it is imported only
when a bag is touched.

* Reading takes the ``sensor_msgs/msg/Imu`` messages of one topic (default
  ``/imu/data_raw``; a name without the leading slash means the same).
  A sample's time is its header stamp; a zero stamp (a driver that does not
  stamp) falls back to the message's log time.  Times must increase.
* Writing a recording writes its samples as ``sensor_msgs/msg/Imu`` on the
  raw topic with ``orientation_covariance[0] = -1`` (no orientation, as
  REP 145 asks); with estimates it adds ``/imu/data`` (``sensor_msgs/Imu``
  with the orientation, covariances zero = unknown) and ``/imu/rpy``
  (``geometry_msgs/Vector3Stamped``: roll, pitch, yaw in rad, Eq. 16).
  Ground truth and the ``moving`` mask have no place in a bag and are not
  written.
* A recording's die temperature (``temperature_c``) goes to
  ``/imu/temperature`` as ``sensor_msgs/msg/Temperature``, one message per
  sample with the sample's stamp.  Reading takes that topic when the bag
  has it and gives each sample the temperature at its stamp, linear between
  messages and held before the first and after the last (a driver that
  publishes it about once a second, as the node does, is followed closely
  enough: the die warms over minutes).  Without the topic the recording's
  ``temperature_c`` is None.
* A recording's magnetic field (``mag_t``, tesla) goes to ``/imu/mag`` as
  ``sensor_msgs/msg/MagneticField``, one message per sample that has one,
  with the sample's stamp.  Reading takes that topic when the bag has it:
  each IMU sample gets the newest field stamped after the sample before it
  and not after its own (a slower magnetometer leaves rows of NaN between;
  a faster one gives each sample its newest field), as the node hands the
  field to the filter.  Without the topic the recording's ``mag_t`` is None.

A path is a bag if it is a directory with ``metadata.yaml`` or a ``.mcap``
or ``.db3`` file; otherwise it is read as a recording CSV.
"""

import dataclasses
from pathlib import Path
from typing import Optional

import numpy as np

from imu_dcm_fusion.core import quaternion, recording
from imu_dcm_fusion.core.settings_error import SettingsError
from imu_dcm_fusion.offline import recording_csv

DEFAULT_TOPIC = '/imu/data_raw'
ORIENTATION_TOPIC = '/imu/data'
EULER_TOPIC = '/imu/rpy'
TEMPERATURE_TOPIC = '/imu/temperature'
MAG_TOPIC = '/imu/mag'
MAG_TYPE = 'sensor_msgs/msg/MagneticField'
IMU_TYPE = 'sensor_msgs/msg/Imu'
EULER_TYPE = 'geometry_msgs/msg/Vector3Stamped'
TEMPERATURE_TYPE = 'sensor_msgs/msg/Temperature'
STORAGES = ('mcap', 'sqlite3')
BAG_SUFFIXES = ('.mcap', '.db3')
ESTIMATE_COLUMNS = ('time', 'qw', 'qx', 'qy', 'qz', 'roll', 'pitch', 'yaw',
                    'gx', 'gy', 'gz', 'ax', 'ay', 'az')

_NS_PER_S = 1_000_000_000


class BagError(recording_csv.RecordingError):
    """A bag that cannot be read or written; the message names the bag and the topic."""


@dataclasses.dataclass
class BagRecording(recording.Recording):
    """A recording read from a bag, with the original stamps to write back unchanged.

    Attributes
    ----------
    stamp_ns : numpy.ndarray or None, shape (N,), int64
        Sample times in ns since the epoch; ``time_s`` is the same in s
        (float64 keeps them to about 0.2 us).
    topic : str
        The topic the samples came from.

    """

    stamp_ns: Optional[np.ndarray] = None
    topic: str = ''


def is_bag(path):
    """Tell whether a path names a rosbag2 bag (directory with metadata.yaml, .mcap, .db3)."""
    path = Path(path)
    if path.is_dir():
        return (path / 'metadata.yaml').exists()
    return path.suffix in BAG_SUFFIXES


def is_csv(path):
    """Tell whether a path names a CSV (``.csv`` or ``.csv.gz``)."""
    name = Path(path).name
    return name.endswith('.csv') or name.endswith('.csv.gz')


def topic_name(topic):
    """Return the absolute form of a topic name, as bags store it."""
    return topic if topic.startswith('/') else '/' + topic


def read_recording(path, topic=DEFAULT_TOPIC, temperature_topic=TEMPERATURE_TOPIC,
                   mag_topic=MAG_TOPIC):
    """Read a recording from a bag or a CSV, chosen by the path.

    Parameters
    ----------
    path : str or pathlib.Path
    topic : str
        The ``sensor_msgs/Imu`` topic, for bags.
    temperature_topic : str
        The ``sensor_msgs/Temperature`` topic, for bags; optional in the bag.
    mag_topic : str
        The ``sensor_msgs/MagneticField`` topic, for bags; optional in the bag.

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        If the file cannot be read; :class:`BagError` for bags.

    """
    if is_bag(path):
        return read_bag(path, topic, temperature_topic, mag_topic)
    return recording_csv.read_csv(path)


def read_bag(path, topic=DEFAULT_TOPIC, temperature_topic=TEMPERATURE_TOPIC,
             mag_topic=MAG_TOPIC):
    """Read the ``sensor_msgs/Imu`` samples of one topic from a rosbag2 bag.

    Parameters
    ----------
    path : str or pathlib.Path
        A bag directory, or its ``.mcap`` or ``.db3`` file.
    topic : str
    temperature_topic : str
        Die temperatures, if the bag has this topic.
    mag_topic : str
        Magnetic fields, if the bag has this topic.

    Returns
    -------
    BagRecording
        No truth and no ``moving`` mask; ``temperature_c`` and ``mag_t`` when
        the bag has their topics.

    Raises
    ------
    BagError
        If the bag is missing, truncated or unreadable, lacks the topic
        (the message lists the Imu topics it has), the topic or the
        temperature topic has another type, or the times do not increase.

    """
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    topic = topic_name(topic)
    temperature_topic = topic_name(temperature_topic)
    mag_topic = topic_name(mag_topic)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    try:
        with Reader(path) as reader:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                imu_topics = sorted({c.topic for c in reader.connections
                                     if c.msgtype == IMU_TYPE})
                raise BagError(f'{path}: no topic {topic!r}; sensor_msgs/msg/Imu topics in '
                               f'the bag: {", ".join(imu_topics) or "none"}')
            wrong = [c.msgtype for c in connections if c.msgtype != IMU_TYPE]
            if wrong:
                raise BagError(f'{path}: topic {topic!r} has type {wrong[0]}, '
                               f'expected {IMU_TYPE}')
            rows = [_imu_row(typestore.deserialize_cdr(raw, IMU_TYPE), log_ns)
                    for _, log_ns, raw in reader.messages(connections=connections)]
            temperatures = _read_temperatures(reader, typestore, path, temperature_topic)
            fields = _read_fields(reader, typestore, path, mag_topic)
    except BagError:
        raise
    except Exception as error:  # rosbags and its storages raise many kinds on bad files
        raise BagError(f'{path}: cannot read topic {topic!r}: '
                       f'{type(error).__name__}: {error}') from error
    if not rows:
        raise BagError(f'{path}: topic {topic!r} has no messages')
    stamp_ns = np.array([row[0] for row in rows], dtype=np.int64)
    values = np.array([row[1:] for row in rows], dtype=float)
    bad = np.flatnonzero(np.diff(stamp_ns) <= 0)
    if len(bad):
        raise BagError(f'{path}: topic {topic!r}: message {bad[0] + 1} is not later than '
                       f'the one before ({stamp_ns[bad[0]]} ns then {stamp_ns[bad[0] + 1]} ns)')
    return BagRecording(time_s=stamp_ns / _NS_PER_S, gyro_rad_s=values[:, 0:3],
                        accel_m_s2=values[:, 3:6], name=f'{path}:{topic}',
                        temperature_c=_temperature_at(stamp_ns, temperatures),
                        mag_t=_newest_field_at(stamp_ns, fields), stamp_ns=stamp_ns, topic=topic)


def _read_temperatures(reader, typestore, path, topic):
    """Return (stamp_ns, deg C) sorted by stamp, or None without the topic or messages."""
    connections = [c for c in reader.connections if c.topic == topic]
    wrong = [c.msgtype for c in connections if c.msgtype != TEMPERATURE_TYPE]
    if wrong:
        raise BagError(f'{path}: topic {topic!r} has type {wrong[0]}, '
                       f'expected {TEMPERATURE_TYPE}')
    pairs = []
    for _, log_ns, raw in reader.messages(connections=connections) if connections else ():
        msg = typestore.deserialize_cdr(raw, TEMPERATURE_TYPE)
        stamp_ns = msg.header.stamp.sec * _NS_PER_S + msg.header.stamp.nanosec
        pairs.append((stamp_ns if stamp_ns != 0 else log_ns, msg.temperature))
    if not pairs:
        return None
    pairs.sort()
    return (np.array([p[0] for p in pairs], dtype=np.int64),
            np.array([p[1] for p in pairs], dtype=float))


def _temperature_at(stamp_ns, temperatures):
    """Interpolate the temperature messages at the samples' stamps, held at the ends."""
    if temperatures is None:
        return None
    when_ns, value_c = temperatures
    # Relative to one origin, so float64 keeps the nanoseconds of epoch stamps.
    origin = when_ns[0]
    return np.interp((stamp_ns - origin).astype(float), (when_ns - origin).astype(float),
                     value_c)


def _read_fields(reader, typestore, path, topic):
    """Return (stamp_ns, (M, 3) tesla) sorted by stamp, or None without the topic or messages."""
    connections = [c for c in reader.connections if c.topic == topic]
    wrong = [c.msgtype for c in connections if c.msgtype != MAG_TYPE]
    if wrong:
        raise BagError(f'{path}: topic {topic!r} has type {wrong[0]}, expected {MAG_TYPE}')
    rows = []
    for _, log_ns, raw in reader.messages(connections=connections) if connections else ():
        msg = typestore.deserialize_cdr(raw, MAG_TYPE)
        stamp_ns = msg.header.stamp.sec * _NS_PER_S + msg.header.stamp.nanosec
        f = msg.magnetic_field
        rows.append((stamp_ns if stamp_ns != 0 else log_ns, f.x, f.y, f.z))
    if not rows:
        return None
    rows.sort(key=lambda row: row[0])
    return (np.array([row[0] for row in rows], dtype=np.int64),
            np.array([row[1:] for row in rows], dtype=float))


def _newest_field_at(stamp_ns, fields):
    """Give each sample the newest field stamped in (previous sample, this sample]; else NaN."""
    if fields is None:
        return None
    when_ns, values = fields
    # The index of the newest field at or before each sample; a new one since the last sample.
    newest = np.searchsorted(when_ns, stamp_ns, side='right') - 1
    fresh = newest >= 0
    fresh[1:] &= newest[1:] != newest[:-1]
    out = np.full((len(stamp_ns), 3), np.nan)
    out[fresh] = values[newest[fresh]]
    return out


def _imu_row(msg, log_ns):
    stamp = msg.header.stamp
    stamp_ns = stamp.sec * _NS_PER_S + stamp.nanosec
    w, a = msg.angular_velocity, msg.linear_acceleration
    return (stamp_ns if stamp_ns != 0 else log_ns, w.x, w.y, w.z, a.x, a.y, a.z)


def stamps_ns(rec):
    """Return a recording's sample times in integer ns: the bag's own, or rounded from s."""
    stamps = getattr(rec, 'stamp_ns', None)
    if stamps is not None:
        return stamps
    return np.round(np.asarray(rec.time_s) * _NS_PER_S).astype(np.int64)


def write_bag(path, rec, q_wxyz=None, storage='mcap', topic=DEFAULT_TOPIC,
              frame_id='imu_link'):
    """Write a recording, and optionally its estimated orientation, as a new rosbag2 bag.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag directory to create; it must not exist.
    rec : Recording
    q_wxyz : numpy.ndarray or None, shape (N, 4)
        Estimates to write on ``/imu/data`` and ``/imu/rpy``.
    storage : {'mcap', 'sqlite3'}
        Jazzy records mcap by default.
    topic : str
        Topic of the raw samples.
    frame_id : str

    A recording with ``temperature_c`` also gets :data:`TEMPERATURE_TOPIC`,
    one ``sensor_msgs/Temperature`` per sample (variance 0 = unknown), and
    one with ``mag_t`` :data:`MAG_TOPIC`, a ``sensor_msgs/MagneticField`` per
    sample with a field (covariance zero = unknown).

    Raises
    ------
    BagError
        If the bag cannot be created (for example it exists).

    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    if storage not in STORAGES:
        raise SettingsError(f'storage must be one of {", ".join(STORAGES)}, got {storage!r}')
    path = Path(path)
    topic = topic_name(topic)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    types = typestore.types
    stamps = stamps_ns(rec)
    raw_covariance = np.zeros(9)
    raw_covariance[0] = -1.0
    unknown = np.zeros(9)
    euler = None if q_wxyz is None else quaternion.to_euler(q_wxyz)

    def header(k):
        sec, nanosec = divmod(int(stamps[k]), _NS_PER_S)
        return types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
            frame_id=frame_id)

    def vector(values):
        return types['geometry_msgs/msg/Vector3'](x=float(values[0]), y=float(values[1]),
                                                  z=float(values[2]))

    def imu(k, q, covariance):
        return types[IMU_TYPE](
            header=header(k),
            orientation=types['geometry_msgs/msg/Quaternion'](
                x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0])),
            orientation_covariance=covariance,
            angular_velocity=vector(rec.gyro_rad_s[k]), angular_velocity_covariance=unknown,
            linear_acceleration=vector(rec.accel_m_s2[k]),
            linear_acceleration_covariance=unknown)

    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    try:
        with Writer(path, version=Writer.VERSION_LATEST, storage_plugin=plugin) as writer:
            raw = writer.add_connection(topic, IMU_TYPE, typestore=typestore)
            if q_wxyz is not None:
                fused = writer.add_connection(ORIENTATION_TOPIC, IMU_TYPE, typestore=typestore)
                rpy = writer.add_connection(EULER_TOPIC, EULER_TYPE, typestore=typestore)
            if rec.temperature_c is not None:
                thermo = writer.add_connection(TEMPERATURE_TOPIC, TEMPERATURE_TYPE,
                                               typestore=typestore)
            mag = rec.mag_t
            if mag is not None:
                field = writer.add_connection(MAG_TOPIC, MAG_TYPE, typestore=typestore)
                has_field = np.all(np.isfinite(mag), axis=1)
            for k in range(len(rec)):
                stamp = int(stamps[k])
                writer.write(raw, stamp, typestore.serialize_cdr(
                    imu(k, quaternion.IDENTITY, raw_covariance), IMU_TYPE))
                if q_wxyz is not None:
                    writer.write(fused, stamp, typestore.serialize_cdr(
                        imu(k, q_wxyz[k], unknown), IMU_TYPE))
                    writer.write(rpy, stamp, typestore.serialize_cdr(
                        types[EULER_TYPE](header=header(k), vector=vector(euler[k])),
                        EULER_TYPE))
                if rec.temperature_c is not None:
                    writer.write(thermo, stamp, typestore.serialize_cdr(
                        types[TEMPERATURE_TYPE](header=header(k),
                                                temperature=float(rec.temperature_c[k]),
                                                variance=0.0),
                        TEMPERATURE_TYPE))
                if mag is not None and has_field[k]:
                    writer.write(field, stamp, typestore.serialize_cdr(
                        types[MAG_TYPE](header=header(k), magnetic_field=vector(mag[k]),
                                        magnetic_field_covariance=unknown), MAG_TYPE))
    except Exception as error:  # WriterError, OSError, ...: name the bag either way
        raise BagError(f'{path}: cannot write bag: {error}') from error


def write_estimates_csv(path, rec, q_wxyz):
    """Write estimates as CSV: ``ESTIMATE_COLUMNS``, Euler angles in rad (Eq. 16).

    The inputs are kept so that the file is a recording again; note that
    :func:`recording_csv.read_csv` then reads ``qw..qz`` as if they were truth.

    Parameters
    ----------
    path : str or pathlib.Path
        ``.gz`` compresses.
    rec : Recording
    q_wxyz : numpy.ndarray, shape (N, 4)

    """
    table = np.hstack([np.asarray(rec.time_s)[:, None], q_wxyz, quaternion.to_euler(q_wxyz),
                       rec.gyro_rad_s, rec.accel_m_s2])
    np.savetxt(path, table, delimiter=',', fmt='%.17g', header=','.join(ESTIMATE_COLUMNS),
               comments='')


def write_estimates(path, rec, q_wxyz, storage='mcap', topic=DEFAULT_TOPIC):
    """Write estimates to a CSV (``.csv``, ``.csv.gz``) or else a new bag directory.

    Parameters
    ----------
    path : str or pathlib.Path
    rec : Recording
    q_wxyz : numpy.ndarray, shape (N, 4)
    storage : {'mcap', 'sqlite3'}
        For bags.
    topic : str
        Raw topic name in the bag.

    """
    if is_csv(path):
        write_estimates_csv(path, rec, q_wxyz)
    else:
        write_bag(path, rec, q_wxyz, storage=storage, topic=topic)
