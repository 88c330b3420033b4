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

"""A register-level MPU-6050 family chip behind the smbus2 bus methods, fed by a known motion.

Use it wherever an ``smbus2.SMBus`` goes::

    emu = Mpu6050Emulator(SwingMotion(), gyro_bias_rad_s=(0.01, 0.0, 0.0), chip='mpu6500')
    imu = Mpu6050(emu, settings, clock_s=emu.time_s, sleep_s=emu.advance)
    imu.configure(); imu.start_fifo()
    emu.advance(0.005); batch = imu.read_fifo()
    truth = emu.truth()      # every sample produced, with its true orientation

Emulated time stands still until :meth:`Mpu6050Emulator.advance` moves it,
so tests are deterministic and run faster than real time.
:meth:`Mpu6050Emulator.realtime` makes emulated time follow
``time.monotonic()`` instead, for a live node without hardware.

The chip is one of :data:`registers.PROFILES` (``chip``; or chosen by
``who_am_i``): its WHO_AM_I, FIFO size, temperature scale, DLPF tables and
accelerometer DLPF register (CONFIG, or ACCEL_CONFIG2 on the MPU-6500
family), and whether SMPLRT_DIV applies at DLPF_CFG 0.

What is modelled: power-on reset values (asleep), DEVICE_RESET, SLEEP,
SMPLRT_DIV with the 8 kHz / 1 kHz gyro output rate chosen by DLPF_CFG,
FS_SEL / AFS_SEL ranges with saturation at full scale, sensor registers
that a burst read sees from one sampling instant, the FIFO with its
FIFO_EN flags and size (the oldest bytes are dropped), FIFO_OFLOW_INT and
DATA_RDY_INT (cleared by reading INT_STATUS), the latched FIFO count, and
an empty FIFO returning its last byte.  The low-pass filter's delay: a
sample that enters the registers at ``t`` holds the gyroscope signal of
``t - gyro delay`` and the accelerometer's of ``t - accel delay`` (the
datasheet delays of the DLPF settings in effect), so a step appears late
as on the chip.  White noise at the datasheet densities over the DLPF
bandwidth, a gyro bias, and a sample clock off its nominal rate
(``sample_clock_error``).  Not modelled: the filter's smoothing of the
signal (only its delay), self test, the auxiliary I2C master (its bypass
is: magnetometers attached with :meth:`Mpu6050Emulator.attach` behind the
auxiliary bus answer on the host bus while INT_PIN_CFG BYPASS_EN is set and
I2C_MST_EN clear), interrupt pins, the DMP, the offset registers.

Faults: transient ``OSError`` (errno 121 EREMOTEIO or 5 EIO) with
``error_probability`` or :meth:`fail_next`; a FIFO read that fails may have
consumed part of the data, as a transfer broken midway does;
:meth:`disconnect` / :meth:`reconnect` (the chip off the bus, back at
power-on reset: asleep); a wrong ``who_am_i``; :meth:`stick_fifo` (count
frozen, no new frames, until a DEVICE_RESET); :meth:`unplug_adapter` /
:meth:`plug_adapter` (the USB-I2C adapter gone, see below).

The emulator is also the I2C adapter.  It is itself the bus handle opened
at construction; :meth:`Mpu6050Emulator.open_bus` opens another, as
``smbus2.SMBus(n)`` opens ``/dev/i2c-n`` again, and is what a driver's
``bus_factory`` calls::

    imu = Mpu6050(emu, settings, clock_s=emu.time_s, sleep_s=emu.advance,
                  bus_factory=emu.open_bus)
    emu.unplug_adapter()   # every call: ENODEV; open_bus(): ENOENT
    emu.plug_adapter()     # handles opened before: EBADF for good; new ones work
"""

import dataclasses
import errno
import math
import os
import time

import numpy as np

from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.core.motions import StaticMotion
from imu_dcm_fusion.core.simulator import ideal_imu
from imu_dcm_fusion.device import registers as reg

POWER_ON_RESET = {reg.PWR_MGMT_1: 0x40}
# Errors of a bus handle whose adapter is gone: raised before any transfer
# reaches the chip, so a FIFO read that fails with them consumed nothing.
ADAPTER_ERRNOS = (errno.ENODEV, errno.EBADF)
READ_ONLY = (set(range(reg.INT_STATUS, reg.GYRO_XOUT_H + 6))
             | {reg.FIFO_COUNTH, reg.FIFO_COUNTH + 1, reg.WHO_AM_I})
