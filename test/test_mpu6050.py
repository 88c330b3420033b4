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

"""Tests of the MPU-6050 family driver against the register maps and the emulator's truth."""

import errno
import math

import numpy as np
import pytest
from hypothesis import given, settings as hypothesis_settings, strategies as st

from imu_dcm_fusion.core.constants import MPU6050_GYRO_NOISE_DENSITY_RAD_S, STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.core.motions import StaticMotion, SwingMotion
from imu_dcm_fusion.device import clock as stamp_clock
from imu_dcm_fusion.device.emulator import Mpu6050Emulator
from imu_dcm_fusion.device.i2c_faults import (
    Backoff, ChipSettingsError, DeviceIdError, Mpu6050Error)
from imu_dcm_fusion.device.mpu6050 import Mpu6050
from imu_dcm_fusion.device.mpu6050_settings import Mpu6050Settings

G = STANDARD_GRAVITY_M_S2
# RM-MPU-6000A rev. 4.2, written out independently of the driver's tables.
GYRO_CONFIG_VALUE = {250: 0x00, 500: 0x08, 1000: 0x10, 2000: 0x18}
ACCEL_CONFIG_VALUE = {2: 0x00, 4: 0x08, 8: 0x10, 16: 0x18}
GYRO_LSB = {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4}
ACCEL_LSB = {2: 16384.0, 4: 8192.0, 8: 4096.0, 16: 2048.0}
# Per chip, from the datasheets and Linux inv_mpu6050 (docs/driver.md), independently
# of registers.py: WHO_AM_I, temperature LSB/deg C and offset, whether the accelerometer
# filter is in ACCEL_CONFIG2 (0x1D), gyro delay in ms at DLPF_CFG 3 and 6.
CHIPS = {
    'mpu6050': (0x68, 340.0, 36.53, False, {3: 4.8, 6: 18.6}),
    'mpu6500': (0x70, 333.87, 21.0, True, {3: 5.9, 6: 33.48}),
    'mpu9250': (0x71, 333.87, 21.0, True, {3: 5.9, 6: 33.48}),
    'mpu9255': (0x73, 333.87, 21.0, True, {3: 5.9, 6: 33.48}),
    'mpu6515': (0x74, 333.87, 21.0, True, {3: 5.9, 6: 33.48}),
    'clone98': (0x98, 326.8, 25.0, True, {3: 5.9, 6: 33.48}),
    'clone72': (0x72, 340.0, 36.53, True, {3: 4.8, 6: 18.6}),
}
ONLY_DLPF_1_TO_6 = {'mpu6500', 'mpu9250', 'mpu9255', 'mpu6515', 'clone98', 'clone72'}


def make(settings=None, **emu_kwargs):
    """Return an emulator and a configured, streaming driver on its clock."""
    emu = Mpu6050Emulator(**emu_kwargs)
    imu = Mpu6050(emu, settings or Mpu6050Settings(), clock_s=emu.time_s, sleep_s=emu.advance)
    imu.configure()
    imu.start_fifo()
    return emu, imu


def collect(batches):
    """Concatenate batches into index, time, gyro and accel arrays."""
    batches = [b for b in batches if len(b)]
    if not batches:
        return np.zeros(0, int), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    return (np.concatenate([b.index for b in batches]),
            np.concatenate([b.time_s for b in batches]),
            np.concatenate([b.gyro_rad_s for b in batches]),
            np.concatenate([b.accel_m_s2 for b in batches]))


def match_truth(emu, settings, t_s, gyro, accel):
    """Match each returned sample to its truth sample; check the values exactly.

    The sample stamped ``t`` was taken in ``(t - period/2, t + period/2]``
    (module docstring of mpu6050).  Returns the truth row of each sample.
    Fails if no sample lies there, or if any value differs from the counts
    the emulator put in its registers (a torn or shifted frame would).
    """
    truth = emu.truth()
    period = settings.sample_period_s
    rows = np.searchsorted(truth.time_s, t_s - period / 2 + 1e-6 * period)
    assert np.all(rows < len(truth.time_s))
    assert np.all(np.abs(truth.time_s[rows] - t_s) <= period / 2 + 1e-9)
    assert np.all(truth.in_fifo[rows])
    gyro_scale = math.radians(1.0) / GYRO_LSB[settings.gyro_range_dps]
    accel_scale = G / ACCEL_LSB[settings.accel_range_g]
    np.testing.assert_allclose(gyro, truth.gyro_counts[rows] * gyro_scale, rtol=0, atol=1e-12)
    np.testing.assert_allclose(accel, truth.accel_counts[rows] * accel_scale, rtol=0,
                               atol=1e-12)
    return rows


class RecordingBus:
    """A fake bus that records every call and serves fixed register contents."""

    def __init__(self, registers=None):
        self.registers = dict(registers or {})
        self.log = []
        self.closed = False

    def read_byte_data(self, addr, register, force=None):
        self.log.append(('read', register, 1))
        return self.registers.get(register, 0)

    def read_i2c_block_data(self, addr, register, length, force=None):
        self.log.append(('read', register, length))
        value = self.registers.get(register, 0)
        if isinstance(value, (bytes, list)):
            return list(value)[:length]
        return [self.registers.get(register + i, 0) for i in range(length)]

    def write_byte_data(self, addr, register, value, force=None):
        self.log.append(('write', register, value))
        self.registers[register] = value

    def close(self):
        self.closed = True


# -- settings ---------------------------------------------------------------------------

@pytest.mark.parametrize('field, value', [
    ('bus', -1), ('bus', 1.0), ('address', 0x6A), ('address', 0x50), ('gyro_range_dps', 300),
    ('gyro_range_dps', True), ('accel_range_g', 3), ('dlpf_cfg', 7), ('dlpf_cfg', -1),
    ('sample_rate_hz', 0.0), ('sample_rate_hz', -5.0), ('sample_rate_hz', float('nan')),
    ('sample_rate_hz', 300.0), ('sample_rate_hz', 2000.0), ('sample_rate_hz', True)])
def test_settings_reject_bad_fields_naming_them(field, value):
    with pytest.raises(ValueError, match=field):
        Mpu6050Settings(**{field: value})


def test_settings_inexact_rate_names_nearest_valid_rates():
    with pytest.raises(ValueError, match=r'nearest: 333\.333, 250'):
        Mpu6050Settings(sample_rate_hz=300.0)


