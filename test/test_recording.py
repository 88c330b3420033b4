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

"""The recording CSV format: round trip, the real files, and errors naming file and line."""

import gzip

import numpy as np
import pytest

from imu_dcm_fusion.core import motions, quaternion, recording, simulator
from imu_dcm_fusion.offline import recording_csv
from imu_dcm_fusion.offline.recording_csv import RecordingError

HEADER = 'time,gx,gy,gz,ax,ay,az,qw,qx,qy,qz,moving\n'


@pytest.mark.parametrize('name', ['trial.csv', 'trial.csv.gz'])
def test_round_trip_keeps_every_value(tmp_path, name):
    rec = simulator.simulate(motions.SwingMotion(repetitions=1), 100.0, 20.0, seed=2)
    rec.truth_wxyz[5] = np.nan
    path = tmp_path / name
    recording_csv.write_csv(rec, path)
    back = recording_csv.read_csv(path)
    for field in ('time_s', 'gyro_rad_s', 'accel_m_s2', 'truth_wxyz', 'moving'):
        np.testing.assert_array_equal(getattr(back, field), getattr(rec, field))
    assert back.name == str(path)
    assert back.temperature_c is None


@pytest.mark.parametrize('name', ['warm.csv', 'warm.csv.gz'])
def test_temperature_column_round_trips(tmp_path, name):
    rec = simulator.simulate(motions.SwingMotion(repetitions=1), 100.0, 5.0, seed=4)
    rec.temperature_c = 25.0 + 10.0 * (1.0 - np.exp(-rec.time_s / 3.0)) + 1e-3 / 3.0
    path = tmp_path / name
    recording_csv.write_csv(rec, path)
    back = recording_csv.read_csv(path)
    assert back.temperature_c.dtype == float and back.temperature_c.shape == (len(rec),)
    np.testing.assert_array_equal(back.temperature_c, rec.temperature_c)


def test_temperature_column_of_a_hand_written_file(tmp_path):
    path = tmp_path / 'warm.csv'
    path.write_text('temperature_c,time,gx,gy,gz,ax,ay,az\n'
                    '24.5,0.0,0,0,0,0,0,9.8\n24.75,0.01,0,0,0,0,0,9.8\n')
    np.testing.assert_array_equal(recording_csv.read_csv(path).temperature_c, [24.5, 24.75])


@pytest.mark.parametrize('name', ['field.csv', 'field.csv.gz'])
def test_magnetometer_columns_round_trip_with_empty_rows(tmp_path, name):
    field = simulator.MagneticField()
    rec = simulator.simulate(motions.SwingMotion(repetitions=1), 100.0, 5.0, seed=4,
                             field=field)
    rec.mag_t[1::4] = np.nan  # a slower magnetometer: no new sample there
    path = tmp_path / name
    recording_csv.write_csv(rec, path)
    back = recording_csv.read_csv(path)
    assert back.mag_t.shape == (len(rec), 3)
    np.testing.assert_array_equal(back.mag_t, rec.mag_t)
    # The field in the body frame, rotated by the truth, is the earth's field.
    keep = np.isfinite(back.mag_t[:, 0])
    earth = quaternion.rotate(rec.truth_wxyz[keep], back.mag_t[keep])
    np.testing.assert_allclose(earth, np.broadcast_to(field.earth_field_t(), earth.shape),
                               atol=6 * field.noise_t)


def test_a_file_without_magnetometer_columns_has_no_field(tmp_path):
    path = tmp_path / 'six.csv'
    path.write_text('time,gx,gy,gz,ax,ay,az,mx\n0.0,0,0,0,0,0,9.8,1e-5\n')
    assert recording_csv.read_csv(path).mag_t is None


def test_optional_columns_may_be_absent_and_in_any_order(tmp_path):
    path = tmp_path / 'min.csv'
    path.write_text('az,ay,ax,gz,gy,gx,time,extra\n'
                    '9.8,0,0,0.1,0,0,0.0,x\n9.8,0,0,0.2,0,0,0.01,y\n')
    rec = recording_csv.read_csv(path)
    assert rec.truth_wxyz is None and rec.moving is None
    np.testing.assert_array_equal(rec.gyro_rad_s[:, 2], [0.1, 0.2])
    np.testing.assert_array_equal(rec.accel_m_s2[:, 2], [9.8, 9.8])
    assert not rec.scored().any()


def test_reads_a_real_broad_trial(broad_files):
    rec = recording_csv.read_csv(broad_files[0])
    assert len(rec) > 10000
    dt = np.diff(rec.time_s)
    np.testing.assert_allclose(dt, 1.0 / 285.714, rtol=1e-3)
    norm = np.linalg.norm(rec.accel_m_s2[:100], axis=1)
    np.testing.assert_allclose(norm, 9.81, atol=0.5)
    truth = rec.truth_wxyz[np.isfinite(rec.truth_wxyz[:, 0])]
    np.testing.assert_allclose(np.linalg.norm(truth, axis=1), 1.0, atol=1e-3)
    assert rec.moving.any() and not rec.moving.all()


@pytest.mark.parametrize('body, line, words', [
    ('', 1, 'empty file'),
    ('time,gx,gy,gz,ax,ay\n', 1, 'missing column(s) az'),
    (HEADER, 2, 'no samples'),
    (HEADER + '0,0,0,0,0,0,9.8,1,0,0,0,0\n0,0,0,0,0,oops,9.8,1,0,0,0,0\n', 3, "'ay'"),
    (HEADER + '0,0,0,0,0,0,9.8,1,0,0,0,0\n0.1,0,0,0,0,0\n', 3, 'expected 12 fields'),
    (HEADER + '0,0,0,0,0,0,9.8,1,0,0,0,0\n0.1,0,0,nan,0,0,9.8,1,0,0,0,0\n', 3, 'not finite'),
    (HEADER + '0.1,0,0,0,0,0,9.8,,,,,1\n0.1,0,0,0,0,0,9.8,,,,,1\n', 3, 'does not increase'),
    ('time,gx,gy,gz,ax,ay,az,temperature_c\n0,0,0,0,0,0,9.8,25\n0.1,0,0,0,0,0,9.8,\n', 3,
     "'temperature_c'"),
])
def test_unreadable_input_names_the_file_and_line(tmp_path, body, line, words):
    path = tmp_path / 'bad.csv'
    path.write_text(body)
    with pytest.raises(RecordingError) as error:
        recording_csv.read_csv(path)
    assert f'{path}:{line}:' in str(error.value)
    assert words in str(error.value)


def test_broken_gzip_is_a_clear_error(tmp_path):
    path = tmp_path / 'bad.csv.gz'
    path.write_bytes(gzip.compress((HEADER + '0,0,0,0,0,0,9.8,1,0,0,0,0\n' * 50).encode())[:60])
    with pytest.raises(RecordingError, match=str(path)):
        recording_csv.read_csv(path)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(RecordingError, match='cannot read'):
        recording_csv.read_csv(tmp_path / 'nope.csv')


def test_shapes_are_checked():
    with pytest.raises(ValueError, match='gyro_rad_s'):
        recording.Recording(np.zeros(3), np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match='temperature_c'):
        recording.Recording(np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)),
                            temperature_c=np.zeros(2))
