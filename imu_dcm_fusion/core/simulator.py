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

"""The readings an MPU6050-like IMU (and a magnetometer) would give in a motion.

:func:`ideal_imu` turns a motion of :mod:`imu_dcm_fusion.core.motions` into
noise-free gyro and accelerometer readings; :func:`simulate` adds sensor
errors (:class:`SensorErrors`) and returns a
:class:`~imu_dcm_fusion.core.recording.Recording` with its truth.
:func:`datasheet_board` draws the errors of an uncalibrated MPU6050 within
its datasheet limits, and :class:`Warmup` gives it a die temperature;
:class:`MagneticField` and :func:`datasheet_magnetometer` do the same for
the earth's field and a magnetometer's hard and soft iron.
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.core import quaternion
from imu_dcm_fusion.core.constants import (
    MPU6050_ACCEL_NOISE_DENSITY_M_S2, MPU6050_GYRO_NOISE_DENSITY_RAD_S, STANDARD_GRAVITY_M_S2)
from imu_dcm_fusion.core.recording import Recording
from imu_dcm_fusion.core.settings_error import SettingsError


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
class Warmup:
    """A die temperature that rises exponentially from ``start_c`` by ``rise_c``.

    Attributes
    ----------
    start_c : float
        Temperature at time 0, deg C.
    rise_c : float
        Total rise (negative: cooling), deg C.
    time_constant_s : float
        Time to 63 % of the rise; 0 gives a constant ``start_c``.

    """

    start_c: float = 25.0
    rise_c: float = 0.0
    time_constant_s: float = 0.0

    def temperature_c(self, t_s):
        """Return the temperature at each time in ``t_s``."""
        t = np.asarray(t_s, dtype=float)
        if self.time_constant_s <= 0.0:
            return np.full(t.shape, float(self.start_c))
        return self.start_c + self.rise_c * (1.0 - np.exp(-t / self.time_constant_s))


IDENTITY_MATRIX = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclasses.dataclass(frozen=True)
class SensorErrors:
    """Errors of a simulated IMU.

    The accelerometer reads ``K a + b`` and the gyro ``S omega + o(T)``
    with ``o(T) = o + k (T - T_ref)``, both plus white noise (the model of
    :mod:`imu_dcm_fusion.core.sensor_model`, but ``K`` may be any matrix here).

    Attributes
    ----------
    gyro_noise_density_rad_s : float
        White rate noise, rad/s/sqrt(Hz).
    accel_noise_density_m_s2 : float
        White acceleration noise, m/s^2/sqrt(Hz).
    gyro_bias_rad_s : tuple of float
        Zero-rate offset ``o`` per axis at ``gyro_reference_temperature_c``.
    gyro_temperature_slope_rad_s_per_c : tuple of float
        ``k``: change of the offset per deg C.
    gyro_reference_temperature_c : float
        ``T_ref``.
    gyro_scale : tuple of float
        Diagonal of ``S``.
    accel_bias_m_s2 : tuple of float
        Zero-g offset ``b``.
    accel_matrix : tuple of tuple
        ``K``, scale on the diagonal and cross-axis coupling off it.
    accel_full_scale_m_s2 : float
        Accelerometer readings are clipped to +-this (the chip's range);
        0 = no clipping.
    temperature : Warmup or None
        Die temperature; None records none.

    Per-sample standard deviations are ``density * sqrt(rate / 2)``: white
    noise over the band up to Nyquist.
    """

    gyro_noise_density_rad_s: float = MPU6050_GYRO_NOISE_DENSITY_RAD_S
    accel_noise_density_m_s2: float = MPU6050_ACCEL_NOISE_DENSITY_M_S2
    gyro_bias_rad_s: tuple = (0.0, 0.0, 0.0)
    gyro_temperature_slope_rad_s_per_c: tuple = (0.0, 0.0, 0.0)
    gyro_reference_temperature_c: float = 25.0
    gyro_scale: tuple = (1.0, 1.0, 1.0)
    accel_bias_m_s2: tuple = (0.0, 0.0, 0.0)
    accel_matrix: tuple = IDENTITY_MATRIX
    accel_full_scale_m_s2: float = 0.0
    temperature: Warmup = None


# MPU-6000/MPU-6050 product specification rev. 3.4, accelerometer: zero-g
# output +-50 mg on x and y, +-80 mg on z; sensitivity tolerance +-3 %;
# cross-axis sensitivity +-2 %.  Gyro: sensitivity tolerance +-3 %.
DATASHEET_ACCEL_BIAS_M_S2 = tuple(STANDARD_GRAVITY_M_S2 * np.array([0.050, 0.050, 0.080]))
DATASHEET_ACCEL_SCALE = 0.03
DATASHEET_ACCEL_CROSS_AXIS = 0.02
DATASHEET_GYRO_SCALE = 0.03


def datasheet_board(rng, gyro_bias_bound_rad_s=math.radians(3.0), symmetric=True, **changes):
    """Draw the errors of an uncalibrated MPU6050, uniform within the datasheet limits.

    Parameters
    ----------
    rng : numpy.random.Generator
    gyro_bias_bound_rad_s : float
        Bound of the gyro offset per axis (the datasheet allows 20 deg/s;
        a few deg/s is typical).
    symmetric : bool
        True draws the cross-axis coupling as a symmetric matrix: the part
        a gravity calibration can learn (see
        :mod:`imu_dcm_fusion.core.sensor_model`).  False draws every
        off-diagonal entry on its own, which adds a small rotation of the
        accelerometer against the gyro.
    **changes
        :class:`SensorErrors` fields to set instead of drawing them
        (temperature, noise, a given gyro offset, ...).

    Returns
    -------
    SensorErrors

    """
    cross = rng.uniform(-DATASHEET_ACCEL_CROSS_AXIS, DATASHEET_ACCEL_CROSS_AXIS, (3, 3))
    if symmetric:
        cross = np.triu(cross, 1) + np.triu(cross, 1).T
    np.fill_diagonal(cross, rng.uniform(-DATASHEET_ACCEL_SCALE, DATASHEET_ACCEL_SCALE, 3))
    matrix = np.eye(3) + cross
    fields = dict(
        accel_bias_m_s2=tuple(rng.uniform(-1.0, 1.0, 3) * DATASHEET_ACCEL_BIAS_M_S2),
        accel_matrix=tuple(map(tuple, matrix)),
        gyro_bias_rad_s=tuple(rng.uniform(-gyro_bias_bound_rad_s, gyro_bias_bound_rad_s, 3)),
        gyro_scale=tuple(1.0 + rng.uniform(-DATASHEET_GYRO_SCALE, DATASHEET_GYRO_SCALE, 3)),
    )
    fields.update(changes)
    return SensorErrors(**fields)


@dataclasses.dataclass(frozen=True)
class MagneticField:
    """The magnetic field at the simulated sensor, and the magnetometer's errors.

    The magnetometer reads ``A (R^T f(t)) + h`` plus white noise, with
    ``f`` the earth-frame field and its disturbances, ``R`` the truth
    (body->ENU), ``A`` the soft iron and ``h`` the hard iron.

    Attributes
    ----------
    norm_t : float
        Norm of the earth's field, T (25-65 uT on the earth's surface).
    dip_rad : float
        Inclination below the horizontal, rad (positive: down, as north of
        the magnetic equator).
    declination_rad : float
        Azimuth of the horizontal part east of the world's north (+y), rad.
    hard_iron_t : tuple of float
        ``h``, T, body frame.
    soft_iron : tuple of tuple
        ``A``.
    noise_t : float
        Per-sample standard deviation of the white noise, T.
    disturbances : tuple
        ``(start_s, end_s, (x, y, z))``: an earth-frame field in T added
        over ``[start_s, end_s)`` (a magnet nearby, a steel door).

    """

    norm_t: float = 50e-6
    dip_rad: float = math.radians(60.0)
    declination_rad: float = 0.0
    hard_iron_t: tuple = (0.0, 0.0, 0.0)
    soft_iron: tuple = IDENTITY_MATRIX
    noise_t: float = 0.2e-6
    disturbances: tuple = ()

    def earth_field_t(self):
        """Return the undisturbed earth-frame field, T, shape (3,)."""
        horizontal = self.norm_t * math.cos(self.dip_rad)
        return np.array([horizontal * math.sin(self.declination_rad),
                         horizontal * math.cos(self.declination_rad),
                         -self.norm_t * math.sin(self.dip_rad)])

    def world_t(self, t_s):
        """Return the earth-frame field with its disturbances at each time, T, (N, 3)."""
        t = np.asarray(t_s, dtype=float)
        field = np.broadcast_to(self.earth_field_t(), (len(t), 3)).copy()
        for start_s, end_s, vector in self.disturbances:
            field[(t >= start_s) & (t < end_s)] += np.asarray(vector, dtype=float)
        return field


def ideal_magnetometer(q_wxyz, field_world_t):
    """Error-free magnetometer readings: the earth-frame field in the body frame, ``R^T f``."""
    return quaternion.rotate(quaternion.conjugate(q_wxyz), field_world_t)


def magnetometer_readings(field, body_t, rng):
    """Return what a board reads of body-frame fields ``body_t`` (N, 3): ``A f + h`` + noise.

    ``A``, ``h`` and the noise are ``field``'s (a :class:`MagneticField`).
    """
    return (np.asarray(body_t, dtype=float) @ np.asarray(field.soft_iron, dtype=float).T
            + np.asarray(field.hard_iron_t) + rng.normal(0.0, field.noise_t, np.shape(body_t)))


# Magnetometers on a board: the parts' sensitivity tolerances (HMC5883L
# datasheet rev. E: gain tolerance +-5 %; the AK8963's per-axis sensitivity
# adjustment leaves a few %) and the hard and soft iron of the board around
# them, which no datasheet bounds: parts within a few centimetres (a buzzer,
# a battery clip, screws) give tens of microtesla.  An envelope, not a
# datasheet figure: offsets up to 60 uT per axis (more than the 25-65 uT of
# the field itself), principal scales within 8 %, symmetric coupling 4 %.
BOARD_MAG_OFFSET_T = 60e-6
BOARD_MAG_SCALE = 0.08
BOARD_MAG_CROSS_AXIS = 0.04
MAG_NOISE_T = {'ak8963': 0.3e-6, 'hmc5883l': 0.2e-6, 'qmc5883l': 0.2e-6}
"""Rms noise per axis of each part, tesla (as the device profiles give it)."""


def datasheet_magnetometer(rng, part='ak8963', **changes):
    """Draw the hard and soft iron of a magnetometer board, uniform within the envelope above.

    Parameters
    ----------
    rng : numpy.random.Generator
    part : str
        A key of :data:`MAG_NOISE_T`: the noise.
    **changes
        Other :class:`MagneticField` fields (the field's norm and dip, ...).

    Returns
    -------
    MagneticField
        With a symmetric soft iron (what a field calibration can learn).

    """
    if part not in MAG_NOISE_T:
        raise ValueError(f'part must be one of {", ".join(MAG_NOISE_T)}, got {part!r}')
    cross = np.triu(rng.uniform(-BOARD_MAG_CROSS_AXIS, BOARD_MAG_CROSS_AXIS, (3, 3)), 1)
    matrix = np.eye(3) + cross + cross.T
    matrix[np.diag_indices(3)] += rng.uniform(-BOARD_MAG_SCALE, BOARD_MAG_SCALE, 3)
    return MagneticField(**{
        'hard_iron_t': tuple(rng.uniform(-BOARD_MAG_OFFSET_T, BOARD_MAG_OFFSET_T, 3)),
        'soft_iron': tuple(map(tuple, matrix)), 'noise_t': MAG_NOISE_T[part], **changes})


def simulate(motion, rate_hz, duration_s, errors=SensorErrors(), seed=0, field=None):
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
    field : MagneticField or None
        A magnetometer sampled with the IMU; None records none (and draws
        the same gyro and accelerometer noise as with one).

    Returns
    -------
    Recording
        With ``truth_wxyz`` and ``moving`` filled in, ``temperature_c``
        where ``errors.temperature`` is set and ``mag_t`` where ``field``
        is.

    """
    if rate_hz <= 0 or duration_s <= 0:
        raise SettingsError('rate_hz and duration_s must be positive')
    dt_s = 1.0 / rate_hz
    t = np.arange(int(round(duration_s * rate_hz))) * dt_s
    q, gyro, accel = ideal_imu(motion, t, dt_s)
    rng = np.random.default_rng(seed)
    band = math.sqrt(rate_hz / 2.0)
    temperature = None if errors.temperature is None else errors.temperature.temperature_c(t)
    offset = np.broadcast_to(np.asarray(errors.gyro_bias_rad_s, dtype=float), gyro.shape)
    if temperature is not None:
        offset = offset + np.multiply.outer(temperature - errors.gyro_reference_temperature_c,
                                            errors.gyro_temperature_slope_rad_s_per_c)
    gyro = (gyro * np.asarray(errors.gyro_scale) + offset
            + rng.normal(0.0, errors.gyro_noise_density_rad_s * band, gyro.shape))
    accel = (accel @ np.asarray(errors.accel_matrix, dtype=float).T
             + np.asarray(errors.accel_bias_m_s2)
             + rng.normal(0.0, errors.accel_noise_density_m_s2 * band, accel.shape))
    if errors.accel_full_scale_m_s2 > 0.0:
        accel = np.clip(accel, -errors.accel_full_scale_m_s2, errors.accel_full_scale_m_s2)
    mag = None
    if field is not None:
        mag = magnetometer_readings(field, ideal_magnetometer(q, field.world_t(t)), rng)
    return Recording(time_s=t, gyro_rad_s=gyro, accel_m_s2=accel, truth_wxyz=q,
                     moving=motion.moving(t), temperature_c=temperature,
                     name=f'simulated {type(motion).__name__}', mag_t=mag)
