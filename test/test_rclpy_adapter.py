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

"""The rclpy the node is installed with still does what ``ros/rclpy_adapter.py`` relies on.

The adapter holds the node's only uses of rclpy beyond its stable API; these
tests run them against the installed rclpy, so that the first release that
changes them fails here.  One test says why the adapter is still needed:
when it fails, the ``EventsExecutor`` runs coroutine service callbacks and
:class:`~imu_dcm_fusion.ros.rclpy_adapter.DeferredService` can give way to
an ``async`` callback awaiting a future.
"""

import sys

import pytest

import node_harness as harness

rclpy = pytest.importorskip('rclpy')

ANSWER_AFTER_TICKS = 5


def executors():
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from imu_dcm_fusion.ros import rclpy_adapter
    return {'fastest': rclpy_adapter.fastest_executor,
            'SingleThreadedExecutor': lambda context: SingleThreadedExecutor(context=context),
            'MultiThreadedExecutor': lambda context: MultiThreadedExecutor(context=context)}


@pytest.fixture
def context(domain_id):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    yield context
    context.try_shutdown()


def spin_until(executor, predicate, timeout_s=30.0):
    harness.wait_for(lambda: executor.spin_once(timeout_sec=0.01) or predicate(), timeout_s,
                     'the answer')


@pytest.mark.parametrize('executor_name', list(executors()))
def test_a_deferred_service_answers_when_its_timer_says(context, executor_name):
    """A request taken on a timer, answered five ticks later, reaches the client."""
    from std_srvs.srv import Trigger
    from imu_dcm_fusion.ros import rclpy_adapter
    node = rclpy.create_node('deferring', context=context)
    waiting, ticks = [], [0]

    def on_request(request, reply):
        waiting.append((ticks[0], reply))
    service = rclpy_adapter.DeferredService(node, Trigger, '~/later', on_request)

    def tick():
        ticks[0] += 1
        service.take()
        for taken_at, reply in [w for w in waiting if ticks[0] - w[0] >= ANSWER_AFTER_TICKS]:
            waiting.remove((taken_at, reply))
            reply(Trigger.Response(success=True, message=f'taken {taken_at}, sent {ticks[0]}'))
    node.create_timer(0.02, tick)
    client = node.create_client(Trigger, '/deferring/later')
    executor = executors()[executor_name](context)
    executor.add_node(node)
    try:
        spin_until(executor, client.service_is_ready)
        future = client.call_async(Trigger.Request())
        spin_until(executor, future.done)
        taken, sent = (int(word.strip(',')) for word in future.result().message.split()[1::2])
        assert future.result().success and sent - taken == ANSWER_AFTER_TICKS
        assert not waiting
    finally:
        executor.shutdown()
        service.destroy()
        node.destroy_node()


def test_the_events_executor_still_cannot_run_a_coroutine_service(context):
    """Why DeferredService exists: the EventsExecutor sends what the callback returns at once."""
    pytest.importorskip('rclpy.experimental')
    from rclpy.experimental import EventsExecutor
    from std_srvs.srv import Trigger
    node = rclpy.create_node('coroutine', context=context)

    async def answer(request, response):
        response.success = True
        return response
    node.create_service(Trigger, '~/now', answer)
    client = node.create_client(Trigger, '/coroutine/now')
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    try:
        spin_until(executor, client.service_is_ready)
        future = client.call_async(Trigger.Request())
        with pytest.raises(TypeError):
            spin_until(executor, future.done)
    finally:
        executor.shutdown()
        node.destroy_node()


