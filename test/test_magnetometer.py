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

"""The magnetometer parts: their emulation against the datasheets, the driver against the truth.

Register numbers and figures are written out here from the datasheets
(AKM MS1356-E-02, Honeywell HMC5883L rev. E, QST QMC5883L rev. 1.0,
InvenSense PS-MPU-9250A-01), apart from ``mag_registers``.  The field's
truth is the world field turned into the body by scipy's Rotation.
"""

import errno

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core.motions import StaticMotion, SwingMotion
from imu_dcm_fusion.device import magnetometer
from imu_dcm_fusion.device.emulator import Mpu6050Emulator
from imu_dcm_fusion.device.mag_emulator import (
    earth_field_enu_t, EmulatedAk8963, EmulatedHmc5883l, EmulatedQmc5883l)
from imu_dcm_fusion.device.mpu6050 import Mpu6050
from imu_dcm_fusion.device.mpu6050_settings import Mpu6050Settings

MPU = 0x68
AK, HMC, QMC = 0x0C, 0x1E, 0x0D
FIELD_T = earth_field_enu_t()
# Boards: (MPU chip, part class, behind the auxiliary bus).
BOARDS = {'ak8963': ('mpu9250', EmulatedAk8963, True),
          'hmc5883l': ('mpu6050', EmulatedHmc5883l, True),
          'qmc5883l': ('mpu6050', EmulatedQmc5883l, False)}
# Resolution, tesla per count, at the ranges the driver sets.
LSB_T = {'ak8963': 0.15e-6, 'hmc5883l': 1e-4 / 1090, 'qmc5883l': 1e-4 / 3000}


def board(name, motion=None, bypass=True, **part_kwargs):
    """Return an emulated board with the part, its started MPU driver and the part."""
    motion = motion if motion is not None else StaticMotion()
    chip, cls, behind_aux = BOARDS[name]
    emu = Mpu6050Emulator(motion, chip=chip)
    part = emu.attach(cls(motion, **part_kwargs), behind_aux=behind_aux)
    imu = Mpu6050(emu, Mpu6050Settings(), clock_s=emu.time_s, sleep_s=emu.advance,
                  aux_bypass=bypass)
    imu.start()
    return emu, imu, part


def driver(emu, imu):
    mag = magnetometer.find(lambda: imu.bus, clock_s=emu.time_s, sleep_s=emu.advance)
    assert mag is not None
    mag.start()
    return mag


def stream(emu, imu, mag, seconds, poll_s=0.005):
    samples = []
    for _ in range(round(seconds / poll_s)):
        emu.advance(poll_s)
        imu.poll()
        samples += mag.poll()
    return samples


def true_field_imu_t(motion, t_s):
    """Return the world field in the IMU's axes at ``t_s`` (scipy's rotation, inverted)."""
    q = motion.orientation(np.asarray(t_s))
    rotation = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    return rotation.inv().apply(FIELD_T)


@pytest.mark.parametrize('name', sorted(BOARDS))
def test_each_part_streams_the_field_of_the_motion_in_the_imu_frame(name):
    # Swings about x, y and z in turn, up to 280 deg/s.
    motion = SwingMotion(period_s=2.0, repetitions=1, rest_s=0.5)
    emu, imu, _ = board(name, motion)
    mag = driver(emu, imu)
    assert mag.profile.name == name
    samples = stream(emu, imu, mag, motion.duration_s)
    t_s = np.array([t for t, _ in samples])
    field_t = np.array([f for _, f in samples])
    assert np.all(np.diff(t_s) > 0)
    # 100 Hz parts read on a 5 ms poll; the HMC5883L: 6 ms measurement, then the next poll.
    assert 85.0 < len(samples) / motion.duration_s < 105.0
    error_t = np.linalg.norm(field_t - true_field_imu_t(motion, t_s), axis=1)
    # Noise (0.2-0.3 uT per axis), quantisation and a stamp within half a
    # poll of the instant while the board turns (0.7 uT at 280 deg/s).
    assert np.median(error_t) < 1.0e-6
    assert np.max(error_t) < 3.0e-6
    # The sign and axes matter: the field's direction, not just its norm.
    cosine = np.sum(field_t * true_field_imu_t(motion, t_s), axis=1) / (
        np.linalg.norm(field_t, axis=1) * np.linalg.norm(FIELD_T))
    assert np.min(cosine) > 0.998
    assert mag.counters.overflows == mag.counters.i2c_errors == 0


