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
named indices instead of attributes.  :mod:`imu_dcm_fusion.fusion` wraps it
in a class with validated settings; nothing else should call it directly.

Conventions are those of :mod:`imu_dcm_fusion.quaternion`.
"""

import math

try:
    # Lets numba compile these functions when a jitted caller uses them,
    # while they stay plain Python functions for everyone else.
    from numba.extending import register_jitable as _jitable
except ImportError:  # numba is optional
    def _jitable(function):
        return function

# Estimator variants of the paper (Table 1, Fig. 2).
GYRO = 0    # integrate the offset-corrected gyro only (Eq. 10)
ACCEL = 1   # tilt from the accelerometer alone, yaw held at 0 (Eqs. 11-12)
FULL = 2    # gyro plus the whole cross-product error per sample (Eq. 14)
PI = 3      # gyro plus the PI-controlled error (Eqs. 14-15)

# DCM paths (Fig. 1).
IMP = 0     # Q_imp: first-order quaternion product q + q ⊗ [0, sigma]/2 (Eq. 8)
COMP = 1    # Q_comp: exact z-y-x composition of the increment (Eq. 4)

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
N_PARAMS = 8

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
N_STATE = 24

# A motion check against a mean of a single sample would only see noise.
_CAL_MIN_SAMPLES = 4


def initial_state(n_state=N_STATE):
    """Return a fresh state list: identity orientation, zero offset, not initialised."""
    state = [0.0] * n_state
    state[S_QW] = 1.0
    return state


@_jitable
def start_calibration(state):
    """Open a new gyro-offset window; the current offset is kept if it aborts."""
    state[S_CALIBRATING] = 1.0
    state[S_CAL_ELAPSED] = 0.0
    state[S_CAL_COUNT] = 0.0
    state[S_CAL_RESULT] = CAL_NONE
    for i in range(3):
        state[S_CAL_GYRO + i] = 0.0
        state[S_CAL_ACCEL + i] = 0.0
        state[S_OFF_BEFORE + i] = state[S_OFF + i]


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
    state[S_CAL_ELAPSED] += dt_s
    if state[S_CAL_ELAPSED] >= params[P_CAL_TIME]:
        state[S_CALIBRATING] = 0.0
        state[S_CAL_RESULT] = CAL_DONE
        # At rest the window's mean specific force is gravity with the noise
        # averaged out: a better roll/pitch than the single first sample.
        _set_tilt(state, state[S_CAL_ACCEL], state[S_CAL_ACCEL + 1], state[S_CAL_ACCEL + 2],
                  euler(state)[2])


@_jitable
def _set_tilt(state, ax, ay, az, yaw):
    """Set roll and pitch from an accelerometer vector, with the given yaw (Eq. 4)."""
    roll = math.atan2(ay, az)
    pitch = math.atan2(-ax, math.sqrt(ay * ay + az * az))
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    state[S_QW] = cy * cp * cr + sy * sp * sr
    state[S_QX] = cy * cp * sr - sy * sp * cr
    state[S_QY] = cy * sp * cr + sy * cp * sr
    state[S_QZ] = sy * cp * cr - cy * sp * sr


@_jitable
def _integrate(state, sx, sy, sz, path):
    """Advance the orientation by the body-frame rotation increment sigma (Eqs. 8-9 or 4)."""
    w, x, y, z = state[S_QW], state[S_QX], state[S_QY], state[S_QZ]
    if path == COMP:
        cr, sr = math.cos(0.5 * sx), math.sin(0.5 * sx)
        cp, sp = math.cos(0.5 * sy), math.sin(0.5 * sy)
        cy, sy_ = math.cos(0.5 * sz), math.sin(0.5 * sz)
        dw = cy * cp * cr + sy_ * sp * sr
        dx = cy * cp * sr - sy_ * sp * cr
        dy = cy * sp * cr + sy_ * cp * sr
        dz = sy_ * cp * cr - cy * sp * sr
    else:
        # Q_red = [1, sigma/2] (Eq. 7); the paper's printed expansion of
        # Eq. 8 has the sign of the alpha*q3 term in the y row flipped.
        dw, dx, dy, dz = 1.0, 0.5 * sx, 0.5 * sy, 0.5 * sz
    nw = w * dw - x * dx - y * dy - z * dz
    nx = w * dx + x * dw + y * dz - z * dy
    ny = w * dy - x * dz + y * dw + z * dx
    nz = w * dz + x * dy - y * dx + z * dw
    norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    state[S_QW] = nw / norm
    state[S_QX] = nx / norm
    state[S_QY] = ny / norm
    state[S_QZ] = nz / norm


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
    bool
        Whether the accelerometer gave a gravity direction this sample.

    """
    accel_norm = math.sqrt(ax * ax + ay * ay + az * az)
    has_gravity = accel_norm >= params[P_MIN_ACCEL]
    if state[S_INITIALIZED] == 0.0:
        # The first usable accelerometer sample sets roll and pitch; until
        # then there is nothing to integrate from.
        if has_gravity:
            _set_tilt(state, ax, ay, az, 0.0)
            state[S_INITIALIZED] = 1.0
        return has_gravity

    if state[S_CALIBRATING] != 0.0:
        _calibrate(state, params, gx, gy, gz, ax, ay, az, dt_s)

    estimator = params[P_ESTIMATOR]
    if estimator == ACCEL:
        if has_gravity:
            _set_tilt(state, ax, ay, az, 0.0)
        return has_gravity

    # sigma_gyro = (omega - omega_off) dt (Eq. 10), as a rate for now.
    wx = gx - state[S_OFF]
    wy = gy - state[S_OFF + 1]
    wz = gz - state[S_OFF + 2]
    cx = cy = cz = 0.0
    if has_gravity and estimator != GYRO:
        w, x, y, z = state[S_QW], state[S_QX], state[S_QY], state[S_QZ]
        # v: measured gravity direction (Eq. 11); vh: column 3 of the DCM,
        # the world z axis predicted in the body frame (Eqs. 5, 12).
        vx, vy, vz = ax / accel_norm, ay / accel_norm, az / accel_norm
        hx = 2.0 * (x * z - w * y)
        hy = 2.0 * (y * z + w * x)
        hz = w * w - x * x - y * y + z * z
        # sigma_accel = v x vh (Eq. 13).
        ex = vy * hz - vz * hy
        ey = vz * hx - vx * hz
        ez = vx * hy - vy * hx
        if estimator == FULL:
            # Eq. 14 adds the whole error as an angle each sample.
            cx, cy, cz = ex / dt_s, ey / dt_s, ez / dt_s
        else:
            state[S_INT] += ex * dt_s
            state[S_INT + 1] += ey * dt_s
            state[S_INT + 2] += ez * dt_s
            kp, ki = params[P_KP], params[P_KI]
            cx = kp * ex + ki * state[S_INT]
            cy = kp * ey + ki * state[S_INT + 1]
            cz = kp * ez + ki * state[S_INT + 2]
    _integrate(state, (wx + cx) * dt_s, (wy + cy) * dt_s, (wz + cz) * dt_s, params[P_DCM_PATH])
    return has_gravity