CHUNK_SAMPLES = 1024


def _check_clock_error(sample_clock_error):
    if not -0.5 < sample_clock_error < 0.5:
        raise ValueError(f'sample_clock_error must be in (-0.5, 0.5), '
                         f'got {sample_clock_error!r}')


@dataclasses.dataclass(frozen=True)
class EmulatorTruth:
    """Every sample the emulator produced, oldest first.

    Attributes
    ----------
    time_s : numpy.ndarray, shape (N,)
        Instants of measurement in emulated time: when the gyroscope signal
        the sample holds was true (``fifo_time_s`` minus the gyro delay).
    q_wxyz : numpy.ndarray, shape (N, 4)
        True orientation, body->ENU, at ``time_s``.
    gyro_rad_s, accel_m_s2 : numpy.ndarray, shape (N, 3)
        Noise-free, bias-free readings (:func:`simulator.ideal_imu`), each
        at its sensor's instant of measurement.
    gyro_counts, accel_counts : numpy.ndarray, shape (N, 3)
        What the sensor registers held: with noise and bias, quantised
        and saturated at the range then configured.
    in_fifo : numpy.ndarray of bool, shape (N,)
        Whether the sample was written into the FIFO.
    fifo_time_s : numpy.ndarray, shape (N,)
        When the sample entered the sensor registers and the FIFO.

    """

    time_s: np.ndarray
    q_wxyz: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    gyro_counts: np.ndarray
    accel_counts: np.ndarray
    in_fifo: np.ndarray
    fifo_time_s: np.ndarray


