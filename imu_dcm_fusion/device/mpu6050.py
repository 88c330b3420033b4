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

"""Loss-free driver of the MPU-6050 family over any smbus2-like bus, raw counts to SI units.

Public API (stable; no ROS in here)::

    settings = Mpu6050Settings(bus=1, address=0x68, gyro_range_dps=250,
                               accel_range_g=2, dlpf_cfg=3, sample_rate_hz=200.0,
                               chip='auto', accept_who_am_i='')
    imu = Mpu6050.open(settings)  # smbus2.SMBus(settings.bus), re-opened if it is lost
    imu.start()                # configure() and start_fifo(), retrying transfer errors
    #   or imu.start_later():  poll() starts it once the chip answers (hot-plug)
    #   configure():           WHO_AM_I -> chip profile, reset, wake (PLL), DLPF, divider, ranges
    #   start_fifo():          accel + temperature + gyro into the FIFO, time base anchored
    imu.chip                   # the registers.ChipProfile found; str(imu.chip): its part name
    batch = imu.poll()         # every few ms: all new samples, errors handled
    for t_s, gyro_rad_s, accel_m_s2 in batch: ...
    batch.temperature_c        # die temperature of every sample
    imu.diagnostics()          # dict: state, chip, counters, last error, settings, clock
    imu.close()

``read_fifo()`` is ``poll()`` without the recovery policy: it raises
:class:`Mpu6050Error`.  ``read_sample()`` reads one 14-byte burst (accel,
temperature, gyro) without the FIFO.  ``reinitialise()`` redoes
``configure()`` and, when streaming, ``start_fifo()``; :class:`Backoff`
gives the delay before the next attempt.

The bus is anything with the smbus2 ``SMBus`` methods ``read_byte_data``,
``write_byte_data``, ``read_i2c_block_data`` and ``close``: a real
``smbus2.SMBus(bus)`` or :class:`imu_dcm_fusion.device.emulator.Mpu6050Emulator`.

Stamps are the instant of measurement: the sample count on a servoed
period (:mod:`imu_dcm_fusion.device.clock`) minus the group delay of the
configured gyroscope low-pass filter of the chip found.  The register map
and the chip profiles are in :mod:`imu_dcm_fusion.device.registers`; the design
(chip identification, stamps, overflow, faults, bus loss) is explained in
docs/driver.md.
"""

import dataclasses
import functools
import math
import time

import numpy as np

from imu_dcm_fusion.device import clock as stamp_clock
from imu_dcm_fusion.device import registers as reg
from imu_dcm_fusion.device.device_state import DeviceState
from imu_dcm_fusion.device.i2c_faults import (
    Backoff, BUS_LOST_ERRNOS, ChipSettingsError, describe_os_error, DeviceIdError, LOST_BUS,
    Mpu6050Error)
from imu_dcm_fusion.device.mpu6050_settings import CHIP_AUTO, Mpu6050Settings
from imu_dcm_fusion.device.samples import empty_batch, Mpu6050Counters, Sample, SampleBatch


# Start-up: a device that fails is tried this often, the waits doubling
# from START_RETRY_S: a transfer error on a long cable is not a missing chip.
START_ATTEMPTS = 3
START_RETRY_S = 0.1

# RM-MPU-6000A: wait 100 ms after DEVICE_RESET; PS-MPU-6000A: gyro
# start-up time 30 ms.
RESET_WAIT_S = 0.1
STARTUP_WAIT_S = 0.05


