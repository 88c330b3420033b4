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

"""Register-level AK8963, HMC5883L and QMC5883L, measuring the field of a known motion.

An emulated part is attached to an emulated MPU of the family, which is
also the emulated I2C adapter::

    emu = Mpu6050Emulator(SwingMotion(), chip='mpu9250')
    emu.attach(EmulatedAk8963(SwingMotion()))               # inside the package: aux bus
    emu.attach(EmulatedQmc5883l(motion), behind_aux=False)  # a GY-271 on the host bus

A part behind the auxiliary bus answers on the host bus only while the MPU
is in bypass (INT_PIN_CFG BYPASS_EN set, I2C_MST_EN clear), as on a chip.

The field: a constant world field (:func:`earth_field_enu_t`, ENU, with
its dip) turned into the body by the motion's orientation at each
measurement instant, then the board's hard iron ``b`` and soft iron ``S``
(``m = S f + b``, IMU axes), white noise at the part's figure, and the
part's own axes (:meth:`MagnetometerProfile.to_chip`).  The AK8963 reads
its counts through its own sensitivity, which its fuse ROM's ASA bytes
describe.  What is modelled, per part: the ID registers, the modes the
driver uses and their output rates, data-ready, data overrun and overflow
flags and how reading clears them, the data registers' byte order and
axis order, range and saturation, soft reset.  Not modelled: self test,
the AK8963's single-measurement timing beyond its output rate, the
HMC5883L's bias configurations and averaging, temperature.
"""

import math

import numpy as np

from imu_dcm_fusion.core import quaternion, simulator
from imu_dcm_fusion.core.motions import StaticMotion
from imu_dcm_fusion.device import mag_registers as mreg


def earth_field_enu_t(total_t=50e-6, dip_deg=65.0, declination_deg=0.0):
    """Return a geomagnetic field in the ENU frame, tesla.

    ``dip_deg`` below the horizontal (positive: the northern hemisphere's
    downward field), its horizontal part ``declination_deg`` east of north.
    The defaults are mid-latitude Europe's (about 50 uT, dip 65 deg).
    """
    return simulator.MagneticField(norm_t=total_t, dip_rad=math.radians(dip_deg),
                                   declination_rad=math.radians(declination_deg)).earth_field_t()


class EmulatedMagnetometer:
    """Common part of the emulated magnetometers: the field, the sample clock, the registers.

    Parameters
    ----------
    motion : object, optional
        A motion of :mod:`imu_dcm_fusion.core.simulator` (default: at rest);
        the same as the host MPU's for a board that moves as one.
    field_world_t : sequence of 3 float or None
        World field, ENU, tesla; None: :func:`earth_field_enu_t`.
    hard_iron_t : sequence of 3 float
        Offset ``b`` added in the IMU's axes, tesla.
    soft_iron : 3x3 array_like or None
        ``S`` applied before the offset; None: identity.
    noise : bool
        White noise at the part's ``noise_t``.
    seed : int
        Noise seed (and, on the AK8963, of its ASA bytes).

    Attributes
    ----------
    time_s : callable
        The host's emulated clock, set by ``Mpu6050Emulator.attach``.
    samples : list of (float, numpy.ndarray)
        Every sample measured: its instant and the true field in the IMU's
        axes (with hard and soft iron, without noise), tesla.

    """

    profile = None

    def __init__(self, motion=None, field_world_t=None, hard_iron_t=(0.0, 0.0, 0.0),
                 soft_iron=None, noise=True, seed=0):
        """Create the part at power-on reset."""
        self.motion = motion if motion is not None else StaticMotion()
        self.field_world_t = np.asarray(earth_field_enu_t() if field_world_t is None
                                        else field_world_t, dtype=float)
        self.hard_iron_t = np.asarray(hard_iron_t, dtype=float)
        self.soft_iron = np.eye(3) if soft_iron is None else np.asarray(soft_iron, dtype=float)
        if (self.field_world_t.shape != (3,) or self.hard_iron_t.shape != (3,)
                or self.soft_iron.shape != (3, 3)):
            raise ValueError('field_world_t and hard_iron_t need 3 values, soft_iron 3x3')
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        self.samples = []
        self.time_s = lambda: 0.0
        self.power_on_reset()

    @property
    def address(self):
        """Return the part's I2C address."""
        return self.profile.address

    def field_imu_t(self, t_s):
        """Return the true field at ``t_s`` in the IMU's axes (hard and soft iron in), tesla."""
        q = self.motion.orientation(np.array([t_s]))[0]
        body = quaternion.rotate(quaternion.conjugate(q), self.field_world_t)
        return self.soft_iron @ body + self.hard_iron_t

    def _measure(self, t_s):
        """Return the field the part measures at ``t_s`` in its own axes, tesla (noisy)."""
        truth = self.field_imu_t(t_s)
        self.samples.append((t_s, truth))
        measured = truth + (self._rng.normal(0.0, self.profile.noise_t, 3) if self.noise else 0.0)
        return np.array(self.profile.to_chip(measured))

    # -- a continuous sample clock -----------------------------------------------------

    def _start_clock(self, rate_hz):
        self._rate_hz = rate_hz
        self._clock_origin_s = self.time_s()
        self._produced = 0

    def _stop_clock(self):
        self._rate_hz = None

    def _due(self):
        """Return the instants of the samples due since the last call (oldest first)."""
        if self._rate_hz is None:
            return []
        n = math.floor((self.time_s() - self._clock_origin_s) * self._rate_hz + 1e-9)
        due = [self._clock_origin_s + k / self._rate_hz for k in range(self._produced + 1, n + 1)]
        self._produced = max(self._produced, n)
        return due

    # -- the bus -------------------------------------------------------------------------

    def read(self, register, length):
        """Burst-read ``length`` registers from ``register`` on, with the read side effects."""
        self._sync()
        values = [self._read_register(register + i) for i in range(length)]
        self._after_read(register, length)
        return values

    def write(self, register, value):
        """Write one register, with the part's side effects."""
        self._sync()
        self._write_register(register, value & 0xFF)

    def _after_read(self, register, length):
        """Clear the flags a read clears."""


