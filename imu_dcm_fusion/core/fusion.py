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

"""The PI-corrected quaternion filter: validated settings, state and update.

The filter fuses gyro rates and the accelerometer's gravity direction as in
Barraza-Madrigal et al. (2014):

1. ``sigma_gyro = (omega - omega_off) dt`` with ``omega_off`` the mean gyro
   over the first ``calibration_time`` seconds (Eq. 10);
2. ``v = a / |a|`` (Eq. 11) and the predicted gravity ``v_hat`` from the
   DCM (Eqs. 5, 12);
3. the error ``e = v x v_hat`` (Eq. 13);
4. ``sigma = sigma_gyro + (Kp e + Ki integral(e dt)) dt`` (Eqs. 14-15);
5. ``q <- normalise(q + q ⊗ [0, sigma] / 2)`` (Eqs. 8-9), or ``sigma``'s
   components composed as z-y-x Euler angles (Eq. 4, accurate to second
   order only: see ``DcmPath.COMP``);
6. roll, pitch and yaw from the DCM (Eq. 16).

Beyond the paper, each a setting (``FilterSettings.paper()`` turns them
off): ``v`` from the accelerometer low-passed in the estimated earth frame
(``accel_time_constant_s``), the gyro offset re-estimated whenever the
sensor is at rest (``rest_*``) and learnt in motion from the tilt loop's
error (``offset_in_motion``; docs/bias.md derives it), with its
uncertainty in ``FilterStatus`` and a stored offset accepted by
:meth:`DcmFilter.set_gyro_offset`, and the integral bounded and paused at
rest (``integral_limit_rad_s``).  The per-sample arithmetic lives in
:mod:`imu_dcm_fusion.core.kernel`; this module validates settings and wraps the
state.

Usage::

    f = DcmFilter()                        # the defaults; FilterSettings.paper() for the paper's
    f.set_settings(f.settings.replace(kp=0.8))
    estimate = f.update(gyro_rad_s, accel_m_s2, dt_s)
    estimate.quaternion_wxyz, estimate.euler_rad, estimate.status
    f.use_compiled_step(compiled_step())   # numba installed: the same results, less CPU
"""

import dataclasses
import enum
import math
from typing import NamedTuple

import numpy as np

from imu_dcm_fusion.core import kernel
from imu_dcm_fusion.core.settings_error import SettingsError


class Estimator(str, enum.Enum):
    """The four estimators compared in the paper (Table 1, Fig. 2)."""

    GYRO = 'gyro'
    """Gyro integration only (sigma_gyro): low noise, drifts."""
    ACCEL = 'accel'
    """Accelerometer tilt only (sigma_accel): no drift, noisy, no yaw."""
    FULL = 'full'
    """Gyro plus the whole error each sample (sigma_gyro & sigma_accel)."""
    PI = 'pi'
    """Gyro plus the PI-controlled error ((sigma_gyro & sigma_accel) & PI)."""


class DcmPath(str, enum.Enum):
    """How the rotation increment updates the orientation (Fig. 1)."""

    IMP = 'imp'
    """Q_imp: first-order quaternion product (Eqs. 7-9)."""
    COMP = 'comp'
    """Q_comp: the increment's components as z-y-x Euler angles (Eq. 4).

    Not the exact rotation by sigma: the Euler composition's cross terms
    are a second-order error, per step up to 2.9e-5 rad at 0.01 rad steps
    and 7.2e-4 rad at 0.05 rad, against 8.3e-8 and 1.0e-5 for ``IMP``.
    """


class InitialHeading(str, enum.Enum):
    """Where the heading starts when the first field sample arrives."""

    MAGNETIC = 'magnetic'
    """Yaw is the magnetic heading: 0 with the x axis pointing to magnetic north (9-axis)."""
    ZERO = 'zero'
    """Yaw is 0 at the first field sample, and the field holds it against drift from there."""


class MagStatus(str, enum.Enum):
    """What the heading term made of the latest field sample."""

    NONE = 'none'
    """No field sample yet: 6-axis, the heading unknown."""
    USED = 'used'
    """The field agreed with the learnt reference and corrected the heading."""
    DISTURBED = 'disturbed'
    """The field's norm or dip left the reference: rejected, the heading runs on the gyro."""
    NEW_FIELD = 'new field'
    """A new field, steady while the sensor turned, replaced the reference."""


