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

"""Drivers of the AK8963, HMC5883L and QMC5883L on the host bus, the field in tesla, IMU axes.

Public API (no ROS in here)::

    imu = Mpu6050(bus, settings, aux_bypass=True)   # the parts behind the MPU's aux bus
    imu.start()                                      # bypass on: they answer on the host bus
    mag = magnetometer.find(lambda: imu.bus)          # AK8963, HMC5883L or QMC5883L, or None
    mag.start()
    for t_s, field_t in mag.poll(): ...               # every few ms, new samples only
    mag.diagnostics()

``bus_of`` returns the bus to use now (the MPU-6050 driver's, which it
re-opens when its adapter is lost).  Each part is read in the same way:
its data-ready flag is polled, a new sample is read once, an overflowed
sample is counted and dropped, a skipped one (the part's data overrun)
counted; the counts are scaled to tesla (the AK8963's with its fuse-ROM
sensitivity adjustment) and turned into the IMU's axes
(:meth:`~imu_dcm_fusion.device.mag_registers.MagnetometerProfile.to_imu`).
A sample is stamped midway between the poll that found it and the one
before, on ``clock_s``'s time base, strictly increasing.  Bus errors are
absorbed as in :meth:`imu_dcm_fusion.device.mpu6050.Mpu6050.poll`: after
a few, or a part that stopped producing data (it lost power, say), it is
configured again with back-off.  Register maps and sources:
:mod:`imu_dcm_fusion.device.mag_registers`; why bypass: docs/driver.md.
"""

import dataclasses
import time

import numpy as np

from imu_dcm_fusion.device import mag_registers as mreg
from imu_dcm_fusion.device.device_state import DeviceState
from imu_dcm_fusion.device.i2c_faults import Backoff

START_ATTEMPTS = 3
# No new sample for this many periods (and at least STALL_MIN_S): the part
# is configured again (it was reset or lost power while the bus stayed up).
STALL_PERIODS = 20
STALL_MIN_S = 0.5
# A sample that was refused is still news: the part is alive.
_REFUSED = object()


class MagnetometerError(Exception):
    """An I2C transfer failed, or the part is not the one expected.

    Attributes
    ----------
    errno : int or None
        Of the failed transfer; None for a wrong ID or configuration.

    """

    def __init__(self, message, errno=None):
        """Store the message and errno."""
        super().__init__(message)
        self.errno = errno


@dataclasses.dataclass
class MagnetometerCounters:
    """Diagnostic counters, monotonic over the driver's life.

    Attributes
    ----------
    samples : int
        Field samples returned.
    i2c_errors : int
        Failed transfers.
    overflows : int
        Samples refused because the part flagged them overflowed (a
        magnet too close, or a field beyond the range).
    overruns : int
        Times the part said it had overwritten a sample nobody read.
    reconfigurations : int
        Successful configurations after the first.
    stalls : int
        Times the part stopped producing samples without a bus error.

    """

    samples: int = 0
    i2c_errors: int = 0
    overflows: int = 0
    overruns: int = 0
    reconfigurations: int = 0
    stalls: int = 0


