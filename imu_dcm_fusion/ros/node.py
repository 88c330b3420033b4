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

"""The ``imu_dcm_fusion`` node: samples in, the filter's orientation out.

Samples come from an emulated MPU-6050 (``source: sim``, the default), the
chip over I2C (``mpu6050``) or ``sensor_msgs/Imu`` on ``imu/data_raw``
(``topic``); the orientation goes out on ``imu/data`` and ``imu/rpy``, the
node's health on ``/diagnostics``.  Its topics, services, QoS, input
rules, exit codes, covariances and executors are described in
docs/node.md; each parameter's text is its spec
(:mod:`imu_dcm_fusion.ros.node_params`).
"""

import functools
import math
import os
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelWithCovarianceStamped, Vector3Stamped
import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile
from rclpy.qos import ReliabilityPolicy
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import Imu, MagneticField, Temperature
from std_srvs.srv import Trigger

from imu_dcm_fusion.calibration import offset_store
from imu_dcm_fusion.core import filter_settings, fusion, mounting, sensor_model, world_frame
from imu_dcm_fusion.ros import node_support as support
from imu_dcm_fusion.ros import pipeline, rclpy_adapter, sources, stamps
# The exit codes are the node's interface to scripts (docs/node.md).
from imu_dcm_fusion.ros.sources import (  # noqa: F401
    EXIT_BAD_PARAMETERS, EXIT_INTERNAL, EXIT_NO_DEVICE, EXIT_OK, EXIT_WRONG_DEVICE, StartupError)
from imu_dcm_fusion.ros.node_params import (
    MOUNTING_PARAMETERS, NODE_SPECS, SOURCES, WORLD_FRAME_PARAMETERS)
from imu_dcm_fusion.ros.step_compiler import StepCompiler


DEVICE_FRAME_ID = 'imu_link'
# Idle wake-up of main()'s executor loop, so that shutdown is noticed.
IDLE_SPIN_S = 0.1
# How often ~/calibrate requests are taken and overdue ones answered, s.
SERVICE_POLL_S = 0.1
# The parameter file that lists every name, for the errors about unknown ones.
CONFIG_NAME = 'config/imu_dcm_fusion.yaml'


