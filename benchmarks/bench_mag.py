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

"""9-axis (gyro, accelerometer, magnetometer) accuracy next to peers, in one run.

What it measures
----------------
* BROAD: the 14 trials in ``../shared/data/broad`` with their raw
  magnetometer (``mx, my, mz``, not calibrated).  Per trial the total,
  heading and inclination RMSE over the samples with ``moving = 1`` and
  truth (``metrics.score``), then the mean over the trials, twice:
  BROAD's rule (the truth's north taken for magnetic north) and with the
  truth turned about the vertical so that the measured field points north
  (``metrics.truth_north_on_field``; one angle per trial, the same for
  every method).
* Simulated MPU6050 trials at 100 Hz with a magnetometer
  (``simulator.MagneticField``: 48 uT, dip 65 deg, 0.2 uT noise): the
  paper's swing trial started 40 deg east of north; the same with a
  25 uT disturbance for 20 s mid-trial; and a 120 s wander (never at rest)
  with a 1 deg/s gyro offset per axis.  Scored by total RMSE over the
  moving samples.

Peers (all 9D, raw data, their defaults)
----------------------------------------
* ours: ``DcmFilter(FilterSettings()).update_batch(..., mag=...)``, and
  6D (no field) for the inclination it must not lose.
* VQF (``vqf``): online ``VQF(Ts).updateBatch(gyr, acc, mag)['quat9D']``;
  ``offlineVQF(...)['quat9D']`` is forward-backward, NON-CAUSAL: a
  reference, not a competitor.
* Madgwick (``ahrs.filters.Madgwick`` with ``mag``, MARG mode, its default
  gain); its earth frame is x north, z up (NWU), turned here to ENU.
* x-io Fusion (``imufusion.Ahrs.update`` in deg/s, g and uT, ENU
  convention, its default settings, sample rate set).

``--scan`` adds the flatness of our optimum: the BROAD means (both
scorings, and the three magnet trials by BROAD's rule) over a grid of
``mag_gain`` and ``mag_norm_tolerance`` around the defaults, the rest kept.

Run on demand (``pip install -r requirements-bench.txt``) from the
repository root::

    PYTHONPATH=. python3 benchmarks/bench_mag.py [--scan]
"""

import argparse
import math
import os
from pathlib import Path

import numpy as np

from imu_dcm_fusion.core import (
    constants, filter_settings, fusion, metrics, motions, quaternion, simulator)
from imu_dcm_fusion.offline import recording_csv

REPO_ROOT = Path(__file__).resolve().parent.parent
G = constants.STANDARD_GRAVITY_M_S2
RATE_HZ = 100.0
MAGNET_TRIALS = ('28', '32', '35')
# NWU -> ENU: a turn of +90 deg about up.
NWU_TO_ENU = np.array([math.cos(math.pi / 4.0), 0.0, 0.0, math.sin(math.pi / 4.0)])


def broad_recordings():
    """Return the BROAD trials with their magnetometer, or exit if the shared data is absent."""
    data = Path(os.environ.get('IMU_DCM_FUSION_DATA', REPO_ROOT.parent / 'shared' / 'data'))
    paths = sorted((data / 'broad').glob('*.csv.gz'))
    if not paths:
        raise SystemExit(f'no BROAD trials in {data / "broad"}')
    return {p.name[:2]: recording_csv.read_csv(p) for p in paths}


def simulated_recordings():
    """Return the simulated 9-axis trials (see the module docstring)."""
    field = simulator.MagneticField(norm_t=48e-6, dip_rad=math.radians(65.0))
    disturbed = simulator.MagneticField(norm_t=48e-6, dip_rad=math.radians(65.0),
                                        disturbances=((25.0, 45.0, (25e-6, 0.0, 0.0)),))
    yaw = math.radians(40.0)
    swing = motions.MountedMotion(motions.SwingMotion(repetitions=3),
                                  (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)))
    offset = simulator.SensorErrors(gyro_bias_rad_s=(math.radians(1.0),) * 3)
    duration = swing.body.duration_s
    return {
        'sim swing': simulator.simulate(swing, RATE_HZ, duration, seed=1, field=field),
        'sim swing, disturbed': simulator.simulate(swing, RATE_HZ, duration, seed=2,
                                                   field=disturbed),
        'sim wander, 1 deg/s offset': simulator.simulate(motions.WanderMotion(), RATE_HZ,
                                                         120.0, offset, seed=3, field=field),
    }


def sample_period(rec):
    """Return the median sample interval, s."""
    return float(np.median(np.diff(rec.time_s)))


def run_ours(rec, settings=None, with_field=True):
    """Run ``DcmFilter`` over a recording, with its field or 6-axis."""
    return fusion.DcmFilter(settings).update_batch(
        rec.gyro_rad_s, rec.accel_m_s2, rec.dt_s,
        mag=rec.mag_t if with_field else None).quaternion_wxyz


def run_vqf(rec, offline=False):
    """Run VQF 9D, online (``updateBatch``) or offline (``offlineVQF``)."""
    from vqf import VQF, offlineVQF
    gyr = np.ascontiguousarray(rec.gyro_rad_s)
    acc = np.ascontiguousarray(rec.accel_m_s2)
    mag = np.ascontiguousarray(rec.mag_t * 1e6)
    if offline:
        return offlineVQF(gyr, acc, mag, sample_period(rec))['quat9D']
    return VQF(sample_period(rec)).updateBatch(gyr, acc, mag)['quat9D']


