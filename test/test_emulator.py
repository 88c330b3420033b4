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

"""Tests of the register-level emulator of the MPU-6050 family against the register maps."""

import errno
import math
import time

import numpy as np
import pytest

from imu_dcm_fusion.core import quaternion
from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.core.motions import StaticMotion, SwingMotion
from imu_dcm_fusion.core.simulator import ideal_imu
from imu_dcm_fusion.device.emulator import Mpu6050Emulator

A = 0x68
G = STANDARD_GRAVITY_M_S2
# Written out from the datasheets independently of registers.py (docs/driver.md):
# WHO_AM_I, FIFO bytes, temperature LSB/deg C and offset, accelerometer DLPF
# register, and (gyro, accel) delays in ms at DLPF_CFG 3 and 6.
CHIPS = {
    'mpu6050': (0x68, 1024, 340.0, 36.53, 0x1A, {3: (4.8, 4.9), 6: (18.6, 19.0)}),
    'mpu6500': (0x70, 512, 333.87, 21.0, 0x1D, {3: (5.9, 11.8), 6: (33.48, 66.96)}),
    'mpu9250': (0x71, 512, 333.87, 21.0, 0x1D, {3: (5.9, 11.8), 6: (33.48, 66.96)}),
    'mpu9255': (0x73, 512, 333.87, 21.0, 0x1D, {3: (5.9, 11.8), 6: (33.48, 66.96)}),
    'mpu6515': (0x74, 512, 333.87, 21.0, 0x1D, {3: (5.9, 11.8), 6: (33.48, 66.96)}),
    'clone98': (0x98, 1024, 326.8, 25.0, 0x1D, {3: (5.9, 4.88), 6: (33.48, 32.48)}),
    'clone72': (0x72, 1024, 340.0, 36.53, 0x1A, {3: (4.8, 4.9), 6: (18.6, 19.0)}),
}


def word(emu, register):
    """Read a big-endian signed 16-bit register pair in one burst."""
    high, low = emu.read_i2c_block_data(A, register, 2)
    return int(np.array([high, low], dtype=np.uint8).view('>i2')[0])


def fifo_count(emu):
    high, low = emu.read_i2c_block_data(A, 0x72, 2)
    return (high << 8) | low


def wake(emu, div=0, dlpf=1, fifo_en=0x78, gyro_config=0, accel_config=0):
    """Configure the way the register map says, without the driver."""
    emu.write_byte_data(A, 0x6B, 0x01)
    emu.write_byte_data(A, 0x19, div)
    emu.write_byte_data(A, 0x1A, dlpf)
    emu.write_byte_data(A, 0x1B, gyro_config)
    emu.write_byte_data(A, 0x1C, accel_config)
    emu.write_byte_data(A, 0x23, fifo_en)
    emu.write_byte_data(A, 0x6A, 0x44)  # FIFO_EN | FIFO_RESET


def test_power_on_reset_values_and_asleep():
    emu = Mpu6050Emulator()
    assert emu.read_byte_data(A, 0x6B) == 0x40  # SLEEP
    assert emu.read_byte_data(A, 0x75) == 0x68
    for register in (0x19, 0x1A, 0x1B, 0x1C, 0x23, 0x3A, 0x3B, 0x43, 0x6A, 0x72, 0x73):
        assert emu.read_byte_data(A, register) == 0
    emu.write_byte_data(A, 0x23, 0x78)
    emu.write_byte_data(A, 0x6A, 0x40)
    emu.advance(1.0)
    assert fifo_count(emu) == 0  # asleep: no samples


@pytest.mark.parametrize('dlpf, div, rate_hz', [(1, 0, 1000.0), (3, 4, 200.0), (6, 9, 100.0),
                                                (0, 7, 1000.0), (0, 79, 100.0), (0, 0, 8000.0)])
def test_sample_rate_follows_divider_and_dlpf(dlpf, div, rate_hz):
    emu = Mpu6050Emulator()
    wake(emu, div=div, dlpf=dlpf)
    window_s = 50 / rate_hz
    emu.advance(window_s + 0.1 / rate_hz)
    assert fifo_count(emu) == 50 * 12
    truth = emu.truth()
    np.testing.assert_allclose(np.diff(truth.time_s), 1.0 / rate_hz, rtol=1e-9)


