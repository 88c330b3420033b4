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

"""Magnetometer calibration: hard and soft iron from a session of turning the board.

The model (:mod:`imu_dcm_fusion.core.sensor_model`) is

    m_raw = S m + o,        m = S^-1 (m_raw - o)

with the hard iron ``o`` (the chip's offset and every magnetised part on
the board, turning with it) and the soft iron ``S`` (sensitivity, cross-axis
coupling and the field bent by soft magnetic parts nearby).  While the board
turns in one place the field ``m`` keeps its length ``B``, so the raw samples
lie on the ellipsoid

    (m_raw - o)^T A (m_raw - o) = 1,    A = (S S^T)^-1 / B^2.

A rotation of the axes leaves every length as it is: ``S`` and ``S R``
describe the same ellipsoid, so of ``S`` only a symmetric positive definite
matrix can be learnt from the field's length (the polar decomposition, as
for the accelerometer's ``K``); its axes are then the orthonormal frame
closest to the sensing axes.  The scale of ``S`` against ``B`` is not seen
either: the fit takes ``det S = 1``, so that the calibrated field keeps the
raw field's mean sensitivity and ``B`` is the local field strength in the
units of the samples (tesla).

1. :func:`algebraic_fit`: the quadric ``x^T A x + b^T x + c = 0`` through
   the samples, linear least squares on its ten coefficients (the right
   singular vector of the design matrix with the smallest singular value,
   data centred and scaled first), then ``o = -A^-1 b / 2`` and
   ``A / (o^T A o - c)``.  It needs no starting point but minimises an
   algebraic distance that weights samples unevenly, and it has no
   defence against a disturbed sample.
2. :func:`refine`: from there, Gauss-Newton with Levenberg-Marquardt damping
   on the geometric residual ``r_i = |W (m_i - o)| - 1`` (``W = S^-1 / B``
   symmetric, six entries, and ``o``: nine parameters), with Huber weights
   recomputed each step from the residuals' median absolute deviation, so
   that samples taken near a magnet or a steel frame are weighted down.
3. :func:`coverage`: how much of the sphere of field directions, in the
   calibrated board frame, the session visited: the share of
   :data:`COVERAGE_CELLS` equal-area cells with a sample in them, and the
   smallest eigenvalue of the directions' covariance times 3 (``spread``:
   1 for directions spread evenly over the sphere, 0 when they lie in one
   plane, as in a turn about one axis, where the field's direction traces
   a cone).  The axis of that eigenvalue is the board axis the session did
   not tilt away from.
4. :func:`calibrate`: all of it, refusing with :class:`MagCalibrationError`
   and what to do when the samples are too few, lie in one plane, cover
   too little of the sphere, or fit no plausible magnetometer.
"""

import dataclasses
import math

import numpy as np

from imu_dcm_fusion.core.settings_error import SettingsError

COVERAGE_CELLS = 32
"""Cells of the direction sphere for the visited share (centres on a Fibonacci lattice)."""

RAW_SPREAD_FACTOR = 0.5
"""Share of ``min_spread`` the raw samples' own spread must reach before a fit is tried.

The raw spread, smallest over largest eigenvalue of the raw samples'
covariance, is the calibrated directions' spread seen through the soft
iron, which stretches one axis against another by its principal scales'
ratio squared: 0.5 allows 40 % between them.  Below it the quadric fit has
no well-posed minimum to find (a band of directions admits many ellipsoids).
"""

_SYMMETRIC_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))


class MagCalibrationError(ValueError):
    """The samples cannot give a magnetometer calibration; the message says why and what to do."""