def test_the_ak8963_axes_are_the_gyros_with_x_and_y_swapped_and_z_inverted():
    # PS-MPU-9250A section 9.1.  The board lies flat, so the IMU sees the
    # world field as it is: east 0, north +21 uT, up -45 uT.
    emu, imu, part = board('ak8963', asa=(128, 128, 128), noise=False)
    mag = driver(emu, imu)
    stream(emu, imu, mag, 0.1)
    raw = emu.read_i2c_block_data(AK, 0x03, 7)  # HXL..HZH, ST2
    hx, hy, hz = np.array(raw[:6], dtype=np.uint8).view('<i2') * 0.15e-6
    assert (hx, hy, hz) == pytest.approx((FIELD_T[1], FIELD_T[0], -FIELD_T[2]), abs=0.1e-6)
    field_t = stream(emu, imu, mag, 0.05)[-1][1]
    assert field_t == pytest.approx(tuple(FIELD_T), abs=0.1e-6)


def test_the_ak8963_registers_follow_the_datasheet():
    emu, imu, part = board('ak8963', asa=(176, 100, 200))
    assert emu.read_byte_data(AK, 0x00) == 0x48  # WIA
    # Power-down: no samples, and the fuse ROM reads nothing outside its mode.
    emu.advance(0.1)
    assert emu.read_byte_data(AK, 0x02) & 0x01 == 0
    assert emu.read_i2c_block_data(AK, 0x10, 3) == [0, 0, 0]
    emu.write_byte_data(AK, 0x0A, 0x0F)  # fuse ROM access
    assert emu.read_i2c_block_data(AK, 0x10, 3) == [176, 100, 200]
    emu.write_byte_data(AK, 0x0A, 0x00)
    emu.write_byte_data(AK, 0x0A, 0x16)  # 16 bit, continuous mode 2
    emu.advance(0.0101)
    assert emu.read_byte_data(AK, 0x02) == 0x01  # DRDY, no overrun
    data = emu.read_i2c_block_data(AK, 0x03, 7)
    assert data[6] & 0x10  # BITM: 16 bit
    assert emu.read_byte_data(AK, 0x02) == 0x00  # reading the data cleared DRDY
    emu.advance(0.0301)  # three samples, two of them never read
    assert emu.read_byte_data(AK, 0x02) == 0x03  # DRDY and DOR
    emu.read_i2c_block_data(AK, 0x03, 7)
    assert emu.read_byte_data(AK, 0x02) == 0x00
    emu.write_byte_data(AK, 0x0A, 0x00)
    emu.write_byte_data(AK, 0x0A, 0x06)  # 14 bit
    emu.advance(0.0101)
    data = emu.read_i2c_block_data(AK, 0x03, 7)
    assert not data[6] & 0x10


@pytest.mark.parametrize('asa', [(128, 128, 128), (176, 100, 200)])
def test_the_ak8963_sensitivity_adjustment_gives_the_true_field(asa):
    emu, imu, part = board('ak8963', asa=asa, noise=False)
    mag = driver(emu, imu)
    field_t = np.array(stream(emu, imu, mag, 0.1)[-1][1])
    assert field_t == pytest.approx(FIELD_T, abs=0.2e-6)
    # The raw counts at the nominal 0.15 uT are off by the fuse ROM's factor
    # (chip axes: x is the IMU's y).
    raw = np.array(emu.read_i2c_block_data(AK, 0x03, 6), dtype=np.uint8).view('<i2') * 0.15e-6
    adjustment = (np.array(asa) - 128) / 256 + 1
    chip_truth = np.array([FIELD_T[1], FIELD_T[0], -FIELD_T[2]])
    assert raw * adjustment == pytest.approx(chip_truth, abs=0.2e-6)


