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

"""The device source's magnetometer in-process, without ROS: found, warned about, published."""

import time

import numpy as np
import pytest

from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import DcmFilter
from imu_dcm_fusion.device.mag_emulator import earth_field_enu_t
from imu_dcm_fusion.ros import cdr, sources
from imu_dcm_fusion.ros.field_input import MAGNETIC_FIELD_FLOAT64_COUNT
from imu_dcm_fusion.ros.pipeline import Outputs, SamplePipeline
import node_harness as harness
from test_sources import config_values

PARTS = {'ak8963': ('mpu9250', 'AK8963'), 'hmc5883l': ('mpu6050', 'HMC5883L'),
         'qmc5883l': ('mpu6050', 'QMC5883L')}


def run(seconds_or_fields, **changes):
    """Start the sim source with ``changes``; poll until that many fields (or seconds)."""
    log = harness.ListLog()
    published = []
    flow = SamplePipeline(DcmFilter(FilterSettings()), Outputs(lambda data: None,
                                                               lambda data: None),
                          log, time.time_ns, frame_id='imu_link')
    flow.field.publish = published.append
    device = sources.DeviceSource('sim', config_values(sim__motion='static', **changes), flow,
                                  log, time.time_ns, lambda name: '')
    try:
        fields, seconds = seconds_or_fields
        deadline = time.monotonic() + seconds
        while len(published) < fields and time.monotonic() < deadline:
            device.poll()
            time.sleep(0.005)
        info = device.diagnostics()
    finally:
        device.close()
    codec = cdr.StampedFloat64Codec(MAGNETIC_FIELD_FLOAT64_COUNT, '')
    decoded = [codec.decode(data) for data in published]
    stamps_ns = np.array([sec * 1_000_000_000 + nanosec for sec, nanosec, _, _ in decoded])
    field_t = np.array([values[:3] for *_, values in decoded]).reshape(-1, 3)
    return log, info, stamps_ns, field_t, flow


@pytest.mark.parametrize('name', sorted(PARTS))
def test_each_emulated_part_streams_imu_mag_in_tesla_in_the_imu_frame(name):
    chip, part = PARTS[name]
    log, info, stamps_ns, field_t, flow = run((150, 60.0), sim__chip=chip,
                                              sim__magnetometer=name)
    assert len(field_t) >= 150
    assert np.all(np.diff(stamps_ns) > 0)
    assert abs(stamps_ns[-1] * 1e-9 - time.time()) < 5.0  # on the node's clock
    # The board lies flat: the world field as it is (noise 0.2-0.3 uT).
    assert np.mean(field_t, axis=0) == pytest.approx(earth_field_enu_t(), abs=0.3e-6)
    assert info['magnetometer'] == part and info['magnetometer overflows'] == 0
    assert f'magnetometer {part} at' in ' '.join(log.lines)
    assert flow.report(1.0, 0.0)[2]['fields used'] > 0


def test_the_hard_and_soft_iron_of_the_emulated_board_are_in_the_published_field():
    soft_iron = np.array([[1.05, 0.02, 0.0], [0.02, 0.97, -0.03], [0.0, -0.03, 1.01]])
    log, info, stamps_ns, field_t, flow = run((100, 60.0), sim__chip='mpu9250',
                                              sim__mag_hard_iron_ut=[30.0, -20.0, 10.0],
                                              sim__mag_soft_iron=soft_iron.ravel().tolist())
    assert np.mean(field_t, axis=0) == pytest.approx(
        soft_iron @ earth_field_enu_t() + np.array([30e-6, -20e-6, 10e-6]), abs=0.3e-6)


def test_an_mpu9250_without_its_ak8963_runs_six_axis_and_says_so_once():
    log, info, stamps_ns, field_t, flow = run((1, 2.0), sim__chip='mpu9250',
                                              sim__magnetometer='none')
    assert len(field_t) == 0
    warnings = [line for line in log.lines if 'no AK8963' in line]
    assert len(warnings) == 1 and 'MPU-6500 die' in warnings[0]
    assert 'MPU-6500 die' in info['magnetometer'] and '6-axis' in info['magnetometer']


def test_magnetometer_none_leaves_the_part_alone():
    log, info, stamps_ns, field_t, flow = run((1, 1.0), sim__chip='mpu9250',
                                              magnetometer='none')
    assert len(field_t) == 0
    assert info['magnetometer'].startswith('none')


def test_a_part_named_and_absent_and_an_impossible_emulation_stop_the_start():
    log = harness.ListLog()
    flow = SamplePipeline(DcmFilter(FilterSettings()), Outputs(print, print), log, time.time_ns)
    with pytest.raises(sources.StartupError, match='hmc5883l: nothing answers') as error:
        sources.DeviceSource('sim', config_values(magnetometer='hmc5883l'), flow, log,
                             time.time_ns, lambda name: '')
    assert error.value.exit_code == sources.EXIT_NO_DEVICE
    with pytest.raises(sources.StartupError, match='sim.magnetometer') as error:
        sources.DeviceSource('sim', config_values(sim__magnetometer='ak8963'), flow, log,
                             time.time_ns, lambda name: '')
    assert error.value.exit_code == sources.EXIT_BAD_PARAMETERS


def test_a_part_named_and_absent_when_the_chip_answers_late_runs_six_axis():
    log = harness.ListLog()
    flow = SamplePipeline(DcmFilter(FilterSettings()), Outputs(lambda data: None,
                                                               lambda data: None),
                          log, time.time_ns, frame_id='imu_link')
    device = sources.DeviceSource('sim', config_values(
        magnetometer='hmc5883l', wait_for_device=True, sim__fault_disconnected=True), flow, log,
        time.time_ns, lambda name: '')
    try:
        assert device.waiting
        device.apply_sim_faults({'sim.fault_disconnected': False})
        deadline = time.monotonic() + 30.0
        while device.waiting and time.monotonic() < deadline:
            device.poll()
            time.sleep(0.005)
        assert not device.waiting
        assert 'hmc5883l: nothing answers' in device.diagnostics()['magnetometer']
    finally:
        device.close()
    assert any('running 6-axis' in line for line in log.lines)
