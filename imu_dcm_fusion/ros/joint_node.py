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

"""The ``joint_angles_node``: two segments' orientations in, the joint between them out.

Inputs (relative, remappable): ``proximal/imu/data`` and
``distal/imu/data``, ``sensor_msgs/Imu`` with orientation, angular velocity
and specific force, from two ``imu_dcm_fusion`` nodes (one per segment, in
namespaces ``proximal`` and ``distal``: ``launch/joint_angles.launch.py``)
or any publisher of the same.  The two streams come from two chips on two
clocks at rates of their own: each proximal sample is paired with the
distal state at its stamp (:mod:`imu_dcm_fusion.core.pairing`:
interpolated, or the distal stream's newest held forward by its rate when
it is more than ``pairing.max_wait_s`` late; a silent stream delays nothing
by more than that), and the pair goes to the joint estimator
(:class:`~imu_dcm_fusion.core.joint.JointEstimator`: hinge axis, relative
heading, hinge angle).

Outputs: ``joint_states`` (``sensor_msgs/JointState``: ``joint_name``, the
hinge angle in rad and its rate in rad/s) and ``joint/orientation``
(``geometry_msgs/QuaternionStamped``: the distal sensor's orientation
relative to the proximal sensor's, ``q_rel = conj(q_prox) ⊗ q_dist`` after
the heading correction, in the proximal input's frame_id unless
``frame_id`` is set), both from the first pair whose relative heading is
known (an axis, given or estimated, off vertical), and ``/diagnostics``
(axis estimate and quality, heading correction state and uncertainty,
pairing statistics, inputs refused by stream and reason).  Every output
carries the stamp of its proximal sample; the stamps published are
strictly increasing.

Services (``std_srvs/Trigger``): ``~/estimate_axis`` (estimate the hinge
axis now, from the last ``estimate_axis_window_s`` of kept motion; it is
also re-estimated continuously while the axes are not given) and
``~/set_reference`` (the current pose is the hinge angle's zero).

Input rules (each refused sample counted by stream and reason on
``/diagnostics``, with a throttled warning; never a crash): bytes that are
not a CDR ``sensor_msgs/Imu``; a stamp with ``nanosec >= 1e9``; no
orientation (``orientation_covariance[0] == -1``, raw data); a stamp more
than ``future_stamp_tolerance_s`` ahead of the node's clock; NaN or Inf
anywhere in orientation, rate or specific force; an orientation that is
not a unit quaternion; a stamp at or before the stream's newest.  A jump
back by more than ``time_jump_back_s`` resets the pairing and the
estimator.  Zero stamps are replaced by the receive time (one WARN).

Exit codes: 0 clean shutdown; 1 an unexpected error; 2 bad parameters or
command line (named with where they came from).
"""

import dataclasses
import functools
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import QuaternionStamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile
from rclpy.qos import ReliabilityPolicy
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from imu_dcm_fusion.core import joint, pairing
from imu_dcm_fusion.ros import node_support as support
from imu_dcm_fusion.ros import joint_pipeline, rclpy_adapter
from imu_dcm_fusion.ros.node import run
from imu_dcm_fusion.ros.node_support import ParamSpec
from imu_dcm_fusion.ros.sources import EXIT_BAD_PARAMETERS, StartupError

NODE_NAME = 'joint_angles'
# The parameter file that lists every name, for the errors about unknown ones.
CONFIG_NAME = 'config/joint_angles.yaml'
UNKNOWN_AXIS = [0.0, 0.0, 0.0]
AXIS_PARAMETERS = ('axis_prox', 'axis_dist')
PAIRING_PREFIX = 'pairing.'

JOINT_NODE_SPECS = (
    ParamSpec('joint_name', 'joint', 'The joint\'s name in joint_states (as in the robot\'s '
              'URDF).'),
    ParamSpec('frame_id', '', 'frame_id of joint/orientation; empty: the proximal input\'s '
              '(the relative orientation is expressed in the proximal sensor frame).',
              read_only=True),
    ParamSpec('axis_prox', UNKNOWN_AXIS, 'Hinge axis in the proximal sensor frame, if known '
              '(with axis_dist; any length); [0.0, 0.0, 0.0]: estimate it from the motion.'),
    ParamSpec('axis_dist', UNKNOWN_AXIS, 'Hinge axis in the distal sensor frame, the same '
              'direction of the same line as axis_prox; [0.0, 0.0, 0.0] with axis_prox.'),
    ParamSpec('estimate_axis_window_s', 0.0, '~/estimate_axis: estimate from the motion of '
              'the last this many seconds; 0: all the motion kept (axis_window_s).',
              value_range=(0.0, 3600.0)),
    ParamSpec('joint_batch_s', 0.05, 'The pairs of this long go through the joint estimator '
              'together (one call for many costs a fraction of one per pair); every pair is '
              'still published with its own stamp, up to this much later.  0: each pair at '
              'once.', read_only=True, value_range=(0.0, 1.0)),
    ParamSpec('time_jump_back_s', 1.0, 'A stamp earlier than its stream\'s newest by more '
              'than this resets pairing and joint (a bag loop, a restarted publisher); smaller '
              'steps back are refused as out of order.', value_range=(0.0, 3600.0)),
    ParamSpec('future_stamp_tolerance_s', 1.0, 'A stamp further than this ahead of the node\'s '
              'clock (plus a publisher clock\'s learnt offset) is refused; 0 = no check.',
              value_range=(0.0, 1e6)),
    ParamSpec('input_queue_depth', 1000, 'Depth of each input subscription (BEST_EFFORT, '
              'VOLATILE): 1 s at 1 kHz.', read_only=True, value_range=(1, 10000)),
    ParamSpec('diagnostics_period_s', 1.0, 'Period of /diagnostics.', read_only=True,
              value_range=(0.1, 60.0)),
)