_MAG_STATUS = {kernel.MAG_NONE: MagStatus.NONE, kernel.MAG_USED: MagStatus.USED,
               kernel.MAG_DISTURBED: MagStatus.DISTURBED,
               kernel.MAG_NEW_FIELD: MagStatus.NEW_FIELD}


REASONS = {
    kernel.USED: '',
    kernel.NO_GRAVITY: 'no gravity direction',
    kernel.ACCEL_SATURATED: 'accel saturated',
    kernel.NON_FINITE: 'non-finite input',
    kernel.GYRO_OUT_OF_RANGE: 'gyro out of range',
    kernel.ACCEL_OUT_OF_RANGE: 'accel out of range',
    kernel.NON_POSITIVE_DT: 'non-positive dt',
    kernel.GAP: 'gap',
}
"""Reason reported in ``FilterStatus.rejected`` for each kernel outcome code."""
GYRO_ONLY_REASONS = frozenset(REASONS[code] for code in kernel.GYRO_ONLY_OUTCOMES)
"""Reasons after which the gyro was still integrated (only the accelerometer was left out)."""
_ESTIMATOR_CODES = {Estimator.GYRO: kernel.GYRO, Estimator.ACCEL: kernel.ACCEL,
                    Estimator.FULL: kernel.FULL, Estimator.PI: kernel.PI}
_PATH_CODES = {DcmPath.IMP: kernel.IMP, DcmPath.COMP: kernel.COMP}


def _check_number(name, value, low, high, low_inclusive=True):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SettingsError(f'{name} must be a number, got {value!r}')
    if not math.isfinite(value):
        raise SettingsError(f'{name} must be finite, got {value!r}')
    too_low = value < low if low_inclusive else value <= low
    if too_low or value > high:
        bracket = '[' if low_inclusive else '('
        raise SettingsError(f'{name} must be in {bracket}{low}, {high}], got {value!r}')


def _check_choice(name, value, kind):
    try:
        return kind(value)
    except ValueError:
        choices = ', '.join(repr(member.value) for member in kind)
        raise SettingsError(f'{name} must be one of {choices}, got {value!r}') from None


def _setting(default, description, low=None, high=None, low_inclusive=True):
    """Declare a settings field with its description and, for numbers, its valid range."""
    metadata = {'description': description}
    if low is not None:
        metadata['range'] = (low, high, low_inclusive)
    return dataclasses.field(default=default, metadata=metadata)


