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

"""Gain tuning on recordings, with k-fold cross-validation of the result.

The paper set Kp and Ki by the Good Gain method on its own sensor; here
the gains (and any other numeric field of :class:`FilterSettings`) are
searched to minimise an error over recordings:

* a recording with ground truth counts its BROAD inclination RMSE, deg;
* one without truth is taken to be at rest and counts the drift plus the
  noise RMSE of roll and pitch (the paper's Table 1 figures), deg.

The search is a log-spaced grid over the ranges, then a pattern search in
log space around the best grid point.  Every run of the filter over a file
is cached, so the folds share the grid.  The reported error is the
held-out one: each file is scored with gains tuned on the other folds.
"""

import dataclasses
import enum
import itertools
import math
from typing import NamedTuple

import numpy as np
import yaml

from imu_dcm_fusion.core import filter_settings, metrics
from imu_dcm_fusion.core.settings_error import SettingsError
from imu_dcm_fusion.offline.report import drift_noise_deg, estimate, settings_dict

DEFAULT_RANGES = ('kp=0.01:10', 'ki=0:1')
# A range from zero searches 0 and a log grid over this many decades below its top.
ZERO_DECADES = 3
# Pattern search: stop once a step is smaller than this factor.
MIN_STEP_FACTOR = 1.01


def tunable_fields():
    """Names of the numeric (float, not bool or enum) fields of ``FilterSettings``."""
    defaults = filter_settings.FilterSettings()
    return [field.name for field in dataclasses.fields(defaults)
            if isinstance(getattr(defaults, field.name), float)
            and not isinstance(getattr(defaults, field.name), (bool, enum.Enum))]


class ParamRange(NamedTuple):
    """A search range of one settings field, searched in log space."""

    name: str
    low: float
    high: float

    @classmethod
    def parse(cls, text):
        """Parse ``NAME=LOW:HIGH``; a zero LOW adds 0 to a grid starting at HIGH/1000.

        Raises
        ------
        SettingsError
            If the text, the name or the bounds are invalid; a field's own
            limits are checked by building settings at both bounds.

        """
        name, _, bounds = text.partition('=')
        low_text, _, high_text = bounds.partition(':')
        name = name.strip().replace('-', '_')
        if name not in tunable_fields():
            raise SettingsError(f'cannot tune {name!r}; numeric settings: '
                                f'{", ".join(tunable_fields())}')
        try:
            low, high = float(low_text), float(high_text)
        except ValueError:
            raise SettingsError(f'expected NAME=LOW:HIGH, got {text!r}') from None
        if not 0.0 <= low < high or not math.isfinite(high):
            raise SettingsError(f'{name}: need 0 <= LOW < HIGH, got {low!r}:{high!r}')
        for bound in (low, high):
            filter_settings.FilterSettings().replace(**{name: bound})
        return cls(name, low, high)

    def grid(self, points):
        """Return ``points`` values: log-spaced, with 0 first if the range starts at 0."""
        if self.low > 0.0:
            return np.geomspace(self.low, self.high, points)
        start = self.high / 10 ** ZERO_DECADES
        return np.concatenate([[0.0], np.geomspace(start, self.high, points - 1)])


def file_error(rec, settings):
    """Return the tuning criterion of one recording, deg (see the module docstring)."""
    q = estimate(rec, settings)
    scored = rec.scored()
    if np.any(scored):
        # BROAD's inclination RMSE, as metrics.score has it, without the
        # other two errors: scoring would otherwise cost more than the filter.
        error = metrics.inclination_error_rad(q[scored], rec.truth_wxyz[scored])
        return float(np.degrees(metrics.rmse(error)))
    drift, noise = drift_noise_deg(rec.time_s, q)
    return float(np.sum(np.abs(drift[:2])) + np.sum(noise[:2]))


class Objective:
    """Mean criterion over subsets of recordings, for settings given as range values.

    Parameters
    ----------
    recordings : sequence of Recording
    base : FilterSettings
        Fields not searched keep these values.
    ranges : sequence of ParamRange
    progress : callable, optional
        Called as ``progress(runs)`` after each filter run.

    """

    def __init__(self, recordings, base, ranges, progress=None):
        self.recordings = list(recordings)
        self.base = base
        self.ranges = list(ranges)
        self.progress = progress
        self._cache = {}

    @property
    def runs(self):
        """Count the filter runs over a file so far."""
        return len(self._cache)

    def settings(self, values):
        """Return the base settings with the searched fields set to ``values``."""
        return self.base.replace(**{r.name: float(v) for r, v in zip(self.ranges, values)})

    def error(self, values, index):
        """Criterion of recording ``index`` with ``values``, cached."""
        key = (tuple(float(v) for v in values), index)
        if key not in self._cache:
            self._cache[key] = file_error(self.recordings[index], self.settings(values))
            if self.progress:
                self.progress(self.runs)
        return self._cache[key]

    def mean(self, values, indices):
        """Mean criterion over the recordings ``indices``."""
        return float(np.mean([self.error(values, i) for i in indices]))


