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

"""The joint node's pipeline in-process: CDR bytes of two streams in, the joint out, no DDS.

The oracle is a simulated hinge: two orientation streams at their own
rates and phases, the distal one's heading drifting as a 6-axis filter's
does, each serialised by rclpy as a publisher would.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imu_dcm_fusion.core import joint, motions, pairing, quaternion, simulator
from imu_dcm_fusion.ros import joint_pipeline
from imu_dcm_fusion.ros.joint_pipeline import DISTAL, PROXIMAL
import node_harness as harness

rclpy = pytest.importorskip('rclpy')

T0_S = 1000.0


def hinge_motion():
    return motions.HingeMotion(
        q_mount_prox_wxyz=tuple(quaternion.from_euler(0.2, -0.1, 0.5)),
        q_mount_dist_wxyz=tuple(quaternion.from_euler(-0.3, 0.25, -1.0)))


def stream(motion, rate_hz, start_s, stop_s, heading_drift_rad_s):
    """Return times and the orientation, rate and specific force a 6-axis filter would give."""
    t = np.arange(start_s, stop_s, 1.0 / rate_hz)
    q, gyro, accel = simulator.ideal_imu(motion, t - T0_S, 1.0 / rate_hz)
    q = quaternion.multiply(quaternion.axis_quaternion(2, heading_drift_rad_s * (t - T0_S)), q)
    return t, q, gyro, accel


def messages(t, q, gyro, accel, frame_id):
    from rclpy.serialization import serialize_message
    out = []
    for t_s, q_wxyz, w, a in zip(t, q, gyro, accel):
        msg = harness.imu_message(round(t_s * 1e9), w, a, frame_id)
        msg.orientation_covariance[0] = 0.0025
        o = msg.orientation
        o.w, o.x, o.y, o.z = (float(v) for v in q_wxyz)
        out.append(serialize_message(msg))
    return out


class Recorder:
    def __init__(self):
        self.states, self.orientations = [], []

    def outputs(self):
        return joint_pipeline.JointOutputs(
            lambda *args: self.states.append(args), lambda *args: self.orientations.append(args))


def pipeline(recorder, now_s, given_axes_of=None, **kwargs):
    """Return a pipeline whose estimator finds the axis, or is given ``given_axes_of``'s."""
    settings = joint.JointSettings() if given_axes_of is None else joint.JointSettings(
        axis_prox=tuple(given_axes_of.axis_prox_sensor),
        axis_dist=tuple(given_axes_of.axis_dist_sensor))
    return joint_pipeline.JointPipeline(
        joint.JointEstimator(settings), pairing.StreamPairer(), recorder.outputs(),
        harness.ListLog(), lambda: round(now_s * 1e9), **kwargs)


def feed(flow, proximal, distal, flush_every=17):
    """Feed two ``(t, bytes)`` streams in stamp order, flushing now and then as the timer does."""
    merged = sorted([(t, PROXIMAL, m) for t, m in proximal] + [(t, DISTAL, m) for t, m in distal],
                    key=lambda item: item[0])
    for k, (_, index, data) in enumerate(merged):
        flow.take_cdr(index, data)
        if k % flush_every == 0:
            flow.flush()
    flow.flush()


def stamp_s(sec, nanosec):
    return sec + nanosec * 1e-9


def test_two_streams_make_the_joint_of_the_truth_with_increasing_stamps():
    hinge = hinge_motion()
    prox = stream(hinge.proximal_sensor(), 200.0, T0_S, T0_S + 40.0, math.radians(0.3))
    dist = stream(hinge.distal_sensor(), 143.0, T0_S + 0.0031, T0_S + 40.0, math.radians(-0.5))
    recorder = Recorder()
    flow = pipeline(recorder, T0_S + 40.0, batch_pairs=True)
    feed(flow, zip(prox[0], messages(*prox, 'prox_link')),
         zip(dist[0], messages(*dist, 'dist_link')))

    t = np.array([stamp_s(*s[:2]) for s in recorder.states])
    assert np.all(np.diff(t) > 0.0)
    t_q = np.array([stamp_s(*o[:2]) for o in recorder.orientations])
    assert np.all(np.diff(t_q) > 0.0)
    # Every proximal sample but the one before the distal's first is paired; from the moment
    # the axis estimate gives the relative heading (3 s of motion) each pair comes out, on
    # both topics with the same stamps; the pairs before it are counted.
    level, message, values = flow.report(40.0)
    before_heading = values['not published: relative heading not known yet']
    assert before_heading > 0
    assert len(recorder.orientations) + before_heading == len(prox[0]) - 1
    assert [s[:2] for s in recorder.states] == [o[:2] for o in recorder.orientations]
    assert {o[2] for o in recorder.orientations} == {'prox_link'}
    assert {tuple(s[2]) for s in recorder.states} == {('joint',)}

    # The relative orientation against the truth, heading drift and all.
    late = t_q > T0_S + 20.0
    truth = [Rotation.from_quat(m.orientation(t_q[late] - T0_S)[:, [1, 2, 3, 0]])
             for m in (hinge.proximal_sensor(), hinge.distal_sensor())]
    estimate = Rotation.from_quat(np.array([o[3] for o in recorder.orientations])[late][
        :, [1, 2, 3, 0]])
    error_deg = np.degrees(((truth[0].inv() * truth[1]).inv() * estimate).magnitude())
    assert np.sqrt(np.mean(error_deg ** 2)) < 2.0, np.sqrt(np.mean(error_deg ** 2))

    # The hinge angle and its rate: either sign (an estimated axis has both directions),
    # any zero (the reference); the rate has no zero to choose.
    angle = np.array([s[3][0] for s in recorder.states])
    rate = np.array([s[4][0] for s in recorder.states])
    late = t > T0_S + 20.0
    true_angle = hinge.angle_rad(t[late] - T0_S)
    true_rate = np.gradient(hinge.angle_rad(t - T0_S), t)[late]
    sign = np.sign(np.corrcoef(rate[late], true_rate)[0, 1])
    residual = np.angle(np.exp(1j * (sign * angle[late] - true_angle)))
    residual -= np.mean(residual)
    assert np.degrees(np.sqrt(np.mean(residual ** 2))) < 1.0
    assert np.degrees(np.sqrt(np.mean((sign * rate[late] - true_rate) ** 2))) < 2.0

    assert values['axis state'] == 'estimated' and values['heading state'] == 'tracking'
    assert values['pairs interpolated'] == len(prox[0]) - 1
    assert values['unpaired: distal not started'] == 1
    assert float(values['proximal input rate (Hz)']) == pytest.approx(200.0, rel=0.01)
    assert float(values['distal input rate (Hz)']) == pytest.approx(143.0, rel=0.01)


