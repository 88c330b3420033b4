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

"""Motion with known truth, and the readings an MPU6050-like IMU would give.

A motion is an object with two methods over an array of times:
``orientation(t_s) -> (N, 4)`` body->ENU quaternions and
``linear_acceleration(t_s) -> (N, 3)`` world-frame acceleration in m/s^2.
:func:`ideal_imu` turns a motion into noise-free gyro and accelerometer
readings; :func:`simulate` adds sensor errors and returns a
:class:`~imu_dcm_fusion.recording.Recording` with its truth.
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion import quaternion
from imu_dcm_fusion.recording import Recording

STANDARD_GRAVITY_M_S2 = 9.80665

# MPU-6000/MPU-6050 product specification rev. 3.4: rate noise spectral
# density 0.005 deg/s/sqrt(Hz), accelerometer power spectral density
# 400 ug/sqrt(Hz).
MPU6050_GYRO_NOISE_DENSITY_RAD_S = math.radians(0.005)
MPU6050_ACCEL_NOISE_DENSITY_M_S2 = 400e-6 * STANDARD_GRAVITY_M_S2


@dataclasses.dataclass(frozen=True)
class StaticMotion:
    """The body at rest in one orientation.

    Attributes
    ----------
    roll_rad, pitch_rad, yaw_rad : float
        The fixed orientation (Eq. 4 composition).

    """

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0

    def orientation(self, t_s):
        """Return the constant orientation at every time in ``t_s``."""
        q = quaternion.from_euler(self.roll_rad, self.pitch_rad, self.yaw_rad)
        return np.broadcast_to(q, (len(t_s), 4)).copy()

    def linear_acceleration(self, t_s):
        """Return zero acceleration."""
        return np.zeros((len(t_s), 3))

    def moving(self, t_s):
        """Return False everywhere: nothing moves."""
        return np.zeros(len(t_s), dtype=bool)


@dataclasses.dataclass(frozen=True)
class SwingMotion:
    """Swings of +-``amplitude`` about each body axis in turn, like the paper's trials.

    After ``rest_s`` at rest the body swings ``repetitions`` times about x,
    rests, then about y, rests, then about z, and rests again at the end.
    An optional sinusoidal translation adds linear acceleration while it
    swings.

    Attributes
    ----------
    amplitude_rad : float
        Swing amplitude (the paper: 90 deg).
    period_s : float
        Duration of one swing from 0 to +A, -A and back.
    repetitions : int
        Swings per axis (the paper: six).
    rest_s : float
        Rest before, between and after the swings.
    axes : tuple of int
        Axes swung, in order.
    linear_accel_m_s2 : float
        Peak linear acceleration of the translation (0 for none).
    linear_accel_hz : float
        Its frequency.

    """

    amplitude_rad: float = math.radians(90.0)
    period_s: float = 4.0
    repetitions: int = 6
    rest_s: float = 5.0
    axes: tuple = (0, 1, 2)
    linear_accel_m_s2: float = 0.0
    linear_accel_hz: float = 1.3

    @property
    def duration_s(self):
        """Length of the whole motion, rests included."""
        return self.rest_s + len(self.axes) * (self.repetitions * self.period_s + self.rest_s)

    def _phase(self, t_s):
        """Which axis swings at each time (-1 at rest) and the time into its swings."""
        t = np.asarray(t_s, dtype=float) - self.rest_s
        block = self.repetitions * self.period_s + self.rest_s
        index = np.floor(t / block).astype(int)
        local = t - index * block
        swinging = (t >= 0) & (index < len(self.axes)) & (local < self.repetitions * self.period_s)
        return np.where(swinging, index, -1), local

    def moving(self, t_s):
        """Return True where the body swings."""
        return self._phase(t_s)[0] >= 0

    def orientation(self, t_s):
        """Return the orientation at each time in ``t_s``."""
        axis_index, local = self._phase(t_s)
        angle = self.amplitude_rad * np.sin(2.0 * np.pi * local / self.period_s)
        q = np.tile(quaternion.IDENTITY, (len(local), 1))
        for i, axis in enumerate(self.axes):
            here = axis_index == i
            q[here] = quaternion.axis_quaternion(axis, angle[here])
        return q

    def linear_acceleration(self, t_s):
        """Return the translation's acceleration while swinging, else zero.

        The body moves back and forth along world x (and half as much
        along y) and is at rest, where it started, at both ends of every
        swing block: the frequency is rounded to whole cycles per block, so
        the velocity is zero-mean and the acceleration has no DC part.
        """
        axis_index, local = self._phase(t_s)
        block_s = self.repetitions * self.period_s
        cycles = max(1, round(self.linear_accel_hz * block_s))
        wave = self.linear_accel_m_s2 * np.cos(2.0 * np.pi * cycles * local / block_s)
        wave = np.where(axis_index >= 0, wave, 0.0)
        acc = np.zeros((len(wave), 3))
        acc[:, 0] = wave
        acc[:, 1] = 0.5 * wave
        return acc


@dataclasses.dataclass(frozen=True)
class WanderMotion:
    """Turning all the time about every axis, never at rest (a sensor carried around).

    Roll and pitch are sinusoids, yaw a sinusoid on top of a steady turn;
    the periods are not multiples of one another, so over minutes the body
    takes many attitudes.  An optional translation adds zero-mean linear
    acceleration along world x and y.

    Attributes
    ----------
    tilt_amplitude_rad : float
        Roll amplitude; pitch swings by 0.7 of it.
    periods_s : tuple of float
        Periods of the roll, pitch and yaw sinusoids.
    yaw_amplitude_rad : float
        Amplitude of the yaw sinusoid.
    yaw_rate_rad_s : float
        Steady turn about the vertical.
    linear_accel_m_s2 : float
        Peak linear acceleration of the translation (0 for none).
    linear_accel_hz : float
        Its frequency.

    """

    tilt_amplitude_rad: float = math.radians(40.0)
    periods_s: tuple = (7.0, 11.0, 17.0)
    yaw_amplitude_rad: float = math.radians(60.0)
    yaw_rate_rad_s: float = math.radians(5.0)
    linear_accel_m_s2: float = 0.0
    linear_accel_hz: float = 1.1

    def moving(self, t_s):
        """Return True everywhere: it never stops."""
        return np.ones(len(t_s), dtype=bool)

    def orientation(self, t_s):
        """Return the orientation at each time in ``t_s``."""
        t = np.asarray(t_s, dtype=float)
        w = 2.0 * np.pi / np.asarray(self.periods_s)
        roll = self.tilt_amplitude_rad * np.sin(w[0] * t)
        pitch = 0.7 * self.tilt_amplitude_rad * np.sin(w[1] * t + 1.0)
        yaw = self.yaw_amplitude_rad * np.sin(w[2] * t + 2.0) + self.yaw_rate_rad_s * t
        return quaternion.from_euler(roll, pitch, yaw)

    def linear_acceleration(self, t_s):
        """Return the translation's acceleration: x at the set frequency, y at 0.6 of it."""
        t = np.asarray(t_s, dtype=float)
        w = 2.0 * np.pi * self.linear_accel_hz
        acc = np.zeros((len(t), 3))
        acc[:, 0] = self.linear_accel_m_s2 * np.sin(w * t)
        acc[:, 1] = 0.5 * self.linear_accel_m_s2 * np.sin(0.6 * w * t + 1.0)
        return acc


