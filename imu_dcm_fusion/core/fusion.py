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

"""The PI-corrected quaternion filter: its state, its update and what it reports.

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

import enum
import math
from typing import NamedTuple

import numpy as np

from imu_dcm_fusion.core import kernel
from imu_dcm_fusion.core.compiled_kernel import batch_outputs, compiled as _compiled
from imu_dcm_fusion.core.filter_settings import FilterSettings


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


class Rejection(enum.StrEnum):
    """Why a sample, or its accelerometer part, was not used (``FilterStatus.rejected``).

    The values are the words the node counts on ``/diagnostics``
    (``rejected: gap``, ``gyro only: accel saturated``); a
    :class:`enum.StrEnum`, so that each member is its word wherever a
    string goes, and ``NONE`` is false.
    """

    NONE = ''
    """All of the sample was used."""
    NO_GRAVITY = 'no gravity direction'
    """The accelerometer's norm was too small (free fall?): the gyro alone was integrated."""
    ACCEL_SATURATED = 'accel saturated'
    """An accelerometer axis was at full scale: the gyro alone was integrated."""
    NON_FINITE = 'non-finite input'
    """NaN or infinity in the sample: not used."""
    GYRO_OUT_OF_RANGE = 'gyro out of range'
    """A gyro reading above ``max_gyro_rad_s``: not used."""
    ACCEL_OUT_OF_RANGE = 'accel out of range'
    """An accelerometer reading above ``max_accel_m_s2``: not used."""
    NON_POSITIVE_DT = 'non-positive dt'
    """A repeated or backward time: not used."""
    GAP = 'gap'
    """An interval above ``max_dt_s``: not integrated."""

    @property
    def gyro_only(self):
        """Return whether the gyro was still integrated (only the accelerometer left out)."""
        return self in GYRO_ONLY_REJECTIONS


REJECTIONS = {
    kernel.USED: Rejection.NONE,
    kernel.NO_GRAVITY: Rejection.NO_GRAVITY,
    kernel.ACCEL_SATURATED: Rejection.ACCEL_SATURATED,
    kernel.NON_FINITE: Rejection.NON_FINITE,
    kernel.GYRO_OUT_OF_RANGE: Rejection.GYRO_OUT_OF_RANGE,
    kernel.ACCEL_OUT_OF_RANGE: Rejection.ACCEL_OUT_OF_RANGE,
    kernel.NON_POSITIVE_DT: Rejection.NON_POSITIVE_DT,
    kernel.GAP: Rejection.GAP,
}
"""The :class:`Rejection` of each kernel outcome code."""
GYRO_ONLY_REJECTIONS = frozenset(REJECTIONS[code] for code in kernel.GYRO_ONLY_OUTCOMES)
"""Rejections after which the gyro was still integrated."""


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


_CALIBRATION = {kernel.CALIBRATION_OFF: Calibration.OFF,
                kernel.CALIBRATION_PENDING: Calibration.PENDING,
                kernel.CALIBRATION_RUNNING: Calibration.RUNNING,
                kernel.CALIBRATION_DONE: Calibration.DONE,
                kernel.CALIBRATION_MOVING: Calibration.MOVING}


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
    rejected: Rejection
    """Why this sample, or its accelerometer part, was not used; ``Rejection.NONE`` ('')
    when all of it was."""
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


