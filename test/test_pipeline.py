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

"""The node's sample pipeline in-process, without ROS: input rules, counters, calibration.

Inputs are CDR bytes made by :mod:`imu_dcm_fusion.ros.cdr` (checked against
rclpy's serialisation in ``test_cdr.py``); the clock is a number the test
moves; the oracle is the integral of the rates over the true steps.
"""

import errno
import math

import numpy as np
import pytest

from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import DcmFilter
from imu_dcm_fusion.device.device_state import DeviceState
from imu_dcm_fusion.device.emulator import Mpu6050Emulator
from imu_dcm_fusion.device.mpu6050 import Mpu6050
from imu_dcm_fusion.ros import cdr
from imu_dcm_fusion.ros.pipeline import ERROR, OK, Outputs, SamplePipeline, WARN, ZERO_STAMP
from imu_dcm_fusion.ros.stamps import PUBLISHER_CLOCK_RUN
import node_harness as harness

GRAVITY = STANDARD_GRAVITY_M_S2
FLAT = (0.0, 0.0, GRAVITY)
SPIN_Z = (0.0, 0.0, 1.0)  # 1 rad/s about z: a wrong dt shows in yaw
NS = 1_000_000_000
NOW_NS = 1_700_000_000 * NS


class Rig:
    """A pipeline with list outputs and a clock the test sets."""

    def __init__(self, **kwargs):
        self.now_ns = NOW_NS
        self.imu, self.rpy = [], []
        self.log = harness.ListLog()
        settings = kwargs.pop('settings', FilterSettings(calibration_time=0.0))
        self.flow = SamplePipeline(DcmFilter(settings), Outputs(self.imu.append,
                                                                self.rpy.append),
                                   self.log, lambda: self.now_ns, **kwargs)
        self.imu_codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, '')
        self.rpy_codec = cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT, '')

    def send(self, t_ns, gyro=(0.0, 0.0, 0.0), accel=FLAT, frame_id='imu_link'):
        codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, frame_id)
        sec, nanosec = divmod(t_ns, NS)
        self.flow.take_cdr(codec.encode(sec, nanosec, (0.0, 0.0, 0.0, 1.0, -1.0) + (0.0,) * 8
                                        + tuple(gyro) + (0.0,) * 9 + tuple(accel) + (0.0,) * 9))

    def outputs(self):
        """Return ``(stamp_ns, frame_id, roll, pitch, yaw)`` of each output."""
        result = []
        for data in self.rpy:
            sec, nanosec, frame_id, rpy = self.rpy_codec.decode(data)
            result.append((sec * NS + nanosec, frame_id.decode(), *rpy))
        return result

    def values(self):
        return self.flow.report(1.0, 0.0)[2]


def test_bad_stamps_are_counted_not_integrated():
    rig = Rig()
    ms = 1_000_000
    base = NOW_NS - 10 * NS
    for t in (1000, 1010, 1010, 1005, 1020, 5000, 5010):
        rig.send(base + t * ms, SPIN_Z)
    rig.send(base + 5020 * ms, (math.nan, 0.0, 0.0))
    rig.send(base + 5040 * ms, SPIN_Z)
    rig.send(base + 100 * ms, SPIN_Z)  # back in time: reset
    rig.send(base + 110 * ms, SPIN_Z)
    yaws = [out[4] for out in rig.outputs()]
    # Integrated: 1000 (first), 1010, 1020, 5010 (after the gap), 5040 (across the NaN),
    # then 100 (back in time: reset, first again) and 110.
    assert yaws == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.06, 0.0, 0.01], abs=1e-4)
    values = rig.values()
    for reason in ('duplicate stamp', 'stamp out of order', 'gap in stamps', 'non-finite input'):
        assert values[f'rejected: {reason}'] == 1, reason
    assert values['time resets'] == 1
    assert values['accepted'] + values['rejected total'] == values['inputs'] == 11


