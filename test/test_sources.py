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

"""The device source in-process, without ROS: the emulated MPU-6050 behind the real driver."""

import time

import numpy as np
import pytest
import yaml

from conftest import REPO_ROOT
from imu_dcm_fusion.core.filter_settings import FilterSettings
from imu_dcm_fusion.core.fusion import DcmFilter
from imu_dcm_fusion.ros import cdr, sources
from imu_dcm_fusion.ros.pipeline import Outputs, SamplePipeline
import node_harness as harness


def config_values(**changes):
    """Return the package's parameter file as ``{dotted name: value}``, with ``changes``."""
    tree = yaml.safe_load((REPO_ROOT / 'config' / 'imu_dcm_fusion.yaml').read_text())
    values = {}
    for key, value in tree['/**']['ros__parameters'].items():
        if isinstance(value, dict):
            values.update({f'{key}.{k}': v for k, v in value.items()})
        else:
            values[key] = value
    values.update({k.replace('__', '.'): v for k, v in changes.items()})
    return values


def source(flow, log, **changes):
    return sources.DeviceSource('sim', config_values(**changes), flow, log, time.time_ns,
                                lambda name: '')


def test_the_emulated_chip_streams_into_the_pipeline_at_its_rate():
    rpy = []
    log = harness.ListLog()
    flow = SamplePipeline(DcmFilter(FilterSettings()), Outputs(lambda data: None, rpy.append),
                          log, time.time_ns, frame_id='imu_link')
    device = source(flow, log, sim__motion='static')
    try:
        deadline = time.monotonic() + 20.0
        while len(rpy) < 300 and time.monotonic() < deadline:
            device.poll()
            time.sleep(0.01)
    finally:
        device.close()
    codec = cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT, 'imu_link')
    decoded = [codec.decode(data) for data in rpy]
    stamps_s = np.array([sec + nanosec * 1e-9 for sec, nanosec, _, _ in decoded])
    assert len(stamps_s) >= 300
    assert np.median(np.diff(stamps_s)) == pytest.approx(0.005, rel=0.01)
    assert abs(stamps_s[-1] - time.time()) < 5.0  # on the node's clock
    assert np.max(np.abs(np.degrees([values[:2] for *_, values in decoded[-100:]]))) < 1.0
    assert device.diagnostics()['chip'] == 'MPU-6050/MPU-6000'
    assert 'reading an emulated MPU-6050/MPU-6000 (static motion) at 200.0 Hz' \
        in ' '.join(log.lines)


def test_a_wrong_chip_and_bad_settings_stop_the_start_with_their_codes():
    log = harness.ListLog()
    flow = SamplePipeline(DcmFilter(FilterSettings()), Outputs(print, print), log, time.time_ns)
    with pytest.raises(sources.StartupError, match='wrong device') as error:
        source(flow, log, sim__who_am_i=0x55)
    assert error.value.exit_code == sources.EXIT_WRONG_DEVICE
    with pytest.raises(sources.StartupError, match='sim.gyro_offset_deg_s') as error:
        source(flow, log, sim__gyro_offset_deg_s=[1.0, 2.0])
    assert error.value.exit_code == sources.EXIT_BAD_PARAMETERS
    with pytest.raises(sources.StartupError, match='bad mpu6050 parameter') as error:
        source(flow, log, mpu6050__gyro_range_dps=300)
    assert error.value.exit_code == sources.EXIT_BAD_PARAMETERS


