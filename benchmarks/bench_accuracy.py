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

"""Orientation accuracy of ``DcmFilter`` next to peers, in one process, on the same data.

What it measures
----------------
* BROAD: the 14 trials in ``../shared/data/broad``; per trial the
  inclination and heading RMSE (deg) over the samples with ``moving = 1``
  and truth (``metrics.score``), then the mean over the trials (BROAD's
  rule).  The heading of a 6-axis filter is relative to its start (yaw 0 at
  the first sample for every filter here), so its RMSE mostly shows the
  start offset and the drift; inclination is the figure that counts.
* Simulated MPU6050 trials at 200 Hz (datasheet noise densities,
  ``simulator.simulate``), all with a gyro bias of 3 deg/s on every axis:
  a +-90 deg swing trial (``SwingMotion``, 5 s rest at the start) without
  and with 5 m/s^2 of linear acceleration, scored by inclination RMSE over
  the moving samples; and a static trial lying flat, scored by the roll,
  pitch and yaw drift (``metrics.drift_rad``, deg) over the 5 minutes after
  the first 2 s.

Peers (all 6D, raw data, no pre-calibration unless a row says so)
-----------------------------------------------------------------
* ours: ``DcmFilter(FilterSettings())``; the paper's plain PI filter:
  ``FilterSettings.paper()``.  Both average the gyro over the first 1 s.
* VQF (``vqf``): online ``VQF(Ts).updateBatch(gyr, acc)['quat6D']`` with its
  defaults (it estimates the gyro bias); ``offlineVQF`` is forward-backward,
  i.e. NON-CAUSAL: a reference, not a competitor.  VQF's defaults clip the
  bias estimate (and so its rest detection) at ``biasClip`` = 2 deg/s, below
  the simulated 3 deg/s, so one extra row sets ``biasClip`` = 5 deg/s.
* Madgwick and Mahony (``ahrs.filters``, IMU mode, started from ``acc2q`` of
  the first sample as the library does): at their library defaults
  (beta 0.033; k_P 1, k_I 0.3) and at the gains with the lowest BROAD mean
  inclination on a small grid (ahrs refuses k_I = 0: the smallest is 1e-4)
  -- tuned on these same trials, so in-sample and optimistic.  Neither has
  an offset calibration, so each also runs with a 1 s start-up calibration
  (the mean gyro of the first second subtracted), as ours does.  The grid
  runs a numba transcription of the library's update (checked against the
  library to 1e-9 at start-up); every row of the table comes from the
  library itself.
* The static "drift" is end minus start (``metrics.drift_rad``), so for a
  filter that settles after 2 s it also holds that settling, and for a
  proportional-only correction the steady offset bias/gain.
* x-io Fusion (``imufusion.Ahrs``, ``update_no_magnetometer`` in deg/s and
  g, ``set_sample_period(dt)`` and the settings' ``sample_rate`` set to the
  true rate): its defaults (gain 0.5, acceleration rejection 0 = off,
  gyroscope range 0 = off, NWU; NWU and ENU give the same 6D output), with
  and without its gyro-offset estimator ``imufusion.Bias`` (defaults:
  stationary threshold 3 deg/s for 3 s; one extra row at 5 deg/s, as the
  simulated bias sits at the default threshold), and with the settings of
  its README example (gain 0.5, gyroscope range 2000 deg/s, acceleration
  rejection 10 deg, rejection timeout 5 s) plus ``Bias``.
* Rows marked NOT default are sized for the simulated bias, for context;
  they are not tuned on BROAD.

Before anything is scored, every peer runs a simulated static tilted trial
(roll 30, pitch -20, yaw 40 deg) and a noise-only swing trial, and the
script asserts small inclination errors there: a frame or unit mismatch
shows as tens of degrees.

Run on demand (``pip install -r requirements-bench.txt``) from the
repository root; ``--quick`` uses 3 BROAD trials and a coarse grid::

    PYTHONPATH=. python3 benchmarks/bench_accuracy.py [--quick] [--workers 2]
"""

import argparse
import math
import multiprocessing
import os
import time
from pathlib import Path

import numpy as np

from imu_dcm_fusion.core import (
    constants, filter_settings, fusion, metrics, motions, quaternion, recording, simulator)