class Magnetometer:
    """One magnetometer part on the host bus; subclasses say how to set it up and read it.

    A subclass has the part's ``profile``, its ID (``_ID``, read by
    ``_id_of(bus)`` from ``_ID_REGISTER``), ``_setup()`` (reset and
    configure, raising :class:`MagnetometerError`) and ``_read_new()`` (the
    new sample in the part's axes in tesla, None if there is none,
    ``_REFUSED`` if the part flagged it).

    Parameters
    ----------
    bus_of : callable
        Returns the bus to use now (smbus2 methods).
    clock_s, sleep_s : callable
        Monotonic clock (the stamps' time base) and sleep, seconds.
    errors_before_reinit : int
        Consecutive failed transfers after which the part is configured again.
    backoff : Backoff or None
        Delays between configuration attempts while it fails.

    """

    profile = None

    def __init__(self, bus_of, clock_s=time.monotonic, sleep_s=time.sleep,
                 errors_before_reinit=3, backoff=None):
        """Bind to the bus; nothing is sent until :meth:`start`."""
        self._bus_of = bus_of
        self.clock_s = clock_s
        self.sleep_s = sleep_s
        self.errors_before_reinit = errors_before_reinit
        self.backoff = backoff if backoff is not None else Backoff()
        self.counters = MagnetometerCounters()
        self.last_error = ''
        self._state = DeviceState.IDLE
        self._consecutive_errors = 0
        self._retry_at_s = 0.0
        self._configured_once = False
        self._previous_poll_s = None
        self._last_news_s = 0.0
        self._last_stamp_s = -np.inf

    # -- bus access --------------------------------------------------------------------

    def _fail(self, action, register, exc):
        self.counters.i2c_errors += 1
        self._consecutive_errors += 1
        err = MagnetometerError(
            f'I2C {action} register 0x{register:02X} of the {self.profile.part} at '
            f'0x{self.profile.address:02X} failed: [Errno {exc.errno}] {exc.strerror or exc}',
            errno=exc.errno)
        self.last_error = str(err)
        return err

    def _read(self, register, length):
        try:
            data = self._bus_of().read_i2c_block_data(self.profile.address, register, length)
        except OSError as exc:
            raise self._fail('read of', register, exc) from exc
        self._consecutive_errors = 0
        return bytes(data)

    def _read_byte(self, register):
        try:
            value = self._bus_of().read_byte_data(self.profile.address, register)
        except OSError as exc:
            raise self._fail('read of', register, exc) from exc
        self._consecutive_errors = 0
        return value

    def _write(self, register, value):
        try:
            self._bus_of().write_byte_data(self.profile.address, register, value)
        except OSError as exc:
            raise self._fail('write of', register, exc) from exc
        self._consecutive_errors = 0

    def _expect(self, what, found, wanted):
        if found != wanted:
            err = MagnetometerError(f'{self.profile.part} at 0x{self.profile.address:02X}: '
                                    f'{what} reads {found!r}, expected {wanted!r}')
            self.last_error = str(err)
            raise err

    # -- the part's own steps ------------------------------------------------------------

    @classmethod
    def answers(cls, bus):
        """Tell whether this part answers on ``bus`` with its ID (nothing is written)."""
        try:
            return cls._id_of(bus) == cls._ID
        except OSError:
            return False

    # -- lifecycle -----------------------------------------------------------------------

    def configure(self):
        """Check the part's ID, then reset and configure it."""
        found = self._id_of_checked()
        self._expect('its ID', found, self._ID)
        self._setup()
        if self._configured_once:
            self.counters.reconfigurations += 1
        self._configured_once = True
        self._state = DeviceState.STREAMING
        self._previous_poll_s = self._last_news_s = self.clock_s()

    def _id_of_checked(self):
        try:
            return self._id_of(self._bus_of())
        except OSError as exc:
            raise self._fail('read of', self._ID_REGISTER, exc) from exc

    def start(self, attempts=START_ATTEMPTS, first_wait_s=0.1):
        """Configure, retrying transfer errors; raises the last :class:`MagnetometerError`."""
        for attempt in range(attempts):
            try:
                self.configure()
                return
            except MagnetometerError as err:
                if err.errno is None or attempt + 1 == attempts:
                    raise
                self.sleep_s(first_wait_s * 2 ** attempt)

    def poll(self):
        """Return the new samples as ``[(t_s, field_t)]``; never raises :class:`MagnetometerError`.

        ``field_t`` is a 3-tuple in tesla, in the IMU's axes.  At most one
        sample a poll: the parts hold one sample each.
        """
        if self._state is DeviceState.RECOVERING:
            if self.clock_s() < self._retry_at_s:
                return []
            try:
                self.configure()
            except MagnetometerError:
                self._retry_at_s = self.clock_s() + self.backoff.next_delay_s()
                return []
            self.backoff.reset()
        try:
            chip_t = self._read_new()
        except MagnetometerError as err:
            if err.errno is None or self._consecutive_errors >= self.errors_before_reinit:
                self._recover()
            return []
        now_s = self.clock_s()
        previous_s, self._previous_poll_s = self._previous_poll_s, now_s
        if chip_t is None:
            if now_s - self._last_news_s > max(STALL_MIN_S, STALL_PERIODS / self.profile.rate_hz):
                self.counters.stalls += 1
                self.last_error = (f'{self.profile.part}: no sample for '
                                   f'{now_s - self._last_news_s:.2f} s')
                self._recover(at_once=True)
            return []
        self._last_news_s = now_s
        if chip_t is _REFUSED:
            return []
        # The sample became ready between the previous poll and this one.
        t_s = max(0.5 * (previous_s + now_s), now_s - 1.0 / self.profile.rate_hz)
        t_s = max(t_s, self._last_stamp_s + 1e-6)
        self._last_stamp_s = t_s
        self.counters.samples += 1
        return [(t_s, self.profile.to_imu(chip_t))]

    def _recover(self, at_once=False):
        self._state = DeviceState.RECOVERING
        self._retry_at_s = self.clock_s() + (0.0 if at_once else self.backoff.next_delay_s())

    @property
    def state(self):
        """Return the driver's :class:`~imu_dcm_fusion.device.device_state.DeviceState`."""
        return self._state

    def diagnostics(self):
        """Return the part, its state, counters and the last error as a flat dict."""
        info = {'magnetometer': self.profile.part, 'magnetometer state': self._state,
                'magnetometer last error': self.last_error}
        info.update({f'magnetometer {name}': value
                     for name, value in dataclasses.asdict(self.counters).items()})
        return info