def test_the_ak8963_overflow_flag_refuses_the_sample():
    # A magnet at the board: |X| + |Y| + |Z| above 4912 uT sets HOFL.
    emu, imu, part = board('ak8963', field_world_t=(3000e-6, 2000e-6, -1000e-6))
    mag = driver(emu, imu)
    samples = stream(emu, imu, mag, 1.0)
    assert samples == []
    assert mag.counters.overflows > 80
    assert mag.diagnostics()['magnetometer state'] == 'streaming'  # alive, not stalled


def test_the_hmc5883l_registers_follow_the_datasheet():
    emu, imu, part = board('hmc5883l', noise=False)
    assert bytes(emu.read_i2c_block_data(HMC, 0x0A, 3)) == b'H43'
    emu.write_byte_data(HMC, 0x01, 0x20)  # gain 1090 LSB/G
    emu.write_byte_data(HMC, 0x02, 0x01)  # a single measurement
    emu.advance(0.005)
    assert emu.read_byte_data(HMC, 0x09) & 0x01 == 0  # not yet
    emu.advance(0.0011)
    assert emu.read_byte_data(HMC, 0x09) & 0x01 == 1  # RDY after 6 ms
    data = np.array(emu.read_i2c_block_data(HMC, 0x03, 6), dtype=np.uint8).view('>i2')
    x, z, y = data / 1090 * 1e-4  # X, Z, Y order
    assert (x, y, z) == pytest.approx(tuple(FIELD_T), abs=0.1e-6)
    assert emu.read_byte_data(HMC, 0x09) & 0x01 == 0  # read: RDY cleared
    assert emu.read_byte_data(HMC, 0x02) & 0x03 in (2, 3)  # back to idle
    # A partial read locks the data registers.
    emu.write_byte_data(HMC, 0x02, 0x01)
    emu.advance(0.007)
    emu.read_i2c_block_data(HMC, 0x03, 2)
    assert emu.read_byte_data(HMC, 0x09) & 0x02  # LOCK
    emu.read_i2c_block_data(HMC, 0x05, 4)
    assert not emu.read_byte_data(HMC, 0x09) & 0x02


def test_the_hmc5883l_overflow_value_refuses_the_sample():
    # 250 uT on x: beyond 2047 counts at 1090 LSB/G (1.88 G), so X reads -4096.
    emu, imu, part = board('hmc5883l', field_world_t=(250e-6, 20e-6, -40e-6))
    mag = driver(emu, imu)
    assert stream(emu, imu, mag, 0.5) == []
    assert mag.counters.overflows > 30
    raw = np.array(emu.read_i2c_block_data(HMC, 0x03, 6), dtype=np.uint8).view('>i2')
    assert raw[0] == -4096


def test_the_qmc5883l_registers_follow_the_datasheet():
    emu, imu, part = board('qmc5883l', noise=False)
    assert emu.read_byte_data(QMC, 0x0D) == 0xFF  # chip ID
    emu.write_byte_data(QMC, 0x0B, 0x01)
    emu.write_byte_data(QMC, 0x09, 0x01)  # 2 G, 10 Hz, continuous
    emu.advance(0.11)
    assert emu.read_byte_data(QMC, 0x06) == 0x01  # DRDY
    data = np.array(emu.read_i2c_block_data(QMC, 0x00, 6), dtype=np.uint8).view('<i2')
    assert tuple(data / 12000 * 1e-4) == pytest.approx(tuple(FIELD_T), abs=0.1e-6)  # X, Y, Z
    assert emu.read_byte_data(QMC, 0x06) == 0x00  # the data read cleared it
    emu.advance(0.201)
    assert emu.read_byte_data(QMC, 0x06) == 0x05  # DRDY and DOR: one sample never read
    emu.write_byte_data(QMC, 0x0A, 0x80)  # soft reset: standby
    assert emu.read_byte_data(QMC, 0x09) == 0x00
    emu.advance(0.2)
    assert emu.read_byte_data(QMC, 0x06) & 0x01 == 0


def test_the_qmc5883l_overflow_flag_refuses_the_sample():
    emu, imu, part = board('qmc5883l', field_world_t=(900e-6, 20e-6, -40e-6))  # 9 G
    mag = driver(emu, imu)
    assert stream(emu, imu, mag, 0.5) == []
    assert mag.counters.overflows > 30