from imu_dcm_fusion.offline import recording_csv

REPO_ROOT = Path(__file__).resolve().parent.parent
G = constants.STANDARD_GRAVITY_M_S2
RATE_HZ = 200.0
BIAS_RAD_S = (math.radians(3.0),) * 3
LINEAR_ACCEL_M_S2 = 5.0
STATIC_SKIP_S = 2.0
STATIC_WINDOW_S = 300.0
CALIBRATION_S = 1.0
QUICK_TRIALS = ('01_', '06_', '15_')

MADGWICK_GRID = np.geomspace(0.002, 0.5, 17)
MAHONY_KP_GRID = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
MAHONY_KI_GRID = (1e-4, 0.001, 0.01, 0.1, 0.3)  # ahrs refuses k_I = 0
QUICK_MADGWICK_GRID = np.geomspace(0.005, 0.5, 5)
QUICK_MAHONY_KP_GRID = (0.1, 0.5, 1.0)
QUICK_MAHONY_KI_GRID = (1e-4, 0.01, 0.3)

# Datasets, filled in by main() before the worker pool forks.
DATA = {}


# ---------------------------------------------------------------- data

def broad_paths(quick):
    """Return the BROAD trial files (3 of them with ``quick``).

    Raises
    ------
    SystemExit
        If the shared data is not there.

    """
    data = Path(os.environ.get('IMU_DCM_FUSION_DATA', REPO_ROOT.parent / 'shared' / 'data'))
    paths = sorted((data / 'broad').glob('*.csv.gz'))
    if not paths:
        raise SystemExit(f'no BROAD trials in {data / "broad"}')
    if quick:
        paths = [p for p in paths if p.name.startswith(QUICK_TRIALS)]
    return paths


def simulated_trials():
    """Return the simulated trials: the benchmark's three and the two convention checks."""
    biased = simulator.SensorErrors(gyro_bias_rad_s=BIAS_RAD_S)
    swing = motions.SwingMotion()
    swing_lin = motions.SwingMotion(linear_accel_m_s2=LINEAR_ACCEL_M_S2)
    tilted = motions.StaticMotion(math.radians(30.0), math.radians(-20.0), math.radians(40.0))
    check_swing = motions.SwingMotion(repetitions=2)
    return {
        'swing': simulator.simulate(swing, RATE_HZ, swing.duration_s, biased, seed=1),
        'swing_lin': simulator.simulate(swing_lin, RATE_HZ, swing_lin.duration_s, biased,
                                        seed=2),
        'static': simulator.simulate(motions.StaticMotion(), RATE_HZ,
                                     STATIC_SKIP_S + STATIC_WINDOW_S + 0.5, biased, seed=3),
        'check_tilt': simulator.simulate(tilted, RATE_HZ, 20.0, seed=4),
        'check_swing': simulator.simulate(check_swing, RATE_HZ, check_swing.duration_s,
                                          seed=5),
    }


def calibrated_gyro(rec):
    """Return the gyro with the mean of its first ``CALIBRATION_S`` seconds subtracted."""
    first = rec.time_s <= rec.time_s[0] + CALIBRATION_S
    return rec.gyro_rad_s - rec.gyro_rad_s[first].mean(axis=0)


def sample_period(rec):
    """Return the median sample interval, s (every trial here has a constant rate)."""
    return float(np.median(np.diff(rec.time_s)))


# ---------------------------------------------------------------- peers
#
# A row's spec is a picklable tuple (kind, options dict); run_spec() turns it
# into quaternions [w, x, y, z], sensor->earth with z up, one per sample.

def run_ours(rec, settings):
    """Run ``DcmFilter(settings).update_batch`` over a recording."""
    return fusion.DcmFilter(settings).update_batch(rec.gyro_rad_s, rec.accel_m_s2,
                                                   rec.dt_s).quaternion_wxyz


def run_vqf(rec, offline=False, params=None):
    """Run VQF, online (``updateBatch``) or offline (``offlineVQF``), 6D; ``params`` override."""
    from vqf import VQF, offlineVQF
    gyr = np.ascontiguousarray(rec.gyro_rad_s)
    acc = np.ascontiguousarray(rec.accel_m_s2)
    if offline:
        return offlineVQF(gyr, acc, None, sample_period(rec))['quat6D']
    return VQF(sample_period(rec), **(params or {})).updateBatch(gyr, acc)['quat6D']