@pytest.mark.parametrize('clock_error', [0.01, -0.01])
def test_sample_clock_error_scales_the_sampling_rate(clock_error):
    emu = Mpu6050Emulator(sample_clock_error=clock_error)
    wake(emu, div=4, dlpf=3)  # 200 Hz nominal
    emu.advance(10.0)
    truth = emu.truth()
    np.testing.assert_allclose(np.diff(truth.time_s), 0.005 / (1 + clock_error), rtol=1e-9)
    assert len(truth.time_s) == math.floor(10.0 * 200.0 * (1 + clock_error))


def test_a_changed_sample_clock_error_takes_effect_without_a_phase_step():
    emu = Mpu6050Emulator()
    wake(emu, div=4, dlpf=3)  # 200 Hz nominal
    emu.advance(1.0026)
    before = emu.truth().time_s
    emu.set_sample_clock_error(0.02)
    emu.advance(1.0)
    after = emu.truth().time_s[len(before):]
    assert after[0] == pytest.approx(before[-1] + 0.005 / 1.02, abs=1e-12)
    np.testing.assert_allclose(np.diff(after), 0.005 / 1.02, rtol=1e-9)


@pytest.mark.parametrize('clock_error', [0.5, -0.5, float('nan')])
def test_sample_clock_error_out_of_range_is_refused(clock_error):
    with pytest.raises(ValueError, match='sample_clock_error'):
        Mpu6050Emulator(sample_clock_error=clock_error)
    with pytest.raises(ValueError, match='sample_clock_error'):
        Mpu6050Emulator().set_sample_clock_error(clock_error)


def test_fifo_frame_layout_follows_fifo_en_in_register_order():
    emu = Mpu6050Emulator(StaticMotion(), noise=False, temperature_c=36.53 + 1.0)
    wake(emu, div=9, fifo_en=0xF8)  # temperature too: 14-byte frames
    emu.advance(0.0101)
    assert fifo_count(emu) == 14
    frame = emu.read_i2c_block_data(A, 0x74, 14)
    # Flat: +1 g on z = 16384 = 0x4000 at +-2 g; temperature 340 counts = 0x0154.
    assert frame == [0, 0, 0, 0, 0x40, 0x00, 0x01, 0x54, 0, 0, 0, 0, 0, 0]
    emu.write_byte_data(A, 0x23, 0x40)  # gyro x only
    emu.advance(0.01)
    assert fifo_count(emu) == 2


def test_burst_read_sees_one_sampling_instant():
    emu = Mpu6050Emulator(SwingMotion(rest_s=0.0), gyro_bias_rad_s=(0.1, -0.2, 0.3))
    wake(emu)
    emu.advance(0.5)
    raw = emu.read_i2c_block_data(A, 0x3B, 14)
    counts = np.array(raw, dtype=np.uint8).view('>i2')
    truth = emu.truth()
    np.testing.assert_array_equal(counts[0:3], truth.accel_counts[-1])
    np.testing.assert_array_equal(counts[4:7], truth.gyro_counts[-1])


def test_full_scale_ranges_scale_and_saturate():
    class Spin:
        def orientation(self, t_s):
            return quaternion.axis_quaternion(2, math.radians(400.0) * np.asarray(t_s))

        def linear_acceleration(self, t_s):
            return np.zeros((len(t_s), 3))

    for gyro_config, expected in [(0x00, 32767), (0x08, round(400 * 65.5)),
                                  (0x10, round(400 * 32.8)), (0x18, round(400 * 16.4))]:
        emu = Mpu6050Emulator(Spin(), noise=False)
        wake(emu, gyro_config=gyro_config)
        emu.advance(0.01)
        assert word(emu, 0x47) == pytest.approx(expected, abs=1)
    for accel_config, lsb in [(0x00, 16384), (0x08, 8192), (0x10, 4096), (0x18, 2048)]:
        emu = Mpu6050Emulator(noise=False, gravity_m_s2=3.0 * G)  # 3 g
        wake(emu, accel_config=accel_config)
        emu.advance(0.01)
        assert word(emu, 0x3F) == min(3 * lsb, 32767)
    emu = Mpu6050Emulator(StaticMotion(roll_rad=math.pi), noise=False)
    wake(emu)
    emu.advance(0.01)
    assert word(emu, 0x3F) == -16384  # upside down: negative counts


