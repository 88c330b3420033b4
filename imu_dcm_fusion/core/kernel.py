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

"""The per-sample filter step, in scalar arithmetic over flat state and parameter vectors.

This is the one implementation of the filter's update.  It is written so
that the same source runs as plain Python (``state`` and ``params`` as
lists, for the node and for machines without numba) and compiled by numba
(``state`` and ``params`` as float64 arrays, for the batch path over
recordings).  Hence no Python objects, no NumPy calls on small vectors, and
named indices instead of attributes.  :mod:`imu_dcm_fusion.core.fusion` wraps it
in a class with validated settings; nothing else should call it directly.

Conventions are those of :mod:`imu_dcm_fusion.core.quaternion`.

The module is long and stays one: the step and the pieces it calls (the
calibration window, the rest detector, the offset estimator at rest and
in motion, the integration) share one flat state vector whose layout is
declared at the top, and numba compiles them as one unit.  Split across
modules, every piece would import the layout of every other.
"""

import math

from imu_dcm_fusion.core.jitable import jitable as _jitable
from imu_dcm_fusion.core.quaternion_scalar import (
    euler_zyx, from_euler_zyx, multiply, rotate, rotate_back, rotation_matrix, tilt_rad)

# Estimator variants of the paper (Table 1, Fig. 2).
GYRO = 0    # integrate the offset-corrected gyro only (Eq. 10)
ACCEL = 1   # tilt from the accelerometer alone, yaw held at 0 (Eqs. 11-12)
FULL = 2    # gyro plus the whole cross-product error per sample (Eq. 14)
PI = 3      # gyro plus the PI-controlled error (Eqs. 14-15)

# DCM paths (Fig. 1).
IMP = 0     # Q_imp: first-order quaternion product q + q ⊗ [0, sigma]/2 (Eq. 8)
COMP = 1    # Q_comp: the increment's components as z-y-x Euler angles (Eq. 4), second order

# Calibration outcome codes.
CAL_NONE = 0
CAL_DONE = 1
CAL_ABORTED_MOVING = 2

# Parameter vector.
P_KP = 0                  # proportional gain, 1/s
P_KI = 1                  # integral gain, 1/s^2
P_CAL_TIME = 2            # gyro-offset calibration window, s
P_ESTIMATOR = 3           # GYRO, ACCEL, FULL or PI
P_DCM_PATH = 4            # IMP or COMP
P_CAL_GYRO_TOL = 5        # max deviation from the window's mean gyro, rad/s
P_CAL_ACCEL_TOL = 6       # max deviation from the window's mean accel, m/s^2
P_MIN_ACCEL = 7           # accel norms below this give no gravity direction, m/s^2
P_ACCEL_TAU = 8           # earth-frame accel low-pass time constant, s (0: raw accel, Eq. 11)
P_INT_LIMIT = 9           # bound on the integral's rate correction ki * int(e), rad/s per axis
P_REST = 10               # 1: detect rest and re-estimate the gyro offset there
P_REST_GYRO_TOL = 11      # max |gyro - its low-pass| at rest, rad/s
P_REST_ACCEL_TOL = 12     # max |accel - its low-pass| at rest, m/s^2
P_REST_MIN_TIME = 13      # steady this long before it counts as rest, s
P_REST_TAU = 14           # time constant of the rest detector's low-passes, s
P_REST_OFFSET_TOL = 15    # rest: the gate on the offset's vertical part, beyond 3 sigma, rad/s
P_GYRO_NOISE = 16         # gyro white-noise density, rad/s/sqrt(Hz)
P_OFFSET_WALK = 17        # random walk of the gyro offset, rad/s/sqrt(s)
P_OFFSET_SIGMA_MAX = 18   # cap on the offset's standard deviation, rad/s
P_ACCEL_SATURATION = 19   # an accel axis at or above this is clipped, m/s^2 (0: unknown)
P_MAX_GYRO = 20           # gyro readings above this are implausible, rad/s
P_MAX_ACCEL = 21          # accel readings above this are implausible, m/s^2
P_MAX_DT = 22             # longer gaps are not integrated, s
P_MOTION = 23             # 1: learn the gyro offset in motion from the tilt loop
P_TILT_NOISE = 24         # motion: std of the loop's tilt error not explained by the offset, rad
P_REST_NOISE = 25         # rest: how well a rest of 1 s measures the offset, rad/s*sqrt(s)
P_REST_TILT_TOL = 26      # rest: max turn of the gravity direction within a rest, rad
P_OFFSET_MAX = 27         # bound on each axis of the offset, rad/s
P_REST_HORIZONTAL_TOL = 28  # rest: the gate on the offset's horizontal part, beyond 3 sigma, rad/s
P_INITIAL_TILT_SIGMA = 29   # motion: std of the first sample's tilt error, rad
P_MAG_GAIN = 30           # heading: gain of the field's heading error, 1/s
P_MAG_NORM_TOL = 31       # heading: max relative deviation of the field norm from the reference
P_MAG_DIP_TOL = 32        # heading: max deviation of the dip from the reference, rad
P_MAG_REF_TAU = 33        # heading: time constant of the learnt reference, s
P_MAG_NEW_TIME = 34       # heading: a new field steady this long (and turned) is the reference, s
P_MAG_HEADING_NOISE = 35  # heading: std of the heading while the field is trusted, rad
P_MAG_INITIAL = 36        # heading: 1 starts at the magnetic heading, 0 at yaw 0
N_PARAMS = 37

# State vector.
S_QW, S_QX, S_QY, S_QZ = 0, 1, 2, 3          # orientation, body->ENU
S_OFF = 4                                    # 4..6 gyro offset, rad/s (Eq. 10)
S_INT = 7                                    # 7..9 integral of the error, s (Eq. 15)
S_INITIALIZED = 10                           # 1 once the first accel sample set roll/pitch
S_CALIBRATING = 11                           # 1 while the calibration window runs
S_CAL_ELAPSED = 12                           # time into the window, s
S_CAL_COUNT = 13                             # samples in the window
S_CAL_GYRO = 14                              # 14..16 running mean of the gyro, rad/s
S_CAL_ACCEL = 17                             # 17..19 running mean of the accel, m/s^2
S_CAL_RESULT = 20                            # CAL_NONE, CAL_DONE, CAL_ABORTED_MOVING
S_OFF_BEFORE = 21                            # 21..23 offset kept if the window aborts
S_ACCEL_EARTH = 24                           # 24..26 low-passed accel in the earth frame, m/s^2
S_REST_GYRO = 27                             # 27..29 rest detector's gyro low-pass, rad/s
S_REST_ACCEL = 30                            # 30..32 rest detector's accel low-pass, m/s^2
S_REST_TIME = 33                             # how long the signals have been steady, s
S_AT_REST = 34                               # 1 while at rest
S_CORR = 35                                  # 35..37 correction waiting for the next step, rad/s
S_DECAY_DT = 38                              # dt the two low-pass gains below are for, s
S_DECAY_ACCEL = 39                           # 1 - exp(-dt / accel tau)
S_DECAY_REST = 40                            # 1 - exp(-dt / rest tau)
# The offset's estimator (see _offset_in_motion): its covariance, over the
# offset and the first sample's tilt error; the tilt loop's shadow (its
# response to each offset axis, 2x3 row by row, to the estimate itself and
# to a tilt error); the rest detector's gravity direction.
S_OFF_COV = 41                               # 41..65 covariance 5x5 row by row, (rad/s)^2, rad^2
S_SHADOW_X = 66                              # 66..71 loop's filtered tilt per unit offset, s
S_SHADOW_PHI = 72                            # 72..77 loop's tilt per unit offset, s
S_SHADOW_MX = 78                             # 78..79 filtered tilt from the estimate, rad
S_SHADOW_MPHI = 80                           # 80..81 tilt from the estimate, rad
S_SHADOW_FREE = 82                           # 82..83 loop's free response (phi, x) to a tilt
S_TILT0 = 84                                 # 84..85 first tilt error estimate, rad
S_REST_UP = 86                               # 86..88 gravity direction at the rest's start
S_REST_MEAN = 89                             # 89..91 mean gyro since the rest began, rad/s
S_REST_DUE = 92                              # time at rest since the last rest update, s
S_MOTION_DUE = 93                            # time since the last update in motion, s
S_INT_BEFORE = 94                            # 94..96 integral kept if the window aborts
# The heading term (see update_mag); all zero until the first field sample.
S_MAG_STATE = 97                             # MAG_NONE, MAG_USED, MAG_DISTURBED, MAG_NEW_FIELD
S_MAG_ERR = 98                               # heading error not yet corrected, rad about up
S_MAG_NORTH = 99                             # azimuth of the field at heading 0, rad
S_MAG_NORM_REF = 100                         # learnt field norm, the input's unit
S_MAG_DIP_REF = 101                          # learnt dip angle, rad, positive down
S_MAG_REF_TIME = 102                         # time the reference has learnt from, s
S_MAG_CAND_NORM = 103                        # field norm since the last jump, the input's unit
S_MAG_CAND_DIP = 104                         # dip since the last jump, rad
S_MAG_CAND_TIME = 105                        # how long the field has stayed near it, s
S_MAG_CAND_TURN = 106                        # how far the sensor turned meanwhile, rad
S_MAG_SINCE = 107                            # time since the previous field sample, s
S_HEADING_VAR = 108                          # variance of the heading, rad^2
S_HEADING_TURNED = 109                       # 1: turned before a field, its first sample keeps it
N_STATE = 110

