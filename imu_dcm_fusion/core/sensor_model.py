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

"""Calibration of the raw samples before the filter: accelerometer, gyro and magnetometer.

The accelerometer reads ``a_raw = K a + b``: a zero-g offset ``b`` and a
matrix ``K`` of scale (diagonal) and cross-axis coupling (off-diagonal).
The calibrated specific force is ``a = K^-1 (a_raw - b)``; the filter's
gravity direction (Eq. 11) is taken from it.

Gravity at rest only constrains the length of ``K^-1 (a_raw - b)``, which a
rotation does not change: ``K`` and ``K R`` explain every rest pose
equally well, so of a general ``K``'s nine entries only six can be learnt
from gravity.  Every invertible ``K`` with a positive determinant is
``P R^T`` with ``P`` symmetric positive definite and ``R`` a rotation
(polar decomposition), so the calibration fits the **symmetric** ``P``
from the rests: it loses nothing gravity could show, and the calibrated
axes it leaves are the orthonormal frame closest to the sensing axes.  The
rotation ``R``, the accelerometer's alignment to the gyro, is invisible to
gravity; the turns between the rests show it to the gyro (see
:func:`imu_dcm_fusion.calibration.gyro_fit.fit_turns`), and ``K = P R^T`` then holds
both.  A rotation of the whole chip against the board is a mounting error
that neither sensor can see.

The gyro reads ``omega_raw = S omega + o(T)`` with per-axis scale ``S``
(diagonal) and an offset that is linear in the die temperature ``T``:
``o(T) = o_ref + k (T - T_ref)``.  The calibrated rate is
``omega = S^-1 (omega_raw - o(T))``; the filter's own offset (Eq. 10) then
removes what is left.

The magnetometer reads ``m_raw = S m + o``: a hard iron ``o`` (the chip's
offset and the magnetised parts turning with the board) and a soft iron
``S`` (sensitivity, cross-axis coupling, the field bent by soft magnetic
parts nearby).  The calibrated field is ``m = S^-1 (m_raw - o)``.  As with
the accelerometer, the field's length can show only a symmetric ``S``
(:mod:`imu_dcm_fusion.calibration.magnetometer` fits it, with ``det S = 1``).

The models are plain values (:class:`SensorModel`); :func:`to_params` and
:func:`from_params` map them to and from the ROS 2 parameter names in
:data:`PARAMETERS`, which the node loads and ``calibrate`` writes.
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.core.settings_error import SettingsError

PREFIX = 'calibration.'
PARAMETERS = {
    'calibration.accel_bias_m_s2': 'accelerometer zero-g offset b, sensor frame, m/s^2 (3)',
    'calibration.accel_matrix': 'accelerometer scale, cross-axis and alignment matrix K, '
                                'row by row (9); a = K^-1 (a_raw - b)',
    'calibration.gyro_offset_rad_s': 'gyro offset o_ref at the reference temperature, rad/s (3)',
    'calibration.gyro_temperature_slope_rad_s_per_c': 'change of the gyro offset per deg C of '
                                                      'die temperature, rad/s/C (3)',
    'calibration.gyro_reference_temperature_c': 'die temperature T_ref of gyro_offset_rad_s, C',
    'calibration.gyro_scale': 'gyro per-axis scale S (3); omega = (omega_raw - o(T)) / S',
    'calibration.mag_offset_t': 'magnetometer hard iron o, sensor frame, tesla (3)',
    'calibration.mag_matrix': 'magnetometer soft iron S, symmetric, row by row (9); '
                              'm = S^-1 (m_raw - o)',
}
"""Parameter names of a sensor model and what each holds."""

# A K whose entries are further from the identity is no MPU6050 accelerometer
# (datasheet: sensitivity within 3 %, cross-axis within 2 %): a typo or a
# file for another sensor.
MAX_MATRIX_DEVIATION = 0.3
# Every principal scale of a magnetometer's soft iron within 1 +- this: beyond
# it the field was not the earth's (a magnet at the board) or not in one unit.
MAX_MAG_MATRIX_DEVIATION = 0.5
# A hard iron beyond this is in another unit than tesla (the parts' ranges
# end at 0.8 to 4.9 mT).
MAX_MAG_OFFSET_T = 0.005
# Rounding in a parameter file may leave a symmetric matrix this far from it.
MAG_SYMMETRY_TOLERANCE = 1e-6


def _vector(name, value, length=3):
    try:
        array = None if isinstance(value, str) else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != (length,) or not np.all(np.isfinite(array)):
        raise SettingsError(f'{name} must be {length} finite numbers, got {value!r}')
    return array


def _ravel(value):
    try:
        return np.ravel(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        return value


@dataclasses.dataclass(frozen=True, eq=False)
class SensorModel:
    """Accelerometer and gyro calibration, validated on construction.

    Attributes
    ----------
    accel_bias_m_s2 : numpy.ndarray, shape (3,)
        ``b``.
    accel_matrix : numpy.ndarray, shape (3, 3)
        ``K``, within :data:`MAX_MATRIX_DEVIATION` of the identity in every
        entry.
    gyro_offset_rad_s : numpy.ndarray, shape (3,)
        ``o_ref``.
    gyro_temperature_slope_rad_s_per_c : numpy.ndarray, shape (3,)
        ``k``.
    gyro_reference_temperature_c : float
        ``T_ref``.
    gyro_scale : numpy.ndarray, shape (3,)
        Diagonal of ``S``, each within 0.5 to 2.
    mag_offset_t : numpy.ndarray, shape (3,)
        Magnetometer hard iron ``o``, tesla, each within
        :data:`MAX_MAG_OFFSET_T`.
    mag_matrix : numpy.ndarray, shape (3, 3)
        Magnetometer soft iron ``S``: symmetric, its eigenvalues within
        :data:`MAX_MAG_MATRIX_DEVIATION` of 1.

    Raises
    ------
    SettingsError
        Naming the field that is malformed or out of range.

    """

    accel_bias_m_s2: np.ndarray = (0.0, 0.0, 0.0)
    accel_matrix: np.ndarray = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    gyro_offset_rad_s: np.ndarray = (0.0, 0.0, 0.0)
    gyro_temperature_slope_rad_s_per_c: np.ndarray = (0.0, 0.0, 0.0)
    gyro_reference_temperature_c: float = 25.0
    gyro_scale: np.ndarray = (1.0, 1.0, 1.0)
    mag_offset_t: np.ndarray = (0.0, 0.0, 0.0)
    mag_matrix: np.ndarray = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def __post_init__(self):
        """Validate and store every field as a read-only array."""
        fields = {
            'accel_bias_m_s2': _vector('accel_bias_m_s2', self.accel_bias_m_s2),
            'accel_matrix': _vector('accel_matrix', _ravel(self.accel_matrix), 9).reshape(3, 3),
            'gyro_offset_rad_s': _vector('gyro_offset_rad_s', self.gyro_offset_rad_s),
            'gyro_temperature_slope_rad_s_per_c': _vector(
                'gyro_temperature_slope_rad_s_per_c', self.gyro_temperature_slope_rad_s_per_c),
            'gyro_scale': _vector('gyro_scale', self.gyro_scale),
            'mag_offset_t': _vector('mag_offset_t', self.mag_offset_t),
            'mag_matrix': _vector('mag_matrix', _ravel(self.mag_matrix), 9).reshape(3, 3),
        }
        matrix = fields['accel_matrix']
        if np.max(np.abs(matrix - np.eye(3))) > MAX_MATRIX_DEVIATION:
            raise SettingsError(f'accel_matrix must be within {MAX_MATRIX_DEVIATION} of the '
                                f'identity in every entry, got {matrix.tolist()}')
        if np.any(fields['gyro_scale'] < 0.5) or np.any(fields['gyro_scale'] > 2.0):
            raise SettingsError(f'gyro_scale must be within 0.5 and 2, got '
                                f'{fields["gyro_scale"].tolist()}')
        if np.max(np.abs(fields['mag_offset_t'])) > MAX_MAG_OFFSET_T:
            raise SettingsError(f'mag_offset_t must be in tesla, within {MAX_MAG_OFFSET_T} T on '
                                f'each axis, got {fields["mag_offset_t"].tolist()}')
        soft = fields['mag_matrix']
        if np.max(np.abs(soft - soft.T)) > MAG_SYMMETRY_TOLERANCE:
            raise SettingsError(f'mag_matrix must be symmetric, got {soft.tolist()}')
        # Held exactly symmetric: its eigenvalues are then real.
        soft = fields['mag_matrix'] = (soft + soft.T) / 2.0
        scales = np.linalg.eigvalsh(soft)
        if np.any(np.abs(scales - 1.0) > MAX_MAG_MATRIX_DEVIATION):
            raise SettingsError(f'mag_matrix must have its eigenvalues within '
                                f'{MAX_MAG_MATRIX_DEVIATION} of 1, got {soft.tolist()} '
                                f'(eigenvalues {np.round(scales, 4).tolist()})')
        reference = self.gyro_reference_temperature_c
        if isinstance(reference, bool) or not isinstance(reference, (int, float)) \
                or not math.isfinite(reference):
            raise SettingsError(f'gyro_reference_temperature_c must be a finite number, '
                                f'got {reference!r}')
        fields['gyro_reference_temperature_c'] = float(reference)
        for name, value in fields.items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)
        # K^-1 once: every sample needs it.
        object.__setattr__(self, '_accel_inverse', np.linalg.inv(matrix))
        object.__setattr__(self, '_mag_inverse', np.linalg.inv(soft))

    @property
    def is_identity(self):
        """Tell whether the model leaves every sample as it is."""
        return (not np.any(self.accel_bias_m_s2) and np.array_equal(self.accel_matrix, np.eye(3))
                and not np.any(self.gyro_offset_rad_s)
                and not np.any(self.gyro_temperature_slope_rad_s_per_c)
                and np.array_equal(self.gyro_scale, np.ones(3)) and not self.has_mag_model)

    @property
    def has_mag_model(self):
        """Tell whether the magnetometer calibration changes a field sample."""
        return bool(np.any(self.mag_offset_t)) or not np.array_equal(self.mag_matrix, np.eye(3))

    @property
    def has_temperature_model(self):
        """Tell whether the gyro offset depends on the die temperature."""
        return bool(np.any(self.gyro_temperature_slope_rad_s_per_c))

    def replace(self, **changes):
        """Return a copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)

    def accel(self, accel_raw_m_s2):
        """Return calibrated specific force ``K^-1 (a_raw - b)`` for (3,) or (N, 3) samples."""
        raw = np.asarray(accel_raw_m_s2, dtype=float)
        return (raw - self.accel_bias_m_s2) @ self._accel_inverse.T

    def gyro_offset(self, temperature_c=None):
        """Return the gyro offset ``o(T)``, rad/s.

        Parameters
        ----------
        temperature_c : float, numpy.ndarray (N,) or None
            Die temperature; None (no temperature known) gives ``o_ref``.
            Non-finite temperatures also give ``o_ref``.

        Returns
        -------
        numpy.ndarray
            Shape (3,) for a scalar or None, (N, 3) for an array.

        """
        if temperature_c is None:
            return self.gyro_offset_rad_s.copy()
        temperature = np.asarray(temperature_c, dtype=float)
        change = np.where(np.isfinite(temperature),
                          temperature - self.gyro_reference_temperature_c, 0.0)
        return self.gyro_offset_rad_s + np.multiply.outer(
            change, self.gyro_temperature_slope_rad_s_per_c)

    def gyro(self, gyro_raw_rad_s, temperature_c=None):
        """Return calibrated rates ``S^-1 (omega_raw - o(T))`` for (3,) or (N, 3) samples."""
        raw = np.asarray(gyro_raw_rad_s, dtype=float)
        return (raw - self.gyro_offset(temperature_c)) / self.gyro_scale

    def mag(self, field_raw_t):
        """Return the calibrated field ``S^-1 (m_raw - o)`` for (3,) or (N, 3) samples, tesla.

        Rows of NaN (no field sample at that IMU sample) stay NaN.
        """
        raw = np.asarray(field_raw_t, dtype=float)
        return (raw - self.mag_offset_t) @ self._mag_inverse.T