class Mpu6050:
    """A chip of the MPU-6050 family over an smbus2-like bus; see the module docstring.

    Parameters
    ----------
    bus : object
        Has ``read_byte_data``, ``write_byte_data``, ``read_i2c_block_data``
        and ``close`` with the smbus2 signatures.
    settings : Mpu6050Settings
    clock_s : callable
        Monotonic clock in seconds; sample times are on its time base.
    sleep_s : callable
        Sleeps for the given seconds (waits after reset and wake-up).
    errors_before_reinit : int
        Consecutive failed transfers after which :meth:`poll` stops
        retrying the FIFO and re-initialises the device.
    backoff : Backoff or None
        Delays between :meth:`poll`'s re-initialisation attempts.
    bus_factory : callable or None
        Returns a new open bus (``functools.partial(smbus2.SMBus, 1)``).
        With it, a bus failing with ENODEV or EBADF is closed and the next
        :meth:`configure` (so :meth:`reinitialise`) opens a new one.  None:
        ``bus`` is kept whatever fails.
    servo : clock.ServoSettings or None
        The stamp clock's servo.
    aux_bypass : bool
        Join the chip's auxiliary I2C bus to the host bus (INT_PIN_CFG
        BYPASS_EN, at every configuration): a magnetometer behind it (the
        AK8963 of an MPU-9250, a GY-87's HMC5883L) then answers on ``bus``.

    Attributes
    ----------
    chip : registers.ChipProfile or None
        The profile in use, from the last :meth:`configure`; ``str()`` of it
        is the part name.
    who_am_i : int or None
        What WHO_AM_I read at the last :meth:`configure`.

    """

    def __init__(self, bus, settings=None, clock_s=time.monotonic, sleep_s=time.sleep,
                 errors_before_reinit=3, backoff=None, bus_factory=None, servo=None,
                 aux_bypass=False):
        """Wrap the bus; nothing is sent until :meth:`configure`."""
        self.bus = bus
        self.bus_factory = bus_factory
        self.aux_bypass = aux_bypass
        self.settings = settings if settings is not None else Mpu6050Settings()
        self.clock_s = clock_s
        self.sleep_s = sleep_s
        self.errors_before_reinit = errors_before_reinit
        self.backoff = backoff if backoff is not None else Backoff()
        self.counters = Mpu6050Counters()
        self.last_error = None
        self.streaming = False
        self._state = DeviceState.IDLE
        self._retry_at_s = None
        self._consecutive_errors = 0
        self._needs_fifo_reset = False
        self._next_index = 0
        self._pending_lost = 0
        self._frames_since_s = 0.0
        self.chip = None
        self.who_am_i = None
        self._stamp_delay_s = 0.0
        self._last_temperature_c = math.nan
        self._clock = stamp_clock.StampClock(self.settings.sample_period_s, servo)
        # (index, stamp) of the newest sample returned: no anchor goes back past it.
        self._newest = None
        self._window_start_s = 0.0
        self._window_index = 0

    @classmethod
    def open(cls, settings=None, bus_missing_ok=False, **kwargs):
        """Open ``smbus2.SMBus(settings.bus)``; return a driver that re-opens it when lost.

        Not configured yet.  Raises ``OSError`` if ``/dev/i2c-<bus>`` cannot
        be opened, unless ``bus_missing_ok``: then the driver starts as if
        the bus had been lost, and :meth:`configure` tries to open it (for
        :meth:`start_later`).
        """
        import smbus2
        settings = settings if settings is not None else Mpu6050Settings()
        factory = functools.partial(smbus2.SMBus, settings.bus)
        try:
            bus = factory()
        except OSError:
            if not bus_missing_ok:
                raise
            bus = LOST_BUS
        return cls(bus, settings, bus_factory=factory, **kwargs)

    # -- bus access: every OSError becomes an Mpu6050Error ---------------------------

    @property
    def state(self):
        """Return the driver's :class:`~imu_dcm_fusion.device.device_state.DeviceState`."""
        return self._state

    @property
    def bus_lost(self):
        """Whether the bus was closed after its adapter vanished and awaits re-opening."""
        return self.bus is LOST_BUS

    def _fail(self, action, register, exc):
        self.counters.i2c_errors += 1
        self._consecutive_errors += 1
        name = reg.REGISTER_NAMES.get(register, f'0x{register:02X}')
        err = Mpu6050Error(
            f'I2C {action} {name} (0x{register:02X}) of the {self._part_name} at '
            f'0x{self.settings.address:02X} on bus {self.settings.bus} failed: '
            f'{describe_os_error(exc)}', register=register, errno=exc.errno)
        self.last_error = str(err)
        if exc.errno in BUS_LOST_ERRNOS and self.bus_factory is not None:
            self._drop_bus()
        return err

    def _drop_bus(self):
        """Close a bus whose descriptor died; ``configure`` opens the next one."""
        try:
            self.bus.close()
        except OSError:
            pass  # the descriptor is gone either way; recovery must not stop here
        self.bus = LOST_BUS

    def _reopen_bus(self):
        try:
            self.bus = self.bus_factory()
        except OSError as exc:
            err = Mpu6050Error(f're-opening I2C bus {self.settings.bus} failed: '
                               f'{describe_os_error(exc)}', errno=exc.errno)
            self.last_error = str(err)
            raise err from exc
        self.counters.bus_reopens += 1

    def _read(self, register, length):
        try:
            data = self.bus.read_i2c_block_data(self.settings.address, register, length)
        except OSError as exc:
            raise self._fail('read of', register, exc) from exc
        self._consecutive_errors = 0
        return data

    def _read_byte(self, register):
        try:
            value = self.bus.read_byte_data(self.settings.address, register)
        except OSError as exc:
            raise self._fail('read of', register, exc) from exc
        self._consecutive_errors = 0
        return value

    def _write(self, register, value):
        try:
            self.bus.write_byte_data(self.settings.address, register, value)
        except OSError as exc:
            raise self._fail('write of', register, exc) from exc
        self._consecutive_errors = 0

    # -- configuration ---------------------------------------------------------------

    @property
    def _profile(self):
        """Return the chip's profile; the MPU-6050's until one was identified."""
        return self.chip if self.chip is not None else reg.DEFAULT_PROFILE

    @property
    def _part_name(self):
        return self._profile.part

    def _refuse(self, err):
        self.last_error = str(err)
        return err

    def identify(self):
        """Read WHO_AM_I and choose the chip profile; nothing is written.

        An ID is accepted if a profile knows it or the settings'
        ``accept_who_am_i`` lists it; 0x00 and 0xFF never are.  The profile
        is the one named by the ``chip`` setting, else the ID's, else
        (an accepted unknown ID) the MPU-6050's.

        Returns
        -------
        registers.ChipProfile

        Raises
        ------
        DeviceIdError
            The message names the ID read, the IDs known and the override.

        """
        found = self._read_byte(reg.WHO_AM_I)
        s = self.settings
        where = f'at 0x{s.address:02X} on bus {s.bus}'
        if found in reg.NEVER_ACCEPTED_IDS:
            raise self._refuse(DeviceIdError(
                f'WHO_AM_I {where} reads 0x{found:02X}: no chip answers (check the address, '
                f'AD0, power and the wiring); this value is never accepted', found))
        if found not in reg.BY_WHO_AM_I and found not in s.accepted_ids:
            raise self._refuse(DeviceIdError(
                f'WHO_AM_I {where} reads 0x{found:02X}, not a known chip of the MPU-6050 '
                f'family (known: {reg.describe_ids()}).  If you vouch for this chip, accept '
                f'it with accept_who_am_i=0x{found:02X} (parameter mpu6050.accept_who_am_i) '
                f'and choose its profile with chip=<{"|".join(reg.PROFILES)}> (parameter '
                f'mpu6050.chip; auto drives it as an MPU-6050)', found))
        if s.chip != CHIP_AUTO:
            chip = reg.PROFILES[s.chip]
        else:
            chip = reg.BY_WHO_AM_I.get(found, reg.DEFAULT_PROFILE)
        problem = s.unsupported_by(chip)
        if problem:
            raise self._refuse(ChipSettingsError(
                f'WHO_AM_I {where} reads 0x{found:02X} ({chip.part}): {problem}', found))
        self.who_am_i = found
        self.chip = chip
        self._stamp_delay_s = chip.stamp_delay_s(s.dlpf_cfg)
        return chip

    def configure(self):
        """Identify, reset and configure the chip; it then samples but the FIFO is off.

        WHO_AM_I is read before anything is written, so that another device
        at 0x68 (an RTC, say) is never written to.  A bus lost with its
        adapter is first opened again from the ``bus_factory``.  On the
        MPU-6500 family ACCEL_CONFIG2 gets the same DLPF_CFG as CONFIG.
        """
        if self.bus_lost:
            self._reopen_bus()
        chip = self.identify()
        self._write(reg.PWR_MGMT_1, reg.PWR_MGMT_1_DEVICE_RESET)
        self.sleep_s(RESET_WAIT_S)
        self._write(reg.PWR_MGMT_1, reg.PWR_MGMT_1_CLKSEL_PLL_GYRO_X)
        values = self.settings.register_values()
        for register, value in values.items():
            self._write(register, value)
        if chip.accel_dlpf_register == reg.ACCEL_CONFIG2 or chip.write_accel_config2:
            self._write(reg.ACCEL_CONFIG2, self.settings.dlpf_cfg)
        if self.aux_bypass:
            # The reset cleared it; USER_CTRL's I2C_MST_EN stays 0 (the FIFO
            # writes never set it), as bypass needs (docs/driver.md).
            self._write(reg.INT_PIN_CFG, reg.INT_PIN_CFG_BYPASS_EN)
        # A device that acknowledges but drops writes would otherwise stream
        # at the wrong scale; one burst read checks the four registers every
        # part has (ACCEL_CONFIG2 is not checked: a clone may lack it).
        readback = list(self._read(reg.SMPLRT_DIV, len(values)))
        if readback != list(values.values()):
            raise Mpu6050Error(f'configuration read back as {readback}, wrote '
                               f'{list(values.values())}', register=reg.SMPLRT_DIV)
        self.sleep_s(STARTUP_WAIT_S)
        self._state = DeviceState.CONFIGURED

    def start(self, attempts=START_ATTEMPTS, first_wait_s=START_RETRY_S):
        """Configure and start the FIFO, retrying transfer errors; for start-up.

        Waits ``first_wait_s``, doubling, between the ``attempts`` (with
        ``sleep_s``).  A :class:`DeviceIdError` is raised at once: a wrong
        chip stays wrong.

        Raises
        ------
        Mpu6050Error
            The last attempt's error.

        """
        for attempt in range(attempts):
            try:
                self.configure()
                self.start_fifo()
                return
            except DeviceIdError:  # a wrong chip, or one that cannot run the settings
                raise
            except Mpu6050Error:
                if attempt + 1 == attempts:
                    raise
                self.sleep_s(first_wait_s * 2 ** attempt)

    def start_later(self):
        """Leave the start to :meth:`poll`: for a chip that is not (yet) there.

        Each due poll tries :meth:`configure` and :meth:`start_fifo`, with
        :class:`Backoff` delays while they fail, and returns empty batches
        until one succeeds; :meth:`diagnostics` says ``waiting`` and the
        last error meanwhile.  A wrong WHO_AM_I is retried too (the error
        names the part found): a chip is being plugged in.
        """
        self._state = DeviceState.WAITING
        self._retry_at_s = self.clock_s()

    def start_fifo(self):
        """Reset the FIFO, stream accel, temperature and gyro into it, anchor the time base."""
        self._next_index = 0
        self._pending_lost = 0
        self._reset_fifo(count_lost=False)
        self.streaming = True
        self._state = DeviceState.STREAMING

    def _reset_fifo(self, count_lost=True):
        """Empty and re-enable the FIFO (sequence of InvenSense's reference driver)."""
        self._needs_fifo_reset = True
        self._write(reg.FIFO_EN, 0)
        self._write(reg.USER_CTRL, 0)
        self._write(reg.USER_CTRL, reg.USER_CTRL_FIFO_RESET)
        self._read_byte(reg.INT_STATUS)  # clears a stale FIFO_OFLOW_INT
        t_before_enable_s = self.clock_s()
        self._write(reg.USER_CTRL, reg.USER_CTRL_FIFO_EN)
        self._write(reg.FIFO_EN, reg.FIFO_EN_STREAM)
        self._anchor(self.clock_s(), count_lost)
        self._frames_since_s = t_before_enable_s
        self._needs_fifo_reset = False

    def _anchor(self, t_anchor_s, count_lost):
        """Stamp the next sample ``t_anchor_s + period / 2``, skipping those lost since.

        Never earlier than the newest sample returned, whatever the chip
        found (its filter delay) and the clock did (:meth:`StampClock.anchor`).
        """
        if count_lost:
            elapsed_s = t_anchor_s - self._clock.stamp_s(self._next_index)
            lost = max(0, math.floor(elapsed_s / self._clock.period_est_s) + 1)
            self._next_index += lost
            self._pending_lost += lost
            self.counters.lost_samples += lost
        after = None
        if self._newest is not None:
            # On the clock's time base: with the delay of the chip found now.
            index, time_s = self._newest
            after = (index, time_s + self._stamp_delay_s)
        if self._clock.anchor(t_anchor_s, self._next_index, after):
            self.counters.stamp_slews += 1
        self._window_start_s = t_anchor_s
        self._window_index = self._next_index

    def reinitialise(self):
        """Reset and configure the chip again and, if it was streaming, restart the FIFO.

        A bus lost with its adapter is opened anew first (:meth:`configure`).
        Raises :class:`Mpu6050Error` if the device still fails; retry after
        :meth:`Backoff.next_delay_s`.  Samples missed meanwhile are counted
        as lost and skipped in the index.
        """
        self.configure()
        if self.streaming:
            self._reset_fifo(count_lost=True)
            self._state = DeviceState.STREAMING
        self.counters.reconnects += 1

    # -- reading ---------------------------------------------------------------------

    def read_sample(self):
        """Read accel, temperature and gyro in one 14-byte burst (no FIFO).

        Returns
        -------
        Sample
            Stamped with ``clock_s()`` at the read.

        """
        raw = self._read(reg.ACCEL_XOUT_H, reg.BURST_BYTES)
        t_s = self.clock_s()
        counts = np.frombuffer(bytes(raw), dtype='>i2').astype(float)
        s = self.settings
        return Sample(t_s, counts[4:7] * s.gyro_scale_rad_s, counts[0:3] * s.accel_scale_m_s2,
                      self._profile.temperature_c(counts[3]))

    def _fifo_fault(self, message):
        self.counters.fifo_faults += 1
        self._needs_fifo_reset = True
        err = Mpu6050Error(f'FIFO fault: {message}; the device needs a reset',
                           register=reg.FIFO_COUNTH)
        self.last_error = str(err)
        return err

    def _overflowed(self):
        self.counters.overflows += 1
        self.counters.fifo_resets += 1
        self._reset_fifo(count_lost=True)
        return empty_batch(self._take_lost())

    def _take_lost(self):
        lost, self._pending_lost = self._pending_lost, 0
        return lost

    def read_fifo(self):
        """Read every whole frame in the FIFO.

        Returns
        -------
        SampleBatch
            Possibly empty; after an overflow empty, with ``lost`` set.

        Raises
        ------
        Mpu6050Error
            On a bus error or a stuck FIFO (call :meth:`reinitialise`).  A
            failure while reading frames costs a FIFO reset on the next
            call, since a transfer broken midway may have consumed part of
            a frame; a failed FIFO_COUNT read costs nothing.

        """
        if not self.streaming:
            raise RuntimeError('call start_fifo() first')
        if self._needs_fifo_reset:
            self.counters.fifo_resets += 1
            self._reset_fifo(count_lost=True)
        t_before_count_s = self.clock_s()
        high, low = self._read(reg.FIFO_COUNTH, 2)
        t_count_s = self.clock_s()
        count = (high << 8) | low
        if count > self._fifo_frames_max * reg.FRAME_BYTES:
            return self._overflowed()
        frames = count // reg.FRAME_BYTES
        rate = self.settings.sample_rate_hz
        # The previous read left less than a frame, so no more can have
        # arrived than the elapsed time allows (1 % clock tolerance + slack).
        # The time is measured from before the previous count was read: a
        # stall of the host between that read and its clock reading must
        # not shorten the window and make a healthy FIFO look stuck.
        window_s = t_count_s - self._frames_since_s
        if frames > window_s * rate * 1.05 + 2:
            raise self._fifo_fault(f'{frames} frames in {window_s:.4f} s at {rate:g} Hz')
        self._frames_since_s = t_before_count_s
        self._needs_fifo_reset = True
        chunks = []
        for first in range(0, frames, reg.FRAMES_PER_READ):
            n = min(reg.FRAMES_PER_READ, frames - first)
            chunks.append(bytes(self._read(reg.FIFO_R_W, n * reg.FRAME_BYTES)))
        # Checked after the data: an overflow during the read would have
        # shifted the bytes just read.
        if self._read_byte(reg.INT_STATUS) & reg.INT_STATUS_FIFO_OFLOW:
            return self._overflowed()
        self._needs_fifo_reset = False
        raw = np.frombuffer(b''.join(chunks), dtype=np.uint8).reshape(frames, reg.FRAME_BYTES)
        if frames and np.any(np.all(raw == raw[:, :1], axis=1)):
            raise self._fifo_fault('a frame of one repeated byte (read from an empty FIFO)')
        self._check_rate(t_count_s, frames)
        counts = raw.view('>i2').astype(float)
        index = np.arange(self._next_index, self._next_index + frames)
        # The servo stamps the instant a sample entered the FIFO; the
        # filter's delay before that is taken off (registers.ChipProfile).
        t_s = self._clock.stamp_s(index) - self._stamp_delay_s
        if frames:
            self._clock.track(t_count_s, index[-1])
            self._newest = (int(index[-1]), float(t_s[-1]))
        self._next_index += frames
        self.counters.samples += frames
        s = self.settings
        temperature_c = self._profile.temperature_c(counts[:, 3])
        if frames:
            self._last_temperature_c = float(temperature_c[-1])
        return SampleBatch(index, t_s, counts[:, 4:7] * s.gyro_scale_rad_s,
                           counts[:, 0:3] * s.accel_scale_m_s2, self._take_lost(),
                           temperature_c)

    @property
    def _fifo_frames_max(self):
        return self._profile.fifo_bytes // reg.FRAME_BYTES

    def _check_rate(self, t_s, frames):
        """Fail if, over a window of a second or more, frames arrive far from the rate."""
        window_s = t_s - self._window_start_s
        period = self.settings.sample_period_s
        if window_s < max(1.0, 2 * self._fifo_frames_max * period):
            return
        received = self._next_index + frames - self._window_index
        expected = window_s / period
        self._window_start_s = t_s
        self._window_index = self._next_index + frames
        if abs(received - expected) > 0.1 * expected + self._fifo_frames_max:
            raise self._fifo_fault(f'{received} frames in {window_s:.2f} s, expected '
                                   f'{expected:.0f} (stuck FIFO?)')

    def poll(self):
        """Read the FIFO and handle errors; never raises :class:`Mpu6050Error`.

        A bus error while reading frames costs a FIFO reset on the next
        poll (one reading FIFO_COUNT costs nothing); after
        ``errors_before_reinit`` consecutive errors, or a stuck FIFO, the
        device is re-initialised, retried with :class:`Backoff` delays while
        it keeps failing.  A lost bus (see ``bus_factory``) is re-initialised
        at once, with a new bus.  Meanwhile polls return empty batches; see
        :meth:`diagnostics` for the state and the last error.

        Returns
        -------
        SampleBatch

        """
        if self._state in (DeviceState.RECOVERING, DeviceState.WAITING):
            if self.clock_s() < self._retry_at_s:
                return empty_batch()
            state = self._state
            try:
                if state is DeviceState.WAITING:
                    self.configure()
                    self.start_fifo()
                else:
                    self.reinitialise()
            except Mpu6050Error:
                self._state = state  # a failure after configure() must not look configured
                self._retry_at_s = self.clock_s() + self.backoff.next_delay_s()
                return empty_batch()
            self.backoff.reset()
        try:
            return self.read_fifo()
        except Mpu6050Error as err:
            # A lost bus never heals: no point in retrying the FIFO on it.
            if (err.errno is None or self.bus_lost
                    or self._consecutive_errors >= self.errors_before_reinit):
                self._state = DeviceState.RECOVERING
                self._retry_at_s = self.clock_s() + self.backoff.next_delay_s()
            return empty_batch()

    def diagnostics(self):
        """State, chip, counters, settings and the clock servo as a flat dict (for /diagnostics).

        ``chip`` is the part name ('' before the first :meth:`configure`),
        ``who_am_i`` what it read, ``stamp_delay_s`` the filter delay taken
        off the stamps, ``temperature_c`` the newest sample's (NaN before one).
        """
        info = {'state': self._state, 'last_error': self.last_error or '',
                'chip': str(self.chip or ''),
                'who_am_i': '' if self.who_am_i is None else f'0x{self.who_am_i:02X}',
                'address': f'0x{self.settings.address:02X}', 'bus': self.settings.bus,
                'sample_rate_hz': self.settings.sample_rate_hz,
                'gyro_range_dps': self.settings.gyro_range_dps,
                'accel_range_g': self.settings.accel_range_g,
                'dlpf_cfg': self.settings.dlpf_cfg,
                'stamp_delay_s': self._stamp_delay_s,
                'temperature_c': self._last_temperature_c,
                'sample_rate_est_hz': 1.0 / self._clock.period_est_s,
                'clock_offset_s': self._clock.offset_s}
        info.update(dataclasses.asdict(self.counters))
        return info

    def close(self):
        """Close the bus."""
        self.streaming = False
        self._state = DeviceState.CLOSED
        self.bus.close()