# Readout: what an estimate reports after a sample (see readout), one flat
# row, so that the caller converts one short array instead of the state.
R_QUATERNION = 0                             # 0..3 orientation, body->ENU
R_EULER = 4                                  # 4..6 roll, pitch, yaw, rad (Eq. 16)
R_OFF = 7                                    # 7..9 gyro offset, rad/s
R_INT = 10                                   # 10..12 integral of the error, s
R_OFF_SIGMA = 13                             # 13..15 offset's standard deviation, rad/s
R_HEADING_SIGMA = 16                         # heading's standard deviation, rad
R_INITIALIZED = 17                           # 1 once the first accel sample set roll/pitch
R_AT_REST = 18                               # 1 while at rest
R_CALIBRATION = 19                           # CALIBRATION_* below
R_MAG_STATE = 20                             # MAG_* below
N_READOUT = 21

# The calibration window as the readout reports it.
CALIBRATION_OFF = 0       # none asked for
CALIBRATION_PENDING = 1   # waiting for its first sample
CALIBRATION_RUNNING = 2   # averaging
CALIBRATION_DONE = 3      # a full window at rest set the offset
CALIBRATION_MOVING = 4    # aborted: the sensor moved

# The estimator's vector: offset x, y, z (rad/s), first tilt error x, y (rad).
_N_EST = 5

# Outcome of a sample, for the caller's diagnostics: each a distinct code.
USED = 0                  # gyro and accelerometer both used
NO_GRAVITY = 1            # accel norm too small (free fall?): gyro only
ACCEL_SATURATED = 2       # an accel axis at full scale: gyro only
NON_FINITE = 3            # NaN or infinity somewhere
GYRO_OUT_OF_RANGE = 4     # above P_MAX_GYRO
ACCEL_OUT_OF_RANGE = 5    # above P_MAX_ACCEL
NON_POSITIVE_DT = 6       # repeated or backward time
GAP = 7                   # dt above P_MAX_DT
# The outcomes after which the gyro part was still integrated; after the
# others the sample left the state alone.
GYRO_ONLY_OUTCOMES = (NO_GRAVITY, ACCEL_SATURATED)

# What the heading term made of the latest field sample.
MAG_NONE = 0              # no field sample yet: 6-axis, the heading unknown
MAG_USED = 1              # the field agreed with the reference and corrected the heading
MAG_DISTURBED = 2         # the field's norm or dip left the reference: heading from the gyro
MAG_NEW_FIELD = 3         # a new field, steady long enough, replaced the reference

# Variance of a heading known to be nothing more than some angle: uniform
# over [-pi, pi).
UNKNOWN_HEADING_VAR = math.pi ** 2 / 3.0

# A new field only replaces the reference once the sensor has turned this
# far while it stayed steady: the field of a magnet carried with the sensor
# changes its norm and dip with the sensor's orientation, the earth's (in
# a new place) does not.
_MAG_NEW_TURN_RAD = 1.0

# Below this |norm^2 - 1| a third-order series normalises as well as sqrt
# does: its relative error, 35/128 of the fourth power, stays under 3e-17.
# A step of sigma raises norm^2 by |sigma|^2 / 4, so this covers steps
# below 0.02 rad (5.7 rad/s at 285 Hz); faster turns take the square root.
_SERIES_NORM2_TOL = 1e-4

# A motion check against a mean of a single sample would only see noise.
_CAL_MIN_SAMPLES = 4

# The offset's Kalman updates run this many times per time constant of the
# low-passes they read (the rest detector's, and the earth-frame accel's of
# the tilt loop), each with the information of the time since the previous
# one (their variances scale as 1 / time).  Five per time constant see the
# signals move by under a fifth of a step between updates: with the
# defaults that is 10 Hz, and BROAD, the pendulum's segments and the
# simulated trials score alike from 50 Hz down to 5 Hz (docs/bias.md), while
# each update skipped saves a fast sensor's samples their share of it (the
# batch: a quarter of its time per sample at 50 Hz).  The slack makes a rate
# whose period divides the interval fire on the same sample whatever the
# last bit of its dt (stamps in ns or in s).
_OFFSET_UPDATES_PER_TIME_CONSTANT = 5.0
_OFFSET_UPDATE_SLACK_S = 1e-9
# Never more often than the former fixed 50 Hz: an update's noise variance
# grows as 1 / its interval, infinite for the tiniest time constants.
_MIN_OFFSET_UPDATE_INTERVAL_S = 0.02

# The loop's free response to the first tilt error decays as exp(-kp t);
# left alone it reaches the subnormal floats after some twenty minutes,
# where every operation on it costs an x86 core a microcode assist (of the
# order of a hundred cycles: the batch ran 1.8x slower) and where rounding
# stalls it short of zero for good.  Below this it is set to zero: 1e-100
# of a tilt error under a radian is nothing beside the loop's tilt noise.
_FREE_RESPONSE_FLOOR = 1e-100


def initial_state():
    """Return a fresh state list: identity orientation, zero offset, not initialised."""
    state = [0.0] * N_STATE
    state[S_QW] = 1.0
    state[S_HEADING_VAR] = UNKNOWN_HEADING_VAR
    return state


@_jitable
def start_calibration(state):
    """Open a new gyro-offset window; the current offset and integral are kept if it aborts."""
    state[S_CALIBRATING] = 1.0
    state[S_CAL_ELAPSED] = 0.0
    state[S_CAL_COUNT] = 0.0
    state[S_CAL_RESULT] = CAL_NONE
    for i in range(3):
        state[S_CAL_GYRO + i] = 0.0
        state[S_CAL_ACCEL + i] = 0.0
        state[S_OFF_BEFORE + i] = state[S_OFF + i]
        state[S_INT_BEFORE + i] = state[S_INT + i]
        # A pending correction was made for the offset the window replaces.
        state[S_CORR + i] = 0.0


@_jitable
def _calibrate(state, params, gx, gy, gz, ax, ay, az, dt_s):
    """Add one sample to the offset window: running mean (Eq. 10), aborting on motion."""
    n = state[S_CAL_COUNT]
    if n >= _CAL_MIN_SAMPLES:
        dg = math.sqrt((gx - state[S_CAL_GYRO]) ** 2 + (gy - state[S_CAL_GYRO + 1]) ** 2
                       + (gz - state[S_CAL_GYRO + 2]) ** 2)
        da = math.sqrt((ax - state[S_CAL_ACCEL]) ** 2 + (ay - state[S_CAL_ACCEL + 1]) ** 2
                       + (az - state[S_CAL_ACCEL + 2]) ** 2)
        if dg > params[P_CAL_GYRO_TOL] or da > params[P_CAL_ACCEL_TOL]:
            for i in range(3):
                state[S_OFF + i] = state[S_OFF_BEFORE + i]
                state[S_INT + i] = state[S_INT_BEFORE + i]
            state[S_CALIBRATING] = 0.0
            state[S_CAL_RESULT] = CAL_ABORTED_MOVING
            return
    n += 1.0
    state[S_CAL_COUNT] = n
    g = (gx, gy, gz)
    a = (ax, ay, az)
    for i in range(3):
        state[S_CAL_GYRO + i] += (g[i] - state[S_CAL_GYRO + i]) / n
        state[S_CAL_ACCEL + i] += (a[i] - state[S_CAL_ACCEL + i]) / n
        state[S_OFF + i] = state[S_CAL_GYRO + i]
        state[S_INT + i] = 0.0
    state[S_CAL_ELAPSED] += dt_s
    if state[S_CAL_ELAPSED] >= params[P_CAL_TIME]:
        state[S_CALIBRATING] = 0.0
        state[S_CAL_RESULT] = CAL_DONE
        # At rest the window's mean specific force is gravity with the noise
        # averaged out: a better roll/pitch than the single first sample.
        _set_tilt(state, state[S_CAL_ACCEL], state[S_CAL_ACCEL + 1], state[S_CAL_ACCEL + 2],
                  euler(state)[2])


