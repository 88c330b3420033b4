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

"""Loss-free MPU-6050 driver over any smbus2-like bus, raw counts to SI units.

Public API (stable; no ROS in here)::

    settings = Mpu6050Settings(bus=1, address=0x68, gyro_range_dps=250,
                               accel_range_g=2, dlpf_cfg=3, sample_rate_hz=200.0)
    imu = Mpu6050.open(settings)  # smbus2.SMBus(settings.bus), re-opened if it is lost
    imu.start()                # configure() and start_fifo(), retrying transfer errors
    #   or imu.start_later():  poll() starts it once the chip answers (hot-plug)
    #   configure():           WHO_AM_I check, reset, wake (PLL), DLPF, divider, ranges
    #   start_fifo():          accel + gyro into the FIFO, time base anchored on clock_s()
    batch = imu.poll()         # every few ms: all new samples, errors handled (see below)
    for t_s, gyro_rad_s, accel_m_s2 in batch: ...
    imu.diagnostics()          # dict: state, counters, last error, settings, clock
    imu.close()

``read_fifo()`` is ``poll()`` without the recovery policy: it raises
:class:`Mpu6050Error`.  ``read_sample()`` reads one 14-byte burst (accel,
temperature, gyro) without the FIFO.  ``reinitialise()`` redoes
``configure()`` and, when streaming, ``start_fifo()``; :class:`Backoff`
gives the delay before the next attempt.

The bus is anything with the smbus2 ``SMBus`` methods ``read_byte_data``,
``write_byte_data``, ``read_i2c_block_data`` and ``close``: a real
``smbus2.SMBus(bus)`` or :class:`imu_dcm_fusion.emulator.Mpu6050Emulator`.
``Mpu6050(bus, settings)`` keeps that one bus for good;
``Mpu6050(bus, settings, bus_factory=...)`` (what :meth:`Mpu6050.open`
builds) can replace it with a new one when its adapter vanishes.

Decisions
---------
* Register addresses and bit fields are those of InvenSense RM-MPU-6000A
  rev. 4.2.  Only WHO_AM_I 0x68 (MPU-6000/MPU-6050) is accepted.  The
  MPU-6500 family (0x70 MPU-6500, 0x71 MPU-9250, 0x73 MPU-9255) shares the
  register addresses but not the temperature scale, the FIFO size or the
  accelerometer DLPF register, so it is refused with a message naming it.
* ``sample_rate_hz`` must be given exactly by a divider:
  ``rate = gyro output rate / (1 + SMPLRT_DIV)``, gyro output rate 8 kHz
  for DLPF_CFG 0 and 1 kHz otherwise.  A silently rounded rate would make
  every time stamp wrong; the error names the nearest valid rates
  (:func:`valid_sample_rates_hz`).  Rates above 1 kHz are refused: the
  accelerometer updates at 1 kHz and the I2C bus cannot drain more.
* FIFO frames are 12 bytes (accel x, y, z, gyro x, y, z; no temperature),
  read in bursts of at most two frames (24 bytes) with
  ``read_i2c_block_data``, which every SMBus adapter and the emulator
  support; smbus2 limits that call to 32 bytes.
* Time stamps come from the sample count, not from when Python ran, on a
  period that follows the host clock.  The chip's sample clock is its own
  oscillator, off by up to about +-1 % and drifting with temperature: with
  the nominal period the stamps would drift from ``clock_s()`` by up to
  36 s an hour.  So each new sample is stamped one *step* after the
  previous one, and the step is steered by a clock servo:

  - Anchor.  When the FIFO is (re)started at ``t_a`` the next sample is
    stamped ``t_a + step / 2`` (its true instant lies in
    ``(t_a, t_a + period]``).  Re-anchoring (start, overflow, reconnect)
    is the only time a stamp may jump.
  - Measurement.  ``clock_s()`` read just after FIFO_COUNT is never
    earlier than the newest sample counted; read latency and stalls only
    delay it.  So ``offset = t_count - stamp(newest)`` lies above the true
    phase error, and its minimum over a window of ``CLOCK_WINDOW_S``
    (the lower envelope) measures the phase error, plus the smallest
    sample-to-poll delay of the window (a small fraction of a period
    when polls are not locked to the samples).
  - Servo.  Once per window a proportional-integral loop (as in NTP or
    PTP servos) updates the period estimate from the phase error and
    slews the phase out through the step: ``step = period_est + Kp *
    phase / n`` with ``n`` the samples of a window.  The gains place both
    poles of the loop at ``1 - CLOCK_WINDOW_S / CLOCK_TIME_CONSTANT_S``
    (critically damped; no ringing).  The period estimate is kept within
    +-3 % of nominal and the slew within +-1 %, so stamps always increase.
    The step changes only once per window: by at most 0.2 % of a period
    while pulling in a 1 % error, by about 10^-5 of one once locked.
  - Convergence.  A chip 1 % off (1 kHz, polls 1-12 ms apart, emulated)
    gives a stamp error peaking near 40 ms some 10 s after the start,
    below 1 ms after about 70 s, and about 15 us once locked.  A rate
    drifting (with temperature) by ``r`` (relative) per second is
    followed with a lag of ``r * CLOCK_TIME_CONSTANT_S ** 2`` (the
    integrator's steady state; 1e-4 a minute: 0.2 ms; on the emulator a
    ramp of 0.4 % in ten minutes lags by 0.68 ms, as derived).  The
    period estimate survives re-anchoring (it is the same oscillator).

  ``diagnostics()`` reports ``sample_rate_est_hz`` (``1 / period_est``)
  and ``clock_offset_s`` (the last window's lower-envelope ``offset``:
  host time minus stamp).
* Overflow (INT_STATUS FIFO_OFLOW_INT, or a count above 85 frames) leaves
  the FIFO misaligned, so it is reset, never read; so is the FIFO after
  an I2C error in the middle of a read.  The samples lost are estimated
  from the elapsed time, counted, and skipped in the sample index.
* A stuck FIFO (more frames than the elapsed time allows, frames of one
  repeated byte, the signature of reading an empty FIFO, or a long-run
  frame rate far from the sample rate) is a fault that needs a device
  reset.
* Two kinds of bus error.  EREMOTEIO (no ACK), EIO and ENXIO come from
  the chip on a working bus (absent, flaky): retried on the same bus.
  ENODEV, EBADF and ESHUTDOWN (what some USB-I2C drivers return once
  their device is gone) mean the descriptor is dead (a USB-I2C adapter
  unplugged); nothing on it can work again, so with a ``bus_factory`` the
  bus is closed at once (close errors ignored) and the next
  re-initialisation opens a new one (ENOENT there: ``/dev/i2c-N`` is not
  back yet, tried again after the back-off).  Without a factory they are
  retried like the others.
"""

