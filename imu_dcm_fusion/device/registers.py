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

"""The register map of the MPU-6050 family and one profile per chip, chosen by WHO_AM_I.

Both the driver (:mod:`imu_dcm_fusion.device.mpu6050`) and the emulator
(:mod:`imu_dcm_fusion.device.emulator`) read this module, so that neither copies
the other's constants.  No ROS, no bus access.

Every chip of the family shares the addresses used here (RM-MPU-6000A
rev. 4.2 section 3; RM-MPU-6500 and RM-MPU-9250A keep them) and the
gyroscope and accelerometer scales.  What differs is in
:class:`ChipProfile`; docs/driver.md gives the source of each figure and
how sure it is (the two clone IDs have no datasheet).
"""

import dataclasses
import math
from typing import Tuple

from imu_dcm_fusion.core.constants import (
    MPU6050_ACCEL_NOISE_DENSITY_M_S2, MPU6050_GYRO_NOISE_DENSITY_RAD_S, STANDARD_GRAVITY_M_S2)


# Register addresses, RM-MPU-6000A rev. 4.2 section 3 (same on the MPU-6500 family).
XA_OFFSET_H_MPU6050 = 0x06
XG_OFFSET_H = 0x13
SMPLRT_DIV = 0x19
CONFIG = 0x1A
GYRO_CONFIG = 0x1B
ACCEL_CONFIG = 0x1C
ACCEL_CONFIG2 = 0x1D  # MPU-6500 family only (RM-MPU-6500 register 29)
FIFO_EN = 0x23
INT_PIN_CFG = 0x37
INT_STATUS = 0x3A
ACCEL_XOUT_H = 0x3B
TEMP_OUT_H = 0x41
GYRO_XOUT_H = 0x43
USER_CTRL = 0x6A
PWR_MGMT_1 = 0x6B
FIFO_COUNTH = 0x72
FIFO_R_W = 0x74
WHO_AM_I = 0x75
XA_OFFSET_H_MPU6500 = 0x77

REGISTER_NAMES = {
    SMPLRT_DIV: 'SMPLRT_DIV', CONFIG: 'CONFIG', GYRO_CONFIG: 'GYRO_CONFIG',
    ACCEL_CONFIG: 'ACCEL_CONFIG', ACCEL_CONFIG2: 'ACCEL_CONFIG2', FIFO_EN: 'FIFO_EN',
    INT_STATUS: 'INT_STATUS', ACCEL_XOUT_H: 'ACCEL_XOUT_H', TEMP_OUT_H: 'TEMP_OUT_H',
    USER_CTRL: 'USER_CTRL', PWR_MGMT_1: 'PWR_MGMT_1', FIFO_COUNTH: 'FIFO_COUNTH',
    FIFO_R_W: 'FIFO_R_W', WHO_AM_I: 'WHO_AM_I', INT_PIN_CFG: 'INT_PIN_CFG',
}

# Bit fields.
PWR_MGMT_1_DEVICE_RESET = 0x80
PWR_MGMT_1_SLEEP = 0x40
PWR_MGMT_1_CLKSEL_PLL_GYRO_X = 0x01
USER_CTRL_FIFO_EN = 0x40
# The auxiliary I2C bus: its master off (USER_CTRL I2C_MST_EN) and
# INT_PIN_CFG BYPASS_EN on join it to the host bus (RM-MPU-6000A registers
# 55 and 106; RM-MPU-9250A keeps them).
USER_CTRL_I2C_MST_EN = 0x20
INT_PIN_CFG_BYPASS_EN = 0x02
USER_CTRL_FIFO_RESET = 0x04
FIFO_EN_TEMP = 0x80
FIFO_EN_XG = 0x40
FIFO_EN_YG = 0x20
FIFO_EN_ZG = 0x10
FIFO_EN_ACCEL = 0x08
INT_STATUS_FIFO_OFLOW = 0x10
INT_STATUS_DATA_RDY = 0x01
CONFIG_DLPF_MASK = 0x07
FS_SEL_SHIFT = 3