@dataclasses.dataclass(frozen=True)
class FilterSettings:
    """Settings of :class:`DcmFilter`, validated on construction.

    Each field's metadata holds a ``description`` and, for numbers, its
    ``range`` ``(low, high, low_inclusive)``; :meth:`fields` lists them
    (the ROS node declares its parameters from it).  The defaults are the
    filter chosen by cross-validation on the BROAD trials (see the
    README); :meth:`paper` gives the paper's plain PI filter.

    Raises
    ------
    SettingsError
        On construction, naming the field, if any value is out of range.

    """

    kp: float = _setting(
        0.55, 'proportional gain of the PI correction (Eq. 15), 1/s', 0.0, 1e4)
    ki: float = _setting(
        0.0, 'integral gain of the PI correction (Eq. 15), 1/s^2; the offset estimator does '
        'its work by default', 0.0, 1e4)
    calibration_time: float = _setting(
        1.0, 'gyro-offset averaging window at start, at rest, s (Eq. 10); 0 = none', 0.0, 3600.0)
    estimator: Estimator = _setting(
        Estimator.PI, "estimator of the paper: 'gyro', 'accel', 'full' or 'pi'")
    dcm_path: DcmPath = _setting(
        DcmPath.IMP, "orientation update: 'imp' (Eq. 8, third-order error) or 'comp' "
        "(Eq. 4: the increment as z-y-x Euler angles, second-order error)")
    accel_time_constant_s: float = _setting(
        2.25, 'time constant of the earth-frame accelerometer low-pass before the error, s; '
        '0 = raw accelerometer (Eq. 11)', 0.0, 100.0)
    integral_limit_rad_s: float = _setting(
        math.radians(0.2), 'bound on the integral term ki*int(e dt) per axis, rad/s',
        0.0, 1e3, low_inclusive=False)
    rest_detection: bool = _setting(
        True, 're-estimate the gyro offset whenever the sensor is at rest')
    rest_gyro_tolerance_rad_s: float = _setting(
        math.radians(2.0), 'rest: max deviation of the gyro from its low-pass, rad/s',
        0.0, 100.0, low_inclusive=False)
    rest_accel_tolerance_m_s2: float = _setting(
        0.5, 'rest: max deviation of the accelerometer from its low-pass, m/s^2',
        0.0, 1000.0, low_inclusive=False)
    rest_min_time_s: float = _setting(
        1.5, 'rest: steady for at least this long, s', 0.0, 3600.0)
    rest_time_constant_s: float = _setting(
        0.5, "rest: time constant of the detector's low-passes, s", 0.0, 100.0,
        low_inclusive=False)
    rest_offset_tolerance_rad_s: float = _setting(
        math.radians(2.0), "rest: the offset's vertical part (a slow turn about the vertical "
        'reads the same) is learnt only within 3 sigma of the estimate plus this, rad/s',
        0.0, 100.0)
    rest_horizontal_tolerance_rad_s: float = _setting(
        math.radians(0.1), "rest: the offset's horizontal part follows readings within 3 "
        'sigma of the estimate plus this (a drift); further ones only once the rest proves '
        'them (see docs/bias.md), so that the start of a slow turn is not learnt, rad/s',
        0.0, 100.0)
    rest_tilt_tolerance_rad: float = _setting(
        math.radians(1.0), 'rest: max turn of the gravity direction since the rest began, '
        'so that a slow turn about a horizontal axis is not a rest, rad', 0.0, 1.0,
        low_inclusive=False)
    rest_offset_noise_rad_s: float = _setting(
        0.0, 'rest: error of the offset measured by 1 s of rest beyond the '
        'white noise (tremor, vibration), rad/s*sqrt(s); T seconds give this / sqrt(T)',
        0.0, 1.0)
    offset_in_motion: bool = _setting(
        True, 'learn the gyro offset in motion too, from the tilt error (pi estimator with '
        'accel_time_constant_s > 0)')
    tilt_noise_rad: float = _setting(
        math.radians(0.29), 'offset in motion: tilt error per accelerometer time constant '
        'that the offset does not explain (linear acceleration, scale errors), rad',
        0.0, 1.0, low_inclusive=False)
    initial_tilt_sigma_rad: float = _setting(
        math.radians(5.0), "offset in motion: error of the first sample's tilt (linear "
        'acceleration at the start), estimated with the offset so that its decay through the '
        'loop is not taken for one, rad', 0.0, 3.2, low_inclusive=False)
    gyro_offset_max_rad_s: float = _setting(
        math.radians(20.0), 'bound on each axis of the learnt offset, rad/s '
        '(MPU6050: +-20 deg/s zero-rate output)', 0.0, 100.0, low_inclusive=False)
    gyro_noise_density_rad_s: float = _setting(
        math.radians(0.005), 'gyro white-noise density, rad/s/sqrt(Hz) (MPU6050: 0.005 deg/s)',
        0.0, 1.0, low_inclusive=False)
    offset_random_walk_rad_s: float = _setting(
        math.radians(0.0045), 'random walk of the gyro offset, rad/s/sqrt(s): how fast the '
        'estimate follows a drifting offset', 0.0, 1.0)
    offset_sigma_max_rad_s: float = _setting(
        math.radians(10.0), 'uncertainty of an unknown gyro offset (a start without '
        'calibration or stored offset) and cap on its growth, rad/s', 0.0, 100.0,
        low_inclusive=False)
    calibration_gyro_tolerance_rad_s: float = _setting(
        0.05, 'calibration aborts (moving) if a gyro sample is further than this from the '
        "window's mean, rad/s", 0.0, 100.0, low_inclusive=False)
    calibration_accel_tolerance_m_s2: float = _setting(
        0.5, 'calibration aborts (moving) if an accelerometer sample is further than this '
        "from the window's mean, m/s^2", 0.0, 1000.0, low_inclusive=False)
    min_accel_m_s2: float = _setting(
        1.0, 'below this accelerometer norm there is no gravity direction (free fall): '
        'gyro only, m/s^2', 0.0, 100.0)
    accel_saturation_m_s2: float = _setting(
        0.0, 'an accelerometer axis at or above this is clipped: gyro only, m/s^2; '
        '0 = unknown', 0.0, 1e4)
    max_gyro_rad_s: float = _setting(
        100.0, 'gyro readings above this are rejected as implausible, rad/s', 0.0, 1e4,
        low_inclusive=False)
    max_accel_m_s2: float = _setting(
        1000.0, 'accelerometer readings above this are rejected as implausible, m/s^2',
        0.0, 1e5, low_inclusive=False)
    max_dt_s: float = _setting(
        1.0, 'a longer gap between samples is not integrated, s', 0.0, 3600.0,
        low_inclusive=False)
    mag_gain: float = _setting(
        0.09, 'heading: gain of the magnetic heading error in the correction (Eq. 15 plus '
        'the heading term), 1/s; 0 = the field is watched but never corrects', 0.0, 1e3)
    mag_norm_tolerance: float = _setting(
        0.15, 'heading: a field whose norm is further than this fraction from the learnt '
        'norm is a disturbance', 0.0, 10.0, low_inclusive=False)
    mag_dip_tolerance_rad: float = _setting(
        math.radians(10.0), 'heading: a field whose dip is further than this from the '
        'learnt dip is a disturbance, rad', 0.0, math.pi, low_inclusive=False)
    mag_reference_time_constant_s: float = _setting(
        30.0, "heading: time constant of the learnt field norm and dip, s", 0.0, 1e5,
        low_inclusive=False)
    mag_new_field_time_s: float = _setting(
        20.0, 'heading: a disturbance whose norm and dip stay steady this long while the '
        'sensor turns is a new place, and its field the new reference, s', 0.0, 1e5)
    mag_heading_sigma_rad: float = _setting(
        math.radians(2.0), "heading: standard deviation of the heading while the field is "
        "trusted, rad (orientation covariance's yaw)", 0.0, math.pi, low_inclusive=False)
    initial_heading: InitialHeading = _setting(
        InitialHeading.MAGNETIC, "heading: at the first field sample, 'magnetic' (yaw from "
        "the field) or 'zero' (yaw 0 there, held by the field)")

    def __post_init__(self):
        """Validate every field; normalise the enum fields given as strings."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if 'range' in field.metadata:
                _check_number(field.name, value, *field.metadata['range'])
            elif field.type is bool or isinstance(field.default, bool):
                if not isinstance(value, bool):
                    raise SettingsError(f'{field.name} must be true or false, got {value!r}')
            else:
                object.__setattr__(self, field.name, _check_choice(field.name, value,
                                                                   type(field.default)))

    @classmethod
    def paper(cls, **changes):
        """Return the paper's plain PI filter (Kp = 0.1, Ki = 0, raw accelerometer, no rest)."""
        plain = dict(kp=0.1, ki=0.0, accel_time_constant_s=0.0, integral_limit_rad_s=1e3,
                     rest_detection=False, offset_in_motion=False)
        plain.update(changes)
        return cls(**plain)

    @classmethod
    def fields(cls):
        """Return the settings' ``dataclasses.Field`` objects, in declaration order."""
        return dataclasses.fields(cls)

    def replace(self, **changes):
        """Return a copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)

    def to_params(self):
        """Return the kernel's parameter vector (a list of floats)."""
        params = [0.0] * kernel.N_PARAMS
        params[kernel.P_KP] = self.kp
        params[kernel.P_KI] = self.ki
        params[kernel.P_CAL_TIME] = self.calibration_time
        params[kernel.P_ESTIMATOR] = _ESTIMATOR_CODES[self.estimator]
        params[kernel.P_DCM_PATH] = _PATH_CODES[self.dcm_path]
        params[kernel.P_CAL_GYRO_TOL] = self.calibration_gyro_tolerance_rad_s
        params[kernel.P_CAL_ACCEL_TOL] = self.calibration_accel_tolerance_m_s2
        params[kernel.P_MIN_ACCEL] = self.min_accel_m_s2
        params[kernel.P_ACCEL_TAU] = self.accel_time_constant_s
        params[kernel.P_INT_LIMIT] = self.integral_limit_rad_s
        params[kernel.P_REST] = self.rest_detection
        params[kernel.P_REST_GYRO_TOL] = self.rest_gyro_tolerance_rad_s
        params[kernel.P_REST_ACCEL_TOL] = self.rest_accel_tolerance_m_s2
        params[kernel.P_REST_MIN_TIME] = self.rest_min_time_s
        params[kernel.P_REST_TAU] = self.rest_time_constant_s
        params[kernel.P_REST_OFFSET_TOL] = self.rest_offset_tolerance_rad_s
        params[kernel.P_GYRO_NOISE] = self.gyro_noise_density_rad_s
        params[kernel.P_OFFSET_WALK] = self.offset_random_walk_rad_s
        params[kernel.P_OFFSET_SIGMA_MAX] = self.offset_sigma_max_rad_s
        params[kernel.P_ACCEL_SATURATION] = self.accel_saturation_m_s2
        params[kernel.P_MAX_GYRO] = self.max_gyro_rad_s
        params[kernel.P_MAX_ACCEL] = self.max_accel_m_s2
        params[kernel.P_MAX_DT] = self.max_dt_s
        params[kernel.P_MOTION] = self.offset_in_motion
        params[kernel.P_TILT_NOISE] = self.tilt_noise_rad
        params[kernel.P_REST_NOISE] = self.rest_offset_noise_rad_s
        params[kernel.P_REST_TILT_TOL] = self.rest_tilt_tolerance_rad
        params[kernel.P_OFFSET_MAX] = self.gyro_offset_max_rad_s
        params[kernel.P_REST_HORIZONTAL_TOL] = self.rest_horizontal_tolerance_rad_s
        params[kernel.P_INITIAL_TILT_SIGMA] = self.initial_tilt_sigma_rad
        params[kernel.P_MAG_GAIN] = self.mag_gain
        params[kernel.P_MAG_NORM_TOL] = self.mag_norm_tolerance
        params[kernel.P_MAG_DIP_TOL] = self.mag_dip_tolerance_rad
        params[kernel.P_MAG_REF_TAU] = self.mag_reference_time_constant_s
        params[kernel.P_MAG_NEW_TIME] = self.mag_new_field_time_s
        params[kernel.P_MAG_HEADING_NOISE] = self.mag_heading_sigma_rad
        params[kernel.P_MAG_INITIAL] = self.initial_heading == InitialHeading.MAGNETIC
        return [float(value) for value in params]


