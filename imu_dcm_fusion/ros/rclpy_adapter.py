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

"""All the node takes from rclpy beyond its stable public API, in one place.

Three things, each for a reason the public API cannot meet in rclpy 7.1
(Jazzy); ``test/test_rclpy_adapter.py`` runs them against the installed
rclpy, so the first release that changes them fails there, not in the field:

- :class:`DeferredService`, a service whose reply is sent later, built on
  the rcl service handle (``rclpy.impl``, private).  The public way, a
  coroutine callback awaiting a future, works under rclpy's own executors
  but not under the ``EventsExecutor``, which sends what the callback
  returns at once (a coroutine: ``TypeError``).
- :func:`fastest_executor`, the ``EventsExecutor`` of ``rclpy.experimental``
  (about half the node's CPU per message of the ``SingleThreadedExecutor``:
  docs/benchmarks.md), or the stable ``SingleThreadedExecutor`` where this
  rclpy has none.
- :class:`QuietAtShutdown`, a node whose timer and subscription callbacks
  return quietly once its context is shut down.  Ctrl-C shuts the context
  down while the executor may still hold a due timer; the timer's publish
  then fails (``publisher's context is invalid``), and the
  ``EventsExecutor`` logs that as FATAL with a traceback instead of
  raising it from ``spin_once``, where :func:`~imu_dcm_fusion.ros.node.spin`
  would take it for the clean stop it is.  A Ctrl-C whose
  ``KeyboardInterrupt`` lands inside a callback is logged as FATAL by that
  executor too (with an empty message); the callback shuts the context
  down instead, the stop Ctrl-C asks for.
"""

import functools

from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import qos_profile_services_default
from rclpy.service import Service
from rclpy.type_support import check_is_valid_srv_type


def fastest_executor(context):
    """Return the ``EventsExecutor`` for ``context``, or a ``SingleThreadedExecutor`` without it.

    Parameters
    ----------
    context : rclpy.context.Context

    Returns
    -------
    rclpy.executors.Executor

    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def quiet_after_shutdown(context, callback):
    """Wrap an executor callback: a no-op once ``context`` is shut down, a failure then quiet.

    A ``KeyboardInterrupt`` raised while the callback runs (Ctrl-C) shuts
    ``context`` down and returns: every spin loop on it then ends, as with
    rclpy's own SIGINT handler (which shuts the context down as well), and
    with it turned off alike.

    Parameters
    ----------
    context : rclpy.context.Context
    callback : callable

    Returns
    -------
    callable
        Returns what ``callback`` returns, or None after the shutdown.

    """
    @functools.wraps(callback)
    def guarded(*args):
        if not context.ok():
            return None
        try:
            return callback(*args)
        except KeyboardInterrupt:
            # Raised on, it would reach spin_once, but the EventsExecutor logs it first.
            context.try_shutdown()
            return None
        except Exception:  # rcl's RCLError is not public
            if context.ok():
                raise
            return None  # the shutdown came while the callback ran
    return guarded


class QuietAtShutdown:
    """Mixin for a :class:`rclpy.node.Node`: its timers and subscriptions stop quietly at shutdown.

    Put before ``Node`` among the bases; every callback given to
    ``create_timer`` and ``create_subscription`` is wrapped by
    :func:`quiet_after_shutdown` with the node's context.
    """

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        """Create a timer as ``Node.create_timer`` does, its callback quiet after shutdown."""
        return super().create_timer(
            timer_period_sec, quiet_after_shutdown(self.context, callback), *args, **kwargs)

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        """Create a subscription as ``Node.create_subscription`` does, quiet after shutdown."""
        return super().create_subscription(
            msg_type, topic, quiet_after_shutdown(self.context, callback), *args, **kwargs)


class DeferredService:
    """A service whose requests the node takes on a timer and answers when it has the answer.

    Executors never see it: :meth:`take`, called from one of the node's
    timers (so under any executor), hands each request to
    ``on_request`` with a ``reply(response)`` to call later.  A request that
    waits for something (a calibration window) thus blocks no thread,
    needs no second node, and works where coroutine callbacks do not (the
    ``EventsExecutor``).  It builds on the same rcl service handle as
    :meth:`rclpy.node.Node.create_service`; the name is expanded and
    remapped by rcl as for any service of the node.

    Parameters
    ----------
    node : rclpy.node.Node
    srv_type : type
    name : str
    on_request : callable
        ``on_request(request, reply)``.

    """

    def __init__(self, node, srv_type, name, on_request):
        check_is_valid_srv_type(srv_type)  # loads its type support, as create_service does
        self._srv_type = srv_type
        with node.handle:
            impl = _rclpy.Service(node.handle, srv_type, name,
                                  qos_profile_services_default.get_c_qos_profile())
        self._service = Service(impl, srv_type, name, None, node.default_callback_group,
                                qos_profile_services_default)
        self._on_request = on_request

    def take(self):
        """Hand every waiting request to ``on_request``."""
        while True:
            with self._service.handle:
                taken = self._service.handle.service_take_request(self._srv_type.Request)
            if taken is None or taken[1] is None:
                return
            request, header = taken
            self._on_request(request, functools.partial(self._service.send_response,
                                                        header=header))

    def destroy(self):
        """Release the service."""
        self._service.destroy()
