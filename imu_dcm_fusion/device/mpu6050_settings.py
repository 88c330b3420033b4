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

"""The MPU-6050 driver's settings: bus, address, ranges, low-pass and rate, validated.

:class:`Mpu6050Settings` checks each value against the register map of
:mod:`imu_dcm_fusion.device.registers` when it is made, so that a bad
parameter is refused with its reason before any transfer; the rates a
low-pass setting allows come from :func:`valid_sample_rates_hz`.
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.device import registers as reg


MAX_SAMPLE_RATE_HZ = 1000.0
CHIP_AUTO = 'auto'


def valid_sample_rates_hz(dlpf_cfg, chip=None):
    """All sample rates up to 1 kHz a divider gives with this DLPF_CFG, fastest first.

    Parameters
    ----------
    dlpf_cfg : int
    chip : registers.ChipProfile or None
        None: the MPU-6050.  On chips that ignore the divider at this
        DLPF_CFG (the MPU-6500 family at 0) there is none.

    """
    chip = chip if chip is not None else reg.DEFAULT_PROFILE
    if not chip.divider_applies(dlpf_cfg):
        return []
    base = reg.gyro_output_rate_hz(dlpf_cfg)
    rates = [base / (1 + div) for div in range(256)]
    return [r for r in rates if r <= MAX_SAMPLE_RATE_HZ]


def _is_int(value):
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def parse_who_am_i_list(value):
    """Parse an accept list: ``'0x72, 0x98'``, ``'114'``, or a sequence of ints.

    Returns
    -------
    tuple of int
        Sorted, without repeats.

    Raises
    ------
    ValueError
        For an entry that is not an int 0x01-0xFE (0x00 and 0xFF are what a
        missing chip or a dead bus reads: never accepted).

    """
    if isinstance(value, str):
        items = [item.strip() for item in value.replace(';', ',').split(',') if item.strip()]
    else:
        items = list(value)
    ids = set()
    for item in items:
        try:
            number = int(item, 0) if isinstance(item, str) else item
        except ValueError:
            raise ValueError(f'accept_who_am_i: {item!r} is not a number '
                             f'(write 0x72 or 114)') from None
        if not _is_int(number) or not 0 <= number <= 0xFF:
            raise ValueError(f'accept_who_am_i: {item!r} is not a byte')
        if number in reg.NEVER_ACCEPTED_IDS:
            raise ValueError(f'accept_who_am_i: 0x{number:02X} is what an absent chip or a '
                             f'dead bus reads; it is never accepted')
        ids.add(int(number))
    return tuple(sorted(ids))


@dataclasses.dataclass(frozen=True)
class Mpu6050Settings:
    """Validated configuration of a chip of the MPU-6050 family.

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
        Digital low-pass filter DLPF_CFG 0-6 (3: 44 Hz accel, 42 Hz gyro on
        the MPU-6050); its delay is taken off the stamps.
    sample_rate_hz : float
        Output data rate; must be one of :func:`valid_sample_rates_hz`.
    chip : str
        ``auto``: the profile is chosen by WHO_AM_I; or a profile name of
        :data:`registers.PROFILES` to drive whatever answers as that part.
    accept_who_am_i : str
        WHO_AM_I values to accept besides the known ones, comma-separated
        (``0x72,0x98``): a chip you vouch for.  It is driven with the
        ``chip`` profile, or the MPU-6050's with ``auto``.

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
    chip: str = CHIP_AUTO
    accept_who_am_i: str = ''

    def __post_init__(self):
        """Check every field."""
        if not _is_int(self.bus) or self.bus < 0:
            raise ValueError(f'bus must be a non-negative int, got {self.bus!r}')
        if not _is_int(self.address) or self.address not in reg.ADDRESSES:
            raise ValueError(f'address must be 0x68 (AD0 low) or 0x69 (AD0 high), '
                             f'got {self.address!r}')
        if not _is_int(self.gyro_range_dps) or self.gyro_range_dps not in reg.GYRO_RANGES_DPS:
            raise ValueError(f'gyro_range_dps must be one of {reg.GYRO_RANGES_DPS}, '
                             f'got {self.gyro_range_dps!r}')
        if not _is_int(self.accel_range_g) or self.accel_range_g not in reg.ACCEL_RANGES_G:
            raise ValueError(f'accel_range_g must be one of {reg.ACCEL_RANGES_G}, '
                             f'got {self.accel_range_g!r}')
        if not _is_int(self.dlpf_cfg) or not 0 <= self.dlpf_cfg <= 6:
            raise ValueError(f'dlpf_cfg must be an int 0-6, got {self.dlpf_cfg!r}')
        if self.chip != CHIP_AUTO and self.chip not in reg.PROFILES:
            raise ValueError(f'chip must be {CHIP_AUTO!r} or one of '
                             f'{", ".join(reg.PROFILES)}, got {self.chip!r}')
        parse_who_am_i_list(self.accept_who_am_i)
        rate = self.sample_rate_hz
        if (isinstance(rate, bool) or not isinstance(rate, (int, float, np.number))
                or not math.isfinite(rate) or rate <= 0):
            raise ValueError(f'sample_rate_hz must be a positive number, got {rate!r}')
        if rate > MAX_SAMPLE_RATE_HZ:
            raise ValueError(f'sample_rate_hz must be at most {MAX_SAMPLE_RATE_HZ:g} '
                             f'(the accelerometer output rate), got {rate!r}')
        base = reg.gyro_output_rate_hz(self.dlpf_cfg)
        div = round(base / rate) - 1
        if not 0 <= div <= 255 or not math.isclose(base / (1 + div), rate, rel_tol=1e-9):
            near = sorted(valid_sample_rates_hz(self.dlpf_cfg), key=lambda r: abs(r - rate))
            raise ValueError(
                f'sample_rate_hz {rate!r} is not {base:g} Hz / (1 + SMPLRT_DIV) for '
                f'dlpf_cfg {self.dlpf_cfg}; nearest: '
                + ', '.join(f'{r:.6g}' for r in near[:3]))
        if self.chip != CHIP_AUTO:
            problem = self.unsupported_by(reg.PROFILES[self.chip])
            if problem:
                raise ValueError(problem)

    def unsupported_by(self, chip):
        """Say why a chip cannot run these settings, or return ``''``."""
        if not chip.divider_applies(self.dlpf_cfg):
            return (f'dlpf_cfg {self.dlpf_cfg} on the {chip.part}: the chip ignores '
                    f'SMPLRT_DIV there and samples at 8 kHz, more than the bus can drain; '
                    f'use dlpf_cfg 1-6')
        return ''

    @property
    def accepted_ids(self):
        """Return the accept list as a tuple of ints."""
        return parse_who_am_i_list(self.accept_who_am_i)

    @property
    def smplrt_div(self):
        """SMPLRT_DIV register value."""
        return round(reg.gyro_output_rate_hz(self.dlpf_cfg) / self.sample_rate_hz) - 1

    @property
    def sample_period_s(self):
        """Exact sample period from the divider."""
        return (1 + self.smplrt_div) / reg.gyro_output_rate_hz(self.dlpf_cfg)

    @property
    def gyro_scale_rad_s(self):
        """Rad/s per count at the configured range."""
        return math.radians(1.0) / reg.GYRO_LSB_PER_DPS[self.gyro_range_dps]

    @property
    def accel_scale_m_s2(self):
        """M/s^2 per count at the configured range."""
        return STANDARD_GRAVITY_M_S2 / reg.ACCEL_LSB_PER_G[self.accel_range_g]

    def register_values(self):
        """Return the configuration registers SMPLRT_DIV..ACCEL_CONFIG, in write order."""
        return {
            reg.SMPLRT_DIV: self.smplrt_div,
            reg.CONFIG: self.dlpf_cfg,
            reg.GYRO_CONFIG: reg.GYRO_RANGES_DPS.index(self.gyro_range_dps) << reg.FS_SEL_SHIFT,
            reg.ACCEL_CONFIG: reg.ACCEL_RANGES_G.index(self.accel_range_g) << reg.FS_SEL_SHIFT,
        }