class Ak8963(Magnetometer):
    """The AK8963 inside an MPU-9250 or MPU-9255: 16 bit, continuous mode 2 (100 Hz).

    Its fuse ROM holds one sensitivity adjustment per axis (ASA), read at
    each configuration: ``H_adj = H * ((ASA - 128) / 256 + 1)`` (datasheet
    section 8.3.11).  The resolution comes from ST2's BITM with each sample.
    """

    profile = mreg.PROFILES['ak8963']
    _ID = mreg.AK8963_WIA_VALUE
    _ID_REGISTER = mreg.AK8963_WIA
    adjustment = (1.0, 1.0, 1.0)

    @staticmethod
    def _id_of(bus):
        return bus.read_byte_data(mreg.AK8963_ADDRESS, mreg.AK8963_WIA)

    def _set_mode(self, mode):
        # Datasheet section 7.4: through power-down, with 100 us between modes.
        self._write(mreg.AK8963_CNTL1, mreg.AK8963_MODE_POWER_DOWN)
        self.sleep_s(mreg.AK8963_MODE_WAIT_S)
        self._write(mreg.AK8963_CNTL1, mode)
        self.sleep_s(mreg.AK8963_MODE_WAIT_S)

    def _setup(self):
        self._write(mreg.AK8963_CNTL2, mreg.AK8963_CNTL2_SRST)
        self.sleep_s(mreg.AK8963_MODE_WAIT_S)
        self._set_mode(mreg.AK8963_MODE_FUSE_ROM)
        asa = self._read(mreg.AK8963_ASAX, 3)
        self.adjustment = tuple(mreg.ak8963_adjustment(value) for value in asa)
        mode = mreg.AK8963_CNTL1_BIT_16 | mreg.AK8963_MODE_CONTINUOUS_2
        self._set_mode(mode)
        self._expect('CNTL1 read back', self._read_byte(mreg.AK8963_CNTL1), mode)

    def _read_new(self):
        st1 = self._read_byte(mreg.AK8963_ST1)
        if not st1 & mreg.AK8963_ST1_DRDY:
            return None
        if st1 & mreg.AK8963_ST1_DOR:
            self.counters.overruns += 1
        # HXL..HZH and ST2 in one burst: reading ST2 ends the read (section 8.3.5).
        data = self._read(mreg.AK8963_HXL, 7)
        st2 = data[6]
        if st2 & mreg.AK8963_ST2_HOFL:
            self.counters.overflows += 1
            return _REFUSED
        lsb_t = mreg.AK8963_LSB_T[bool(st2 & mreg.AK8963_ST2_BITM)]
        counts = np.frombuffer(data[:6], dtype='<i2')
        return tuple(float(c) * lsb_t * a for c, a in zip(counts, self.adjustment))