@pytest.mark.parametrize('dlpf, rate_hz, div', [
    (3, 200.0, 4), (3, 1000.0, 0), (3, 1000.0 / 3.0, 2), (1, 3.90625, 255), (0, 1000.0, 7),
    (0, 500.0, 15), (0, 100.0, 79), (6, 5.0, 199)])
def test_sample_rate_maps_to_divider(dlpf, rate_hz, div):
    settings = Mpu6050Settings(dlpf_cfg=dlpf, sample_rate_hz=rate_hz)
    assert settings.smplrt_div == div
    base_hz = 8000.0 if dlpf == 0 else 1000.0
    assert settings.sample_period_s == pytest.approx((1 + div) / base_hz, rel=1e-12)


def test_defaults_are_the_papers_ranges():
    s = Mpu6050Settings()
    assert (s.bus, s.address, s.gyro_range_dps, s.accel_range_g, s.dlpf_cfg,
            s.sample_rate_hz) == (1, 0x68, 250, 2, 3, 200.0)


# -- configuration registers -------------------------------------------------------------

@pytest.mark.parametrize('gyro_dps', [250, 500, 1000, 2000])
@pytest.mark.parametrize('accel_g', [2, 4, 8, 16])
def test_configure_writes_range_registers(gyro_dps, accel_g):
    settings = Mpu6050Settings(gyro_range_dps=gyro_dps, accel_range_g=accel_g)
    emu, _ = make(settings)
    assert emu.peek(0x1B) == GYRO_CONFIG_VALUE[gyro_dps]
    assert emu.peek(0x1C) == ACCEL_CONFIG_VALUE[accel_g]
    assert emu.peek(0x6B) == 0x01  # awake, CLKSEL = 1 (PLL, gyro X)
    assert emu.peek(0x23) == 0xF8  # TEMP, XG, YG, ZG, ACCEL into the FIFO
    assert emu.peek(0x6A) == 0x40  # FIFO enabled


@pytest.mark.parametrize('chip', CHIPS)
@pytest.mark.parametrize('dlpf', range(7))
@pytest.mark.parametrize('rate_hz', [1000.0, 200.0])
def test_configure_writes_dlpf_and_divider(chip, dlpf, rate_hz):
    settings = Mpu6050Settings(dlpf_cfg=dlpf, sample_rate_hz=rate_hz)
    if dlpf == 0 and chip in ONLY_DLPF_1_TO_6:
        # The divider does not apply: 8 kHz out.  Refused before any write.
        emu = Mpu6050Emulator(chip=chip)
        imu = Mpu6050(emu, settings, clock_s=emu.time_s, sleep_s=emu.advance)
        with pytest.raises(ChipSettingsError, match='dlpf_cfg 0.*SMPLRT_DIV'):
            imu.start()
        assert emu.peek(0x6B) == 0x40
        with pytest.raises(ValueError, match='dlpf_cfg 0'):
            Mpu6050Settings(dlpf_cfg=0, sample_rate_hz=rate_hz, chip=chip)
        return
    emu, imu = make(settings, chip=chip)
    base_hz = 8000.0 if dlpf == 0 else 1000.0
    assert emu.peek(0x1A) == dlpf
    assert emu.peek(0x19) == round(base_hz / rate_hz) - 1
    assert emu.peek(0x1D) == (dlpf if CHIPS[chip][3] else 0)
    assert imu.chip.name == chip and imu.who_am_i == CHIPS[chip][0]


def test_configure_identifies_before_writing_and_waits_after_reset():
    bus = RecordingBus({0x75: 0x68, 0x19: [4, 3, 0, 0]})
    log = bus.log
    imu = Mpu6050(bus, clock_s=lambda: 0.0, sleep_s=lambda s: log.append(('sleep', s)))
    imu.configure()
    assert log[0] == ('read', 0x75, 1)
    assert log[1] == ('write', 0x6B, 0x80)
    assert log[2][0] == 'sleep' and log[2][1] >= 0.1
    assert log[3] == ('write', 0x6B, 0x01)
    assert ('write', 0x19, 4) in log and ('write', 0x1A, 3) in log
    assert ('write', 0x1B, 0) in log and ('write', 0x1C, 0) in log
    imu.close()
    assert bus.closed


def test_configure_detects_dropped_writes():
    bus = RecordingBus({0x75: 0x68, 0x19: [0, 0, 0, 0]})
    bus.write_byte_data = lambda *args, **kw: None
    imu = Mpu6050(bus, clock_s=lambda: 0.0, sleep_s=lambda s: None)
    with pytest.raises(Mpu6050Error, match='read back'):
        imu.configure()


@pytest.mark.parametrize('found', [0x12, 0x55, 0x69, 0x34])
def test_unknown_who_am_i_is_refused_before_any_write_naming_the_override(found):
    emu = Mpu6050Emulator(who_am_i=found)
    imu = Mpu6050(emu, clock_s=emu.time_s, sleep_s=emu.advance)
    with pytest.raises(DeviceIdError) as info:
        imu.configure()
    message = str(info.value)
    assert f'reads 0x{found:02X}' in message
    for known in ('0x68', '0x70', '0x71', '0x72', '0x73', '0x74', '0x98'):
        assert known in message
    assert 'accept_who_am_i' in message and 'mpu6050.chip' in message
    assert info.value.found == found and info.value.register == 0x75
    assert emu.peek(0x6B) == 0x40  # still asleep: nothing was written
    assert imu.chip is None


@pytest.mark.parametrize('found', [0x00, 0xFF])
def test_absent_chip_ids_are_refused_even_if_listed(found):
    emu = Mpu6050Emulator(who_am_i=found)
    imu = Mpu6050(emu, clock_s=emu.time_s, sleep_s=emu.advance)
    with pytest.raises(DeviceIdError, match=f'0x{found:02X}: no chip answers'):
        imu.configure()
    assert emu.peek(0x6B) == 0x40
    with pytest.raises(ValueError, match='never accepted'):
        Mpu6050Settings(accept_who_am_i=f'0x{found:02X}')


@pytest.mark.parametrize('chip', CHIPS)
def test_every_known_id_is_accepted_with_its_profile(chip):
    who_am_i = CHIPS[chip][0]
    emu, imu = make(who_am_i=who_am_i)  # the emulator picks the part from the ID
    assert imu.chip.name == chip and imu.who_am_i == who_am_i
    assert str(imu.chip) == imu.diagnostics()['chip'] != ''
    assert imu.diagnostics()['who_am_i'] == f'0x{who_am_i:02X}'