class BatchResult(NamedTuple):
    """What :meth:`DcmFilter.update_batch` gives after each sample (VQF's ``updateBatch``).

    Row k of each field is what :meth:`DcmFilter.update` would report after
    sample k: its ``quaternion_wxyz`` and the ``status`` fields of the same
    names.
    """

    quaternion_wxyz: np.ndarray
    """Orientation, body->ENU, shape (N, 4)."""
    outcome: np.ndarray
    """The kernel's outcome code of each sample, int64, shape (N,); see :meth:`rejections`."""
    gyro_offset_rad_s: np.ndarray
    """Offset subtracted from the gyro (Eq. 10), rad/s, shape (N, 3)."""
    gyro_offset_sigma_rad_s: np.ndarray
    """Standard deviation of the offset estimate per axis, rad/s, shape (N, 3)."""
    at_rest: np.ndarray
    """Whether the rest detector saw the sensor at rest, bool, shape (N,)."""

    def rejections(self):
        """Return each sample's :class:`Rejection` (``status.rejected``), a list of N."""
        return [REJECTIONS[code] for code in self.outcome.tolist()]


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
        # What update() reports, written by the step (see kernel.readout).
        self._readout = [0.0] * kernel.N_READOUT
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
        self._readout = np.zeros(kernel.N_READOUT)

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

    def turn_heading(self, angle_rad):
        """Turn the orientation about the vertical by ``angle_rad``; tilt, offset, integral kept.

        Counter-clockwise seen from above (ENU) is positive.  What the
        filter holds in the earth frame turns with the estimate, so the tilt
        loop and the offset estimator never see the turn.  With a magnetic
        field, the heading term's reference turns too (the field's azimuth
        at yaw 0): the field then holds the turned heading from here on, as
        it holds the start's with ``initial_heading = 'zero'``, rather than
        pulling the heading back.  Before the first field sample, that
        sample keeps the turned heading whatever ``initial_heading`` says;
        :meth:`reset` returns to ``initial_heading``.

        Parameters
        ----------
        angle_rad : float

        Raises
        ------
        ValueError
            If ``angle_rad`` is not a finite number.

        """
        if isinstance(angle_rad, bool) or not isinstance(angle_rad, (int, float)) \
                or not math.isfinite(angle_rad):
            raise ValueError(f'angle_rad must be a finite number, got {angle_rad!r}')
        kernel.turn_heading(self._state, float(angle_rad))

    def zero_heading(self):
        """Set the yaw (Eq. 16) to 0 now: :meth:`turn_heading` by minus the yaw."""
        self.turn_heading(-kernel.euler(self._plain())[2])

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
        if type(gyro_rad_s) is np.ndarray:
            # Python floats at once: unpacking an array makes NumPy scalars, slow to convert.
            gyro_rad_s = gyro_rad_s.tolist()
        if type(accel_m_s2) is np.ndarray:
            accel_m_s2 = accel_m_s2.tolist()
        gx, gy, gz = gyro_rad_s
        ax, ay, az = accel_m_s2
        if mag is None and self._state[_S_MAG_STATE] == _MAG_NONE:
            outcome = (self._step or _update_read)(
                self._state, self._params, float(gx), float(gy), float(gz),
                float(ax), float(ay), float(az), float(dt_s), self._readout)
        else:
            mx, my, mz = (math.nan,) * 3 if mag is None else mag
            step = _update_mag_read if self._step is None else _compiled('update_mag_read')
            outcome = step(self._state, self._params, float(gx), float(gy), float(gz),
                           float(ax), float(ay), float(az), float(mx), float(my), float(mz),
                           float(dt_s), self._readout)
        r = self._readout if self._step is None else self._readout.tolist()
        return _estimate(REJECTIONS[outcome], r)

    def _held(self, values):
        """Return a list of state or parameters in the form the step in use takes."""
        return values if self._step is None else np.array(values)

    def _plain(self):
        """Return the state as a list of floats, for reading."""
        s = self._state
        return s if self._step is None else s.tolist()

    @property
    def estimate(self):
        """Return the current :class:`Estimate`, its ``status.rejected`` ``Rejection.NONE``."""
        r = [0.0] * kernel.N_READOUT
        kernel.readout(self._plain(), r)
        return _estimate(Rejection.NONE, r)

    @property
    def status(self):
        """Return the current :class:`FilterStatus`."""
        return self.estimate.status

    @property
    def quaternion_wxyz(self):
        """Return the current orientation, body->ENU, ``(w, x, y, z)``."""
        return tuple(self._plain()[kernel.S_QW:kernel.S_QZ + 1])

    def update_batch(self, gyro_rad_s, accel_m_s2, dt_s, compiled=None, mag=None):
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
        mag : array_like, shape (N, 3), optional
            Field samples as for :meth:`update`; a row with a NaN is no new
            sample.  None: the 6-axis loop (unless a field was used before).

        Returns
        -------
        BatchResult
            The orientation, outcome, gyro offset, its uncertainty and the
            rest flag after each sample.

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
        n = len(dt)
        if mag is None and self._state[kernel.S_MAG_STATE] != kernel.MAG_NONE:
            mag = np.full((n, 3), math.nan)
        if mag is not None:
            mag = np.ascontiguousarray(mag, dtype=float)
            if mag.shape != (n, 3):
                raise ValueError(f'mag must have shape ({n}, 3), got {mag.shape}')
        result = BatchResult(*batch_outputs(n))
        name = 'run' if mag is None else 'run_mag'
        run = _compiled(name) if compiled is None or compiled else None
        if compiled and run is None:
            raise RuntimeError('numba is not installed: no compiled batch path')
        arrays = (gyro, accel) if mag is None else (gyro, accel, mag)
        if run is None:
            state = self._plain()
            getattr(kernel, name)(state, np.asarray(self._params).tolist(),
                                  *[a.tolist() for a in arrays], dt.tolist(), *result)
            self._state = self._held(state)
        else:
            state = np.array(self._state)
            run(state, np.asarray(self._params, dtype=float), *arrays, dt, *result)
            self._state = state if self._step is not None else state.tolist()
        return result