import dataclasses
import errno as errno_codes
import functools
import math
import time

import numpy as np

STANDARD_GRAVITY_M_S2 = 9.80665

# Register map, RM-MPU-6000A rev. 4.2, section 3.
SMPLRT_DIV = 0x19
CONFIG = 0x1A
GYRO_CONFIG = 0x1B
ACCEL_CONFIG = 0x1C
FIFO_EN = 0x23
INT_STATUS = 0x3A
ACCEL_XOUT_H = 0x3B
GYRO_XOUT_H = 0x43
USER_CTRL = 0x6A
PWR_MGMT_1 = 0x6B
FIFO_COUNTH = 0x72
FIFO_R_W = 0x74
WHO_AM_I = 0x75

REGISTER_NAMES = {
    SMPLRT_DIV: 'SMPLRT_DIV', CONFIG: 'CONFIG', GYRO_CONFIG: 'GYRO_CONFIG',
    ACCEL_CONFIG: 'ACCEL_CONFIG', FIFO_EN: 'FIFO_EN', INT_STATUS: 'INT_STATUS',
    ACCEL_XOUT_H: 'ACCEL_XOUT_H', USER_CTRL: 'USER_CTRL', PWR_MGMT_1: 'PWR_MGMT_1',
    FIFO_COUNTH: 'FIFO_COUNTH', FIFO_R_W: 'FIFO_R_W', WHO_AM_I: 'WHO_AM_I',
}

# Bit fields.
PWR_MGMT_1_DEVICE_RESET = 0x80
PWR_MGMT_1_SLEEP = 0x40
PWR_MGMT_1_CLKSEL_PLL_GYRO_X = 0x01
USER_CTRL_FIFO_EN = 0x40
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