def test_frame_ids_are_taken_overridden_or_filtered():
    rig = Rig()
    for k, frame_id in enumerate(('imu', 'imu', '', 'x' * 300)):
        rig.send(NOW_NS + k * 10 ** 7, frame_id=frame_id)
    assert [out[1] for out in rig.outputs()] == ['imu', 'imu', '', 'x' * 300]
    assert rig.values()['input frame_id'] == ', '.join(sorted(map(repr, ('imu', '', 'x' * 300))))

    rig = Rig(frame_id='sensor', expected_frame_id='imu')
    for k, frame_id in enumerate(('imu', 'other', 'imu')):
        rig.send(NOW_NS + k * 10 ** 7, frame_id=frame_id)
    assert [out[1] for out in rig.outputs()] == ['sensor', 'sensor']
    assert rig.values()['rejected: wrong frame_id'] == 1


def stream_ahead(rig, lead_ns, count, period_ns=5_000_000, wild=()):
    for k in range(count):
        rig.now_ns += period_ns
        rig.send(rig.now_ns + lead_ns + (10 ** 15 if k in wild else 0))


@pytest.mark.parametrize('lead_s', [30.0, 3600.0 * 24])
def test_a_clock_ahead_is_learnt_after_a_run_and_a_wild_stamp_is_still_refused(lead_s):
    rig = Rig()
    stream_ahead(rig, round(lead_s * 1e9), 400, wild={200, 300})
    values = rig.values()
    assert values['rejected: stamp in the future'] == PUBLISHER_CLOCK_RUN - 1 + 2
    assert len(rig.outputs()) == 400 - (PUBLISHER_CLOCK_RUN - 1) - 2
    assert rig.flow.publisher_clock.offset_s == pytest.approx(lead_s, abs=1e-6)
    assert values['time resets'] == 0
    assert [line for line in rig.log.lines if 'clock runs' in line] == [
        f'WARN the publisher\'s clock runs {lead_s:.3f} s ahead of the node\'s: stamps used as '
        f'they come, the future-stamp rule (1.0 s) counts from the later of the two clocks; '
        'synchronise them (NTP, PTP, chrony)']
    level, message, _ = rig.flow.report(1.0, 0.0)
    assert level == WARN and f'publisher clock {lead_s:.3f} s ahead' in message


def test_scattered_wild_stamps_never_make_an_offset():
    rig = Rig()
    # Every third stamp is wild, with the same lead: no run of consecutive ones.
    stream_ahead(rig, 0, 300, wild=set(range(0, 300, 3)))
    assert rig.flow.publisher_clock.offset_s == 0.0
    assert rig.values()['rejected: stamp in the future'] == 100
    assert len(rig.outputs()) == 200
    # A run too short to teach an offset.
    stream_ahead(rig, 0, 50, wild=set(range(PUBLISHER_CLOCK_RUN - 1)))
    assert rig.flow.publisher_clock.offset_s == 0.0


def test_a_clock_behind_is_reported_once_and_keeps_every_sample():
    rig = Rig()
    stream_ahead(rig, -30 * NS, 600)
    assert len(rig.outputs()) == 600
    assert rig.flow.publisher_clock.offset_s == pytest.approx(-30.0, abs=1e-6)
    assert len([line for line in rig.log.lines if 'behind' in line]) == 1
    # A replay faster than real time is never taken for the future.
    for k in range(1000):
        rig.send(rig.now_ns - 30 * NS + k * 10 ** 7)
    assert 'rejected: stamp in the future' not in rig.values()


def test_zero_stamps_take_the_receive_time_and_warn_once():
    rig = Rig()
    for _ in range(100):
        rig.now_ns += 5_000_000
        rig.send(0)
    stamps = [out[0] for out in rig.outputs()]
    assert stamps == [NOW_NS + (k + 1) * 5_000_000 for k in range(100)]
    assert rig.values()[f'caveat: {ZERO_STAMP}'] == 100
    assert len([line for line in rig.log.lines if ZERO_STAMP in line]) == 1