@pytest.mark.parametrize('executor_name', ['SingleThreadedExecutor', 'MultiThreadedExecutor'])
def test_rclpys_own_executors_run_the_public_way(context, executor_name):
    """An async callback awaiting a future a timer completes: what replaces the adapter."""
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.task import Future
    from std_srvs.srv import Trigger
    node = rclpy.create_node('awaiting', context=context)
    waiting, ticks = [], [0]

    async def answer(request, response):
        future = Future()
        waiting.append(future)
        response.message = await future
        response.success = True
        return response
    # A pending coroutine holds its callback group: the timer must not share it.
    node.create_service(Trigger, '~/later', answer, callback_group=ReentrantCallbackGroup())

    def tick():
        ticks[0] += 1
        if ticks[0] % ANSWER_AFTER_TICKS == 0:
            while waiting:
                waiting.pop().set_result(f'answered at tick {ticks[0]}')
    node.create_timer(0.02, tick)
    client = node.create_client(Trigger, '/awaiting/later')
    executor = executors()[executor_name](context)
    executor.add_node(node)
    try:
        spin_until(executor, client.service_is_ready)
        future = client.call_async(Trigger.Request())
        spin_until(executor, future.done)
        assert future.result().success and future.result().message.startswith('answered at')
    finally:
        executor.shutdown()
        node.destroy_node()


def test_without_the_events_executor_the_stable_one_runs(context, monkeypatch):
    from rclpy.executors import SingleThreadedExecutor
    from imu_dcm_fusion.ros import rclpy_adapter
    monkeypatch.setitem(sys.modules, 'rclpy.experimental', None)  # import fails
    executor = rclpy_adapter.fastest_executor(context)
    assert type(executor) is SingleThreadedExecutor
    executor.shutdown()


def test_rclpys_own_parameters_are_all_it_declares(context):
    """A node given no override lists only what rclpy declares itself."""
    from imu_dcm_fusion.ros import node_support
    node = rclpy.create_node('bare', context=context,
                             automatically_declare_parameters_from_overrides=True)
    try:
        assert node_support.overridden_names(node) == set()
        assert node_support.RCLPY_OWN_PARAMETERS <= set(node.list_parameters([], 0).names)
    finally:
        node.destroy_node()


def quiet_node(name, context):
    """Return a bare node with the adapter's quiet callbacks."""
    from rclpy.node import Node
    from imu_dcm_fusion.ros import rclpy_adapter

    class QuietNode(rclpy_adapter.QuietAtShutdown, Node):
        pass
    return QuietNode(name, context=context)


def test_a_quiet_node_raises_before_the_shutdown_and_not_after(context):
    """A publish that fails while the context is up is a fault; after its shutdown it is not."""
    from std_msgs.msg import Empty
    node = quiet_node('quiet', context)
    publisher = node.create_publisher(Empty, 'ticks', 1)
    ticks = []

    def tick(message=None):
        ticks.append(message)
        publisher.publish(message if message is not None else 'not an Empty')

    def shut_down_then_publish():
        context.try_shutdown()  # Ctrl-C while a callback runs
        tick(Empty())
    timer = node.create_timer(1.0, tick)
    subscription = node.create_subscription(Empty, 'ticks_in', tick, 1)
    racing = node.create_timer(1.0, shut_down_then_publish)
    try:
        with pytest.raises(TypeError):
            timer.callback()
        subscription.callback(Empty())
        assert racing.callback() is None and not context.ok()
        assert len(ticks) == 3
        assert timer.callback() is None and subscription.callback(Empty()) is None
        assert len(ticks) == 3  # neither ran
    finally:
        node.destroy_node()


@pytest.mark.parametrize('executor_name', list(executors()))
def test_ctrl_c_inside_a_callback_stops_the_spin_without_a_fatal_log(
        context, executor_name, capfd):
    """A KeyboardInterrupt in a timer shuts the context down; no executor logs it as FATAL."""
    from imu_dcm_fusion.ros import node as node_module
    node = quiet_node('interrupted', context)
    calls = []

    def tick():
        calls.append(None)
        if len(calls) == 3:
            raise KeyboardInterrupt  # as Python raises it at Ctrl-C
        if len(calls) == 100:
            context.try_shutdown()  # the interrupt did not stop the spin: end the test
    node.create_timer(0.01, tick)
    try:
        node_module.spin(node, executors()[executor_name](context))
    except KeyboardInterrupt:  # let through, it would stop the whole test run
        pytest.fail('the KeyboardInterrupt reached spin_once')
    finally:
        node.destroy_node()
    assert len(calls) == 3 and not context.ok()
    assert 'FATAL' not in capfd.readouterr().err