def test_the_die_temperature_goes_out_once_a_second_with_the_last_sample_stamp():
    imu, temperatures = [], []
    log = harness.ListLog()
    outputs = Outputs(imu.append, lambda data: None,
                      temperature=lambda *message: temperatures.append((message, len(imu))))
    flow = SamplePipeline(DcmFilter(FilterSettings()), outputs, log, time.time_ns,
                          frame_id='imu_link')
    device = source(flow, log, sim__motion='static', sim__chip='mpu6500')
    try:
        deadline = time.monotonic() + 30.0
        while len(temperatures) < 3 and time.monotonic() < deadline:
            device.poll()
            time.sleep(0.01)
    finally:
        device.close()
    assert len(temperatures) >= 3
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'imu_link')
    stamps_ns = []
    for (sec, nanosec, frame_id, temperature_c), published in temperatures:
        assert frame_id == 'imu_link'
        assert temperature_c == pytest.approx(25.0, abs=0.01)  # the emulated die
        if published:  # the stamp of the batch's last sample (published after the first ones)
            last_sec, last_nanosec, _, _ = codec.decode(imu[published - 1])
            assert (sec, nanosec) == (last_sec, last_nanosec)
        stamps_ns.append(sec * 10 ** 9 + nanosec)
    gaps_s = np.diff(stamps_ns) * 1e-9
    # Once a second of sample time; on ROS time within the microseconds by
    # which each poll's offset between the two clocks differs.
    assert np.all((gaps_s >= 1.0 - 1e-3) & (gaps_s <= 1.5)), gaps_s
    assert 'MPU-6500 (WHO_AM_I 0x70, profile mpu6500' in ' '.join(log.lines)


def test_a_board_mounted_upside_down_and_turned_gives_the_body_level_through_the_mounting():
    from imu_dcm_fusion.core import mounting
    mounted_rpy_deg = (180.0, 0.0, 90.0)
    rpy = {}
    log = harness.ListLog()
    for body_frame_id in ('', 'base_link'):
        rpy[body_frame_id] = []
        flow = SamplePipeline(
            DcmFilter(FilterSettings()),
            Outputs(lambda data: None, rpy[body_frame_id].append, body_imu=lambda data: None),
            log, time.time_ns, frame_id='imu_link', body_frame_id=body_frame_id,
            mounting=mounting.Mounting(*mounted_rpy_deg))
        device = source(flow, log, sim__motion='static',
                        sim__mounting_rpy_deg=list(mounted_rpy_deg))
        try:
            deadline = time.monotonic() + 20.0
            while len(rpy[body_frame_id]) < 300 and time.monotonic() < deadline:
                device.poll()
                time.sleep(0.01)
        finally:
            device.close()
    codec = cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT, 'imu_link')
    body_codec = cdr.StampedFloat64Codec(cdr.VECTOR3_STAMPED_FLOAT64_COUNT, 'base_link')
    sensor = np.degrees([codec.decode(d)[3] for d in rpy[''][-100:]])
    body = np.degrees([body_codec.decode(d)[3] for d in rpy['base_link'][-100:]])
    # The sensor is upside down (roll +-180); the body, through the mounting, level.
    assert np.all(np.abs(np.abs(sensor[:, 0]) - 180.0) < 1.0)
    assert np.all(np.abs(sensor[:, 1]) < 1.0)
    assert np.max(np.abs(body[:, :2])) < 0.5


def test_a_bad_emulated_mounting_is_refused_with_its_parameter():
    log = harness.ListLog()
    flow = SamplePipeline(DcmFilter(FilterSettings()), Outputs(print, print), log, time.time_ns)
    with pytest.raises(sources.StartupError, match='sim.mounting_rpy_deg') as error:
        source(flow, log, sim__mounting_rpy_deg=[1.0, float('nan'), 0.0])
    assert error.value.exit_code == sources.EXIT_BAD_PARAMETERS


