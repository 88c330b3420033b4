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

"""Sensor calibration from recordings in which the board rests in several poses.

1. :func:`find_rest` finds the segments where the board is still (gyro
   and accelerometer steady over a window) and drops those whose gravity
   direction crept while they lasted.
2. :func:`group_poses` merges rests in the same orientation into poses.
3. :func:`fit_accel` fits the accelerometer model of
   :mod:`imu_dcm_fusion.sensor_model`, ``a = K^-1 (a_raw - b)`` with ``K``
   symmetric, so that every pose reads the local gravity: a Levenberg-
   Marquardt fit with Huber weights, so that one pose that was not still
   does not pull the rest.  With fewer than nine poses, or poses that do
   not tell the cross-axis terms apart, only bias and scale are fitted.
   Each parameter's standard deviation from the fit's Jacobian says
   whether the poses support it.
4. :func:`fit_gyro` takes the gyro offset at rest and, where the rests span
   enough die temperature, its slope against temperature.
5. :func:`fit_turns` fits the gyro's per-axis scale and the rotation of
   the accelerometer's axes against the gyro's to the turns between rests:
   integrated, the calibrated rates must turn the gravity direction of one
   rest into that of the next.  Only the tilt of each turn shows in
   gravity, so the turns must tilt the board about each axis (turning it
   from face to face does).  The accelerometer's ``K`` is then the
   symmetric fit times that rotation.

:func:`calibrate` runs them all and raises :class:`CalibrationError` with
what to do where the data cannot give a calibration; :func:`params_yaml`
writes the ROS 2 parameter file.
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion import quaternion, sensor_model

STANDARD_GRAVITY_M_S2 = 9.80665
MG_M_S2 = STANDARD_GRAVITY_M_S2 / 1000.0

FULL = 'full'
"""Bias, scale and cross-axis terms (nine parameters)."""
DIAGONAL = 'diagonal'
"""Bias and scale only (six parameters)."""

HALF_AXES = (('+x', (1, 0, 0)), ('-x', (-1, 0, 0)), ('+y', (0, 1, 0)), ('-y', (0, -1, 0)),
             ('+z', (0, 0, 1)), ('-z', (0, 0, -1)))


class CalibrationError(ValueError):
    """The data cannot give a calibration; the message says why and what to do."""


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f'{name} must be a positive number, got {value!r}')


@dataclasses.dataclass(frozen=True)
class CalibrationSettings:
    """How rests are found and what the fit accepts, validated on construction.

    Attributes
    ----------
    rest_window_s : float
        Window of the steadiness test.
    rest_gyro_std_rad_s : float
        At rest the gyro's standard deviation over the window is below this
        on every axis.
    rest_accel_std_m_s2 : float
        Likewise the accelerometer's.
    rest_min_s : float
        Shortest rest that counts, after trimming.
    rest_trim_s : float
        Cut from both ends of a rest (the hand letting go, the next lift).
    rest_max_creep_rad : float
        A rest whose gravity direction moves more than this between its
        first and last quarter was not still and is dropped.
    pose_separation_rad : float
        Rests closer than this in gravity direction are one pose.
    min_poses : int
        Fewer distinct poses is an error.
    gravity_m_s2 : float
        Local gravity; the scale is relative to it (it varies by 0.5 %
        over the earth).
    accel_full_scale_m_s2 : float
        A rest sample at or beyond this on any axis is saturated.
    pose_noise_floor_m_s2 : float
        Least uncertainty of a pose's mean, for what no noise figure shows
        (vibration, a table that is not still).
    outlier_m_s2 : float
        A pose whose residual exceeds this after the fit is reported as not
        still and weighted down.
    max_bias_std_m_s2, max_matrix_std : float
        A fitted bias or matrix entry more uncertain than this is not
        supported by the poses.
    min_temperature_span_c : float
        Rests over a narrower span of die temperature give no slope.
    max_gyro_scale_std : float
        A gyro scale more uncertain than this is not supported by the turns.
    max_alignment_std_rad : float
        Likewise the alignment of the accelerometer to the gyro.
    max_turn_s : float
        A longer time between two rests is no turn to learn the gyro scale
        from (the offset's error would add up).
    max_turn_step_periods : float
        A turn with a step between two samples longer than this many of the
        recording's median sample periods lost samples (a FIFO overflow,
        messages dropped by a busy subscriber): integrated across the gap,
        its rotation is not the board's, so it is not used for the gyro
        scale and the accelerometer's alignment.

    """

    rest_window_s: float = 0.5
    rest_gyro_std_rad_s: float = math.radians(0.5)
    rest_accel_std_m_s2: float = 15.0 * MG_M_S2
    rest_min_s: float = 1.5
    rest_trim_s: float = 0.25
    rest_max_creep_rad: float = math.radians(1.0)
    pose_separation_rad: float = math.radians(10.0)
    min_poses: int = 6
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2
    accel_full_scale_m_s2: float = 2.0 * STANDARD_GRAVITY_M_S2
    pose_noise_floor_m_s2: float = 0.5 * MG_M_S2
    outlier_m_s2: float = 5.0 * MG_M_S2
    max_bias_std_m_s2: float = 2.0 * MG_M_S2
    max_matrix_std: float = 0.002
    min_temperature_span_c: float = 3.0
    max_gyro_scale_std: float = 0.002
    max_alignment_std_rad: float = math.radians(0.1)
    max_turn_s: float = 30.0
    max_turn_step_periods: float = 1.5

    def __post_init__(self):
        """Check every number."""
        for field in dataclasses.fields(self):
            if field.name == 'min_poses':
                if isinstance(self.min_poses, bool) or not isinstance(self.min_poses, int) \
                        or self.min_poses < 6:
                    raise ValueError(f'min_poses must be an integer of at least 6 (six '
                                     f'parameters need six poses), got {self.min_poses!r}')
            elif field.name != 'rest_trim_s':
                _positive(field.name, getattr(self, field.name))
        if not 0 <= self.rest_trim_s < 60:
            raise ValueError(f'rest_trim_s must be in [0, 60), got {self.rest_trim_s!r}')

    def replace(self, **changes):
        """Return a copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True)