def run_madgwick(rec):
    """Run ``ahrs.filters.Madgwick`` with the magnetometer (MARG), turned to ENU."""
    from ahrs.filters import Madgwick
    q = Madgwick(gyr=rec.gyro_rad_s, acc=rec.accel_m_s2, mag=rec.mag_t * 1e3,
                 frequency=1.0 / sample_period(rec)).Q
    return quaternion.multiply(NWU_TO_ENU, q)


def run_xio_fusion(rec):
    """Run x-io Fusion's ``Ahrs.update`` per sample, ENU, its default settings."""
    import imufusion
    rate = 1.0 / sample_period(rec)
    settings = imufusion.AhrsSettings()
    settings.sample_rate = rate
    settings.convention = imufusion.CONVENTION_ENU
    ahrs_filter = imufusion.Ahrs()
    ahrs_filter.set_settings(settings)
    ahrs_filter.set_sample_period(1.0 / rate)
    gyro_deg_s = np.degrees(rec.gyro_rad_s)
    accel_g = rec.accel_m_s2 / G
    mag_ut = rec.mag_t * 1e6
    out = np.empty((len(rec), 4))
    for k in range(len(rec)):
        ahrs_filter.update(gyro_deg_s[k], accel_g[k], mag_ut[k])
        out[k] = ahrs_filter.get_quaternion()
    return out


METHODS = (
    ('ours 9D (defaults)', run_ours),
    ('ours 6D (no field)', lambda rec: run_ours(rec, with_field=False)),
    ('VQF 9D online', run_vqf),
    ('VQF 9D offline NON-CAUSAL', lambda rec: run_vqf(rec, offline=True)),
    ('Madgwick 9D (ahrs)', run_madgwick),
    ('Fusion 9D (imufusion)', run_xio_fusion),
)


def scores(q, rec):
    """Return (total, heading, inclination) by BROAD's rule and (total, heading) N=field."""
    s = metrics.score(q, rec)
    return (s['total_rmse_deg'], s['heading_rmse_deg'], s['inclination_rmse_deg'],
            s['field_north_total_rmse_deg'], s['field_north_heading_rmse_deg'])


def check_conventions(sim):
    """Every peer heads within a few degrees on the plain simulated swing (a frame check)."""
    for label, method in METHODS:
        if '6D' in label:
            continue
        total = scores(method(sim), sim)[0]
        if not total < 5.0:
            raise SystemExit(f'{label}: {total:.1f} deg total on the simulated swing: '
                             'a frame or unit mismatch')


def table(title, names, results):
    """Print one table: a row per method, a column per trial, and the mean."""
    print(f'\n{title}')
    print(f'{"method":<28}' + ''.join(f'{n[:8]:>9}' for n in names) + f'{"mean":>9}')
    for label, values in results.items():
        print(f'{label:<28}' + ''.join(f'{v:9.2f}' for v in values) +
              f'{np.mean(values):9.2f}')


def scan(broad):
    """Print the BROAD means over a grid around the defaults (flatness of the optimum)."""
    print('\nflatness: BROAD means, ours 9D, over mag_gain x mag_norm_tolerance')
    print(f'{"mag_gain":>9} {"norm tol":>9} {"BROAD":>7} {"N=field":>8} '
          + ''.join(f'{"trial " + t:>9}' for t in MAGNET_TRIALS))
    for gain in (0.05, 0.07, 0.09, 0.11, 0.13, 0.15):
        for tolerance in (0.1, 0.15, 0.2):
            settings = filter_settings.FilterSettings(mag_gain=gain, mag_norm_tolerance=tolerance)
            rows = {name: scores(run_ours(rec, settings), rec) for name, rec in broad.items()}
            broad_mean = np.mean([r[0] for r in rows.values()])
            north_mean = np.mean([r[3] for r in rows.values()])
            print(f'{gain:9.2f} {tolerance:9.2f} {broad_mean:7.2f} {north_mean:8.2f} '
                  + ''.join(f'{rows[t][0]:9.2f}' for t in MAGNET_TRIALS))


def main():
    """Run every method over BROAD and the simulated trials; print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--scan', action='store_true', help='also scan gain and tolerance')
    args = parser.parse_args()
    sims = simulated_recordings()
    check_conventions(sims['sim swing'])
    broad = broad_recordings()
    names = list(broad)
    results = {label: [scores(method(rec), rec) for rec in broad.values()]
               for label, method in METHODS}
    for column, title in ((0, "total RMSE, deg, BROAD's rule"),
                          (3, 'total RMSE, deg, truth north on the field'),
                          (1, "heading RMSE, deg, BROAD's rule"),
                          (2, 'inclination RMSE, deg')):
        table(title, names, {label: [r[column] for r in rows]
                             for label, rows in results.items()})
    table('simulated trials: total RMSE, deg', list(sims),
          {label: [scores(method(rec), rec)[0] for rec in sims.values()]
           for label, method in METHODS})
    if args.scan:
        scan(broad)


if __name__ == '__main__':
    main()