def test_accept_list_and_chip_override_drive_an_unknown_id():
    settings = Mpu6050Settings(accept_who_am_i='0x55, 0x12')
    assert settings.accepted_ids == (0x12, 0x55)
    emu, imu = make(settings, who_am_i=0x55)
    assert imu.chip.name == 'mpu6050'  # auto: an accepted unknown ID is driven as an MPU-6050
    emu.advance(0.05)
    assert len(imu.poll()) == 10
    # An MPU-6500 answering 0x55: the chip setting names its profile.
    emu, imu = make(Mpu6050Settings(accept_who_am_i=[0x55], chip='mpu6500'), who_am_i=0x55,
                    chip='mpu6500', temperature_c=40.0)
    assert imu.chip.name == 'mpu6500' and emu.peek(0x1D) == 3
    emu.advance(0.05)
    batch = imu.poll()
    assert len(batch) == 10
    np.testing.assert_allclose(batch.temperature_c, 40.0, atol=0.5 / 333.87)
    # The chip setting alone accepts no unknown ID.
    emu = Mpu6050Emulator(who_am_i=0x55)
    with pytest.raises(DeviceIdError, match='0x55'):
        Mpu6050(emu, Mpu6050Settings(chip='mpu6500'), clock_s=emu.time_s,
                sleep_s=emu.advance).configure()


@pytest.mark.parametrize('field, value, words', [
    ('chip', 'mpu6051', 'mpu6500'), ('accept_who_am_i', '0x72, zz', "'zz' is not a number"),
    ('accept_who_am_i', '0x100', 'not a byte'), ('accept_who_am_i', [True], 'not a byte')])
def test_chip_settings_are_validated(field, value, words):
    with pytest.raises(ValueError, match=words):
        Mpu6050Settings(**{field: value})


# -- scaling, byte order, sign -----------------------------------------------------------

def burst_bus(accel_counts, temp_count, gyro_counts):
    raw = np.array([*accel_counts, temp_count, *gyro_counts], dtype='>i2').tobytes()
    return RecordingBus({0x3B: raw})


@pytest.mark.parametrize('accel_g', [2, 4, 8, 16])
@pytest.mark.parametrize('gyro_dps', [250, 500, 1000, 2000])
def test_burst_scaling_for_every_range(accel_g, gyro_dps):
    accel_counts, gyro_counts = (16384, -8192, -32768), (131, -1, 32767)
    bus = burst_bus(accel_counts, -521, gyro_counts)
    settings = Mpu6050Settings(accel_range_g=accel_g, gyro_range_dps=gyro_dps)
    sample = Mpu6050(bus, settings, clock_s=lambda: 12.5).read_sample()
    assert bus.log == [('read', 0x3B, 14)]  # one burst, never byte by byte
    np.testing.assert_allclose(sample.accel_m_s2,
                               np.array(accel_counts) / ACCEL_LSB[accel_g] * G, rtol=1e-12)
    np.testing.assert_allclose(sample.gyro_rad_s,
                               np.radians(np.array(gyro_counts) / GYRO_LSB[gyro_dps]),
                               rtol=1e-12)
    assert sample.temperature_c == pytest.approx(-521 / 340 + 36.53)
    assert sample.time_s == 12.5


def test_burst_byte_order_is_big_endian_twos_complement():
    raw = bytes([0x01, 0x02, 0xFF, 0xFF, 0x80, 0x00, 0x00, 0x00,
                 0x7F, 0xFF, 0xC0, 0x00, 0xFF, 0x7B])
    sample = Mpu6050(RecordingBus({0x3B: raw}), clock_s=lambda: 0.0).read_sample()
    np.testing.assert_allclose(sample.accel_m_s2 / G * 16384, [258, -1, -32768])
    np.testing.assert_allclose(np.degrees(sample.gyro_rad_s) * 131, [32767, -16384, -133])
    assert sample.temperature_c == pytest.approx(36.53)


def test_burst_read_from_emulator_flat_at_rest():
    emu = Mpu6050Emulator(StaticMotion(), noise=False, temperature_c=25.0)
    imu = Mpu6050(emu, clock_s=emu.time_s, sleep_s=emu.advance)
    imu.configure()
    emu.advance(0.01)
    sample = imu.read_sample()
    np.testing.assert_allclose(sample.accel_m_s2, [0.0, 0.0, G], atol=1e-9)
    np.testing.assert_allclose(sample.gyro_rad_s, [0.0, 0.0, 0.0], atol=1e-12)
    assert abs(sample.temperature_c - 25.0) <= 0.5 / 340


def test_fifo_frames_scale_negative_values_and_saturate():
    class Spin:
        """Spin about z faster than the +-250 deg/s range, lying upside down."""

        def orientation(self, t_s):
            half = 0.5 * math.radians(400.0) * np.asarray(t_s)
            flip = np.array([0.0, 1.0, 0.0, 0.0])  # 180 deg about x
            spin = np.stack([np.cos(half), 0 * half, 0 * half, np.sin(half)], axis=1)
            from imu_dcm_fusion.core import quaternion
            return quaternion.multiply(spin, flip)

        def linear_acceleration(self, t_s):
            return np.zeros((len(t_s), 3))

    emu, imu = make(Mpu6050Settings(sample_rate_hz=100.0), motion=Spin(), noise=False)
    emu.advance(0.2)
    batch = imu.read_fifo()
    assert len(batch) == 20
    # Upside down, the specific force reads -g on z; the body spins at -400 deg/s
    # about its z (flipped), beyond full scale: clipped to -32768 counts.
    np.testing.assert_allclose(batch.accel_m_s2[:, 2], -G, atol=G / 16384)
    np.testing.assert_allclose(batch.gyro_rad_s[:, 2], math.radians(-32768 / 131.0), rtol=1e-12)


# -- FIFO streaming ----------------------------------------------------------------------