class Rest:
    """One segment at rest: samples ``[start, stop)`` of recording ``source``."""

    source: str
    start: int
    stop: int
    time_s: float
    accel_m_s2: np.ndarray
    accel_sigma_m_s2: float
    gyro_rad_s: np.ndarray
    temperature_c: float

    @property
    def samples(self):
        """Return the number of samples."""
        return self.stop - self.start


@dataclasses.dataclass(frozen=True)
class Pose:
    """Rests in one orientation, merged, and what the fit made of them.

    Attributes
    ----------
    rests : tuple of Rest
    accel_m_s2 : numpy.ndarray, shape (3,)
        Mean raw accelerometer.
    sigma_m_s2 : float
        Uncertainty of that mean used in the fit.
    raw_error_m_s2 : float
        ``|a_raw| - g`` before calibration.
    residual_m_s2 : float
        ``|K^-1 (a_raw - b)| - g`` after it (NaN before the fit).
    weight : float
        The fit's robust weight (1 for a pose that agrees with the others).
    calibrated_m_s2 : numpy.ndarray or None
        The mean after calibration (None before the fit).

    """

    rests: tuple
    accel_m_s2: np.ndarray
    sigma_m_s2: float
    raw_error_m_s2: float
    residual_m_s2: float = float('nan')
    weight: float = 1.0
    calibrated_m_s2: np.ndarray = None

    @property
    def samples(self):
        """Return the number of samples at rest in this pose."""
        return sum(rest.samples for rest in self.rests)

    @property
    def residual_deg(self):
        """Return the largest tilt error a residual of this size can cause, deg."""
        return math.degrees(math.atan(abs(self.residual_m_s2) / STANDARD_GRAVITY_M_S2))

    def label(self):
        """Name the body axis closest to up, and how far from it the pose is."""
        reading = self.accel_m_s2 if self.calibrated_m_s2 is None else self.calibrated_m_s2
        up = reading / np.linalg.norm(reading)
        name, axis = max(HALF_AXES, key=lambda item: np.dot(up, item[1]))
        off = math.degrees(math.acos(np.clip(np.dot(up, axis), -1.0, 1.0)))
        return f'{name} up, {off:4.1f} deg off'