class EmulatedAk8963(EmulatedMagnetometer):
    """The AK8963 of an MPU-9250 or MPU-9255 (AKM MS1356-E-02).

    Parameters
    ----------
    asa : sequence of 3 int or None
        The fuse ROM's sensitivity adjustment bytes; None: drawn from
        ``seed`` in 150-200 (what parts are reported to hold).
    **kwargs
        As :class:`EmulatedMagnetometer`.

    """

    profile = mreg.PROFILES['ak8963']

    def __init__(self, motion=None, asa=None, **kwargs):
        """Create the part at power-on reset, with its fuse ROM."""
        seed = kwargs.get('seed', 0)
        self.asa = tuple(int(v) for v in (
            asa if asa is not None
            else np.random.default_rng([seed, 8963]).integers(150, 201, 3)))
        super().__init__(motion, **kwargs)

    def power_on_reset(self):
        """Put the registers at their reset values: power-down mode."""
        self._regs = bytearray(0x13)
        self._regs[mreg.AK8963_WIA] = mreg.AK8963_WIA_VALUE
        self._locked = False
        self._stop_clock()

    def _mode(self):
        return self._regs[mreg.AK8963_CNTL1] & mreg.AK8963_MODE_MASK

    def _sync(self):
        due = self._due()
        if not due:
            return
        if len(due) > 1 or self._regs[mreg.AK8963_ST1] & mreg.AK8963_ST1_DRDY or self._locked:
            self._regs[mreg.AK8963_ST1] |= mreg.AK8963_ST1_DOR  # a sample nobody read
        if self._locked:
            return  # a read is in progress: the data registers are protected
        bits16 = bool(self._regs[mreg.AK8963_CNTL1] & mreg.AK8963_CNTL1_BIT_16)
        chip_t = self._measure(due[-1])
        # The part's real sensitivity is the nominal one times its adjustment.
        lsb_t = mreg.AK8963_LSB_T[bits16] * np.array([mreg.ak8963_adjustment(a)
                                                     for a in self.asa])
        limit = mreg.AK8963_MAX_COUNTS if bits16 else mreg.AK8963_MAX_COUNTS // 4
        counts = np.clip(np.round(chip_t / lsb_t), -limit, limit).astype('<i2')
        self._regs[mreg.AK8963_HXL:mreg.AK8963_HXL + 6] = counts.tobytes()
        overflow = np.sum(np.abs(chip_t)) >= mreg.AK8963_RANGE_T
        self._regs[mreg.AK8963_ST2] = ((mreg.AK8963_ST2_HOFL if overflow else 0)
                                       | (mreg.AK8963_ST2_BITM if bits16 else 0))
        self._regs[mreg.AK8963_ST1] |= mreg.AK8963_ST1_DRDY

    def _read_register(self, register):
        if mreg.AK8963_ASAX <= register < mreg.AK8963_ASAX + 3:
            # Fuse ROM: readable in fuse ROM access mode only.
            if self._mode() == mreg.AK8963_MODE_FUSE_ROM:
                return self.asa[register - mreg.AK8963_ASAX]
            return 0
        return self._regs[register] if register < len(self._regs) else 0

    def _after_read(self, register, length):
        end = register + length
        data_first, st2 = mreg.AK8963_HXL, mreg.AK8963_ST2
        if register <= st2 and end > data_first:
            # Reading data or ST2 clears DRDY and DOR; the data stay
            # protected until ST2 has been read (datasheet 8.3.2, 8.3.5).
            self._regs[mreg.AK8963_ST1] &= ~(mreg.AK8963_ST1_DRDY | mreg.AK8963_ST1_DOR) & 0xFF
            self._locked = end <= st2

    def _write_register(self, register, value):
        if register == mreg.AK8963_CNTL2:
            if value & mreg.AK8963_CNTL2_SRST:
                self.power_on_reset()
            return
        if register != mreg.AK8963_CNTL1:
            return  # the rest is read-only here (ASTC, self test: not modelled)
        self._regs[register] = value & 0x1F
        rate_hz = mreg.AK8963_CONTINUOUS_HZ.get(value & mreg.AK8963_MODE_MASK)
        if rate_hz is None:
            self._stop_clock()
        else:
            self._start_clock(rate_hz)