def test_sixty_seconds_at_1khz_arrive_complete_in_order_within_half_a_period():
    settings = Mpu6050Settings(sample_rate_hz=1000.0, dlpf_cfg=1)
    bias = (0.02, -0.01, 0.005)
    emu, imu = make(settings, motion=SwingMotion(period_s=3.0, repetitions=3, rest_s=3.0),
                    gyro_bias_rad_s=bias, seed=7)
    start_s = emu.time_s()
    rng = np.random.default_rng(1)
    batches = []
    while emu.time_s() - start_s < 60.0:
        # Irregular polls, 1-12 ms apart, like a Python timer that stalls.
        emu.advance(rng.uniform(0.001, 0.012))
        batches.append(imu.read_fifo())
    emu.advance(0.002)
    batches.append(imu.read_fifo())
    index, t_s, gyro, accel = collect(batches)
    truth = emu.truth()
    produced = truth.time_s[truth.in_fifo]
    assert len(index) == len(produced) >= 60000
    np.testing.assert_array_equal(index, np.arange(len(index)))
    # An exact chip clock: the servo only trims the start-up phase, so the
    # steps stay within 0.1 % of the period.
    period = 1e-3
    np.testing.assert_allclose(np.diff(t_s), period, rtol=1e-3, atol=0)
    assert np.max(np.abs(t_s - produced)) <= period / 2 + 1e-9
    rows = match_truth(emu, settings, t_s, gyro, accel)
    np.testing.assert_array_equal(rows, np.flatnonzero(truth.in_fifo))
    # Against the noise-free truth: bias + 6 sigma of white noise + half an LSB.
    gyro_sigma = MPU6050_GYRO_NOISE_DENSITY_RAD_S * math.sqrt(188.0)
    gyro_err = gyro - truth.gyro_rad_s[rows] - np.array(bias)
    assert np.max(np.abs(gyro_err)) < 6 * gyro_sigma + 0.5 * math.radians(1 / 131.0)
    accel_sigma = 400e-6 * G * math.sqrt(184.0)
    accel_err = accel - truth.accel_m_s2[rows]
    assert np.max(np.abs(accel_err)) < 6 * accel_sigma + 0.5 * G / 16384
    c = imu.counters
    assert (c.samples, c.lost_samples, c.overflows, c.i2c_errors) == (len(index), 0, 0, 0)


@pytest.mark.parametrize('clock_error', [0.01, -0.01])
def test_stamps_follow_the_host_clock_of_an_off_rate_chip(clock_error):
    # Ten minutes at 1 kHz of a chip 1 % fast or slow, polled 1-12 ms apart:
    # nominal-period stamps would end 6 s off.
    settings = Mpu6050Settings(sample_rate_hz=1000.0, dlpf_cfg=1)
    emu, imu = make(settings, noise=False, sample_clock_error=clock_error, seed=5)
    rng = np.random.default_rng(2)
    batches = []
    while emu.time_s() < 600.0:
        emu.advance(rng.uniform(0.001, 0.012))
        batches.append(imu.read_fifo())
    index, t_s, _, _ = collect(batches)
    truth = emu.truth()
    produced = truth.time_s[truth.in_fifo]
    assert len(index) == len(produced) >= 590000
    np.testing.assert_array_equal(index, np.arange(len(index)))
    period = settings.sample_period_s
    error = np.abs(t_s - produced)
    # Start-up transient until the period is measured (docs/driver.md: about
    # 20 ms; 40 ms with the loop's integrator alone), then locked within a
    # period from 30 s on (90 s), and within a tenth of one over the last minute.
    assert np.max(error) < 0.025
    assert np.max(error[produced > 30.0]) < period
    assert np.max(error[produced > 540.0]) < 0.1 * period
    step = np.diff(t_s)
    assert np.all(step > 0)
    # The step changes by more than 0.5 % of a period from one sample to
    # the next only once, where the measured period takes over (by the
    # chip's 1 % and a change of slew), then slowly: by 0.01 % once locked.
    change = np.abs(np.diff(step))
    jumps = np.flatnonzero(change > 5e-3 * period)
    assert len(jumps) == 1 and produced[jumps[0] + 2] < 3.0
    assert change[jumps[0]] < (abs(clock_error) + stamp_clock.MAX_SLEW) * period
    assert np.max(change[produced[2:] > 120.0]) < 1e-4 * period
    d = imu.diagnostics()
    assert d['sample_rate_est_hz'] == pytest.approx(1000.0 * (1 + clock_error), rel=1e-5)
    assert abs(d['clock_offset_s']) < 0.1 * period


@pytest.mark.parametrize('rate_hz, ramp_per_s', [(1000.0, 6.7e-6), (200.0, -6.7e-6)])
def test_stamps_track_a_chip_clock_drifting_with_temperature(rate_hz, ramp_per_s):
    # The rate error ramps by 0.4 % over ten minutes (the +-1 % the datasheet
    # allows over -40..85 C, for a chip warming by about 50 C).  A ramp leaves
    # the servo a steady lag of about 100 s times the ramp: 0.7 ms here.
    settings = Mpu6050Settings(sample_rate_hz=rate_hz, dlpf_cfg=1)
    emu, imu = make(settings, noise=False, sample_clock_error=0.005, seed=6)
    rng = np.random.default_rng(3)
    batches = []
    while emu.time_s() < 600.0:
        second = math.floor(emu.time_s())
        emu.advance(rng.uniform(0.001, 0.012))
        if math.floor(emu.time_s()) > second:  # a new rate each second
            emu.set_sample_clock_error(0.005 + ramp_per_s * emu.time_s())
        batches.append(imu.read_fifo())
    index, t_s, _, _ = collect(batches)
    truth = emu.truth()
    produced = truth.time_s[truth.in_fifo]
    assert len(index) == len(produced)
    np.testing.assert_array_equal(index, np.arange(len(index)))
    # The emulator changes the period without a phase step.
    periods = np.diff(produced) * rate_hz
    errors = sorted((0.005, 0.005 + ramp_per_s * 600.0))
    assert np.all(periods > 1.0 / (1.0 + errors[1]) - 1e-9)
    assert np.all(periods < 1.0 / (1.0 + errors[0]) + 1e-9)
    error_s = np.abs(t_s - produced)
    assert np.max(error_s[produced > 120.0]) < 1e-3
    assert np.all(np.diff(t_s) > 0)
    rate_now_hz = rate_hz * (1.0 + emu.sample_clock_error)
    assert imu.diagnostics()['sample_rate_est_hz'] == pytest.approx(rate_now_hz, rel=3e-4)


