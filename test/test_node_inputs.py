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

"""Publishers nobody tuned the node for, answered with the default parameters.

Each case streams 400 level, still samples in real time the way such a
publisher does (another driver's frame_id, none at all, a clock 30 s ahead
or behind, stamps left at zero) to the installed node started with
``source:=topic`` and nothing else, and checks that at least 90 % come back
on ``imu/data``, level, and that ``/diagnostics`` names what it saw.
"""

import math
import re
import time

import pytest

from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.ros import stamps
import node_harness as harness

rclpy = pytest.importorskip('rclpy')

GRAVITY = STANDARD_GRAVITY_M_S2
COUNT = 400
PERIOD_S = 0.005


def inclination_deg(msg):
    o = msg.orientation
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (o.x * o.x + o.y * o.y)))))


def level_sample(offset_s=0.0, frame_id='imu_link', zero_stamp=False):
    t_ns = 0 if zero_stamp else time.time_ns() + round(offset_s * 1e9)
    return harness.imu_message(t_ns, (0.0, 0.0, 0.0), (0.0, 0.0, GRAVITY), frame_id=frame_id)


def stream(peer, make, count=COUNT, wild=None):
    """Publish ``count`` samples from ``make()`` in real time; return the outputs they caused.

    The node's reader may match this writer after the first samples (discovery), so samples
    are sent until one comes back before the ``count`` are; ``wild`` maps a sample index to
    a message sent in its place.
    """
    harness.wait_for(lambda: peer.imu or peer.raw.publish(make()) or time.sleep(0.02), 20.0,
                     'a first answer on imu/data')
    time.sleep(0.3)  # the priming answers still in flight
    base = len(peer.imu)
    for k in range(count):
        peer.raw.publish(wild[k] if wild and k in wild else make())
        time.sleep(PERIOD_S)
    seen = [len(peer.imu), time.monotonic()]

    def settled():
        if len(peer.imu) - base >= count:
            return True
        if len(peer.imu) != seen[0]:
            seen[:] = [len(peer.imu), time.monotonic()]
        return time.monotonic() - seen[1] > 2.0
    harness.wait_for(settled, 30.0, 'the outputs to settle')
    return peer.imu[base:]


def check_level_outputs(out, count=COUNT):
    assert len(out) >= 0.9 * count, f'{len(out)} of {count} published'
    assert max(inclination_deg(m) for m in out) < 0.5


@pytest.mark.parametrize('frame_id', ['imu', ''])
def test_any_frame_id_is_taken_and_published_with_the_input(start_node, peer, frame_id):
    node = start_node('source:=topic')
    peer.wait_connected()
    out = stream(peer, lambda: level_sample(frame_id=frame_id))
    check_level_outputs(out)
    assert {m.header.frame_id for m in out} == {frame_id}
    assert {m.header.frame_id for m in peer.rpy} == {frame_id}
    # A report from before the first input names none (''): wait for one that names it.
    status, values = peer.wait_diagnostics(lambda s, v: v.get('input frame_id'), 10.0,
                                           'diagnostics naming the input frame_id')
    assert values['input frame_id'] == repr(frame_id)
    assert 'rejected: wrong frame_id' not in values
    assert node.interrupt() == 0


def test_expected_frame_id_still_filters_and_frame_id_overrides(start_node, peer):
    node = start_node('source:=topic', 'expected_frame_id:=imu', 'frame_id:=sensor',
                      'diagnostics_period_s:=0.2')
    peer.wait_connected()
    out = stream(peer, lambda: level_sample(frame_id='imu'), count=100,
                 wild={k: level_sample(frame_id='other') for k in range(0, 100, 10)})
    assert 81 <= len(out) <= 90 and {m.header.frame_id for m in out} == {'sensor'}
    status, values = peer.wait_diagnostics(
        lambda s, v: int(v.get('rejected: wrong frame_id', 0)) >= 10, 10.0,
        'ten wrong frame_ids counted')
    assert values['rejected: wrong frame_id'] == '10'
    assert node.interrupt() == 0


@pytest.mark.parametrize('offset_s', [30.0, -30.0])
def test_a_publisher_clock_offset_is_learnt_with_one_warning(start_node, peer, offset_s):
    node = start_node('source:=topic')
    peer.wait_connected()
    # One wild stamp in the middle (a corrupted sec field): refused, not the reference.
    wild = {200: level_sample(offset_s + 1000.0)}
    out = stream(peer, lambda: level_sample(offset_s), wild=wild)
    check_level_outputs(out, COUNT - 1)
    stamps_s = [harness.stamp_ns(m) * 1e-9 for m in out]
    assert all(b > a for a, b in zip(stamps_s, stamps_s[1:]))
    assert abs(stamps_s[-1] - time.time() - offset_s) < 5.0  # the stamps as they came
    status, values = peer.wait_diagnostics(
        lambda s, v: 'rejected: stamp in the future' in v, 10.0,
        'diagnostics after the wild stamp')
    assert float(values['publisher clock offset (s)']) == pytest.approx(offset_s, abs=0.5)
    named = re.search(r'publisher clock ([0-9.]+) s (ahead of|behind)', status.message)
    assert named and float(named.group(1)) == pytest.approx(30.0, abs=0.5), status.message
    assert named.group(2) == ('ahead of' if offset_s > 0 else 'behind')
    assert status.level == b'\x01'
    assert values['time resets'] == '0'
    future = int(values['rejected: stamp in the future'])
    # Behind: the wild stamp alone; ahead: it and the run of stamps that taught the offset.
    assert future == 1 if offset_s < 0 else 2 <= future <= 1 + 2 * stamps.PUBLISHER_CLOCK_RUN
    warnings = [line for line in node.log().splitlines() if 'clock runs' in line]
    assert len(warnings) == 1 and 'WARN' in warnings[0], warnings
    named = re.search(r'clock runs ([0-9.]+) s (ahead of|behind)', warnings[0])
    assert named and float(named.group(1)) == pytest.approx(30.0, abs=0.5), warnings
    assert named.group(2) == ('ahead of' if offset_s > 0 else 'behind')
    assert node.interrupt() == 0


def test_zero_stamps_take_the_receive_time_with_one_warning(start_node, peer):
    node = start_node('source:=topic')
    peer.wait_connected()
    started_ns = time.time_ns()
    out = stream(peer, lambda: level_sample(zero_stamp=True))
    check_level_outputs(out)
    stamps_ns = [harness.stamp_ns(m) for m in out]
    assert all(b > a for a, b in zip(stamps_ns, stamps_ns[1:]))
    assert started_ns < stamps_ns[0] and stamps_ns[-1] < time.time_ns()
    status, values = peer.wait_diagnostics(
        lambda s, v: int(v.get('caveat: zero stamp: receive time used', 0)) >= len(out), 10.0,
        'the zero stamps counted')
    assert values.get('rejected total') == '0'
    warnings = [line for line in node.log().splitlines() if 'zero stamp' in line]
    assert len(warnings) == 1 and 'WARN' in warnings[0], warnings
    assert node.interrupt() == 0
