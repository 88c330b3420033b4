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

"""The gyro's offset from the rests, and its scale and axes from the turns between them.

:func:`fit_gyro` takes the offset at rest and, where the rests span enough
die temperature, its slope against temperature.  :func:`fit_turns` fits
the gyro's per-axis scale and the rotation of the accelerometer's axes
against the gyro's: integrated, the calibrated rates must turn the
gravity direction of one rest into that of the next (:func:`turns`).
Only the tilt of each turn shows in gravity, so the turns must tilt the
board about each axis (turning it from face to face does).
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.calibration.accel_fit import SYMMETRIC_INDEX
from imu_dcm_fusion.calibration.calibration_settings import CalibrationSettings
from imu_dcm_fusion.core import quaternion, sensor_model


@dataclasses.dataclass(frozen=True)
class GyroFit:
    """Result of :func:`fit_gyro`: offset at ``reference_c``, slope, spread of the rests."""

    offset_rad_s: np.ndarray
    slope_rad_s_per_c: np.ndarray
    reference_c: float
    temperature_span_c: float
    spread_rad_s: np.ndarray


def fit_gyro(rests, settings=CalibrationSettings()):
    """Fit the gyro offset of the rests, linear in die temperature where they span enough of it.

    Parameters
    ----------
    rests : sequence of Rest
    settings : CalibrationSettings

    Returns
    -------
    GyroFit
        Weighted by samples; ``slope_rad_s_per_c`` is zero when the rests
        have no temperature or span less than ``min_temperature_span_c``.
        ``spread_rad_s`` is the RMS of the rests about the fitted model.

    """
    offsets = np.array([rest.gyro_rad_s for rest in rests])
    weights = np.array([rest.samples for rest in rests], dtype=float)
    temperature = np.array([rest.temperature_c for rest in rests])
    known = np.all(np.isfinite(temperature))
    span = float(np.ptp(temperature)) if known else 0.0
    reference = float(np.average(temperature, weights=weights)) if known else \
        sensor_model.IDENTITY.gyro_reference_temperature_c
    mean = np.average(offsets, axis=0, weights=weights)
    slope = np.zeros(3)
    if known and span >= settings.min_temperature_span_c:
        centred = temperature - reference
        slope = (np.sum(weights[:, None] * centred[:, None] * (offsets - mean), axis=0)
                 / np.sum(weights * centred ** 2))
    model = mean + np.outer(temperature - reference if known else np.zeros(len(rests)), slope)
    spread = np.sqrt(np.average((offsets - model) ** 2, axis=0, weights=weights))
    return GyroFit(offset_rad_s=mean, slope_rad_s_per_c=slope, reference_c=reference,
                   temperature_span_c=span, spread_rad_s=spread)


@dataclasses.dataclass(frozen=True)
class Turn:
    """The samples between two rests and the raw accelerometer means of both rests."""

    gyro_rad_s: np.ndarray
    dt_s: np.ndarray
    temperature_c: np.ndarray
    accel_before_m_s2: np.ndarray
    accel_after_m_s2: np.ndarray
    sigma_rad: float


def turns(rec, rests, settings=CalibrationSettings()):
    """Return the :class:`Turn` between each two consecutive rests of one recording.

    Parameters
    ----------
    rec : Recording
    rests : sequence of Rest
        Of ``rec``, in time order (as :func:`find_rest` gives them).
    settings : CalibrationSettings

    Returns
    -------
    found : list of Turn
    with_lost_samples : int
        Turns left out for a step longer than ``max_turn_step_periods``.

    """
    time_s = np.asarray(rec.time_s, dtype=float)
    dt_s = np.diff(time_s, prepend=time_s[0])
    longest_step_s = settings.max_turn_step_periods * (
        float(np.median(dt_s[1:])) if len(dt_s) > 1 else math.inf)
    temperature = getattr(rec, 'temperature_c', None)
    found, with_lost_samples = [], 0
    for before, after in zip(rests, rests[1:]):
        if time_s[after.start] - time_s[before.stop - 1] > settings.max_turn_s:
            continue
        # Sample k holds the rate over (t[k-1], t[k]]: from the last sample of
        # one rest to the first of the next.
        span = slice(before.stop, after.start + 1)
        if np.max(dt_s[span]) > longest_step_s:
            with_lost_samples += 1
            continue
        noise = math.hypot(before.accel_sigma_m_s2, after.accel_sigma_m_s2,
                           settings.pose_noise_floor_m_s2)
        found.append(Turn(
            gyro_rad_s=np.asarray(rec.gyro_rad_s[span], dtype=float), dt_s=dt_s[span],
            temperature_c=None if temperature is None else temperature[span],
            accel_before_m_s2=before.accel_m_s2, accel_after_m_s2=after.accel_m_s2,
            sigma_rad=noise / settings.gravity_m_s2))
    return found, with_lost_samples


def _ordered_product(q):
    """Hamilton product ``q[0] ⊗ q[1] ⊗ ...``, by halving (the product is associative)."""
    while len(q) > 1:
        if len(q) % 2:
            q = np.concatenate([q, [quaternion.IDENTITY]])
        q = quaternion.multiply(q[0::2], q[1::2])
    return q[0]


def _accel_inverse(x, model):
    """Return ``K^-1`` of ``model`` with the cross-axis terms in ``x[6:]``, if any, added."""
    inverse = np.linalg.inv(model.accel_matrix)
    for (j, k), value in zip(SYMMETRIC_INDEX[3:], x[6:]):
        inverse[j, k] += value
        inverse[k, j] += value
    return inverse


def _turn_residuals(x, turn_list, model):
    """Return measured minus predicted gravity direction after each turn, in sigmas.

    ``x`` is the gyro scale (3), the rotation vector (3) of ``R``, which
    takes the accelerometer's calibrated axes to the gyro's, and optionally
    three cross-axis terms of ``K^-1`` added to ``model``'s.
    """
    scale, alignment = x[:3], quaternion.rotation_matrix(quaternion.from_rotation_vector(x[3:6]))
    inverse = _accel_inverse(x, model)
    out = []
    for turn in turn_list:
        rate = (turn.gyro_rad_s - model.gyro_offset(turn.temperature_c)) / scale
        # Eq. 8's increment, exact: q(t + dt) = q(t) ⊗ exp(omega dt / 2).
        step = _ordered_product(quaternion.from_rotation_vector(rate * turn.dt_s[:, None]))
        up = [alignment @ inverse @ (accel - model.accel_bias_m_s2)
              for accel in (turn.accel_before_m_s2, turn.accel_after_m_s2)]
        up = [u / np.linalg.norm(u) for u in up]
        predicted = quaternion.rotate(quaternion.conjugate(step), up[0])
        out.append((up[1] - predicted) / turn.sigma_rad)
    return np.concatenate(out) if out else np.zeros(0)


@dataclasses.dataclass(frozen=True)
class TurnFit:
    """Result of :func:`fit_turns`.

    Attributes
    ----------
    gyro_scale, gyro_scale_std : numpy.ndarray, shape (3,)
    alignment_rad : numpy.ndarray, shape (3,)
        Rotation vector of ``R``: the accelerometer's calibrated axes in the
        gyro's.
    alignment_std_rad : numpy.ndarray, shape (3,)
        Its standard deviation.
    accel_inverse : numpy.ndarray, shape (3, 3)
        ``K^-1`` without the rotation: the model's, with the cross-axis
        terms from the turns where they were fitted.
    cross_axis_std : numpy.ndarray, shape (3,) or None
        Standard deviations of those terms; None where not fitted.
    turns : int
    residual_rms_rad : float

    """

    gyro_scale: np.ndarray
    gyro_scale_std: np.ndarray
    alignment_rad: np.ndarray
    alignment_std_rad: np.ndarray
    accel_inverse: np.ndarray
    cross_axis_std: np.ndarray

    @property
    def alignment(self):
        """Return ``R`` as a matrix."""
        return quaternion.rotation_matrix(quaternion.from_rotation_vector(self.alignment_rad))
    turns: int
    residual_rms_rad: float


def fit_turns(turn_list, model, cross_axis=False, iterations=10):
    """Fit the gyro scale and the accelerometer's alignment to the gyro from the turns.

    Integrated with the scale, the gyro must turn the gravity direction of
    one rest into that of the next, both seen through the rotation ``R``
    from the accelerometer's calibrated axes to the gyro's.  Gravity alone
    cannot see ``R`` (see :mod:`imu_dcm_fusion.core.sensor_model`); the turns
    can.  Gauss-Newton with a numerical Jacobian; the rates are
    ``(omega_raw - o(T)) / S`` with the offset of ``model``.

    Parameters
    ----------
    turn_list : sequence of Turn
    model : SensorModel
        Gives the gyro offset and the accelerometer's bias and ``K``.
    cross_axis : bool
        Also fit the three cross-axis terms of ``K^-1``: the directions
        the turns show also tell them, where too few poses for gravity
        alone left them out (six faces).
    iterations : int

    Returns
    -------
    TurnFit
        Standard deviations are infinite where the turns cannot tell.

    """
    x = np.concatenate([np.ones(3), np.zeros(6 if cross_axis else 3)])
    step_size = 1e-6
    for _ in range(iterations):
        r = _turn_residuals(x, turn_list, model)
        jac = np.column_stack([
            (_turn_residuals(x + step_size * np.eye(len(x))[k], turn_list, model) - r)
            / step_size for k in range(len(x))])
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]
        x = x + step
        if np.max(np.abs(step)) < 1e-9:
            break
    r = _turn_residuals(x, turn_list, model)
    normal = jac.T @ jac
    std = np.full(len(x), np.inf) if np.linalg.cond(normal) > 1e12 else \
        np.sqrt(np.diag(np.linalg.inv(normal)))
    sigmas = np.repeat([turn.sigma_rad for turn in turn_list], 3)
    return TurnFit(gyro_scale=x[:3], gyro_scale_std=std[:3], alignment_rad=x[3:6],
                   alignment_std_rad=std[3:6], accel_inverse=_accel_inverse(x, model),
                   cross_axis_std=std[6:] if cross_axis else None, turns=len(turn_list),
                   residual_rms_rad=float(np.sqrt(np.mean((r * sigmas) ** 2))))