class ImuDcmFusionNode(rclpy_adapter.QuietAtShutdown, Node):
    """Run :class:`~imu_dcm_fusion.core.fusion.DcmFilter` on IMU samples and publish the result.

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
        On parameters that cannot start the node or a device that does not
        answer; the message is meant for the user, ``exit_code`` for scripts.

    """

    def __init__(self, node_name='imu_dcm_fusion', argv=None, **kwargs):
        # Every override rcl hands the node is declared as it comes, so that the
        # names nobody declares show in list_parameters (see _declare).
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True,
                         **kwargs)
        self._argv = argv
        self._filter_fields = [s.name for s in self._filter_specs()]
        qos_overrides = support.release_qos_overrides(self)
        values = self._declare(self.parameter_specs())
        try:
            settings = sources.settings_from_values(filter_settings.FilterSettings, values)
        except ValueError as error:
            raise StartupError(f'bad filter parameter: {error}', EXIT_BAD_PARAMETERS) from None
        try:
            model = sensor_model.from_params(values)
        except ValueError as error:
            raise StartupError(f'bad {error}', EXIT_BAD_PARAMETERS) from None
        self._source = values['source']
        if self._source not in SOURCES:
            raise StartupError(f'source must be one of {", ".join(SOURCES)}, got '
                               f'{self._source!r}{self._origin("source")}', EXIT_BAD_PARAMETERS)
        self._readers = {}
        reliable = QoSProfile(depth=10)
        self._outputs = pipeline.Outputs(
            imu=self._publisher(Imu, 'imu/data', reliable),
            rpy=self._publisher(Vector3Stamped, 'imu/rpy', reliable),
            body_imu=(self._publisher(Imu, 'body/imu/data', reliable)
                      if values['body_frame_id'] else None),
            linear_acceleration=(
                self._publisher(AccelWithCovarianceStamped, 'imu/linear_acceleration',
                                reliable) if values['publish_linear_acceleration'] else None),
            readers=self._readers)
        try:
            frame = world_frame.parse(values['world_frame'])
        except ValueError as error:
            raise StartupError(f'bad parameter world_frame{self._origin("world_frame")}: '
                               f'{error}', EXIT_BAD_PARAMETERS) from None
        for topic in ('body/imu/data', 'imu/linear_acceleration'):
            self._readers.setdefault(topic, 0)
        dcm_filter = fusion.DcmFilter(settings)
        fqn = self.get_fully_qualified_name()
        self._offset_keeper = offset_store.OffsetKeeper(
            offset_store.resolve_path(values['state_file'], fqn), fqn, dcm_filter, model,
            self.get_logger(), lambda key, message: self.pipeline.warn(key, message))
        self._offset_keeper.load()
        self.pipeline = pipeline.SamplePipeline(
            dcm_filter, self._outputs, self.get_logger(),
            lambda: self.get_clock().now().nanoseconds,
            frame_id=values['frame_id'] or ('' if self._source == 'topic' else DEVICE_FRAME_ID),
            expected_frame_id=values['expected_frame_id'],
            time_jump_back_s=values['time_jump_back_s'],
            future_stamp_tolerance_s=values['future_stamp_tolerance_s'],
            publish_decimation=values['publish_decimation'],
            max_input_rate_hz=values['max_input_rate_hz'],
            tilt_stddev_rad=values['tilt_stddev_rad'],
            gyro_stddev_rad_s=values['gyro_stddev_rad_s'],
            accel_stddev_m_s2=values['accel_stddev_m_s2'],
            body_frame_id=values['body_frame_id'],
            mounting=self._mounting(values), sensor_model=model,
            offset_keeper=self._offset_keeper, frame=frame,
            # rclpy keeps it within its range, +-180 deg.
            declination_rad=math.radians(values['declination_deg']))
        self._diag_time_s = time.monotonic()
        self._diag_thread_cpu_s = time.thread_time()

        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', reliable)
        self._device = None
        if self._source == 'topic':
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=values['input_queue_depth'],
                             reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)
            self._subscription(Imu, 'imu/data_raw', self.pipeline.take_cdr, qos)
            if values['magnetometer'] != 'none':
                # Its own subscription, at its own rate: the IMU stream never waits for it.
                self._subscription(MagneticField, 'imu/mag', self.pipeline.field.take_cdr, qos)
        else:
            self._open_device(values)
        shared = support.refuse_qos_overrides(self, qos_overrides, self._argv, CONFIG_NAME)
        self._ignored_parameters = ', '.join(filter(None, (self._ignored_parameters, shared)))

        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/zero_heading', self._on_zero_heading)
        self._calibrate_service = rclpy_adapter.DeferredService(
            self, Trigger, '~/calibrate', self._on_calibrate)
        self._level_service = rclpy_adapter.DeferredService(
            self, Trigger, '~/level', self._on_level)
        self._step_compiler = StepCompiler() if values['compiled_step'] else None
        self._filter_step = 'compiling' if self._step_compiler else 'python'
        self.create_timer(SERVICE_POLL_S, self._on_tick)
        self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'source {self._source}, estimator {settings.estimator.value}, kp {settings.kp}, '
            f'ki {settings.ki}, calibrating the gyro offset over {settings.calibration_time} s: '
            'keep the IMU still')

    def _publisher(self, msg_type, topic, qos):
        """Return the ``publish`` of a new publisher whose readers ``_readers[topic]`` counts.

        Converting and writing a message nobody reads costs about as much
        as the filter step; the matched event keeps the count without a
        middleware call per sample.
        """
        def on_matched(info):
            self._readers[topic] = info.current_count

        self._readers[topic] = 0
        return self._overridable_publisher(
            msg_type, topic, qos, event_callbacks=PublisherEventCallbacks(
                incompatible_qos=functools.partial(self._on_incompatible_qos, topic),
                matched=on_matched)).publish

    def _overridable_publisher(self, msg_type, topic, qos, **kwargs):
        """Return a new publisher whose QoS its ``qos_overrides`` parameters may change."""
        return support.create_overridable(self.create_publisher, msg_type, topic,
                                          qos_profile=qos, **kwargs)

    def _subscription(self, msg_type, topic, take_cdr, qos):
        """Subscribe ``take_cdr`` to ``topic``'s raw bytes; QoS overridable, mismatches counted."""
        support.create_overridable(
            self.create_subscription, msg_type, topic, take_cdr, qos_profile=qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=functools.partial(
                self._on_incompatible_qos, topic)))

    # -- parameters ------------------------------------------------------------------

    @classmethod
    def parameter_specs(cls):
        """Return the spec of every parameter the node declares, its own, the filter's, the chip's.

        The README table and the config file's comments are made from these
        (:mod:`imu_dcm_fusion.ros.param_docs`).
        """
        return NODE_SPECS + tuple(cls._filter_specs()) + tuple(cls._device_specs())

    @staticmethod
    def _filter_specs():
        return support.dataclass_specs(filter_settings.FilterSettings)

    @staticmethod
    def _device_specs():
        try:
            from imu_dcm_fusion.device.mpu6050_settings import Mpu6050Settings
        except ImportError:
            return []
        return support.dataclass_specs(Mpu6050Settings, prefix='mpu6050.', read_only=True)

    def _origin(self, name):
        return support.origin_note(name, self._argv, self.get_fully_qualified_name())

    def _declare(self, specs):
        values, self._ignored_parameters = support.declare_parameters(
            self, specs, self._argv, CONFIG_NAME)
        return values

    @staticmethod
    def _mounting(values):
        return mounting.Mounting(*(values[name] for name in MOUNTING_PARAMETERS))

    def _validate_parameters(self, params):
        # rclpy has already checked types, ranges and read-only; the filter
        # checks what its fields say together.
        changes = {p.name: p.value for p in params if p.name in self._filter_fields}
        if changes:
            try:
                self.pipeline.filter.settings.replace(**changes)
            except ValueError as error:
                return SetParametersResult(successful=False, reason=str(error))
        for p in params:
            if p.name == 'world_frame':
                try:
                    world_frame.parse(p.value)
                except ValueError as error:
                    return SetParametersResult(successful=False, reason=str(error))
        faults = [p.name for p in params if p.name in sources.SIM_FAULTS]
        if faults and (self._device is None or self._device.emulator is None):
            return SetParametersResult(successful=False, reason=', '.join(faults)
                                       + f' apply to source sim only (source is {self._source})')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params):
        flow = self.pipeline
        changes = {p.name: p.value for p in params if p.name in self._filter_fields}
        if changes:
            flow.set_filter_settings(flow.filter.settings.replace(**changes))
            self.get_logger().info('filter settings: ' + ', '.join(
                f'{k}={v}' for k, v in sorted(changes.items())))
        values = {p.name: p.value for p in params}
        if 'publish_decimation' in values:
            flow.decimation = values['publish_decimation']
        if 'time_jump_back_s' in values:
            flow.gate.jump_back_s = values['time_jump_back_s']
        if 'future_stamp_tolerance_s' in values:
            flow.publisher_clock.tolerance_s = values['future_stamp_tolerance_s']
            flow.publisher_clock.reset()
        if 'max_input_rate_hz' in values:
            flow.max_input_rate_hz = values['max_input_rate_hz']
        if 'recalibrate_on_reconnect' in values and self._device is not None:
            self._device.recalibrate_on_reconnect = values['recalibrate_on_reconnect']
        if any(name.startswith('mounting.') for name in values):
            flow.mounting = self._mounting({name: self.get_parameter(name).value
                                            for name in MOUNTING_PARAMETERS})
        if values.keys() & set(WORLD_FRAME_PARAMETERS):
            frame = world_frame.parse(self.get_parameter('world_frame').value)
            declination_rad = math.radians(self.get_parameter('declination_deg').value)
            flow.set_world_frame(frame, declination_rad)
            self.get_logger().info(f'output frame {frame.value}, declination '
                                   f'{math.degrees(declination_rad):g} deg')
        if self._device is not None and self._device.emulator is not None:
            self._device.apply_sim_faults(values)  # _validate_parameters refused them otherwise
        if values.keys() & {'tilt_stddev_rad', 'gyro_stddev_rad_s', 'accel_stddev_m_s2'}:
            flow.set_covariances(*(self.get_parameter(name).value for name in (
                'tilt_stddev_rad', 'gyro_stddev_rad_s', 'accel_stddev_m_s2')))

    def _open_device(self, values):
        self._device = sources.DeviceSource(
            self._source, values, self.pipeline, self.get_logger(),
            lambda: self.get_clock().now().nanoseconds, self._origin)
        limit_m_s2 = self._device.accel_limit_m_s2
        if values['accel_saturation_m_s2'] == 0.0:  # 0 = unknown: now it is known
            self.set_parameters([Parameter('accel_saturation_m_s2', value=limit_m_s2)])
            self.pipeline.set_filter_settings(self.pipeline.filter.settings.replace(
                accel_saturation_m_s2=limit_m_s2))
            self.get_logger().info(f'accel_saturation_m_s2 {limit_m_s2:.4f} '
                                   f'({stamps.FULL_SCALE_SHARE:g} of the accelerometer range)')
        self.create_timer(values['poll_period_s'], self._device.poll)
        if values['publish_raw']:
            self._outputs.raw = self._overridable_publisher(Imu, 'imu/data_raw',
                                                            QoSProfile(depth=10)).publish
        temperature_pub = self._overridable_publisher(Temperature, 'imu/temperature',
                                                      QoSProfile(depth=10))

        def publish_temperature(sec, nanosec, frame_id, temperature_c):
            msg = Temperature(temperature=float(temperature_c), variance=0.0)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.header.frame_id = frame_id
            temperature_pub.publish(msg)

        self._outputs.temperature = publish_temperature
        if self._device.magnetometer is not None or self._device.waiting:
            field = self.pipeline.field
            field.publish = self._overridable_publisher(MagneticField, 'imu/mag',
                                                        QoSProfile(depth=10)).publish
            if values['publish_raw']:
                field.publish_raw = self._overridable_publisher(
                    MagneticField, 'imu/mag_raw', QoSProfile(depth=10)).publish

    def _on_incompatible_qos(self, topic, info):
        self.pipeline.incompatible_qos[topic] += 1
        policy = QoSPolicyKind(info.last_policy_kind).name
        self.pipeline.warn('qos ' + topic, f'{topic}: a peer asks for a QoS this node does not '
                           f'offer or offers one it cannot take ({policy}): nothing flows '
                           'between them')

    # -- services --------------------------------------------------------------------

    def _on_reset(self, request, response):
        response.success = True
        response.message = self.pipeline.reset()
        return response

    def _on_zero_heading(self, request, response):
        response.success, response.message = self.pipeline.zero_heading()
        return response

    def _on_calibrate(self, request, reply):
        self.pipeline.request_calibration(
            lambda success, message: reply(Trigger.Response(success=success, message=message)))

    def _on_tick(self):
        """Take ~/calibrate and ~/level calls, answer the overdue; take a compiled step."""
        self._calibrate_service.take()
        self._level_service.take()
        self.pipeline.expire_calibrations()
        compiler = self._step_compiler
        if compiler is not None and compiler.done.is_set():
            self._step_compiler = None
            self._take_compiled_step(compiler)

    def _take_compiled_step(self, compiler):
        # Here, in a callback of the node's group, no sample is being filtered.
        if compiler.error is not None:
            self._filter_step = 'python (compiling failed)'
            self.get_logger().warn(f'the filter step could not be compiled ({compiler.error}): '
                                   'the Python step goes on')
        elif compiler.step is None:
            self._filter_step = 'python (numba not installed)'
        else:
            self.pipeline.filter.use_compiled_step(compiler.step)
            self._filter_step = 'compiled (numba)'
            self.get_logger().info(f'filter step compiled by numba in {compiler.seconds:.1f} s: '
                                   'running it from this sample on')

    def _on_level(self, request, reply):
        self.pipeline.request_level(
            lambda success, message: reply(Trigger.Response(success=success, message=message)),
            self._store_level, self.get_parameter('level_time_s').value)

    def _store_level(self, roll_deg, pitch_deg):
        """Keep what ~/level learnt in the parameters (``ros2 param dump`` saves it)."""
        self.set_parameters([Parameter('mounting.roll_deg', value=roll_deg),
                             Parameter('mounting.pitch_deg', value=pitch_deg)])

    # -- diagnostics -----------------------------------------------------------------

    def diagnostic_status(self):
        """Return the ``DiagnosticStatus`` of the period since the previous call.

        See :meth:`imu_dcm_fusion.ros.pipeline.SamplePipeline.report`; the CPU
        share is the calling thread's (the executor's, in :func:`main`).
        """
        now_s = time.monotonic()
        elapsed_s = now_s - self._diag_time_s
        self._diag_time_s = now_s
        thread_cpu_s = time.thread_time()
        thread_share = ((thread_cpu_s - self._diag_thread_cpu_s) / elapsed_s
                        if elapsed_s > 0.0 else 0.0)
        self._diag_thread_cpu_s = thread_cpu_s
        device_info = self._device.diagnostics() if self._device is not None else {}
        level, message, values = self.pipeline.report(
            elapsed_s, thread_share, device_info, topic_source=self._source == 'topic')
        values = {'source': self._source, 'filter step': self._filter_step, **values}
        if self._ignored_parameters:
            values['ignored parameters'] = self._ignored_parameters
        hardware_id = (self._device.where if self._device is not None
                       else self.pipeline.output_frame_id.decode('utf-8', 'replace'))
        return DiagnosticStatus(
            level=bytes([level]), name=f'{self.get_name()}: orientation filter',
            message=message, hardware_id=hardware_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    def _publish_diagnostics(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._diag_pub.publish(msg)

    # -- lifecycle -------------------------------------------------------------------

    @property
    def compiling(self):
        """Whether a thread of the node is inside numba (see :class:`StepCompiler`)."""
        return self._step_compiler is not None and self._step_compiler.busy

    def destroy_node(self):
        """Stop compiling; release the device, answer ~/calibrate calls, store the offset."""
        if self._step_compiler is not None:
            self._step_compiler.cancel()
        self.pipeline.expire_calibrations(message='node shutting down')
        self._calibrate_service.destroy()
        self._level_service.destroy()
        if self._device is not None:
            self._device.close()
        self._offset_keeper.save()
        return super().destroy_node()


def spin(node, executor=None):
    """Run the node until shutdown: :func:`main`'s loop, ``spin_once`` on the fastest executor.

    ``executor`` defaults to
    :func:`~imu_dcm_fusion.ros.rclpy_adapter.fastest_executor` (the
    ``EventsExecutor``, or the ``SingleThreadedExecutor`` where rclpy has
    none).  ``spin_once`` with a timeout: ``EventsExecutor.spin()``
    busy-waits and ignores SIGINT in rclpy 7.1, while ``spin_once`` sleeps
    until the next event.  Any other executor runs the node as well
    (docs/node.md).

    Parameters
    ----------
    node : ImuDcmFusionNode
    executor : rclpy.executors.Executor or None
        Shut down on return.

    """
    if executor is None:
        executor = rclpy_adapter.fastest_executor(node.context)
    executor.add_node(node)
    try:
        while rclpy.ok(context=node.context):
            try:
                executor.spin_once(timeout_sec=IDLE_SPIN_S)
            except Exception:  # rcl's RCLError is not public
                if rclpy.ok(context=node.context):
                    raise
                # Ctrl-C shut the context down while a callback was publishing: a
                # clean stop, not a failure.
    finally:
        executor.remove_node(node)
        executor.shutdown()


def run(make_node, logger_name, args=None, executor_type=None):
    """Start rclpy, make a node and :func:`spin` it until shutdown; return the exit code.

    The entry points of the package's nodes.  A :class:`StartupError`
    from ``make_node(argv)`` is logged as one ERROR line and its
    ``exit_code`` returned; Ctrl-C is a clean exit (0).

    Parameters
    ----------
    make_node : callable
        ``make_node(argv)`` returns the node; ``argv`` is the command line.
    logger_name : str
        The logger of the errors before and instead of the node.
    args : list of str or None
        The command line; None: ``sys.argv``.
    executor_type : type or None
        An rclpy executor class to spin the node with; None: :func:`spin`'s.

    """
    try:
        rclpy.init(args=args)
    except Exception as error:  # rcl's RCLError is not public; it means a bad command line
        rclpy.logging.get_logger(logger_name).error(f'bad command line: {error}')
        return EXIT_BAD_PARAMETERS
    node = None
    code = EXIT_OK
    try:
        node = make_node(sys.argv if args is None else args)
        spin(node, None if executor_type is None else executor_type(context=node.context))
    except StartupError as error:
        rclpy.logging.get_logger(logger_name).error(str(error))
        code = error.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # rcl's RCLError is not public
        if rclpy.ok():
            raise
        # Ctrl-C shut the context down while the node was being made: a clean stop.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if getattr(node, 'compiling', False):
        # No finalisation under a thread running LLVM: it can abort the process.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def main(args=None, executor_type=None):
    """Entry point of ``ros2 run imu_dcm_fusion imu_dcm_fusion_node``; return the exit code.

    ``executor_type``: an rclpy executor class instead of :func:`spin`'s.
    """
    return run(lambda argv: ImuDcmFusionNode(argv=argv), 'imu_dcm_fusion', args, executor_type)


if __name__ == '__main__':
    sys.exit(main())