def test_noise_matches_datasheet_density_over_dlpf_bandwidth():
    emu = Mpu6050Emulator(StaticMotion(), seed=9, gyro_bias_rad_s=(0.01, 0.0, -0.02))
    wake(emu, dlpf=3)  # 44 Hz accel, 42 Hz gyro bandwidth
    for _ in range(40):
        emu.advance(0.05)
        emu.read_byte_data(A, 0x3A)
    truth = emu.truth()
    gyro_dps = truth.gyro_counts / 131.0
    accel_g = truth.accel_counts / 16384.0
    assert len(gyro_dps) == 2000
    np.testing.assert_allclose(gyro_dps.std(axis=0), 0.005 * math.sqrt(42.0), rtol=0.1)
    np.testing.assert_allclose(accel_g.std(axis=0), 400e-6 * math.sqrt(44.0), rtol=0.1)
    np.testing.assert_allclose(np.radians(gyro_dps.mean(axis=0)), [0.01, 0.0, -0.02],
                               atol=0.003)
    np.testing.assert_allclose(accel_g.mean(axis=0), [0.0, 0.0, 1.0], atol=0.001)


def test_fifo_overflows_at_1024_bytes_and_flags_it():
    emu = Mpu6050Emulator()
    wake(emu)
    emu.advance(0.080)
    assert fifo_count(emu) == 80 * 12
    assert emu.read_byte_data(A, 0x3A) & 0x10 == 0
    emu.advance(0.100)
    assert fifo_count(emu) == 1024
    assert emu.read_byte_data(A, 0x3A) & 0x10  # FIFO_OFLOW_INT
    assert emu.read_byte_data(A, 0x3A) == 0  # cleared by the read
    # The oldest bytes went: 1024 = 85 frames + 4 bytes, so the head of the
    # FIFO is the last 4 bytes of a frame.
    truth = emu.truth()

    def frame(i):
        return np.hstack([truth.accel_counts[i], truth.gyro_counts[i]]).astype('>i2').tobytes()

    data = b''.join(bytes(emu.read_i2c_block_data(A, 0x74, 32)) for _ in range(32))
    assert data[:4] == frame(-86)[8:]
    assert data[4:] == b''.join(frame(i) for i in range(-85, 0))


def test_empty_fifo_repeats_its_last_byte():
    emu = Mpu6050Emulator()
    wake(emu)
    emu.advance(0.0011)
    frame = emu.read_i2c_block_data(A, 0x74, 12)
    assert emu.read_i2c_block_data(A, 0x74, 4) == [frame[-1]] * 4
    assert fifo_count(emu) == 0


def test_fifo_reset_empties_and_clears_itself():
    emu = Mpu6050Emulator()
    wake(emu)
    emu.advance(0.0105)
    assert fifo_count(emu) == 120
    emu.write_byte_data(A, 0x6A, 0x44)
    assert fifo_count(emu) == 0
    assert emu.read_byte_data(A, 0x6A) == 0x40


def test_device_reset_returns_to_power_on_values():
    emu = Mpu6050Emulator()
    wake(emu, div=4, dlpf=3, gyro_config=0x18)
    emu.advance(0.1)
    emu.write_byte_data(A, 0x6B, 0x80)
    assert emu.read_byte_data(A, 0x6B) == 0x40
    assert [emu.read_byte_data(A, r) for r in (0x19, 0x1A, 0x1B, 0x23, 0x6A)] == [0] * 5
    assert fifo_count(emu) == 0
    n = len(emu.truth().time_s)
    emu.advance(1.0)
    assert len(emu.truth().time_s) == n  # asleep again


