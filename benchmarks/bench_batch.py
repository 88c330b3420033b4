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

"""Throughput of ``DcmFilter.update_batch`` next to VQF's batch paths, on the same data.

A recording (default: the first BROAD trial in ``../shared/data/broad``, or
a simulated swing trial without it) is repeated end to end to about
``--samples`` samples.  Each contender runs over it in the same process;
the table gives samples per second (best wall time of ``--repeats``, taken
round robin) and the ratio to VQF's C++ ``updateBatch``:

* ours, numba-compiled (compiled once before timing);
* ours, the same kernel in plain Python (on the first ``--python-samples``);
* VQF ``VQF(Ts).updateBatch(gyr, acc)`` (C++, 6D);
* VQF ``offlineVQF`` (C++, forward-backward, 6D) and ``PyVQF.updateBatch``
  (pure Python, on the first ``--python-samples``), for scale;
* with ``--parts``, ours numba-compiled again with the rest detector, the
  offset estimator in motion and the earth-frame low-pass turned off in
  turn: what each feature costs per sample.

Run from the repository root (``pip install -r requirements-bench.txt``)::

    PYTHONPATH=. python3 benchmarks/bench_batch.py [RECORDING] [--samples N] [--repeats R] \
        [--parts]
"""

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from imu_dcm_fusion.core import filter_settings, fusion, motions, simulator
from imu_dcm_fusion.offline import bag

REPO_ROOT = Path(__file__).resolve().parent.parent


def default_recording():
    """Return the first BROAD trial, or None when the shared data is not there."""
    data = Path(os.environ.get('IMU_DCM_FUSION_DATA', REPO_ROOT.parent / 'shared' / 'data'))
    trials = sorted((data / 'broad').glob('*.csv.gz'))
    return trials[0] if trials else None


def load(path, samples):
    """Return gyro, accel (N, 3) and dt (N,) of a recording tiled to ``samples``, and its name."""
    if path:
        rec = bag.read_recording(path)
    else:
        motion = motions.SwingMotion()
        rec = simulator.simulate(motion, 200.0, motion.duration_s, seed=0)
    tiles = -(-samples // len(rec))
    gyro = np.ascontiguousarray(np.tile(rec.gyro_rad_s, (tiles, 1))[:samples])
    accel = np.ascontiguousarray(np.tile(rec.accel_m_s2, (tiles, 1))[:samples])
    dt = np.full(samples, float(np.median(rec.dt_s)))
    return gyro, accel, dt, rec.name


def ours(compiled, settings=None):
    """Return a runner of a fresh ``DcmFilter(settings).update_batch`` (numba or Python)."""
    def run(gyro, accel, dt):
        fusion.DcmFilter(settings).update_batch(gyro, accel, dt, compiled=compiled)
    return run


def parts():
    """Return ``(label, settings)`` of the defaults with features turned off, for ``--parts``."""
    defaults = filter_settings.FilterSettings()
    off = {'rest detector off': {'rest_detection': False},
           'offset in motion off': {'offset_in_motion': False},
           'both off': {'rest_detection': False, 'offset_in_motion': False},
           'both and low-pass off': {'rest_detection': False, 'offset_in_motion': False,
                                     'accel_time_constant_s': 0.0}}
    return [(f'  numba, {label}', dataclasses.replace(defaults, **changes))
            for label, changes in off.items()]


def vqf_batch(gyro, accel, dt):
    """Run VQF's C++ batch update (6D: no magnetometer)."""
    from vqf import VQF
    VQF(float(dt[0])).updateBatch(gyro, accel)


def vqf_offline(gyro, accel, dt):
    """Run VQF's C++ offline (forward-backward) estimate, 6D."""
    from vqf import offlineVQF
    offlineVQF(gyro, accel, None, float(dt[0]))


def pyvqf_batch(gyro, accel, dt):
    """Run VQF's pure-Python batch update."""
    from vqf import PyVQF
    PyVQF(float(dt[0])).updateBatch(gyro, accel)


def best_time_s(function, args, repeats, clock=time.perf_counter):
    """Return the shortest time of ``repeats`` calls of ``function(*args)`` on ``clock``."""
    best = float('inf')
    for _ in range(repeats):
        start = clock()
        function(*args)
        best = min(best, clock() - start)
    return best


def best_rates(contenders, gyro, accel, dt):
    """Return each contender's samples per second, from its best wall time.

    The repeats go round robin, every contender once per round: a machine
    whose speed drifts (a shared host) then slows all of them alike, and
    the ratios hold where sequential best-ofs would compare different
    minutes.
    """
    best_s = [float('inf')] * len(contenders)
    for round_ in range(max(repeats for *_, repeats in contenders)):
        for i, (_, function, n, repeats) in enumerate(contenders):
            if round_ < repeats:
                start = time.perf_counter()
                function(gyro[:n], accel[:n], dt[:n])
                best_s[i] = min(best_s[i], time.perf_counter() - start)
    return [n / best for (_, _, n, _), best in zip(contenders, best_s)]


def main():
    """Time every contender and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('recording', nargs='?', default=default_recording(),
                        help='recording CSV or bag (default: the first BROAD trial, else '
                             'simulated)')
    parser.add_argument('--samples', type=int, default=1_000_000)
    parser.add_argument('--python-samples', type=int, default=50_000,
                        help='samples for the pure-Python contenders')
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--parts', action='store_true',
                        help='also time ours with features turned off (see above)')
    args = parser.parse_args()
    gyro, accel, dt, name = load(args.recording, args.samples)
    n_py = min(args.python_samples, len(dt))
    ours(True)(gyro[:10], accel[:10], dt[:10])  # compile (or load the cache) before timing
    contenders = [
        ('imu_dcm_fusion update_batch, numba', ours(True), len(dt), args.repeats),
        ('imu_dcm_fusion update_batch, Python', ours(False), n_py, args.repeats),
        ('VQF updateBatch (C++)', vqf_batch, len(dt), args.repeats),
        ('VQF offlineVQF (C++)', vqf_offline, len(dt), args.repeats),
        # PyVQF takes seconds per run: one run tells its scale.
        ('PyVQF updateBatch (Python)', pyvqf_batch, n_py, 1),
    ]
    if args.parts:
        contenders += [(label, ours(True, settings), len(dt), args.repeats)
                       for label, settings in parts()]
    results = [(label, n, repeats, rate) for (label, _, n, repeats), rate
               in zip(contenders, best_rates(contenders, gyro, accel, dt))]
    reference = results[2][3]
    print(f'data: {name}, tiled to {len(dt)} samples')
    print(f'{"contender":<38} {"samples":>9} {"best of":>7} {"samples/s":>12} {"us/sample":>10} '
          f'{"vs VQF batch":>12}')
    for label, n, repeats, rate in results:
        print(f'{label:<38} {n:9d} {repeats:7d} {rate:12.4g} {1e6 / rate:10.3f} '
              f'{rate / reference:11.2f}x')


if __name__ == '__main__':
    main()