WHO_AM_I_MPU6050 = 0x68
OTHER_PARTS = {0x70: 'MPU-6500', 0x71: 'MPU-9250', 0x73: 'MPU-9255'}

GYRO_RANGES_DPS = (250, 500, 1000, 2000)
GYRO_LSB_PER_DPS = {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4}
ACCEL_RANGES_G = (2, 4, 8, 16)
ACCEL_LSB_PER_G = {2: 16384.0, 4: 8192.0, 8: 4096.0, 16: 2048.0}
TEMP_LSB_PER_C = 340.0
TEMP_OFFSET_C = 36.53
ADDRESSES = (0x68, 0x69)

FIFO_SIZE_BYTES = 1024
FRAME_BYTES = 12
FIFO_FRAMES_MAX = FIFO_SIZE_BYTES // FRAME_BYTES
FRAMES_PER_READ = 32 // FRAME_BYTES
BURST_BYTES = 14
MAX_SAMPLE_RATE_HZ = 1000.0

# A dead descriptor (the adapter went away) and a missing device node on
# re-opening: only a new bus can work.  See "Two kinds of bus error" above.
BUS_LOST_ERRNOS = frozenset((errno_codes.ENODEV, errno_codes.EBADF, errno_codes.ENOENT,
                             errno_codes.ESHUTDOWN))

# Start-up: a device that fails is tried this often, the waits doubling
# from START_RETRY_S: a transfer error on a long cable is not a missing chip.
START_ATTEMPTS = 3
START_RETRY_S = 0.1

# Clock servo (see "Time stamps" above).  Windows of a second hold enough
# polls for their lower envelope to find the phase; ten windows for the
# time constant keep a window's envelope noise out of the step.
CLOCK_WINDOW_S = 1.0
CLOCK_TIME_CONSTANT_S = 10.0
CLOCK_MAX_RATE_ERROR = 0.03
CLOCK_MAX_SLEW = 0.01

# RM-MPU-6000A: wait 100 ms after DEVICE_RESET; PS-MPU-6000A: gyro
# start-up time 30 ms.
RESET_WAIT_S = 0.1
STARTUP_WAIT_S = 0.05


def gyro_output_rate_hz(dlpf_cfg):
    """Gyro output rate the sample-rate divider divides (Register 25)."""
    return 8000.0 if dlpf_cfg in (0, 7) else 1000.0


def valid_sample_rates_hz(dlpf_cfg):
    """All sample rates up to 1 kHz a divider gives with this DLPF_CFG, fastest first."""
    base = gyro_output_rate_hz(dlpf_cfg)
    rates = [base / (1 + div) for div in range(256)]
    return [r for r in rates if r <= MAX_SAMPLE_RATE_HZ]


def _is_int(value):
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


