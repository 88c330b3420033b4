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

"""The magnetic field beside the IMU stream, in-process: never waited for, checked, counted.

Inputs are CDR bytes made by :mod:`imu_dcm_fusion.ros.cdr`; the oracle is
what was sent: every IMU sample must come out, each good field be taken
once, each bad one be counted by reason.
"""

import math

import numpy as np
import pytest

from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import DcmFilter
from imu_dcm_fusion.ros import cdr
from imu_dcm_fusion.ros.field_input import FieldInput, MAGNETIC_FIELD_FLOAT64_COUNT
from imu_dcm_fusion.ros.pipeline import Outputs, SamplePipeline, WARN
import node_harness as harness

NS = 1_000_000_000
NOW_NS = 1_700_000_000 * NS
FLAT = (0.0, 0.0, 9.80665)
FIELD_T = (0.0, 21e-6, -45e-6)


def imu_cdr(t_ns, gyro=(0.0, 0.0, 0.1)):
    sec, nanosec = divmod(t_ns, NS)
    return cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'imu_link').encode(
        sec, nanosec, (0.0, 0.0, 0.0, 1.0, -1.0) + (0.0,) * 8 + tuple(gyro) + (0.0,) * 9
        + FLAT + (0.0,) * 9)


def field_cdr(t_ns, field_t=FIELD_T):
    sec, nanosec = divmod(t_ns, NS)
    return cdr.StampedFloat64Codec(MAGNETIC_FIELD_FLOAT64_COUNT, 'imu_link').encode(
        sec, nanosec, tuple(field_t) + (0.0,) * 9)


def rig():
    outputs = []
    flow = SamplePipeline(DcmFilter(FilterSettings(calibration_time=0.0)),
                          Outputs(outputs.append, lambda data: None), harness.ListLog(),
                          lambda: NOW_NS)
    return flow, outputs


def test_every_imu_sample_is_published_with_the_field_at_a_quarter_of_the_rate():
    flow, outputs = rig()
    taken = []
    update = flow.filter.update
    flow.filter.update = lambda *args, mag: (taken.append(mag), update(*args, mag=mag))[1]
    period_ns = 5_000_000  # 200 Hz; the field at 50 Hz, arriving between IMU samples
    for k in range(400):
        t_ns = NOW_NS - NS + k * period_ns
        if k % 4 == 2:
            flow.field.take_cdr(field_cdr(t_ns - 1_000_000, (0.0, 21e-6 + k * 1e-9, -45e-6)))
        flow.take_cdr(imu_cdr(t_ns))
    assert len(outputs) == 400
    # Each field goes with the IMU sample after it, once; None in between.
    fields = [(k, f) for k, f in enumerate(taken) if f is not None]
    assert [k for k, _ in fields] == list(range(2, 400, 4))
    assert [f[1] for _, f in fields] == pytest.approx([21e-6 + k * 1e-9 for k, _ in fields])
    values = flow.report(1.0, 0.0)[2]
    assert values['fields'] == values['fields used'] == 100
    assert values['inputs'] == values['accepted'] == 400


def test_without_any_field_the_output_flows_from_the_first_sample():
    flow, outputs = rig()
    for k in range(50):
        flow.take_cdr(imu_cdr(NOW_NS - NS + k * 5_000_000))
    assert len(outputs) == 50
    level, message, values = flow.report(1.0, 0.0)
    assert values['fields'] == 0 and values['field newest (uT)'] == ''
    assert 'field' not in message


def test_a_burst_of_fields_between_two_imu_samples_gives_the_newest_once():
    flow, outputs = rig()
    flow.take_cdr(imu_cdr(NOW_NS - NS))
    for k in range(5):
        flow.field.take_cdr(field_cdr(NOW_NS - NS + k, (k * 1e-6, 20e-6, -40e-6)))
    assert flow.field.take()[0] == pytest.approx(4e-6)
    assert flow.field.take() is None


@pytest.mark.parametrize('field_t, reason', [
    ((math.nan, 20e-6, -40e-6), 'non-finite field'),
    ((0.0, math.inf, -40e-6), 'non-finite field'),
    ((0.0, 0.0, 0.0), 'zero field'),
    ((0.0, 21.0, -45.0), 'field not in tesla'),  # uT published as tesla
])
def test_a_bad_field_is_a_counted_rejection_and_never_touches_the_imu_stream(field_t, reason):
    flow, outputs = rig()
    for k in range(20):
        flow.field.take_cdr(field_cdr(NOW_NS - NS + k * 5_000_000, field_t))
        flow.take_cdr(imu_cdr(NOW_NS - NS + k * 5_000_000))
    assert len(outputs) == 20
    level, message, values = flow.report(1.0, 0.0)
    assert values[f'field rejected: {reason}'] == 20
    assert values['fields used'] == 0 and values['rejected total'] == 0
    assert level == WARN and f'magnetic fields rejected: {reason} x20' in message
    assert flow.report(1.0, 0.0)[1].count('magnetic fields rejected') == 0  # reported once


def test_malformed_field_bytes_are_counted():
    flow, outputs = rig()
    good = field_cdr(NOW_NS)
    flow.field.take_cdr(good[:40])  # cut short
    flow.field.take_cdr(b'\x07\x07' + good[2:])  # not plain CDR
    values = flow.report(1.0, 0.0)[2]
    assert values['field rejected: malformed message'] == 2