def _moving_std(values, window):
    """Return the standard deviation of each column over a centred window of samples."""
    padded = np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)])
    padded_sq = np.concatenate([np.zeros((1, values.shape[1])),
                                np.cumsum(values * values, axis=0)])
    n = len(values)
    half = window // 2
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) - half + window, 0, n)
    count = (hi - lo)[:, None]
    mean = (padded[hi] - padded[lo]) / count
    var = (padded_sq[hi] - padded_sq[lo]) / count - mean * mean
    return np.sqrt(np.maximum(var, 0.0))


def _runs(mask):
    """Return ``[(start, stop), ...]`` of the runs of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _direction_angle(u, v):
    return math.acos(np.clip(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)), -1, 1))


def find_rest(rec, settings=CalibrationSettings()):
    """Find the segments of a recording where the board is still.

    Parameters
    ----------
    rec : Recording
        Raw samples; ``temperature_c`` is used where present.
    settings : CalibrationSettings

    Returns
    -------
    rests : list of Rest
    dropped : list of str
        Why each steady-looking segment was left out (its gravity
        direction crept: a slow turn, not a rest).

    """
    time_s = np.asarray(rec.time_s, dtype=float)
    gyro = np.asarray(rec.gyro_rad_s, dtype=float)
    accel = np.asarray(rec.accel_m_s2, dtype=float)
    if len(time_s) < 3:
        return [], []
    dt_s = float(np.median(np.diff(time_s)))
    if not dt_s > 0:
        return [], []
    window = max(3, int(round(settings.rest_window_s / dt_s)))
    finite = np.all(np.isfinite(gyro), axis=1) & np.all(np.isfinite(accel), axis=1)
    # Non-finite samples count as moving; zeros keep the sums finite.
    gyro_std = _moving_std(np.where(finite[:, None], gyro, 0.0), window)
    accel_std = _moving_std(np.where(finite[:, None], accel, 0.0), window)
    near_bad = np.convolve(~finite, np.ones(window), mode='same') > 0
    still = (np.all(gyro_std < settings.rest_gyro_std_rad_s, axis=1)
             & np.all(accel_std < settings.rest_accel_std_m_s2, axis=1) & ~near_bad)
    trim = int(round(settings.rest_trim_s / dt_s))
    shortest = max(4, int(round(settings.rest_min_s / dt_s)))
    temperature = getattr(rec, 'temperature_c', None)
    rests, dropped = [], []
    for start, stop in _runs(still):
        start, stop = start + trim, stop - trim
        if stop - start < shortest:
            continue
        quarter = (stop - start) // 4
        creep = _direction_angle(accel[start:start + quarter].mean(axis=0),
                                 accel[stop - quarter:stop].mean(axis=0))
        if creep > settings.rest_max_creep_rad:
            dropped.append(f'{rec.name}: {time_s[start]:.1f}-{time_s[stop - 1]:.1f} s: gravity '
                           f'direction moved {math.degrees(creep):.2f} deg: not still, left out')
            continue
        segment = accel[start:stop]
        spread = float(np.sqrt(np.mean(np.var(segment, axis=0))))
        rests.append(Rest(
            source=rec.name, start=int(start), stop=int(stop), time_s=float(time_s[start]),
            accel_m_s2=segment.mean(axis=0), accel_sigma_m_s2=spread / math.sqrt(stop - start),
            gyro_rad_s=gyro[start:stop].mean(axis=0),
            temperature_c=(float(np.nanmean(temperature[start:stop]))
                           if temperature is not None else float('nan'))))
    return rests, dropped


def saturated_samples(rec, rests, settings=CalibrationSettings()):
    """Count rest samples at the accelerometer's full scale or on a clipped plateau.

    A clipped axis stays at one extreme value; without a known range that
    shows as the recording's largest (or smallest) value repeated in a rest.
    """
    accel = np.asarray(rec.accel_m_s2, dtype=float)
    count = 0
    for rest in rests:
        segment = accel[rest.start:rest.stop]
        at_scale = np.any(np.abs(segment) >= settings.accel_full_scale_m_s2 * (1 - 1e-4), axis=1)
        plateau = np.zeros(len(segment), dtype=bool)
        for axis in range(3):
            for extreme in (np.max(accel[:, axis]), np.min(accel[:, axis])):
                hits = segment[:, axis] == extreme
                # Noise makes an extreme value rare; many repeats are a clip.
                if np.count_nonzero(hits) >= 5 and abs(extreme) > 0.5 * settings.gravity_m_s2:
                    plateau |= hits
        count += int(np.count_nonzero(at_scale | plateau))
    return count


def group_poses(rests, settings=CalibrationSettings()):
    """Merge rests whose gravity directions are within ``pose_separation_rad`` into poses.

    Returns
    -------
    list of Pose
        In the order each pose was first reached.

    """
    groups = []
    for rest in rests:
        for group in groups:
            if _direction_angle(group[0].accel_m_s2, rest.accel_m_s2) < \
                    settings.pose_separation_rad:
                group.append(rest)
                break
        else:
            groups.append([rest])
    poses = []
    for group in groups:
        weights = np.array([rest.samples for rest in group], dtype=float)
        mean = np.average([rest.accel_m_s2 for rest in group], axis=0, weights=weights)
        noise = math.sqrt(sum((w * rest.accel_sigma_m_s2) ** 2
                              for w, rest in zip(weights, group))) / weights.sum()
        poses.append(Pose(rests=tuple(group), accel_m_s2=mean,
                          sigma_m_s2=math.hypot(noise, settings.pose_noise_floor_m_s2),
                          raw_error_m_s2=float(np.linalg.norm(mean) - settings.gravity_m_s2)))
    return poses


def coverage_deg(poses):
    """Return ``{'+x': deg, ...}``: angle from each body half-axis up to the nearest pose."""
    ups = [pose.accel_m_s2 / np.linalg.norm(pose.accel_m_s2) for pose in poses]
    return {name: min(math.degrees(_direction_angle(up, axis)) for up in ups)
            for name, axis in HALF_AXES}


_SYMMETRIC_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))


def _unpack(x, kind, cross_axis=(0.0, 0.0, 0.0)):
    """Return ``b`` and ``K^-1`` of the parameters; a diagonal fit holds ``cross_axis``."""
    bias = x[:3]
    inverse = np.diag(x[3:6])
    for (j, k), value in zip(_SYMMETRIC_INDEX[3:], x[6:9] if kind == FULL else cross_axis):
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
                    for j, k in _SYMMETRIC_INDEX[3:]]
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
    for (j, k), value in zip(_SYMMETRIC_INDEX[:jac.shape[1] - 3], std[3:]):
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
    for (j, k), value in zip(_SYMMETRIC_INDEX[3:], x[6:]):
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
    cannot see ``R`` (see :mod:`imu_dcm_fusion.sensor_model`); the turns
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


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Everything :func:`calibrate` found: the model and what supports it."""

    model: sensor_model.SensorModel
    accel: AccelFit
    gyro: GyroFit
    turns: TurnFit
    poses: tuple
    coverage_deg: dict
    warnings: tuple
    sources: tuple