@_jitable
def _rotation(state):
    """Body->world rotation matrix R of the state's orientation, row by row (9 floats)."""
    return rotation_matrix((state[S_QW], state[S_QX], state[S_QY], state[S_QZ]))


@_jitable
def _set_tilt(state, ax, ay, az, yaw):
    """Set roll and pitch from an accelerometer vector, with the given yaw (Eq. 4)."""
    roll, pitch = tilt_rad(ax, ay, az)
    state[S_QW], state[S_QX], state[S_QY], state[S_QZ] = from_euler_zyx(roll, pitch, yaw)
    # The earth-frame low-pass starts settled on this sample.
    fx, fy, fz = rotate(_rotation(state), ax, ay, az)
    state[S_ACCEL_EARTH] = fx
    state[S_ACCEL_EARTH + 1] = fy
    state[S_ACCEL_EARTH + 2] = fz


@_jitable
def _detect_rest(state, params, gx, gy, gz, ax, ay, az, dt_s):
    """Update the rest detector; return True at rest.

    At rest the gyro and the accelerometer stay within tolerances of their
    own low-passes for a minimum time, and the low-passed gravity direction
    turns by less than ``P_REST_TILT_TOL`` since the rest began: a slow turn
    about a horizontal axis is not a rest.  A slow turn about the vertical
    looks like an offset in 6D; :func:`_offset_at_rest` gates that part.
    """
    k = state[S_DECAY_REST]
    # Per axis, as in a loop over them, written out: this runs every sample.
    lgx, lgy, lgz = state[S_REST_GYRO], state[S_REST_GYRO + 1], state[S_REST_GYRO + 2]
    fx, fy, fz = state[S_REST_ACCEL], state[S_REST_ACCEL + 1], state[S_REST_ACCEL + 2]
    lgx += k * (gx - lgx)
    lgy += k * (gy - lgy)
    lgz += k * (gz - lgz)
    fx += k * (ax - fx)
    fy += k * (ay - fy)
    fz += k * (az - fz)
    state[S_REST_GYRO] = lgx
    state[S_REST_GYRO + 1] = lgy
    state[S_REST_GYRO + 2] = lgz
    state[S_REST_ACCEL] = fx
    state[S_REST_ACCEL + 1] = fy
    state[S_REST_ACCEL + 2] = fz
    dg2 = (gx - lgx) ** 2 + (gy - lgy) ** 2 + (gz - lgz) ** 2
    da2 = (ax - fx) ** 2 + (ay - fy) ** 2 + (az - fz) ** 2
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    steady = (dg2 <= params[P_REST_GYRO_TOL] ** 2 and da2 <= params[P_REST_ACCEL_TOL] ** 2
              and norm >= params[P_MIN_ACCEL] and norm > 0.0)
    if steady:
        ux, uy, uz = fx / norm, fy / norm, fz / norm
        if state[S_REST_TIME] == 0.0:
            for i in range(3):
                state[S_REST_UP + i] = (ux, uy, uz)[i]
                state[S_REST_MEAN + i] = 0.0
        # cos(angle) >= 1 - tol^2 / 2 bounds the angle by the tolerance to
        # within tol^3 / 24, without an arccosine per sample.
        cos_angle = ux * state[S_REST_UP] + uy * state[S_REST_UP + 1] + uz * state[S_REST_UP + 2]
        steady = cos_angle >= 1.0 - 0.5 * params[P_REST_TILT_TOL] ** 2
    if steady:
        state[S_REST_TIME] += dt_s
        weight = dt_s / state[S_REST_TIME]
        state[S_REST_MEAN] += weight * (gx - state[S_REST_MEAN])
        state[S_REST_MEAN + 1] += weight * (gy - state[S_REST_MEAN + 1])
        state[S_REST_MEAN + 2] += weight * (gz - state[S_REST_MEAN + 2])
    else:
        state[S_REST_TIME] = 0.0
    return state[S_REST_TIME] >= params[P_REST_MIN_TIME]


@_jitable
def forget_offset(state, params):
    """Make the offset unknown: standard deviation ``P_OFFSET_SIGMA_MAX`` per axis."""
    sigma = params[P_OFFSET_SIGMA_MAX]
    set_offset_sigma(state, sigma, sigma, sigma)


@_jitable
def set_offset_sigma(state, sx, sy, sz):
    """Set the offset's covariance to independent axes with these standard deviations, rad/s."""
    c = S_OFF_COV
    sigma = (sx, sy, sz)
    for i in range(3):
        for j in range(_N_EST):
            state[c + _N_EST * i + j] = 0.0
            state[c + _N_EST * j + i] = 0.0
        state[c + _N_EST * i + i] = sigma[i] * sigma[i]


@_jitable
def _restart_shadow(state, tilt_sigma_rad):
    """Start the loop's shadow afresh where the tilt was just set, with that tilt's error.

    Setting the tilt also settles the earth-frame low-pass: the loop's
    history of the offset starts again from zero, and what remains is the
    free response to the new tilt's error, of standard deviation
    ``tilt_sigma_rad`` (estimated along with the offset).
    """
    for j in range(S_SHADOW_X, S_SHADOW_MPHI + 2):
        state[j] = 0.0
    state[S_SHADOW_FREE] = 1.0
    state[S_SHADOW_FREE + 1] = 0.0
    c = S_OFF_COV
    for i in range(3, _N_EST):
        state[S_TILT0 + i - 3] = 0.0
        for j in range(_N_EST):
            state[c + _N_EST * i + j] = 0.0
            state[c + _N_EST * j + i] = 0.0
        state[c + _N_EST * i + i] = tilt_sigma_rad * tilt_sigma_rad


@_jitable
def offset_sigma(state):
    """Return the standard deviations of the offset estimate per axis, rad/s."""
    c = S_OFF_COV
    return (math.sqrt(max(state[c], 0.0)), math.sqrt(max(state[c + _N_EST + 1], 0.0)),
            math.sqrt(max(state[c + 2 * _N_EST + 2], 0.0)))


@_jitable
def _cov_times(state, h):
    """Product P h of the estimator's covariance with a 5-vector."""
    h0, h1, h2, h3, h4 = h
    p = S_OFF_COV
    return (state[p] * h0 + state[p + 1] * h1 + state[p + 2] * h2 + state[p + 3] * h3
            + state[p + 4] * h4,
            state[p + 5] * h0 + state[p + 6] * h1 + state[p + 7] * h2 + state[p + 8] * h3
            + state[p + 9] * h4,
            state[p + 10] * h0 + state[p + 11] * h1 + state[p + 12] * h2 + state[p + 13] * h3
            + state[p + 14] * h4,
            state[p + 15] * h0 + state[p + 16] * h1 + state[p + 17] * h2 + state[p + 18] * h3
            + state[p + 19] * h4,
            state[p + 20] * h0 + state[p + 21] * h1 + state[p + 22] * h2 + state[p + 23] * h3
            + state[p + 24] * h4)


@_jitable
def _cov_subtract(state, k, a):
    """P -= (k a^T + a k^T) / 2; summed over a Kalman update's terms, that is K H P."""
    for i in range(_N_EST):
        ki, ai = k[i], a[i]
        row = S_OFF_COV + _N_EST * i
        state[row + i] -= 0.5 * (ki * ai + ai * ki)
        for j in range(i + 1, _N_EST):
            d = 0.5 * (ki * a[j] + ai * k[j])
            state[row + j] -= d
            state[S_OFF_COV + _N_EST * j + i] -= d


@_jitable
def _correct_estimate(state, d):
    """Add a 5-vector correction to the offset and the first tilt error."""
    for i in range(3):
        state[S_OFF + i] += d[i]
    state[S_TILT0] += d[3]
    state[S_TILT0 + 1] += d[4]


@_jitable
def _clip_offset(state, params):
    """Keep each axis of the offset within the sensor's possible range."""
    bound = params[P_OFFSET_MAX]
    for i in range(3):
        state[S_OFF + i] = min(max(state[S_OFF + i], -bound), bound)


@_jitable
def _offset_predict(state, params, dt_s):
    """Let the offset's variance grow by its random walk, up to ``P_OFFSET_SIGMA_MAX``."""
    walk = params[P_OFFSET_WALK] ** 2 * dt_s
    cap = params[P_OFFSET_SIGMA_MAX] ** 2
    # The diagonal's offset entries, as constants: this runs every sample.
    for j in (S_OFF_COV, S_OFF_COV + _N_EST + 1, S_OFF_COV + 2 * (_N_EST + 1)):
        if state[j] < cap:
            state[j] = min(state[j] + walk, cap)