def run_madgwick(rec, gain=None, calibrate=False):
    """Run ``ahrs.filters.Madgwick`` (IMU mode) at ``gain`` (None: its default)."""
    from ahrs.filters import Madgwick
    gyr = calibrated_gyro(rec) if calibrate else rec.gyro_rad_s
    kwargs = {} if gain is None else {'gain': gain}
    return Madgwick(gyr=gyr, acc=rec.accel_m_s2, frequency=1.0 / sample_period(rec), **kwargs).Q


def run_mahony(rec, k_p=None, k_i=None, calibrate=False):
    """Run ``ahrs.filters.Mahony`` (IMU mode) at k_P, k_I (None: its defaults)."""
    from ahrs.filters import Mahony
    gyr = calibrated_gyro(rec) if calibrate else rec.gyro_rad_s
    kwargs = {}
    if k_p is not None:
        kwargs['k_P'] = k_p
    if k_i is not None:
        kwargs['k_I'] = k_i
    return Mahony(gyr=gyr, acc=rec.accel_m_s2, frequency=1.0 / sample_period(rec), **kwargs).Q


def run_xio_fusion(rec, bias=False, example=False, bias_threshold_deg_s=None):
    """Run x-io Fusion's ``Ahrs.update_no_magnetometer`` per sample, optionally behind ``Bias``."""
    import imufusion
    rate = 1.0 / sample_period(rec)
    settings = imufusion.AhrsSettings()
    settings.sample_rate = rate
    if example:
        settings.gain = 0.5
        settings.gyroscope_range = 2000.0
        settings.acceleration_rejection = 10.0
        settings.rejection_timeout = 5.0
    ahrs_filter = imufusion.Ahrs()
    ahrs_filter.set_settings(settings)
    ahrs_filter.set_sample_period(1.0 / rate)
    offset = None
    if bias:
        offset = imufusion.Bias()
        bias_settings = imufusion.BiasSettings()
        bias_settings.sample_rate = rate
        if bias_threshold_deg_s is not None:
            bias_settings.stationary_threshold = bias_threshold_deg_s
        offset.set_settings(bias_settings)
    gyro_deg_s = np.degrees(rec.gyro_rad_s)
    accel_g = rec.accel_m_s2 / G
    out = np.empty((len(rec), 4))
    for k in range(len(rec)):
        g = gyro_deg_s[k] if offset is None else offset.update(gyro_deg_s[k])
        ahrs_filter.update_no_magnetometer(g, accel_g[k])
        out[k] = ahrs_filter.get_quaternion()
    return out


def run_spec(spec, rec):
    """Run the filter a row spec names over a recording; return q (N, 4)."""
    kind, options = spec
    if kind == 'ours':
        return run_ours(rec, filter_settings.FilterSettings())
    if kind == 'paper':
        return run_ours(rec, filter_settings.FilterSettings.paper())
    if kind == 'vqf':
        return run_vqf(rec, **options)
    if kind == 'madgwick':
        return run_madgwick(rec, **options)
    if kind == 'mahony':
        return run_mahony(rec, **options)
    if kind == 'fusion':
        return run_xio_fusion(rec, **options)
    raise ValueError(f'unknown filter kind {kind!r}')


# ------------------------------------------------- grid-search transcriptions