class Calibration(str, enum.Enum):
    """State of the gyro-offset calibration."""

    PENDING = 'pending'
    """Waiting for the first sample."""
    RUNNING = 'running'
    """Averaging the gyro over the window."""
    DONE = 'done'
    """The offset is the mean of a full window at rest."""
    MOVING = 'moving'
    """The sensor moved during the window: aborted, the old offset and integral are kept."""
    OFF = 'off'
    """No calibration was asked for."""


class FilterStatus(NamedTuple):
    """What the filter is doing, for diagnostics."""

    initialized: bool
    """True once an accelerometer sample set roll and pitch."""
    calibration: Calibration
    """State of the gyro-offset calibration."""
    gyro_offset_rad_s: tuple
    """Offset subtracted from the gyro (Eq. 10), rad/s."""
    integral: tuple
    """Integral of the error (Eq. 15), s; times ``ki`` it is a rate correction."""
    rejected: str
    """Why this sample, or its accelerometer part, was not used; '' when all of it was."""
    at_rest: bool
    """True while the rest detector sees the sensor at rest."""
    gyro_offset_sigma_rad_s: tuple
    """Standard deviation of the offset estimate per axis, rad/s: ``offset_sigma_max_rad_s``
    while unknown, small after a calibration, a rest or enough rotation."""
    heading_sigma_rad: float = math.pi / math.sqrt(3.0)
    """Standard deviation of the yaw, rad: ``pi / sqrt(3)`` (a uniform unknown) without a
    field, ``mag_heading_sigma_rad`` while the field is trusted, growing while it is not."""
    mag: MagStatus = MagStatus.NONE
    """What the heading term made of the latest field sample."""

    @property
    def calibrating(self):
        """Tell whether the offset window runs (or waits for its first sample)."""
        return self.calibration in (Calibration.PENDING, Calibration.RUNNING)