def test_sleep_bit_stops_sampling():
    emu = Mpu6050Emulator()
    wake(emu)
    emu.advance(0.0105)
    emu.write_byte_data(A, 0x6B, 0x41)
    emu.advance(1.0)
    assert len(emu.truth().time_s) == 10


@pytest.mark.parametrize('chip', CHIPS)
@pytest.mark.parametrize('dlpf', [3, 6])
def test_truth_orientation_and_readings_are_the_motions_a_filter_delay_ago(chip, dlpf):
    who_am_i, _, _, _, accel_register, delays_ms = CHIPS[chip]
    gyro_delay_s, accel_delay_s = (d * 1e-3 for d in delays_ms[dlpf])
    motion = SwingMotion(rest_s=0.2)
    emu = Mpu6050Emulator(motion, chip=chip)
    wake(emu, div=4, dlpf=dlpf)
    emu.write_byte_data(A, 0x1D, dlpf)  # the accelerometer's own filter where it has one
    emu.advance(2.0)
    truth = emu.truth()
    grid = np.arange(1, 401) * 0.005
    np.testing.assert_allclose(truth.fifo_time_s, grid, atol=1e-12)
    np.testing.assert_allclose(truth.time_s, grid - gyro_delay_s, atol=1e-12)
    q, gyro, _ = ideal_imu(motion, grid - gyro_delay_s, 0.005)
    accel = ideal_imu(motion, grid - accel_delay_s, 0.005)[2]
    np.testing.assert_allclose(truth.q_wxyz, q, atol=1e-12)
    np.testing.assert_allclose(truth.gyro_rad_s, gyro, atol=1e-12)
    np.testing.assert_allclose(truth.accel_m_s2, accel, atol=1e-12)
    assert truth.in_fifo.all()


@pytest.mark.parametrize('chip', CHIPS)
def test_each_chip_answers_its_id_fifo_size_and_temperature_scale(chip):
    who_am_i, fifo_bytes, lsb_per_c, offset_c, _, _ = CHIPS[chip]
    emu = Mpu6050Emulator(StaticMotion(), noise=False, temperature_c=30.0, chip=chip)
    assert emu.read_byte_data(A, 0x75) == who_am_i
    wake(emu, div=9, dlpf=1, fifo_en=0xF8)  # 100 Hz, 14-byte frames
    emu.advance(0.0101)
    assert word(emu, 0x41) == round((30.0 - offset_c) * lsb_per_c)
    emu.advance(2.0)
    assert fifo_count(emu) == fifo_bytes  # full: the oldest bytes dropped
    assert emu.read_byte_data(A, 0x3A) & 0x10


@pytest.mark.parametrize('chip', CHIPS)
def test_who_am_i_alone_chooses_the_chip(chip):
    who_am_i = CHIPS[chip][0]
    assert Mpu6050Emulator(who_am_i=who_am_i).chip.name == chip
    # Another ID on a given part: what a clone of it answers.
    emu = Mpu6050Emulator(who_am_i=0x55, chip=chip)
    assert emu.read_byte_data(A, 0x75) == 0x55 and emu.chip.name == chip


def test_mpu6500_family_ignores_the_divider_at_dlpf_cfg_0():
    # RM-MPU-6500 register 25: SMPLRT_DIV applies only for DLPF_CFG 1-6.
    emu = Mpu6050Emulator(chip='mpu6500')
    wake(emu, div=7, dlpf=0)
    emu.advance(0.01)
    np.testing.assert_allclose(np.diff(emu.truth().time_s), 1 / 8000.0, rtol=1e-9)


def test_mpu6500_family_takes_the_accel_filter_from_accel_config2():
    motion = SwingMotion(rest_s=0.0)
    emu = Mpu6050Emulator(motion, chip='mpu6500', noise=False)
    wake(emu, div=4, dlpf=6)  # ACCEL_CONFIG2 still 0 after reset: 460 Hz, 1.94 ms
    emu.advance(0.5)
    truth = emu.truth()
    accel = ideal_imu(motion, truth.fifo_time_s - 1.94e-3, 0.005)[2]
    np.testing.assert_allclose(truth.accel_m_s2, accel, atol=1e-12)


