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

"""Where a driver is in its life: the ``state`` it reports on ``/diagnostics``."""

import enum


class DeviceState(enum.StrEnum):
    """The state of a chip's driver (the IMU's and the magnetometer's).

    The values are the words ``/diagnostics`` shows (``state``,
    ``magnetometer state``); a :class:`enum.StrEnum`, so that each member is
    its word wherever a string goes.
    """

    IDLE = 'idle'
    """Made, not configured yet."""
    CONFIGURED = 'configured'
    """Configured, its FIFO not started (the IMU)."""
    WAITING = 'waiting'
    """It did not answer at start: tried again with back-off (``wait_for_device``)."""
    STREAMING = 'streaming'
    """Delivering samples."""
    RECOVERING = 'recovering'
    """Lost after it streamed: re-initialised with back-off."""
    CLOSED = 'closed'
    """Released (the IMU)."""