def test_rate_estimate_is_bounded_to_three_percent():
    settings = Mpu6050Settings(sample_rate_hz=200.0)
    emu, imu = make(settings, noise=False, sample_clock_error=0.045)
    batches = []
    while emu.time_s() < 60.0:
        emu.advance(0.004)
        batches.append(imu.poll())
    _, t_s, _, _ = collect(batches)
    assert np.all(np.diff(t_s) > 0)
    assert imu.diagnostics()['sample_rate_est_hz'] == pytest.approx(200.0 / 0.97, rel=1e-9)
    assert imu.counters.fifo_faults == 0


def test_period_estimate_survives_an_overflow_and_stamps_jump_only_there():
    settings = Mpu6050Settings(sample_rate_hz=200.0)
    emu, imu = make(settings, noise=False, sample_clock_error=-0.01)
    batches = []
    for _ in range(12000):  # 60 s
        emu.advance(0.005)
        batches.append(imu.read_fifo())
    rate_before = imu.diagnostics()['sample_rate_est_hz']
    emu.advance(1.0)  # overflows the FIFO
    assert len(imu.read_fifo()) == 0 and imu.counters.overflows == 1
    for _ in range(200):
        emu.advance(0.005)
        batches.append(imu.read_fifo())
    assert imu.diagnostics()['sample_rate_est_hz'] == pytest.approx(rate_before, rel=1e-4)
    index, t_s, gyro, accel = collect(batches)
    after = index >= index[-200]
    match_truth(emu, settings, t_s[after], gyro[after], accel[after])


@pytest.mark.parametrize('chip', CHIPS)
def test_overflow_is_detected_counted_and_recovered(chip):
    settings = Mpu6050Settings(sample_rate_hz=1000.0, dlpf_cfg=1)
    emu, imu = make(settings, motion=SwingMotion(), seed=3, chip=chip)
    batches = []
    for _ in range(200):
        emu.advance(0.005)
        batches.append(imu.read_fifo())
    emu.advance(0.300)  # the FIFO holds 36 or 73 ms at 1 kHz
    stalled = imu.read_fifo()
    assert len(stalled) == 0 and imu.counters.overflows == 1
    for _ in range(200):
        emu.advance(0.005)
        batches.append(imu.read_fifo())
    index, t_s, gyro, accel = collect(batches)
    rows = match_truth(emu, settings, t_s, gyro, accel)
    gap = np.flatnonzero(np.diff(index) > 1)
    assert len(gap) == 1
    true_lost = rows[gap[0] + 1] - rows[gap[0]] - 1
    counted = imu.counters.lost_samples
    assert abs(counted - true_lost) <= 1 and true_lost >= 290
    assert stalled.lost == counted and index[gap[0] + 1] - index[gap[0]] - 1 == counted
    assert np.all(np.diff(rows) >= 1)
    assert np.all(np.diff(rows)[np.diff(index) == 1] == 1)


def test_overflow_during_a_slow_read_never_returns_shifted_frames():
    # Every bus call takes 3 ms of emulated time, longer than the two frames
    # it reads last, so the FIFO can overflow while it is being read.
    ticks = [0.0]

    def slow_clock():
        return ticks[0]

    emu = Mpu6050Emulator(SwingMotion(), clock_s=slow_clock, seed=5)
    original = emu._check_call

    def slow_call(addr):
        ticks[0] += 0.003
        original(addr)

    emu._check_call = slow_call
    settings = Mpu6050Settings(sample_rate_hz=1000.0, dlpf_cfg=1)
    imu = Mpu6050(emu, settings, clock_s=emu.time_s, sleep_s=lambda s: None)
    imu.configure()
    imu.start_fifo()
    batches = []
    for i in range(300):
        ticks[0] += 0.080 if i % 3 == 0 else 0.002
        batches.append(imu.read_fifo())
    assert imu.counters.overflows > 10
    index, t_s, gyro, accel = collect(batches)
    assert len(index) > 500 and np.all(np.diff(index) > 0)
    match_truth(emu, settings, t_s, gyro, accel)


# -- faults ------------------------------------------------------------------------------

def test_bus_error_becomes_driver_error_with_register_and_errno():
    emu, imu = make()
    emu.fail_next(1, errno.EIO)
    with pytest.raises(Mpu6050Error, match=r'FIFO_COUNTH \(0x72\).*0x68 on bus 1.*Errno 5') as e:
        imu.read_fifo()
    assert (e.value.register, e.value.errno) == (0x72, errno.EIO)
    assert imu.counters.i2c_errors == 1
    # The FIFO was not touched: nothing is lost.
    emu.advance(0.05)
    assert len(imu.read_fifo()) == 10 and imu.counters.fifo_resets == 0


def test_error_while_reading_frames_costs_a_fifo_reset_not_a_torn_frame():
    settings = Mpu6050Settings()
    emu, imu = make(settings, motion=SwingMotion())
    emu.advance(0.05)
    emu.fail_next(1, errno.EREMOTEIO, after_calls=2)  # count, first chunk, then fail
    with pytest.raises(Mpu6050Error, match='FIFO_R_W') as e:
        imu.read_fifo()
    assert e.value.errno == errno.EREMOTEIO
    emu.advance(0.05)
    resynced = imu.read_fifo()
    assert len(resynced) == 0 and resynced.lost == imu.counters.lost_samples == 20
    assert imu.counters.fifo_resets == 1
    emu.advance(0.05)
    batch = imu.read_fifo()
    assert len(batch) == 10
    np.testing.assert_array_equal(batch.index, np.arange(20, 30))
    match_truth(emu, settings, batch.time_s, batch.gyro_rad_s, batch.accel_m_s2)


@pytest.mark.parametrize('chip', CHIPS)
def test_transient_errors_never_yield_a_torn_sample(chip):
    settings = Mpu6050Settings(sample_rate_hz=500.0, dlpf_cfg=2)
    emu, imu = make(settings, motion=SwingMotion(), seed=11, chip=chip)
    emu.error_probability = 0.03
    batches = []
    for _ in range(4000):
        emu.advance(0.005)
        batches.append(imu.poll())
    index, t_s, gyro, accel = collect(batches)
    rows = match_truth(emu, settings, t_s, gyro, accel)
    assert np.all(np.diff(index) > 0)
    assert imu.counters.i2c_errors == emu.errors_raised > 100
    assert len(index) > 0.8 * 20.0 * 500.0
    skips, true_skips = np.diff(index) - 1, np.diff(rows) - 1
    assert np.all(np.abs(skips - true_skips) <= 1)
    last = max(i for i, b in enumerate(batches) if len(b))
    assert sum(b.lost for b in batches[:last + 1]) == skips.sum() > 0