@_jitable
def _offset_update_due_s(params):
    """Return the time from one of the offset's Kalman updates to the next, s."""
    tau_s = params[P_REST_TAU]
    if 0.0 < params[P_ACCEL_TAU] < tau_s:
        tau_s = params[P_ACCEL_TAU]
    # A product, not a quotient: this runs every sample.
    interval_s = max(tau_s * (1.0 / _OFFSET_UPDATES_PER_TIME_CONSTANT),
                     _MIN_OFFSET_UPDATE_INTERVAL_S)
    return interval_s - _OFFSET_UPDATE_SLACK_S


@_jitable
def _rest_variance(params, duration_s):
    """Variance of the offset measured by a rest of this length, (rad/s)^2.

    The gyro's white noise (density N, so N^2 / 2 per second of mean) plus
    what a real rest adds (tremor, vibration, the detector's own lag).
    """
    return (0.5 * params[P_GYRO_NOISE] ** 2 + params[P_REST_NOISE] ** 2) / duration_s


@_jitable
def _offset_calibrated(state, params):
    """After a full calibration window: its mean is the offset, known to a rest's variance.

    The window also set the tilt from its mean accelerometer, at rest: a
    tilt whose error the estimator takes as nil.
    """
    sigma = math.sqrt(_rest_variance(params, state[S_CAL_ELAPSED]))
    set_offset_sigma(state, sigma, sigma, sigma)
    _restart_shadow(state, 0.0)


@_jitable
def _scalar_update(state, hx, hy, hz, z, variance):
    """Kalman update by one measurement of the offset, z = h . offset + noise."""
    a = _cov_times(state, (hx, hy, hz, 0.0, 0.0))
    innovation_var = hx * a[0] + hy * a[1] + hz * a[2] + variance
    if not innovation_var > 0.0:
        # Only where settings of a few 1e-324 square to zero: an offset known
        # exactly, measured without noise, has nothing to learn.
        return
    gain = 1.0 / innovation_var
    innovation = z - (hx * state[S_OFF] + hy * state[S_OFF + 1] + hz * state[S_OFF + 2])
    k = (a[0] * gain, a[1] * gain, a[2] * gain, a[3] * gain, a[4] * gain)
    _correct_estimate(state, (k[0] * innovation, k[1] * innovation, k[2] * innovation,
                              k[3] * innovation, k[4] * innovation))
    _cov_subtract(state, k, a)


@_jitable
def _offset_at_rest(state, params, dt_s):
    """Measure the offset at rest by the low-passed gyro, per direction in the body frame.

    Each direction's reading is used only while it agrees with the estimate
    within 3 sigma plus a tolerance: an uncertain offset (a start without
    calibration) is learnt at any distance, a known one follows a drift,
    and neither is dragged along by the start of a slow turn, which the
    rest detector sees only once gravity has turned by its tolerance.
    About the vertical, a turn and an offset read the same in 6D, and the
    tolerance ``P_REST_OFFSET_TOL`` is all there is.  About a horizontal
    axis, gravity tells them apart: a rest of T seconds in which it turned
    by less than ``P_REST_TILT_TOL`` leaves a turn of at most that angle
    over T, so a mean gyro over the rest further than twice tol / T from
    the estimate is an offset, however far (the factor covers the lag of
    the detector's low-pass).  The integral term is folded into the offset
    first, since both are a rate.
    """
    ki = params[P_KI]
    for i in range(3):
        state[S_OFF + i] -= ki * state[S_INT + i]
        state[S_INT + i] = 0.0
    fx, fy, fz = state[S_REST_ACCEL], state[S_REST_ACCEL + 1], state[S_REST_ACCEL + 2]
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm == 0.0:
        return  # only with rest_min_time_s = 0, which calls anything a rest
    ux, uy, uz = fx / norm, fy / norm, fz / norm
    # h1 = u x (the body axis least along u), h2 = u x h1: both horizontal.
    if abs(ux) <= abs(uy) and abs(ux) <= abs(uz):
        h1x, h1y, h1z = 0.0, uz, -uy
    elif abs(uy) <= abs(uz):
        h1x, h1y, h1z = -uz, 0.0, ux
    else:
        h1x, h1y, h1z = uy, -ux, 0.0
    inverse = 1.0 / math.sqrt(h1x * h1x + h1y * h1y + h1z * h1z)
    h1x, h1y, h1z = h1x * inverse, h1y * inverse, h1z * inverse
    h2x, h2y, h2z = uy * h1z - uz * h1y, uz * h1x - ux * h1z, ux * h1y - uy * h1x
    # A per-sample variance of V / dt gives a rest of T seconds the variance V / T.
    variance = _rest_variance(params, dt_s)
    rest_s = state[S_REST_TIME]
    proof = 2.0 * params[P_REST_TILT_TOL] / rest_s if rest_s > 0.0 else math.inf
    _gated_rest_update(state, h1x, h1y, h1z, variance, params[P_REST_HORIZONTAL_TOL], proof)
    _gated_rest_update(state, h2x, h2y, h2z, variance, params[P_REST_HORIZONTAL_TOL], proof)
    _gated_rest_update(state, ux, uy, uz, variance, params[P_REST_OFFSET_TOL], math.inf)
    _clip_offset(state, params)


@_jitable
def _gated_rest_update(state, hx, hy, hz, variance, tolerance, proof):
    """Update along h at rest if the reading is near the estimate or the mean proves it far."""
    reading = hx * state[S_REST_GYRO] + hy * state[S_REST_GYRO + 1] + hz * state[S_REST_GYRO + 2]
    estimate = hx * state[S_OFF] + hy * state[S_OFF + 1] + hz * state[S_OFF + 2]
    a = _cov_times(state, (hx, hy, hz, 0.0, 0.0))
    sigma3 = 3.0 * math.sqrt(max(hx * a[0] + hy * a[1] + hz * a[2], 0.0))
    mean = hx * state[S_REST_MEAN] + hy * state[S_REST_MEAN + 1] + hz * state[S_REST_MEAN + 2]
    if abs(reading - estimate) <= sigma3 + tolerance or abs(mean - estimate) > sigma3 + proof:
        _scalar_update(state, hx, hy, hz, reading, variance)


@_jitable
def _shadow_filter(state, k):
    """Run the shadow's half of the earth-frame low-pass step, x += k (phi - x).

    Written out element by element, as :func:`_shadow_integrate`: it runs
    every sample, and the plain Python step pays for each loop turn.
    """
    x, p = S_SHADOW_X, S_SHADOW_PHI
    x0, x1, x2, x3, x4, x5 = state[x], state[x + 1], state[x + 2], state[x + 3], state[x + 4], \
        state[x + 5]
    p0, p1, p2, p3, p4, p5 = state[p], state[p + 1], state[p + 2], state[p + 3], state[p + 4], \
        state[p + 5]
    mx0, mx1, mp0, mp1 = state[S_SHADOW_MX], state[S_SHADOW_MX + 1], state[S_SHADOW_MPHI], \
        state[S_SHADOW_MPHI + 1]
    free, free_x = state[S_SHADOW_FREE], state[S_SHADOW_FREE + 1]
    state[S_SHADOW_X] = x0 + k * (p0 - x0)
    state[S_SHADOW_X + 1] = x1 + k * (p1 - x1)
    state[S_SHADOW_X + 2] = x2 + k * (p2 - x2)
    state[S_SHADOW_X + 3] = x3 + k * (p3 - x3)
    state[S_SHADOW_X + 4] = x4 + k * (p4 - x4)
    state[S_SHADOW_X + 5] = x5 + k * (p5 - x5)
    state[S_SHADOW_MX] = mx0 + k * (mp0 - mx0)
    state[S_SHADOW_MX + 1] = mx1 + k * (mp1 - mx1)
    state[S_SHADOW_FREE + 1] = free_x + k * (free - free_x)