def _madgwick_loop(gyr, acc, dt, gain, q0, out):
    """Transcribe ``ahrs.filters.Madgwick.updateIMU`` over all samples (numba-compiled)."""
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = w, x, y, z
    for t in range(1, gyr.shape[0]):
        gx, gy, gz = gyr[t, 0], gyr[t, 1], gyr[t, 2]
        n = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / n, x / n, y / n, z / n
        if gx * gx + gy * gy + gz * gz > 0.0:
            dw = 0.5 * (-x * gx - y * gy - z * gz)
            dx = 0.5 * (w * gx + y * gz - z * gy)
            dy = 0.5 * (w * gy - x * gz + z * gx)
            dz = 0.5 * (w * gz + x * gy - y * gx)
            an = math.sqrt(acc[t, 0] ** 2 + acc[t, 1] ** 2 + acc[t, 2] ** 2)
            if an > 0.0:
                ax, ay, az = acc[t, 0] / an, acc[t, 1] / an, acc[t, 2] / an
                f0 = 2.0 * (x * z - w * y) - ax
                f1 = 2.0 * (w * x + y * z) - ay
                f2 = 2.0 * (0.5 - x * x - y * y) - az
                if f0 * f0 + f1 * f1 + f2 * f2 > 0.0:
                    s0 = -2.0 * y * f0 + 2.0 * x * f1
                    s1 = 2.0 * z * f0 + 2.0 * w * f1 - 4.0 * x * f2
                    s2 = -2.0 * w * f0 + 2.0 * z * f1 - 4.0 * y * f2
                    s3 = 2.0 * x * f0 + 2.0 * y * f1
                    sn = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3)
                    dw -= gain * s0 / sn
                    dx -= gain * s1 / sn
                    dy -= gain * s2 / sn
                    dz -= gain * s3 / sn
            w, x, y, z = w + dw * dt, x + dx * dt, y + dy * dt, z + dz * dt
            n = math.sqrt(w * w + x * x + y * y + z * z)
            w, x, y, z = w / n, x / n, y / n, z / n
        out[t, 0], out[t, 1], out[t, 2], out[t, 3] = w, x, y, z


def _mahony_loop(gyr, acc, dt, k_p, k_i, q0, out):
    """Transcribe ``ahrs.filters.Mahony.updateIMU`` over all samples (numba-compiled)."""
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    bx, by, bz = 0.0, 0.0, 0.0
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = w, x, y, z
    for t in range(1, gyr.shape[0]):
        ox, oy, oz = gyr[t, 0], gyr[t, 1], gyr[t, 2]
        n = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / n, x / n, y / n, z / n
        if ox * ox + oy * oy + oz * oz > 0.0:
            an = math.sqrt(acc[t, 0] ** 2 + acc[t, 1] ** 2 + acc[t, 2] ** 2)
            if an > 0.0:
                ax, ay, az = acc[t, 0] / an, acc[t, 1] / an, acc[t, 2] / an
                # Expected gravity direction in the sensor frame: R.T @ [0, 0, 1].
                vx = 2.0 * (x * z - w * y)
                vy = 2.0 * (w * x + y * z)
                vz = 1.0 - 2.0 * (x * x + y * y)
                ex = ay * vz - az * vy
                ey = az * vx - ax * vz
                ez = ax * vy - ay * vx
                bx -= k_i * ex * dt
                by -= k_i * ey * dt
                bz -= k_i * ez * dt
                ox, oy, oz = ox - bx + k_p * ex, oy - by + k_p * ey, oz - bz + k_p * ez
            dw = 0.5 * (-x * ox - y * oy - z * oz)
            dx = 0.5 * (w * ox + y * oz - z * oy)
            dy = 0.5 * (w * oy - x * oz + z * ox)
            dz = 0.5 * (w * oz + x * oy - y * ox)
            w, x, y, z = w + dw * dt, x + dx * dt, y + dy * dt, z + dz * dt
            n = math.sqrt(w * w + x * x + y * y + z * z)
            w, x, y, z = w / n, x / n, y / n, z / n
        out[t, 0], out[t, 1], out[t, 2], out[t, 3] = w, x, y, z


def _compiled(function):
    """Return ``function`` numba-compiled (plain Python without numba: slow but right)."""
    try:
        import numba
    except ImportError:
        return function
    return numba.njit(cache=True)(function)


MADGWICK_LOOP = _compiled(_madgwick_loop)
MAHONY_LOOP = _compiled(_mahony_loop)


