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

"""The chip profiles against the datasheet tables and the Linux driver's constants."""

import pytest

from imu_dcm_fusion.device import registers

# RM-MPU-6000A rev. 4.2 register 26: DLPF_CFG -> (accel Hz, ms, gyro Hz, ms).
MPU6050_DLPF = {0: (260, 0.0, 256, 0.98), 1: (184, 2.0, 188, 1.9), 2: (94, 3.0, 98, 2.8),
                3: (44, 4.9, 42, 4.8), 4: (21, 8.5, 20, 8.3), 5: (10, 13.8, 10, 13.4),
                6: (5, 19.0, 5, 18.6)}
# RM-MPU-6500 rev. 2.1 registers 26 (FCHOICE_B = 00) and 29 (ACCEL_FCHOICE_B = 0).
MPU6500_DLPF = {0: (460, 1.94, 250, 0.97), 1: (184, 5.80, 184, 2.9), 2: (92, 7.80, 92, 3.9),
                3: (41, 11.80, 41, 5.9), 4: (20, 19.80, 20, 9.9), 5: (10, 35.70, 10, 17.85),
                6: (5, 66.96, 5, 33.48)}
# Linux drivers/iio/imu/inv_mpu6050/inv_mpu_iio.h: T = (raw + offset) * scale
# (scale in nano-deg C per LSB); hw_info[] fifo_size.
LINUX_TEMP = {'mpu6050': (12420, 2941176), 'mpu6500': (7011, 2995178),
              'icm20608': (8170, 3059976)}
LINUX = {0x68: ('mpu6050', 1024), 0x70: ('mpu6500', 512), 0x71: ('mpu6500', 512),
         0x73: ('mpu6500', 512), 0x74: ('mpu6500', 512), 0x98: ('icm20608', None)}


@pytest.mark.parametrize('name, table', [('mpu6050', MPU6050_DLPF), ('mpu6500', MPU6500_DLPF),
                                         ('mpu9250', MPU6500_DLPF), ('mpu9255', MPU6500_DLPF),
                                         ('mpu6515', MPU6500_DLPF), ('clone72', MPU6050_DLPF)])
def test_dlpf_tables_are_the_datasheets(name, table):
    chip = registers.PROFILES[name]
    for cfg, (accel_hz, accel_ms, gyro_hz, gyro_ms) in table.items():
        assert chip.accel_dlpf[cfg].bandwidth_hz == accel_hz
        assert chip.accel_dlpf[cfg].delay_s == pytest.approx(accel_ms * 1e-3)
        assert chip.gyro_dlpf[cfg].bandwidth_hz == gyro_hz
        assert chip.gyro_dlpf[cfg].delay_s == pytest.approx(gyro_ms * 1e-3)
        assert chip.stamp_delay_s(cfg) == pytest.approx(gyro_ms * 1e-3)


@pytest.mark.parametrize('who_am_i', sorted(LINUX))
def test_temperature_and_fifo_agree_with_linux(who_am_i):
    chip = registers.BY_WHO_AM_I[who_am_i]
    family, fifo_bytes = LINUX[who_am_i]
    offset, scale_nano = LINUX_TEMP[family]
    for raw in (-8000, -521, 0, 340, 12000):
        linux_c = (raw + offset) * scale_nano * 1e-9
        assert chip.temperature_c(raw) == pytest.approx(linux_c, abs=2e-3)
    if fifo_bytes is not None:
        assert chip.fifo_bytes == fifo_bytes


def test_every_listed_id_has_one_profile_and_absent_ids_none():
    assert set(registers.KNOWN_IDS) == {0x68, 0x70, 0x71, 0x72, 0x73, 0x74, 0x98}
    assert not set(registers.NEVER_ACCEPTED_IDS) & set(registers.KNOWN_IDS)
    for chip in registers.PROFILES.values():
        assert registers.PROFILES[chip.name] is chip
        assert all(registers.BY_WHO_AM_I[i] is chip for i in chip.who_am_i)
        assert str(chip) == chip.part


@pytest.mark.parametrize('name, register, offsets', [
    ('mpu6050', 0x1A, 0x06), ('mpu6500', 0x1D, 0x77), ('mpu9250', 0x1D, 0x77),
    ('mpu9255', 0x1D, 0x77), ('mpu6515', 0x1D, 0x77), ('clone98', 0x1D, 0x77)])
def test_accel_filter_and_offset_registers(name, register, offsets):
    chip = registers.PROFILES[name]
    assert (chip.accel_dlpf_register, chip.accel_offset_register) == (register, offsets)
    assert chip.gyro_offset_register == 0x13


def test_temperature_counts_invert_the_scale_and_saturate():
    chip = registers.PROFILES['mpu6500']
    assert chip.temperature_counts(21.0) == 0
    assert chip.temperature_c(chip.temperature_counts(47.3)) == pytest.approx(47.3,
                                                                              abs=0.5 / 333.87)
    assert chip.temperature_counts(1e6) == 32767 and chip.temperature_counts(-1e6) == -32768
