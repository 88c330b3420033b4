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

"""The accelerometer's bias and gain matrix, fitted so that every pose reads gravity.

:func:`fit_accel` fits the model of :mod:`imu_dcm_fusion.core.sensor_model`,
``a = K^-1 (a_raw - b)`` with ``K`` symmetric: a Levenberg-Marquardt fit
with Huber weights, so that one pose that was not still does not pull the
rest.  Each parameter's standard deviation from the fit's Jacobian says
whether the poses support it (:meth:`AccelFit.supported`,
:func:`supported_before_fit`).
"""

import dataclasses

import numpy as np

from imu_dcm_fusion.calibration.calibration_settings import (
    CalibrationError, CalibrationSettings, FULL, MG_M_S2)
from imu_dcm_fusion.core import sensor_model


SYMMETRIC_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))


def _unpack(x, kind, cross_axis=(0.0, 0.0, 0.0)):
    """Return ``b`` and ``K^-1`` of the parameters; a diagonal fit holds ``cross_axis``."""
    bias = x[:3]
    inverse = np.diag(x[3:6])
    for (j, k), value in zip(SYMMETRIC_INDEX[3:], x[6:9] if kind == FULL else cross_axis):
        inverse[j, k] = inverse[k, j] = value
    return bias, inverse


def _residuals_and_jacobian(x, means, gravity_m_s2, kind, cross_axis=(0.0, 0.0, 0.0)):
    """Return the residuals ``|T (m - b)| - g`` of every pose and their Jacobian in ``x``."""
    bias, inverse = _unpack(x, kind, cross_axis)
    d = means - bias
    v = d @ inverse.T
    norm = np.linalg.norm(v, axis=1)
    unit = v / norm[:, None]
    columns = [-(unit @ inverse)]
    columns += [(unit[:, j] * d[:, j])[:, None] for j in range(3)]
    if kind == FULL:
        columns += [(unit[:, j] * d[:, k] + unit[:, k] * d[:, j])[:, None]
                    for j, k in SYMMETRIC_INDEX[3:]]
    return norm - gravity_m_s2, np.hstack(columns)


@dataclasses.dataclass(frozen=True)
class AccelFit:
    """Result of :func:`fit_accel`.

    Attributes
    ----------
    kind : str
        :data:`FULL` or :data:`DIAGONAL`.
    bias_m_s2 : numpy.ndarray, shape (3,)
    matrix : numpy.ndarray, shape (3, 3)
        ``K`` (symmetric).
    bias_std_m_s2 : numpy.ndarray, shape (3,)
        Standard deviation of each bias from the fit's Jacobian and the
        poses' uncertainties.
    matrix_std : numpy.ndarray, shape (3, 3)
        Likewise of each entry of ``K^-1`` (NaN for entries not fitted).
    residuals_m_s2 : numpy.ndarray, shape (P,)
    weights : numpy.ndarray, shape (P,)
    iterations : int

    """

    kind: str
    bias_m_s2: np.ndarray
    matrix: np.ndarray
    bias_std_m_s2: np.ndarray
    matrix_std: np.ndarray
    residuals_m_s2: np.ndarray
    weights: np.ndarray
    iterations: int

    def supported(self, settings):
        """Tell whether every fitted parameter is as certain as ``settings`` asks."""
        fitted = self.matrix_std[np.isfinite(self.matrix_std)]
        return (bool(np.all(self.bias_std_m_s2 <= settings.max_bias_std_m_s2))
                and bool(np.all(fitted <= settings.max_matrix_std)))


HUBER_K = 2.0
"""Residuals beyond this many sigmas get Huber weights (a pose that was not still)."""
MAX_ITERATIONS = 100