def transcribed(kind, rec, gains, calibrate):
    """Run the numba transcription of ahrs' Madgwick or Mahony; return q (N, 4)."""
    from ahrs.common.orientation import acc2q
    gyr = np.ascontiguousarray(calibrated_gyro(rec) if calibrate else rec.gyro_rad_s)
    acc = np.ascontiguousarray(rec.accel_m_s2)
    q0 = np.asarray(acc2q(acc[0].copy()), dtype=float)
    out = np.empty((len(rec), 4))
    if kind == 'madgwick':
        MADGWICK_LOOP(gyr, acc, sample_period(rec), gains[0], q0, out)
    else:
        MAHONY_LOOP(gyr, acc, sample_period(rec), gains[0], gains[1], q0, out)
    return out


def check_transcriptions(rec, samples=3000):
    """Assert that the transcriptions reproduce the libraries on the start of a trial."""
    part = recording.Recording(rec.time_s[:samples], rec.gyro_rad_s[:samples],
                               rec.accel_m_s2[:samples])
    cases = [('madgwick', (0.1,), run_madgwick(part, gain=0.1, calibrate=True)),
             ('mahony', (0.5, 0.1), run_mahony(part, k_p=0.5, k_i=0.1, calibrate=True))]
    for kind, gains, reference in cases:
        error = np.max(np.abs(transcribed(kind, part, gains, True) - reference))
        assert error < 1e-9, f'{kind} transcription differs from ahrs by {error:g}'


def grid_search(kind, grid, broad, calibrate):
    """Return the BROAD mean inclination (deg) of each gain tuple in ``grid``."""
    results = []
    for gains in grid:
        incl = [metrics.score(transcribed(kind, rec, gains, calibrate), rec)
                ['inclination_rmse_deg'] for rec in broad]
        results.append((float(np.mean(incl)), gains))
    return results


# ---------------------------------------------------------------- scoring

def evaluate(job):
    """Run one row's filter over one dataset in a worker; return the figures."""
    row, spec, name = job
    rec = DATA[name]
    start = time.process_time()
    q = run_spec(spec, rec)
    cpu_s = time.process_time() - start
    if name == 'static':
        later = rec.time_s >= rec.time_s[0] + STATIC_SKIP_S
        euler = quaternion.to_euler(q[later])
        drift = metrics.drift_rad(rec.time_s[later], euler, STATIC_WINDOW_S)
        result = {'drift_deg': np.degrees(drift)}
    elif name.startswith('check_'):
        incl = np.degrees(metrics.inclination_error_rad(q, rec.truth_wxyz))
        later = rec.time_s >= rec.time_s[0] + 5.0
        result = {'max_deg': float(np.max(incl[later])),
                  'rmse_deg': metrics.score(q, rec)['inclination_rmse_deg']}
    else:
        result = metrics.score(q, rec)
    return row, name, result, cpu_s


def check_conventions(rows, pool):
    """Assert every peer matches the truth's frame on the two check trials."""
    jobs = [(row, spec, name) for row, spec in rows for name in ('check_tilt', 'check_swing')]
    problems = []
    worst = {'check_tilt': (0.0, ''), 'check_swing': (0.0, '')}
    for row, name, result, _ in pool.imap_unordered(evaluate, jobs):
        # Static tilt: error of the noise only; swing without bias: a few deg at most.
        limit = 0.5 if name == 'check_tilt' else 8.0
        value = result['max_deg'] if name == 'check_tilt' else result['rmse_deg']
        if not value < limit:
            problems.append(f'{row}: {name} inclination error {value:.2f} deg (limit {limit})')
        worst[name] = max(worst[name], (value, row))
    assert not problems, 'frame/unit mismatch?\n' + '\n'.join(problems)
    return worst


# ---------------------------------------------------------------- report

def fmt(value, width=8, digits=2):
    """Format a number right-aligned, '-' for NaN."""
    if value is None or not np.isfinite(value):
        return f'{"-":>{width}}'
    return f'{value:{width}.{digits}f}'