def grid_points(dimensions):
    """Grid values per parameter: about 200 grid points in all, at least 5 per axis."""
    return max(5, int(round(200 ** (1.0 / dimensions))))


def search(objective, indices, points=None, max_refine=60):
    """Minimise the mean criterion over ``indices``: a grid, then a log-space pattern search.

    Parameters
    ----------
    objective : Objective
    indices : sequence of int
        The recordings to fit on.
    points : int, optional
        Grid values per parameter (default :func:`grid_points`).
    max_refine : int
        Most refinement evaluations.

    Returns
    -------
    values : tuple of float
    error : float

    """
    ranges = objective.ranges
    points = points or grid_points(len(ranges))
    grids = [r.grid(points) for r in ranges]
    best, best_error = None, math.inf
    for values in itertools.product(*grids):
        error = objective.mean(values, indices)
        if error < best_error:
            best, best_error = values, error
    # Start between grid points: the grid neighbours are already known to be worse.
    factor = max(math.sqrt(g[-1] / g[-2]) for g in grids)
    best = list(best)
    evaluations = 0
    while factor > MIN_STEP_FACTOR and evaluations < max_refine:
        improved = False
        for i, r in enumerate(ranges):
            if best[i] == 0.0:
                continue  # the grid compared zero with the smallest positive value
            for step in (factor, 1.0 / factor):
                candidate = list(best)
                candidate[i] = min(max(best[i] * step, r.low), r.high)
                if candidate[i] == best[i]:
                    continue
                evaluations += 1
                error = objective.mean(candidate, indices)
                if error < best_error:
                    best, best_error, improved = candidate, error, True
                    break
        if not improved:
            factor = math.sqrt(factor)
    return tuple(best), best_error


class TuneResult(NamedTuple):
    """Outcome of :func:`tune`."""

    settings: filter_settings.FilterSettings
    """Settings fit on all recordings."""
    training_error: float
    """Their mean criterion on all recordings, deg."""
    heldout_error: float
    """Mean over recordings of the criterion with gains fit without its fold, deg (NaN
    with a single recording)."""
    folds: list
    """Per fold: ``{'test': [names], 'params': {..}, 'heldout_error': deg}``."""
    runs: int
    """Filter runs over a file."""


def tune(recordings, base=None, ranges=None, folds=None, points=None, progress=None):
    """Search settings on recordings and cross-validate the result.

    Parameters
    ----------
    recordings : sequence of Recording
    base : FilterSettings, optional
    ranges : sequence of ParamRange, optional
        Default ``DEFAULT_RANGES`` (kp and ki).
    folds : int, optional
        Default ``min(5, len(recordings))``; recording ``i`` goes to fold
        ``i % folds``.  Fewer than 2 folds skip the cross-validation.
    points : int, optional
        Grid values per parameter.
    progress : callable, optional
        See :class:`Objective`.

    Returns
    -------
    TuneResult

    """
    recordings = list(recordings)
    if not recordings:
        raise SettingsError('tune needs at least one recording')
    base = base or filter_settings.FilterSettings()
    ranges = list(ranges or [ParamRange.parse(text) for text in DEFAULT_RANGES])
    folds = min(5, len(recordings)) if folds is None else folds
    if not 1 <= folds <= len(recordings):
        raise SettingsError(f'folds must be in [1, {len(recordings)}], got {folds}')
    objective = Objective(recordings, base, ranges, progress)
    everything = range(len(recordings))
    fold_results, heldout = [], np.full(len(recordings), np.nan)
    if folds >= 2:
        for fold in range(folds):
            test = [i for i in everything if i % folds == fold]
            train = [i for i in everything if i % folds != fold]
            values, _ = search(objective, train, points)
            for i in test:
                heldout[i] = objective.error(values, i)
            fold_results.append({
                'test': [recordings[i].name for i in test],
                'params': {r.name: float(v) for r, v in zip(ranges, values)},
                'heldout_error': float(np.mean(heldout[test]))})
    values, training_error = search(objective, everything, points)
    return TuneResult(objective.settings(values), training_error,
                      float(np.mean(heldout)) if folds >= 2 else math.nan,
                      fold_results, objective.runs)


def params_yaml(settings, comments=()):
    """Render settings as a ROS 2 parameter file for ``--params-file``, with PyYAML.

    Parameters
    ----------
    settings : FilterSettings
    comments : sequence of str
        Lines written as ``#`` comments at the top (a line break in one
        starts a new comment line).

    Returns
    -------
    str
        ``/**: ros__parameters: {field: value, ...}`` with every field of
        the settings; enums by value.  Floats keep a decimal point (PyYAML
        writes ``1.0e-05``, not ``1e-05``, which YAML 1.1 readers take for
        a string), as rclpy rejects an int for a double parameter.

    """
    lines = [f'# {line}' for comment in comments for line in str(comment).splitlines()]
    document = {'/**': {'ros__parameters': settings_dict(settings)}}
    body = yaml.safe_dump(document, default_flow_style=False, sort_keys=False)
    return '\n'.join(lines + [body])
