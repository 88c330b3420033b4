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

"""Two sample streams paired by stamp: each lead sample with the other stream's state then.

Two IMUs are two chips on two clocks: their samples come at rates of
their own, with stamps that never coincide, and reach a consumer in no
fixed interleaving (one stream's batch, then the other's).  A joint needs
both segments at one instant, so :class:`StreamPairer` gives every sample
of the *lead* stream (the proximal segment in the joint node) the *other*
stream's state at the lead's stamp:

* interpolated between the other's two samples around the stamp (slerp
  of the orientation, linear in rates and specific force), once the other
  stream has a sample at or after it;
* or, when the other stream has not reached the stamp ``max_wait_s``
  (in lead stamps) after it, its newest sample *held*: carried forward to
  the stamp by its own rate, if it is at most ``max_hold_s`` old.  So a
  late or silent stream delays a lead sample by ``max_wait_s`` at most and
  never stops the output while it is fresh enough.

A lead sample that cannot be paired (the other stream not started yet,
stale or silent, or in a gap) is returned unpaired with the reason, never
kept: the queue of waiting lead samples spans ``max_wait_s`` at most, and
the other stream's history ``history_s``.  Every lead sample taken comes
out exactly once, in order, paired or not; :class:`PairingStats` counts
what became of each.  No ROS, no clock: stamps only, so tests drive it
with plain numbers.
"""

import collections
import dataclasses
import enum
import math

from imu_dcm_fusion.core.quaternion_scalar import (
    from_rotation_vector, multiply, to_rotation_vector)

LEAD, OTHER = 0, 1


class Unpaired(enum.Enum):
    """Why a lead sample got no state of the other stream."""

    BEFORE_OTHER = 'the other stream not started'
    OTHER_STALE = 'other stream silent or stale'
    OTHER_GAP = 'in a gap of the other stream'


class Refused(enum.Enum):
    """Why a sample was not taken at all."""

    NOT_FINITE = 'non-finite value'
    NOT_UNIT = 'orientation not a unit quaternion'
    OUT_OF_ORDER = 'stamp not after the stream\'s newest'


@dataclasses.dataclass(frozen=True)
class StreamSample:
    """One sample of one stream.

    Attributes
    ----------
    t_ns : int
        Stamp, integer nanoseconds (exact comparisons; the lead's stamp is
        the pair's).
    q_wxyz : tuple of float
        Sensor->world orientation.
    gyro_rad_s : tuple of float
        Angular velocity, sensor frame.
    accel_m_s2 : tuple of float
        Specific force, sensor frame.

    """

    t_ns: int
    q_wxyz: tuple
    gyro_rad_s: tuple
    accel_m_s2: tuple


@dataclasses.dataclass(frozen=True)
class Pair:
    """What became of one lead sample.

    Attributes
    ----------
    lead : StreamSample
    other : StreamSample or None
        The other stream's state at ``lead.t_ns`` (its ``t_ns`` is the
        lead's), or None when unpaired.
    held_s : float
        0 when interpolated, else how far the held sample was carried.
    reason : Unpaired or None
        Why ``other`` is None.

    """

    lead: StreamSample
    other: StreamSample = None
    held_s: float = 0.0
    reason: Unpaired = None


