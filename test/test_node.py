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

"""The node as users run it: built with colcon, started from install/, real rclpy."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO_ROOT, require_data
import node_harness as harness
from imu_dcm_fusion.core.constants import STANDARD_GRAVITY_M_S2
from imu_dcm_fusion.offline import recording_csv

rclpy = pytest.importorskip('rclpy')

TRIAL = 'broad/01_undisturbed_slow_rotation_A.csv.gz'
TRIAL_SECONDS = 60.0
GRAVITY = STANDARD_GRAVITY_M_S2


def inclination_deg(q_wxyz):
    """Tilt of the body z axis from ENU up, deg."""
    w, x, y, z = q_wxyz
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


def test_recording_through_the_node_matches_the_offline_filter(start_node, peer):
    from imu_dcm_fusion.core import fusion, metrics, recording
    rec = recording_csv.read_csv(require_data(TRIAL))
    keep = rec.time_s < rec.time_s[0] + TRIAL_SECONDS
    t_ns = np.round((rec.time_s[keep] - rec.time_s[0]) * 1e9).astype(np.int64) + 10 ** 9
    gyro, accel = rec.gyro_rad_s[keep], rec.accel_m_s2[keep]
    sub = recording.Recording(rec.time_s[keep], gyro, accel, rec.truth_wxyz[keep],
                              rec.moving[keep])

    node = start_node('source:=topic')
    peer.wait_connected()
    peer.prime(0)
    assert peer.trigger(peer.reset).success
    out = harness.send_paced(peer, [harness.imu_message(t, g, a)
                                    for t, g, a in zip(t_ns, gyro, accel)])
    assert [harness.stamp_ns(m) for m in out] == t_ns.tolist(), 'outputs lost or reordered'
    q_node = np.array([[m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z]
                       for m in out])

    # Offline: the same samples, dt from the same stamps as the node computes it.
    offline = fusion.DcmFilter()
    t_s = [int(t) // 10 ** 9 + (int(t) % 10 ** 9) * 1e-9 for t in t_ns]
    dts = [0.0] + [b - a for a, b in zip(t_s, t_s[1:])]
    estimates = [offline.update(g, a, dt)
                 for g, a, dt in zip(gyro.tolist(), accel.tolist(), dts)]
    q_off = np.array([e.quaternion_wxyz for e in estimates])
    node_score = metrics.score(q_node, sub)['inclination_rmse_deg']
    offline_score = metrics.score(q_off, sub)['inclination_rmse_deg']
    assert abs(node_score - offline_score) < 0.01, (node_score, offline_score)
    assert node_score < 5.0
    # The same code on the same samples: equal to rounding (an angle metric's acos would
    # amplify the 1e-13 the kernel leaves in the norm).
    assert np.max(np.abs(q_node - q_off)) < 1e-12

    # Angular velocity with the offset removed, the specific force as measured.
    offset = offline.status.gyro_offset_rad_s
    last = out[-1]
    assert last.angular_velocity.x == pytest.approx(gyro[-1, 0] - offset[0], abs=1e-12)
    assert last.linear_acceleration.z == pytest.approx(accel[-1, 2], abs=1e-12)
    assert last.header.frame_id == 'imu_link'
    cov = np.reshape(last.orientation_covariance, (3, 3))
    assert cov[2, 2] == pytest.approx(math.pi ** 2 / 3) and 0 < cov[0, 0] < cov[2, 2]
    rpy = peer.rpy[-1].vector
    assert (rpy.x, rpy.y, rpy.z) == pytest.approx(estimates[-1].euler_rad, abs=1e-9)
    assert node.interrupt() == 0


def flat_then_tilted(t0_ns, tilt_rad, rate_hz=100, flat=10, tilted=300):
    """Return samples at rest flat, then with the accelerometer tilted about x, no rotation."""
    period_ns = 10 ** 9 // rate_hz
    up = (0.0, 0.0, GRAVITY)
    tilt = (0.0, GRAVITY * math.sin(tilt_rad), GRAVITY * math.cos(tilt_rad))
    return [harness.imu_message(t0_ns + k * period_ns, (0.0, 0.0, 0.0),
                                up if k < flat else tilt) for k in range(flat + tilted)]


def test_gains_are_set_live_and_bad_values_are_rejected(start_node, peer):
    from rclpy.parameter import Parameter
    # Only kp may act here: the offset estimator would take the accelerometer's
    # step without any rotation for an offset.
    node = start_node('source:=topic', 'calibration_time:=0.0', 'kp:=0.1', 'ki:=0.0',
                      'offset_in_motion:=false')
    peer.wait_connected()

    def roll_after_tilt(t0_ns):
        peer.prime(t0_ns - 10 ** 9)
        assert peer.trigger(peer.reset).success
        harness.send_paced(peer, flat_then_tilted(t0_ns, math.radians(30.0)))
        return abs(math.degrees(peer.rpy[-1].vector.x))

    slow = roll_after_tilt(10 ** 9)
    result = peer.call(peer.params.set_parameters(
        [Parameter('kp', value=5.0), Parameter('ki', value=0.5)]))
    assert all(r.successful for r in result.results), result
    values = peer.call(peer.params.get_parameters(['kp', 'ki'])).values
    assert [v.double_value for v in values] == [5.0, 0.5]
    fast = roll_after_tilt(100 * 10 ** 9)
    # 3 s after a 30 deg step of the accelerometer: Kp = 0.1/s has barely moved.
    assert slow < 8.0 and fast > max(10.0, 3.0 * slow), (slow, fast)

    for name, bad, reason in (('kp', -1.0, 'kp'), ('estimator', 'magic', 'estimator must be'),
                              ('ki', 'high', 'type')):
        result = peer.call(peer.params.set_parameters([Parameter(name, value=bad)]))
        assert not result.results[0].successful
        assert reason in result.results[0].reason, result.results[0].reason
    result = peer.call(peer.params.set_parameters([Parameter('source', value='sim')]))
    assert not result.results[0].successful and 'read-only' in result.results[0].reason
    values = peer.call(peer.params.get_parameters(['kp', 'estimator'])).values
    assert (values[0].double_value, values[1].string_value) == (5.0, 'pi')
    assert node.interrupt() == 0


def test_calibrate_reset_diagnostics_and_clean_exit(start_node, peer):
    import threading
    bias = (0.01, -0.02, 0.005)
    node = start_node('source:=topic', 'calibration_time:=0.5', 'diagnostics_period_s:=0.2')
    peer.wait_connected()
    moving = threading.Event()
    stop = threading.Event()

    def stream():
        # 200 Hz in real time; stamps from a ROS-like clock so that the gate sees no gaps.
        k = 0
        while not stop.is_set():
            wobble = 0.5 * math.sin(k * 0.3) if moving.is_set() else 0.0
            peer.raw.publish(harness.imu_message(
                10 ** 9 + k * 5_000_000, (bias[0] + wobble, bias[1], bias[2]),
                (0.0, 0.0, GRAVITY)))
            k += 1
            stop.wait(0.005)

    feeder = threading.Thread(target=stream, daemon=True)
    feeder.start()
    try:
        response = peer.trigger(peer.calibrate, timeout_s=10.0)
        assert response.success, response.message
        numbers = [float(v) for v in response.message.split('[')[1].split(']')[0].split(',')]
        assert numbers == pytest.approx(bias, abs=1e-6)

        moving.set()
        response = peer.trigger(peer.calibrate, timeout_s=10.0)
        assert not response.success and 'moved' in response.message, response.message
        moving.clear()

        response = peer.trigger(peer.reset)
        assert response.success and 'calibrating' in response.message

        def diagnosed():
            # A report of a period with samples (not a rate: the machine may be busy).
            for array in peer.diagnostics[-3:]:
                values = {kv.key: kv.value for kv in array.status[0].values}
                if values.get('calibration') == 'done' and float(values['input rate (Hz)']) > 0:
                    return values
            return None
        harness.wait_for(diagnosed, 10.0, 'diagnostics with a finished calibration')
        values = diagnosed()
        assert float(values['accel norm (m/s^2)']) == pytest.approx(GRAVITY, abs=1e-3)
        for key in ('gyro offset (rad/s)', 'PI integral (s)', 'output rate (Hz)', 'kp'):
            assert key in values
    finally:
        stop.set()
        feeder.join()
    assert node.interrupt() == 0, node.log()


def test_bad_stamps_and_inputs_are_counted_not_integrated(start_node, peer):
    node = start_node('source:=topic', 'calibration_time:=0.0', 'diagnostics_period_s:=0.2',
                      'expected_frame_id:=imu_link')
    peer.wait_connected()
    flat = (0.0, 0.0, GRAVITY)
    spin = (0.0, 0.0, 1.0)  # 1 rad/s about z: a wrong dt would show in yaw
    ms = 1_000_000
    stamps = [1000 * ms, 1010 * ms, 1010 * ms, 1005 * ms, 1020 * ms, 5000 * ms, 5010 * ms]
    messages = [harness.imu_message(t, spin, flat) for t in stamps]
    messages.append(harness.imu_message(5020 * ms, (math.nan, 0.0, 0.0), flat))
    messages.append(harness.imu_message(5030 * ms, spin, flat, frame_id='elsewhere'))
    messages.append(harness.imu_message(5040 * ms, spin, flat))
    messages.append(harness.imu_message(100 * ms, spin, flat))  # back in time: reset
    messages.append(harness.imu_message(110 * ms, spin, flat))
    primers = peer.prime(1 * ms)
    assert peer.trigger(peer.reset).success
    del peer.rpy[:]
    for msg in messages:
        peer.raw.publish(msg)
    # Integrated: 1000 (first), 1010, 1020, 5010 (after the gap at 5000), 5040 (across the
    # two bad samples), then 100 (back in time: reset, first again) and 110.
    harness.wait_for(lambda: len(peer.rpy) >= 7, 10.0, 'seven outputs')
    yaws = [v.vector.z for v in peer.rpy]
    assert len(yaws) == 7
    assert yaws == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.06, 0.0, 0.01], abs=1e-4)

    reasons = ('duplicate stamp', 'stamp out of order', 'gap in stamps', 'non-finite input',
               'wrong frame_id')

    def counted():
        # The primers' count is not exact (an answer can be lost before the
        # node's writer matched ours), so wait for the last message's effect.
        for array in peer.diagnostics[-2:]:
            values = {kv.key: kv.value for kv in array.status[0].values}
            if values.get('time resets') == '1' and int(values['inputs']) >= primers + len(
                    messages) and all(f'rejected: {r}' in values for r in reasons):
                return values
        return None
    harness.wait_for(counted, 10.0, 'diagnostics counting every input')
    values = counted()
    for reason in reasons:
        assert values[f'rejected: {reason}'] == '1', (reason, values)
    assert values['time resets'] == '1'
    assert int(values['accepted']) + int(values['rejected total']) == int(values['inputs'])
    assert node.interrupt() == 0


def test_sim_source_converges_without_any_other_node(start_node, peer):
    # How late the peer starts receiving depends on discovery, so nothing here
    # assumes which part of the motion the first message shows; the level
    # check at rest is the static motion's, below.
    node = start_node()  # the config file's default source: sim
    peer.wait_connected(raw=False)
    harness.wait_for(lambda: len(peer.imu) >= 600, 20.0, '3 s of output at 200 Hz')
    messages = list(peer.imu)
    # The rate from the stamps' steps, not from what arrived per second: a busy machine
    # may delay or (the peer's queue) drop messages, which says nothing of the node.
    steps_s = np.diff(np.array([harness.stamp_ns(m) for m in messages]) * 1e-9)
    assert np.all(steps_s > 0)
    assert np.median(steps_s) == pytest.approx(1.0 / 200.0, rel=0.01)
    # After 5 s at rest it swings +-90 deg about x: the estimate follows.
    harness.wait_for(lambda: any(abs(v.vector.x) > math.radians(45) for v in peer.rpy[-50:]),
                     20.0, 'roll to follow the swing')
    assert 'device lost' not in node.log(), node.log()
    assert node.interrupt() == 0


def parse_vector(text):
    """Return the numbers of a /diagnostics vector such as ``[0.1, -0.2, 0.3]``."""
    return [float(v) for v in text.strip().strip('[]').split(',')]


def test_sim_gyro_offset_is_calibrated_and_the_tilt_stays_level(start_node, peer):
    import yaml
    config = yaml.safe_load((REPO_ROOT / 'config' / 'imu_dcm_fusion.yaml').read_text())
    offset_rad_s = np.radians(config['/**']['ros__parameters']['sim']['gyro_offset_deg_s'])
    assert np.all(np.abs(offset_rad_s) > math.radians(1.0))  # something to calibrate
    node = start_node('sim.motion:=static', 'diagnostics_period_s:=0.2')
    peer.wait_connected(raw=False)

    def calibrated():
        for array in peer.diagnostics:
            values = {kv.key: kv.value for kv in array.status[0].values}
            if values['calibration'] == 'done':
                return array
        return None
    harness.wait_for(calibrated, 20.0, 'a finished calibration on /diagnostics')
    done_ns = harness.stamp_ns(calibrated())

    def after_calibration():
        return [m for m in peer.imu if harness.stamp_ns(m) > done_ns]
    harness.wait_for(lambda: len(after_calibration()) >= 400, 20.0,
                     '2 s of output after the calibration')
    values = peer.diagnostic_values()
    # The 1 s window's mean: gyro noise 0.005 deg/s/sqrt(Hz) over 42 Hz is
    # 0.03 deg/s per sample, 0.002 deg/s averaged over 200 samples.
    assert parse_vector(values['gyro offset (rad/s)']) == pytest.approx(
        offset_rad_s.tolist(), abs=math.radians(0.02))
    tilt_deg = [inclination_deg((m.orientation.w, m.orientation.x, m.orientation.y,
                                 m.orientation.z)) for m in after_calibration()]
    assert max(tilt_deg) < 1.0
    # With the offset removed the published rate at rest is the noise alone.
    rates = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                      for m in after_calibration()])
    assert np.all(np.abs(rates.mean(axis=0)) < math.radians(0.02))
    assert node.interrupt() == 0


def test_missing_device_exits_with_one_clear_error(start_node):
    from imu_dcm_fusion.ros.node import EXIT_NO_DEVICE
    node = start_node('source:=mpu6050', 'mpu6050.bus:=97')
    assert node.wait(timeout_s=20.0) == EXIT_NO_DEVICE
    log = node.log()
    errors = [line for line in log.splitlines() if 'ERROR' in line]
    assert len(errors) == 1 and 'no MPU-6050 on I2C bus 97' in errors[0], log


def test_bad_parameter_at_start_exits_with_one_clear_error(start_node):
    from imu_dcm_fusion.ros.node import EXIT_BAD_PARAMETERS
    node = start_node('source:=topic', 'kp:=-2.0')
    assert node.wait(timeout_s=20.0) == EXIT_BAD_PARAMETERS
    assert 'bad parameter kp (from -p kp:=-2.0)' in node.log(), node.log()


def test_each_parameters_text_in_the_config_and_readme_is_its_spec():
    """The comment above each key of the config file and the README table come from the specs."""
    from imu_dcm_fusion.core import filter_settings
    from imu_dcm_fusion.ros import node as node_module, param_docs
    specs = node_module.ImuDcmFusionNode.parameter_specs()
    config = (REPO_ROOT / 'config' / 'imu_dcm_fusion.yaml').read_text()
    drift = param_docs.config_drift(config, specs)
    assert not drift, ('config/imu_dcm_fusion.yaml drifted from the specs (python3 -m '
                       'imu_dcm_fusion.ros.param_docs README.md config/imu_dcm_fusion.yaml '
                       'writes it again):\n' + '\n'.join(drift))
    readme = (REPO_ROOT / 'README.md').read_text()
    filter_names = {field.name for field in filter_settings.FilterSettings.fields()}
    drift = param_docs.readme_drift(readme, specs, filter_names)
    assert not drift, drift


def test_a_drifted_text_is_caught():
    """Change one spec's text, or one comment, and the parity check names the parameter."""
    import dataclasses
    from imu_dcm_fusion.ros import node as node_module, param_docs
    specs = node_module.ImuDcmFusionNode.parameter_specs()
    config = (REPO_ROOT / 'config' / 'imu_dcm_fusion.yaml').read_text()
    changed = [dataclasses.replace(s, description=s.description + ' Changed.')
               if s.name == 'compiled_step' else s for s in specs]
    assert [m.split(':')[0] for m in param_docs.config_drift(config, changed)] == ['compiled_step']
    edited = config.replace('into numba\'s cache', 'on a thread', 1)
    assert [m.split(':')[0] for m in param_docs.config_drift(edited, specs)] == ['compiled_step']
    added = specs + (dataclasses.replace(specs[0], name='mag.new_parameter'),)
    assert param_docs.config_drift(config, added) == ['mag.new_parameter: missing from the '
                                                      'config file']
    assert 'mag.new_parameter' in param_docs.readme_drift(
        (REPO_ROOT / 'README.md').read_text(), added, set())


def test_config_and_launch_files():
    import yaml
    config = yaml.safe_load((REPO_ROOT / 'config' / 'imu_dcm_fusion.yaml').read_text())
    params = config['/**']['ros__parameters']
    flat = {}
    for key, value in params.items():
        if isinstance(value, dict):
            flat.update({f'{key}.{k}': v for k, v in value.items()})
        else:
            flat[key] = value
    from imu_dcm_fusion.ros import node as node_module
    specs = node_module.ImuDcmFusionNode.parameter_specs()  # every parameter the node declares
    assert set(flat) == {s.name for s in specs}
    for spec in specs:
        assert flat[spec.name] == spec.default and type(flat[spec.name]) is type(spec.default)

    launch = REPO_ROOT / 'launch' / 'imu_dcm_fusion.launch.py'
    tree = ast.parse(launch.read_text())
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str)}
    assert 'imu_dcm_fusion_node' in strings and 'imu_dcm_fusion.yaml' in strings
    assert Path(REPO_ROOT / 'config' / 'imu_dcm_fusion.yaml').exists()
    assert 'generate_launch_description' in {n.name for n in ast.walk(tree)
                                             if isinstance(n, ast.FunctionDef)}
