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

"""``calibrate --live``: the guided calibration on the ``imu/data_raw`` of a running node.

A thin rclpy subscriber: each ``sensor_msgs/Imu`` goes, with its header
stamp as time, into a :class:`imu_dcm_fusion.calibration.pose_guide.PoseGuide`, and
each ``sensor_msgs/MagneticField`` of ``--mag`` into a
:class:`imu_dcm_fusion.calibration.field_guide.FieldGuide`; their events are shown on
stderr (:class:`Prompter`).  Needs rclpy (a sourced
ROS 2); the rest of the package does not.
"""

import math
import sys
import time

from imu_dcm_fusion.calibration import calibration_settings, field_guide, pose_guide
from imu_dcm_fusion.core.settings_error import SettingsError


class NoSamplesError(calibration_settings.CalibrationError):
    """Nothing arrived on the topic, or not enough to finish before the timeout."""


class Prompter:
    """Show a guide's events: lines for prompts, a bar for the hold.

    On a terminal the bar redraws in place; elsewhere (a log, a pipe) each
    progress step is a line of its own.
    """

    WIDTH = 30

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.stream.isatty()
        self._bar_open = False

    def __call__(self, event):
        """Show one :class:`pose_guide.Event`."""
        if event.kind == 'progress':
            filled = int(round(event.fraction * self.WIDTH))
            bar = f'{event.text} [{"#" * filled}{"." * (self.WIDTH - filled)}] ' \
                  f'{100 * event.fraction:3.0f} %'
            if self.tty:
                self.stream.write('\r' + bar)
                self._bar_open = True
            else:
                self.stream.write(bar + '\n')
        else:
            if self._bar_open:
                self.stream.write('\n')
                self._bar_open = False
            self.stream.write(event.text + '\n')
        self.stream.flush()


def stamp_s(msg):
    """Return a message's header stamp in seconds."""
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def spin(topic, message_type, take, finished, timeout_s, node_name='imu_dcm_fusion_calibrate'):
    """Subscribe to ``topic`` and call ``take(msg)`` until ``finished()``; return the count.

    Raises
    ------
    SettingsError
        rclpy is not there (ROS 2 not sourced).

    """
    try:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    except ImportError as error:
        raise SettingsError(f'calibrate --live needs rclpy (source ROS 2 first): '
                            f'{error}') from None
    received = [0]

    def count(msg):
        received[0] += 1
        take(msg)

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node(node_name, context=context)
        # BEST_EFFORT takes either publisher reliability; 1000 deep (5 s at
        # 200 Hz), so that a busy machine delays samples rather than drops them:
        # a turn that lost samples teaches the fit nothing.
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(message_type, topic, count, qos)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline_s = time.monotonic() + timeout_s
        while not finished() and time.monotonic() < deadline_s:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return received[0]


def _message_type(name):
    try:
        from sensor_msgs import msg
    except ImportError as error:
        raise SettingsError(f'calibrate --live needs sensor_msgs (source ROS 2 first): '
                            f'{error}') from None
    return getattr(msg, name)


def collect(guide, topic, timeout_s, show, node_name='imu_dcm_fusion_calibrate'):
    """Subscribe to ``topic`` and feed ``guide`` until it is done; return the messages taken.

    Parameters
    ----------
    guide : pose_guide.PoseGuide
    topic : str
    timeout_s : float
        Give up after this long (wall time) without the guide done.
    show : callable
        Called with each event.

    Raises
    ------
    NoSamplesError
        No message at all, or too few poses, within ``timeout_s``.
    SettingsError
        rclpy is not there (ROS 2 not sourced).

    """
    def take(msg):
        v, a = msg.angular_velocity, msg.linear_acceleration
        for event in guide.add(stamp_s(msg), (v.x, v.y, v.z), (a.x, a.y, a.z)):
            show(event)

    received = spin(topic, _message_type('Imu'), take, lambda: guide.done, timeout_s,
                    node_name)
    if received == 0:
        raise NoSamplesError(
            f'no message on {topic} in {timeout_s:g} s: is the node running (a device source, '
            'publish_raw true) in this ROS_DOMAIN_ID?')
    if not guide.done:
        raise NoSamplesError(
            f'timed out after {timeout_s:g} s with {len(guide.taken)} of {guide.poses} poses '
            f'taken ({received} messages): give a longer --timeout or hold each pose '
            f'still for {guide.hold_s:g} s')
    return received


def run_field(topic, timeout_s, running_model, show=None):
    """Guide a turn through all directions on a ``MagneticField`` topic; return the fit.

    Parameters
    ----------
    topic : str
    timeout_s : float
    running_model : sensor_model.SensorModel
        The calibration the node applies before it publishes the field
        (its ``calibration.mag_*``): taken off again, so the fit sees raw
        samples.
    show : callable or None
        Called with each event; None shows them on stderr.

    Raises
    ------
    NoSamplesError, magnetometer.MagCalibrationError, SettingsError
        Before anything is written.

    """
    if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
        raise SettingsError(f'--timeout must be a positive number of seconds, got {timeout_s!r}')
    guide = field_guide.FieldGuide()
    show = show or Prompter()

    def take(msg):
        f = msg.magnetic_field
        for event in guide.add(field_guide.uncalibrate(running_model, (f.x, f.y, f.z))):
            show(event)

    received = spin(topic, _message_type('MagneticField'), take, lambda: guide.done, timeout_s)
    if received == 0:
        raise NoSamplesError(f'no message on {topic} in {timeout_s:g} s: does the node read a '
                             'magnetometer (a device source with one, or imu/mag in topic '
                             'mode) in this ROS_DOMAIN_ID?')
    if not guide.done:
        raise NoSamplesError(
            f'timed out after {timeout_s:g} s with {100 * guide.visited:.0f} % of the '
            f'directions visited ({received} messages): give a longer --timeout and turn the '
            'board through all directions')
    return guide.calibrate()


def run(settings, poses, topic, timeout_s, hold_s=None, show=None):
    """Guide the user through the poses on ``topic``; return the calibration.

    Raises
    ------
    NoSamplesError, calibrate.CalibrationError, SettingsError
        Before anything is written.

    """
    if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
        raise SettingsError(f'--timeout must be a positive number of seconds, got {timeout_s!r}')
    guide = pose_guide.PoseGuide(settings, poses=poses, hold_s=hold_s)
    collect(guide, topic, timeout_s, show or Prompter())
    if guide.rejected:
        print(f'warning: {guide.rejected} messages refused (stamp not increasing or values '
              'not finite)', file=sys.stderr)
    return guide.calibrate(f'live {topic}')