def test_bad_inputs_are_counted_by_stream_and_reason_never_raised():
    from rclpy.serialization import serialize_message
    hinge = hinge_motion()
    prox = stream(hinge.proximal_sensor(), 100.0, T0_S, T0_S + 2.0, 0.0)
    dist = stream(hinge.distal_sensor(), 100.0, T0_S + 0.004, T0_S + 2.0, 0.0)
    good_p, good_d = messages(*prox, 'p'), messages(*dist, 'd')
    raw = harness.imu_message(round((T0_S + 0.5) * 1e9), (0.0, 0.0, 0.0), (0.0, 0.0, 9.8))
    nan = harness.imu_message(round((T0_S + 0.501) * 1e9), (math.nan, 0.0, 0.0), (0.0,) * 3)
    nan.orientation_covariance[0] = 0.0
    unnormal = harness.imu_message(round((T0_S + 0.502) * 1e9), (0.0,) * 3, (0.0,) * 3)
    unnormal.orientation_covariance[0] = 0.0
    unnormal.orientation.w = 0.5
    future = harness.imu_message(round((T0_S + 100.0) * 1e9), (0.0,) * 3, (0.0,) * 3)
    future.orientation_covariance[0] = 0.0
    future.orientation.w = 1.0
    bad = [b'\x00\x01\x00\x00garbage', b'', serialize_message(raw), serialize_message(nan),
           serialize_message(unnormal), serialize_message(future), good_p[10]]
    recorder = Recorder()
    flow = pipeline(recorder, T0_S + 2.0, given_axes_of=hinge)
    feed(flow, zip(prox[0][:50], good_p[:50]), zip(dist[0][:50], good_d[:50]))
    for index in (PROXIMAL, DISTAL):
        for data in bad:
            flow.take_cdr(index, data)
    feed(flow, zip(prox[0][50:], good_p[50:]), zip(dist[0][50:], good_d[50:]))
    level, message, values = flow.report(2.0)
    for name in joint_pipeline.STREAMS:
        for reason, n in (('malformed message', 2), ('no orientation', 1),
                          ('non-finite value', 1), ('orientation not a unit quaternion', 1),
                          ('stamp in the future', 1), ("stamp not after the stream's newest", 1)):
            assert values[f'{name} rejected: {reason}'] == n, (name, reason, values)
    assert level == 1 and 'proximal inputs rejected' in message and 'distal inputs' in message
    t = [stamp_s(*o[:2]) for o in recorder.orientations]
    assert np.all(np.diff(t) > 0.0) and len(t) == len(prox[0]) - 1


def test_a_silent_distal_stream_is_reported_and_holds_nothing_back():
    hinge = hinge_motion()
    prox = stream(hinge.proximal_sensor(), 200.0, T0_S, T0_S + 3.0, 0.0)
    dist = stream(hinge.distal_sensor(), 100.0, T0_S + 2.0, T0_S + 3.0, 0.0)
    recorder = Recorder()
    flow = pipeline(recorder, T0_S + 3.0, given_axes_of=hinge)
    proximal = list(zip(prox[0], messages(*prox, 'p')))
    feed(flow, proximal[:400], [])
    level, message, values = flow.report(2.0)
    assert 'no distal input' in message and values['distal inputs'] == 0
    assert not recorder.orientations
    # Waiting proximal samples are at most max_wait_s of them; the rest came out unpaired.
    assert values['proximal samples waiting'] <= 200 * pairing.PairingSettings().max_wait_s + 1
    assert values['unpaired: distal not started'] == 400 - values['proximal samples waiting']
    feed(flow, proximal[400:], zip(dist[0], messages(*dist, 'd')))
    first = stamp_s(*recorder.orientations[0][:2])
    assert first == pytest.approx(dist[0][0], abs=0.0051)
    assert len(recorder.orientations) == sum(t >= first for t in prox[0])


def test_a_time_jump_back_resets_and_the_stamps_published_stay_increasing():
    hinge = hinge_motion()
    recorder = Recorder()
    flow = pipeline(recorder, T0_S + 10.0)
    for start in (T0_S + 5.0, T0_S):  # a bag played again from its start
        prox = stream(hinge.proximal_sensor(), 100.0, start, start + 5.0, 0.0)
        dist = stream(hinge.distal_sensor(), 100.0, start + 0.003, start + 5.0, 0.0)
        feed(flow, zip(prox[0], messages(*prox, 'p')), zip(dist[0], messages(*dist, 'd')))
    t = [stamp_s(*o[:2]) for o in recorder.orientations]
    assert np.all(np.diff(t) > 0.0) and t[-1] < T0_S + 10.0
    level, message, values = flow.report(10.0)
    assert values['time resets'] == 1 and 'time jumped back' in message
    assert values['not published: stamp not after the last published'] > 400