def median_hinge_gyro_error_deg_s(chips, apart_s=0.0):
    """Stream emulated hinge chips, made ``apart_s`` apart; return each one's gyro error.

    ``chips`` maps 'proximal' and/or 'distal' to the chip's configuration
    changes.  The error is the median of |gyro - truth at the stamps - offset|
    over the first 600 samples, deg/s: the truth is the hinge on the wall
    clock, the same for every chip.
    """
    from imu_dcm_fusion.core import simulator
    raw, devices = {}, {}
    log = harness.ListLog()
    try:
        for name, changes in chips.items():
            raw[name] = []
            flow = SamplePipeline(DcmFilter(FilterSettings()),
                                  Outputs(lambda data: None, lambda data: None,
                                          raw=raw[name].append), log, time.time_ns)
            devices[name] = source(flow, log, **changes)
            time.sleep(apart_s)
        deadline = time.monotonic() + 30.0
        while min(map(len, raw.values())) < 600 and time.monotonic() < deadline:
            for device in devices.values():
                device.poll()
            time.sleep(0.01)
    finally:
        for device in devices.values():
            device.close()
    chip_values = {name: config_values(**changes) for name, changes in chips.items()}
    hinge = sources.emulated_hinge(chip_values.get('proximal', chip_values.get('distal')),
                                   chip_values.get('distal', chip_values.get('proximal')))
    motions = {'proximal': hinge.proximal_sensor(), 'distal': hinge.distal_sensor()}
    codec = cdr.StampedFloat64Codec(cdr.IMU_FLOAT64_COUNT, 'imu_link')
    errors = {}
    for name in chips:
        decoded = [codec.decode(data) for data in raw[name][:600]]
        assert len(decoded) == 600, name
        stamps_s = np.array([sec + nanosec * 1e-9 for sec, nanosec, _, _ in decoded])
        gyro = np.array([values[cdr.IMU_ANGULAR_VELOCITY] for *_, values in decoded])
        truth = simulator.ideal_imu(motions[name], stamps_s - sources.SIM_EPOCH_S, 0.005)[1]
        residual_deg_s = np.degrees(gyro - truth) - chips[name]['sim__gyro_offset_deg_s']
        errors[name] = np.median(np.abs(residual_deg_s))
    return errors


# The joint's rate changes by up to 6.6 rad/s^2: a stamp 1 ms off leaves 0.4 deg/s, a time
# line 0.1 s off 40 deg/s.  The clock servo takes its 10 s to learn a chip's rate
# (docs/driver.md), so early stamps are a few ms off; the gyro's noise is 0.03 deg/s.
HINGE_GYRO_TOLERANCE_DEG_S = 1.5


def test_two_emulated_hinge_chips_started_apart_read_one_hinge_at_their_stamps():
    # Two chips of one hinge, started 0.3 s apart, each with its own clock, offset and mounting.
    chips = {'proximal': dict(sim__motion='hinge_proximal', sim__sample_clock_error=0.004,
                              sim__gyro_offset_deg_s=[2.0, -2.0, 1.5],
                              sim__mounting_rpy_deg=[10.0, -5.0, 30.0], sim__seed=1),
             'distal': dict(sim__motion='hinge_distal', sim__sample_clock_error=-0.006,
                            sim__gyro_offset_deg_s=[-1.5, 2.0, -2.0],
                            sim__mounting_rpy_deg=[-20.0, 15.0, -60.0], sim__seed=2)}
    errors = median_hinge_gyro_error_deg_s(chips, apart_s=0.3)
    assert max(errors.values()) < HINGE_GYRO_TOLERANCE_DEG_S, errors


def test_an_emulated_hinge_chip_slow_to_make_reads_the_hinge_at_its_stamps(monkeypatch):
    from imu_dcm_fusion.device import emulator
    # The first emulator of a process can be slow to make (NumPy imports numpy.random on its
    # first use, in the constructor: tens of ms on a loaded host).  The hinge's time line must
    # be the emulator clock's, whenever that clock starts.
    realtime = emulator.Mpu6050Emulator.realtime.__func__

    def slow_realtime(cls, *args, **kwargs):
        time.sleep(0.3)
        return realtime(cls, *args, **kwargs)

    monkeypatch.setattr(emulator.Mpu6050Emulator, 'realtime', classmethod(slow_realtime))
    # The distal chip: it turns with the hinge, whose rate changes fastest.  A time line 0.3 s
    # behind the stamps leaves a median of about 10 deg/s.
    errors = median_hinge_gyro_error_deg_s(
        {'distal': dict(sim__motion='hinge_distal', sim__gyro_offset_deg_s=[-1.5, 2.0, -2.0])})
    assert errors['distal'] < HINGE_GYRO_TOLERANCE_DEG_S, errors