def print_table(rows, results, broad_names, cpu):
    """Print the main table: one row per filter."""
    head = (f'{"filter":<58} {"BROAD":>8} {"BROAD":>8} {"swing":>8} {"swing":>8} '
            f'{"static":>8} {"static":>8} {"static":>8} {"CPU":>7}')
    head2 = (f'{"":<58} {"incl":>8} {"heading":>8} {"incl":>8} {"incl":>8} '
             f'{"roll":>8} {"pitch":>8} {"yaw":>8} {"s":>7}')
    head3 = (f'{"":<58} {"RMSE":>8} {"RMSE":>8} {"no lin":>8} {"lin acc":>8} '
             f'{"drift":>8} {"drift":>8} {"drift":>8} {"":>7}')
    print(head)
    print(head2)
    print(head3)
    print('-' * len(head))
    for row, _ in rows:
        r = results[row]
        incl = np.mean([r[n]['inclination_rmse_deg'] for n in broad_names])
        head_rmse = np.mean([r[n]['heading_rmse_deg'] for n in broad_names])
        drift = r['static']['drift_deg']
        print(f'{row:<58} {fmt(incl)} {fmt(head_rmse)} '
              f'{fmt(r["swing"]["inclination_rmse_deg"])} '
              f'{fmt(r["swing_lin"]["inclination_rmse_deg"])} '
              f'{fmt(drift[0])} {fmt(drift[1])} {fmt(drift[2], digits=1)} {fmt(cpu[row], 7, 1)}')