GYRO_RANGES_DPS = (250, 500, 1000, 2000)
GYRO_LSB_PER_DPS = {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4}
ACCEL_RANGES_G = (2, 4, 8, 16)
ACCEL_LSB_PER_G = {2: 16384.0, 4: 8192.0, 8: 4096.0, 16: 2048.0}
ADDRESSES = (0x68, 0x69)

# FIFO frames: accel x, y, z, temperature, gyro x, y, z, in register order,
# each a big-endian int16 (RM-MPU-6000A register 35: the FIFO holds the
# enabled sensor registers in ascending address order).
FIFO_EN_STREAM = FIFO_EN_ACCEL | FIFO_EN_TEMP | FIFO_EN_XG | FIFO_EN_YG | FIFO_EN_ZG
FRAME_BYTES = 14
BURST_BYTES = 14
MAX_BLOCK_BYTES = 32  # smbus2's limit for read_i2c_block_data
FRAMES_PER_READ = MAX_BLOCK_BYTES // FRAME_BYTES

# WHO_AM_I values no chip has: nothing on the bus (0x00 from a missing
# pull-up or a shorted line) or a dead bus (0xFF).  Never accepted.
NEVER_ACCEPTED_IDS = (0x00, 0xFF)


@dataclasses.dataclass(frozen=True)
class DlpfEntry:
    """One DLPF_CFG row of a datasheet's filter table.

    Attributes
    ----------
    bandwidth_hz : float
        -3 dB bandwidth.
    delay_s : float
        The delay the datasheet gives for the setting (the filter's group
        delay at low frequency).

    """

    bandwidth_hz: float
    delay_s: float


def _table(rows):
    return tuple(DlpfEntry(bw, ms * 1e-3) for bw, ms in rows)


# RM-MPU-6000A rev. 4.2 register 26 (CONFIG): (bandwidth Hz, delay ms) for
# DLPF_CFG 0-6; 7 is reserved and behaves as 0 here.
_MPU6050_ACCEL = _table([(260, 0.0), (184, 2.0), (94, 3.0), (44, 4.9), (21, 8.5), (10, 13.8),
                         (5, 19.0), (260, 0.0)])
_MPU6050_GYRO = _table([(256, 0.98), (188, 1.9), (98, 2.8), (42, 4.8), (20, 8.3), (10, 13.4),
                        (5, 18.6), (256, 0.98)])
# RM-MPU-6500 rev. 2.1 (and RM-MPU-9250A-00 rev. 1.4) register 26 with
# FCHOICE_B = 00, and register 29 (ACCEL_CONFIG2) with ACCEL_FCHOICE_B = 0.
_MPU6500_GYRO = _table([(250, 0.97), (184, 2.9), (92, 3.9), (41, 5.9), (20, 9.9), (10, 17.85),
                        (5, 33.48), (3600, 0.17)])
_MPU6500_ACCEL = _table([(460, 1.94), (184, 5.80), (92, 7.80), (41, 11.80), (20, 19.80),
                         (10, 35.70), (5, 66.96), (460, 1.94)])
# ICM-20689 datasheet DS-000143 rev. 1.0, registers 26 and 29 (DEC2_CFG = 0).
_ICM20689_GYRO = _table([(250, 0.97), (176, 2.9), (92, 3.9), (41, 5.9), (20, 9.9), (10, 17.85),
                         (5, 33.48), (3281, 0.17)])
_ICM20689_ACCEL = _table([(218.1, 1.88), (218.1, 1.88), (99.0, 2.88), (44.8, 4.88),
                          (21.2, 8.87), (10.2, 16.83), (5.1, 32.48), (420.0, 1.38)])