def _float_triple(name, values):
    """Return three finite floats, or raise ValueError naming the argument."""
    try:
        triple = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be 3 numbers, got {values!r}') from None
    if len(triple) != 3 or not all(math.isfinite(v) for v in triple):
        raise ValueError(f'{name} must be 3 finite numbers, got {values!r}')
    return triple


# The per-sample path's names, bound once: update() runs at the IMU's rate.
_update_read = kernel.update_read
_update_mag_read = kernel.update_mag_read
_S_MAG_STATE = kernel.S_MAG_STATE
_MAG_NONE = kernel.MAG_NONE
_QUATERNION = slice(kernel.R_QUATERNION, kernel.R_QUATERNION + 4)
_EULER = slice(kernel.R_EULER, kernel.R_EULER + 3)
_OFFSET = slice(kernel.R_OFF, kernel.R_OFF + 3)
_INTEGRAL = slice(kernel.R_INT, kernel.R_INT + 3)
_OFFSET_SIGMA = slice(kernel.R_OFF_SIGMA, kernel.R_OFF_SIGMA + 3)
# A NamedTuple from a tuple of its fields in order, without its keyword call.
_new_tuple = tuple.__new__


def _estimate(rejected, r):
    """Return the :class:`Estimate` of the readout ``r`` (a list), with this ``rejected``."""
    # Built once per sample: positionally, from the readout converted once,
    # with its indices bound at import (see _new_tuple).
    return _new_tuple(Estimate, (tuple(r[_QUATERNION]), tuple(r[_EULER]), _status(rejected, r)))


def _status(rejected, r):
    """Return the :class:`FilterStatus` of the readout ``r`` (a list), with this ``rejected``."""
    return _new_tuple(FilterStatus, (
        r[kernel.R_INITIALIZED] != 0.0, _CALIBRATION[r[kernel.R_CALIBRATION]],
        tuple(r[_OFFSET]), tuple(r[_INTEGRAL]), rejected, r[kernel.R_AT_REST] != 0.0,
        tuple(r[_OFFSET_SIGMA]), r[kernel.R_HEADING_SIGMA], _MAG_STATUS[r[kernel.R_MAG_STATE]]))


def compiled_step():
    """Return :func:`kernel.update_read` compiled by numba, ready to run; None without numba.

    For :meth:`DcmFilter.use_compiled_step`.  The first call in a process
    compiles it and the step with a field sample (seconds) or loads them
    from numba's on-disk cache; it touches no filter, so a program may call
    it on a thread of its own while a filter runs the Python step.
    """
    step = _compiled('update_read')
    if step is not None:
        # The heading term's step too, which update() takes with a field sample.
        _compiled('update_mag_read')
    return step
