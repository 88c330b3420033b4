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

"""Settings of the filter: each field validated, described, and placed in the kernel's parameters.

:class:`FilterSettings` is the one description of the filter's settings:
the ROS node declares its parameters from the fields' metadata, the
parameter file's comments and the README's table are generated from it,
and :meth:`FilterSettings.to_params` builds the kernel's flat parameter
vector from each field's ``slot``.  :class:`Estimator` and
:class:`DcmPath` name the paper's estimators (Table 1) and DCM paths
(Fig. 1).
"""

import dataclasses
import enum
import math

from imu_dcm_fusion.core import kernel
from imu_dcm_fusion.core.constants import MPU6050_GYRO_NOISE_DENSITY_RAD_S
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


_ESTIMATOR_CODES = {Estimator.GYRO: kernel.GYRO, Estimator.ACCEL: kernel.ACCEL,
                    Estimator.FULL: kernel.FULL, Estimator.PI: kernel.PI}
_PATH_CODES = {DcmPath.IMP: kernel.IMP, DcmPath.COMP: kernel.COMP}
_INITIAL_HEADING_CODES = {InitialHeading.MAGNETIC: 1, InitialHeading.ZERO: 0}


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


def _setting(default, description, low=None, high=None, low_inclusive=True, *, slot, codes=None):
    """Declare a settings field: its description, its valid range for numbers, its kernel slot.

    ``slot`` is the field's index in the kernel's parameter vector
    (``kernel.P_*``); ``codes`` maps an enum field's members to the numbers
    the kernel takes there (a number or flag field is taken as it is).
    """
    metadata = {'description': description, 'slot': slot}
    if low is not None:
        metadata['range'] = (low, high, low_inclusive)
    if codes is not None:
        metadata['codes'] = codes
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
        0.55, 'proportional gain of the PI correction (Eq. 15), 1/s', 0.0, 1e4,
        slot=kernel.P_KP)
    ki: float = _setting(
        0.0, 'integral gain of the PI correction (Eq. 15), 1/s^2; the offset estimator does '
        'its work by default', 0.0, 1e4,
        slot=kernel.P_KI)
    calibration_time: float = _setting(
        1.0, 'gyro-offset averaging window at start, at rest, s (Eq. 10); 0 = none', 0.0, 3600.0,
        slot=kernel.P_CAL_TIME)
    estimator: Estimator = _setting(
        Estimator.PI, "estimator of the paper: 'gyro', 'accel', 'full' or 'pi'",
        slot=kernel.P_ESTIMATOR, codes=_ESTIMATOR_CODES)
    dcm_path: DcmPath = _setting(
        DcmPath.IMP, "orientation update: 'imp' (Eq. 8, third-order error) or 'comp' "
        "(Eq. 4: the increment as z-y-x Euler angles, second-order error)",
        slot=kernel.P_DCM_PATH, codes=_PATH_CODES)
    accel_time_constant_s: float = _setting(
        2.25, 'time constant of the earth-frame accelerometer low-pass before the error, s; '
        '0 = raw accelerometer (Eq. 11)', 0.0, 100.0,
        slot=kernel.P_ACCEL_TAU)
    integral_limit_rad_s: float = _setting(
        math.radians(0.2), 'bound on the integral term ki*int(e dt) per axis, rad/s',
        0.0, 1e3, low_inclusive=False,
        slot=kernel.P_INT_LIMIT)
    rest_detection: bool = _setting(
        True, 're-estimate the gyro offset whenever the sensor is at rest',
        slot=kernel.P_REST)
    rest_gyro_tolerance_rad_s: float = _setting(
        math.radians(2.0), 'rest: max deviation of the gyro from its low-pass, rad/s',
        0.0, 100.0, low_inclusive=False,
        slot=kernel.P_REST_GYRO_TOL)
    rest_accel_tolerance_m_s2: float = _setting(
        0.5, 'rest: max deviation of the accelerometer from its low-pass, m/s^2',
        0.0, 1000.0, low_inclusive=False,
        slot=kernel.P_REST_ACCEL_TOL)
    rest_min_time_s: float = _setting(
        1.5, 'rest: steady for at least this long, s', 0.0, 3600.0,
        slot=kernel.P_REST_MIN_TIME)
    rest_time_constant_s: float = _setting(
        0.5, "rest: time constant of the detector's low-passes, s", 0.0, 100.0,
        low_inclusive=False,
        slot=kernel.P_REST_TAU)
    rest_offset_tolerance_rad_s: float = _setting(
        math.radians(2.0), "rest: the offset's vertical part (a slow turn about the vertical "
        'reads the same) is learnt only within 3 sigma of the estimate plus this, rad/s',
        0.0, 100.0,
        slot=kernel.P_REST_OFFSET_TOL)
    rest_horizontal_tolerance_rad_s: float = _setting(
        math.radians(0.1), "rest: the offset's horizontal part follows readings within 3 "
        'sigma of the estimate plus this (a drift); further ones only once the rest proves '
        'them (see docs/bias.md), so that the start of a slow turn is not learnt, rad/s',
        0.0, 100.0,
        slot=kernel.P_REST_HORIZONTAL_TOL)
    rest_tilt_tolerance_rad: float = _setting(
        math.radians(1.0), 'rest: max turn of the gravity direction since the rest began, '
        'so that a slow turn about a horizontal axis is not a rest, rad', 0.0, 1.0,
        low_inclusive=False,
        slot=kernel.P_REST_TILT_TOL)
    rest_offset_noise_rad_s: float = _setting(
        0.0, 'rest: error of the offset measured by 1 s of rest beyond the '
        'white noise (tremor, vibration), rad/s*sqrt(s); T seconds give this / sqrt(T)',
        0.0, 1.0,
        slot=kernel.P_REST_NOISE)
    offset_in_motion: bool = _setting(
        True, 'learn the gyro offset in motion too, from the tilt error (pi estimator with '
        'accel_time_constant_s > 0)',
        slot=kernel.P_MOTION)
    tilt_noise_rad: float = _setting(
        math.radians(0.29), 'offset in motion: tilt error per accelerometer time constant '
        'that the offset does not explain (linear acceleration, scale errors), rad',
        0.0, 1.0, low_inclusive=False,
        slot=kernel.P_TILT_NOISE)
    initial_tilt_sigma_rad: float = _setting(
        math.radians(5.0), "offset in motion: error of the first sample's tilt (linear "
        'acceleration at the start), estimated with the offset so that its decay through the '
        'loop is not taken for one, rad', 0.0, 3.2, low_inclusive=False,
        slot=kernel.P_INITIAL_TILT_SIGMA)
    gyro_offset_max_rad_s: float = _setting(
        math.radians(20.0), 'bound on each axis of the learnt offset, rad/s '
        '(MPU6050: +-20 deg/s zero-rate output)', 0.0, 100.0, low_inclusive=False,
        slot=kernel.P_OFFSET_MAX)
    gyro_noise_density_rad_s: float = _setting(
        MPU6050_GYRO_NOISE_DENSITY_RAD_S,
        'gyro white-noise density, rad/s/sqrt(Hz) (MPU6050: 0.005 deg/s)',
        0.0, 1.0, low_inclusive=False,
        slot=kernel.P_GYRO_NOISE)
    offset_random_walk_rad_s: float = _setting(
        math.radians(0.0045), 'random walk of the gyro offset, rad/s/sqrt(s): how fast the '
        'estimate follows a drifting offset', 0.0, 1.0,
        slot=kernel.P_OFFSET_WALK)
    offset_sigma_max_rad_s: float = _setting(
        math.radians(10.0), 'uncertainty of an unknown gyro offset (a start without '
        'calibration or stored offset) and cap on its growth, rad/s', 0.0, 100.0,
        low_inclusive=False,
        slot=kernel.P_OFFSET_SIGMA_MAX)
    calibration_gyro_tolerance_rad_s: float = _setting(
        0.05, 'calibration aborts (moving) if a gyro sample is further than this from the '
        "window's mean, rad/s", 0.0, 100.0, low_inclusive=False,
        slot=kernel.P_CAL_GYRO_TOL)
    calibration_accel_tolerance_m_s2: float = _setting(
        0.5, 'calibration aborts (moving) if an accelerometer sample is further than this '
        "from the window's mean, m/s^2", 0.0, 1000.0, low_inclusive=False,
        slot=kernel.P_CAL_ACCEL_TOL)
    min_accel_m_s2: float = _setting(
        1.0, 'below this accelerometer norm there is no gravity direction (free fall): '
        'gyro only, m/s^2', 0.0, 100.0,
        slot=kernel.P_MIN_ACCEL)
    accel_saturation_m_s2: float = _setting(
        0.0, 'an accelerometer axis at or above this is clipped: gyro only, m/s^2; '
        '0 = unknown', 0.0, 1e4,
        slot=kernel.P_ACCEL_SATURATION)
    max_gyro_rad_s: float = _setting(
        100.0, 'gyro readings above this are rejected as implausible, rad/s', 0.0, 1e4,
        low_inclusive=False,
        slot=kernel.P_MAX_GYRO)
    max_accel_m_s2: float = _setting(
        1000.0, 'accelerometer readings above this are rejected as implausible, m/s^2',
        0.0, 1e5, low_inclusive=False,
        slot=kernel.P_MAX_ACCEL)
    max_dt_s: float = _setting(
        1.0, 'a longer gap between samples is not integrated, s', 0.0, 3600.0,
        low_inclusive=False,
        slot=kernel.P_MAX_DT)
    mag_gain: float = _setting(
        0.09, 'heading: gain of the magnetic heading error in the correction (Eq. 15 plus '
        'the heading term), 1/s; 0 = the field is watched but never corrects', 0.0, 1e3,
        slot=kernel.P_MAG_GAIN)
    mag_norm_tolerance: float = _setting(
        0.15, 'heading: a field whose norm is further than this fraction from the learnt '
        'norm is a disturbance', 0.0, 10.0, low_inclusive=False,
        slot=kernel.P_MAG_NORM_TOL)
    mag_dip_tolerance_rad: float = _setting(
        math.radians(10.0), 'heading: a field whose dip is further than this from the '
        'learnt dip is a disturbance, rad', 0.0, math.pi, low_inclusive=False,
        slot=kernel.P_MAG_DIP_TOL)
    mag_reference_time_constant_s: float = _setting(
        30.0, "heading: time constant of the learnt field norm and dip, s", 0.0, 1e5,
        low_inclusive=False,
        slot=kernel.P_MAG_REF_TAU)
    mag_new_field_time_s: float = _setting(
        20.0, 'heading: a disturbance whose norm and dip stay steady this long while the '
        'sensor turns is a new place, and its field the new reference, s', 0.0, 1e5,
        slot=kernel.P_MAG_NEW_TIME)
    mag_heading_sigma_rad: float = _setting(
        math.radians(2.0), "heading: standard deviation of the heading while the field is "
        "trusted, rad (orientation covariance's yaw)", 0.0, math.pi, low_inclusive=False,
        slot=kernel.P_MAG_HEADING_NOISE)
    initial_heading: InitialHeading = _setting(
        InitialHeading.MAGNETIC, "heading: at the first field sample, 'magnetic' (yaw from "
        "the field) or 'zero' (yaw 0 there, held by the field)",
        slot=kernel.P_MAG_INITIAL, codes=_INITIAL_HEADING_CODES)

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
        """Return the kernel's parameter vector (a list of floats), each field at its slot."""
        params = [0.0] * kernel.N_PARAMS
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            codes = field.metadata.get('codes')
            params[field.metadata['slot']] = float(value if codes is None else codes[value])
        return params