@dataclasses.dataclass(frozen=True)
class ChipProfile:
    """What one part of the family does differently.

    Attributes
    ----------
    name : str
        Profile name, the value of the ``chip`` setting.
    part : str
        Part name to log and show.
    who_am_i : tuple of int
        WHO_AM_I values that select this profile automatically.
    fifo_bytes : int
        FIFO size; a FIFO count above it is an overflow.
    temp_lsb_per_c, temp_offset_c : float
        ``T = counts / temp_lsb_per_c + temp_offset_c`` in deg C.
    gyro_dlpf, accel_dlpf : tuple of DlpfEntry
        Filter table indexed by DLPF_CFG 0-7 (the accelerometer's by
        A_DLPF_CFG on chips that have ACCEL_CONFIG2).
    accel_dlpf_register : int
        Where the chip takes the accelerometer filter from: CONFIG (one
        setting for both sensors) or ACCEL_CONFIG2.  The driver writes
        DLPF_CFG to CONFIG and, on ACCEL_CONFIG2 chips, the same value
        there (same bandwidth for both sensors, as Linux does).
    write_accel_config2 : bool
        Write ACCEL_CONFIG2 too on a CONFIG chip: for a clone whose layout
        is not known (the register is unused on the MPU-6050).
    accel_offset_register : int
        XA_OFFSET_H; y and z follow 2 (MPU-6050) or 3 (MPU-6500) bytes on.
    gyro_offset_register : int
        XG_OFFSET_H (x, y, z 2 bytes apart on every part).
    divider_dlpf_cfgs : tuple of int
        DLPF_CFG values with which SMPLRT_DIV divides the output rate.
        The MPU-6500 family ignores the divider at 0 and 7 (8 kHz out).
    datasheet : bool
        False for IDs no datasheet gives (clones): the figures are a
        reasoned guess, see docs/driver.md.
    magnetometer : str
        The magnetometer inside the package (a profile of
        :mod:`imu_dcm_fusion.device.mag_registers`), '' for none.
    gyro_noise_density_rad_s, accel_noise_density_m_s2 : float
        The datasheet's rate noise spectral density, rad/s/sqrt(Hz), and
        accelerometer noise power spectral density, m/s^2/sqrt(Hz): the
        emulator's noise and the node's default covariances.

    """

    name: str
    part: str
    who_am_i: Tuple[int, ...]
    fifo_bytes: int
    temp_lsb_per_c: float
    temp_offset_c: float
    gyro_dlpf: Tuple[DlpfEntry, ...]
    accel_dlpf: Tuple[DlpfEntry, ...]
    accel_dlpf_register: int
    accel_offset_register: int
    gyro_offset_register: int = XG_OFFSET_H
    write_accel_config2: bool = False
    divider_dlpf_cfgs: Tuple[int, ...] = tuple(range(8))
    datasheet: bool = True
    magnetometer: str = ''
    gyro_noise_density_rad_s: float = MPU6050_GYRO_NOISE_DENSITY_RAD_S
    accel_noise_density_m_s2: float = MPU6050_ACCEL_NOISE_DENSITY_M_S2

    def __str__(self):
        """Return the part name (what the node logs)."""
        return self.part

    def temperature_c(self, counts):
        """Convert TEMP_OUT counts to deg C (datasheet formula of the part)."""
        return counts / self.temp_lsb_per_c + self.temp_offset_c

    def temperature_counts(self, temperature_c):
        """Return the TEMP_OUT counts (rounded, int16 range) of a die temperature."""
        counts = round((temperature_c - self.temp_offset_c) * self.temp_lsb_per_c)
        return max(-32768, min(32767, counts))

    def stamp_delay_s(self, dlpf_cfg):
        """Delay subtracted from FIFO times to stamp the instant of measurement.

        The gyroscope's: orientation follows the integrated rate, so its
        lag is what a consumer of the estimate sees; the accelerometer
        only corrects the estimate slowly (the PI loop, Eq. 11-12).
        On the MPU-6050 the two differ by at most 0.4 ms; on the
        MPU-6500 family the accelerometer lags further (docs/driver.md).
        """
        return self.gyro_dlpf[dlpf_cfg].delay_s

    def divider_applies(self, dlpf_cfg):
        """Tell whether SMPLRT_DIV divides the output rate at this DLPF_CFG."""
        return dlpf_cfg in self.divider_dlpf_cfgs