def test_device_fields_are_published_in_tesla_with_strictly_increasing_stamps():
    published = []
    field = FieldInput(lambda key, message: None, lambda: 'imu_link', published.append,
                       noise_t=0.3e-6)
    for stamp_ns in (1000, 2000, 2000, 1500, 3000):  # the clocks' offset stepped back
        field.take_device(stamp_ns, FIELD_T)
    codec = cdr.StampedFloat64Codec(MAGNETIC_FIELD_FLOAT64_COUNT, '')
    decoded = [codec.decode(data) for data in published]
    stamps_ns = [sec * NS + nanosec for sec, nanosec, _, _ in decoded]
    assert stamps_ns == [1000, 2000, 2001, 2002, 3000]
    sec, nanosec, frame_id, values = decoded[0]
    assert frame_id == b'imu_link'
    assert values[:3] == pytest.approx(FIELD_T)
    assert values[3] == values[7] == values[11] == pytest.approx(0.09e-12)
    assert values[4] == values[5] == 0.0


def test_device_fields_go_out_as_read_on_imu_mag_raw_and_calibrated_on_imu_mag():
    published, raw = [], []
    offset_t = (10e-6, -5e-6, 2e-6)
    field = FieldInput(lambda key, message: None, lambda: 'imu_link', published.append,
                       calibrate=lambda f: [a - b for a, b in zip(f, offset_t)],
                       publish_raw=raw.append)
    read_t = tuple(a + b for a, b in zip(FIELD_T, offset_t))
    field.take_device(5000, read_t)
    codec = cdr.StampedFloat64Codec(MAGNETIC_FIELD_FLOAT64_COUNT, '')
    (_, _, _, raw_values), = [codec.decode(data) for data in raw]
    (_, _, _, values), = [codec.decode(data) for data in published]
    assert raw_values[:3] == pytest.approx(read_t)
    assert values[:3] == pytest.approx(FIELD_T)
    assert field.take() == pytest.approx(FIELD_T)


def test_the_pipeline_calibrates_the_field_with_the_sensor_model():
    from imu_dcm_fusion.core.sensor_model import SensorModel
    offset_t = np.array([12e-6, -7e-6, 3e-6])
    matrix = np.array([[1.05, 0.02, 0.0], [0.02, 0.96, 0.01], [0.0, 0.01, 1.0]])
    published, raw = [], []
    flow = SamplePipeline(DcmFilter(FilterSettings(calibration_time=0.0)),
                          Outputs(lambda data: None, lambda data: None), harness.ListLog(),
                          lambda: NOW_NS, frame_id='imu_link',
                          sensor_model=SensorModel(mag_offset_t=offset_t, mag_matrix=matrix))
    flow.field.publish, flow.field.publish_raw = published.append, raw.append
    read_t = matrix @ np.array(FIELD_T) + offset_t  # what the board reads: S f + o
    flow.field.take_device(NOW_NS, tuple(read_t))
    codec = cdr.StampedFloat64Codec(MAGNETIC_FIELD_FLOAT64_COUNT, '')
    assert codec.decode(raw[0])[3][:3] == pytest.approx(tuple(read_t))
    assert codec.decode(published[0])[3][:3] == pytest.approx(FIELD_T, abs=1e-12)


@pytest.mark.parametrize('heading_deg', [30.0, -120.0])
def test_the_filter_heads_by_the_field_and_the_yaw_variance_says_so(heading_deg):
    from scipy.spatial.transform import Rotation
    flow, outputs = rig()
    # A board at rest, flat, turned heading_deg about the vertical (ENU, north +y):
    # it sees the world field turned back by as much.
    turn = Rotation.from_euler('z', heading_deg, degrees=True)
    field_t = tuple(turn.inv().apply((0.0, 21e-6, -45e-6)))
    for k in range(4000):  # 20 s at 200 Hz, the field at 50 Hz
        t_ns = NOW_NS - 30 * NS + k * 5_000_000
        if k % 4 == 1:
            flow.field.take_cdr(field_cdr(t_ns, field_t))
        flow.take_cdr(imu_cdr(t_ns, gyro=(0.0, 0.0, 0.0)))
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, '')
    values = codec.decode(outputs[-1])[3]
    x, y, z, w = values[0:4]
    yaw_deg = Rotation.from_quat([x, y, z, w]).as_euler('ZYX', degrees=True)[0]
    assert abs((yaw_deg - heading_deg + 180.0) % 360.0 - 180.0) < 1.0
    assert values[4 + 8] < 0.01 * math.pi ** 2 / 3  # yaw variance: a heading that holds
    assert values[4] == values[4 + 4]  # roll and pitch as set


def test_without_a_field_the_yaw_variance_is_that_of_an_unknown_heading():
    flow, outputs = rig()
    for k in range(200):
        flow.take_cdr(imu_cdr(NOW_NS - NS + k * 5_000_000))
    values = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, '').decode(outputs[-1])[3]
    assert values[4 + 8] == pytest.approx(math.pi ** 2 / 3)


def test_a_field_before_the_first_imu_sample_goes_with_the_next():
    # The first sample has no time step (dt 0): the field waits for the second.
    flow, outputs = rig()
    flow.field.take_cdr(field_cdr(NOW_NS - NS))
    for k in range(10):
        flow.take_cdr(imu_cdr(NOW_NS - NS + k * 5_000_000))
    assert len(outputs) == 10
    assert flow.report(1.0, 0.0)[2]['fields used'] == 1
