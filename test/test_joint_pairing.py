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

"""Two streams paired by stamp: two clocks, two rates, batches, a silent stream, bad samples.

The oracle is the simulated motion itself: the other stream's state handed
to each lead sample must be the motion's orientation at the lead's stamp.
"""

import math
import random

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import pairing
from imu_dcm_fusion.core.pairing import LEAD, OTHER, Refused, StreamSample, Unpaired


class Spin:
    """A body turning at a steady rate about a fixed axis, from a start orientation."""

    def __init__(self, rate_rad_s=(0.4, -1.1, 0.7), start_rotvec=(0.3, 0.2, -0.5)):
        self.rate = np.asarray(rate_rad_s)
        self.start = Rotation.from_rotvec(start_rotvec)

    def rotation(self, t_s):
        return self.start * Rotation.from_rotvec(np.outer(t_s, self.rate))

    def rates(self, t_s):
        return np.tile(self.rate, (len(t_s), 1))

    def samples(self, t_ns):
        """Return the samples at the stamps ``t_ns``: true orientation and rate, gravity."""
        t_s = np.asarray(t_ns) * 1e-9
        xyzw = self.rotation(t_s).as_quat()
        rates = self.rates(t_s)
        return [StreamSample(int(t), (q[3], q[0], q[1], q[2]), tuple(w), (0.0, 0.0, 9.81))
                for t, q, w in zip(t_ns, xyzw.tolist(), rates.tolist())]


class Wobble(Spin):
    """A body whose rate changes all the time: interpolation has something to get wrong."""

    def rotation(self, t_s):
        t = np.asarray(t_s, dtype=float)
        rotvec = np.stack([0.8 * np.sin(2.1 * t), 0.6 * np.sin(1.3 * t + 1.0),
                           0.5 * t + 0.3 * np.cos(0.9 * t)], axis=-1)
        return self.start * Rotation.from_rotvec(rotvec)

    def rates(self, t_s):
        dt = 1e-6
        return (self.rotation(t_s - dt).inv() * self.rotation(t_s + dt)).as_rotvec() / (2 * dt)


def stamps_ns(rate_hz, clock_error, start_s, stop_s, jitter_s=0.0, seed=0):
    """Sample instants of a chip at ``rate_hz`` whose clock runs ``clock_error`` fast."""
    rng = np.random.default_rng(seed)
    period = 1.0 / (rate_hz * (1.0 + clock_error))
    t = np.arange(start_s, stop_s, period)
    t = t + rng.uniform(-jitter_s, jitter_s, t.shape)
    return np.round(t * 1e9).astype(np.int64)


def interleave(streams, seed=0, max_batch=12, max_lead_s=0.05):
    """Deliver each stream's samples in order, in batches of random size, streams interleaved.

    As two publishers' batches reach a subscriber: each stream in order, a
    stream's batch at most ``max_lead_s`` (in stamps) ahead of the other's
    delivered samples.
    """
    rng = random.Random(seed)
    positions = [0] * len(streams)
    out = []
    lead_ns = round(max_lead_s * 1e9)

    def newest(j):
        return streams[j][positions[j] - 1].t_ns if positions[j] else -2 ** 62

    while any(p < len(s) for p, s in zip(positions, streams)):
        live = [k for k, s in enumerate(streams) if positions[k] < len(s)]
        k = rng.choice(live)
        limit = min((newest(j) for j in range(len(streams)) if j != k), default=2 ** 62)
        n = rng.randint(1, max_batch)
        batch = [x for x in streams[k][positions[k]:positions[k] + n]
                 if x.t_ns <= limit + lead_ns]
        if not batch and all(streams[j][positions[j]].t_ns > min(
                (newest(i) for i in range(len(streams)) if i != j), default=2 ** 62) + lead_ns
                for j in live):
            # Both wait on the other (a gap): the older next sample goes.
            k = min(live, key=lambda j: streams[j][positions[j]].t_ns)
            batch = streams[k][positions[k]:positions[k] + 1]
        for sample in batch:
            out.append((k, sample))
        positions[k] += len(batch)
    return out


def run(pairer, deliveries):
    pairs = []
    for stream, sample in deliveries:
        pairs.extend(pairer.take(stream, sample))
    return pairs


def angles_deg(states, rotations):
    """Angles between each state's orientation and the true rotation, deg."""
    xyzw = np.array([s.q_wxyz for s in states])[:, [1, 2, 3, 0]]
    return np.degrees((Rotation.from_quat(xyzw).inv() * rotations).magnitude())