class Estimate(NamedTuple):
    """The filter's output after one sample."""

    quaternion_wxyz: tuple
    """Orientation, body->ENU, ``(w, x, y, z)``."""
    euler_rad: tuple
    """``(roll, pitch, yaw)`` from the DCM (Eq. 16), rad."""
    status: FilterStatus


class DcmFilter:
    """The paper's quaternion/DCM orientation filter.

    Parameters
    ----------
    settings : FilterSettings, optional
        Defaults to ``FilterSettings()``.

    Notes
    -----
    Settings are kept apart from state: :meth:`set_settings` changes gains
    without touching the orientation, :meth:`reset` clears the state and
    keeps the settings.

    """

    def __init__(self, settings=None):
        self._settings = FilterSettings() if settings is None else settings
        if not isinstance(self._settings, FilterSettings):
            raise TypeError('settings must be a FilterSettings')
        # The Python step works on lists (fast float indexing), the compiled
        # one on arrays: the state and parameters are held in the form the
        # step in use takes.
        self._step = None
        self._params = self._settings.to_params()
        self.reset()

    @property
    def compiled(self):
        """Tell whether :meth:`update` runs the numba-compiled step."""
        return self._step is not None

    def use_compiled_step(self, step):
        """Run :meth:`update` through ``step``, the result of :func:`compiled_step`.

        The state carries over: the estimate goes on from where it is, and
        the compiled step gives the Python step's results.

        Raises
        ------
        ValueError
            If ``step`` is None (numba is not installed).

        """
        if step is None:
            raise ValueError('no compiled step (numba is not installed): the Python step runs')
        self._step = step
        self._state = np.array(self._state)
        self._params = np.array(self._params)

    @property
    def settings(self):
        """Return the current :class:`FilterSettings`."""
        return self._settings

    def set_settings(self, settings):
        """Use new settings from the next sample on; the orientation does not jump.

        Parameters
        ----------
        settings : FilterSettings

        """
        if not isinstance(settings, FilterSettings):
            raise TypeError('settings must be a FilterSettings')
        self._settings = settings
        self._params = self._held(settings.to_params())
        kernel.settings_changed(self._state)

    def reset(self):
        """Forget the orientation, offset and integral; calibrate again from the next sample."""
        self._state = self._held(kernel.initial_state())
        kernel.forget_offset(self._state, self._params)
        if self._settings.calibration_time > 0.0:
            kernel.start_calibration(self._state)

    def start_calibration(self):
        """Re-estimate the gyro offset over the next ``calibration_time`` seconds.

        The sensor must be at rest; if it moves the window aborts, the
        previous offset and integral stay, and the status says ``moving``.
        """
        kernel.start_calibration(self._state)

    def set_gyro_offset(self, offset_rad_s, uncertainty_rad_s):
        """Start from a known gyro offset, such as one stored after an earlier calibration.

        The estimator then learns from this offset at the pace its
        uncertainty allows: an honest uncertainty matters, as a confident
        wrong offset is unlearnt only slowly.  A calibration window that is
        running keeps going; if it aborts, this offset is the one kept.

        Parameters
        ----------
        offset_rad_s : sequence of 3 float
            Offset per body axis, rad/s.
        uncertainty_rad_s : float or sequence of 3 float
            Its standard deviation, rad/s, for all axes or per axis.

        Raises
        ------
        ValueError
            If a value is not finite, an offset axis is beyond
            ``gyro_offset_max_rad_s`` or an uncertainty is not positive.

        """
        offset = _float_triple('offset_rad_s', offset_rad_s)
        if max(abs(v) for v in offset) > self._settings.gyro_offset_max_rad_s:
            raise ValueError(f'offset_rad_s beyond gyro_offset_max_rad_s '
                             f'({self._settings.gyro_offset_max_rad_s!r}): {offset!r}')
        if np.ndim(uncertainty_rad_s) == 0:
            uncertainty_rad_s = (uncertainty_rad_s,) * 3
        sigma = _float_triple('uncertainty_rad_s', uncertainty_rad_s)
        if min(sigma) <= 0.0:
            raise ValueError(f'uncertainty_rad_s must be positive, got {sigma!r}')
        s = self._state
        for i in range(3):
            s[kernel.S_OFF + i] = offset[i]
            s[kernel.S_INT + i] = 0.0
            if s[kernel.S_CALIBRATING]:
                s[kernel.S_OFF_BEFORE + i] = offset[i]
                s[kernel.S_INT_BEFORE + i] = 0.0
        kernel.set_offset_sigma(s, *sigma)

    def update(self, gyro_rad_s, accel_m_s2, dt_s, mag=None):
        """Advance the filter by one sample.

        Parameters
        ----------
        gyro_rad_s : sequence of 3 float
            Angular rate, body frame, rad/s (offset not removed).
        accel_m_s2 : sequence of 3 float
            Specific force, body frame, m/s^2.
        dt_s : float
            Time since the previous sample, s.  Ignored on the first sample.
        mag : sequence of 3 float or None
            A new magnetic field sample, body frame, in any unit that stays
            the same over the run (tesla for ``sensor_msgs/MagneticField``),
            hard and soft iron removed; None, or a NaN in it, when there is
            no new one.  Until the first field sample the filter is the
            6-axis filter, bit for bit.

        Returns
        -------
        Estimate
            A sample with a non-finite or implausible value, a
            non-positive ``dt_s`` or a gap above ``max_dt_s`` leaves the
            state untouched; a sample whose accelerometer gives no gravity
            direction (free fall, saturation) is integrated from the gyro
            alone.  Both are reported in ``status.rejected``.  A field
            sample never rejects the sample: ``status.mag`` says what became
            of it.

        """
        gx, gy, gz = gyro_rad_s
        ax, ay, az = accel_m_s2
        if mag is None and self._state[kernel.S_MAG_STATE] == kernel.MAG_NONE:
            outcome = (self._step or kernel.update)(
                self._state, self._params, float(gx), float(gy), float(gz),
                float(ax), float(ay), float(az), float(dt_s))
        else:
            mx, my, mz = (math.nan,) * 3 if mag is None else mag
            step = kernel.update_mag if self._step is None else _compiled('update_mag')
            outcome = step(self._state, self._params, float(gx), float(gy), float(gz),
                           float(ax), float(ay), float(az), float(mx), float(my), float(mz),
                           float(dt_s))
        return self._estimate(REASONS[outcome])

    def _held(self, values):
        """Return a list of state or parameters in the form the step in use takes."""
        return values if self._step is None else np.array(values)

    def _plain(self):
        """Return the state as a list of floats, for reading."""
        s = self._state
        return s if self._step is None else s.tolist()

    def _estimate(self, rejected):
        s = self._plain()
        return Estimate(tuple(s[kernel.S_QW:kernel.S_QZ + 1]), kernel.euler(s),
                        self._status(rejected, s))

    def _status(self, rejected, s):
        return FilterStatus(
            initialized=bool(s[kernel.S_INITIALIZED]),
            calibration=self._calibration(s),
            gyro_offset_rad_s=tuple(s[kernel.S_OFF:kernel.S_OFF + 3]),
            integral=tuple(s[kernel.S_INT:kernel.S_INT + 3]),
            rejected=rejected,
            at_rest=bool(s[kernel.S_AT_REST]),
            gyro_offset_sigma_rad_s=kernel.offset_sigma(s),
            heading_sigma_rad=math.sqrt(s[kernel.S_HEADING_VAR]),
            mag=_MAG_STATUS[s[kernel.S_MAG_STATE]],
        )

    def _calibration(self, s):
        if s[kernel.S_CALIBRATING]:
            return Calibration.RUNNING if s[kernel.S_CAL_COUNT] > 0 else Calibration.PENDING
        result = s[kernel.S_CAL_RESULT]
        if result == kernel.CAL_DONE:
            return Calibration.DONE
        if result == kernel.CAL_ABORTED_MOVING:
            return Calibration.MOVING
        return Calibration.OFF

    @property
    def status(self):
        """Return the current :class:`FilterStatus`."""
        return self._status('', self._plain())

    @property
    def quaternion_wxyz(self):
        """Return the current orientation, body->ENU, ``(w, x, y, z)``."""
        return tuple(self._plain()[kernel.S_QW:kernel.S_QZ + 1])

    def update_batch(self, gyro_rad_s, accel_m_s2, dt_s, compiled=None, outcomes=None,
                     mag=None):
        """Advance the filter over arrays of samples, exactly as :meth:`update` per sample would.

        Parameters
        ----------
        gyro_rad_s, accel_m_s2 : array_like, shape (N, 3)
            Samples as for :meth:`update`.
        dt_s : array_like, shape (N,)
            Intervals as for :meth:`update`.
        compiled : bool or None
            Use the numba-compiled loop (True), the Python one (False), or
            the compiled one when numba is installed (None).
        outcomes : numpy.ndarray of int64, shape (N,), optional
            Filled with each sample's outcome code (see :data:`REASONS`).
        mag : array_like, shape (N, 3), optional
            Field samples as for :meth:`update`; a row with a NaN is no new
            sample.  None: the 6-axis loop (unless a field was used before).

        Returns
        -------
        numpy.ndarray, shape (N, 4)
            The orientation after each sample.

        Raises
        ------
        RuntimeError
            If ``compiled`` is True and numba is not installed.
        ValueError
            If ``mag`` is not of shape (N, 3).

        """
        gyro = np.ascontiguousarray(gyro_rad_s, dtype=float)
        accel = np.ascontiguousarray(accel_m_s2, dtype=float)
        dt = np.ascontiguousarray(dt_s, dtype=float)
        if mag is None and self._state[kernel.S_MAG_STATE] != kernel.MAG_NONE:
            mag = np.full((len(dt), 3), math.nan)
        if mag is not None:
            mag = np.ascontiguousarray(mag, dtype=float)
            if mag.shape != (len(dt), 3):
                raise ValueError(f'mag must have shape ({len(dt)}, 3), got {mag.shape}')
        out = np.empty((len(dt), 4))
        codes = np.empty(len(dt), dtype=np.int64) if outcomes is None else outcomes
        name = 'run' if mag is None else 'run_mag'
        run = _compiled(name) if compiled is None or compiled else None
        if compiled and run is None:
            raise RuntimeError('numba is not installed: no compiled batch path')
        arrays = (gyro, accel) if mag is None else (gyro, accel, mag)
        if run is None:
            state = self._plain()
            getattr(kernel, name)(state, np.asarray(self._params).tolist(),
                                  *[a.tolist() for a in arrays], dt.tolist(), out, codes)
            self._state = self._held(state)
        else:
            state = np.array(self._state)
            run(state, np.asarray(self._params, dtype=float), *arrays, dt, out, codes)
            self._state = state if self._step is not None else state.tolist()
        return out


