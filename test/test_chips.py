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

"""Each chip of the family streams through the driver; stamps are the instant of measurement."""

import math

import numpy as np
import pytest

from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.core.motions import SwingMotion
from imu_dcm_fusion.device import registers
from imu_dcm_fusion.device.emulator import Mpu6050Emulator
from imu_dcm_fusion.device.mpu6050 import Mpu6050
from imu_dcm_fusion.device.mpu6050_settings import Mpu6050Settings

G = STANDARD_GRAVITY_M_S2
GYRO_LSB = {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4}
ACCEL_LSB = {2: 16384.0, 4: 8192.0, 8: 4096.0, 16: 2048.0}
# WHO_AM_I -> (FIFO bytes, temperature LSB/deg C, offset deg C), from the datasheets
# and Linux inv_mpu6050 (docs/driver.md), written out apart from registers.py.
PARTS = {0x68: (1024, 340.0, 36.53), 0x70: (512, 333.87, 21.0), 0x71: (512, 333.87, 21.0),
         0x73: (512, 333.87, 21.0), 0x74: (512, 333.87, 21.0), 0x98: (1024, 326.8, 25.0),
         0x72: (1024, 340.0, 36.53)}


class PlainChipBus:
    """A bare smbus2-like register model of a chip, written apart from the emulator.

    Samples at the rate of SMPLRT_DIV and CONFIG once awake; each sample ``k``
    holds counts that are a fixed function of ``k`` (``counts(k)``), pushed
    into the FIFO as the FIFO_EN bits select, in register order.  FIFO of
    ``fifo_bytes``, the oldest bytes dropped with the overflow flag set.
    """

    def __init__(self, who_am_i, fifo_bytes):
        self.who_am_i = who_am_i
        self.fifo_bytes = fifo_bytes
        self.now_s = 0.0
        self.regs = bytearray(128)
        self.regs[0x6B] = 0x40
        self.fifo = bytearray()
        self.produced = 0
        self.pushed = 0
        self.awake_at_s = None
        self.overflowed = False

    @staticmethod
    def counts(k):
        """Accel x, y, z, temperature, gyro x, y, z counts of sample ``k``."""
        k = np.asarray(k)
        return np.stack([(k * 37) % 20000 - 10000, (k * 11) % 30000 - 15000,
                         16384 - (k % 7), 400 + (k // 100) % 60,
                         (k * 53) % 60000 - 30000, 131 * ((k % 5) - 2), -(k % 1000)],
                        axis=-1).astype(np.int64)

    def _rate_hz(self):
        base = 8000.0 if self.regs[0x1A] & 7 in (0, 7) else 1000.0
        return base / (1 + self.regs[0x19])

    def _sync(self):
        if self.awake_at_s is None:
            return
        due = math.floor((self.now_s - self.awake_at_s) * self._rate_hz() + 1e-9)
        if due <= self.produced:
            return
        ks = np.arange(self.produced, due)
        self.produced = due
        flags = self.regs[0x23]
        if not self.regs[0x6A] & 0x40:
            return
        counts = self.counts(ks)
        columns = []
        if flags & 0x08:
            columns.append(counts[:, 0:3])
        if flags & 0x80:
            columns.append(counts[:, 3:4])
        for bit, col in ((0x40, 4), (0x20, 5), (0x10, 6)):
            if flags & bit:
                columns.append(counts[:, col:col + 1])
        if columns:
            self.pushed += len(ks)
            self.fifo += np.hstack(columns).astype('>i2').tobytes()
            if len(self.fifo) > self.fifo_bytes:
                del self.fifo[:len(self.fifo) - self.fifo_bytes]
                self.overflowed = True

    def read_byte_data(self, addr, register, force=None):
        return self.read_i2c_block_data(addr, register, 1)[0]

    def read_i2c_block_data(self, addr, register, length, force=None):
        assert addr == 0x68 and 1 <= length <= 32
        self._sync()
        if register == 0x74:
            out = list(self.fifo[:length])
            del self.fifo[:length]
            return out
        if register == 0x72:
            return [len(self.fifo) >> 8, len(self.fifo) & 0xFF][:length]
        if register == 0x75:
            return [self.who_am_i]
        if register == 0x3A:
            value = 0x10 if self.overflowed else 0
            self.overflowed = False
            return [value]
        return list(self.regs[register:register + length])

    def write_byte_data(self, addr, register, value, force=None):
        assert addr == 0x68
        self._sync()
        if register == 0x6B and value & 0x80:
            self.__init__(self.who_am_i, self.fifo_bytes)
            return
        if register == 0x6A:
            if value & 0x04:
                self.fifo.clear()
            value &= ~0x07
        self.regs[register] = value
        if register == 0x6B and not value & 0x40 and self.awake_at_s is None:
            self.awake_at_s = self.now_s

    def sleep(self, dt_s):
        self.now_s += dt_s

    def close(self):
        pass


@pytest.mark.parametrize('who_am_i', [0x98, 0x70, 0x72])
@pytest.mark.parametrize('rate_hz', [200.0, 1000.0])
def test_plain_bus_of_a_sold_as_mpu6050_chip_streams_loss_free_and_scaled(who_am_i, rate_hz):
    fifo_bytes, lsb_per_c, offset_c = PARTS[who_am_i]
    bus = PlainChipBus(who_am_i, fifo_bytes)
    settings = Mpu6050Settings(sample_rate_hz=rate_hz, dlpf_cfg=2, gyro_range_dps=1000,
                               accel_range_g=8)
    imu = Mpu6050(bus, settings, clock_s=lambda: bus.now_s, sleep_s=bus.sleep)
    imu.start()
    rng = np.random.default_rng(who_am_i)
    batches = []
    while bus.now_s < 10.0:
        bus.sleep(rng.uniform(0.001, 0.012))
        batches.append(imu.poll())
    index = np.concatenate([b.index for b in batches])
    gyro = np.concatenate([b.gyro_rad_s for b in batches])
    accel = np.concatenate([b.accel_m_s2 for b in batches])
    temp = np.concatenate([b.temperature_c for b in batches])
    stamps = np.concatenate([b.time_s for b in batches])
    # Loss-free: every sample that entered the FIFO came out once, in order,
    # but for those still in it.
    assert len(index) == bus.pushed - len(bus.fifo) // 14 > 0.98 * 10 * rate_hz
    np.testing.assert_array_equal(index, np.arange(len(index)))
    assert imu.counters.lost_samples == imu.counters.overflows == 0
    # The FIFO was enabled once: its first sample is the one after those sampled before.
    counts = bus.counts(index + bus.produced - bus.pushed).astype(float)
    np.testing.assert_allclose(accel, counts[:, 0:3] / ACCEL_LSB[8] * G, rtol=1e-12)
    np.testing.assert_allclose(temp, counts[:, 3] / lsb_per_c + offset_c, rtol=1e-12)
    np.testing.assert_allclose(gyro, np.radians(counts[:, 4:7] / GYRO_LSB[1000]), rtol=1e-12)
    np.testing.assert_allclose(np.diff(stamps), 1.0 / rate_hz, rtol=2e-3)
    assert imu.diagnostics()['who_am_i'] == f'0x{who_am_i:02X}'


@pytest.mark.parametrize('chip', registers.PROFILES)
def test_each_chip_streams_ten_seconds_at_1khz_with_its_temperature(chip):
    settings = Mpu6050Settings(sample_rate_hz=1000.0, dlpf_cfg=1)
    emu = Mpu6050Emulator(SwingMotion(period_s=2.0, repetitions=2, rest_s=2.0), seed=3,
                          chip=chip, temperature_c=41.25)
    imu = Mpu6050(emu, settings, clock_s=emu.time_s, sleep_s=emu.advance)
    imu.start()
    rng = np.random.default_rng(2)
    batches = []
    while emu.time_s() < 10.0:
        emu.advance(rng.uniform(0.001, 0.012))
        batches.append(imu.poll())
    truth = emu.truth()
    index = np.concatenate([b.index for b in batches])
    stamps = np.concatenate([b.time_s for b in batches])
    gyro = np.concatenate([b.gyro_rad_s for b in batches])
    temp = np.concatenate([b.temperature_c for b in batches])
    produced = np.flatnonzero(truth.in_fifo)
    assert len(index) >= len(produced) - 40
    np.testing.assert_array_equal(index, np.arange(len(index)))
    rows = produced[:len(index)]
    np.testing.assert_allclose(gyro, truth.gyro_counts[rows] * math.radians(1 / 131.0),
                               rtol=0, atol=1e-12)
    # Stamps within half a period of the instant of measurement.
    assert np.max(np.abs(stamps - truth.time_s[rows])) <= 0.5e-3 + 1e-9
    _, lsb_per_c, _ = PARTS[registers.PROFILES[chip].who_am_i[0]]
    np.testing.assert_allclose(temp, 41.25, atol=0.5 / lsb_per_c)
    assert imu.diagnostics()['temperature_c'] == pytest.approx(41.25, abs=0.5 / lsb_per_c)


class RateStep:
    """At rest until ``step_s``, then turning about z at ``rate_rad_s``: a step in the gyro."""

    def __init__(self, step_s, rate_rad_s):
        self.step_s = step_s
        self.rate_rad_s = rate_rad_s

    def orientation(self, t_s):
        half = 0.5 * self.rate_rad_s * np.maximum(0.0, np.asarray(t_s) - self.step_s)
        zero = np.zeros_like(half)
        return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=1)

    def linear_acceleration(self, t_s):
        return np.zeros((len(t_s), 3))