def ideal_imu(motion, t_s, dt_s, gravity_m_s2=STANDARD_GRAVITY_M_S2):
    """Noise-free gyro and accelerometer readings of a motion.

    The gyro sample at ``t`` is the mean body rate over ``(t - dt, t]``
    (the rotation vector of ``q(t - dt)* ⊗ q(t)`` over ``dt``), so that
    integrating it reproduces the truth at the sample times.

    Parameters
    ----------
    motion : object
        Has ``orientation(t_s)`` and ``linear_acceleration(t_s)``.
    t_s : numpy.ndarray, shape (N,)
    dt_s : float
        Interval the gyro rate is averaged over (the sample period).
    gravity_m_s2 : float

    Returns
    -------
    q_wxyz, gyro_rad_s, accel_m_s2 : numpy.ndarray
        Shapes (N, 4), (N, 3), (N, 3).

    """
    t = np.asarray(t_s, dtype=float)
    q = motion.orientation(t)
    q_before = motion.orientation(t - dt_s)
    step = quaternion.multiply(quaternion.conjugate(q_before), q)
    gyro = quaternion.to_rotation_vector(step) / dt_s
    specific_force_world = motion.linear_acceleration(t) + np.array([0.0, 0.0, gravity_m_s2])
    accel = quaternion.rotate(quaternion.conjugate(q), specific_force_world)
    return q, gyro, accel


@dataclasses.dataclass(frozen=True)
class SensorErrors:
    """Errors of a simulated IMU.

    Attributes
    ----------
    gyro_noise_density_rad_s : float
        White rate noise, rad/s/sqrt(Hz).
    accel_noise_density_m_s2 : float
        White acceleration noise, m/s^2/sqrt(Hz).
    gyro_bias_rad_s : tuple of float
        Constant zero-rate offset per axis.

    Per-sample standard deviations are ``density * sqrt(rate / 2)``: white
    noise over the band up to Nyquist.
    """

    gyro_noise_density_rad_s: float = MPU6050_GYRO_NOISE_DENSITY_RAD_S
    accel_noise_density_m_s2: float = MPU6050_ACCEL_NOISE_DENSITY_M_S2
    gyro_bias_rad_s: tuple = (0.0, 0.0, 0.0)


def simulate(motion, rate_hz, duration_s, errors=SensorErrors(), seed=0):
    """Simulate a recording of ``motion`` with known truth.

    Parameters
    ----------
    motion : object
        See the module docstring.
    rate_hz : float
        Sample rate.
    duration_s : float
        Length of the recording.
    errors : SensorErrors
    seed : int
        Seed of the noise generator (same seed, same recording).

    Returns
    -------
    Recording
        With ``truth_wxyz`` and ``moving`` filled in.

    """
    if rate_hz <= 0 or duration_s <= 0:
        raise ValueError('rate_hz and duration_s must be positive')
    dt_s = 1.0 / rate_hz
    t = np.arange(int(round(duration_s * rate_hz))) * dt_s
    q, gyro, accel = ideal_imu(motion, t, dt_s)
    rng = np.random.default_rng(seed)
    band = math.sqrt(rate_hz / 2.0)
    gyro = (gyro + np.asarray(errors.gyro_bias_rad_s)
            + rng.normal(0.0, errors.gyro_noise_density_rad_s * band, gyro.shape))
    accel = accel + rng.normal(0.0, errors.accel_noise_density_m_s2 * band, accel.shape)
    return Recording(time_s=t, gyro_rad_s=gyro, accel_m_s2=accel, truth_wxyz=q,
                     moving=motion.moving(t), name=f'simulated {type(motion).__name__}')