def _fit_accel_model(poses, coverage, warnings, settings):
    """Fit the full model where the poses support it, else bias and scale; warn which."""
    if len(poses) < 9:
        warnings.append(f'{len(poses)} poses: gravity gives bias and scale only; its '
                        'cross-axis terms need at least nine poses, with tilted ones (corners '
                        'of the box)')
    else:
        if supported_before_fit(poses, FULL, settings):
            fit = fit_accel(poses, FULL, settings)
            if fit.supported(settings):
                return fit
        warnings.append('the poses do not tell the cross-axis terms apart: bias and scale '
                        'only; add tilted poses with two or three axes up at once (corners '
                        'of the box)')
    if supported_before_fit(poses, DIAGONAL, settings):
        fit = fit_accel(poses, DIAGONAL, settings)
        if fit.supported(settings):
            return fit
    weak = [name for name, deg in coverage.items() if deg > 45.0]
    raise CalibrationError(
        'the poses do not cover the axes well enough for bias and scale: point '
        + (', '.join(weak) if weak else 'each axis') + ' up as well, a few seconds still each')


def calibrate(recordings, settings=CalibrationSettings()):
    """Calibrate accelerometer and gyro from recordings of the board resting in several poses.

    Parameters
    ----------
    recordings : sequence of Recording
        Raw samples (not calibrated), m/s^2 and rad/s.
    settings : CalibrationSettings

    Returns
    -------
    Calibration

    Raises
    ------
    CalibrationError
        With what to do: no rest at all, saturated samples at rest, fewer
        than ``min_poses`` distinct poses, poses that do not cover the
        axes, or a fit that does not converge.

    """
    rests, warnings, per_recording = [], [], []
    saturated = 0
    for rec in recordings:
        found, dropped = find_rest(rec, settings)
        warnings += dropped
        saturated += saturated_samples(rec, found, settings)
        rests += found
        per_recording.append((rec, found))
    if not rests:
        raise CalibrationError(
            'no rest found: the board must lie still for at least '
            f'{settings.rest_min_s + 2 * settings.rest_trim_s:g} s in each pose (gyro steadier '
            f'than {math.degrees(settings.rest_gyro_std_rad_s):g} deg/s, accelerometer than '
            f'{settings.rest_accel_std_m_s2 / MG_M_S2:g} mg)')
    if saturated:
        raise CalibrationError(
            f'{saturated} samples at rest are saturated (at the full scale of '
            f'{settings.accel_full_scale_m_s2 / STANDARD_GRAVITY_M_S2:g} g or clipped): record '
            'with a wider accelerometer range (accel_range_g 2 or more) and do not press on '
            'the board')
    poses = group_poses(rests, settings)
    coverage = coverage_deg(poses)
    if len(poses) < settings.min_poses:
        raise CalibrationError(
            f'found {len(poses)} distinct poses in {len(rests)} rests, need at least '
            f'{settings.min_poses}: rest the board on each of its six faces (each axis up and '
            'down), still for a few seconds each; missing: '
            + ', '.join(f'{name} up' for name, deg in coverage.items() if deg > 45.0))
    fit = _fit_accel_model(poses, coverage, warnings, settings)
    inverse = np.linalg.inv(fit.matrix)
    poses = tuple(dataclasses.replace(pose, residual_m_s2=float(r), weight=float(w),
                                      calibrated_m_s2=inverse @ (pose.accel_m_s2 - fit.bias_m_s2))
                  for pose, r, w in zip(poses, fit.residuals_m_s2, fit.weights))
    for k, pose in enumerate(poses):
        if abs(pose.residual_m_s2) > settings.outlier_m_s2:
            warnings.append(f'pose {k + 1} ({pose.label()}) disagrees with the others by '
                            f'{pose.residual_m_s2 / MG_M_S2:.1f} mg: was the board still? '
                            f'weighted {pose.weight:.2f}')
    outliers = sum(abs(pose.residual_m_s2) > settings.outlier_m_s2 for pose in poses)
    if outliers > len(poses) // 3:
        raise CalibrationError(
            f'{outliers} of {len(poses)} poses disagree with the fit by more than '
            f'{settings.outlier_m_s2 / MG_M_S2:g} mg: the fit does not converge to one sensor; '
            'rest the board on something firm and still in each pose and record again')

    gyro = fit_gyro(rests, settings)
    if not any(np.isfinite(rest.temperature_c) for rest in rests):
        warnings.append('no die temperature in the recordings: gyro offset without a '
                        'temperature model')
    elif not np.any(gyro.slope_rad_s_per_c):
        warnings.append(f'the rests span {gyro.temperature_span_c:.1f} deg C of die '
                        f'temperature (need {settings.min_temperature_span_c:g}): gyro offset '
                        'without a temperature slope')
    if np.max(gyro.spread_rad_s) > math.radians(0.05):
        warnings.append('the gyro offset differs between rests by up to '
                        f'{math.degrees(np.max(gyro.spread_rad_s)):.3f} deg/s RMS about the '
                        'model: the rest detector will keep refining it')
    model = sensor_model.SensorModel(
        accel_bias_m_s2=fit.bias_m_s2, accel_matrix=fit.matrix,
        gyro_offset_rad_s=gyro.offset_rad_s,
        gyro_temperature_slope_rad_s_per_c=gyro.slope_rad_s_per_c,
        gyro_reference_temperature_c=gyro.reference_c)
    turn_list, with_lost_samples = [], 0
    for rec, found in per_recording:
        kept, lost = turns(rec, found, settings)
        turn_list += kept
        with_lost_samples += lost
    if with_lost_samples:
        warnings.append(f'{with_lost_samples} turns between rests lost samples (a step over '
                        f'{settings.max_turn_step_periods:g} sample periods): not used for the '
                        'gyro scale and the alignment; record again if they were many')
    cross_axis = fit.kind == DIAGONAL
    turn_fit = fit_turns(turn_list, model, cross_axis) if len(turn_list) >= 2 else None
    if cross_axis and turn_fit is not None and np.all(np.isfinite(turn_fit.cross_axis_std)):
        # Bias and scale from gravity again, holding the cross-axis terms of
        # the turns, then the turns again: each fit moves the other's input.
        terms = [turn_fit.accel_inverse[j, k] for j, k in _SYMMETRIC_INDEX[3:]]
        fit = fit_accel(poses, DIAGONAL, settings, terms)
        diagonal = 1.0 / np.diag(np.linalg.inv(fit.matrix))
        model = model.replace(accel_bias_m_s2=fit.bias_m_s2, accel_matrix=np.diag(diagonal))
        turn_fit = fit_turns(turn_list, model, True)
    if turn_fit is None or not np.all(turn_fit.gyro_scale_std <= settings.max_gyro_scale_std) \
            or not np.all(turn_fit.alignment_std_rad <= settings.max_alignment_std_rad) \
            or cross_axis and not np.all(turn_fit.cross_axis_std <= settings.max_matrix_std):
        warnings.append('the turns between rests do not tilt the board about every axis: '
                        'gyro scale (1) and alignment of the accelerometer to the gyro '
                        'not fitted; turn the board from face to face')
        turn_fit = None
    elif np.max(np.abs(turn_fit.gyro_scale - 1.0)) > 0.2 or \
            np.max(np.abs(turn_fit.alignment - np.eye(3))) > 0.1:
        warnings.append(f'the turns between rests give an implausible gyro scale '
                        f'{np.round(turn_fit.gyro_scale, 3).tolist()} or alignment: not used; '
                        'are the gyro axes those of the accelerometer, in rad/s?')
        turn_fit = None
    else:
        if cross_axis:
            warnings.append('the cross-axis terms are fitted to the turns between the '
                            'poses, not to gravity (that needs nine poses or more)')
        symmetric = np.linalg.inv(turn_fit.accel_inverse)
        # a_gyro_axes = R P^-1 (a_raw - b), so K = P R^T.
        model = model.replace(gyro_scale=turn_fit.gyro_scale,
                              accel_matrix=symmetric @ turn_fit.alignment.T)
        poses = tuple(dataclasses.replace(pose, residual_m_s2=float(
            np.linalg.norm(model.accel(pose.accel_m_s2)) - settings.gravity_m_s2))
            for pose in poses)
    return Calibration(model=model, accel=fit, gyro=gyro, turns=turn_fit, poses=poses,
                       coverage_deg=coverage, warnings=tuple(warnings),
                       sources=tuple(rec.name for rec in recordings))


