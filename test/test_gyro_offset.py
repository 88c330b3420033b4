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

"""A gyro offset that lasts: seeded into the filter, stored and loaded again."""

import math

import numpy as np
import pytest

from imu_dcm_fusion.calibration import offset_store
from imu_dcm_fusion.core import filter_settings, fusion, quaternion, sensor_model
from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2

G = STANDARD_GRAVITY_M_S2


def test_a_seeded_gyro_offset_survives_a_start_in_motion():
    """Seeded, then the start window aborts on motion: the seed stays, yaw does not drift."""
    offset = np.radians([0.5, -0.3, 1.2])
    t = np.arange(0.0, 60.0, 0.01)
    rate = np.zeros((len(t), 3))
    rate[:, 2] = 0.5 * np.sin(t)  # turning about the vertical from the first sample
    gyro = rate + offset
    accel = np.tile([0.0, 0.0, G], (len(t), 1))
    dt = np.full(len(t), 0.01)
    yaws = {}
    for seeded in (True, False):
        f = fusion.DcmFilter()
        if seeded:
            f.set_gyro_offset(offset, math.radians(0.01))
        q = f.update_batch(gyro, accel, dt).quaternion_wxyz
        assert f.status.calibration is fusion.Calibration.MOVING
        yaws[seeded] = math.degrees(quaternion.to_euler(q[-1])[2])
    truth = math.degrees(np.sum(rate[1:, 2]) * 0.01)
    assert abs(yaws[True] - truth) < 0.5
    assert abs(yaws[False] - truth) > 30.0
    with pytest.raises(ValueError, match='uncertainty_rad_s must be positive'):
        fusion.DcmFilter().set_gyro_offset(offset, 0.0)
    with pytest.raises(ValueError, match='offset_rad_s must be 3 finite'):
        fusion.DcmFilter().set_gyro_offset((0.0, math.nan, 0.0), 0.01)


def stored(node='/imu_dcm_fusion', offset=(0.01, -0.02, 0.03)):
    return offset_store.StoredOffset(node=node, offset_rad_s=offset, uncertainty_rad_s=1e-4,
                                     origin='rest', learnt_unix_s=1.0e9, temperature_c=31.5)


def test_stored_offset_round_trips_and_replaces_atomically(tmp_path):
    path = str(tmp_path / 'deep' / 'state.json')
    offset_store.save(path, stored())
    offset_store.save(path, stored(offset=(0.1, 0.2, 0.3)))
    loaded, problem = offset_store.load(path, '/imu_dcm_fusion')
    assert problem is None and loaded == stored(offset=(0.1, 0.2, 0.3))
    assert sorted(p.name for p in (tmp_path / 'deep').iterdir()) == ['state.json']


@pytest.mark.parametrize('text, problem', [
    ('{not json', 'unreadable'),
    ('[1, 2, 3]', 'not a gyro offset file'),
    ('{"format": "something else"}', 'not a gyro offset file'),
    (None, "learnt by node '/other'"),
    ('{"format": "imu_dcm_fusion gyro offset 1", "node": "/imu_dcm_fusion", '
     '"offset_rad_s": [0.0, 5.0, 0.0], "uncertainty_rad_s": 0.001, "learnt_unix_s": 1}',
     'implausible offset_rad_s'),
    ('{"format": "imu_dcm_fusion gyro offset 1", "node": "/imu_dcm_fusion", '
     '"offset_rad_s": [0.0, 0.0, 0.0], "uncertainty_rad_s": -1, "learnt_unix_s": 1}',
     'malformed'),
])
def test_corrupt_or_foreign_files_are_refused_with_a_reason(tmp_path, text, problem):
    path = tmp_path / 'state.json'
    if text is None:
        offset_store.save(str(path), stored(node='/other'))
    else:
        path.write_text(text)
    loaded, reason = offset_store.load(str(path), '/imu_dcm_fusion')
    assert loaded is None and problem in reason
    path.write_bytes(b'\xff\xfe\x00garbage')
    assert offset_store.load(str(path), '/imu_dcm_fusion')[0] is None
    assert offset_store.load(str(tmp_path / 'absent.json'), '/x') == (None, None)