def fit_accel(poses, kind=FULL, settings=CalibrationSettings(), cross_axis=(0.0, 0.0, 0.0)):
    """Fit ``b`` and a symmetric ``K`` so that every pose reads gravity.

    Minimises ``sum_i w_i ((|K^-1 (m_i - b)| - g) / sigma_i)^2`` by
    Levenberg-Marquardt, with Huber weights ``w_i`` re-computed from the
    residuals each step (iteratively reweighted least squares).

    Parameters
    ----------
    poses : sequence of Pose
    kind : str
        :data:`FULL` (nine parameters, needs nine poses) or :data:`DIAGONAL`.
    settings : CalibrationSettings
    cross_axis : sequence of 3 float
        The off-diagonal entries ``(0, 1), (1, 2), (0, 2)`` of ``K^-1``
        that a diagonal fit holds (found elsewhere: :func:`fit_turns`).

    Returns
    -------
    AccelFit

    Raises
    ------
    CalibrationError
        If the fit does not converge, or converges to no plausible
        MPU6050 accelerometer.

    """
    means, sigma, x = _start(poses, kind, settings)
    g = settings.gravity_m_s2
    n_params = len(x)
    if len(poses) < n_params:
        raise CalibrationError(f'{len(poses)} poses cannot fit {n_params} parameters')
    damping = 1e-3

    def evaluate(x):
        r, jac = _residuals_and_jacobian(x, means, g, kind, cross_axis)
        z = np.abs(r) / sigma
        w = np.where(z <= HUBER_K, 1.0, HUBER_K / np.maximum(z, 1e-300))
        return r, jac, w, float(np.sum(w * (r / sigma) ** 2))

    r, jac, w, cost = evaluate(x)
    converged = False
    for iteration in range(1, MAX_ITERATIONS + 1):
        a = jac / sigma[:, None] * np.sqrt(w)[:, None]
        rhs = -(a.T @ (r / sigma * np.sqrt(w)))
        normal = a.T @ a
        step = np.linalg.lstsq(normal + damping * np.diag(np.diag(normal) + 1e-12), rhs,
                               rcond=None)[0]
        trial = evaluate(x + step)
        if trial[3] <= cost:
            x, (r, jac, w, cost) = x + step, trial
            damping = max(damping / 10.0, 1e-12)
            if np.max(np.abs(step)) < 1e-12 * max(1.0, np.max(np.abs(x))) or \
                    np.max(np.abs(step[:3])) < 1e-9 and np.max(np.abs(step[3:])) < 1e-12:
                converged = True
                break
        else:
            damping *= 10.0
            if damping > 1e12:
                converged = True  # no step lowers the cost: a minimum
                break
    if not converged:
        raise CalibrationError(
            f'the accelerometer fit did not converge in {MAX_ITERATIONS} iterations: the rests '
            'do not look like one sensor reading gravity; check that the recording is in m/s^2 '
            'and that the board was still in each pose')
    bias, inverse = _unpack(x, kind, cross_axis)
    matrix = np.linalg.inv(inverse)
    if np.max(np.abs(bias)) > 0.25 * g or \
            np.max(np.abs(matrix - np.eye(3))) > sensor_model.MAX_MATRIX_DEVIATION:
        raise CalibrationError(
            f'the accelerometer fit converged to no plausible MPU6050 (bias '
            f'{np.round(bias / MG_M_S2).tolist()} mg, scale {np.round(np.diag(matrix), 3)}): '
            'the rests do not look like one sensor reading gravity; check the units and that '
            'the board was still in each pose')
    bias_std, matrix_std = _parameter_std(jac, sigma / np.sqrt(w))
    return AccelFit(kind=kind, bias_m_s2=bias, matrix=(matrix + matrix.T) / 2.0,
                    bias_std_m_s2=bias_std, matrix_std=matrix_std, residuals_m_s2=r,
                    weights=w, iterations=iteration)


def _start(poses, kind, settings):
    """Return the poses' means and sigmas and the fit's starting point: no bias, one scale."""
    means = np.array([pose.accel_m_s2 for pose in poses], dtype=float)
    sigma = np.array([pose.sigma_m_s2 for pose in poses], dtype=float)
    scale = settings.gravity_m_s2 / np.mean(np.linalg.norm(means, axis=1))
    return means, sigma, np.concatenate([np.zeros(3), np.full(3, scale),
                                         np.zeros(3 if kind == FULL else 0)])


def _parameter_std(jac, sigma):
    """Return the standard deviations of the bias and of ``K^-1``'s entries (linearised)."""
    a = jac / sigma[:, None]
    normal = a.T @ a
    if np.linalg.cond(normal) > 1e14:
        std = np.full(jac.shape[1], np.inf)
    else:
        std = np.sqrt(np.diag(np.linalg.inv(normal)))
    matrix_std = np.full((3, 3), np.nan)
    for (j, k), value in zip(SYMMETRIC_INDEX[:jac.shape[1] - 3], std[3:]):
        matrix_std[j, k] = matrix_std[k, j] = value
    return std[:3], matrix_std


def supported_before_fit(poses, kind, settings=CalibrationSettings()):
    """Tell whether the poses' directions can support a model's parameters at all.

    The uncertainties of :func:`fit_accel`, taken at its starting point:
    they depend on the directions of the poses far more than on the
    parameters, and unlike the fit they exist however poor the coverage.
    """
    means, sigma, x = _start(poses, kind, settings)
    if len(poses) < len(x):
        return False
    jac = _residuals_and_jacobian(x, means, settings.gravity_m_s2, kind)[1]
    bias_std, matrix_std = _parameter_std(jac, sigma)
    fitted = matrix_std[np.isfinite(matrix_std)]
    return bool(np.all(bias_std <= settings.max_bias_std_m_s2)
                and np.all(fitted <= settings.max_matrix_std))