def test_a_calibration_request_is_answered_at_the_end_of_its_window_or_expires():
    rig = Rig(settings=FilterSettings(calibration_time=0.5))
    bias = (0.01, -0.02, 0.005)
    answers = []
    rig.flow.request_calibration(lambda ok, message: answers.append((ok, message)), now_s=0.0)
    for k in range(99):
        rig.send(NOW_NS + k * 5_000_000, bias)
    assert answers == []  # the window (0.5 s at 200 Hz) is still open
    rig.send(NOW_NS + 99 * 5_000_000, bias)
    rig.send(NOW_NS + 100 * 5_000_000, bias)
    assert len(answers) == 1 and answers[0][0], answers
    numbers = [float(v) for v in answers[0][1].split('[')[1].split(']')[0].split(',')]
    assert numbers == pytest.approx(bias, abs=1e-6)

    rig.flow.request_calibration(lambda ok, message: answers.append((ok, message)), now_s=0.0)
    rig.flow.expire_calibrations(now_s=1.0)
    assert len(answers) == 1  # not overdue yet
    rig.flow.expire_calibrations(now_s=3.0)
    assert answers[1] == (False, 'no result within 2.5 s and no sample accepted in the last '
                          '2.0 s: are IMU samples arriving?')

    off = Rig()
    off.flow.request_calibration(lambda ok, message: answers.append((ok, message)))
    assert answers[2][0] is False and 'calibration_time is 0' in answers[2][1]


def test_a_calibration_waits_while_samples_come_slower_than_their_stamps():
    # A starved process: the 0.5 s window's samples take 6 s of wall time.
    rig = Rig(settings=FilterSettings(calibration_time=0.5))
    answers = []
    rig.flow.request_calibration(lambda ok, message: answers.append((ok, message)), now_s=0.0)
    for k in range(101):
        rig.send(NOW_NS + k * 5_000_000)
        rig.flow.expire_calibrations(now_s=k * 0.06)
    assert len(answers) == 1 and answers[0][0], answers

    rig.flow.request_calibration(lambda ok, message: answers.append((ok, message)), now_s=10.0)
    rig.send(NOW_NS + 101 * 5_000_000)
    rig.flow.expire_calibrations(now_s=12.4)  # past the 2.5 s, but a sample came
    assert len(answers) == 1
    rig.flow.expire_calibrations(now_s=14.3)
    assert len(answers) == 1
    rig.flow.expire_calibrations(now_s=14.5)  # 2.1 s without a sample
    assert len(answers) == 2 and not answers[1][0] and 'no sample accepted' in answers[1][1]


def test_the_report_is_ok_for_a_clean_stream():
    rig = Rig()
    for k in range(200):
        rig.send(NOW_NS + k * 5_000_000)
    level, message, values = rig.flow.report(1.0, 0.1)
    assert (level, message) == (OK, 'running'), message
    assert values['inputs'] == values['accepted'] == values['outputs'] == 200
    assert values['input rate (Hz)'] == '200.0'


def test_device_samples_take_the_gyro_temperature_model_and_topic_samples_t_ref():
    from imu_dcm_fusion.core import sensor_model
    offset_ref, slope = (0.01, -0.02, 0.005), (0.001, 0.0, -0.002)
    model = sensor_model.SensorModel(gyro_offset_rad_s=offset_ref,
                                     gyro_temperature_slope_rad_s_per_c=slope,
                                     gyro_reference_temperature_c=25.0)
    # At 35 C the gyro at rest reads o_ref + 10 C * slope.
    raw_gyro = [o + 10.0 * s for o, s in zip(offset_ref, slope)]
    settings = FilterSettings(calibration_time=0.0, rest_detection=False,
                              offset_in_motion=False)
    rig = Rig(settings=settings, sensor_model=model, frame_id='imu_link')
    raw = []
    rig.flow.outputs.raw = raw.append
    times_s = [k * 0.01 for k in range(50)]
    rig.flow.take_batch(times_s, [raw_gyro] * 50, [FLAT] * 50,
                        [NOW_NS - 10 * NS + round(t * 1e9) for t in times_s], [35.0] * 50)
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'imu_link')
    rate = codec.decode(rig.imu[-1])[3][cdr.IMU_ANGULAR_VELOCITY]
    assert rate == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert codec.decode(raw[-1])[3][cdr.IMU_ANGULAR_VELOCITY] == pytest.approx(raw_gyro)

    topic = Rig(settings=settings, sensor_model=model)
    topic.send(NOW_NS - NS, raw_gyro)
    topic.send(NOW_NS - NS + 10_000_000, raw_gyro)
    rate = topic.imu_codec.decode(topic.imu[-1])[3][cdr.IMU_ANGULAR_VELOCITY]
    assert rate == pytest.approx([10.0 * s for s in slope], abs=1e-12)