@_jitable
def euler(state):
    """Roll, pitch, yaw of the state's orientation from its DCM (Eq. 16), rad.

    Scalar twin of :func:`imu_dcm_fusion.quaternion.to_euler` for the
    per-sample path; the same sign convention (pitch = -asin(DCM13)).
    """
    w, x, y, z = state[S_QW], state[S_QX], state[S_QY], state[S_QZ]
    d13 = 2.0 * (x * z - w * y)
    roll = math.atan2(2.0 * (y * z + w * x), w * w - x * x - y * y + z * z)
    pitch = -math.asin(max(-1.0, min(1.0, d13)))
    yaw = math.atan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)
    return roll, pitch, yaw


def run(state, params, gyro_rad_s, accel_m_s2, dt_s, out_wxyz):
    """Run :func:`step` over sequences of samples, writing each orientation to ``out_wxyz``.

    ``gyro_rad_s`` and ``accel_m_s2`` hold N triples, ``dt_s`` N intervals
    (lists or arrays) and ``out_wxyz`` is an (N, 4) array; all samples must
    be finite with ``dt_s > 0``.
    """
    for k in range(len(dt_s)):
        g = gyro_rad_s[k]
        a = accel_m_s2[k]
        step(state, params, g[0], g[1], g[2], a[0], a[1], a[2], dt_s[k])
        row = out_wxyz[k]
        for i in range(4):
            row[i] = state[i]