@dataclasses.dataclass(frozen=True)
class Mpu6050Settings:
    """Validated MPU-6050 configuration.

    Attributes
    ----------
    bus : int
        I2C bus number (``/dev/i2c-<bus>``); the Raspberry Pi header is 1.
    address : int
        0x68 with AD0 low, 0x69 with AD0 high.
    gyro_range_dps : int
        Full scale +-250, 500, 1000 or 2000 deg/s (the paper: 250).
    accel_range_g : int
        Full scale +-2, 4, 8 or 16 g (the paper: 2).
    dlpf_cfg : int
        Digital low-pass filter DLPF_CFG 0-6 (3: 44 Hz accel, 42 Hz gyro).
    sample_rate_hz : float
        Output data rate; must be one of :func:`valid_sample_rates_hz`.

    Raises
    ------
    ValueError
        Naming the bad field.

    """

    bus: int = 1
    address: int = 0x68
    gyro_range_dps: int = 250
    accel_range_g: int = 2
    dlpf_cfg: int = 3
    sample_rate_hz: float = 200.0

    def __post_init__(self):
        """Check every field."""
        if not _is_int(self.bus) or self.bus < 0:
            raise ValueError(f'bus must be a non-negative int, got {self.bus!r}')
        if not _is_int(self.address) or self.address not in ADDRESSES:
            raise ValueError(f'address must be 0x68 (AD0 low) or 0x69 (AD0 high), '
                             f'got {self.address!r}')
        if not _is_int(self.gyro_range_dps) or self.gyro_range_dps not in GYRO_RANGES_DPS:
            raise ValueError(f'gyro_range_dps must be one of {GYRO_RANGES_DPS}, '
                             f'got {self.gyro_range_dps!r}')
        if not _is_int(self.accel_range_g) or self.accel_range_g not in ACCEL_RANGES_G:
            raise ValueError(f'accel_range_g must be one of {ACCEL_RANGES_G}, '
                             f'got {self.accel_range_g!r}')
        if not _is_int(self.dlpf_cfg) or not 0 <= self.dlpf_cfg <= 6:
            raise ValueError(f'dlpf_cfg must be an int 0-6, got {self.dlpf_cfg!r}')
        rate = self.sample_rate_hz
        if (isinstance(rate, bool) or not isinstance(rate, (int, float, np.number))
                or not math.isfinite(rate) or rate <= 0):
            raise ValueError(f'sample_rate_hz must be a positive number, got {rate!r}')
        if rate > MAX_SAMPLE_RATE_HZ:
            raise ValueError(f'sample_rate_hz must be at most {MAX_SAMPLE_RATE_HZ:g} '
                             f'(the accelerometer output rate), got {rate!r}')
        base = gyro_output_rate_hz(self.dlpf_cfg)
        div = round(base / rate) - 1
        if not 0 <= div <= 255 or not math.isclose(base / (1 + div), rate, rel_tol=1e-9):
            near = sorted(valid_sample_rates_hz(self.dlpf_cfg), key=lambda r: abs(r - rate))
            raise ValueError(
                f'sample_rate_hz {rate!r} is not {base:g} Hz / (1 + SMPLRT_DIV) for '
                f'dlpf_cfg {self.dlpf_cfg}; nearest: '
                + ', '.join(f'{r:.6g}' for r in near[:3]))

    @property
    def smplrt_div(self):
        """SMPLRT_DIV register value."""
        return round(gyro_output_rate_hz(self.dlpf_cfg) / self.sample_rate_hz) - 1

    @property
    def sample_period_s(self):
        """Exact sample period from the divider."""
        return (1 + self.smplrt_div) / gyro_output_rate_hz(self.dlpf_cfg)

    @property
    def gyro_scale_rad_s(self):
        """Rad/s per count at the configured range."""
        return math.radians(1.0) / GYRO_LSB_PER_DPS[self.gyro_range_dps]

    @property
    def accel_scale_m_s2(self):
        """M/s^2 per count at the configured range."""
        return STANDARD_GRAVITY_M_S2 / ACCEL_LSB_PER_G[self.accel_range_g]

    def register_values(self):
        """Return the configuration registers and their values, in write order."""
        return {
            SMPLRT_DIV: self.smplrt_div,
            CONFIG: self.dlpf_cfg,
            GYRO_CONFIG: GYRO_RANGES_DPS.index(self.gyro_range_dps) << FS_SEL_SHIFT,
            ACCEL_CONFIG: ACCEL_RANGES_G.index(self.accel_range_g) << FS_SEL_SHIFT,
        }


class Mpu6050Error(Exception):
    """An I2C transfer, the device identity or the FIFO failed.

    Attributes
    ----------
    register : int or None
        Register of the failed transfer.
    errno : int or None
        ``errno`` of the underlying ``OSError`` (chip: 121 remote I/O, 5
        EIO, 6 ENXIO; bus lost: 19 ENODEV, 9 EBADF, 2 ENOENT, 108
        ESHUTDOWN), None for faults seen in the data.

    """

    def __init__(self, message, register=None, errno=None):
        """Store the message, register and errno."""
        super().__init__(message)
        self.register = register
        self.errno = errno


class DeviceIdError(Mpu6050Error):
    """WHO_AM_I did not read 0x68; ``found`` holds what it read."""

    def __init__(self, message, found):
        """Store the message and the WHO_AM_I value found."""
        super().__init__(message, register=WHO_AM_I)
        self.found = found