def test_disconnect_recovers_with_backoff_and_skips_lost_samples():
    settings = Mpu6050Settings(sample_rate_hz=200.0)
    emu, imu = make(settings, motion=SwingMotion(), seed=2)
    batches = []
    for _ in range(200):
        emu.advance(0.005)
        batches.append(imu.poll())
    emu.disconnect(errno.ENXIO)
    calls_before = emu.calls
    for _ in range(600):  # 3 s away
        emu.advance(0.005)
        assert len(imu.poll()) == 0
    assert imu.diagnostics()['state'] == 'recovering'
    assert 'Errno 6' in imu.diagnostics()['last_error']
    # Back-off: a handful of attempts in 3 s, not one per poll.
    assert emu.calls - calls_before < 20
    emu.reconnect()
    for _ in range(1200):
        emu.advance(0.005)
        batches.append(imu.poll())
    assert imu.diagnostics()['state'] == 'streaming'
    assert imu.counters.reconnects == 1
    index, t_s, gyro, accel = collect(batches)
    rows = match_truth(emu, settings, t_s, gyro, accel)
    gap = np.flatnonzero(np.diff(index) > 1)
    assert len(gap) == 1
    skipped = index[gap[0] + 1] - index[gap[0]] - 1
    lost_time_s = t_s[gap[0] + 1] - t_s[gap[0]] - settings.sample_period_s
    assert skipped == imu.counters.lost_samples
    assert skipped == pytest.approx(lost_time_s * 200.0, abs=1)
    assert skipped > 3.0 * 200.0
    assert np.all(np.diff(rows)[np.diff(index) == 1] == 1)


def unplug_after(emu, calls):
    """Pull the adapter once ``calls`` more bus calls have reached the chip."""
    original = emu._check_call
    target = emu.calls + calls

    def check_call(addr):
        original(addr)
        if emu.calls == target:
            emu.unplug_adapter()

    emu._check_call = check_call


def test_vanished_adapter_recovers_through_the_bus_factory():
    settings = Mpu6050Settings(sample_rate_hz=200.0)
    emu = Mpu6050Emulator(SwingMotion(), seed=8)
    opened = []

    def factory():
        bus = emu.open_bus()
        opened.append(bus)
        return bus

    imu = Mpu6050(factory(), settings, clock_s=emu.time_s, sleep_s=emu.advance,
                  bus_factory=factory)
    imu.configure()
    imu.start_fifo()
    batches = []
    for _ in range(200):
        emu.advance(0.005)
        batches.append(imu.poll())
    # Gone in the middle of a FIFO read: count and two 2-frame chunks of ten frames.
    emu.advance(0.05)
    unplug_after(emu, 3)
    calls_before = emu.calls
    assert len(imu.poll()) == 0
    for _ in range(600):  # 3 s unplugged
        emu.advance(0.005)
        assert len(imu.poll()) == 0
    d = imu.diagnostics()
    assert d['state'] == 'recovering' and imu.bus_lost
    assert 're-opening I2C bus 1 failed: [Errno 2]' in d['last_error']
    # One failed transfer, then none: a dead descriptor is not retried, the
    # back-off attempts only try to open the bus.
    assert emu.calls - calls_before == 4 and imu.counters.i2c_errors == 1
    assert opened[0].closed and len(opened) == 1
    emu.plug_adapter()
    for _ in range(1200):
        emu.advance(0.005)
        batches.append(imu.poll())
    c = imu.counters
    assert imu.diagnostics()['state'] == 'streaming'
    assert (c.bus_reopens, c.reconnects, c.i2c_errors) == (1, 1, 1)
    assert imu.diagnostics()['bus_reopens'] == 1
    assert len(opened) == 2 and imu.bus is opened[1]
    with pytest.raises(OSError) as info:  # the old handle stays dead
        opened[0].read_byte_data(0x68, 0x75)
    assert info.value.errno == errno.EBADF
    index, t_s, gyro, accel = collect(batches)
    rows = match_truth(emu, settings, t_s, gyro, accel)  # no torn or shifted sample
    gap = np.flatnonzero(np.diff(index) > 1)
    assert len(gap) == 1
    skipped = index[gap[0] + 1] - index[gap[0]] - 1
    assert skipped == c.lost_samples
    lost_time_s = t_s[gap[0] + 1] - t_s[gap[0]] - settings.sample_period_s
    assert skipped == pytest.approx(lost_time_s * 200.0, abs=1) and skipped > 3.0 * 200.0
    assert np.all(np.diff(rows)[np.diff(index) == 1] == 1)
    assert len(batches[-1]) >= 1


def test_vanished_adapter_without_a_factory_is_retried_on_the_dead_bus():
    emu, imu = make(seed=9)
    emu.advance(0.05)
    imu.poll()
    emu.unplug_adapter()
    emu.plug_adapter()
    for _ in range(600):
        emu.advance(0.005)
        assert len(imu.poll()) == 0
    d = imu.diagnostics()
    assert d['state'] == 'recovering' and 'Errno 9' in d['last_error']
    assert imu.bus is emu and d['bus_reopens'] == 0  # today's policy: nothing to re-open


def test_open_wraps_smbus2_in_a_bus_factory(monkeypatch):
    import smbus2
    opened = []

    class FakeSMBus(RecordingBus):
        def __init__(self, bus):
            super().__init__()
            opened.append(bus)

    monkeypatch.setattr(smbus2, 'SMBus', FakeSMBus)
    imu = Mpu6050.open(Mpu6050Settings(bus=3))
    assert opened == [3] and isinstance(imu.bus, FakeSMBus)
    another = imu.bus_factory()
    assert opened == [3, 3] and another is not imu.bus


