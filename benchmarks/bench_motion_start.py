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

"""Accuracy from a start in motion with a large gyro offset: ``DcmFilter`` next to peers.

What it measures
----------------
The development set is built from the 14 BROAD trials in
``../shared/data/broad``: each trial is cut at its first ``moving = 1``
sample (no rest at the start, so no calibration window and no rest
detector help there) and a constant gyro offset of (0.5, -0.3, 4.0) deg/s
is added to every gyro sample.  Variants on the same cut trials:

* ``off2``: offset (2, -1, -8) deg/s;
* ``off10``: offset (7, -10, 5) deg/s (10 deg/s on one axis);
* ``ramp``: an offset growing linearly from 0 to 5 deg/s along the
  development offset's direction over each trial;
* ``drift``: the development offset plus a slow swing of +-2 deg/s per axis
  (period 60 s, a different phase per axis).

BROAD as recorded is scored too (it must not get worse).  Every figure is
the mean over the 14 trials of the inclination RMSE (deg) over the
samples with ``moving = 1`` and truth (``metrics.score``), as
``python3 -m imu_dcm_fusion evaluate`` scores.

Peers, all 6D, on the same data in the same run: ours with the defaults;
ours without the offset estimator in motion (``offset_in_motion=False``,
the filter before it); VQF online (``vqf.VQF.updateBatch``, defaults) and
offline (``offlineVQF``, forward-backward: NON-CAUSAL, a reference, not a
competitor); x-io Fusion (``imufusion.Ahrs`` behind its ``Bias``
estimator, defaults; see ``bench_accuracy.py`` for how it is driven).

``--cv`` instead runs the 2-fold cross-validation (trials by even and odd
index, all versions of a trial in the same fold) that chose the
estimator's defaults, with ``tuning.search`` over the settings in
``CV_RANGES``; the objective is the mean over the sets in ``CV_SETS``
(BROAD as recorded, the development set and the larger offset ``off2``,
so that the choice does not fit one offset).

Run on demand (``pip install -r requirements-bench.txt``) from the
repository root::

    PYTHONPATH=. python3 benchmarks/bench_motion_start.py [--workers 2]
    PYTHONPATH=. python3 benchmarks/bench_motion_start.py --cv
"""

import argparse
import multiprocessing
import time
from pathlib import Path

import numpy as np

from bench_accuracy import broad_paths
from imu_dcm_fusion.core import filter_settings, fusion, metrics, recording
from imu_dcm_fusion.offline import recording_csv, tuning

DEV_OFFSET_DEG_S = (0.5, -0.3, 4.0)
VARIANTS = {
    'dev': {'offset_deg_s': DEV_OFFSET_DEG_S},
    'off2': {'offset_deg_s': (2.0, -1.0, -8.0)},
    'off10': {'offset_deg_s': (7.0, -10.0, 5.0)},
    'ramp': {'ramp_deg_s': tuple(5.0 * np.array(DEV_OFFSET_DEG_S)
                                 / np.linalg.norm(DEV_OFFSET_DEG_S))},
    'drift': {'offset_deg_s': DEV_OFFSET_DEG_S, 'swing_deg_s': 2.0, 'swing_period_s': 60.0},
}
# The two priors are not fitted: the data cannot tell them apart (the
# objective is flat over them) and they are facts about the sensor and the
# start, which the 14 gentle trial starts do not show; see docs/bias.md.
CV_RANGES = ('tilt_noise_rad=0.0009:0.017', 'offset_random_walk_rad_s=5e-6:5e-4')
CV_SETS = ('broad', 'dev', 'off2')
CV_POINTS = 6
CV_REFINE = 24

# Datasets, filled in by main() before the worker pool forks.
DATA = {}


def motion_start(rec, offset_deg_s=(0.0, 0.0, 0.0), ramp_deg_s=None, swing_deg_s=0.0,
                 swing_period_s=60.0):
    """Return a trial cut at its first ``moving`` sample, with a gyro offset added.

    Parameters
    ----------
    rec : Recording
        With a ``moving`` column that has a 1 in it.
    offset_deg_s : sequence of 3 float
        Constant offset added to every gyro sample.
    ramp_deg_s : sequence of 3 float, optional
        Plus an offset growing linearly from 0 at the cut to this at the end.
    swing_deg_s : float
        Plus a sinusoid of this amplitude per axis, phases 0, 120 and 240 deg.
    swing_period_s : float
        Its period.

    """
    start = int(np.argmax(rec.moving))
    t = rec.time_s[start:]
    since = t - t[0]
    offset = np.broadcast_to(np.radians(offset_deg_s), (len(t), 3)).copy()
    if ramp_deg_s is not None:
        offset += np.radians(ramp_deg_s) * (since / since[-1])[:, None]
    if swing_deg_s:
        phase = (2.0 * np.pi * since[:, None] / swing_period_s
                 + np.array([0.0, 2.0, 4.0]) * np.pi / 3.0)
        offset += np.radians(swing_deg_s) * np.sin(phase)
    return recording.Recording(t, rec.gyro_rad_s[start:] + offset, rec.accel_m_s2[start:],
                               rec.truth_wxyz[start:], rec.moving[start:], rec.name)


def datasets(broad):
    """Return {set name: list of recordings}: BROAD as recorded and every variant."""
    sets = {'broad': list(broad)}
    for name, options in VARIANTS.items():
        sets[name] = [motion_start(rec, **options) for rec in broad]
    return sets


# ---------------------------------------------------------------- peers

def sample_period(rec):
    """Return the median sample interval, s."""
    return float(np.median(np.diff(rec.time_s)))