@pytest.mark.parametrize('lead_hz, other_hz', [(200.0, 143.0), (100.0, 1000.0), (200.0, 200.0)])
def test_two_clocks_two_rates_every_lead_sample_once_with_the_other_at_its_stamp(
        lead_hz, other_hz):
    motion = Wobble()
    lead = motion.samples(stamps_ns(lead_hz, 0.004, 1.0, 31.0, 2e-4, seed=1))
    other = motion.samples(stamps_ns(other_hz, -0.006, 1.0037, 31.0, 2e-4, seed=2))
    pairer = pairing.StreamPairer()
    pairs = run(pairer, interleave([lead, other], seed=3))
    # The last lead samples wait for an other sample after them: at most max_wait_s of them.
    assert len(lead) - len(pairs) == pairer.waiting
    assert pairer.waiting <= lead_hz * pairer.settings.max_wait_s + 1
    assert [p.lead for p in pairs] == lead[:len(pairs)], 'lead samples lost, repeated or moved'
    # The lead's first sample precedes the other's first: unpaired, then every one paired.
    unpaired = [p for p in pairs if p.other is None]
    assert [p.reason for p in unpaired] == [Unpaired.BEFORE_OTHER] * len(unpaired)
    assert all(p.lead.t_ns < other[0].t_ns for p in unpaired)
    paired = [p for p in pairs if p.other is not None]
    assert len(paired) == len(pairs) - len(unpaired) > 0.9 * len(lead)
    assert pairer.stats.pairs == len(paired) and pairer.stats.unpaired[Unpaired.BEFORE_OTHER] \
        == len(unpaired)
    assert pairer.stats.held == 0  # the other was never max_wait_s late
    truth = motion.rotation(np.array([p.lead.t_ns for p in paired]) * 1e-9)
    errors = angles_deg([p.other for p in paired], truth)
    # Slerp between samples at least 143 Hz apart of rates up to ~2 rad/s: the chord's error.
    assert max(errors) < 0.05, max(errors)
    assert all(p.other.t_ns == p.lead.t_ns for p in paired)
    assert np.all(np.diff([p.lead.t_ns for p in pairs]) > 0)


def test_a_silent_stream_delays_nothing_and_the_output_starts_at_the_first_pair():
    motion = Spin()
    lead = motion.samples(stamps_ns(200.0, 0.0, 0.0, 10.0))
    other = motion.samples(stamps_ns(150.0, 0.002, 4.0, 10.0))
    settings = pairing.PairingSettings(max_wait_s=0.05)
    pairer = pairing.StreamPairer(settings)
    pairs = []
    waiting_max = 0
    for stream, sample in interleave([lead, other], seed=5):
        pairs.extend(pairer.take(stream, sample))
        waiting_max = max(waiting_max, pairer.waiting)
    # While the other is silent a lead sample waits max_wait_s, then comes out unpaired.
    assert waiting_max <= 200.0 * settings.max_wait_s + 13  # one batch of the interleave
    assert [p.lead for p in pairs] == lead[:len(pairs)]
    first_pair = next(k for k, p in enumerate(pairs) if p.other is not None)
    assert pairs[first_pair].lead.t_ns >= other[0].t_ns
    assert pairs[first_pair - 1].lead.t_ns < other[0].t_ns
    assert all(p.other is None and p.reason is Unpaired.BEFORE_OTHER
               for p in pairs[:first_pair])
    assert all(p.other is not None for p in pairs[first_pair:]), 'a lead sample was dropped'


def test_the_other_stream_stopping_is_held_by_its_rate_then_reported_stale():
    motion = Spin()
    lead = motion.samples(stamps_ns(200.0, 0.0, 0.0, 3.0))
    other = motion.samples(stamps_ns(100.0, 0.0, 0.0, 1.0))
    settings = pairing.PairingSettings(max_wait_s=0.02, max_hold_s=0.3)
    pairer = pairing.StreamPairer(settings)
    # The other's samples all arrive first: the lead never waits on them.
    pairs = run(pairer, [(OTHER, s) for s in other] + [(LEAD, s) for s in lead])
    last_other_ns = other[-1].t_ns
    held = [p for p in pairs if p.other is not None and p.held_s > 0.0]
    stale = [p for p in pairs if p.other is None]
    assert held and stale
    assert all(0.0 < p.held_s <= settings.max_hold_s + 1e-12 for p in held)
    assert all(p.lead.t_ns > last_other_ns for p in held)
    assert min(p.lead.t_ns for p in stale) > last_other_ns + settings.max_hold_s * 1e9
    assert {p.reason for p in stale} == {Unpaired.OTHER_STALE}
    # A steady rate carried forward is exact: the hold is the motion, not the last value.
    errors = angles_deg([p.other for p in held],
                        motion.rotation(np.array([p.lead.t_ns for p in held]) * 1e-9))
    assert max(errors) < 1e-6 and max(p.held_s for p in held) > 0.25
    assert pairer.stats.max_held_s == pytest.approx(max(p.held_s for p in held))
    assert pairer.stats.held == len(held)