def test_start_later_waits_for_an_absent_chip_then_streams_from_index_zero():
    settings = Mpu6050Settings(sample_rate_hz=200.0)
    emu = Mpu6050Emulator(SwingMotion(), seed=12)
    emu.disconnect()
    imu = Mpu6050(emu, settings, clock_s=emu.time_s, sleep_s=emu.advance)
    imu.start_later()
    calls = []
    for _ in range(400):  # 2 s absent: back-off attempts only
        emu.advance(0.005)
        calls.append(emu.calls)
        assert len(imu.poll()) == 0
    d = imu.diagnostics()
    assert d['state'] == 'waiting' and 'WHO_AM_I' in d['last_error']
    assert 'Errno 121' in d['last_error']
    assert emu.calls - calls[0] < 12  # 50 ms doubling: a handful of tries, not one per poll
    emu.reconnect()
    batches = [imu.poll() for _ in range(800) if emu.advance(0.005) is None]
    assert imu.diagnostics()['state'] == 'streaming'
    assert (imu.counters.reconnects, imu.counters.lost_samples) == (0, 0)
    index, t_s, gyro, accel = collect(batches)
    assert index[0] == 0 and np.all(np.diff(index) == 1)
    match_truth(emu, settings, t_s, gyro, accel)
    assert len(index) == pytest.approx(200.0 * (t_s[-1] - t_s[0]) + 1, abs=2)


def test_open_with_bus_missing_ok_opens_the_bus_when_it_appears(monkeypatch):
    import smbus2
    emu = Mpu6050Emulator(seed=13)
    present = [False]

    def fake_smbus(bus):
        if not present[0]:
            raise FileNotFoundError(errno.ENOENT, 'No such file or directory')
        return emu.open_bus()

    monkeypatch.setattr(smbus2, 'SMBus', fake_smbus)
    with pytest.raises(FileNotFoundError):
        Mpu6050.open(Mpu6050Settings(bus=4))
    imu = Mpu6050.open(Mpu6050Settings(bus=4), bus_missing_ok=True, clock_s=emu.time_s,
                       sleep_s=emu.advance)
    assert imu.bus_lost
    imu.start_later()
    for _ in range(100):
        emu.advance(0.005)
        assert len(imu.poll()) == 0
    assert 're-opening I2C bus 4 failed: [Errno 2]' in imu.diagnostics()['last_error']
    present[0] = True
    got = sum(len(imu.poll()) for _ in range(400) if emu.advance(0.005) is None)
    assert imu.diagnostics()['state'] == 'streaming' and got > 300
    assert imu.counters.bus_reopens == 1


def test_recovery_failing_after_configure_stays_recovering():
    probe = Mpu6050Emulator()
    Mpu6050(probe, sleep_s=probe.advance).configure()
    configure_calls = probe.calls
    emu, imu = make(seed=14)
    emu.advance(0.05)
    imu.poll()
    emu.disconnect()
    for _ in range(5):
        emu.advance(0.05)
        imu.poll()
    assert imu.diagnostics()['state'] == 'recovering'
    emu.reconnect()
    # The next attempt's configure() succeeds and the FIFO restart after it fails.
    emu.fail_next(1, errno.EIO, after_calls=configure_calls)
    emu.advance(10.0)
    assert len(imu.poll()) == 0
    assert imu.diagnostics()['state'] == 'recovering' and 'Errno 5' in imu.last_error
    emu.advance(10.0)
    imu.poll()
    emu.advance(0.05)
    assert imu.diagnostics()['state'] == 'streaming' and len(imu.poll()) >= 9


@pytest.mark.parametrize('lost_errno', [errno.ENODEV, errno.EBADF, errno.ESHUTDOWN])
def test_start_retries_transfer_errors_and_reopens_a_lost_bus(lost_errno):
    emu = Mpu6050Emulator(seed=10)
    waits = []

    def sleep_s(seconds):
        waits.append(seconds)
        emu.advance(seconds)

    imu = Mpu6050(emu, clock_s=emu.time_s, sleep_s=sleep_s, bus_factory=emu.open_bus)
    emu.fail_next(1, errno.EREMOTEIO)
    emu.fail_next(1, lost_errno, after_calls=1)  # the second attempt loses the bus
    imu.start(attempts=3, first_wait_s=0.1)
    # Both failures hit WHO_AM_I: two retry waits, then the successful attempt's
    # reset and start-up waits.
    assert imu.streaming and waits == [0.1, 0.2, 0.1, 0.05]
    assert (imu.counters.i2c_errors, imu.counters.bus_reopens) == (2, 1)
    emu.advance(0.05)
    assert len(imu.poll()) == 10

    emu = Mpu6050Emulator()
    imu = Mpu6050(emu, clock_s=emu.time_s, sleep_s=emu.advance)
    emu.fail_next(3, errno.EIO)
    with pytest.raises(Mpu6050Error, match='Errno 5'):
        imu.start(attempts=3)
    assert emu.calls == 3
    imu = Mpu6050(Mpu6050Emulator(who_am_i=0x55), sleep_s=lambda s: pytest.fail('retried'))
    with pytest.raises(DeviceIdError):
        imu.start()


def test_stuck_fifo_with_zero_count_is_a_fault_then_recovered_by_reset():
    settings = Mpu6050Settings(sample_rate_hz=200.0)
    emu, imu = make(settings, seed=4)
    batches = []
    for _ in range(100):
        emu.advance(0.005)
        batches.append(imu.poll())
    emu.stick_fifo()
    for _ in range(600):
        emu.advance(0.005)
        batches.append(imu.poll())
    c = imu.counters
    assert c.fifo_faults >= 1 and c.reconnects >= 1
    index, t_s, gyro, accel = collect(batches)
    match_truth(emu, settings, t_s, gyro, accel)
    assert index[-1] * settings.sample_period_s > 3.0 - 0.1
    assert len(batches[-1]) >= 1


class _StallAfterCount:
    """The emulator as a bus, the host stalling after every ``every``-th FIFO_COUNT read.

    The stall comes after the count was read and before the driver reads
    its clock, the moment a busy machine may deschedule the process; the
    chip keeps sampling meanwhile.
    """

    def __init__(self, emu, stall_s, every):
        self.emu, self.stall_s, self.every, self.counts = emu, stall_s, every, 0

    def __getattr__(self, name):
        return getattr(self.emu, name)

    def read_i2c_block_data(self, address, register, length):
        data = self.emu.read_i2c_block_data(address, register, length)
        if register == 0x72:  # FIFO_COUNTH
            self.counts += 1
            if self.counts % self.every == 0:
                self.emu.advance(self.stall_s)
        return data