@_jitable
def _shadow_integrate(state, r, kp, bx, by, bz, dt_s):
    """Run the shadow's half of the gyro step, phi += dt (R_xy input - kp x).

    ``bx, by, bz`` is the offset the gyro step has just subtracted.
    """
    x, p = S_SHADOW_X, S_SHADOW_PHI
    x0, x1, x2, x3, x4, x5 = state[x], state[x + 1], state[x + 2], state[x + 3], state[x + 4], \
        state[x + 5]
    p0, p1, p2, p3, p4, p5 = state[p], state[p + 1], state[p + 2], state[p + 3], state[p + 4], \
        state[p + 5]
    mx0, mx1, mp0, mp1 = state[S_SHADOW_MX], state[S_SHADOW_MX + 1], state[S_SHADOW_MPHI], \
        state[S_SHADOW_MPHI + 1]
    free, free_x = state[S_SHADOW_FREE], state[S_SHADOW_FREE + 1]
    state[S_SHADOW_PHI] = p0 + dt_s * (r[0] - kp * x0)
    state[S_SHADOW_PHI + 1] = p1 + dt_s * (r[1] - kp * x1)
    state[S_SHADOW_PHI + 2] = p2 + dt_s * (r[2] - kp * x2)
    state[S_SHADOW_PHI + 3] = p3 + dt_s * (r[3] - kp * x3)
    state[S_SHADOW_PHI + 4] = p4 + dt_s * (r[4] - kp * x4)
    state[S_SHADOW_PHI + 5] = p5 + dt_s * (r[5] - kp * x5)
    driven = r[0] * bx + r[1] * by + r[2] * bz
    state[S_SHADOW_MPHI] = mp0 + dt_s * (driven - kp * mx0)
    driven = r[3] * bx + r[4] * by + r[5] * bz
    state[S_SHADOW_MPHI + 1] = mp1 + dt_s * (driven - kp * mx1)
    free -= dt_s * kp * free_x
    if abs(free) < _FREE_RESPONSE_FLOOR and abs(free_x) < _FREE_RESPONSE_FLOOR:
        free = 0.0
        state[S_SHADOW_FREE + 1] = 0.0
    state[S_SHADOW_FREE] = free


@_jitable
def _offset_in_motion(state, params, dt_s):
    """Kalman update of the offset by the tilt loop's error, in any motion.

    Linearised, the estimate's small earth-frame tilt error phi (2 axes)
    obeys ``phi' = R_xy (b - b_hat) - kp x`` with ``tau x' = phi - x`` the
    earth-frame low-pass whose direction gives the error (Eqs. 13-15 with
    ``v`` low-passed): x is ``b - b_hat`` seen through the loop
    ``1 / (tau s^2 + s + kp)``, applied to the time-varying rows R_xy of the
    rotation.  The loop is linear in b, so the shadow runs the same loop on
    each column of R_xy (the regressor H, 2x3) and on ``R_xy b_hat`` (m):
    then ``x + m = H b`` up to noise, a measurement of the offset that holds
    at every rotation rate.  At rest H sees the two axes perpendicular to
    gravity; a rotating sensor shows all three over time.  Linear
    acceleration a enters x only through its low-pass a_xy / g, which the
    measurement noise covers; the per-sample variance ``sigma^2 tau / dt``
    counts one independent error per time constant.
    """
    e = S_ACCEL_EARTH
    norm = math.sqrt(state[e] ** 2 + state[e + 1] ** 2 + state[e + 2] ** 2)
    if norm == 0.0:
        return
    # The measurement's rows: the offset's regressor H, then the first
    # tilt error's free response g (the same for both axes).
    g = state[S_SHADOW_FREE + 1]
    h = S_SHADOW_X
    row0 = (state[h], state[h + 1], state[h + 2], g, 0.0)
    row1 = (state[h + 3], state[h + 4], state[h + 5], 0.0, g)
    bx, by, bz = state[S_OFF], state[S_OFF + 1], state[S_OFF + 2]
    r0 = (-state[e + 1] / norm + state[S_SHADOW_MX]
          - (row0[0] * bx + row0[1] * by + row0[2] * bz + g * state[S_TILT0]))
    r1 = (state[e] / norm + state[S_SHADOW_MX + 1]
          - (row1[0] * bx + row1[1] * by + row1[2] * bz + g * state[S_TILT0 + 1]))
    a0 = _cov_times(state, row0)
    a1 = _cov_times(state, row1)
    w = params[P_TILT_NOISE] ** 2 * params[P_ACCEL_TAU] / dt_s
    s00 = (row0[0] * a0[0] + row0[1] * a0[1] + row0[2] * a0[2] + g * a0[3]) + w
    s01 = row0[0] * a1[0] + row0[1] * a1[1] + row0[2] * a1[2] + g * a1[3]
    s11 = (row1[0] * a1[0] + row1[1] * a1[1] + row1[2] * a1[2] + g * a1[4]) + w
    det = s00 * s11 - s01 * s01
    if not det > 0.0:
        return  # as in _scalar_update: nothing uncertain, nothing to learn
    inverse_det = 1.0 / det
    # K = A S^-1 with A = P H^T; the estimate moves by K r, P by K A^T.
    c0, c1, c2 = s11 * inverse_det, -s01 * inverse_det, s00 * inverse_det
    k0 = (c0 * a0[0] + c1 * a1[0], c0 * a0[1] + c1 * a1[1], c0 * a0[2] + c1 * a1[2],
          c0 * a0[3] + c1 * a1[3], c0 * a0[4] + c1 * a1[4])
    k1 = (c2 * a1[0] + c1 * a0[0], c2 * a1[1] + c1 * a0[1], c2 * a1[2] + c1 * a0[2],
          c2 * a1[3] + c1 * a0[3], c2 * a1[4] + c1 * a0[4])
    _correct_estimate(state, (k0[0] * r0 + k1[0] * r1, k0[1] * r0 + k1[1] * r1,
                              k0[2] * r0 + k1[2] * r1, k0[3] * r0 + k1[3] * r1,
                              k0[4] * r0 + k1[4] * r1))
    _cov_subtract(state, k0, a0)
    _cov_subtract(state, k1, a1)
    _clip_offset(state, params)


@_jitable
def _integrate(state, sx, sy, sz, path):
    """Advance the orientation by the body-frame rotation increment sigma (Eqs. 8-9 or 4).

    Neither path is the exact rotation by the vector sigma.  ``IMP``'s
    angle is ``2 atan(|sigma| / 2)``, off by ``|sigma|^3 / 12``; ``COMP``
    takes the components as z-y-x Euler angles, whose cross terms
    (``sigma_x sigma_y / 2`` ...) are an error of second order: per step
    up to 2.9e-5 rad at ``|sigma|`` = 0.01 rad and 7.2e-4 rad at 0.05 rad,
    against 8.3e-8 and 1.0e-5 for ``IMP`` (benchmarks/bench_dcm_step.py).
    """
    w, x, y, z = state[S_QW], state[S_QX], state[S_QY], state[S_QZ]
    if path == COMP:
        increment = from_euler_zyx(sx, sy, sz)
    else:
        # Q_red = [1, sigma/2] (Eq. 7); the paper's printed expansion of
        # Eq. 8 has the sign of the alpha*q3 term in the y row flipped.
        increment = (1.0, 0.5 * sx, 0.5 * sy, 0.5 * sz)
    nw, nx, ny, nz = multiply((w, x, y, z), increment)
    excess = nw * nw + nx * nx + ny * ny + nz * nz - 1.0
    if abs(excess) < _SERIES_NORM2_TOL:
        # Eq. 9 near unit norm: the series of 1/sqrt(1 + excess) to third
        # order keeps a square root and a division off the sample-to-sample
        # dependency chain, which bounds the batch throughput.
        inverse = 1.0 + excess * (-0.5 + excess * (0.375 - 0.3125 * excess))
    else:
        inverse = 1.0 / math.sqrt(1.0 + excess)
    state[S_QW] = nw * inverse
    state[S_QX] = nx * inverse
    state[S_QY] = ny * inverse
    state[S_QZ] = nz * inverse


@_jitable
def _accel_outcome(params, ax, ay, az):
    """Classify the accelerometer sample: USED, NO_GRAVITY or ACCEL_SATURATED."""
    saturation = params[P_ACCEL_SATURATION]
    if saturation > 0.0 and max(abs(ax), abs(ay), abs(az)) >= saturation:
        return ACCEL_SATURATED
    norm2 = ax * ax + ay * ay + az * az
    # A zero norm has no direction even where the minimum is 0 (or the
    # squares underflow): the error would divide by it (Eq. 11).
    if norm2 < params[P_MIN_ACCEL] ** 2 or norm2 == 0.0:
        return NO_GRAVITY
    return USED