@dataclasses.dataclass
class Mpu6050Counters:
    """Diagnostic counters, monotonic over the driver's life.

    Attributes
    ----------
    samples : int
        Samples returned.
    i2c_errors : int
        Failed bus transfers.
    reconnects : int
        Successful :meth:`Mpu6050.reinitialise` calls.
    bus_reopens : int
        Buses opened from the ``bus_factory`` after the adapter vanished.
    overflows : int
        FIFO overflows detected.
    fifo_resets : int
        FIFO resets to recover alignment (overflows, errors mid-read).
    fifo_faults : int
        Stuck or implausible FIFO detected.
    lost_samples : int
        Samples estimated lost (from elapsed time).

    """

    samples: int = 0
    i2c_errors: int = 0
    reconnects: int = 0
    bus_reopens: int = 0
    overflows: int = 0
    fifo_resets: int = 0
    fifo_faults: int = 0
    lost_samples: int = 0


@dataclasses.dataclass(frozen=True)
class Sample:
    """One burst read: time, SI readings and die temperature."""

    time_s: float
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    temperature_c: float


@dataclasses.dataclass(frozen=True)
class SampleBatch:
    """Samples from one FIFO read, oldest first.

    Attributes
    ----------
    index : numpy.ndarray, shape (N,)
        Running sample index since :meth:`Mpu6050.start_fifo`; gaps are
        lost samples.
    time_s : numpy.ndarray, shape (N,)
        Sample times on the ``clock_s`` time base.
    gyro_rad_s, accel_m_s2 : numpy.ndarray, shape (N, 3)
    lost : int
        Samples estimated lost just before this batch.

    Iterating yields ``(time_s, gyro_rad_s, accel_m_s2)`` per sample.
    """

    index: np.ndarray
    time_s: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    lost: int = 0

    def __len__(self):
        """Return the number of samples."""
        return len(self.index)

    def __iter__(self):
        """Yield ``(time_s, gyro_rad_s, accel_m_s2)`` per sample."""
        return zip(self.time_s.tolist(), self.gyro_rad_s, self.accel_m_s2)


def _describe(exc):
    """Return ``[Errno N] text`` of an ``OSError``."""
    return f'[Errno {exc.errno}] {exc.strerror or errno_codes.errorcode.get(exc.errno, "")}'


def _empty_batch(lost=0):
    return SampleBatch(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 3)),
                       np.zeros((0, 3)), lost)


class Backoff:
    """Exponential retry delays: ``initial_s``, times ``factor`` each retry, up to ``max_s``.

    No jitter: there is one device per bus, so no herd of clients to spread.
    """

    def __init__(self, initial_s=0.05, factor=2.0, max_s=5.0):
        """Check and store the delays."""
        if not 0 < initial_s <= max_s or factor < 1:
            raise ValueError('need 0 < initial_s <= max_s and factor >= 1')
        self.initial_s = initial_s
        self.factor = factor
        self.max_s = max_s
        self._next_s = initial_s

    def next_delay_s(self):
        """Return the delay before the next retry and lengthen the one after."""
        delay = self._next_s
        self._next_s = min(self._next_s * self.factor, self.max_s)
        return delay

    def reset(self):
        """Start again from ``initial_s`` (call after a success)."""
        self._next_s = self.initial_s


class _LostBus:
    """Stands in for a bus closed after its adapter vanished, until a new one is opened.

    Every transfer fails with EBADF, as on a closed descriptor, so that a
    direct :meth:`Mpu6050.read_fifo` reports it the ordinary way.
    """

    def _closed(self, *args, **kwargs):
        raise OSError(errno_codes.EBADF, 'bus closed after its adapter vanished; '
                      'the next re-initialisation opens a new one')

    read_byte_data = read_i2c_block_data = write_byte_data = _closed

    def close(self):
        """Do nothing: the lost bus is closed already."""


_LOST_BUS = _LostBus()


