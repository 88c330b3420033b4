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

"""The stamp clock servo alone, fed by a simulated sensor clock and polls."""

import math

import numpy as np
import pytest

from imu_dcm_fusion.device.clock import ServoSettings, StampClock


def run(clock, true_period_s, duration_s, seed=0, poll_s=(0.001, 0.012), t0_s=0.0,
        first_index=0):
    """Poll a sensor sampling every ``true_period_s`` from ``t0_s``; return stamps and truth.

    Sample ``i`` (from ``first_index``) is taken at ``t0_s + (i - first_index + u) *
    true_period_s`` with a fixed phase ``u``; a poll at ``t`` counts every sample
    taken by then.
    """
    rng = np.random.default_rng(seed)
    phase = 0.37
    t, next_index, stamps, truth = t0_s, first_index, [], []
    while t < t0_s + duration_s:
        t += rng.uniform(*poll_s)
        newest = first_index + math.floor((t - t0_s) / true_period_s - phase)
        if newest < next_index:
            continue
        index = np.arange(next_index, newest + 1)
        stamps.append(clock.stamp_s(index))
        truth.append(t0_s + (index - first_index + phase) * true_period_s)
        clock.track(t, newest)
        next_index = newest + 1
    return np.concatenate(stamps), np.concatenate(truth)


@pytest.mark.parametrize('rate_error', [0.0, 0.01, -0.01])
def test_servo_locks_to_an_off_rate_clock(rate_error):
    nominal = 0.005
    clock = StampClock(nominal)
    clock.anchor(0.0, 0)
    true_period = nominal / (1 + rate_error)
    stamps, truth = run(clock, true_period, 200.0)
    assert np.all(np.diff(stamps) > 0)
    error = stamps - truth
    late = truth > 150.0
    # Locked: within a small fraction of a period, biased only by the
    # shortest sample-to-poll delay of a window.
    assert np.max(np.abs(error[late])) < 0.2e-3
    assert clock.period_est_s == pytest.approx(true_period, rel=1e-5)
    assert abs(clock.offset_s) < 0.2e-3


@pytest.mark.parametrize('rate_error', [0.01, -0.01])
def test_the_period_is_measured_from_the_second_window_on(rate_error):
    nominal = 0.005
    clock = StampClock(nominal)
    true_period = nominal / (1 + rate_error)
    stamps, truth = run(clock, true_period, 2.2)
    # Two windows: the period to about 0.1 % (the envelope points' delays
    # over the second between them), where the loop's integrator alone has
    # learnt 3 % of the chip's 1 %.
    assert clock.period_est_s == pytest.approx(true_period, rel=1.5e-3)
    stamps, truth = run(clock, true_period, 30.0, t0_s=truth[-1] + true_period,
                        first_index=len(stamps))
    assert np.all(np.abs(stamps - truth)[truth > 15.0] < 1e-3)


def test_anchor_stamps_the_next_sample_half_a_step_after_and_keeps_the_period():
    clock = StampClock(0.01)
    run(clock, 0.01 / 1.02, 120.0)
    period = clock.period_est_s
    assert period == pytest.approx(0.01 / 1.02, rel=1e-4)
    clock.anchor(500.0, 1234)
    assert clock.stamp_s(1234) == pytest.approx(500.0 + period / 2)
    assert clock.stamp_s(1235) - clock.stamp_s(1234) == pytest.approx(period)
    assert clock.period_est_s == period


def test_rate_estimate_stays_within_its_bound():
    clock = StampClock(0.005, ServoSettings(max_rate_error=0.03))
    run(clock, 0.005 / 1.10, 60.0)
    assert clock.period_est_s == pytest.approx(0.005 * 0.97)


def test_the_newest_stamp_given_out_stays_when_the_step_changes():
    clock = StampClock(0.001)
    clock.anchor(0.0, 0)
    newest = clock.stamp_s(49)
    clock.track(1.5, 49)  # a full window, 1.45 s late: the step changes, re-based on 49
    assert clock.stamp_s(49) == newest
    # The slew is capped at 1 % of a period.
    step = clock.stamp_s(50) - newest
    assert step == pytest.approx(clock.period_est_s + 0.01 * 0.001)


@pytest.mark.parametrize('kwargs, words', [
    ({'window_s': 0.0}, 'window_s'), ({'time_constant_s': math.nan}, 'time_constant_s'),
    ({'window_s': 20.0}, 'shorter'), ({'max_slew': 0.6}, 'max_slew'),
    ({'max_rate_error': 0}, 'max_rate_error')])
def test_servo_settings_are_validated(kwargs, words):
    with pytest.raises(ValueError, match=words):
        ServoSettings(**kwargs)


def test_nominal_period_must_be_positive():
    with pytest.raises(ValueError, match='nominal_period_s'):
        StampClock(0.0)


def test_an_anchor_behind_the_stamps_given_out_continues_them_and_slews_the_lead_out():
    # A chip 2 % fast: until its period is measured (the second window), the
    # stamps run ahead of the host.
    nominal, true_period = 0.005, 0.005 / 1.02
    clock = StampClock(nominal)
    stamps, truth = run(clock, true_period, 1.5)
    lead_s = stamps[-1] - truth[-1]
    assert lead_s > 2 * nominal  # the precondition: the anchor would step back
    last_index = len(stamps) - 1
    # The FIFO restarts right after the newest sample (an I2C error mid-read).
    t_anchor_s = truth[-1] + 0.001
    assert clock.anchor(t_anchor_s, last_index + 1, (last_index, stamps[-1])) is True
    assert clock.stamp_s(last_index + 1) > stamps[-1] + (1 - clock.settings.max_slew) * nominal
    # Polled on from there, the stamps keep increasing and come back to the truth.
    after, truth_after = run(clock, true_period, 60.0, t0_s=truth[-1], first_index=last_index + 1)
    assert after[0] > stamps[-1]
    assert np.all(np.diff(after) > 0)
    assert abs(after[-1] - truth_after[-1]) < 0.2 * lead_s


def test_an_anchor_after_the_stamps_given_out_is_not_a_slew():
    clock = StampClock(0.005)
    stamps, truth = run(clock, 0.005, 5.0)
    last_index = len(stamps) - 1
    assert clock.anchor(truth[-1] + 0.4, last_index + 80, (last_index, stamps[-1])) is False
    assert clock.stamp_s(last_index + 80) == pytest.approx(truth[-1] + 0.4 + 0.0025, abs=1e-4)