def format_calibration(result):
    """Return the human-readable summary: poses and residuals, coverage, parameters."""
    lines = [f'{"pose":>4}  {"orientation":<22} {"rests":>5} {"samples":>7} {"raw mg":>8} '
             f'{"resid mg":>8} {"resid deg":>9} {"weight":>6}']
    for k, pose in enumerate(result.poses):
        lines.append(f'{k + 1:4d}  {pose.label():<22} {len(pose.rests):5d} {pose.samples:7d} '
                     f'{pose.raw_error_m_s2 / MG_M_S2:8.2f} {pose.residual_m_s2 / MG_M_S2:8.3f} '
                     f'{pose.residual_deg:9.4f} {pose.weight:6.2f}')
    lines.append('coverage (deg from each axis up to the nearest pose): ' + ', '.join(
        f'{name} {deg:.0f}' for name, deg in result.coverage_deg.items()))
    fit = result.accel
    terms = 'bias, scale and cross-axis' if fit.kind == FULL else 'bias and scale'
    if result.turns is not None and result.turns.cross_axis_std is not None:
        terms += '; cross-axis from the turns'
    lines.append(f'accelerometer ({fit.kind}: {terms}):')
    lines.append('  bias mg      ' + ' '.join(
        f'{b / MG_M_S2:8.2f} +-{s / MG_M_S2:.2f}'
        for b, s in zip(fit.bias_m_s2, fit.bias_std_m_s2)))
    for row in range(3):
        lines.append(('  K            ' if row == 0 else '               ')
                     + ' '.join(f'{value:9.5f}' for value in result.model.accel_matrix[row]))
    gyro = result.gyro
    lines.append('gyro offset deg/s ' + ' '.join(
        f'{math.degrees(v):8.4f}' for v in gyro.offset_rad_s)
        + f' at {gyro.reference_c:.1f} C')
    if np.any(gyro.slope_rad_s_per_c):
        lines.append('gyro slope deg/s/C ' + ' '.join(
            f'{math.degrees(v):8.5f}' for v in gyro.slope_rad_s_per_c)
            + f' (rests over {gyro.temperature_span_c:.1f} C)')
    turn_fit = result.turns
    if turn_fit is not None:
        values = ' '.join(f'{v:8.5f} +-{e:.5f}'
                          for v, e in zip(turn_fit.gyro_scale, turn_fit.gyro_scale_std))
        lines.append(f'gyro scale        {values}')
        lines.append('accelerometer to gyro rotation vector deg '
                     + ' '.join(f'{v:7.3f}' for v in np.degrees(turn_fit.alignment_rad))
                     + f' ({turn_fit.turns} turns, residual '
                     f'{math.degrees(turn_fit.residual_rms_rad):.3f} deg RMS)')
    lines += [f'warning: {text}' for text in result.warnings]
    return '\n'.join(lines)