class Mpu6050:
    """MPU-6050 over an smbus2-like bus; see the module docstring for the API.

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

    """

    def __init__(self, bus, settings=None, clock_s=time.monotonic, sleep_s=time.sleep,
                 errors_before_reinit=3, backoff=None, bus_factory=None):
        """Wrap the bus; nothing is sent until :meth:`configure`."""
        self.bus = bus
        self.bus_factory = bus_factory
        self.settings = settings if settings is not None else Mpu6050Settings()
        self.clock_s = clock_s
        self.sleep_s = sleep_s
        self.errors_before_reinit = errors_before_reinit
        self.backoff = backoff if backoff is not None else Backoff()
        self.counters = Mpu6050Counters()
        self.last_error = None
        self.streaming = False
        self._state = 'idle'
        self._retry_at_s = None
        self._consecutive_errors = 0
        self._needs_fifo_reset = False
        self._next_index = 0
        self._pending_lost = 0
        self._last_count_s = 0.0
        # Clock servo: stamp(i) = _ref_stamp_s + (i - _ref_index) * _step_s.
        self._period_est_s = self.settings.sample_period_s
        self._step_s = self._period_est_s
        self._ref_index = -1
        self._ref_stamp_s = 0.0
        self._servo_start_s = 0.0
        self._servo_index = 0
        self._envelope_s = math.inf
        self._clock_offset_s = 0.0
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
            bus = _LOST_BUS
        return cls(bus, settings, bus_factory=factory, **kwargs)

    # -- bus access: every OSError becomes an Mpu6050Error ---------------------------

    @property
    def bus_lost(self):
        """Whether the bus was closed after its adapter vanished and awaits re-opening."""
        return self.bus is _LOST_BUS

    def _fail(self, action, register, exc):
        self.counters.i2c_errors += 1
        self._consecutive_errors += 1
        name = REGISTER_NAMES.get(register, f'0x{register:02X}')
        err = Mpu6050Error(
            f'I2C {action} {name} (0x{register:02X}) of the MPU-6050 at '
            f'0x{self.settings.address:02X} on bus {self.settings.bus} failed: '
            f'{_describe(exc)}', register=register, errno=exc.errno)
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
        self.bus = _LOST_BUS

    def _reopen_bus(self):
        try:
            self.bus = self.bus_factory()
        except OSError as exc:
            err = Mpu6050Error(f're-opening I2C bus {self.settings.bus} failed: '
                               f'{_describe(exc)}', errno=exc.errno)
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

    def check_who_am_i(self):
        """Read WHO_AM_I; raise :class:`DeviceIdError` unless it is an MPU-6050."""
        found = self._read_byte(WHO_AM_I)
        if found == WHO_AM_I_MPU6050:
            return found
        where = f'at 0x{self.settings.address:02X} on bus {self.settings.bus}'
        if found in OTHER_PARTS:
            why = (f'an {OTHER_PARTS[found]} (MPU-6500 family), whose temperature scale, '
                   f'FIFO and DLPF registers differ; this driver supports the MPU-6050/6000 only')
        else:
            why = 'not an MPU-6050 (check the address, AD0 and the wiring)'
        err = DeviceIdError(f'WHO_AM_I {where} reads 0x{found:02X}, expected 0x68: {why}',
                            found)
        self.last_error = str(err)
        raise err

    def configure(self):
        """Identify, reset and configure the chip; it then samples but the FIFO is off.

        WHO_AM_I is read before anything is written, so that another device
        at 0x68 (an RTC, say) is never written to.  A bus lost with its
        adapter is first opened again from the ``bus_factory``.
        """
        if self.bus_lost:
            self._reopen_bus()
        self.check_who_am_i()
        self._write(PWR_MGMT_1, PWR_MGMT_1_DEVICE_RESET)
        self.sleep_s(RESET_WAIT_S)
        self._write(PWR_MGMT_1, PWR_MGMT_1_CLKSEL_PLL_GYRO_X)
        values = self.settings.register_values()
        for register, value in values.items():
            self._write(register, value)
        # A device that acknowledges but drops writes would otherwise stream
        # at the wrong scale; one 4-byte read checks all four registers.
        readback = list(self._read(SMPLRT_DIV, 4))
        if readback != list(values.values()):
            raise Mpu6050Error(f'configuration read back as {readback}, wrote '
                               f'{list(values.values())}', register=SMPLRT_DIV)
        self.sleep_s(STARTUP_WAIT_S)
        self._state = 'configured'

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
            except DeviceIdError:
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
        self._state = 'waiting'
        self._retry_at_s = self.clock_s()

    def start_fifo(self):
        """Reset the FIFO, stream accel + gyro into it and anchor the time base."""
        self._next_index = 0
        self._pending_lost = 0
        self._reset_fifo(count_lost=False)
        self.streaming = True
        self._state = 'streaming'

    def _reset_fifo(self, count_lost=True):
        """Empty and re-enable the FIFO (sequence of InvenSense's reference driver)."""
        self._needs_fifo_reset = True
        self._write(FIFO_EN, 0)
        self._write(USER_CTRL, 0)
        self._write(USER_CTRL, USER_CTRL_FIFO_RESET)
        self._read_byte(INT_STATUS)  # clears a stale FIFO_OFLOW_INT
        self._write(USER_CTRL, USER_CTRL_FIFO_EN)
        self._write(FIFO_EN, FIFO_EN_ACCEL | FIFO_EN_XG | FIFO_EN_YG | FIFO_EN_ZG)
        self._anchor(self.clock_s(), count_lost)
        self._needs_fifo_reset = False

    def _anchor(self, t_anchor_s, count_lost):
        """Stamp the next sample ``t_anchor_s + period / 2``, skipping those lost since."""
        period = self._period_est_s
        if count_lost:
            lost = max(0, math.floor((t_anchor_s - self._time_of(self._next_index)) / period) + 1)
            self._next_index += lost
            self._pending_lost += lost
            self.counters.lost_samples += lost
        # The phase slew belonged to the old anchor; the period is the chip's.
        self._step_s = period
        self._ref_index = self._next_index - 1
        self._ref_stamp_s = t_anchor_s - 0.5 * period
        self._servo_start_s = t_anchor_s
        self._servo_index = self._next_index
        self._envelope_s = math.inf
        self._last_count_s = t_anchor_s
        self._window_start_s = t_anchor_s
        self._window_index = self._next_index

    def _time_of(self, index):
        return self._ref_stamp_s + (index - self._ref_index) * self._step_s

    def _track_clock(self, t_count_s, newest_index):
        """Feed the servo the offset of a poll; once a window, steer the step.

        Called after the new samples are stamped, and re-based on the
        newest, so the step changes only between batches and no stamp
        given out moves.
        """
        self._envelope_s = min(self._envelope_s, t_count_s - self._time_of(newest_index))
        samples = newest_index + 1 - self._servo_index
        if t_count_s - self._servo_start_s < CLOCK_WINDOW_S or samples < 2:
            return
        phase_s = self._envelope_s
        # Critically damped PI loop, both poles at a = 1 - window / tau:
        # Kp = 2 (1 - a), Ki = (1 - a)^2 (module docstring).
        # Scaled by the window's real length; capped so that polls stalled for
        # long never make one envelope steer the loop dead-beat.
        g = min(0.5, (t_count_s - self._servo_start_s) / CLOCK_TIME_CONSTANT_S)
        nominal = self.settings.sample_period_s
        lo, hi = nominal * (1 - CLOCK_MAX_RATE_ERROR), nominal * (1 + CLOCK_MAX_RATE_ERROR)
        self._period_est_s = min(hi, max(lo, self._period_est_s + g * g * phase_s / samples))
        slew = min(CLOCK_MAX_SLEW * nominal, max(-CLOCK_MAX_SLEW * nominal,
                                                 2 * g * phase_s / samples))
        # Re-base on the newest sample so that its stamp, already given out, stays.
        self._ref_stamp_s = self._time_of(newest_index)
        self._ref_index = newest_index
        self._step_s = self._period_est_s + slew
        self._clock_offset_s = phase_s
        self._servo_start_s = t_count_s
        self._servo_index = newest_index + 1
        self._envelope_s = math.inf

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
            self._state = 'streaming'
        self.counters.reconnects += 1

    # -- reading ---------------------------------------------------------------------

    def read_sample(self):
        """Read accel, temperature and gyro in one 14-byte burst (no FIFO).

        Returns
        -------
        Sample
            Stamped with ``clock_s()`` at the read.

        """
        raw = self._read(ACCEL_XOUT_H, BURST_BYTES)
        t_s = self.clock_s()
        counts = np.frombuffer(bytes(raw), dtype='>i2').astype(float)
        s = self.settings
        return Sample(t_s, counts[4:7] * s.gyro_scale_rad_s, counts[0:3] * s.accel_scale_m_s2,
                      counts[3] / TEMP_LSB_PER_C + TEMP_OFFSET_C)

    def _fifo_fault(self, message):
        self.counters.fifo_faults += 1
        self._needs_fifo_reset = True
        err = Mpu6050Error(f'FIFO fault: {message}; the device needs a reset',
                           register=FIFO_COUNTH)
        self.last_error = str(err)
        return err

    def _overflowed(self):
        self.counters.overflows += 1
        self.counters.fifo_resets += 1
        self._reset_fifo(count_lost=True)
        return _empty_batch(self._take_lost())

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
        high, low = self._read(FIFO_COUNTH, 2)
        t_count_s = self.clock_s()
        count = (high << 8) | low
        if count > FIFO_FRAMES_MAX * FRAME_BYTES:
            return self._overflowed()
        frames = count // FRAME_BYTES
        rate = self.settings.sample_rate_hz
        # The previous read left less than a frame, so no more can have
        # arrived than the elapsed time allows (1 % clock tolerance + slack).
        allowed = (t_count_s - self._last_count_s) * rate * 1.05 + 2
        if frames > allowed:
            raise self._fifo_fault(f'{frames} frames in {t_count_s - self._last_count_s:.4f} s '
                                   f'at {rate:g} Hz')
        self._last_count_s = t_count_s
        self._needs_fifo_reset = True
        chunks = []
        for first in range(0, frames, FRAMES_PER_READ):
            n = min(FRAMES_PER_READ, frames - first)
            chunks.append(bytes(self._read(FIFO_R_W, n * FRAME_BYTES)))
        # Checked after the data: an overflow during the read would have
        # shifted the bytes just read.
        if self._read_byte(INT_STATUS) & INT_STATUS_FIFO_OFLOW:
            return self._overflowed()
        self._needs_fifo_reset = False
        raw = np.frombuffer(b''.join(chunks), dtype=np.uint8).reshape(frames, FRAME_BYTES)
        if frames and np.any(np.all(raw == raw[:, :1], axis=1)):
            raise self._fifo_fault('a frame of one repeated byte (read from an empty FIFO)')
        self._check_rate(t_count_s, frames)
        counts = raw.view('>i2').astype(float)
        index = np.arange(self._next_index, self._next_index + frames)
        t_s = self._time_of(index)
        if frames:
            self._track_clock(t_count_s, index[-1])
        self._next_index += frames
        self.counters.samples += frames
        s = self.settings
        return SampleBatch(index, t_s, counts[:, 3:6] * s.gyro_scale_rad_s,
                           counts[:, 0:3] * s.accel_scale_m_s2, self._take_lost())

    def _check_rate(self, t_s, frames):
        """Fail if, over a window of a second or more, frames arrive far from the rate."""
        window_s = t_s - self._window_start_s
        period = self.settings.sample_period_s
        if window_s < max(1.0, 2 * FIFO_FRAMES_MAX * period):
            return
        received = self._next_index + frames - self._window_index
        expected = window_s / period
        self._window_start_s = t_s
        self._window_index = self._next_index + frames
        if abs(received - expected) > 0.1 * expected + FIFO_FRAMES_MAX:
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
        if self._state in ('recovering', 'waiting'):
            if self.clock_s() < self._retry_at_s:
                return _empty_batch()
            state = self._state
            try:
                if state == 'waiting':
                    self.configure()
                    self.start_fifo()
                else:
                    self.reinitialise()
            except Mpu6050Error:
                self._state = state  # a failure after configure() must not look configured
                self._retry_at_s = self.clock_s() + self.backoff.next_delay_s()
                return _empty_batch()
            self.backoff.reset()
        try:
            return self.read_fifo()
        except Mpu6050Error as err:
            # A lost bus never heals: no point in retrying the FIFO on it.
            if (err.errno is None or self.bus_lost
                    or self._consecutive_errors >= self.errors_before_reinit):
                self._state = 'recovering'
                self._retry_at_s = self.clock_s() + self.backoff.next_delay_s()
            return _empty_batch()

    def diagnostics(self):
        """State, counters, settings and the clock servo as a flat dict (for /diagnostics)."""
        info = {'state': self._state, 'last_error': self.last_error or '',
                'address': f'0x{self.settings.address:02X}', 'bus': self.settings.bus,
                'sample_rate_hz': self.settings.sample_rate_hz,
                'gyro_range_dps': self.settings.gyro_range_dps,
                'accel_range_g': self.settings.accel_range_g,
                'dlpf_cfg': self.settings.dlpf_cfg,
                'sample_rate_est_hz': 1.0 / self._period_est_s,
                'clock_offset_s': self._clock_offset_s}
        info.update(dataclasses.asdict(self.counters))
        return info

    def close(self):
        """Close the bus."""
        self.streaming = False
        self._state = 'closed'
        self.bus.close()