class EmulatedHmc5883l(EmulatedMagnetometer):
    """The HMC5883L of a GY-87 board (Honeywell HMC5883L rev. E).

    Single-measurement mode: the sample is in the data registers and RDY
    set 6 ms after the mode write, then the part idles; RDY clears once the
    six data registers have been read.  Continuous mode: first sample
    ``2 / f_DO`` after the mode write, then one every ``1 / f_DO``; RDY
    stays set.  A partial read of the data registers locks them until the
    rest is read.  A channel beyond the gain's range reads -4096.
    """

    profile = mreg.PROFILES['hmc5883l']
    RATES_HZ = (0.75, 1.5, 3.0, 7.5, 15.0, 30.0, 75.0)

    def power_on_reset(self):
        """Put the registers at their reset values (CRA 0x10, CRB 0x20, single measurement)."""
        self._regs = bytearray(0x0D)
        self._regs[mreg.HMC5883L_CRA] = 0x10
        self._regs[mreg.HMC5883L_CRB] = 0x20
        self._regs[mreg.HMC5883L_MODE] = mreg.HMC5883L_MODE_SINGLE
        self._regs[mreg.HMC5883L_ID:mreg.HMC5883L_ID + 3] = mreg.HMC5883L_ID_VALUE
        self._read_mask = 0
        self._single_at_s = None
        self._stop_clock()

    def _store(self, t_s):
        if self._read_mask:
            return  # locked: some but not all data registers read
        gain = self._regs[mreg.HMC5883L_CRB] >> mreg.HMC5883L_GAIN_SHIFT
        lsb_t = mreg.TESLA_PER_GAUSS / mreg.HMC5883L_LSB_PER_GAUSS[gain]
        counts = np.round(self._measure(t_s) / lsb_t)
        counts[np.abs(counts) > mreg.HMC5883L_MAX_COUNTS] = mreg.HMC5883L_OVERFLOW
        x, y, z = counts
        data = np.array([x, z, y]).astype('>i2').tobytes()
        self._regs[mreg.HMC5883L_DATA:mreg.HMC5883L_DATA + 6] = data
        self._regs[mreg.HMC5883L_STATUS] |= mreg.HMC5883L_STATUS_RDY

    def _sync(self):
        if self._single_at_s is not None and self.time_s() >= self._single_at_s:
            at_s, self._single_at_s = self._single_at_s, None
            self._store(at_s)
            self._regs[mreg.HMC5883L_MODE] = 0x03  # back to idle, as the datasheet says
        due = self._due()
        if due:
            self._store(due[-1])

    def _read_register(self, register):
        return self._regs[register] if register < len(self._regs) else 0

    def _after_read(self, register, length):
        first, last = mreg.HMC5883L_DATA, mreg.HMC5883L_DATA + 6
        for r in range(max(register, first), min(register + length, last)):
            self._read_mask |= 1 << (r - first)
        if self._read_mask == 0x3F:
            self._read_mask = 0
            if self._regs[mreg.HMC5883L_MODE] != mreg.HMC5883L_MODE_CONTINUOUS:
                self._regs[mreg.HMC5883L_STATUS] &= ~mreg.HMC5883L_STATUS_RDY & 0xFF
        lock = mreg.HMC5883L_STATUS_LOCK if self._read_mask else 0
        self._regs[mreg.HMC5883L_STATUS] = (self._regs[mreg.HMC5883L_STATUS]
                                            & ~mreg.HMC5883L_STATUS_LOCK & 0xFF) | lock

    def _write_register(self, register, value):
        if register not in (mreg.HMC5883L_CRA, mreg.HMC5883L_CRB, mreg.HMC5883L_MODE):
            return
        self._regs[register] = value
        if register == mreg.HMC5883L_CRB:
            return
        self._read_mask = 0  # a mode or configuration write unlocks the data
        self._stop_clock()
        self._single_at_s = None
        mode = self._regs[mreg.HMC5883L_MODE] & 0x03
        if mode == mreg.HMC5883L_MODE_SINGLE:
            self._regs[mreg.HMC5883L_STATUS] &= ~mreg.HMC5883L_STATUS_RDY & 0xFF
            self._single_at_s = self.time_s() + mreg.HMC5883L_SINGLE_MEASUREMENT_S
        elif mode == mreg.HMC5883L_MODE_CONTINUOUS:
            rate_hz = self.RATES_HZ[min(6, (self._regs[mreg.HMC5883L_CRA] >> 2) & 0x07)]
            # First sample after 2 / f_DO: the clock starts one period late.
            self._start_clock(rate_hz)
            self._clock_origin_s += 1.0 / rate_hz