@_jitable
def _error(state, params, r, ax, ay, az, low_pass):
    """Error e = v x v_hat between measured and predicted gravity, body frame (Eqs. 11-13).

    ``v_hat`` is column 3 of the DCM, the world z axis predicted in the body
    frame (Eqs. 5, 12).  With ``low_pass`` the measured direction ``v`` is
    the accelerometer rotated into the earth frame with the current
    estimate, low-passed there with time constant ``tau`` and rotated back:
    the tilt loop becomes second order, so that linear acceleration reaches
    the estimate through ``kp / (tau s^2 + s + kp)`` instead of
    ``kp / (s + kp)``, and filtering in the earth frame keeps the body's own
    rotation from smearing the gravity direction.  As a rotation preserves
    cross products, the error is then ``R^T (f x z) / |f|`` for the
    earth-frame low-pass ``f``: no rotation back of ``f`` is needed.
    """
    if low_pass:
        wx, wy, wz = rotate(r, ax, ay, az)
        k = state[S_DECAY_ACCEL]
        fx = state[S_ACCEL_EARTH] + k * (wx - state[S_ACCEL_EARTH])
        fy = state[S_ACCEL_EARTH + 1] + k * (wy - state[S_ACCEL_EARTH + 1])
        fz = state[S_ACCEL_EARTH + 2] + k * (wz - state[S_ACCEL_EARTH + 2])
        state[S_ACCEL_EARTH] = fx
        state[S_ACCEL_EARTH + 1] = fy
        state[S_ACCEL_EARTH + 2] = fz
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        if norm == 0.0:
            # Only a low-pass fed with opposite directions gets here: no direction.
            return 0.0, 0.0, 0.0
        inverse = 1.0 / norm
        return rotate_back(r, fy * inverse, -fx * inverse, 0.0)
    inverse = 1.0 / math.sqrt(ax * ax + ay * ay + az * az)
    vx, vy, vz = ax * inverse, ay * inverse, az * inverse
    hx, hy, hz = r[6], r[7], r[8]
    return vy * hz - vz * hy, vz * hx - vx * hz, vx * hy - vy * hx


@_jitable
def step(state, params, gx, gy, gz, ax, ay, az, dt_s):
    """Advance the filter by one sample.

    The caller guarantees finite inputs and ``dt_s > 0``.

    Parameters
    ----------
    state : list or numpy.ndarray
        Filter state (``S_*`` indices), updated in place.
    params : list or numpy.ndarray
        Settings (``P_*`` indices).
    gx, gy, gz : float
        Angular rate, rad/s, body frame.
    ax, ay, az : float
        Specific force, m/s^2, body frame.
    dt_s : float
        Time since the previous sample, s.

    Returns
    -------
    int
        ``USED``, or why the accelerometer was left out (``NO_GRAVITY``,
        ``ACCEL_SATURATED``).

    """
    outcome = _accel_outcome(params, ax, ay, az)
    has_gravity = outcome == USED
    if state[S_INITIALIZED] == 0.0:
        # The first usable accelerometer sample sets roll and pitch; until
        # then there is nothing to integrate from.
        if has_gravity:
            _set_tilt(state, ax, ay, az, 0.0)
            _restart_shadow(state, params[P_INITIAL_TILT_SIGMA])
            for i in range(3):
                state[S_REST_GYRO + i] = (gx, gy, gz)[i]
                state[S_REST_ACCEL + i] = (ax, ay, az)[i]
            state[S_INITIALIZED] = 1.0
        return outcome

    if dt_s != state[S_DECAY_DT]:
        # The exponentials cost more than the rest of a step; dt rarely changes.
        state[S_DECAY_DT] = dt_s
        state[S_DECAY_ACCEL] = (1.0 - math.exp(-dt_s / params[P_ACCEL_TAU])
                                if params[P_ACCEL_TAU] > 0.0 else 1.0)
        state[S_DECAY_REST] = 1.0 - math.exp(-dt_s / params[P_REST_TAU])
    calibrating = state[S_CALIBRATING] != 0.0
    if calibrating:
        _calibrate(state, params, gx, gy, gz, ax, ay, az, dt_s)
        if state[S_CAL_RESULT] == CAL_DONE:
            _offset_calibrated(state, params)

    estimator = params[P_ESTIMATOR]
    if estimator == ACCEL:
        if has_gravity:
            _set_tilt(state, ax, ay, az, 0.0)
        return outcome

    at_rest = False
    if params[P_REST] != 0.0:
        at_rest = _detect_rest(state, params, gx, gy, gz, ax, ay, az, dt_s) and not calibrating
    due_s = _offset_update_due_s(params)
    if not calibrating:
        _offset_predict(state, params, dt_s)
        if at_rest:
            state[S_REST_DUE] += dt_s
            if state[S_REST_DUE] >= due_s:
                _offset_at_rest(state, params, state[S_REST_DUE])
                state[S_REST_DUE] = 0.0
        else:
            state[S_REST_DUE] = 0.0
    state[S_AT_REST] = 1.0 if at_rest else 0.0

    # sigma_gyro = (omega - omega_off) dt (Eq. 10), as a rate for now.
    bx, by, bz = state[S_OFF], state[S_OFF + 1], state[S_OFF + 2]
    wx = gx - bx
    wy = gy - by
    wz = gz - bz
    ex = ey = ez = 0.0
    low_pass = estimator == PI and params[P_ACCEL_TAU] > 0.0
    in_motion = low_pass and params[P_MOTION] != 0.0
    r = _rotation(state)
    if has_gravity and estimator != GYRO:
        # The paper's full correction uses the raw accelerometer (Eq. 11).
        ex, ey, ez = _error(state, params, r, ax, ay, az, low_pass)
        if in_motion:
            _shadow_filter(state, state[S_DECAY_ACCEL])
            if not calibrating:
                state[S_MOTION_DUE] += dt_s
                if state[S_MOTION_DUE] >= due_s:
                    _offset_in_motion(state, params, state[S_MOTION_DUE])
                    state[S_MOTION_DUE] = 0.0

    if estimator == FULL:
        # Eq. 14 adds the whole error as an angle each sample: as an angle,
        # since the rate e / dt overflows at the tiniest dt.
        _integrate(state, wx * dt_s + ex, wy * dt_s + ey, wz * dt_s + ez, params[P_DCM_PATH])
    else:
        ki = params[P_KI]
        if ki > 0.0 and has_gravity and not calibrating and not at_rest:
            # Anti-windup: ki * integral stays within the limit per axis.
            bound = params[P_INT_LIMIT] / ki
            e = (ex, ey, ez)
            for i in range(3):
                value = state[S_INT + i] + e[i] * dt_s
                state[S_INT + i] = min(max(value, -bound), bound)
        kp = params[P_KP]
        cx = kp * ex + ki * state[S_INT]
        cy = kp * ey + ki * state[S_INT + 1]
        cz = kp * ez + ki * state[S_INT + 2]
        if estimator == PI and params[P_ACCEL_TAU] > 0.0:
            # Pipelined: the correction from this sample acts from the next
            # one on.  Then only the gyro integration links one orientation
            # to the next, and the error's long chain (rotation, low-pass,
            # normalisation) overlaps the following step: 1.2x the batch
            # throughput.  One sample of delay in a loop whose time constant
            # is seconds is all but invisible (BROAD: 0.6687 -> 0.6695 deg);
            # the paper's filter (no low-pass) keeps Eq. 14 as written.
            cx, state[S_CORR] = state[S_CORR], cx
            cy, state[S_CORR + 1] = state[S_CORR + 1], cy
            cz, state[S_CORR + 2] = state[S_CORR + 2], cz
        if in_motion:
            # The rate the step removes: the offset less the integral's share.
            _shadow_integrate(state, r, kp, bx - ki * state[S_INT], by - ki * state[S_INT + 1],
                              bz - ki * state[S_INT + 2], dt_s)
        _integrate(state, (wx + cx) * dt_s, (wy + cy) * dt_s, (wz + cz) * dt_s,
                   params[P_DCM_PATH])
    return outcome


@_jitable
def euler(state):
    """Roll, pitch, yaw of the state's orientation from its DCM (Eq. 16), rad.

    :func:`~imu_dcm_fusion.core.quaternion_scalar.euler_zyx` of the state's
    quaternion: the scalar twin of :func:`imu_dcm_fusion.core.quaternion.to_euler`.
    """
    return euler_zyx((state[S_QW], state[S_QX], state[S_QY], state[S_QZ]))