def test_unknown_chip_name_is_refused():
    with pytest.raises(ValueError, match='mpu6500'):
        Mpu6050Emulator(chip='mpu6051')


def test_same_seed_same_samples_whatever_the_polling():
    def run(step_s):
        emu = Mpu6050Emulator(SwingMotion(), seed=21)
        wake(emu)
        while emu.time_s() + step_s < 3.0:
            emu.advance(step_s)
            emu.read_byte_data(A, 0x3A)
        emu.advance(3.0 - emu.time_s() + 1e-4)
        return emu.truth()

    a, b = run(0.0007), run(0.25)
    np.testing.assert_array_equal(a.gyro_counts, b.gyro_counts)
    np.testing.assert_array_equal(a.accel_counts, b.accel_counts)
    assert not np.array_equal(a.gyro_counts, Mpu6050Emulator(seed=22).truth().gyro_counts)


# -- faults ----------------------------------------------------------------------------------

def test_fail_next_raises_remote_io_then_recovers():
    emu = Mpu6050Emulator()
    emu.fail_next(2, errno.EREMOTEIO, after_calls=1)
    assert emu.read_byte_data(A, 0x75) == 0x68
    for _ in range(2):
        with pytest.raises(OSError) as info:
            emu.read_byte_data(A, 0x75)
        assert info.value.errno == errno.EREMOTEIO
    assert emu.read_byte_data(A, 0x75) == 0x68
    assert emu.errors_raised == 2 and emu.calls == 4


def test_error_probability_fails_with_remote_io_or_eio():
    emu = Mpu6050Emulator(seed=3)
    emu.error_probability = 0.25
    codes = []
    for _ in range(2000):
        try:
            emu.read_byte_data(A, 0x75)
        except OSError as exc:
            codes.append(exc.errno)
    assert set(codes) == {errno.EREMOTEIO, errno.EIO}
    assert len(codes) == pytest.approx(500, abs=80)


def test_disconnect_fails_every_call_and_reconnect_is_a_power_on_reset():
    emu = Mpu6050Emulator()
    wake(emu)
    emu.advance(0.01)
    emu.disconnect(errno.ENXIO)
    for call in (lambda: emu.read_byte_data(A, 0x75), lambda: emu.write_byte_data(A, 0x6B, 1),
                 lambda: emu.read_i2c_block_data(A, 0x74, 12)):
        with pytest.raises(OSError) as info:
            call()
        assert info.value.errno == errno.ENXIO
    emu.advance(1.0)
    emu.reconnect()
    assert emu.read_byte_data(A, 0x6B) == 0x40
    assert fifo_count(emu) == 0
    assert len(emu.truth().time_s) == 10  # nothing sampled while away


def test_wrong_address_and_long_blocks_are_refused():
    emu = Mpu6050Emulator(address=0x69)
    with pytest.raises(OSError) as info:
        emu.read_byte_data(0x68, 0x75)
    assert info.value.errno == errno.EREMOTEIO
    assert emu.read_byte_data(0x69, 0x75) == 0x68
    with pytest.raises(ValueError):
        emu.read_i2c_block_data(0x69, 0x74, 33)


def test_who_am_i_can_be_wrong():
    emu = Mpu6050Emulator(who_am_i=0x12)
    assert emu.read_byte_data(A, 0x75) == 0x12 and emu.chip.name == 'mpu6050'


def test_stuck_fifo_count_never_changes_until_device_reset():
    emu = Mpu6050Emulator()
    wake(emu)
    emu.advance(0.0035)
    emu.stick_fifo()
    for _ in range(5):
        emu.advance(0.01)
        assert fifo_count(emu) == 36
    emu.read_i2c_block_data(A, 0x74, 24)
    assert fifo_count(emu) == 36
    emu.write_byte_data(A, 0x6B, 0x80)
    wake(emu)
    emu.advance(0.0021)
    assert fifo_count(emu) == 24