@dataclasses.dataclass(frozen=True)
class MagCalibrationSettings:
    """What :func:`calibrate` accepts, validated on construction.

    Attributes
    ----------
    min_samples : int
        Fewer field samples is an error (nine parameters; a turn of a few
        seconds at the slowest rate of the parts, 8 Hz, gives more).
    min_spread : float
        Smallest eigenvalue of the calibrated directions' covariance, times
        3, below which the session is refused: the directions lie too close
        to one plane for the axis across it.
    max_direction_std_rad : float
        Largest linearised standard deviation of a calibrated field
        direction (:attr:`Refinement.direction_std_rad`): beyond it the
        session is refused as too short or too noisy for its coverage.
    huber_k : float
        Residuals beyond this many robust standard deviations get Huber
        weights.
    max_iterations : int
        Of the refinement.
    max_matrix_deviation : float
        Every eigenvalue of ``S`` within ``1 +- this``; beyond it no
        magnetometer on a board (a unit error, or a session next to a
        magnet).
    max_outliers : float
        Largest share of samples the Huber weights may weight down: about 5 %
        of Gaussian residuals lie beyond ``huber_k = 2``; three times that
        is a field disturbed for part of the session.
    max_residual : float
        Largest robust RMS of ``|m| / B - 1`` after the fit: beyond it the
        field was not the same all session (steel nearby, a moving magnet).

    """

    min_samples: int = 50
    min_spread: float = 0.25
    max_direction_std_rad: float = math.radians(0.1)
    huber_k: float = 2.0
    max_iterations: int = 200
    max_matrix_deviation: float = 0.5
    max_outliers: float = 0.15
    max_residual: float = 0.05

    def __post_init__(self):
        """Check every number."""
        for name in ('min_samples', 'max_iterations'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 10:
                raise SettingsError(f'{name} must be an integer of at least 10, got {value!r}')
        if isinstance(self.min_spread, bool) or not isinstance(self.min_spread, (int, float)) \
                or not 0.0 <= self.min_spread <= 1.0:
            raise SettingsError(f'min_spread must be a number in [0, 1], got {self.min_spread!r}')
        for name in ('max_direction_std_rad', 'huber_k', 'max_matrix_deviation',
                     'max_outliers', 'max_residual'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise SettingsError(f'{name} must be a positive number, got {value!r}')
        if self.max_matrix_deviation >= 1.0:
            raise SettingsError(f'max_matrix_deviation must be below 1 (S positive definite), '
                                f'got {self.max_matrix_deviation!r}')

    def replace(self, **changes):
        """Return a copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True)
class Coverage:
    """How much of the sphere of field directions a session visited.

    Attributes
    ----------
    spread : float
        3 times the smallest eigenvalue of the covariance of the unit field
        directions: 1 spread evenly over the sphere, 0.25 over one
        hemisphere, 0 in one plane.
    visited : float
        Share of the :data:`COVERAGE_CELLS` cells holding a sample.
    least_axis : numpy.ndarray, shape (3,)
        Board direction of the smallest spread (the axis a planar turn
        turned about).

    """

    spread: float
    visited: float
    least_axis: np.ndarray

    def axis_name(self):
        """Return the board axis nearest :attr:`least_axis`, as ``'x'``, ``'y'`` or ``'z'``."""
        return 'xyz'[int(np.argmax(np.abs(self.least_axis)))]


def cell_centres(count=COVERAGE_CELLS):
    """Return ``count`` evenly spread unit vectors, shape (count, 3): a Fibonacci lattice."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    azimuth = math.pi * (1.0 + math.sqrt(5.0)) * k
    ring = np.sqrt(1.0 - z * z)
    return np.column_stack([ring * np.cos(azimuth), ring * np.sin(azimuth), z])


_CENTRES = cell_centres()


def coverage(directions):
    """Return the :class:`Coverage` of unit field directions, shape (N, 3)."""
    u = np.asarray(directions, dtype=float)
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    values, vectors = np.linalg.eigh(np.cov(u.T, bias=True))
    visited = np.unique(np.argmax(u @ _CENTRES.T, axis=1))
    return Coverage(spread=float(3.0 * max(values[0], 0.0)),
                    visited=len(visited) / len(_CENTRES), least_axis=vectors[:, 0])


@dataclasses.dataclass(frozen=True)
class Ellipsoid:
    """``(m - offset)^T A (m - offset) = 1`` as a hard and soft iron.

    Attributes
    ----------
    offset_t : numpy.ndarray, shape (3,)
        ``o``.
    matrix : numpy.ndarray, shape (3, 3)
        ``S``, symmetric positive definite, ``det S = 1``.
    field_t : float
        ``B``.

    """

    offset_t: np.ndarray
    matrix: np.ndarray
    field_t: float

    @classmethod
    def from_shape(cls, offset_t, a):
        """Build it from the centre and ``A`` (symmetric positive definite)."""
        values, vectors = np.linalg.eigh((a + a.T) / 2.0)
        if values[0] <= 0.0:
            raise MagCalibrationError('the samples fit no ellipsoid (a quadric that is not '
                                      'closed): they do not come from one field turned '
                                      'through enough directions')
        # A = S^-2 / B^2 with S symmetric: S = B^-1 A^-1/2, det S = 1.
        inverse_sqrt = vectors @ np.diag(values ** -0.5) @ vectors.T
        field = float(np.prod(values) ** (-1.0 / 6.0))
        matrix = inverse_sqrt / field
        return cls(np.asarray(offset_t, dtype=float), (matrix + matrix.T) / 2.0, field)

    def correct(self, field_raw_t):
        """Return ``S^-1 (m_raw - o)`` for (3,) or (N, 3) samples."""
        return (np.asarray(field_raw_t, dtype=float) - self.offset_t) @ \
            np.linalg.inv(self.matrix).T


def algebraic_fit(field_raw_t):
    """Fit an ellipsoid to the samples by linear least squares on the quadric's coefficients.

    Parameters
    ----------
    field_raw_t : numpy.ndarray, shape (N, 3)

    Returns
    -------
    Ellipsoid

    Raises
    ------
    MagCalibrationError
        If the best quadric is not an ellipsoid.

    """
    m = np.asarray(field_raw_t, dtype=float)
    # Centred and scaled to unit RMS, so that the ten columns are of one size.
    centre = m.mean(axis=0)
    scale = math.sqrt(np.mean(np.sum((m - centre) ** 2, axis=1)))
    x, y, z = ((m - centre) / scale).T
    design = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * y * z, 2 * x * z,
                              x, y, z, np.ones_like(x)])
    v = np.linalg.svd(design, full_matrices=False)[2][-1]
    a = np.array([[v[0], v[3], v[5]], [v[3], v[1], v[4]], [v[5], v[4], v[2]]])
    if np.trace(a) < 0:
        a, v = -a, -v
    try:
        centre_n = -0.5 * np.linalg.solve(a, v[6:9])
    except np.linalg.LinAlgError:
        raise MagCalibrationError('the samples fit no ellipsoid: they do not come from one '
                                  'field turned through enough directions') from None
    k = centre_n @ a @ centre_n - v[9]
    if k <= 0.0:
        raise MagCalibrationError('the samples fit no ellipsoid: they do not come from one '
                                  'field turned through enough directions')
    return Ellipsoid.from_shape(centre + scale * centre_n, a / k / scale ** 2)