@_jitable
def check_input(state, params, gx, gy, gz, ax, ay, az, dt_s):
    """Return ``USED`` if a sample may reach :func:`step`, else why it may not."""
    # v - v is 0 for a finite v and NaN for an infinite or NaN one: one test
    # for all seven (no fastmath, so the compiler keeps the subtractions).
    if not math.isfinite((gx - gx) + (gy - gy) + (gz - gz) + (ax - ax) + (ay - ay)
                         + (az - az) + (dt_s - dt_s)):
        return NON_FINITE
    limit = params[P_MAX_GYRO]
    if abs(gx) > limit or abs(gy) > limit or abs(gz) > limit:
        return GYRO_OUT_OF_RANGE
    limit = params[P_MAX_ACCEL]
    if abs(ax) > limit or abs(ay) > limit or abs(az) > limit:
        return ACCEL_OUT_OF_RANGE
    if state[S_INITIALIZED] != 0.0:
        # Before the first sample there is no previous time to be behind.
        if dt_s <= 0.0:
            return NON_POSITIVE_DT
        if dt_s > params[P_MAX_DT]:
            return GAP
    return USED


@_jitable
def update(state, params, gx, gy, gz, ax, ay, az, dt_s):
    """Check a sample and, if it may be used, :func:`step` with it; return the outcome code."""
    outcome = check_input(state, params, gx, gy, gz, ax, ay, az, dt_s)
    if outcome != USED:
        return outcome
    return step(state, params, gx, gy, gz, ax, ay, az, dt_s)


@_jitable
def readout(state, out):
    """Write what an estimate reports after a sample into ``out`` (``R_*`` indices)."""
    for i in range(4):
        out[R_QUATERNION + i] = state[S_QW + i]
    out[R_EULER], out[R_EULER + 1], out[R_EULER + 2] = euler(state)
    sigma = offset_sigma(state)
    for i in range(3):
        out[R_OFF + i] = state[S_OFF + i]
        out[R_INT + i] = state[S_INT + i]
        out[R_OFF_SIGMA + i] = sigma[i]
    out[R_HEADING_SIGMA] = math.sqrt(state[S_HEADING_VAR])
    out[R_INITIALIZED] = state[S_INITIALIZED]
    out[R_AT_REST] = state[S_AT_REST]
    if state[S_CALIBRATING] != 0.0:
        calibration = CALIBRATION_RUNNING if state[S_CAL_COUNT] > 0 else CALIBRATION_PENDING
    elif state[S_CAL_RESULT] == CAL_DONE:
        calibration = CALIBRATION_DONE
    elif state[S_CAL_RESULT] == CAL_ABORTED_MOVING:
        calibration = CALIBRATION_MOVING
    else:
        calibration = CALIBRATION_OFF
    out[R_CALIBRATION] = calibration
    out[R_MAG_STATE] = state[S_MAG_STATE]


def update_read(state, params, gx, gy, gz, ax, ay, az, dt_s, out):
    """:func:`update`, then :func:`readout` into ``out``: one call per sample for a caller."""
    outcome = update(state, params, gx, gy, gz, ax, ay, az, dt_s)
    readout(state, out)
    return outcome


