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

"""What goes wrong on the bus, and how the driver waits before it tries again.

The exceptions the driver raises (a failed transfer, a device that is
not the one expected), the errnos that mean the adapter itself is gone,
the retry back-off, and the stand-in for a bus whose adapter vanished
(docs/driver.md, "Two kinds of bus error").
"""

import errno as errno_codes

from imu_dcm_fusion.device import registers as reg


# A dead descriptor (the adapter went away) and a missing device node on
# re-opening: only a new bus can work (docs/driver.md, "Two kinds of bus error").
BUS_LOST_ERRNOS = frozenset((errno_codes.ENODEV, errno_codes.EBADF, errno_codes.ENOENT,
                             errno_codes.ESHUTDOWN))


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
    """WHO_AM_I read an ID that is not accepted; ``found`` holds what it read."""

    def __init__(self, message, found):
        """Store the message and the WHO_AM_I value found."""
        super().__init__(message, register=reg.WHO_AM_I)
        self.found = found


class ChipSettingsError(DeviceIdError):
    """The chip found cannot run the settings (the MPU-6500 family at DLPF_CFG 0)."""


def describe_os_error(exc):
    """Return ``[Errno N] text`` of an ``OSError``."""
    return f'[Errno {exc.errno}] {exc.strerror or errno_codes.errorcode.get(exc.errno, "")}'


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


LOST_BUS = _LostBus()