IDENTITY = SensorModel()
"""The model that changes nothing (an ideal, or not yet calibrated, sensor)."""


def apply(recording, model):
    """Return a copy of a recording with calibrated gyro, accelerometer and field samples.

    Parameters
    ----------
    recording : Recording
        Its ``temperature_c`` attribute, where it has one that is not
        None, drives the gyro offset's temperature model.
    model : SensorModel

    Returns
    -------
    Recording
        Of the same class, every other field as it was.

    """
    temperature = getattr(recording, 'temperature_c', None)
    changes = {'gyro_rad_s': model.gyro(recording.gyro_rad_s, temperature),
               'accel_m_s2': model.accel(recording.accel_m_s2)}
    if recording.mag_t is not None:
        changes['mag_t'] = model.mag(recording.mag_t)
    return dataclasses.replace(recording, **changes)


def to_params(model):
    """Return ``{parameter name: value}`` of a model, lists of floats for vectors."""
    return {
        'calibration.accel_bias_m_s2': [float(v) for v in model.accel_bias_m_s2],
        'calibration.accel_matrix': [float(v) for v in model.accel_matrix.ravel()],
        'calibration.gyro_offset_rad_s': [float(v) for v in model.gyro_offset_rad_s],
        'calibration.gyro_temperature_slope_rad_s_per_c':
            [float(v) for v in model.gyro_temperature_slope_rad_s_per_c],
        'calibration.gyro_reference_temperature_c': float(model.gyro_reference_temperature_c),
        'calibration.gyro_scale': [float(v) for v in model.gyro_scale],
        'calibration.mag_offset_t': [float(v) for v in model.mag_offset_t],
        'calibration.mag_matrix': [float(v) for v in model.mag_matrix.ravel()],
    }


def from_params(params, base=IDENTITY):
    """Build a model from flat parameter names; names not given keep ``base``'s values.

    Parameters
    ----------
    params : dict
        ``{name: value}``; names outside :data:`PARAMETERS` are ignored
        (the caller decides what else they are).
    base : SensorModel

    Returns
    -------
    SensorModel

    Raises
    ------
    SettingsError
        If a value is malformed, naming the parameter.

    """
    changes = {}
    for name, value in params.items():
        if name in PARAMETERS:
            changes[name[len(PREFIX):]] = value
    try:
        return base.replace(**changes)
    except ValueError as error:
        raise SettingsError(f'calibration parameters: {error}') from None