def _unpack(x):
    w = np.empty((3, 3))
    for value, (j, k) in zip(x[3:], _SYMMETRIC_INDEX):
        w[j, k] = w[k, j] = value
    return x[:3], w


def _residuals_and_jacobian(x, m):
    offset, w = _unpack(x)
    d = m - offset
    y = d @ w  # W symmetric: rows are (W d_i)^T
    norm = np.linalg.norm(y, axis=1)
    n = y / norm[:, None]
    columns = [-(n @ w)]
    # d|W d| / dW_jk = n_j d_k + n_k d_j off the diagonal, n_j d_j on it.
    columns += [(n[:, j] * d[:, j])[:, None] for j in range(3)]
    columns += [(n[:, j] * d[:, k] + n[:, k] * d[:, j])[:, None]
                for j, k in _SYMMETRIC_INDEX[3:]]
    return norm - 1.0, np.hstack(columns)


@dataclasses.dataclass(frozen=True)
class Refinement:
    """Result of :func:`refine`.

    Attributes
    ----------
    ellipsoid : Ellipsoid
    residuals : numpy.ndarray, shape (N,)
        ``|m| / B - 1`` of each calibrated sample.
    weights : numpy.ndarray, shape (N,)
        Huber weights of the last step (1 for samples that agree).
    sigma : float
        Robust standard deviation of the residuals.
    offset_std_t : numpy.ndarray, shape (3,)
        Linearised standard deviation of ``o`` (samples taken as
        independent).
    direction_std_rad : float
        Largest linearised standard deviation, over the sphere of
        directions, of the calibrated field's direction: what the fit's
        uncertainty does to a heading (divided by the cosine of the dip).
    iterations : int

    """

    ellipsoid: Ellipsoid
    residuals: np.ndarray
    weights: np.ndarray
    sigma: float
    offset_std_t: np.ndarray
    direction_std_rad: float
    iterations: int