class Mpu6050Emulator:
    """An emulated chip of the MPU-6050 family on an emulated I2C bus.

    Parameters
    ----------
    motion : object, optional
        A motion of :mod:`imu_dcm_fusion.core.motions` (default: at rest, flat).
    address : int
        The device's I2C address; other addresses fail with EREMOTEIO.
    seed : int
        Seed of the noise and of the random faults.
    gyro_bias_rad_s : sequence of 3 float
        Constant zero-rate offset.
    accel_bias_m_s2 : sequence of 3 float
        Zero-g offset ``b`` of the accelerometer.
    accel_matrix : 3x3 array_like or None
        ``K``: the accelerometer reads ``K a + b`` (scale on the diagonal,
        cross-axis coupling off it; the errors of
        :func:`imu_dcm_fusion.core.simulator.datasheet_board`); None: identity.
    noise : bool
        Add white noise at the datasheet densities.
    temperature_c : float
        Die temperature reported.
    who_am_i : int or None
        What WHO_AM_I reads; None: the chip's own ID.  An ID other than the
        chip's emulates a part that answers with it (a clone, a fault).
    chip : str, registers.ChipProfile or None
        The part emulated, a profile name (``'mpu6500'``); None: the profile
        of ``who_am_i`` if one has it, else the MPU-6050.
    clock_s : callable or None
        None: time moves only with :meth:`advance`.  Otherwise emulated
        time is ``clock_s()`` minus its value at construction.
    record_truth : bool
        Keep every sample for :meth:`truth` (memory grows with time).
    gravity_m_s2 : float
        Gravity of the motion; the counts stay per standard g, as on the chip.
    sample_clock_error : float
        Relative rate error of the chip's sample clock against emulated
        (host) time: +0.01 samples 1 % fast, every period ``1 / 1.01`` of
        nominal.  The datasheet allows about +-1 %; :meth:`truth` holds
        the true instants.

    Attributes
    ----------
    motion : object
        What the chip senses; replaceable before the chip starts sampling
        (a motion on the wall clock from this emulator's time 0, which is
        known only once it is made).
    error_probability : float
        Chance that any bus call fails with one of ``error_errnos``.
    calls : int
        Bus calls made, failed ones included.
    errors_raised : int
        Bus calls that failed with an ``OSError``.
    buses_opened : int
        Handles returned by :meth:`open_bus`.
    chip : registers.ChipProfile
        The part emulated.

    """

    def __init__(self, motion=None, address=0x68, seed=0, gyro_bias_rad_s=(0.0, 0.0, 0.0),
                 noise=True, temperature_c=25.0, who_am_i=None, clock_s=None,
                 record_truth=True, gravity_m_s2=STANDARD_GRAVITY_M_S2,
                 sample_clock_error=0.0, chip=None, accel_bias_m_s2=(0.0, 0.0, 0.0),
                 accel_matrix=None):
        """Create the emulator at power-on reset (asleep) at emulated time 0."""
        self.chip = _profile(chip, who_am_i)
        self.who_am_i = who_am_i if who_am_i is not None else self.chip.who_am_i[0]
        self.motion = motion if motion is not None else StaticMotion()
        self.address = address
        self.gyro_bias_rad_s = np.asarray(gyro_bias_rad_s, dtype=float)
        self.accel_bias_m_s2 = np.asarray(accel_bias_m_s2, dtype=float)
        self.accel_matrix = np.eye(3) if accel_matrix is None else np.asarray(accel_matrix,
                                                                              dtype=float)
        if self.accel_bias_m_s2.shape != (3,) or self.accel_matrix.shape != (3, 3) \
                or not np.all(np.isfinite(self.accel_bias_m_s2)) \
                or not np.all(np.isfinite(self.accel_matrix)):
            raise ValueError('accel_bias_m_s2 must be 3 finite values and accel_matrix a '
                             'finite 3x3 matrix')
        self.noise = noise
        self.temperature_c = temperature_c
        self.record_truth = record_truth
        self.gravity_m_s2 = gravity_m_s2
        _check_clock_error(sample_clock_error)
        self.sample_clock_error = sample_clock_error
        self.error_probability = 0.0
        self.error_errnos = (errno.EREMOTEIO, errno.EIO)
        self.calls = 0
        self.errors_raised = 0
        self.buses_opened = 0
        noise_seed, fault_seed = np.random.SeedSequence(seed).spawn(2)
        self._rng = np.random.default_rng(noise_seed)
        self._fault_rng = np.random.default_rng(fault_seed)
        self._clock = clock_s
        self._clock_origin_s = clock_s() if clock_s is not None else 0.0
        self._now_s = 0.0
        self._fail_at = {}
        self._gone_errno = None
        # Handles carry the generation they were opened in; unplugging the
        # adapter starts a new one, so every older handle is stale.
        self._adapter_plugged = True
        self._adapter_generation = 0
        self._truth = []
        self._parts = {}
        self._power_on_reset()

    @classmethod
    def realtime(cls, motion=None, **kwargs):
        """Return an emulator whose time follows ``time.monotonic()`` (no truth kept)."""
        kwargs.setdefault('record_truth', False)
        return cls(motion, clock_s=time.monotonic, **kwargs)

    def attach(self, part, behind_aux=True):
        """Put an emulated magnetometer (:mod:`imu_dcm_fusion.device.mag_emulator`) on the bus.

        ``behind_aux``: on the chip's auxiliary bus (inside an MPU-9250, on a
        GY-87), answering on the host bus only while the chip is in bypass;
        else on the host bus itself (a GY-271 beside the board).  The part
        shares this emulator's clock, faults and power; returns it.
        """
        part.time_s = self.time_s
        self._parts[part.address] = (part, behind_aux)
        return part

    def _bypass(self):
        return (self._regs[reg.INT_PIN_CFG] & reg.INT_PIN_CFG_BYPASS_EN
                and not self._regs[reg.USER_CTRL] & reg.USER_CTRL_I2C_MST_EN)

    def _part_at(self, i2c_addr):
        """Return the attached part that answers at ``i2c_addr`` now, or None."""
        part, behind_aux = self._parts.get(i2c_addr, (None, False))
        if part is None or (behind_aux and not self._bypass()):
            return None
        return part

    # -- time ------------------------------------------------------------------------

    def time_s(self):
        """Return the current emulated time in seconds."""
        if self._clock is not None:
            return self._clock() - self._clock_origin_s
        return self._now_s

    def advance(self, dt_s):
        """Move emulated time forward by ``dt_s`` (usable as the driver's ``sleep_s``)."""
        if self._clock is not None:
            raise RuntimeError('a real-time emulator follows its clock; it cannot advance')
        if dt_s < 0:
            raise ValueError('dt_s must be non-negative')
        self._now_s += dt_s

    # -- state -----------------------------------------------------------------------

    def _power_on_reset(self):
        self._regs = bytearray(128)
        for register, value in POWER_ON_RESET.items():
            self._regs[register] = value
        self._fifo = bytearray()
        self._fifo_count_latch = 0
        self._fifo_last_byte = 0
        self._fifo_stuck = False
        self._grid = None
        self._cache = None

    def _awake(self):
        return not self._regs[reg.PWR_MGMT_1] & reg.PWR_MGMT_1_SLEEP

    def _start_grid(self, now_s):
        """(Re)start the sample clock: first sample one period after ``now_s``."""
        dlpf = self._regs[reg.CONFIG] & reg.CONFIG_DLPF_MASK
        accel_dlpf = self._regs[self.chip.accel_dlpf_register] & reg.CONFIG_DLPF_MASK
        divider = 1 + self._regs[reg.SMPLRT_DIV] if self.chip.divider_applies(dlpf) else 1
        period = divider / reg.gyro_output_rate_hz(dlpf) / (1.0 + self.sample_clock_error)
        self._grid = {'origin_s': now_s, 'period_s': period, 'next_k': 1,
                      'gyro_dlpf': self.chip.gyro_dlpf[dlpf],
                      'accel_dlpf': self.chip.accel_dlpf[accel_dlpf]}
        self._cache = None

    def set_sample_clock_error(self, sample_clock_error):
        """Change the sample clock's rate error from now on, without a phase step.

        What a warming chip does to its oscillator; the samples produced so
        far keep their instants and the next one follows the last at the
        new period.
        """
        _check_clock_error(sample_clock_error)
        self._sync()
        self.sample_clock_error = sample_clock_error
        g = self._grid
        if g is not None:
            self._start_grid(g['origin_s'] + (g['next_k'] - 1) * g['period_s'])

    def peek(self, register):
        """Return a register's stored value without any read side effect."""
        if register == reg.WHO_AM_I:
            return self.who_am_i
        return self._regs[register]

    @property
    def fifo_bytes(self):
        """Bytes now in the FIFO."""
        self._sync()
        return len(self._fifo)

    # -- sample production -----------------------------------------------------------

    def _sync(self):
        """Produce every sample due up to now."""
        if self._grid is None or self._gone_errno is not None or not self._adapter_plugged:
            return
        g = self._grid
        k_last = math.floor((self.time_s() - g['origin_s']) / g['period_s'] + 1e-9)
        while g['next_k'] <= k_last:
            self._emit(g['next_k'], k_last)

    def _chunk(self, k):
        """Physical readings for the cache chunk holding sample ``k`` (vectorised)."""
        g = self._grid
        start = ((k - 1) // CHUNK_SAMPLES) * CHUNK_SAMPLES + 1
        if self._cache is not None and self._cache['start'] == start:
            return self._cache
        t = g['origin_s'] + np.arange(start, start + CHUNK_SAMPLES) * g['period_s']
        gyro_dlpf, accel_dlpf = g['gyro_dlpf'], g['accel_dlpf']
        # The filter's delay: each sensor's register holds its signal of a while ago.
        t_gyro = t - gyro_dlpf.delay_s
        q, gyro, accel = ideal_imu(self.motion, t_gyro, g['period_s'], self.gravity_m_s2)
        if accel_dlpf.delay_s != gyro_dlpf.delay_s:
            accel = ideal_imu(self.motion, t - accel_dlpf.delay_s, g['period_s'],
                              self.gravity_m_s2)[2]
        gyro_meas = gyro + self.gyro_bias_rad_s
        accel_meas = accel @ self.accel_matrix.T + self.accel_bias_m_s2
        if self.noise:
            gyro_meas += self._rng.normal(
                0.0, self.chip.gyro_noise_density_rad_s * math.sqrt(gyro_dlpf.bandwidth_hz),
                gyro.shape)
            accel_meas += self._rng.normal(
                0.0, self.chip.accel_noise_density_m_s2 * math.sqrt(accel_dlpf.bandwidth_hz),
                accel.shape)
        self._cache = {'start': start, 't': t, 't_gyro': t_gyro, 'q': q, 'gyro': gyro,
                       'accel': accel, 'gyro_meas': gyro_meas, 'accel_meas': accel_meas}
        return self._cache

    def _emit(self, k_first, k_last):
        """Emit samples ``k_first..k_last`` that lie in one cache chunk."""
        c = self._chunk(k_first)
        stop = min(k_last + 1, c['start'] + CHUNK_SAMPLES)
        sl = slice(k_first - c['start'], stop - c['start'])
        self._grid['next_k'] = stop
        gyro_fs = reg.GYRO_RANGES_DPS[(self._regs[reg.GYRO_CONFIG] >> 3) & 3]
        accel_fs = reg.ACCEL_RANGES_G[(self._regs[reg.ACCEL_CONFIG] >> 3) & 3]
        gyro_lsb = reg.GYRO_LSB_PER_DPS[gyro_fs] * 180.0 / math.pi
        accel_lsb = reg.ACCEL_LSB_PER_G[accel_fs] / STANDARD_GRAVITY_M_S2
        gyro_counts = np.clip(np.round(c['gyro_meas'][sl] * gyro_lsb), -32768, 32767)
        accel_counts = np.clip(np.round(c['accel_meas'][sl] * accel_lsb), -32768, 32767)
        temp_count = self.chip.temperature_counts(self.temperature_c)
        n = len(gyro_counts)
        temp_counts = np.full((n, 1), temp_count)
        last = np.concatenate([accel_counts[-1], [temp_count], gyro_counts[-1]])
        self._regs[reg.ACCEL_XOUT_H:reg.ACCEL_XOUT_H + 14] = last.astype('>i2').tobytes()
        self._regs[reg.INT_STATUS] |= reg.INT_STATUS_DATA_RDY
        in_fifo = self._push_fifo(accel_counts, temp_counts, gyro_counts)
        if self.record_truth:
            self._truth.append((c['t_gyro'][sl], c['q'][sl], c['gyro'][sl], c['accel'][sl],
                                gyro_counts.astype(np.int16), accel_counts.astype(np.int16),
                                np.full(n, in_fifo), c['t'][sl]))

    def _push_fifo(self, accel_counts, temp_counts, gyro_counts):
        """Write the enabled measurements into the FIFO, in register order."""
        flags = self._regs[reg.FIFO_EN]
        if not self._regs[reg.USER_CTRL] & reg.USER_CTRL_FIFO_EN or self._fifo_stuck:
            return False
        parts = [(reg.FIFO_EN_ACCEL, accel_counts), (reg.FIFO_EN_TEMP, temp_counts),
                 (reg.FIFO_EN_XG, gyro_counts[:, 0:1]), (reg.FIFO_EN_YG, gyro_counts[:, 1:2]),
                 (reg.FIFO_EN_ZG, gyro_counts[:, 2:3])]
        columns = [values for bit, values in parts if flags & bit]
        if not columns:
            return False
        data = np.hstack(columns).astype('>i2').tobytes()
        self._fifo += data
        excess = len(self._fifo) - self.chip.fifo_bytes
        if excess > 0:
            del self._fifo[:excess]
            self._regs[reg.INT_STATUS] |= reg.INT_STATUS_FIFO_OFLOW
        return True

    def truth(self):
        """Return the :class:`EmulatorTruth` of every sample produced so far."""
        self._sync()
        if not self._truth:
            empty3 = np.zeros((0, 3))
            return EmulatorTruth(np.zeros(0), np.zeros((0, 4)), empty3, empty3,
                                 empty3.astype(np.int16), empty3.astype(np.int16),
                                 np.zeros(0, dtype=bool), np.zeros(0))
        columns = [np.concatenate(parts) for parts in zip(*self._truth)]
        return EmulatorTruth(*columns)

    # -- faults ----------------------------------------------------------------------

    def fail_next(self, count=1, errno_code=errno.EREMOTEIO, after_calls=0):
        """Make ``count`` bus calls fail with ``errno_code``, after ``after_calls`` good ones."""
        for i in range(count):
            self._fail_at[self.calls + after_calls + 1 + i] = errno_code

    def disconnect(self, errno_code=errno.EREMOTEIO):
        """Take the device off the bus: every call fails until :meth:`reconnect`."""
        self._sync()
        self._gone_errno = errno_code

    def reconnect(self):
        """Put the device back, at power-on reset (asleep, FIFO empty)."""
        self._gone_errno = None
        self._power_on_reset()
        self._power_off_parts()

    def unplug_adapter(self):
        """Pull the USB-I2C adapter: every handle fails with ENODEV, :meth:`open_bus` with ENOENT.

        The adapter powers the chip (a sensor on the adapter's 3.3 V pin):
        it stops sampling, and comes back at power-on reset with
        :meth:`plug_adapter`.
        """
        self._sync()
        self._adapter_plugged = False
        self._adapter_generation += 1
        self._power_off_parts()

    def plug_adapter(self):
        """Plug the adapter back: only handles opened from now on work; older ones: EBADF."""
        self._adapter_plugged = True
        self._power_on_reset()
        self._power_off_parts()

    def open_bus(self):
        """Open a new handle on the adapter, as ``smbus2.SMBus(n)`` does; the bus factory.

        Raises
        ------
        OSError
            ENOENT while the adapter is unplugged (no ``/dev/i2c-n``).

        """
        if not self._adapter_plugged:
            raise OSError(errno.ENOENT, os.strerror(errno.ENOENT))
        self.buses_opened += 1
        return EmulatedBus(self, self._adapter_generation)

    def _power_off_parts(self):
        """Put the magnetometers back at power-on reset: the board lost power."""
        for part, _ in self._parts.values():
            part.power_on_reset()

    def _adapter_errno(self, generation):
        """Return the errno of a call on a handle of ``generation``, or None if it works."""
        if not self._adapter_plugged:
            return errno.ENODEV
        if generation != self._adapter_generation:
            return errno.EBADF
        return None

    def _check_adapter(self, generation):
        """Fail a call the adapter cannot carry; it never reaches the chip."""
        code = self._adapter_errno(generation)
        if code is not None:
            self.calls += 1
            self.errors_raised += 1
            raise OSError(code, os.strerror(code))

    def stick_fifo(self):
        """Freeze the FIFO: its count never changes and no frames enter, until DEVICE_RESET."""
        self._sync()
        self._fifo_stuck = True
        self._fifo_count_latch = len(self._fifo)

    def _check_call(self, i2c_addr):
        """Advance the device to now, then fail the call if a fault says so."""
        self.calls += 1
        self._sync()
        code = None
        if i2c_addr != self.address and self._part_at(i2c_addr) is None:
            code = errno.EREMOTEIO
        elif self._gone_errno is not None:
            code = self._gone_errno
        elif self.calls in self._fail_at:
            code = self._fail_at.pop(self.calls)
        elif self.error_probability and self._fault_rng.random() < self.error_probability:
            code = self.error_errnos[self._fault_rng.integers(len(self.error_errnos))]
        if code is not None:
            self.errors_raised += 1
            raise OSError(code, os.strerror(code))

    # -- the smbus2 bus methods ------------------------------------------------------

    def _read_register(self, register):
        if register == reg.WHO_AM_I:
            return self.who_am_i
        if register == reg.FIFO_COUNTH:
            if not self._fifo_stuck:
                self._fifo_count_latch = len(self._fifo)
            return self._fifo_count_latch >> 8
        if register == reg.FIFO_COUNTH + 1:
            return self._fifo_count_latch & 0xFF
        return self._regs[register]

    def _read_fifo(self, length):
        data = self._fifo[:length]
        del self._fifo[:length]
        if data:
            self._fifo_last_byte = data[-1]
        return list(data) + [self._fifo_last_byte] * (length - len(data))

    def read_byte_data(self, i2c_addr, register, force=None):
        """Read one register (smbus2 signature)."""
        return self.read_i2c_block_data(i2c_addr, register, 1, force)[0]

    def read_i2c_block_data(self, i2c_addr, register, length, force=None):
        """Burst-read ``length`` bytes from ``register`` on (FIFO_R_W: from the FIFO)."""
        return self._read_block(0, i2c_addr, register, length)

    def write_byte_data(self, i2c_addr, register, value, force=None):
        """Write one register (smbus2 signature), with the chip's side effects."""
        self._write_byte(0, i2c_addr, register, value)

    def close(self):
        """Close the handle opened at construction (nothing to release).

        Raises ``OSError`` once the adapter was unplugged, as every call on
        a stale handle does.
        """
        code = self._adapter_errno(0)
        if code is not None:
            raise OSError(code, os.strerror(code))

    def _read_block(self, generation, i2c_addr, register, length):
        if not 1 <= length <= 32:
            raise ValueError('Desired block length over 32 bytes')
        self._check_adapter(generation)
        try:
            self._check_call(i2c_addr)
        except OSError:
            if register == reg.FIFO_R_W and i2c_addr == self.address:
                # A transfer broken midway has already clocked out some bytes.
                self._read_fifo(int(self._fault_rng.integers(0, length + 1)))
            raise
        if i2c_addr != self.address:
            return self._part_at(i2c_addr).read(register, length)
        if register == reg.FIFO_R_W:
            return self._read_fifo(length)
        values = [self._read_register((register + i) & 0x7F) for i in range(length)]
        if register <= reg.INT_STATUS < register + length:
            self._regs[reg.INT_STATUS] = 0
        return values

    def _write_byte(self, generation, i2c_addr, register, value):
        self._check_adapter(generation)
        self._check_call(i2c_addr)
        if i2c_addr != self.address:
            self._part_at(i2c_addr).write(register, value)
            return
        value &= 0xFF
        if register in READ_ONLY:
            return
        if register == reg.PWR_MGMT_1:
            if value & reg.PWR_MGMT_1_DEVICE_RESET:
                self._power_on_reset()
                return
            was_awake = self._awake()
            self._regs[register] = value
            if self._awake() and not was_awake:
                self._start_grid(self.time_s())
            elif not self._awake():
                self._grid = None
            return
        if register == reg.USER_CTRL:
            if value & reg.USER_CTRL_FIFO_RESET:
                self._fifo.clear()
            # The reset bits clear themselves.
            self._regs[register] = value & ~0x07
            return
        self._regs[register] = value
        if (register in (reg.SMPLRT_DIV, reg.CONFIG, reg.ACCEL_CONFIG2)
                and self._grid is not None):
            self._start_grid(self.time_s())


def _profile(chip, who_am_i):
    """Return the profile of the ``chip`` argument (a name or a profile) or of ``who_am_i``."""
    if isinstance(chip, reg.ChipProfile):
        return chip
    if chip is None:
        return reg.BY_WHO_AM_I.get(who_am_i, reg.DEFAULT_PROFILE)
    if chip not in reg.PROFILES:
        raise ValueError(f'chip must be one of {", ".join(reg.PROFILES)}, got {chip!r}')
    return reg.PROFILES[chip]


class EmulatedBus:
    """A handle on the emulator's adapter from :meth:`Mpu6050Emulator.open_bus`.

    Has the smbus2 bus methods.  It works until the adapter is unplugged;
    then every call, ``close`` included, fails with ENODEV while the
    adapter is away and EBADF once it is back (a stale descriptor).  After
    ``close`` every call fails as on a stale handle.

    Attributes
    ----------
    closed : bool

    """

    def __init__(self, emulator, generation):
        """Bind to ``emulator``'s adapter as plugged in ``generation``."""
        self._emulator = emulator
        self._generation = generation
        self.closed = False

    def _live_generation(self):
        # A closed handle belongs to no generation: every call fails, EBADF.
        return -1 if self.closed else self._generation

    def read_byte_data(self, i2c_addr, register, force=None):
        """Read one register (smbus2 signature)."""
        return self.read_i2c_block_data(i2c_addr, register, 1, force)[0]

    def read_i2c_block_data(self, i2c_addr, register, length, force=None):
        """Burst-read ``length`` bytes from ``register`` on (smbus2 signature)."""
        return self._emulator._read_block(self._live_generation(), i2c_addr, register, length)

    def write_byte_data(self, i2c_addr, register, value, force=None):
        """Write one register (smbus2 signature)."""
        self._emulator._write_byte(self._live_generation(), i2c_addr, register, value)

    def close(self):
        """Close the handle; raises ``OSError`` if its adapter went away, closed even then."""
        code = None if self.closed else self._emulator._adapter_errno(self._generation)
        self.closed = True
        if code is not None:
            raise OSError(code, os.strerror(code))
