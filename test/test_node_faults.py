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

"""Faults the node must survive: hostile input, a flaky or vanishing I2C device, bad parameters.

Each test but the fuzz run starts the installed node as a process (see
``node_harness``); the fuzz run drives the node's sample pipeline (what its
subscription callback runs) in this process, without the shell and DDS.
"""

import math
import time

import numpy as np
import pytest

import node_harness as harness

rclpy = pytest.importorskip('rclpy')

GRAVITY = 9.80665
FLAT = (0.0, 0.0, GRAVITY)
STILL = (0.0, 0.0, 0.0)
MS = 1_000_000
WARN, ERROR = b'\x01', b'\x02'


def set_params(peer, **values):
    from rclpy.parameter import Parameter
    result = peer.call(peer.params.set_parameters(
        [Parameter(name.replace('__', '.'), value=v) for name, v in values.items()]))
    return result.results


def roll_deg(msg):
    o = msg.orientation
    return math.degrees(math.atan2(2.0 * (o.y * o.z + o.w * o.x),
                                   o.w * o.w - o.x * o.x - o.y * o.y + o.z * o.z))


def test_fuzzed_messages_are_all_counted_and_outputs_stay_finite():
    result = harness.fuzz_handler(5000, seed=7)
    values = result['values']
    rejected = {k[len('rejected: '):]: int(v) for k, v in values.items()
                if k.startswith('rejected: ')}
    assert int(values['inputs']) == 5000
    assert int(values['accepted']) + int(values['rejected total']) == 5000
    assert sum(rejected.values()) == int(values['rejected total'])
    for reason in ('malformed message', 'non-finite input', 'gyro out of range',
                   'accel out of range', 'wrong frame_id', 'invalid stamp', 'stamp in the future',
                   'duplicate stamp', 'stamp out of order', 'gap in stamps'):
        assert rejected.get(reason, 0) > 0, (reason, rejected)
    assert int(values['caveat: non-finite covariance']) > 0
    assert int(values['time resets']) > 0
    assert result['outputs'] > 1000  # the accepted path ran between the bad messages


