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

"""Register maps of the magnetometers found beside MPU-6050-family chips, one profile per part.

The driver (:mod:`imu_dcm_fusion.device.magnetometer`) and the emulated
parts (:mod:`imu_dcm_fusion.device.mag_emulator`) both read this module, as
the MPU-6050 driver and its emulator share
:mod:`imu_dcm_fusion.device.registers`.  No bus access.

Sources, per part (docs/driver.md says how sure each figure is):

- AK8963 (inside the MPU-9250 and MPU-9255): AKM AK8963 datasheet
  MS1356-E-02 (register map section 8, WIA 0x48, ST1 DRDY/DOR, data
  little-endian, ST2 HOFL/BITM, CNTL1 modes and BIT, sensitivity 0.6 /
  0.15 uT per LSB at 14 / 16 bit, range +-4912 uT, the adjustment
  ``H * ((ASA - 128) * 0.5 / 128 + 1)``); the axes inside the package:
  InvenSense PS-MPU-9250A-01 rev. 1.1 section 9.1 (the magnetometer's x
  along the accelerometer's y, its y along x, its z opposite z).
- HMC5883L (GY-87 boards, on the MPU-6050's auxiliary bus): Honeywell
  HMC5883L datasheet rev. E (registers 0x00-0x0C, data X, Z, Y big-endian,
  -4096 on an overflowed channel, the gain table of configuration register
  B, single-measurement mode with RDY, 6 ms to a measurement).
- QMC5883L (GY-271 boards sold as HMC5883L): QST QMC5883L datasheet rev. 1.0
  (data X, Y, Z little-endian at 0x00-0x05, status DRDY/OVL/DOR at 0x06,
  control 0x09 with OSR, RNG 2 G / 8 G and ODR, SET/RESET period 0x0B =
  0x01, chip ID 0xFF at 0x0D, 12000 / 3000 LSB per gauss).
"""

import dataclasses
from typing import Tuple

TESLA_PER_GAUSS = 1e-4

# -- AK8963 (datasheet MS1356-E-02 section 8) -------------------------------------
AK8963_ADDRESS = 0x0C
AK8963_WIA = 0x00
AK8963_WIA_VALUE = 0x48
AK8963_ST1 = 0x02
AK8963_ST1_DRDY = 0x01
AK8963_ST1_DOR = 0x02
AK8963_HXL = 0x03
AK8963_ST2 = 0x09
AK8963_ST2_HOFL = 0x08
AK8963_ST2_BITM = 0x10
AK8963_CNTL1 = 0x0A
AK8963_CNTL1_BIT_16 = 0x10
AK8963_MODE_MASK = 0x0F
AK8963_MODE_POWER_DOWN = 0x00
AK8963_MODE_SINGLE = 0x01
AK8963_MODE_CONTINUOUS_1 = 0x02  # 8 Hz
AK8963_MODE_CONTINUOUS_2 = 0x06  # 100 Hz
AK8963_MODE_FUSE_ROM = 0x0F
AK8963_CNTL2 = 0x0B
AK8963_CNTL2_SRST = 0x01
AK8963_ASAX = 0x10
AK8963_CONTINUOUS_HZ = {AK8963_MODE_CONTINUOUS_1: 8.0, AK8963_MODE_CONTINUOUS_2: 100.0}
AK8963_LSB_T = {False: 0.6e-6, True: 0.15e-6}  # by BITM: 14 bit, 16 bit
AK8963_RANGE_T = 4912e-6
# Section 7.4: wait at least 100 us after power-down before another mode.
AK8963_MODE_WAIT_S = 100e-6
# Section 6.4.2 (16-bit): the data outputs go from -32760 to 32760.
AK8963_MAX_COUNTS = 32760


def ak8963_adjustment(asa):
    """Return the sensitivity adjustment of a fuse-ROM ASA byte: ``(ASA - 128) / 256 + 1``."""
    return (asa - 128) / 256.0 + 1.0


# -- HMC5883L (datasheet rev. E) --------------------------------------------------
HMC5883L_ADDRESS = 0x1E
HMC5883L_CRA = 0x00
HMC5883L_CRB = 0x01
HMC5883L_MODE = 0x02
HMC5883L_DATA = 0x03  # X MSB, X LSB, Z MSB, Z LSB, Y MSB, Y LSB
HMC5883L_STATUS = 0x09
HMC5883L_STATUS_RDY = 0x01
HMC5883L_STATUS_LOCK = 0x02
HMC5883L_ID = 0x0A
HMC5883L_ID_VALUE = b'H43'
HMC5883L_MODE_CONTINUOUS = 0x00
HMC5883L_MODE_SINGLE = 0x01
HMC5883L_MODE_IDLE = 0x02
HMC5883L_OVERFLOW = -4096
HMC5883L_GAIN_SHIFT = 5
# Configuration register B, GN = 0..7: LSB per gauss (and the range +-0.88 .. 8.1 Ga).
HMC5883L_LSB_PER_GAUSS = (1370.0, 1090.0, 820.0, 660.0, 440.0, 390.0, 330.0, 230.0)
HMC5883L_MAX_COUNTS = 2047  # output range 0xF800-0x07FF
# Configuration register A: MA (samples averaged) bits 6:5, DO (rate) 4:2.
HMC5883L_CRA_AVERAGE_8 = 0x60
HMC5883L_CRA_RATE_75_HZ = 0x18
# A single measurement: RDY about 6 ms after the mode write (datasheet's
# operational example: "wait 6 ms or monitor the status register").
HMC5883L_SINGLE_MEASUREMENT_S = 6e-3