def measure_step_stamp_error_s(chip, dlpf_cfg, rate_hz, step_s=150.0123, clock_error=0.003):
    """Stamp of a gyro step found from the driver's samples, minus the step's true time.

    The chip clock runs ``clock_error`` fast and polls come 1-12 ms apart, as
    in a live node; the servo has 150 s to lock before the step.  A gyro
    sample is the mean rate over the period before its instant
    (:func:`simulator.ideal_imu`), so the first sample after the step holds
    ``rate * (t - step) / period``: the step's time comes out of the stamp
    ``t`` of that sample to well below a period.
    """
    rate_rad_s = math.radians(100.0)
    settings = Mpu6050Settings(sample_rate_hz=rate_hz, dlpf_cfg=dlpf_cfg)
    emu = Mpu6050Emulator(RateStep(step_s, rate_rad_s), chip=chip, noise=False,
                          record_truth=False, sample_clock_error=clock_error)
    imu = Mpu6050(emu, settings, clock_s=emu.time_s, sleep_s=emu.advance)
    imu.start()
    rng = np.random.default_rng(dlpf_cfg)
    batches = []
    while emu.time_s() < step_s + 0.2:
        emu.advance(rng.uniform(0.001, 0.012))
        batches.append(imu.poll())
    stamps = np.concatenate([b.time_s for b in batches])
    rate = np.concatenate([b.gyro_rad_s for b in batches])[:, 2]
    first = np.flatnonzero(rate > 0.0)[0]
    period_s = 1.0 / (rate_hz * (1 + clock_error))
    fraction = rate[first] / np.median(rate[first + 1:])
    return stamps[first] - fraction * period_s - step_s


@pytest.mark.parametrize('chip', ['mpu6050', 'mpu6500'])
@pytest.mark.parametrize('dlpf_cfg', [3, 6])
def test_a_gyro_step_is_stamped_at_its_true_time_within_a_millisecond(chip, dlpf_cfg):
    error_s = measure_step_stamp_error_s(chip, dlpf_cfg, 200.0)
    assert abs(error_s) < 1e-3
    # Without taking off the filter delay the step would come this late:
    assert registers.PROFILES[chip].gyro_dlpf[dlpf_cfg].delay_s > 4e-3


@pytest.mark.parametrize('who_am_i', [0x70, 0x98, 0x72])
def test_a_chip_without_accel_config2_still_starts(who_am_i):
    bus = PlainChipBus(who_am_i, PARTS[who_am_i][0])
    store = bus.write_byte_data

    def drop_accel_config2(addr, register, value, force=None):
        if register != 0x1D:  # a register model without it ignores the write
            store(addr, register, value)
    bus.write_byte_data = drop_accel_config2
    imu = Mpu6050(bus, Mpu6050Settings(), clock_s=lambda: bus.now_s, sleep_s=bus.sleep)
    imu.start()
    bus.sleep(0.1)
    assert len(imu.poll()) == 20
