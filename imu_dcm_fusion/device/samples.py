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

"""What the driver returns: samples in SI units with their stamps, and its counters."""

import dataclasses

import numpy as np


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
    stamp_slews : int
        Re-anchors that would have stamped a sample earlier than the last
        one given out (stamps ahead of the host clock): the stamps went on
        from the last one and the servo slewed the difference out.

    """

    samples: int = 0
    i2c_errors: int = 0
    reconnects: int = 0
    bus_reopens: int = 0
    overflows: int = 0
    fifo_resets: int = 0
    fifo_faults: int = 0
    lost_samples: int = 0
    stamp_slews: int = 0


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
    temperature_c : numpy.ndarray, shape (N,)
        Die temperature of each sample (from the FIFO frame).

    Iterating yields ``(time_s, gyro_rad_s, accel_m_s2)`` per sample.
    """

    index: np.ndarray
    time_s: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    lost: int = 0
    temperature_c: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    def __len__(self):
        """Return the number of samples."""
        return len(self.index)

    def __iter__(self):
        """Yield ``(time_s, gyro_rad_s, accel_m_s2)`` per sample."""
        return zip(self.time_s.tolist(), self.gyro_rad_s, self.accel_m_s2)


def empty_batch(lost=0):
    """Return a batch of no samples, ``lost`` of them lost."""
    return SampleBatch(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 3)),
                       np.zeros((0, 3)), lost, np.zeros(0))