def test_failed_fifo_read_may_consume_bytes():
    emu = Mpu6050Emulator(seed=1)
    wake(emu)
    consumed = []
    for _ in range(20):
        emu.write_byte_data(A, 0x6A, 0x44)
        emu.advance(0.0021)
        emu.fail_next(1)
        with pytest.raises(OSError):
            emu.read_i2c_block_data(A, 0x74, 24)
        consumed.append(24 - fifo_count(emu))
    assert min(consumed) >= 0 and max(consumed) <= 24 and len(set(consumed)) > 3


def test_realtime_mode_follows_the_monotonic_clock():
    emu = Mpu6050Emulator.realtime(StaticMotion())
    wake(emu)
    start = time.monotonic()
    time.sleep(0.03)
    count = fifo_count(emu)
    elapsed_s = time.monotonic() - start
    assert 12 * math.floor(0.03 * 1000) - 24 <= count <= 12 * math.ceil(elapsed_s * 1000) + 24
    with pytest.raises(RuntimeError):
        emu.advance(0.1)


def test_unplugged_adapter_fails_every_handle_and_only_a_new_one_works():
    emu = Mpu6050Emulator()
    wake(emu)
    old = emu.open_bus()
    emu.advance(0.0105)
    emu.unplug_adapter()
    for handle in (emu, old):
        for call in (lambda: handle.read_byte_data(A, 0x75),
                     lambda: handle.write_byte_data(A, 0x6B, 1),
                     lambda: handle.read_i2c_block_data(A, 0x74, 12)):
            with pytest.raises(OSError) as info:
                call()
            assert info.value.errno == errno.ENODEV
    with pytest.raises(OSError) as info:
        emu.open_bus()
    assert info.value.errno == errno.ENOENT  # no /dev/i2c-n while unplugged
    emu.advance(1.0)
    emu.plug_adapter()
    for handle in (emu, old):  # stale descriptors, for good
        for call in (lambda: handle.read_byte_data(A, 0x75), handle.close):
            with pytest.raises(OSError) as info:
                call()
            assert info.value.errno == errno.EBADF
    new = emu.open_bus()
    assert new.read_byte_data(A, 0x6B) == 0x40  # the chip is back at power-on reset
    assert new.read_byte_data(A, 0x75) == 0x68
    assert len(emu.truth().time_s) == 10  # nothing sampled while unpowered
    assert emu.buses_opened == 2 and emu.errors_raised == 8  # close is no bus call
    new.close()
    assert new.closed
    with pytest.raises(OSError) as info:
        new.read_byte_data(A, 0x75)
    assert info.value.errno == errno.EBADF


def test_accelerometer_reads_k_a_plus_b():
    bias_m_s2 = (0.4, -0.5, 0.7)
    matrix = ((1.02, 0.01, -0.015), (0.01, 0.97, 0.02), (-0.015, 0.02, 1.03))
    motion = StaticMotion(roll_rad=0.3, pitch_rad=-0.2)
    emu = Mpu6050Emulator(motion, noise=False, accel_bias_m_s2=bias_m_s2, accel_matrix=matrix)
    wake(emu)
    emu.advance(0.1)
    reading = np.array([word(emu, 0x3B + 2 * axis) for axis in range(3)]) / 16384.0 * G
    # The specific force of the tilted board at rest, from the motion's own orientation.
    accel = ideal_imu(motion, np.array([0.1]), 0.001)[2][0]
    expected = np.asarray(matrix) @ accel + np.asarray(bias_m_s2)
    np.testing.assert_allclose(reading, expected, atol=G / 16384.0)
    assert np.max(np.abs(reading - accel)) > 0.2   # the errors are there


@pytest.mark.parametrize('kwargs', [{'accel_bias_m_s2': (0.0, 0.0)},
                                    {'accel_matrix': np.eye(2)},
                                    {'accel_bias_m_s2': (np.nan, 0.0, 0.0)}])
def test_malformed_accelerometer_errors_are_refused(kwargs):
    with pytest.raises(ValueError):
        Mpu6050Emulator(**kwargs)