def test_hostile_inputs_are_counted_and_free_fall_recovers(start_node, peer):
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import Imu
    node = start_node('source:=topic', 'calibration_time:=0.0', 'kp:=5.0', 'ki:=0.0',
                      'accel_time_constant_s:=0.0', 'accel_saturation_m_s2:=50.0',
                      'diagnostics_period_s:=0.2', 'expected_frame_id:=imu_link')
    # A subscriber asking for what a volatile publisher cannot give: reported, not silent.
    peer.node.create_subscription(Imu, 'imu/data', lambda m: None,
                                  QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    peer.wait_connected()
    peer.prime(1 * MS)
    assert peer.trigger(peer.reset).success
    k = [0]
    t0_ns = 10 * 10 ** 9

    def t_next():
        k[0] += 1
        return t0_ns + k[0] * 10 * MS

    def send(msg, publisher=peer.raw):
        publisher.publish(msg)
        time.sleep(0.002)

    roll_spin = (1.0, 0.0, 0.0)  # 1 rad/s about x
    for _ in range(20):
        send(harness.imu_message(t_next(), STILL, FLAT))
    for n in range(50):  # free fall while turning: gyro only, 0.5 rad of roll
        send(harness.imu_message(t_next(), roll_spin, (0.0, 0.0, 0.0) if n % 2 else
                                 (1e-300, -1e-300, 0.0)))
    fell_ns = t0_ns + k[0] * 10 * MS
    invalid = harness.imu_message(t_next(), STILL, FLAT)
    invalid.header.stamp.nanosec = 2_000_000_000
    for msg in (harness.imu_message(t_next(), (math.nan, 0.0, 0.0), FLAT),
                harness.imu_message(t_next(), STILL, (0.0, math.inf, 0.0)),
                harness.imu_message(t_next(), (200.0, 0.0, 0.0), FLAT),
                harness.imu_message(t_next(), STILL, (0.0, 0.0, 5000.0)),
                harness.imu_message(time.time_ns() + 10 ** 15, STILL, FLAT),
                harness.imu_message(t_next(), STILL, FLAT, frame_id='base_link'),
                invalid):
        send(msg)
    saturated_ns = t_next()
    send(harness.imu_message(saturated_ns, STILL, (0.0, 0.0, 60.0)))
    nan_orientation_ns = t_next()
    msg = harness.imu_message(nan_orientation_ns, STILL, FLAT)
    msg.orientation.w = math.nan  # not an input of the filter: ignored
    send(msg)
    nan_covariance_ns = t_next()
    msg = harness.imu_message(nan_covariance_ns, STILL, FLAT)
    msg.angular_velocity_covariance[4] = math.inf
    send(msg)
    # Gravity is back, from a BEST_EFFORT publisher this time: the tilt recovers.
    best_effort = [t_next() for _ in range(200)]
    for t in best_effort:
        send(harness.imu_message(t, STILL, FLAT), peer.raw_best_effort)
    harness.wait_for(lambda: any(harness.stamp_ns(m) == best_effort[-1] for m in peer.imu),
                     10.0, 'the last best-effort sample to come back')
    # A jump back in time: one reset, one warning, and the filter starts afresh.
    for n in range(5):
        send(harness.imu_message(t0_ns - 5 * 10 ** 9 + n * 10 * MS, STILL, FLAT))

    sent = 20 + 50 + 7 + 3 + len(best_effort) + 5
    status, values = peer.wait_diagnostics(
        lambda s, v: v.get('time resets') == '1' and int(v['inputs']) >= sent, 10.0,
        'diagnostics after the jump back')
    by_stamp = {harness.stamp_ns(m): m for m in peer.imu}
    assert values['caveat: gyro only: no gravity direction'] == '50'
    assert values['caveat: gyro only: accel saturated'] == '1'
    assert values['caveat: non-finite covariance'] == '1'
    for reason in ('gyro out of range', 'accel out of range', 'stamp in the future',
                   'wrong frame_id', 'invalid stamp'):
        assert values[f'rejected: {reason}'] == '1', (reason, values)
    assert values['rejected: non-finite input'] == '2'
    assert int(values['accepted']) + int(values['rejected total']) == int(values['inputs'])
    assert int(values['incompatible QoS: imu/data']) >= 1
    # Free fall: the gyro alone turned the estimate by 0.5 rad; gravity brought it back.
    assert roll_deg(by_stamp[fell_ns]) == pytest.approx(math.degrees(0.5), abs=1.0)
    assert abs(roll_deg(by_stamp[best_effort[-1]])) < 1.0
    assert all(t in by_stamp for t in best_effort), 'best-effort samples lost'
    assert saturated_ns in by_stamp and nan_orientation_ns in by_stamp
    assert math.isfinite(by_stamp[nan_orientation_ns].orientation.w)
    assert list(by_stamp[nan_covariance_ns].angular_velocity_covariance) == [0.0] * 9
    log = node.log()
    assert log.count('time jumped back') == 1, log
    assert node.interrupt() == 0


def test_a_burst_is_reported_as_overload_and_survived(start_node, peer):
    node = start_node('source:=topic', 'diagnostics_period_s:=0.2', 'max_input_rate_hz:=300.0')
    peer.wait_connected()
    peer.prime(1 * MS)
    t_ns = 10 * 10 ** 9
    end_s = time.monotonic() + 1.5
    msg = harness.imu_message(t_ns, STILL, FLAT)
    before = len(peer.diagnostics)
    while time.monotonic() < end_s:  # as fast as this process can publish
        t_ns += 100_000
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        peer.raw_best_effort.publish(msg)
    # The burst starves this process's spin thread: look at every report since.
    status, values = peer.wait_diagnostics(
        lambda s, v: s.level == WARN and 'input overload' in s.message, 5.0,
        'an overload warning', since=before)
    assert int(values['input overloads']) >= 1
    assert peer.trigger(peer.reset).success  # still serving
    assert node.interrupt() == 0


def test_inputs_missing_from_a_steady_stream_are_estimated_from_the_stamps(start_node, peer):
    node = start_node('source:=topic', 'calibration_time:=0.0', 'diagnostics_period_s:=0.2')
    peer.wait_connected()
    peer.prime(1 * MS)
    skipped = {700, 900, 901, 1200, 1350}
    messages = [harness.imu_message(10 ** 10 + k * 5 * MS, STILL, FLAT)
                for k in range(1500) if k not in skipped]
    assert peer.trigger(peer.reset).success  # no gap between the priming and the stream
    harness.send_paced(peer, messages)
    status, values = peer.wait_diagnostics(
        lambda s, v: v['inputs missing (estimated)'] == str(len(skipped)), 5.0,
        'the skipped stamps counted')
    assert int(values['rejected total']) == 0
    warned = [a.status[0].message for a in peer.diagnostics if 'inputs missing' in
              a.status[0].message]
    assert warned and all(a.status[0].level == WARN for a in peer.diagnostics
                          if 'inputs missing' in a.status[0].message)
    assert node.interrupt() == 0


def feed_at_rest(peer, scale, until, seconds=10.0):
    """Publish noisy samples at rest, accel times ``scale``, at about 200 Hz until ``until()``."""
    rng = np.random.default_rng(4)
    t_ns = 10 ** 9
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not until():
        for _ in range(20):
            t_ns += 5 * MS
            accel = (np.array(FLAT) + rng.normal(0.0, 0.05, 3)) * scale
            peer.raw.publish(harness.imu_message(t_ns, STILL, accel))
        time.sleep(0.1)


@pytest.mark.parametrize('scale, unit', [(1.0 / GRAVITY, 'in g'), (1000.0 / GRAVITY, 'milli-g')])
def test_an_accelerometer_in_other_units_is_reported(start_node, peer, scale, unit):
    node = start_node('source:=topic', 'calibration_time:=0.0', 'diagnostics_period_s:=0.5')
    peer.wait_connected()
    feed_at_rest(peer, scale, lambda: any(unit in a.status[0].message for a in peer.diagnostics))
    reports = [a.status[0] for a in peer.diagnostics if unit in a.status[0].message]
    assert reports and reports[-1].level == WARN, [a.status[0].message for a in peer.diagnostics]
    assert 'rather than m/s^2 (REP 103)' in reports[-1].message
    assert 'rather than m/s^2' in node.log()
    assert node.interrupt() == 0


def test_a_gyro_in_deg_s_is_reported(start_node, peer):
    from imu_dcm_fusion.core.simulator import simulate
    from imu_dcm_fusion.core.motions import SwingMotion
    node = start_node('source:=topic', 'calibration_time:=0.0', 'diagnostics_period_s:=0.2')
    peer.wait_connected()
    peer.prime(1 * MS)
    assert peer.trigger(peer.reset).success
    # +-30 deg: at most 47 deg/s, so that max_gyro_rad_s (100) lets the samples in.
    swing = simulate(SwingMotion(amplitude_rad=math.radians(30.0), rest_s=1.0), 200.0, 8.0,
                     seed=3)
    messages = [harness.imu_message(10 ** 9 + round(t * 1e9), np.degrees(g), a)
                for t, g, a in zip(swing.time_s, swing.gyro_rad_s, swing.accel_m_s2)]
    harness.send_paced(peer, messages)
    peer.wait_diagnostics(lambda s, v: 'gyro in deg/s rather than rad/s' in s.message, 5.0,
                          'the gyro units doubted', since=0)
    assert 'gyro in deg/s' in node.log()
    assert node.interrupt() == 0


def test_an_accelerometer_in_m_s2_raises_no_doubt(start_node, peer):
    node = start_node('source:=topic', 'calibration_time:=0.0', 'diagnostics_period_s:=0.5')
    peer.wait_connected()
    feed_at_rest(peer, 1.0, lambda: False, seconds=3.0)
    norms = [float(kv.value) for a in peer.diagnostics for kv in a.status[0].values
             if kv.key == 'accel norm (m/s^2)' and kv.value != 'nan']
    assert len(norms) >= 3 and all(abs(n - GRAVITY) < 0.05 for n in norms), norms
    assert not any('REP 103' in a.status[0].message for a in peer.diagnostics)
    assert node.interrupt() == 0


def test_rejected_parameter_sets_leave_the_filter_untouched(start_node, peer):
    from rclpy.parameter import Parameter
    from imu_dcm_fusion.core import fusion
    from imu_dcm_fusion.core import filter_settings
    node = start_node('source:=topic', 'calibration_time:=0.0')
    peer.wait_connected()
    peer.prime(1 * MS)
    assert peer.trigger(peer.reset).success
    rng = np.random.default_rng(3)
    t_ns = [10 ** 9 + k * 10 * MS for k in range(400)]
    gyro = rng.normal(0.0, 0.3, (400, 3))
    accel = np.array(FLAT) + rng.normal(0.0, 0.5, (400, 3))
    messages = [harness.imu_message(t, g, a) for t, g, a in zip(t_ns, gyro, accel)]
    first = harness.send_paced(peer, messages[:200])

    for values, reason in (({'kp': -1.0}, 'kp'), ({'ki': 'high'}, 'type'),
                           ({'source': 'sim'}, 'read-only'),
                           ({'estimator': 'magic'}, 'estimator must be'),
                           ({'sim__fault_error_probability': 0.5}, 'source sim only'),
                           ({'calibration_time': 1e9}, 'calibration_time'),
                           ({'publish_decimation': 0}, 'publish_decimation'),
                           ({'max_dt_s': 0.0}, 'max_dt_s')):
        results = set_params(peer, **values)
        assert not results[0].successful, values
        assert reason in results[0].reason, (values, results[0].reason)
    result = peer.call(peer.params.set_parameters_atomically(
        [Parameter('kp', value=3.0), Parameter('max_dt_s', value=-1.0)]))
    assert not result.result.successful
    got = peer.call(peer.params.get_parameters(['kp', 'estimator', 'max_dt_s'])).values
    assert (got[0].double_value, got[1].string_value, got[2].double_value) == (0.55, 'pi', 1.0)

    second = harness.send_paced(peer, messages[200:])
    q_node = np.array([[m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z]
                       for m in first + second])
    offline = fusion.DcmFilter(filter_settings.FilterSettings(calibration_time=0.0))
    t_s = [t // 10 ** 9 + (t % 10 ** 9) * 1e-9 for t in t_ns]
    dts = [0.0] + [b - a for a, b in zip(t_s, t_s[1:])]
    q_off = np.array([offline.update(g, a, dt).quaternion_wxyz
                      for g, a, dt in zip(gyro.tolist(), accel.tolist(), dts)])
    assert np.max(np.abs(q_node - q_off)) < 1e-12
    assert node.interrupt() == 0


@pytest.mark.parametrize('content, named', [
    ('/**:\n  ros__parameters:\n    kp: [1,\n', None),
    ('/imu_dcm_fusion:\n  ros__parameters:\n    kpp: 1.0\n', "'kpp'"),
    ('/**:\n  ros__parameters:\n    kp: fast\n', 'kp'),
    ('imu_dcm_fusion:\n  ros__parameters:\n    sim:\n      seeed: 1\n', "'sim.seeed'"),
    ('/**:\n  ros__parameters:\n    sim:\n      gyro_offset_deg_s: [2, -1, 1]\n',
     'sim.gyro_offset_deg_s'),
])
def test_a_broken_params_file_fails_fast_naming_file_and_key(
        start_node, tmp_path, content, named):
    from imu_dcm_fusion.ros.node import EXIT_BAD_PARAMETERS
    path = tmp_path / 'broken.yaml'
    path.write_text(content)
    node = start_node('source:=topic', params_files=[path])
    assert node.wait(timeout_s=20.0) == EXIT_BAD_PARAMETERS
    log = node.log()
    errors = [line for line in log.splitlines() if 'ERROR' in line and 'imu_dcm_fusion' in line]
    assert errors and str(path) in errors[-1], log
    if named:
        assert named in errors[-1], log


def test_unknown_names_in_a_section_for_all_nodes_are_reported_not_fatal(
        start_node, peer, tmp_path):
    path = tmp_path / 'shared.yaml'
    path.write_text('/**:\n  ros__parameters:\n    kpp: 1.0\n    camera:\n      fps: 30\n'
                    '    kp: 0.7\n')
    node = start_node('source:=topic', 'diagnostics_period_s:=0.2', params_files=[path])
    peer.wait_connected()
    status, values = peer.wait_diagnostics(lambda s, v: 'ignored parameters' in v, 10.0,
                                           'the ignored names on /diagnostics')
    assert values['ignored parameters'] == 'camera.fps, kpp' and values['kp'] == '0.7'
    warnings = [line for line in node.log().splitlines() if 'ignored parameter' in line]
    assert len(warnings) == 1 and str(path) in warnings[0], node.log()
    assert node.interrupt() == 0
    # The same name on the command line is meant for this node alone: fatal.
    from imu_dcm_fusion.ros.node import EXIT_BAD_PARAMETERS
    node = start_node('source:=topic', 'kpp:=1.0', params_files=[path])
    assert node.wait(timeout_s=20.0) == EXIT_BAD_PARAMETERS
    assert "unknown parameter 'kpp' (from -p kpp:=1.0)" in node.log(), node.log()


def test_wrong_who_am_i_exits_with_its_own_code_and_one_message(start_node):
    from imu_dcm_fusion.ros.node import EXIT_WRONG_DEVICE
    node = start_node('sim.who_am_i:=85')
    assert node.wait(timeout_s=20.0) == EXIT_WRONG_DEVICE
    log = node.log()
    errors = [line for line in log.splitlines() if 'ERROR' in line]
    assert len(errors) == 1, log
    assert 'WHO_AM_I' in errors[0] and '0x55' in errors[0] and '0x70 MPU-6500' in errors[0]
    assert 'mpu6050.accept_who_am_i' in errors[0] and 'mpu6050.chip' in errors[0]


def test_wait_for_device_keeps_the_node_up_until_the_chip_answers(start_node, peer):
    node = start_node('sim.motion:=static', 'calibration_time:=0.5', 'diagnostics_period_s:=0.2',
                      'wait_for_device:=true', 'sim.fault_disconnected:=true')
    peer.wait_connected(raw=False)
    status, values = peer.wait_diagnostics(
        lambda s, v: s.level == ERROR and 'waiting for the device' in s.message, 10.0,
        'ERROR: waiting')
    assert 'WHO_AM_I' in status.message and values['device state'] == 'waiting'
    time.sleep(0.5)
    assert peer.imu == [] and node.process.poll() is None
    assert peer.trigger(peer.reset).success  # services answer meanwhile
    assert set_params(peer, sim__fault_disconnected=False)[0].successful
    harness.wait_for(lambda: len(peer.imu) >= 100, 20.0, 'imu/data once the chip answers')
    status, values = peer.wait_diagnostics(
        lambda s, v: s.level != ERROR and v['calibration'] == 'done', 10.0, 'calibrated, no ERROR')
    log = node.log()
    assert 'waiting for it (wait_for_device)' in log and 'answered: reading it at 200' in log
    # The chip's first answer is no return.  A busy machine may still stall the polls
    # later (FIFO overflow, a fault mid-read): each return is then reported, and
    # samples are lost only through an overflow or a return.
    reconnects = int(values['device reconnects'])
    assert log.count('device back after') == reconnects
    if reconnects == 0 and values['device overflows'] == '0':
        assert values['device lost_samples'] == '0'
    assert node.interrupt() == 0


def test_wait_for_device_on_a_missing_bus_reports_and_exits_cleanly(start_node, peer):
    node = start_node('source:=mpu6050', 'mpu6050.bus:=97', 'wait_for_device:=true',
                      'diagnostics_period_s:=0.2')
    peer.wait_connected(raw=False)
    status, values = peer.wait_diagnostics(
        lambda s, v: s.level == ERROR and 'waiting for the device' in s.message, 10.0,
        'ERROR: waiting')
    assert 're-opening I2C bus 97 failed: [Errno 2]' in status.message
    assert node.interrupt() == 0


def test_i2c_faults_are_retried_a_lost_device_is_reported_and_comes_back(start_node, peer):
    node = start_node('sim.motion:=static', 'calibration_time:=0.5', 'diagnostics_period_s:=0.2')
    peer.wait_connected(raw=False)
    harness.wait_for(lambda: len(peer.imu) >= 200, 20.0, 'a second of output')

    def falls_silent(seconds=0.5, within_s=20.0):
        # Messages published before the loss may still be queued on a busy machine:
        # the output has stopped once a whole window passes without one.
        deadline = time.monotonic() + within_s
        while time.monotonic() < deadline:
            start = len(peer.imu)
            time.sleep(seconds)
            if len(peer.imu) == start:
                return True
        return False

    def flowing(what):
        # A second of samples (200 Hz) within a generous limit: flowing,
        # however slow the machine is at the moment.
        start = len(peer.imu)
        harness.wait_for(lambda: len(peer.imu) - start >= 200, 20.0, what)

    # Transient errors: retried by the driver, the output keeps flowing.
    assert set_params(peer, sim__fault_error_probability=0.02)[0].successful
    flowing('output despite transient I2C errors')
    status, values = peer.wait_diagnostics(lambda s, v: int(v['device i2c_errors']) > 0, 5.0,
                                           'I2C errors on /diagnostics')
    assert set_params(peer, sim__fault_error_probability=0.0)[0].successful

    def lose_and_return(fault='sim__fault_disconnected', reported='device lost'):
        backs = node.log().count('device back after')
        assert set_params(peer, **{fault: True})[0].successful
        status, values = peer.wait_diagnostics(
            lambda s, v: s.level == ERROR and reported in s.message, 5.0, 'ERROR')
        assert falls_silent(), 'imu/data goes on while the device is lost'
        got = peer.call(peer.params.get_parameters(['kp'])).values  # services stay up
        assert got[0].double_value == 0.55
        assert set_params(peer, **{fault: False})[0].successful
        harness.wait_for(lambda: node.log().count('device back after') > backs, 10.0,
                         'the device back')
        flowing('output after the device came back')
        return peer.wait_diagnostics(lambda s, v: s.level != ERROR, 5.0, 'no ERROR')[1]

    values = lose_and_return()
    assert int(values['device reconnects']) >= 1
    assert values['calibration'] == 'done'  # kept: recalibrate_on_reconnect is false
    back = node.log().split('device back after')[-1]
    assert 'calibrating' not in back.splitlines()[0]

    assert set_params(peer, recalibrate_on_reconnect=True)[0].successful
    lose_and_return()
    back = node.log().split('device back after')[-1]
    assert 'calibrating the gyro offset' in back.splitlines()[0]
    peer.wait_diagnostics(lambda s, v: v['calibration'] == 'done', 5.0, 'a new calibration')

    # The USB-I2C adapter pulled: the chip-level retries cannot help; the
    # driver closes the dead bus and opens a new one once it is back.
    assert values['device bus_reopens'] == '0'
    values = lose_and_return('sim__fault_adapter_unplugged',
                             're-opening I2C bus 1 failed: [Errno 2]')
    assert values['device bus_reopens'] == '1'
    back = node.log().split('device back after')[-1]
    assert 'on a re-opened I2C bus 1' in back.splitlines()[0]
    assert node.interrupt() == 0