@pytest.mark.parametrize('rate_hz', [200.0, 1000.0])
def test_a_host_stall_after_the_count_read_is_no_fifo_fault(rate_hz):
    settings = Mpu6050Settings(sample_rate_hz=rate_hz)
    emu = Mpu6050Emulator(motion=SwingMotion(), seed=3)
    bus = _StallAfterCount(emu, stall_s=0.012, every=7)
    imu = Mpu6050(bus, settings, clock_s=emu.time_s, sleep_s=emu.advance)
    imu.configure()
    imu.start_fifo()
    batches = []
    while emu.time_s() < 20.0:
        emu.advance(0.003)
        batches.append(imu.read_fifo())  # a fault would raise here
    emu.advance(0.002)
    batches.append(imu.read_fifo())
    index, t_s, gyro, accel = collect(batches)
    assert imu.counters.fifo_faults == 0 and bus.counts > 1000
    np.testing.assert_array_equal(index, np.arange(len(index)))
    match_truth(emu, settings, t_s, gyro, accel)


@pytest.mark.parametrize('stuck_frames, poll_s', [(10, 0.002), (1, 0.005)])
def test_stuck_fifo_with_data_never_returns_garbage(stuck_frames, poll_s):
    settings = Mpu6050Settings(sample_rate_hz=1000.0, dlpf_cfg=1)
    emu, imu = make(settings, motion=SwingMotion(), seed=6)
    batches = []
    emu.advance(stuck_frames * 1e-3 + 1e-4)
    emu.stick_fifo()
    faults = 0
    for _ in range(20):
        emu.advance(poll_s)
        try:
            batches.append(imu.read_fifo())
        except Mpu6050Error as err:
            assert 'FIFO fault' in str(err)
            faults += 1
    assert faults > 0 and imu.counters.fifo_faults == faults
    index, t_s, gyro, accel = collect(batches)
    assert len(index) == stuck_frames
    match_truth(emu, settings, t_s, gyro, accel)
    imu.reinitialise()
    emu.advance(0.01)
    assert len(imu.read_fifo()) >= 9


def test_read_fifo_requires_start():
    emu = Mpu6050Emulator()
    imu = Mpu6050(emu, clock_s=emu.time_s, sleep_s=emu.advance)
    imu.configure()
    with pytest.raises(RuntimeError, match='start_fifo'):
        imu.read_fifo()


def test_backoff_doubles_up_to_the_cap_and_resets():
    b = Backoff(initial_s=0.1, factor=2.0, max_s=0.5)
    assert [b.next_delay_s() for _ in range(5)] == [0.1, 0.2, 0.4, 0.5, 0.5]
    b.reset()
    assert b.next_delay_s() == 0.1
    with pytest.raises(ValueError):
        Backoff(initial_s=1.0, max_s=0.5)


def test_diagnostics_report_counters_and_settings():
    emu, imu = make(Mpu6050Settings(address=0x68, sample_rate_hz=100.0))
    emu.advance(0.1)
    n = len(imu.poll())
    d = imu.diagnostics()
    assert d['samples'] == n == 10
    assert (d['state'], d['address'], d['sample_rate_hz']) == ('streaming', '0x68', 100.0)
    assert d['i2c_errors'] == d['overflows'] == d['lost_samples'] == 0
    assert (d['sample_rate_est_hz'], d['clock_offset_s']) == (100.0, 0.0)


class FifoBus(RecordingBus):
    """A fake bus whose FIFO holds given bytes."""

    def __init__(self, data):
        super().__init__({0x75: 0x68})
        self.fifo = bytearray(data)

    def read_i2c_block_data(self, addr, register, length, force=None):
        self.log.append(('read', register, length))
        if register == 0x72:
            return [len(self.fifo) >> 8, len(self.fifo) & 0xFF]
        if register == 0x74:
            out = list(self.fifo[:length])
            del self.fifo[:length]
            return out
        return [0] * length


def frame_bytes(values):
    return b''.join((v & 0xFFFF).to_bytes(2, 'big') for v in values)


# Fourteen equal bytes are what an empty FIFO returns; the driver refuses them
# (tested below), so the arbitrary frames here exclude them.  A frame: accel x,
# y, z, temperature, gyro x, y, z.
FRAMES = st.lists(st.lists(st.integers(-32768, 32767), min_size=7, max_size=7).filter(
    lambda values: len(set(frame_bytes(values))) > 1), min_size=1, max_size=40)


# No deadline: how long an example takes says how busy the machine is.
@hypothesis_settings(deadline=None)
@given(FRAMES,
       st.sampled_from([250, 500, 1000, 2000]), st.sampled_from([2, 4, 8, 16]))
def test_fifo_frames_decode_big_endian_in_register_order(frames, gyro_dps, accel_g):
    bus = FifoBus(b''.join(frame_bytes(values) for values in frames))
    # Before and at the FIFO's start, then before and after the count read.
    clock = iter([0.0, 0.0, 0.2, 0.2])
    settings = Mpu6050Settings(gyro_range_dps=gyro_dps, accel_range_g=accel_g)
    imu = Mpu6050(bus, settings, clock_s=lambda: next(clock))
    imu.start_fifo()
    batch = imu.read_fifo()
    counts = np.array(frames, dtype=float)
    np.testing.assert_allclose(batch.accel_m_s2, counts[:, :3] / ACCEL_LSB[accel_g] * G,
                               rtol=1e-12)
    np.testing.assert_allclose(batch.gyro_rad_s,
                               np.radians(counts[:, 4:] / GYRO_LSB[gyro_dps]), rtol=1e-12)
    np.testing.assert_allclose(batch.temperature_c, counts[:, 3] / 340.0 + 36.53, rtol=1e-12)
    reads = [entry for entry in bus.log if entry[:2] == ('read', 0x74)]
    assert all(length in (14, 28) for _, _, length in reads)
    assert sum(length for _, _, length in reads) == 14 * len(frames)


def test_frame_of_one_repeated_byte_is_refused():
    good = frame_bytes([1, 2, 3, 4, 5, 6, 7])
    bus = FifoBus(good + bytes([0x5A]) * 14)
    # Before and at the FIFO's start, then before and after the count read.
    clock = iter([0.0, 0.0, 0.2, 0.2])
    imu = Mpu6050(bus, clock_s=lambda: next(clock))
    imu.start_fifo()
    with pytest.raises(Mpu6050Error, match='repeated byte'):
        imu.read_fifo()
    assert imu.counters.fifo_faults == 1 and imu.counters.samples == 0