def _robust_sigma(r):
    return max(1.4826 * float(np.median(np.abs(r - np.median(r)))), 1e-12)


def refine(field_raw_t, start, settings=MagCalibrationSettings()):
    """Refine an ellipsoid on the geometric residual with Huber weights.

    Minimises ``sum_i w_i r_i^2``, ``r_i = |W (m_i - o)| - 1`` with ``W``
    symmetric, by Levenberg-Marquardt; ``w_i`` are Huber's weights of
    ``r_i`` against the residuals' robust standard deviation, recomputed
    each step (iteratively reweighted least squares).

    Parameters
    ----------
    field_raw_t : numpy.ndarray, shape (N, 3)
    start : Ellipsoid
        From :func:`algebraic_fit`.
    settings : MagCalibrationSettings

    Returns
    -------
    Refinement

    Raises
    ------
    MagCalibrationError
        If it does not converge.

    """
    # In units of the start's field strength, so that the offset's and W's
    # columns of the Jacobian are of one size (in tesla they differ by 1e9).
    unit = start.field_t
    m = np.asarray(field_raw_t, dtype=float) / unit
    w0 = np.linalg.inv(start.matrix)
    x = np.concatenate([start.offset_t / unit, [w0[j, k] for j, k in _SYMMETRIC_INDEX]])
    k_huber = settings.huber_k

    def evaluate(x, sigma):
        r, jac = _residuals_and_jacobian(x, m)
        z = np.abs(r) / sigma
        weights = np.where(z <= k_huber, 1.0, k_huber / np.maximum(z, 1e-300))
        return r, jac, weights, float(np.sum(weights * r * r))

    sigma = _robust_sigma(_residuals_and_jacobian(x, m)[0])
    r, jac, weights, cost = evaluate(x, sigma)
    damping = 1e-3
    converged = False
    for iteration in range(1, settings.max_iterations + 1):
        a = jac * np.sqrt(weights)[:, None]
        normal = a.T @ a
        rhs = -(a.T @ (r * np.sqrt(weights)))
        step = np.linalg.lstsq(normal + damping * np.diag(np.diag(normal) + 1e-30), rhs,
                               rcond=None)[0]
        trial = evaluate(x + step, sigma)
        # No step lowers the cost (a minimum), or the last one was tiny.
        settled = damping > 1e12
        if trial[3] <= cost:
            x, (r, jac, weights, cost) = x + step, trial
            damping = max(damping / 10.0, 1e-12)
            settled = np.max(np.abs(step)) < 1e-9
        else:
            damping *= 10.0
        if settled:
            # The weights' scale from the residuals of this minimum; a scale that
            # stays within 1 % ends the fit (Huber's "proposal 2" in spirit).
            new_sigma = _robust_sigma(r)
            if abs(new_sigma - sigma) < 0.01 * sigma:
                converged = True
                break
            sigma, damping = new_sigma, 1e-3
            r, jac, weights, cost = evaluate(x, sigma)
    if not converged:
        raise MagCalibrationError(
            f'the magnetometer fit did not converge in {settings.max_iterations} iterations: '
            'the samples do not look like one field turned through many directions')
    offset, w = _unpack(x)
    values = np.linalg.eigvalsh(w)
    if values[0] <= 0.0:
        raise MagCalibrationError('the magnetometer fit converged to no ellipsoid: the '
                                  'samples do not look like one field turned through many '
                                  'directions')
    ellipsoid = Ellipsoid.from_shape(offset * unit, w @ w / unit ** 2)
    a = jac * np.sqrt(weights)[:, None]
    normal = a.T @ a
    try:
        covariance = np.linalg.inv(normal) * sigma ** 2
    except np.linalg.LinAlgError:
        covariance = np.full((9, 9), np.inf)
    return Refinement(ellipsoid=ellipsoid, residuals=r, weights=weights, sigma=sigma,
                      offset_std_t=unit * np.sqrt(np.abs(np.diag(covariance)[:3])),
                      direction_std_rad=_direction_std(x, covariance), iterations=iteration)