def test_a_gap_in_the_other_stream_is_not_interpolated_across():
    motion = Spin()
    lead = motion.samples(stamps_ns(100.0, 0.0, 0.0, 4.0))
    other = [x for x in motion.samples(stamps_ns(100.0, 0.0, 0.0, 4.0, seed=1))
             if not 1.0 <= x.t_ns * 1e-9 < 2.0]
    settings = pairing.PairingSettings(max_hold_s=0.1, max_interpolation_gap_s=0.1, history_s=5.0)
    # The other's samples after the gap have arrived: the lead knows it is a gap.
    pairs = run(pairing.StreamPairer(settings), [(OTHER, x) for x in other]
                + [(LEAD, x) for x in lead])
    in_gap = [p for p in pairs if 1.0 <= p.lead.t_ns * 1e-9 < 2.0]
    assert {p.reason for p in in_gap if p.other is None} == {Unpaired.OTHER_GAP}
    assert all(p.held_s > 0.0 for p in in_gap if p.other is not None)
    assert sum(p.other is None for p in in_gap) >= 85  # 1 s at 100 Hz less 0.1 s held


def test_bad_and_out_of_order_samples_are_refused_and_counted():
    motion = Spin()
    good = motion.samples(stamps_ns(100.0, 0.0, 0.0, 1.0))
    pairer = pairing.StreamPairer()
    nan = StreamSample(good[5].t_ns + 1, (math.nan, 0.0, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3)
    zero_q = StreamSample(good[5].t_ns + 2, (0.0, 0.0, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3)
    inf_rate = StreamSample(good[5].t_ns + 3, (1.0, 0.0, 0.0, 0.0), (math.inf, 0.0, 0.0),
                            (0.0,) * 3)
    for sample in good[:6] + [nan, zero_q, inf_rate, good[3], good[5]] + good[6:]:
        for stream in (LEAD, OTHER):
            pairer.take(stream, sample)
    for stream in (LEAD, OTHER):
        assert pairer.stats.refused[stream] == {Refused.NOT_FINITE: 2, Refused.NOT_UNIT: 1,
                                                Refused.OUT_OF_ORDER: 2}
        assert pairer.stats.taken[stream] == len(good) + 5
    assert pairer.stats.pairs + pairer.waiting == len(good)


def test_settings_are_refused_with_their_reason():
    for changes, word in (({'max_wait_s': -0.1}, 'max_wait_s'),
                          ({'max_hold_s': math.nan}, 'max_hold_s'),
                          ({'max_interpolation_gap_s': 0.0}, 'max_interpolation_gap_s'),
                          ({'history_s': 0.05, 'max_wait_s': 0.1}, 'history_s')):
        with pytest.raises(ValueError, match=word):
            pairing.PairingSettings(**changes)


def test_finish_hands_out_the_lead_samples_still_waiting_when_the_streams_end():
    motion = Spin()
    lead = motion.samples(stamps_ns(200.0, 0.0, 0.0, 1.0))
    other = motion.samples(stamps_ns(100.0, 0.0, 0.0, 0.95))
    pairer = pairing.StreamPairer(pairing.PairingSettings(max_wait_s=0.1, max_hold_s=0.3))
    pairs = run(pairer, interleave([lead, other], seed=3))
    assert pairer.waiting > 0
    pairs += pairer.finish()
    assert pairer.waiting == 0
    assert [p.lead.t_ns for p in pairs] == [s.t_ns for s in lead]
    tail = [p for p in pairs if p.lead.t_ns > other[-1].t_ns]
    assert tail and all(p.held_s > 0.0 for p in tail)
    errors = angles_deg([p.other for p in tail],
                        motion.rotation(np.array([p.lead.t_ns for p in tail]) * 1e-9))
    assert max(errors) < 1e-6


def test_the_offline_joint_tool_pairs_the_distal_stream_at_each_proximal_stamp():
    from imu_dcm_fusion.offline import joint_angles
    motion = Wobble()
    t_prox_s = stamps_ns(100.0, 2e-4, 0.0, 4.0) * 1e-9
    distal = motion.samples(stamps_ns(143.0, -3e-4, 0.5, 3.5, jitter_s=1e-4, seed=2))
    q_d, gyro_d, accel_d = joint_angles.pair_by_stamp(
        t_prox_s, np.array([s.t_ns for s in distal]) * 1e-9,
        np.array([s.q_wxyz for s in distal]), np.array([s.gyro_rad_s for s in distal]),
        np.array([s.accel_m_s2 for s in distal]))
    before = t_prox_s < distal[0].t_ns * 1e-9
    assert before.any() and np.all(np.isnan(q_d[before]))
    inside = ~before & (t_prox_s <= distal[-1].t_ns * 1e-9)
    xyzw = q_d[inside][:, [1, 2, 3, 0]]
    truth = motion.rotation(t_prox_s[inside])
    assert np.degrees((Rotation.from_quat(xyzw).inv() * truth).magnitude()).max() < 0.05
    np.testing.assert_allclose(gyro_d[inside], motion.rates(t_prox_s[inside]), atol=0.02)
    # After the distal stream ends it is held for max_hold_s, then unpaired.
    after = t_prox_s > distal[-1].t_ns * 1e-9
    held = after & (t_prox_s <= distal[-1].t_ns * 1e-9 + pairing.PairingSettings().max_hold_s)
    assert np.all(np.isfinite(q_d[held])) and np.all(np.isnan(q_d[after & ~held]))