class EmulatedQmc5883l(EmulatedMagnetometer):
    """The QMC5883L of a GY-271 board (QST QMC5883L rev. 1.0).

    Continuous mode at the ODR of control register 1; DRDY set with each
    sample, DOR when a sample replaced one nobody read; OVL when an axis
    is beyond the range (the count saturates); reading a data register
    clears all three.  A soft reset (control register 2) returns to
    standby with the registers at their defaults.
    """

    profile = mreg.PROFILES['qmc5883l']

    def power_on_reset(self):
        """Put the registers at their reset values: standby."""
        self._regs = bytearray(0x0E)
        self._regs[mreg.QMC5883L_CHIP_ID] = mreg.QMC5883L_CHIP_ID_VALUE
        self._stop_clock()

    def _sync(self):
        due = self._due()
        if not due:
            return
        status = self._regs[mreg.QMC5883L_STATUS]
        if len(due) > 1 or status & mreg.QMC5883L_STATUS_DRDY:
            status |= mreg.QMC5883L_STATUS_DOR
        control = self._regs[mreg.QMC5883L_CONTROL1]
        range_g = mreg.QMC5883L_RANGE_GAUSS[(control >> mreg.QMC5883L_RANGE_SHIFT) & 1]
        lsb_t = mreg.TESLA_PER_GAUSS / mreg.QMC5883L_LSB_PER_GAUSS[range_g]
        chip_t = self._measure(due[-1])
        over = np.any(np.abs(chip_t) > range_g * mreg.TESLA_PER_GAUSS)
        counts = np.clip(np.round(chip_t / lsb_t), -32768, 32767).astype('<i2')
        self._regs[mreg.QMC5883L_DATA:mreg.QMC5883L_DATA + 6] = counts.tobytes()
        status = (status & ~mreg.QMC5883L_STATUS_OVL) | (mreg.QMC5883L_STATUS_OVL if over else 0)
        self._regs[mreg.QMC5883L_STATUS] = (status | mreg.QMC5883L_STATUS_DRDY) & 0xFF

    def _read_register(self, register):
        return self._regs[register] if register < len(self._regs) else 0

    def _after_read(self, register, length):
        if register < mreg.QMC5883L_DATA + 6:
            self._regs[mreg.QMC5883L_STATUS] = 0

    def _write_register(self, register, value):
        if register == mreg.QMC5883L_CONTROL2:
            if value & mreg.QMC5883L_CONTROL2_SOFT_RST:
                self.power_on_reset()
            return
        if register not in (mreg.QMC5883L_CONTROL1, mreg.QMC5883L_SET_RESET):
            return
        self._regs[register] = value
        if register == mreg.QMC5883L_CONTROL1:
            if value & 0x03 == mreg.QMC5883L_MODE_CONTINUOUS:
                self._start_clock(mreg.QMC5883L_RATE_HZ[(value >> mreg.QMC5883L_RATE_SHIFT) & 3])
            else:
                self._stop_clock()


PARTS = {cls.profile.name: cls for cls in (EmulatedAk8963, EmulatedHmc5883l, EmulatedQmc5883l)}