def _direction_std(x, covariance):
    """Largest standard deviation of a calibrated direction over the cell centres, rad."""
    if not np.all(np.isfinite(covariance)):
        return math.inf
    offset, w = _unpack(x)
    # The raw sample whose calibrated direction is u: m = o + W^-1 u.  Its
    # calibrated value W (m - o) moves by J dx; only the part across u turns it.
    raw = offset + _CENTRES @ np.linalg.inv(w).T
    jac = _calibrated_jacobian(x, raw)
    worst = 0.0
    for u, j in zip(_CENTRES, jac):
        across = j - np.outer(u, u) @ j
        worst = max(worst, float(np.trace(across @ covariance @ across.T)))
    return math.sqrt(worst)


def _calibrated_jacobian(x, m):
    """Return d(W (m - o))/dx for each sample, shape (N, 3, 9)."""
    offset, w = _unpack(x)
    d = m - offset
    jac = np.zeros((len(m), 3, 9))
    jac[:, :, :3] = -w
    for p, (j, k) in enumerate(_SYMMETRIC_INDEX):
        jac[:, j, 3 + p] += d[:, k]
        if j != k:
            jac[:, k, 3 + p] += d[:, j]
    return jac


@dataclasses.dataclass(frozen=True)
class MagCalibration:
    """Everything :func:`calibrate` found.

    Attributes
    ----------
    offset_t : numpy.ndarray, shape (3,)
        Hard iron ``o``.
    matrix : numpy.ndarray, shape (3, 3)
        Soft iron ``S``, symmetric, ``det S = 1``.
    field_t : float
        Local field strength ``B``.
    coverage : Coverage
        Of the calibrated directions.
    raw_norm_spread : float
        Robust standard deviation of ``|m_raw|`` over its median before the fit.
    residual : float
        Robust standard deviation of ``|m| / B - 1`` after it.
    outliers : float
        Share of samples weighted down (disturbed).
    offset_std_t : numpy.ndarray, shape (3,)
    direction_std_rad : float
        See :class:`Refinement`.
    samples : int
    warnings : tuple of str

    """

    offset_t: np.ndarray
    matrix: np.ndarray
    field_t: float
    coverage: Coverage
    raw_norm_spread: float
    residual: float
    outliers: float
    offset_std_t: np.ndarray
    direction_std_rad: float
    samples: int
    warnings: tuple

    def correct(self, field_raw_t):
        """Return ``S^-1 (m_raw - o)`` for (3,) or (N, 3) samples."""
        return Ellipsoid(self.offset_t, self.matrix, self.field_t).correct(field_raw_t)


def finite_samples(field_raw_t):
    """Return the rows with three finite values (a slower magnetometer leaves NaN rows)."""
    m = np.asarray(field_raw_t, dtype=float).reshape(-1, 3)
    return m[np.all(np.isfinite(m), axis=1)]


def _refuse_coverage(cov, settings):
    axis = cov.axis_name()
    others = ' and '.join(a for a in 'xyz' if a != axis)
    return MagCalibrationError(
        f'the field directions cover too little of the sphere across the board\'s {axis} axis '
        f'(spread {cov.spread:.3f}, need {settings.min_spread:g}; {100 * cov.visited:.0f} % of '
        f'the sphere visited): a turn about one axis, where the field\'s direction traces a '
        f'cone, or tilts to one side only cannot show the field along it; turn the board '
        f'through all directions, also tipping it about {others} (nose up and down, on each '
        'side, upside down)')