def joint_specs():
    """Return the specs of the :class:`~imu_dcm_fusion.core.joint.JointSettings` fields.

    The axes are :data:`JOINT_NODE_SPECS`' (a ROS array cannot be None);
    the string fields get their choices.
    """
    choices = {'joint_type': joint.JOINT_TYPES, 'output': joint.OUTPUTS}
    return tuple(dataclasses.replace(spec, choices=choices.get(spec.name, spec.choices),
                                     read_only=spec.name == 'joint_type')
                 for spec in support.dataclass_specs(joint.JointSettings)
                 if spec.name not in AXIS_PARAMETERS)


def pairing_specs():
    """Return the specs of the ``pairing.*`` parameters (:class:`PairingSettings` fields)."""
    return tuple(support.dataclass_specs(pairing.PairingSettings, prefix=PAIRING_PREFIX))


def all_specs():
    """Return every parameter spec of the node."""
    return JOINT_NODE_SPECS + joint_specs() + pairing_specs()


def joint_settings(values):
    """Return the :class:`JointSettings` of parameter values (zero axes: estimate).

    Raises
    ------
    ValueError
        From the settings' validation, naming the field.

    """
    fields = {f.name for f in dataclasses.fields(joint.JointSettings)}
    kwargs = {name: value for name, value in values.items() if name in fields}
    for name in AXIS_PARAMETERS:
        axis = list(values[name])
        kwargs[name] = None if axis == UNKNOWN_AXIS else tuple(axis)
    return joint.JointSettings(**kwargs)


def pairing_settings(values):
    """Return the :class:`PairingSettings` of the ``pairing.*`` parameter values."""
    return pairing.PairingSettings(**{
        f.name: values[PAIRING_PREFIX + f.name]
        for f in dataclasses.fields(pairing.PairingSettings)})