class Hmc5883l(Magnetometer):
    """The HMC5883L: gain 1090 LSB/G, 8 samples averaged, one measurement at a time.

    In continuous mode its RDY bit stays set whether or not a sample was
    read (datasheet, status register), so a poll could not tell a new
    sample from the last one; in single-measurement mode RDY stays set
    until the data are read, and each read is followed by the next
    measurement's trigger: every sample is read once, about 6 ms after its
    trigger, up to some 90 Hz at a 5 ms poll.
    """

    profile = mreg.PROFILES['hmc5883l']
    _ID = mreg.HMC5883L_ID_VALUE
    _ID_REGISTER = mreg.HMC5883L_ID
    _GAIN = 1

    @staticmethod
    def _id_of(bus):
        return bytes(bus.read_i2c_block_data(mreg.HMC5883L_ADDRESS, mreg.HMC5883L_ID, 3))

    def _setup(self):
        cra = mreg.HMC5883L_CRA_AVERAGE_8 | mreg.HMC5883L_CRA_RATE_75_HZ
        crb = self._GAIN << mreg.HMC5883L_GAIN_SHIFT
        self._write(mreg.HMC5883L_CRA, cra)
        self._write(mreg.HMC5883L_CRB, crb)
        self._expect('CRA, CRB read back', tuple(self._read(mreg.HMC5883L_CRA, 2)), (cra, crb))
        self._write(mreg.HMC5883L_MODE, mreg.HMC5883L_MODE_SINGLE)

    def _read_new(self):
        if not self._read_byte(mreg.HMC5883L_STATUS) & mreg.HMC5883L_STATUS_RDY:
            return None
        # All six data registers in one burst: a partial read locks them.
        data = self._read(mreg.HMC5883L_DATA, 6)
        self._write(mreg.HMC5883L_MODE, mreg.HMC5883L_MODE_SINGLE)
        x, z, y = (int(c) for c in np.frombuffer(data, dtype='>i2'))
        if mreg.HMC5883L_OVERFLOW in (x, y, z):
            self.counters.overflows += 1
            return _REFUSED
        lsb_t = self.profile.lsb_t
        return (x * lsb_t, y * lsb_t, z * lsb_t)


class Qmc5883l(Magnetometer):
    """The QMC5883L: 8 G range, 100 Hz, oversampling 512, continuous mode."""

    profile = mreg.PROFILES['qmc5883l']
    _ID = mreg.QMC5883L_CHIP_ID_VALUE
    _ID_REGISTER = mreg.QMC5883L_CHIP_ID
    CONTROL1 = (mreg.QMC5883L_RANGE_GAUSS.index(8) << mreg.QMC5883L_RANGE_SHIFT
                | mreg.QMC5883L_RATE_100_HZ << mreg.QMC5883L_RATE_SHIFT
                | mreg.QMC5883L_MODE_CONTINUOUS)  # OSR bits 00: 512

    @staticmethod
    def _id_of(bus):
        return bus.read_byte_data(mreg.QMC5883L_ADDRESS, mreg.QMC5883L_CHIP_ID)

    def _setup(self):
        self._write(mreg.QMC5883L_CONTROL2, mreg.QMC5883L_CONTROL2_SOFT_RST)
        self.sleep_s(mreg.AK8963_MODE_WAIT_S)
        self._write(mreg.QMC5883L_SET_RESET, mreg.QMC5883L_SET_RESET_VALUE)
        self._write(mreg.QMC5883L_CONTROL1, self.CONTROL1)
        self._expect('control 1 read back', self._read_byte(mreg.QMC5883L_CONTROL1),
                     self.CONTROL1)

    def _read_new(self):
        status = self._read_byte(mreg.QMC5883L_STATUS)
        if not status & mreg.QMC5883L_STATUS_DRDY:
            return None
        if status & mreg.QMC5883L_STATUS_DOR:
            self.counters.overruns += 1
        data = self._read(mreg.QMC5883L_DATA, 6)  # clears DRDY, OVL and DOR
        if status & mreg.QMC5883L_STATUS_OVL:
            self.counters.overflows += 1
            return _REFUSED
        lsb_t = self.profile.lsb_t
        return tuple(float(c) * lsb_t for c in np.frombuffer(data, dtype='<i2'))


DRIVERS = {cls.profile.name: cls for cls in (Ak8963, Hmc5883l, Qmc5883l)}
MAGNETOMETERS = ('auto', 'none') + tuple(DRIVERS)


def find(bus_of, names=tuple(DRIVERS), **kwargs):
    """Return the driver of the first part of ``names`` that answers with its ID, or None.

    Only IDs are read, at each part's address: nothing is written to a
    device that is not the part.  ``kwargs`` go to the driver.
    """
    bus = bus_of()
    for name in names:
        cls = DRIVERS[name]
        if cls.answers(bus):
            return cls(bus_of, **kwargs)
    return None