def calibrate(field_raw_t, settings=MagCalibrationSettings()):
    """Fit hard and soft iron to the field samples of a session of turning the board.

    Parameters
    ----------
    field_raw_t : numpy.ndarray, shape (N, 3)
        Raw magnetometer samples, sensor frame (rows with NaN are skipped).
    settings : MagCalibrationSettings

    Returns
    -------
    MagCalibration

    Raises
    ------
    MagCalibrationError
        With what to do: too few samples, directions in one plane or too
        little of the sphere, a fit that does not converge or gives no
        plausible magnetometer, a field that changed during the session.

    """
    m = finite_samples(field_raw_t)
    if len(m) < settings.min_samples:
        raise MagCalibrationError(
            f'{len(m)} magnetometer samples, need at least {settings.min_samples}: record the '
            'field (mx, my, mz) while turning the board through all directions')
    # The raw samples' own spread first: a band of directions makes the fit
    # ill-posed, and the coverage is what the user must fix.
    values, vectors = np.linalg.eigh(np.cov(m.T, bias=True))
    if values[0] < RAW_SPREAD_FACTOR * settings.min_spread * values[2]:
        raise _refuse_coverage(Coverage(
            spread=float(values[0] / values[2]), visited=coverage(m - m.mean(axis=0)).visited,
            least_axis=vectors[:, 0]), settings)
    fit = refine(m, algebraic_fit(m), settings)
    ellipsoid = fit.ellipsoid
    calibrated = ellipsoid.correct(m)
    cov = coverage(calibrated)
    if cov.spread < settings.min_spread:
        raise _refuse_coverage(cov, settings)
    eigenvalues = np.linalg.eigvalsh(ellipsoid.matrix)
    if np.any(np.abs(eigenvalues - 1.0) > settings.max_matrix_deviation):
        raise MagCalibrationError(
            f'the fit gives a soft iron of principal scales {np.round(eigenvalues, 3).tolist()}, '
            f'beyond 1 +- {settings.max_matrix_deviation:g}: no magnetometer on a board; are '
            'the three columns one sensor, in one unit, away from magnets?')
    residual = fit.sigma
    if residual > settings.max_residual:
        raise MagCalibrationError(
            f'after the fit the field strength still varies by {100 * residual:.1f} % '
            f'(robust RMS, allowed {100 * settings.max_residual:g} %): the field was not the '
            'same all session (steel or a magnet nearby, a moving motor); calibrate away from '
            'them, turning the board in one place')
    outliers = float(np.mean(fit.weights < 1.0))
    if outliers > settings.max_outliers:
        raise MagCalibrationError(
            f'{100 * outliers:.0f} % of the samples disagree with the fit (allowed '
            f'{100 * settings.max_outliers:g} %): the field was disturbed for part of the '
            'session (a magnet, steel, a motor nearby); calibrate away from them, turning the '
            'board in one place')
    if fit.direction_std_rad > settings.max_direction_std_rad:
        raise MagCalibrationError(
            f'the fit leaves a field direction uncertain by '
            f'{math.degrees(fit.direction_std_rad):.2f} deg (standard deviation, allowed '
            f'{math.degrees(settings.max_direction_std_rad):g}; {100 * cov.visited:.0f} % of '
            f'the sphere visited, spread {cov.spread:.2f}): turn the board longer and through '
            'more directions (each axis pointing up and down, and between)')
    warnings = []
    if cov.spread < 2.0 * settings.min_spread:
        warnings.append(f'the field directions cover some sides of the sphere more than others '
                        f'(spread {cov.spread:.2f}, {100 * cov.visited:.0f} % visited): turning '
                        f'the board about its {cov.axis_name()} axis more would make the '
                        'heading surer')
    norm = np.linalg.norm(m, axis=1)
    return MagCalibration(
        offset_t=ellipsoid.offset_t, matrix=ellipsoid.matrix, field_t=ellipsoid.field_t,
        coverage=cov, raw_norm_spread=_robust_sigma(norm) / float(np.median(norm)),
        residual=residual, outliers=outliers, offset_std_t=fit.offset_std_t,
        direction_std_rad=fit.direction_std_rad, samples=len(m),
        warnings=tuple(warnings))


def format_calibration(result):
    """Return the human-readable summary of a :class:`MagCalibration`."""
    cov = result.coverage
    lines = [f'magnetometer: {result.samples} field samples; coverage {100 * cov.visited:.0f} % '
             f'of the sphere of directions, spread {cov.spread:.2f} (1 even, 0 one plane; '
             f'least across the board\'s {cov.axis_name()} axis)',
             '  hard iron uT ' + ' '.join(f'{v * 1e6:8.3f} +-{s * 1e6:.3f}'
                                          for v, s in zip(result.offset_t, result.offset_std_t))]
    for row in range(3):
        lines.append(('  soft iron S  ' if row == 0 else '               ')
                     + ' '.join(f'{value:9.5f}' for value in result.matrix[row]))
    lines.append(f'  field {result.field_t * 1e6:.2f} uT; its norm varies by '
                 f'{100 * result.raw_norm_spread:.2f} % raw, {100 * result.residual:.2f} % '
                 f'calibrated (robust RMS); direction uncertainty '
                 f'{math.degrees(result.direction_std_rad):.3f} deg; '
                 f'{100 * result.outliers:.1f} % of the samples weighted down')
    lines += [f'warning: {text}' for text in result.warnings]
    return '\n'.join(lines)