_MPU6050_LAYOUT = dict(fifo_bytes=1024, temp_lsb_per_c=340.0, temp_offset_c=36.53,
                       gyro_dlpf=_MPU6050_GYRO, accel_dlpf=_MPU6050_ACCEL,
                       accel_dlpf_register=CONFIG, accel_offset_register=XA_OFFSET_H_MPU6050)
_MPU6500_LAYOUT = dict(fifo_bytes=512, temp_lsb_per_c=333.87, temp_offset_c=21.0,
                       gyro_dlpf=_MPU6500_GYRO, accel_dlpf=_MPU6500_ACCEL,
                       accel_dlpf_register=ACCEL_CONFIG2,
                       accel_offset_register=XA_OFFSET_H_MPU6500,
                       divider_dlpf_cfgs=tuple(range(1, 7)),
                       # PS-MPU-6500A rev. 1.3 and PS-MPU-9250A rev. 1.1 section 3:
                       # 0.01 deg/s/sqrt(Hz) and 300 ug/sqrt(Hz).
                       gyro_noise_density_rad_s=math.radians(0.01),
                       accel_noise_density_m_s2=300e-6 * STANDARD_GRAVITY_M_S2)

# The MPU-9250 and MPU-9255 are an MPU-6500 die with an AK8963 magnetometer
# beside it in the package, behind the auxiliary bus (PS-MPU-9250A section 1.3).
PROFILES = {p.name: p for p in (
    ChipProfile('mpu6050', 'MPU-6050/MPU-6000', (0x68,), **_MPU6050_LAYOUT),
    ChipProfile('mpu6500', 'MPU-6500', (0x70,), **_MPU6500_LAYOUT),
    ChipProfile('mpu9250', 'MPU-9250', (0x71,), **_MPU6500_LAYOUT, magnetometer='ak8963'),
    ChipProfile('mpu9255', 'MPU-9255', (0x73,), **_MPU6500_LAYOUT, magnetometer='ak8963'),
    ChipProfile('mpu6515', 'MPU-6515', (0x74,), **_MPU6500_LAYOUT),
    # Sold as MPU-6050; 0x98 is the ICM-20689's WHO_AM_I (Linux inv_mpu6050).
    # The FIFO size is unknown: the count check uses the largest plausible
    # one, FIFO_OFLOW_INT catches a smaller FIFO's overflow.  Its noise is
    # unknown too: the MPU-6050's figures, the part it is sold as.
    ChipProfile('clone98', 'ICM-20689-like MPU-6050 clone', (0x98,),
                fifo_bytes=1024, temp_lsb_per_c=326.8, temp_offset_c=25.0,
                gyro_dlpf=_ICM20689_GYRO, accel_dlpf=_ICM20689_ACCEL,
                accel_dlpf_register=ACCEL_CONFIG2, accel_offset_register=XA_OFFSET_H_MPU6500,
                divider_dlpf_cfgs=tuple(range(1, 7)), datasheet=False),
    # Sold as MPU-6050; no InvenSense part has 0x72.  Driven as an MPU-6050,
    # with ACCEL_CONFIG2 written as well and DLPF_CFG 0 refused, in case it
    # has the newer layout.
    ChipProfile('clone72', 'MPU-6050 clone', (0x72,),
                **_MPU6050_LAYOUT, write_accel_config2=True,
                divider_dlpf_cfgs=tuple(range(1, 7)), datasheet=False),
)}

BY_WHO_AM_I = {value: p for p in PROFILES.values() for value in p.who_am_i}
KNOWN_IDS = tuple(sorted(BY_WHO_AM_I))
DEFAULT_PROFILE = PROFILES['mpu6050']


def gyro_output_rate_hz(dlpf_cfg):
    """Gyro output rate the sample-rate divider divides (RM-MPU-6000A register 25)."""
    return 8000.0 if dlpf_cfg in (0, 7) else 1000.0


def describe_ids(ids=KNOWN_IDS):
    """Return ``0x68 MPU-6050/MPU-6000, 0x70 MPU-6500, ...`` for messages."""
    return ', '.join(f'0x{i:02X} {BY_WHO_AM_I[i].part}' for i in ids)