def params_yaml(result):
    """Render a calibration as a ROS 2 parameter file (``/**: ros__parameters:``).

    The nested ``calibration:`` map gives the flat names of
    :data:`imu_dcm_fusion.sensor_model.PARAMETERS`; comments at the top
    say where it came from and how well it fits.
    """
    import yaml

    params = sensor_model.to_params(result.model)
    nested = {name[len(sensor_model.PREFIX):]: value for name, value in params.items()}
    tree = {'/**': {'ros__parameters': {'calibration': nested}}}
    residuals = np.array([pose.residual_m_s2 for pose in result.poses]) / MG_M_S2
    comments = [
        'Sensor calibration by `python3 -m imu_dcm_fusion calibrate` from:',
        *[f'  {source}' for source in result.sources],
        f'{len(result.poses)} poses, accelerometer model {result.accel.kind}; residual RMS '
        f'{math.sqrt(np.mean(residuals ** 2)):.3f} mg, largest {np.max(np.abs(residuals)):.3f} mg',
        'a = K^-1 (a_raw - b), K = accel_matrix row by row; '
        'omega = (omega_raw - o(T)) / gyro_scale, '
        'o(T) = gyro_offset_rad_s + gyro_temperature_slope_rad_s_per_c (T - T_ref)',
        *[f'warning: {text}' for text in result.warnings],
    ]
    header = ''.join(f'# {line}\n' for line in comments)
    return header + yaml.safe_dump(tree, default_flow_style=None, sort_keys=False)