# -- QMC5883L (datasheet rev. 1.0) ------------------------------------------------
QMC5883L_ADDRESS = 0x0D
QMC5883L_DATA = 0x00  # X LSB, X MSB, Y LSB, Y MSB, Z LSB, Z MSB
QMC5883L_STATUS = 0x06
QMC5883L_STATUS_DRDY = 0x01
QMC5883L_STATUS_OVL = 0x02
QMC5883L_STATUS_DOR = 0x04
QMC5883L_CONTROL1 = 0x09
QMC5883L_CONTROL2 = 0x0A
QMC5883L_CONTROL2_SOFT_RST = 0x80
QMC5883L_SET_RESET = 0x0B
QMC5883L_SET_RESET_VALUE = 0x01  # the datasheet's recommended period
QMC5883L_CHIP_ID = 0x0D
QMC5883L_CHIP_ID_VALUE = 0xFF
QMC5883L_MODE_CONTINUOUS = 0x01
QMC5883L_RANGE_SHIFT = 4
QMC5883L_RATE_SHIFT = 2
QMC5883L_RANGE_GAUSS = (2, 8)  # RNG 00, 01
QMC5883L_LSB_PER_GAUSS = {2: 12000.0, 8: 3000.0}
QMC5883L_RATE_HZ = (10.0, 50.0, 100.0, 200.0)  # ODR 00..11
QMC5883L_RATE_100_HZ = 2


@dataclasses.dataclass(frozen=True)
class MagnetometerProfile:
    """What the driver and the emulator need to know of one magnetometer part.

    Attributes
    ----------
    name : str
        Profile name, the value of the ``magnetometer`` setting.
    part : str
        Part name to log and show.
    address : int
        Its 7-bit I2C address on the host bus (in bypass for the parts
        behind an MPU's auxiliary bus).
    rate_hz : float
        Output data rate the driver configures.
    lsb_t : float
        Tesla per count at the configured range (the AK8963's before its
        sensitivity adjustment).
    noise_t : float
        Rms noise per axis, tesla (the datasheets' figures, rounded): the
        emulator's noise and the published covariance.
    axes : tuple of (int, float)
        The IMU frame from the part's axes: ``imu[i] = sign * chip[index]``
        for ``(index, sign) = axes[i]``.

    """

    name: str
    part: str
    address: int
    rate_hz: float
    lsb_t: float
    noise_t: float
    axes: Tuple[Tuple[int, float], ...] = ((0, 1.0), (1, 1.0), (2, 1.0))

    def __str__(self):
        """Return the part name."""
        return self.part

    def to_imu(self, chip_xyz):
        """Return a vector in the part's axes as the IMU's (accelerometer and gyro) axes."""
        return tuple(sign * chip_xyz[index] for index, sign in self.axes)

    def to_chip(self, imu_xyz):
        """Return a vector in the IMU's axes as the part's (the inverse of :meth:`to_imu`)."""
        chip = [0.0, 0.0, 0.0]
        for (index, sign), value in zip(self.axes, imu_xyz):
            chip[index] = sign * value
        return tuple(chip)


PROFILES = {p.name: p for p in (
    # 16-bit output, continuous mode 2.  Noise: the datasheet gives none
    # per axis; two counts of 0.15 uT is what users report at rest.
    MagnetometerProfile('ak8963', 'AK8963', AK8963_ADDRESS, 100.0, AK8963_LSB_T[True], 0.3e-6,
                        axes=((1, 1.0), (0, 1.0), (2, -1.0))),
    # Gain 1090 LSB/G (+-1.3 Ga, the default), single measurements as fast
    # as RDY allows; noise floor 2 milli-gauss.
    MagnetometerProfile('hmc5883l', 'HMC5883L', HMC5883L_ADDRESS, 75.0,
                        TESLA_PER_GAUSS / HMC5883L_LSB_PER_GAUSS[1], 0.2e-6),
    # 8 G range (a magnet near the board must not overflow it), 100 Hz,
    # OSR 512; field resolution 2 milli-gauss rms.
    MagnetometerProfile('qmc5883l', 'QMC5883L', QMC5883L_ADDRESS, 100.0,
                        TESLA_PER_GAUSS / QMC5883L_LSB_PER_GAUSS[8], 0.2e-6),
)}