def main():
    """Load the data, check conventions, tune the grids, run every row and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true',
                        help='3 BROAD trials and a coarse gain grid, for a fast check')
    parser.add_argument('--workers', type=int, default=2, help='worker processes')
    args = parser.parse_args()
    wall_start = time.perf_counter()

    paths = broad_paths(args.quick)
    broad = [recording_csv.read_csv(p) for p in paths]
    broad_names = [p.name.split('.')[0] for p in paths]
    DATA.update(zip(broad_names, broad))
    DATA.update(simulated_trials())

    # Gain grids on the BROAD trials, with the transcriptions of the ahrs updates.
    check_transcriptions(broad[0])
    if args.quick:
        madgwick_grid = [(b,) for b in QUICK_MADGWICK_GRID]
        mahony_grid = [(p, i) for p in QUICK_MAHONY_KP_GRID for i in QUICK_MAHONY_KI_GRID]
    else:
        madgwick_grid = [(b,) for b in MADGWICK_GRID]
        mahony_grid = [(p, i) for p in MAHONY_KP_GRID for i in MAHONY_KI_GRID]
    tuned = {}
    for calibrate in (False, True):
        tuned['madgwick', calibrate] = min(grid_search('madgwick', madgwick_grid, broad,
                                                       calibrate))
        tuned['mahony', calibrate] = min(grid_search('mahony', mahony_grid, broad, calibrate))
    grid_s = time.perf_counter() - wall_start

    cal = ', +1 s gyro cal'
    rows = [
        ('ours: DcmFilter(FilterSettings()) defaults', ('ours', {})),
        ("paper's plain PI: FilterSettings.paper()", ('paper', {})),
        ('VQF online (updateBatch, 6D, defaults)', ('vqf', {})),
        ('VQF offline (offlineVQF) NON-CAUSAL reference', ('vqf', {'offline': True})),
        ('VQF online, biasClip=5 deg/s (NOT default: fits sim bias)',
         ('vqf', {'params': {'biasClip': 5.0}})),
    ]
    for calibrate in (False, True):
        suffix = cal if calibrate else ', raw gyro'
        rows.append((f'Madgwick default beta=0.033{suffix}',
                     ('madgwick', {'calibrate': calibrate})))
    for calibrate in (False, True):
        suffix = cal if calibrate else ', raw gyro'
        (beta,) = tuned['madgwick', calibrate][1]
        rows.append((f'Madgwick beta={beta:.3g} tuned in-sample{suffix}',
                     ('madgwick', {'gain': float(beta), 'calibrate': calibrate})))
    for calibrate in (False, True):
        suffix = cal if calibrate else ', raw gyro'
        rows.append((f'Mahony default kP=1 kI=0.3{suffix}',
                     ('mahony', {'calibrate': calibrate})))
    for calibrate in (False, True):
        suffix = cal if calibrate else ', raw gyro'
        k_p, k_i = tuned['mahony', calibrate][1]
        rows.append((f'Mahony kP={k_p:g} kI={k_i:g} tuned in-sample{suffix}',
                     ('mahony', {'k_p': float(k_p), 'k_i': float(k_i), 'calibrate': calibrate})))
    rows += [
        ('x-io Fusion defaults (gain 0.5, no rejection), no Bias', ('fusion', {})),
        ('x-io Fusion defaults + its Bias offset estimator', ('fusion', {'bias': True})),
        ('x-io Fusion defaults + Bias at 5 deg/s (NOT default)',
         ('fusion', {'bias': True, 'bias_threshold_deg_s': 5.0})),
        ('x-io Fusion README settings (rej. 10 deg, 5 s) + Bias',
         ('fusion', {'bias': True, 'example': True})),
    ]

    datasets = broad_names + ['swing', 'swing_lin', 'static']
    # The slow pure-Python ahrs filters first, so that the two workers finish together.
    slow = {'mahony': 0, 'madgwick': 1, 'fusion': 2}
    jobs = sorted(((row, spec, name) for row, spec in rows for name in datasets),
                  key=lambda job: (slow.get(job[1][0], 3), -len(DATA[job[2]])))
    results = {row: {} for row, _ in rows}
    cpu = {row: 0.0 for row, _ in rows}
    context = multiprocessing.get_context('fork')
    with context.Pool(args.workers) as pool:
        worst = check_conventions(rows, pool)
        for row, name, result, cpu_s in pool.imap_unordered(evaluate, jobs):
            results[row][name] = result
            cpu[row] += cpu_s
    wall_s = time.perf_counter() - wall_start

    print(f'BROAD: {len(broad)} trials ({"--quick subset" if args.quick else "all"}), '
          f'{sum(len(r) for r in broad)} samples; simulated MPU6050 at {RATE_HZ:g} Hz, gyro '
          f'bias 3 deg/s per axis; swing +-90 deg ({len(DATA["swing"])} samples), lin. acc. '
          f'{LINEAR_ACCEL_M_S2:g} m/s^2; static drift over {STATIC_WINDOW_S:g} s after the '
          f'first {STATIC_SKIP_S:g} s')
    print(f'Errors in deg. Frame checks passed for every row: static tilt, max inclination '
          f'error after 5 s {worst["check_tilt"][0]:.3f} (limit 0.5, worst: '
          f'{worst["check_tilt"][1]}); noise-only swing, inclination RMSE '
          f'{worst["check_swing"][0]:.2f} (limit 8, worst: {worst["check_swing"][1]})')
    print()
    print_table(rows, results, broad_names, cpu)
    print()
    print('Grid searches (BROAD mean inclination RMSE, in-sample; numba transcription of '
          'ahrs, checked against it):')
    for (kind, calibrate), (value, gains) in tuned.items():
        grid = madgwick_grid if kind == 'madgwick' else mahony_grid
        if kind == 'madgwick':
            where = f'beta={gains[0]:.3g} of {len(grid)} in {grid[0][0]:.3g}..{grid[-1][0]:.3g}'
        else:
            kps = sorted({g[0] for g in grid})
            kis = sorted({g[1] for g in grid})
            where = f'kP={gains[0]:g} kI={gains[1]:g} of kP {kps} x kI {kis}'
        print(f'  {kind:<8} {"+1 s cal" if calibrate else "raw gyro"}: {value:.3f} deg at {where}')
    print()
    ours_row, vqf_row = rows[0][0], rows[2][0]
    print(f'{"BROAD trial":<52} {"ours incl":>10} {"VQF incl":>10} {"ours-VQF":>9}')
    for name in broad_names:
        a = results[ours_row][name]['inclination_rmse_deg']
        b = results[vqf_row][name]['inclination_rmse_deg']
        print(f'{name:<52} {fmt(a, 10, 3)} {fmt(b, 10, 3)} {fmt(a - b, 9, 3)}')
    mean_a = np.mean([results[ours_row][n]['inclination_rmse_deg'] for n in broad_names])
    mean_b = np.mean([results[vqf_row][n]['inclination_rmse_deg'] for n in broad_names])
    print(f'{"mean":<52} {fmt(mean_a, 10, 3)} {fmt(mean_b, 10, 3)} {fmt(mean_a - mean_b, 9, 3)}')
    print()
    print(f'run time: {wall_s:.0f} s wall ({grid_s:.0f} s loading data and grid search), '
          f'{args.workers} workers')


if __name__ == '__main__':
    main()