def test_a_part_behind_the_auxiliary_bus_answers_only_in_bypass():
    emu, imu, part = board('ak8963', bypass=False)
    with pytest.raises(OSError) as error:
        emu.read_byte_data(AK, 0x00)
    assert error.value.errno == errno.EREMOTEIO
    assert magnetometer.find(lambda: imu.bus) is None
    emu.write_byte_data(MPU, 0x37, 0x02)  # INT_PIN_CFG BYPASS_EN
    assert emu.read_byte_data(AK, 0x00) == 0x48
    emu.write_byte_data(MPU, 0x6A, 0x20)  # I2C_MST_EN: the aux bus is the chip's again
    assert magnetometer.find(lambda: imu.bus) is None
    # The GY-271's part is on the host bus itself.
    emu, imu, part = board('qmc5883l', bypass=False)
    assert magnetometer.find(lambda: imu.bus).profile.name == 'qmc5883l'


def test_no_part_is_found_where_none_is_and_nothing_is_written():
    # An MPU-9250 without its AK8963 (an MPU-6500 die sold as one).
    emu = Mpu6050Emulator(chip='mpu9250')
    imu = Mpu6050(emu, Mpu6050Settings(), clock_s=emu.time_s, sleep_s=emu.advance,
                  aux_bypass=True)
    imu.start()
    calls = emu.calls
    assert magnetometer.find(lambda: imu.bus) is None
    assert emu.calls - calls == 3  # one ID read per address
    assert emu.read_byte_data(MPU, 0x37) == 0x02  # the driver set bypass


def test_the_driver_rides_out_bus_errors_and_a_power_cycle():
    motion = SwingMotion()
    emu, imu, part = board('qmc5883l', motion)
    mag = driver(emu, imu)
    emu.error_probability = 0.05
    samples = stream(emu, imu, mag, 5.0)
    emu.error_probability = 0.0
    assert mag.counters.i2c_errors > 10
    assert len(samples) > 300
    part.power_on_reset()  # the part lost power: standby, nothing flags it on the bus
    stream(emu, imu, mag, 1.0)
    assert mag.counters.stalls == 1
    after = stream(emu, imu, mag, 2.0)
    assert len(after) > 150
    t_s = np.array([t for t, _ in samples + after])
    assert np.all(np.diff(t_s) > 0)
    field_t = np.array([f for _, f in after])
    assert np.median(np.linalg.norm(field_t - true_field_imu_t(motion, t_s[-len(after):]),
                                    axis=1)) < 1.0e-6


def test_a_wrong_id_is_not_taken_for_the_part():
    emu, imu, part = board('ak8963')
    part._regs[0x00] = 0x47
    assert magnetometer.find(lambda: imu.bus, ['ak8963']) is None
    mag = magnetometer.Ak8963(lambda: imu.bus, clock_s=emu.time_s, sleep_s=emu.advance)
    with pytest.raises(magnetometer.MagnetometerError, match='0x47|71'):
        mag.start()


class Ak8975Like(EmulatedAk8963):
    """WIA 0x48 as the AK8963, but a mode register of 4 bits (the MPU-9150's AK8975)."""

    def _write_register(self, register, value):
        super()._write_register(register, value & 0x0F if register == 0x0A else value)


def test_a_part_with_the_id_that_does_not_take_the_configuration_is_refused():
    motion = StaticMotion()
    emu = Mpu6050Emulator(motion, chip='mpu9250')
    emu.attach(Ak8975Like(motion))
    imu = Mpu6050(emu, Mpu6050Settings(), clock_s=emu.time_s, sleep_s=emu.advance,
                  aux_bypass=True)
    imu.start()
    mag = magnetometer.find(lambda: imu.bus, clock_s=emu.time_s, sleep_s=emu.advance)
    with pytest.raises(magnetometer.MagnetometerError, match='CNTL1 read back') as error:
        mag.start()
    assert error.value.errno is None


def test_the_chip_profiles_say_which_parts_hold_an_ak8963():
    from imu_dcm_fusion.device import registers
    inside = {name: profile.magnetometer for name, profile in registers.PROFILES.items()}
    assert inside == {'mpu6050': '', 'mpu6500': '', 'mpu9250': 'ak8963', 'mpu9255': 'ak8963',
                      'mpu6515': '', 'clone98': '', 'clone72': ''}