class JointAnglesNode(rclpy_adapter.QuietAtShutdown, Node):
    """Pair two IMU orientation streams and publish the joint between them.

    Parameters
    ----------
    node_name : str
    argv : sequence of str or None
        The command line, to say which ``--params-file`` or ``-p`` a bad
        parameter came from.
    **kwargs
        Passed to :class:`rclpy.node.Node`.

    Raises
    ------
    StartupError
        On parameters that cannot start the node.

    """

    def __init__(self, node_name=NODE_NAME, argv=None, **kwargs):
        # Overrides declared as they come: declare_parameters finds the unknown ones.
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True,
                         **kwargs)
        self._argv = argv
        qos_overrides = support.release_qos_overrides(self)
        values, self._ignored_parameters = support.declare_parameters(
            self, all_specs(), argv, CONFIG_NAME)
        self._values = dict(values)
        try:
            settings = joint_settings(values)
            pairing_config = pairing_settings(values)
        except ValueError as error:
            raise StartupError(f'bad parameter: {error}', EXIT_BAD_PARAMETERS) from None
        reliable = QoSProfile(depth=10)
        joint_pub = support.create_overridable(self.create_publisher, JointState,
                                               'joint_states', qos_profile=reliable)
        orientation_pub = support.create_overridable(
            self.create_publisher, QuaternionStamped, 'joint/orientation', qos_profile=reliable)

        def publish_joint_state(sec, nanosec, names, positions, velocities):
            msg = JointState(name=names, position=positions, velocity=velocities)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            joint_pub.publish(msg)

        def publish_orientation(sec, nanosec, frame_id, q_wxyz):
            msg = QuaternionStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.header.frame_id = frame_id
            q = msg.quaternion
            q.w, q.x, q.y, q.z = (float(v) for v in q_wxyz)
            orientation_pub.publish(msg)

        self.pipeline = joint_pipeline.JointPipeline(
            joint.JointEstimator(settings), pairing.StreamPairer(pairing_config),
            joint_pipeline.JointOutputs(publish_joint_state, publish_orientation),
            self.get_logger(), lambda: self.get_clock().now().nanoseconds,
            joint_name=values['joint_name'], frame_id=values['frame_id'],
            time_jump_back_s=values['time_jump_back_s'],
            future_stamp_tolerance_s=values['future_stamp_tolerance_s'],
            batch_pairs=values['joint_batch_s'] > 0.0)
        if values['joint_batch_s'] > 0.0:
            self.create_timer(values['joint_batch_s'], self.pipeline.flush)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=values['input_queue_depth'],
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
        self._incompatible_qos = {}
        for index, name in enumerate(joint_pipeline.STREAMS):
            topic = f'{name}/imu/data'
            support.create_overridable(
                self.create_subscription, Imu, topic,
                functools.partial(self.pipeline.take_cdr, index), qos_profile=qos, raw=True,
                event_callbacks=SubscriptionEventCallbacks(
                    incompatible_qos=functools.partial(self._on_incompatible_qos, topic)))
        shared = support.refuse_qos_overrides(self, qos_overrides, argv, CONFIG_NAME)
        self._ignored_parameters = ', '.join(filter(None, (self._ignored_parameters, shared)))
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', reliable)
        self.create_service(Trigger, '~/estimate_axis', self._on_estimate_axis)
        self.create_service(Trigger, '~/set_reference', self._on_set_reference)
        self._diag_time_s = time.monotonic()
        self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        axes = ('given' if settings.axis_prox is not None
                else 'estimated from the motion: move the joint')
        self.get_logger().info(
            f'joint {values["joint_name"]!r} ({settings.joint_type}): pairing '
            f'proximal/imu/data with distal/imu/data; hinge axis {axes}')

    # -- parameters ------------------------------------------------------------------

    def _changed(self, params):
        """Return the parameter values with ``params`` applied (the node's view after a set)."""
        values = dict(self._values)
        values.update({p.name: p.value for p in params})
        return values

    def _validate_parameters(self, params):
        # rclpy has already checked types, ranges and read-only; the settings
        # check what their fields say together.
        values = self._changed(params)
        try:
            joint_settings(values)
            pairing_settings(values)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        values = self._values = self._changed(params)
        names = {p.name for p in params}
        flow = self.pipeline
        settings = joint_settings(values)
        if settings != flow.estimator.settings:
            flow.estimator.set_settings(settings)
            self.get_logger().info('joint settings: ' + ', '.join(
                f'{p.name}={p.value}' for p in params if p.name not in JOINT_NODE_NAMES
                or p.name in AXIS_PARAMETERS))
        if any(name.startswith(PAIRING_PREFIX) for name in names):
            flow.pairer.settings = pairing_settings(values)
        if 'joint_name' in names:
            flow.joint_name = values['joint_name']
        if 'time_jump_back_s' in names:
            flow.time_jump_back_s = values['time_jump_back_s']
        if 'future_stamp_tolerance_s' in names:
            flow.set_future_stamp_tolerance(values['future_stamp_tolerance_s'])

    def _on_incompatible_qos(self, topic, info):
        policy = QoSPolicyKind(info.last_policy_kind).name
        self._incompatible_qos[topic] = self._incompatible_qos.get(topic, 0) + 1
        self.pipeline.warn('qos ' + topic, f'{topic}: a publisher offers a QoS this node cannot '
                           f'take ({policy}): nothing flows between them')

    # -- services --------------------------------------------------------------------

    def _on_estimate_axis(self, request, response):
        window_s = self._values['estimate_axis_window_s']
        response.success, response.message = self.pipeline.estimate_axis(window_s or None)
        return response

    def _on_set_reference(self, request, response):
        response.success, response.message = self.pipeline.set_reference()
        return response

    # -- diagnostics -----------------------------------------------------------------

    def diagnostic_status(self):
        """Return the ``DiagnosticStatus`` of the period since the previous call."""
        now_s = time.monotonic()
        elapsed_s = now_s - self._diag_time_s
        self._diag_time_s = now_s
        level, message, values = self.pipeline.report(elapsed_s)
        values.update({f'incompatible QoS: {topic}': n
                       for topic, n in sorted(self._incompatible_qos.items())})
        if self._ignored_parameters:
            values['ignored parameters'] = self._ignored_parameters
        return DiagnosticStatus(
            level=bytes([level]), name=f'{self.get_name()}: joint angles', message=message,
            hardware_id=self._values['joint_name'],
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    def _publish_diagnostics(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._diag_pub.publish(msg)


JOINT_NODE_NAMES = {spec.name for spec in JOINT_NODE_SPECS}


def main(args=None):
    """Entry point of ``ros2 run imu_dcm_fusion joint_angles_node``; return the exit code."""
    return run(lambda argv: JointAnglesNode(argv=argv), NODE_NAME, args)


if __name__ == '__main__':
    sys.exit(main())
