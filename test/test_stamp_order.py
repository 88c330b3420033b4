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

"""Stamps never go back: the device source starved on purpose, on a host clock the test moves.

The emulated chip, the driver, the shift onto ROS time and the pipeline run
in-process as in the node; the host is a fake whose clocks the test moves:
polls stall long enough for the FIFO to overflow, the thread is held
between reading one clock and the other (what a busy machine, or a
compiled filter step loading on another thread, does to the node), a
frame read breaks midway while the stamps run ahead of the host (a fast
chip), and the system clock steps back.
"""

import numpy as np
import pytest

from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import DcmFilter
from imu_dcm_fusion.device import emulator
from imu_dcm_fusion.ros import cdr, sources, stamps
from imu_dcm_fusion.ros.pipeline import (
    ACCEL_WITH_COVARIANCE_FLOAT64_COUNT, Outputs, SamplePipeline)
import node_harness as harness
from test_sources import config_values

NS = 1_000_000_000
EPOCH_S = 1_700_000_000.0


class FakeHost:
    """A monotonic clock and a system clock on it; the test stalls and steps them."""

    def __init__(self):
        self.t_s = 100.0
        self.system_minus_monotonic_s = EPOCH_S
        self.held_after_node_read_s = 0.0

    def monotonic(self):
        return self.t_s

    def node_ns(self):
        now_ns = round((self.t_s + self.system_minus_monotonic_s) * NS)
        # The thread loses the processor right after this read.
        self.t_s += self.held_after_node_read_s
        self.held_after_node_read_s = 0.0
        return now_ns


def stamps_ns(messages, count):
    """Return the header stamps (ns) of CDR messages whose body holds ``count`` float64s."""
    codec = cdr.StampedFloat64Codec(count, '')
    return np.array([sec * NS + nanosec for sec, nanosec, _, _ in map(codec.decode, messages)])


@pytest.fixture
def starved(monkeypatch):
    """Run the emulated device source 40 s of host time through every kind of starvation."""
    host = FakeHost()
    monkeypatch.setattr(emulator.Mpu6050Emulator, 'realtime', classmethod(
        lambda cls, motion=None, **kwargs: cls(motion, clock_s=host.monotonic,
                                               record_truth=False, **kwargs)))
    out = {name: [] for name in ('imu/data', 'imu/rpy', 'imu/data_raw', 'body/imu/data',
                                 'imu/linear_acceleration')}
    temperature_ns = []
    outputs = Outputs(
        imu=out['imu/data'].append, rpy=out['imu/rpy'].append, raw=out['imu/data_raw'].append,
        body_imu=out['body/imu/data'].append,
        linear_acceleration=out['imu/linear_acceleration'].append,
        temperature=lambda sec, nanosec, frame_id, value: temperature_ns.append(
            sec * NS + nanosec))
    log = harness.ListLog()
    flow = SamplePipeline(DcmFilter(FilterSettings(calibration_time=0.5)), outputs, log,
                          host.node_ns, frame_id='imu_link', body_frame_id='base_link')
    # A chip 2 % fast: until the stamp clock has measured its period (two
    # windows of 1 s), its stamps lead the host; a restart then is a slew.
    device = sources.DeviceSource(
        'sim', config_values(sim__motion='swing', sim__sample_clock_error=0.02), flow, log,
        host.node_ns, lambda name: '')
    rng = np.random.default_rng(21)
    end_s = host.t_s + 40.0
    next_overflow_s, next_broken_read_s = host.t_s + 3.0, host.t_s + 1.8
    stepped_back = False
    while host.t_s < end_s:
        host.t_s += rng.uniform(0.002, 0.008)
        if rng.random() < 0.05:
            host.held_after_node_read_s = rng.uniform(0.005, 0.04)
        if host.t_s > next_overflow_s:  # a poll 0.6 s late: 120 samples, the FIFO holds 73
            host.t_s += 0.6
            next_overflow_s += 5.0
        if host.t_s > next_broken_read_s:  # the FIFO restarts one poll later
            device.emulator.fail_next(1, after_calls=1)
            next_broken_read_s += 4.0
        if not stepped_back and host.t_s > end_s - 30.0:
            host.system_minus_monotonic_s -= 0.25  # NTP steps the system clock back
            stepped_back = True
        device.poll()
    out['imu/temperature'] = temperature_ns
    return out, device.diagnostics(), host


COUNTS = {'imu/data': cdr.IMU_FLOAT64_COUNT, 'imu/data_raw': cdr.IMU_FLOAT64_COUNT,
          'body/imu/data': cdr.IMU_FLOAT64_COUNT, 'imu/rpy': cdr.VECTOR3_STAMPED_FLOAT64_COUNT,
          'imu/linear_acceleration': ACCEL_WITH_COVARIANCE_FLOAT64_COUNT}