@dataclasses.dataclass(frozen=True)
class PairingSettings:
    """How long a lead sample waits, how old a held state may be.

    Attributes
    ----------
    max_wait_s : float
        A lead sample waits at most this long, in lead stamps, for the
        other stream to reach it; then the other's newest is held.  The
        output's latency when the other stream is late; 0: hold at once.
    max_hold_s : float
        A held state at most this old (lead stamp minus the held sample's),
        s; older, the lead sample is unpaired.
    max_interpolation_gap_s : float
        Two samples of the other stream further apart than this are a gap:
        no interpolation across it (the earlier one is held if young
        enough).
    history_s : float
        Span of the other stream kept ahead of the lead (a lead clock far
        behind, or a silent lead), s.

    Raises
    ------
    ValueError
        Naming the bad field.

    """

    max_wait_s: float = 0.1
    max_hold_s: float = 0.2
    max_interpolation_gap_s: float = 0.2
    history_s: float = 2.0

    def __post_init__(self):
        """Validate every field."""
        for name in ('max_wait_s', 'max_hold_s', 'max_interpolation_gap_s', 'history_s'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
        if self.max_interpolation_gap_s <= 0.0:
            raise ValueError('max_interpolation_gap_s must be > 0: two samples are always '
                             f'some time apart, got {self.max_interpolation_gap_s!r}')
        if self.history_s < self.max_wait_s:
            raise ValueError(f'history_s ({self.history_s}) must be at least max_wait_s '
                             f'({self.max_wait_s}): the other stream\'s samples a waiting '
                             'lead sample needs would be forgotten')


@dataclasses.dataclass
class PairingStats:
    """Counts of what became of the samples taken, since construction.

    Attributes
    ----------
    taken : list of int
        Samples taken per stream (``[lead, other]``), refused ones included.
    interpolated, held : int
        Lead samples paired each way.
    unpaired : collections.Counter
        Lead samples without a pair, by :class:`Unpaired`.
    refused : list of collections.Counter
        Per stream, samples refused by :class:`Refused`.
    max_held_s : float
        Longest hold so far.

    """

    taken: list = dataclasses.field(default_factory=lambda: [0, 0])
    interpolated: int = 0
    held: int = 0
    unpaired: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    refused: list = dataclasses.field(
        default_factory=lambda: [collections.Counter(), collections.Counter()])
    max_held_s: float = 0.0

    @property
    def pairs(self):
        """Lead samples paired, either way."""
        return self.interpolated + self.held


def check_sample(sample, unit_tolerance=1e-3):
    """Return the :class:`Refused` reason of a sample that cannot be used, or None.

    A quaternion whose norm is off by more than ``unit_tolerance`` is not
    an orientation (a publisher that leaves it zero, as REP 145 raw data
    does); a slightly denormalised one is normalised by the consumer.
    """
    values = (*sample.q_wxyz, *sample.gyro_rad_s, *sample.accel_m_s2)
    if not all(map(math.isfinite, values)):
        return Refused.NOT_FINITE
    norm = math.sqrt(sum(v * v for v in sample.q_wxyz))
    if abs(norm - 1.0) > unit_tolerance:
        return Refused.NOT_UNIT
    return None


def interpolate(before, after, t_ns):
    """Return the state at ``t_ns`` between two samples (``before.t_ns <= t_ns <= after.t_ns``).

    The orientation by slerp (``q0 ⊗ exp(f log(q0* ⊗ q1))``, the shorter
    way), rates and specific force linearly.
    """
    span = after.t_ns - before.t_ns
    if span == 0:
        return dataclasses.replace(before, t_ns=t_ns)
    f = (t_ns - before.t_ns) / span
    q0 = before.q_wxyz
    rx, ry, rz = to_rotation_vector(multiply((q0[0], -q0[1], -q0[2], -q0[3]), after.q_wxyz))
    return StreamSample(
        t_ns, multiply(q0, from_rotation_vector(f * rx, f * ry, f * rz)),
        tuple(a + f * (b - a) for a, b in zip(before.gyro_rad_s, after.gyro_rad_s)),
        tuple(a + f * (b - a) for a, b in zip(before.accel_m_s2, after.accel_m_s2)))


def hold(sample, t_ns):
    """Return ``sample`` carried forward to ``t_ns`` by its own rate (``q ⊗ exp(ω dt)``)."""
    dt_s = (t_ns - sample.t_ns) * 1e-9
    wx, wy, wz = sample.gyro_rad_s
    turn = from_rotation_vector(wx * dt_s, wy * dt_s, wz * dt_s)
    return StreamSample(t_ns, multiply(sample.q_wxyz, turn),
                        sample.gyro_rad_s, sample.accel_m_s2)


class StreamPairer:
    """Pair each lead sample with the other stream's state at its stamp (see the module).

    Parameters
    ----------
    settings : PairingSettings

    Attributes
    ----------
    stats : PairingStats
    newest_ns : list
        Per stream, the newest stamp taken (None before the first).
    last_refused : Refused or None
        Why the sample of the latest :meth:`take` was refused, or None.

    """

    def __init__(self, settings=PairingSettings()):
        self.settings = settings
        self.stats = PairingStats()
        self.last_refused = None
        self.reset()

    def reset(self):
        """Forget both streams and the lead samples waiting (a time reset); keep the counts."""
        self.newest_ns = [None, None]
        self._waiting = collections.deque()
        self._history = collections.deque()

    @property
    def waiting(self):
        """Lead samples waiting for the other stream."""
        return len(self._waiting)

    def take(self, stream, sample):
        """Take a sample of ``stream`` (:data:`LEAD` or :data:`OTHER`); return the pairs now due.

        Parameters
        ----------
        stream : int
        sample : StreamSample

        Returns
        -------
        list of Pair
            Lead samples, oldest first, that are now paired or known to
            stay unpaired; empty if the sample was refused (counted in
            ``stats.refused[stream]``) or if the lead waits.

        """
        stats = self.stats
        stats.taken[stream] += 1
        refused = check_sample(sample)
        newest = self.newest_ns[stream]
        if refused is None and newest is not None and sample.t_ns <= newest:
            refused = Refused.OUT_OF_ORDER
        self.last_refused = refused
        if refused is not None:
            stats.refused[stream][refused] += 1
            return []
        self.newest_ns[stream] = sample.t_ns
        if stream == LEAD:
            self._waiting.append(sample)
        else:
            self._history.append(sample)
            horizon_ns = sample.t_ns - round(self.settings.history_s * 1e9)
            while len(self._history) > 1 and self._history[0].t_ns < horizon_ns:
                self._history.popleft()
        return self._resolve()

    def finish(self):
        """Resolve every lead sample still waiting: the streams have ended (a recording's end).

        Returns
        -------
        list of Pair
            The waiting lead samples, oldest first, paired with what the
            other stream has (held if it never reached them) or unpaired.

        """
        return self._resolve(ended=True)

    def _bracket(self, t_ns):
        """Return the other's samples ``(at or before, at or after)`` ``t_ns``; None if absent.

        Samples before the one at or before ``t_ns`` are dropped: lead
        stamps only increase, so no later lead sample needs them.
        """
        history = self._history
        while len(history) > 1 and history[1].t_ns <= t_ns:
            history.popleft()
        if not history:
            return None, None
        first = history[0]
        if first.t_ns > t_ns:
            return None, first
        if first.t_ns == t_ns:
            return first, first
        return first, history[1] if len(history) > 1 else None

    def _resolve(self, ended=False):
        settings = self.settings
        wait_ns = round(settings.max_wait_s * 1e9)
        hold_ns = round(settings.max_hold_s * 1e9)
        gap_ns = round(settings.max_interpolation_gap_s * 1e9)
        stats = self.stats
        done = []
        while self._waiting:
            lead = self._waiting[0]
            t_ns = lead.t_ns
            before, after = self._bracket(t_ns)
            if after is None and not ended and self.newest_ns[LEAD] - t_ns < wait_ns:
                break  # the other stream may still reach this stamp
            self._waiting.popleft()
            if after is not None and before is not None and after.t_ns - before.t_ns <= gap_ns:
                stats.interpolated += 1
                done.append(Pair(lead, interpolate(before, after, t_ns)))
            elif before is not None and t_ns - before.t_ns <= hold_ns:
                held_s = (t_ns - before.t_ns) * 1e-9
                stats.held += 1
                stats.max_held_s = max(stats.max_held_s, held_s)
                done.append(Pair(lead, hold(before, t_ns), held_s=held_s))
            else:
                reason = (Unpaired.BEFORE_OTHER if before is None
                          else Unpaired.OTHER_GAP if after is not None else Unpaired.OTHER_STALE)
                stats.unpaired[reason] += 1
                done.append(Pair(lead, reason=reason))
        return done