def test_raw_offset_survives_a_new_calibration_file():
    old = sensor_model.SensorModel(gyro_offset_rad_s=(0.02, 0.0, -0.01),
                                   gyro_scale=(1.0, 1.02, 0.98))
    new = sensor_model.SensorModel(gyro_offset_rad_s=(0.03, 0.01, 0.0))
    raw = offset_store.raw_offset((0.001, 0.002, 0.003), old)
    assert np.allclose(raw, (0.021, 0.00204, -0.00706))
    record = stored(offset=raw)
    # The filter's offset under the new model: what is left of the same raw offset.
    assert np.allclose(offset_store.filter_offset(record, new),
                       np.subtract(raw, (0.03, 0.01, 0.0)))
    assert np.allclose(offset_store.filter_offset(record, old), (0.001, 0.002, 0.003))


def test_paths_and_growing_uncertainty():
    env = {'ROS_HOME': '/var/ros'}
    assert offset_store.resolve_path(offset_store.DEFAULT_PATH, '/ns/imu', env) == \
        '/var/ros/ns_imu_gyro_offset.json'
    assert offset_store.resolve_path('', '/imu', env) == ''
    assert offset_store.resolve_path('$ROS_HOME/x.json', '/imu', {}).endswith('/.ros/x.json')
    record = stored()
    assert record.uncertainty_after(record.learnt_unix_s, 1e-4, 1.0) == pytest.approx(1e-4)
    assert record.uncertainty_after(record.learnt_unix_s + 100.0, 1e-4, 1.0) == \
        pytest.approx(math.sqrt(1e-8 + 1e-8 * 100.0))
    assert record.uncertainty_after(record.learnt_unix_s + 1e12, 1e-4, 0.01) == 0.01


def test_the_keeper_stores_the_raw_offset_at_its_temperature_and_seeds_it_back(tmp_path):
    """A start window at 35 C stores o(35) + the filter's share; a restart seeds that share."""
    import time
    from imu_dcm_fusion.ros.pipeline import Outputs, SamplePipeline
    import node_harness as harness
    model = sensor_model.SensorModel(gyro_offset_rad_s=(0.01, -0.02, 0.005),
                                     gyro_temperature_slope_rad_s_per_c=(0.001, 0.0, -0.002))
    residual = np.array([0.003, -0.004, 0.002])  # what the calibration file missed
    raw_gyro = model.gyro_offset(35.0) + residual
    settings = filter_settings.FilterSettings(calibration_time=0.5, rest_detection=False,
                                              offset_in_motion=False)
    path = str(tmp_path / 'ros' / 'imu.json')
    log = harness.ListLog()

    def pipeline_with_keeper():
        dcm_filter = fusion.DcmFilter(settings)
        keeper = offset_store.OffsetKeeper(path, '/imu', dcm_filter, model, log,
                                           lambda key, message: log.warn(message))
        keeper.load()
        return SamplePipeline(dcm_filter, Outputs(lambda data: None, lambda data: None), log,
                              time.time_ns, sensor_model=model, offset_keeper=keeper), keeper

    flow, keeper = pipeline_with_keeper()
    flow.take_batch([k * 0.01 for k in range(100)], [raw_gyro.tolist()] * 100,
                    [[0.0, 0.0, G]] * 100, [k * 10_000_000 for k in range(100)], [35.0] * 100)
    assert keeper.report()['gyro offset origin'] == 'start calibration'
    stored, problem = offset_store.load(path, '/imu')
    assert problem is None and stored.temperature_c == 35.0
    assert stored.offset_rad_s == pytest.approx(raw_gyro, abs=1e-9)

    flow, keeper = pipeline_with_keeper()
    assert keeper.report()['gyro offset origin'] == 'state file (start calibration)'
    assert flow.filter.status.gyro_offset_rad_s == pytest.approx(residual, abs=1e-9)