def test_every_published_stamp_is_later_than_the_one_before_whatever_the_host_does(starved):
    out, info, host = starved
    for topic, count in COUNTS.items():
        published = stamps_ns(out[topic], count)
        assert len(published) > 3000, topic
        steps_ns = np.diff(published)
        assert np.all(steps_ns > 0), (f'{topic}: {np.sum(steps_ns <= 0)} of {len(published)} '
                                      f'stamps not later, worst {steps_ns.min() / 1e6:.2f} ms')
    temperature = np.array(out['imu/temperature'])
    assert len(temperature) > 20 and np.all(np.diff(temperature) > 0)
    # The starvation happened: overflows, restarts ahead of the host, the clock stepped back.
    assert info['overflows'] >= 5 and info['fifo_resets'] > info['overflows']
    assert info['stamp_slews'] >= 1
    assert info['ros time slews back'] == 1
    # Still on the host's clock: the 0.25 s step back slewed out at 1 %.
    raw = stamps_ns(out['imu/data_raw'], cdr.IMU_FLOAT64_COUNT)
    now_ns = round((host.t_s + host.system_minus_monotonic_s) * NS)
    assert abs(raw[-1] - now_ns) < 0.05 * NS
    assert float(info['ros time slew left (s)']) < 0.01


class Clocks:
    """A device clock and a node clock that a test steps, with reads the test can hold."""

    def __init__(self):
        self.device_s = 5.0
        self.node_minus_device_ns = 1_700_000_000 * NS
        self.hold_s = []  # device time lost after each node clock read

    def device(self):
        return self.device_s

    def node(self):
        now_ns = round(self.device_s * NS) + self.node_minus_device_ns
        if self.hold_s:
            self.device_s += self.hold_s.pop(0)
        return now_ns


def shifted(clocks, shift, times_s):
    clocks.device_s = times_s[-1] + 0.001
    shift.measure()
    return shift.stamps_ns(times_s)


def test_a_reading_held_between_the_clocks_is_not_used():
    clocks = Clocks()
    shift = stamps.DeviceTimeShift(clocks.device, clocks.node)
    first = shifted(clocks, shift, [4.990, 4.995, 5.0])
    clocks.hold_s = [0.030]  # 30 ms between the reads: 30 ms of error
    second = shifted(clocks, shift, [5.005, 5.010])
    offset_ns = clocks.node_minus_device_ns
    np.testing.assert_array_equal(first, np.round(np.array([4.990, 4.995, 5.0]) * NS) + offset_ns)
    np.testing.assert_array_equal(second, np.round(np.array([5.005, 5.010]) * NS) + offset_ns)
    assert shift.slews_back == 0


def test_a_node_clock_stepping_back_is_slewed_out_at_the_servo_rate_and_counted():
    clocks = Clocks()
    shift = stamps.DeviceTimeShift(clocks.device, clocks.node, max_slew=0.01)
    period_s = 0.001
    times_s = 5.0 + period_s * np.arange(1, 30001)
    got = [shifted(clocks, shift, times_s[:10])]
    clocks.node_minus_device_ns -= NS // 10  # 0.1 s back
    for batch in np.array_split(times_s[10:], 1000):
        got.append(shifted(clocks, shift, batch))
    got = np.concatenate(got)
    steps = np.diff(got)
    assert np.all(steps >= (1 - 0.01) * period_s * NS - 1)
    assert shift.slews_back == 1
    # 0.1 s at 1 % of 1 ms per sample: 10 s of samples, then on the new clock.
    settled = times_s > 5.0 + 10.1
    np.testing.assert_array_equal(
        got[settled], np.round(times_s[settled] * NS) + clocks.node_minus_device_ns)


def test_a_node_clock_jumping_ahead_is_followed_at_once():
    clocks = Clocks()
    shift = stamps.DeviceTimeShift(clocks.device, clocks.node)
    shifted(clocks, shift, [4.995, 5.0])
    clocks.node_minus_device_ns += 3600 * NS  # the first NTP sync of a board without a clock
    after = shifted(clocks, shift, [5.005])
    assert after[0] == round(5.005 * NS) + clocks.node_minus_device_ns
    assert shift.steps_forward == 1 and shift.slews_back == 0


def test_a_second_stream_on_the_device_clock_takes_the_shift_the_samples_get():
    clocks = Clocks()
    shift = stamps.DeviceTimeShift(clocks.device, clocks.node, max_slew=0.01)
    assert shift.stamp_ns(4.9) == round(4.9 * NS) + clocks.node_minus_device_ns
    imu = shifted(clocks, shift, [4.990, 4.995, 5.0])
    clocks.node_minus_device_ns -= NS // 10  # the node clock steps back: the shift slews
    imu = np.concatenate([imu, shifted(clocks, shift, [5.005, 5.010])])
    # A field sample between the last two IMU samples is stamped between them.
    assert imu[-2] < shift.stamp_ns(5.0075) < imu[-1]
    assert shift.stamp_ns(5.010) == imu[-1]