def _float_triple(name, values):
    """Return three finite floats, or raise ValueError naming the argument."""
    try:
        triple = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be 3 numbers, got {values!r}') from None
    if len(triple) != 3 or not all(math.isfinite(v) for v in triple):
        raise ValueError(f'{name} must be 3 finite numbers, got {values!r}')
    return triple


def _compiled(name):
    """Return the kernel's function ``name`` compiled by numba, or None without numba.

    numba compiles it at its first call (or loads it from its on-disk cache).
    """
    if name not in _COMPILED:
        try:
            import numba
        except ImportError:
            _COMPILED[name] = None
        else:
            # error_model='numpy' drops the zero-division checks: the kernel
            # never divides by zero, which the settings property tests check
            # (the Python path would raise), so results stay bit-identical.
            _COMPILED[name] = numba.njit(cache=True, error_model='numpy')(
                getattr(kernel, name))
    return _COMPILED[name]


_COMPILED = {}


def compiled_step():
    """Return :func:`kernel.update` compiled by numba and ready to run, or None without numba.

    For :meth:`DcmFilter.use_compiled_step`.  The first call in a process
    compiles it and the step with a field sample (seconds) or loads them
    from numba's on-disk cache; it
    touches no filter, so a program may call it on a thread of its own
    while a filter runs the Python step.
    """
    step = _compiled('update')
    if step is not None:
        state = np.array(kernel.initial_state())
        params = np.array(FilterSettings().to_params())
        step(state, params, 0.0, 0.0, 0.0, 0.0, 0.0, 9.8, 0.01)
        # The heading term's step too, which update() takes with a field sample.
        _compiled('update_mag')(state, params, 0.0, 0.0, 0.0, 0.0, 0.0, 9.8, 0.0, 2e-5, -4e-5,
                                0.01)
    return step