@_jitable
def _wrap(angle_rad):
    """Wrap an angle into [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@_jitable
def _turn_pair(state, i, j, c, s):
    """Turn the earth-frame pair (state[i], state[j]) about the vertical by (cos, sin)."""
    x, y = state[i], state[j]
    state[i] = c * x - s * y
    state[j] = s * x + c * y


@_jitable
def _turn_earth_state(state, c, s):
    """Turn what the state holds in the earth frame about the vertical by (cos, sin).

    The accelerometer's earth-frame low-pass, the tilt loop's shadow (its
    rows are the earth's x and y) and the first tilt error, with its
    covariance: turned with the estimate, they stay what they were for it,
    and the tilt loop and the offset estimator never see a heading change.
    """
    _turn_pair(state, S_ACCEL_EARTH, S_ACCEL_EARTH + 1, c, s)
    for col in range(3):
        _turn_pair(state, S_SHADOW_X + col, S_SHADOW_X + 3 + col, c, s)
        _turn_pair(state, S_SHADOW_PHI + col, S_SHADOW_PHI + 3 + col, c, s)
    _turn_pair(state, S_SHADOW_MX, S_SHADOW_MX + 1, c, s)
    _turn_pair(state, S_SHADOW_MPHI, S_SHADOW_MPHI + 1, c, s)
    _turn_pair(state, S_TILT0, S_TILT0 + 1, c, s)
    for j in range(_N_EST):
        _turn_pair(state, S_OFF_COV + _N_EST * 3 + j, S_OFF_COV + _N_EST * 4 + j, c, s)
    for i in range(_N_EST):
        _turn_pair(state, S_OFF_COV + _N_EST * i + 3, S_OFF_COV + _N_EST * i + 4, c, s)


@_jitable
def _turn_heading(state, angle_rad):
    """Turn the estimate about the earth's vertical by ``angle_rad``, tilt kept."""
    c, s = math.cos(0.5 * angle_rad), math.sin(0.5 * angle_rad)
    w, x, y, z = state[S_QW], state[S_QX], state[S_QY], state[S_QZ]
    # q <- [c, 0, 0, s] ⊗ q
    state[S_QW] = c * w - s * z
    state[S_QX] = c * x - s * y
    state[S_QY] = c * y + s * x
    state[S_QZ] = c * z + s * w
    _turn_earth_state(state, math.cos(angle_rad), math.sin(angle_rad))


@_jitable
def _field_in_earth(state, mx, my, mz):
    """Norm, dip (positive down) and azimuth (from north to east) of a field sample, rad.

    The field is rotated into the earth frame with the current estimate;
    its dip depends on the estimate's tilt alone.
    """
    fx, fy, fz = rotate(_rotation(state), mx, my, mz)
    horizontal = math.sqrt(fx * fx + fy * fy)
    return (math.sqrt(horizontal * horizontal + fz * fz), math.atan2(-fz, horizontal),
            math.atan2(fx, fy))


@_jitable
def _start_heading(state, params, norm, dip, azimuth):
    """Take the first field sample: reference, and the heading or its zero."""
    if params[P_MAG_INITIAL] != 0.0 and state[S_HEADING_TURNED] == 0.0:
        _turn_heading(state, azimuth)
        state[S_MAG_NORTH] = 0.0
    else:
        # Yaw stays 0 here: the field's azimuth now is the heading's zero.
        state[S_MAG_NORTH] = azimuth
    state[S_MAG_ERR] = 0.0
    state[S_MAG_NORM_REF] = state[S_MAG_CAND_NORM] = norm
    state[S_MAG_DIP_REF] = state[S_MAG_CAND_DIP] = dip
    state[S_MAG_REF_TIME] = 0.0
    state[S_MAG_CAND_TIME] = state[S_MAG_CAND_TURN] = 0.0
    state[S_HEADING_VAR] = params[P_MAG_HEADING_NOISE] ** 2
    state[S_MAG_STATE] = MAG_USED


@_jitable
def _near(params, norm, dip, norm_ref, dip_ref):
    """Tell whether a field's norm and dip are within the tolerances of a reference's."""
    return (abs(norm - norm_ref) <= params[P_MAG_NORM_TOL] * norm_ref
            and abs(dip - dip_ref) <= params[P_MAG_DIP_TOL])


@_jitable
def _field_sample(state, params, mx, my, mz, turn_rad):
    """Judge a field sample against the learnt reference; set the heading error if trusted.

    The reference (norm, dip) follows trusted samples with the time
    constant ``P_MAG_REF_TAU`` (a running mean over a shorter history).  A
    field that stays away from it is a disturbance, and the heading runs
    on the gyro; a field that stays near one new norm and dip for
    ``P_MAG_NEW_TIME`` while the sensor turns by ``_MAG_NEW_TURN_RAD`` is
    a new place's field and becomes the reference.
    """
    elapsed = state[S_MAG_SINCE]
    state[S_MAG_SINCE] = 0.0
    norm, dip, azimuth = _field_in_earth(state, mx, my, mz)
    if state[S_MAG_STATE] == MAG_NONE:
        _start_heading(state, params, norm, dip, azimuth)
        return
    if _near(params, norm, dip, state[S_MAG_CAND_NORM], state[S_MAG_CAND_DIP]):
        state[S_MAG_CAND_TIME] += elapsed
        state[S_MAG_CAND_TURN] += turn_rad
    else:
        state[S_MAG_CAND_NORM] = norm
        state[S_MAG_CAND_DIP] = dip
        state[S_MAG_CAND_TIME] = state[S_MAG_CAND_TURN] = 0.0
    if _near(params, norm, dip, state[S_MAG_NORM_REF], state[S_MAG_DIP_REF]):
        state[S_MAG_STATE] = MAG_USED
        state[S_MAG_REF_TIME] = min(state[S_MAG_REF_TIME] + elapsed, params[P_MAG_REF_TAU])
        weight = elapsed / state[S_MAG_REF_TIME] if state[S_MAG_REF_TIME] > 0.0 else 1.0
        state[S_MAG_NORM_REF] += weight * (norm - state[S_MAG_NORM_REF])
        state[S_MAG_DIP_REF] += weight * (dip - state[S_MAG_DIP_REF])
        # The candidate starts from the trusted field: a disturbance is a jump away from it.
        state[S_MAG_CAND_NORM] = state[S_MAG_NORM_REF]
        state[S_MAG_CAND_DIP] = state[S_MAG_DIP_REF]
    elif (state[S_MAG_CAND_TIME] >= params[P_MAG_NEW_TIME]
          and state[S_MAG_CAND_TURN] >= _MAG_NEW_TURN_RAD):
        state[S_MAG_STATE] = MAG_NEW_FIELD
        state[S_MAG_NORM_REF] = norm
        state[S_MAG_DIP_REF] = dip
        state[S_MAG_REF_TIME] = 0.0
    else:
        state[S_MAG_STATE] = MAG_DISTURBED
        state[S_MAG_ERR] = 0.0
        return
    state[S_MAG_ERR] = _wrap(azimuth - state[S_MAG_NORTH])


@_jitable
def _heading_correction(state, params, dt_s):
    """Apply the held heading error through the PI correction; update the heading's variance.

    The field's horizontal part, in the earth frame, points ``S_MAG_ERR``
    east of the north the estimate predicts.  Turning the estimate about
    the earth's vertical by that angle aligns them and moves nothing else:
    gravity's direction in the body frame stays where it was, so the tilt
    loop never sees the field.  The rate ``kappa * err`` about the
    vertical, rotated into the body frame, joins the correction of Eq. 15;
    what it corrects is taken off the held error, so that a field slower
    than the IMU is followed at the same pace.
    """
    if dt_s <= 0.0:
        return  # the first sample after a start or reset: no time to turn in
    part = params[P_MAG_GAIN] * dt_s
    if part > 1.0:
        part = 1.0
    applied = part * state[S_MAG_ERR]
    state[S_MAG_ERR] -= applied
    # The turn is small: cos and sin to second order.
    _turn_earth_state(state, 1.0 - 0.5 * applied * applied, applied)
    r = _rotation(state)
    rate = applied / dt_s
    cx, cy, cz = rate * r[6], rate * r[7], rate * r[8]
    if params[P_ESTIMATOR] == PI and params[P_ACCEL_TAU] > 0.0:
        # The pipelined correction (see step) waits in S_CORR for the next step.
        state[S_CORR] += cx
        state[S_CORR + 1] += cy
        state[S_CORR + 2] += cz
    else:
        _integrate(state, cx * dt_s, cy * dt_s, cz * dt_s, params[P_DCM_PATH])
    floor = params[P_MAG_HEADING_NOISE] ** 2
    if state[S_MAG_STATE] == MAG_DISTURBED:
        # Gyro only: the heading walks with the gyro's noise and drifts
        # with the error of the offset's vertical part.
        c = S_OFF_COV
        ux, uy, uz = r[6], r[7], r[8]
        drift_var = (ux * (state[c] * ux + state[c + 1] * uy + state[c + 2] * uz)
                     + uy * (state[c + 5] * ux + state[c + 6] * uy + state[c + 7] * uz)
                     + uz * (state[c + 10] * ux + state[c + 11] * uy + state[c + 12] * uz))
        sigma = math.sqrt(state[S_HEADING_VAR]) + math.sqrt(max(drift_var, 0.0)) * dt_s
        state[S_HEADING_VAR] = min(sigma * sigma + params[P_GYRO_NOISE] ** 2 * dt_s,
                                   UNKNOWN_HEADING_VAR)
    else:
        state[S_HEADING_VAR] = floor + (state[S_HEADING_VAR] - floor) * (1.0 - 2.0 * part)


@_jitable
def update_mag(state, params, gx, gy, gz, ax, ay, az, mx, my, mz, dt_s):
    """:func:`update`, then the heading term with a field sample ``m`` (body frame, any unit).

    A field with a non-finite component, or of norm 0, is no sample: the
    heading term then goes on with the error of the previous one.  Before
    the first field sample this is :func:`update`, bit for bit.
    """
    outcome = update(state, params, gx, gy, gz, ax, ay, az, dt_s)
    if (outcome != USED and outcome != NO_GRAVITY and outcome != ACCEL_SATURATED) \
            or state[S_INITIALIZED] == 0.0 or params[P_ESTIMATOR] == ACCEL:
        return outcome
    norm2 = mx * mx + my * my + mz * mz
    if math.isfinite(norm2) and norm2 > 0.0:
        if state[S_MAG_STATE] != MAG_NONE:
            state[S_MAG_SINCE] += dt_s
        _field_sample(state, params, mx, my, mz,
                      math.sqrt(gx * gx + gy * gy + gz * gz) * dt_s)
    elif state[S_MAG_STATE] == MAG_NONE:
        return outcome
    else:
        state[S_MAG_SINCE] += dt_s
    _heading_correction(state, params, dt_s)
    return outcome


def update_mag_read(state, params, gx, gy, gz, ax, ay, az, mx, my, mz, dt_s, out):
    """:func:`update_mag`, then :func:`readout` into ``out``."""
    outcome = update_mag(state, params, gx, gy, gz, ax, ay, az, mx, my, mz, dt_s)
    readout(state, out)
    return outcome


def settings_changed(state):
    """Drop what the state derived from the parameters: low-pass gains, pending correction."""
    state[S_DECAY_DT] = 0.0
    for i in range(3):
        state[S_CORR + i] = 0.0


def turn_heading(state, angle_rad):
    """Turn the estimate about the earth's vertical by ``angle_rad``, the field's north with it.

    Counter-clockwise seen from above (ENU) is positive.  Roll, pitch, the
    gyro offset with its covariance and the integral stay; the earth-frame
    state turns with the estimate (:func:`_turn_heading`).  With a field,
    the heading's zero (``S_MAG_NORTH``, the field's azimuth at yaw 0)
    turns too: the field's azimuth and that zero move by the same angle, so
    the error the heading term sees is what it was, and the term holds the
    turned heading instead of pulling it back.  Before the first field
    sample, that sample keeps the turned heading (``S_HEADING_TURNED``)
    instead of starting at the magnetic one.
    """
    _turn_heading(state, angle_rad)
    if state[S_MAG_STATE] != MAG_NONE:
        state[S_MAG_NORTH] = _wrap(state[S_MAG_NORTH] - angle_rad)
    else:
        state[S_HEADING_TURNED] = 1.0


def run(state, params, gyro_rad_s, accel_m_s2, dt_s, out_wxyz, out_outcome, out_offset,
        out_offset_sigma, out_at_rest):
    """Run :func:`update` over sequences of samples.

    ``gyro_rad_s`` and ``accel_m_s2`` hold N triples, ``dt_s`` N intervals
    (lists or arrays).  After sample k, row k of each output holds what
    :func:`_record` writes: the orientation (N, 4), the outcome code (N,),
    the gyro offset and its standard deviation (N, 3), rad/s, and whether
    the sensor is at rest (N,).
    """
    for k in range(len(dt_s)):
        g = gyro_rad_s[k]
        a = accel_m_s2[k]
        out_outcome[k] = update(state, params, g[0], g[1], g[2], a[0], a[1], a[2], dt_s[k])
        _record(state, k, out_wxyz, out_offset, out_offset_sigma, out_at_rest)


def run_mag(state, params, gyro_rad_s, accel_m_s2, field, dt_s, out_wxyz, out_outcome,
            out_offset, out_offset_sigma, out_at_rest):
    """Run :func:`update_mag` over sequences of samples, as :func:`run` does.

    ``field`` holds N triples in the body frame; a row with a NaN is no
    field sample at that IMU sample.
    """
    for k in range(len(dt_s)):
        g = gyro_rad_s[k]
        a = accel_m_s2[k]
        m = field[k]
        out_outcome[k] = update_mag(state, params, g[0], g[1], g[2], a[0], a[1], a[2],
                                    m[0], m[1], m[2], dt_s[k])
        _record(state, k, out_wxyz, out_offset, out_offset_sigma, out_at_rest)


@_jitable
def _record(state, k, out_wxyz, out_offset, out_offset_sigma, out_at_rest):
    """Write row k of the batch outputs from the state after a sample (see :func:`run`)."""
    for i in range(4):
        out_wxyz[k, i] = state[S_QW + i]
    sigma = offset_sigma(state)
    for i in range(3):
        out_offset[k, i] = state[S_OFF + i]
        out_offset_sigma[k, i] = sigma[i]
    out_at_rest[k] = state[S_AT_REST] != 0.0