def test_the_report_gives_the_offset_uncertainty_in_deg_s():
    settings = FilterSettings(calibration_time=0.0)
    rig = Rig(settings=settings)
    rig.send(NOW_NS - NS)
    prior_deg_s = math.degrees(settings.offset_sigma_max_rad_s)
    assert rig.values()['gyro offset sigma (deg/s)'] == f'[{prior_deg_s:.4f}, ' \
        f'{prior_deg_s:.4f}, {prior_deg_s:.4f}]'
    rig.flow.filter.set_gyro_offset((0.0, 0.0, 0.0), (0.001, 0.002, 0.003))
    rig.send(NOW_NS - NS + 10_000_000)
    sigma = [float(v) for v in rig.values()['gyro offset sigma (deg/s)'].strip('[]').split(',')]
    assert sigma == pytest.approx(np.degrees([0.001, 0.002, 0.003]), abs=2e-4)


def test_the_filters_rejections_are_counted_under_their_words():
    rig = Rig(settings=FilterSettings(calibration_time=0.0, accel_saturation_m_s2=19.0))
    ms = 1_000_000
    base = NOW_NS - 10 * NS
    samples = [(SPIN_Z, FLAT), ((200.0, 0.0, 0.0), FLAT), (SPIN_Z, (0.0, 0.0, 2000.0)),
               (SPIN_Z, (0.0, 0.0, 0.0)), (SPIN_Z, (0.0, 0.0, 19.5)), (SPIN_Z, FLAT)]
    for k, (gyro, accel) in enumerate(samples):
        rig.send(base + 10 * k * ms, gyro, accel)
    values = rig.values()
    # The words /diagnostics has always shown, written out: the oracle.
    assert values['rejected: gyro out of range'] == 1
    assert values['rejected: accel out of range'] == 1
    assert values['caveat: gyro only: no gravity direction'] == 1
    assert values['caveat: gyro only: accel saturated'] == 1
    assert values['accepted'] + values['rejected total'] == values['inputs'] == 6
    assert {key for key in values if key.startswith('rejected: ')} == {
        'rejected: gyro out of range', 'rejected: accel out of range'}


def test_the_device_state_is_its_word_on_diagnostics_and_a_lost_device_an_error():
    emu = Mpu6050Emulator()
    imu = Mpu6050(emu, clock_s=emu.time_s, sleep_s=emu.advance)
    assert imu.state is DeviceState.IDLE
    imu.configure()
    imu.start_fifo()
    rig = Rig()

    def shown():
        level, message, values = rig.flow.report(1.0, 0.0, imu.diagnostics(),
                                                 topic_source=False)
        # As the node writes every value into a diagnostic_msgs/KeyValue.
        return level, message, str(values['device state'])

    emu.advance(0.05)
    imu.poll()
    assert imu.state is DeviceState.STREAMING
    assert shown()[2] == 'streaming'
    emu.disconnect(errno.ENXIO)
    for _ in range(20):
        emu.advance(0.005)
        imu.poll()
    assert imu.state is DeviceState.RECOVERING
    level, message, state = shown()
    assert (level, state) == (ERROR, 'recovering') and 'device lost' in message
    imu.close()
    assert shown()[2] == 'closed'