def run_vqf(rec, offline=False):
    """Run VQF online (``updateBatch``) or offline (``offlineVQF``), 6D, defaults."""
    from vqf import VQF, offlineVQF
    gyr = np.ascontiguousarray(rec.gyro_rad_s)
    acc = np.ascontiguousarray(rec.accel_m_s2)
    if offline:
        return offlineVQF(gyr, acc, None, sample_period(rec))['quat6D']
    return VQF(sample_period(rec)).updateBatch(gyr, acc)['quat6D']


def run_xio_fusion(rec):
    """Run x-io Fusion's ``Ahrs`` (defaults) behind its ``Bias`` estimator (defaults)."""
    import imufusion
    rate = 1.0 / sample_period(rec)
    settings = imufusion.AhrsSettings()
    settings.sample_rate = rate
    ahrs_filter = imufusion.Ahrs()
    ahrs_filter.set_settings(settings)
    ahrs_filter.set_sample_period(1.0 / rate)
    offset = imufusion.Bias()
    bias_settings = imufusion.BiasSettings()
    bias_settings.sample_rate = rate
    offset.set_settings(bias_settings)
    gyro_deg_s = np.degrees(rec.gyro_rad_s)
    accel_g = rec.accel_m_s2 / 9.80665
    out = np.empty((len(rec), 4))
    for k in range(len(rec)):
        ahrs_filter.update_no_magnetometer(offset.update(gyro_deg_s[k]), accel_g[k])
        out[k] = ahrs_filter.get_quaternion()
    return out


ROWS = {
    'ours (defaults)': lambda rec: fusion.DcmFilter().update_batch(
        rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz,
    'ours, offset_in_motion=False': lambda rec: fusion.DcmFilter(
        filter_settings.FilterSettings(offset_in_motion=False)).update_batch(
            rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s).quaternion_wxyz,
    'VQF online (defaults)': run_vqf,
    'VQF offline NON-CAUSAL reference': lambda rec: run_vqf(rec, offline=True),
    'x-io Fusion + Bias (defaults)': run_xio_fusion,
}


def evaluate(job):
    """Score one row on one trial of one set in a worker."""
    row, set_name, index = job
    rec = DATA[set_name][index]
    q = ROWS[row](rec)
    return row, set_name, index, metrics.score(q, rec)['inclination_rmse_deg']


def compare(workers):
    """Score every row on every set; print the table."""
    names = list(DATA)
    jobs = [(row, name, i) for row in ROWS for name in names for i in range(len(DATA[name]))]
    # x-io Fusion runs sample by sample in Python: first, so the workers end together.
    jobs.sort(key=lambda job: not job[0].startswith('x-io'))
    scores = {(row, name): np.full(len(DATA[name]), np.nan) for row in ROWS for name in names}
    with multiprocessing.get_context('fork').Pool(workers) as pool:
        for row, name, i, value in pool.imap_unordered(evaluate, jobs):
            scores[row, name][i] = value
    print(f'mean inclination RMSE over {len(DATA["broad"])} trials, deg '
          f'(per trial: moving samples with truth)')
    print(f'{"filter":<36}' + ''.join(f'{name:>8}' for name in names))
    for row in ROWS:
        print(f'{row:<36}' + ''.join(f'{np.mean(scores[row, name]):8.3f}' for name in names))
    print()
    print('per trial, dev set:')
    print(f'{"trial":<52}' + ''.join(f'{row[:10]:>11}' for row in ROWS))
    for i, rec in enumerate(DATA['dev']):
        label = Path(rec.name).name.split('.')[0]
        print(f'{label:<52}' + ''.join(f'{scores[row, "dev"][i]:11.3f}' for row in ROWS))


def cross_validate():
    """Choose the estimator's settings by 2-fold cross-validation over trials; print it."""
    n = len(DATA['broad'])
    # Trial j of set k sits at k n + j: with n even, all its versions share a fold.
    recordings = [rec for name in CV_SETS for rec in DATA[name]]
    ranges = [tuning.ParamRange.parse(text) for text in CV_RANGES]
    objective = tuning.Objective(recordings, filter_settings.FilterSettings(), ranges)
    everything = range(len(recordings))
    heldout = np.full(len(recordings), np.nan)
    for fold in range(2):
        train = [i for i in everything if i % 2 != fold]
        test = [i for i in everything if i % 2 == fold]
        values, error = tuning.search(objective, train, CV_POINTS, CV_REFINE)
        for i in test:
            heldout[i] = objective.error(values, i)
        print(f'fold {fold}: fit on {len(train)} files, training {error:.3f} deg at '
              + ', '.join(f'{r.name}={v:.4g}' for r, v in zip(ranges, values))
              + '; held-out ' + ', '.join(
                  f'{name} {np.mean(heldout[k * n:(k + 1) * n][fold::2]):.3f}'
                  for k, name in enumerate(CV_SETS)), flush=True)
    values, error = tuning.search(objective, everything, CV_POINTS, CV_REFINE)
    print('held-out, both folds: ' + ', '.join(
        f'{name} {np.mean(heldout[k * n:(k + 1) * n]):.3f}' for k, name in enumerate(CV_SETS))
        + ' deg')
    print(f'fit on all: {error:.3f} deg at '
          + ', '.join(f'{r.name}={v:.4g}' for r, v in zip(ranges, values))
          + f' ({objective.runs} filter runs)')


def main():
    """Build the sets, then compare the filters or cross-validate."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--workers', type=int, default=2, help='worker processes')
    parser.add_argument('--cv', action='store_true',
                        help="cross-validate the estimator's settings instead")
    args = parser.parse_args()
    start = time.perf_counter()
    DATA.update(datasets([recording_csv.read_csv(p) for p in broad_paths(quick=False)]))
    if args.cv:
        cross_validate()
    else:
        compare(args.workers)
    print(f'run time: {time.perf_counter() - start:.0f} s')


if __name__ == '__main__':
    main()
