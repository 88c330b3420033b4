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

"""qos_overrides parameters: the nodes' publishers and subscriptions take them, typos are refused.

The nodes run in this process; the oracle is what the middleware reports of
their endpoints (``get_publishers_info_by_topic``, what a peer's discovery
sees) and each endpoint's own profile, against the profiles the node makes
without overrides.
"""

import os

import pytest

rclpy = pytest.importorskip('rclpy')

BASE_ARGS = ('-p', 'sim.motion:=static', '-p', 'compiled_step:=false')


@pytest.fixture(autouse=True)
def ros_home(monkeypatch, tmp_path):
    """Give the nodes made here a temporary ROS_HOME: their state file is not ~/.ros."""
    monkeypatch.setenv('ROS_HOME', str(tmp_path / 'ros_home'))


@pytest.fixture
def make_node(domain_id):
    """Return ``make(*ros_args, node_class=...)``: a node in its own context, destroyed after."""
    from imu_dcm_fusion.ros.node import ImuDcmFusionNode
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    made = []

    def make(*args, node_class=ImuDcmFusionNode):
        base = BASE_ARGS if node_class is ImuDcmFusionNode else ()
        argv = ['embedded', '--ros-args', *base, *args]
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain_id, args=argv)
        made.append(context)
        node = node_class(context=context, argv=argv)
        made.append(node)
        return node

    yield make
    for item in reversed(made):
        if isinstance(item, rclpy.Context):
            item.try_shutdown()
        else:
            item.destroy_node()


def own(endpoints, topic):
    (found,) = [e for e in endpoints if e.topic_name == topic]
    return found.qos_profile


def seen(node, topic, kind='publishers'):
    infos = getattr(node, f'get_{kind}_info_by_topic')(topic)
    (info,) = [i for i in infos if i.node_name == node.get_name()]
    return info.qos_profile


def test_publisher_overrides_change_the_profile_peers_see_and_no_other(make_node):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    plain = make_node('-r', '__node:=plain')
    default = own(plain.publishers, '/imu/data')
    assert (default.reliability, default.depth) == (ReliabilityPolicy.RELIABLE, 10)
    node = make_node('-p', 'qos_overrides./imu/data.publisher.reliability:=best_effort',
                     '-p', 'qos_overrides./imu/data.publisher.depth:=50',
                     '-p', 'qos_overrides./imu/data.publisher.durability:=transient_local',
                     '-p', 'qos_overrides./imu/data_raw.publisher.depth:=200')
    assert node.get_parameter('qos_overrides./imu/data.publisher.depth').value == 50
    peers = seen(node, '/imu/data')
    assert peers.reliability == ReliabilityPolicy.BEST_EFFORT
    assert peers.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert own(node.publishers, '/imu/data').depth == 50
    assert own(node.publishers, '/imu/data_raw').depth == 200
    # The profile imu/data was made from is not the one the others get.
    for topic in ('/imu/rpy', '/diagnostics'):
        assert own(node.publishers, topic) == own(plain.publishers, topic), topic
        assert seen(node, topic).reliability == ReliabilityPolicy.RELIABLE
    # rclpy declares them read-only, described, as for any endpoint that takes them.
    descriptor = node.describe_parameter('qos_overrides./imu/data.publisher.depth')
    assert descriptor.read_only and '/imu/data' in descriptor.description
    assert node.has_parameter('qos_overrides./imu/rpy.publisher.history')


def test_the_input_subscriptions_take_theirs_from_a_parameter_file(make_node, tmp_path):
    import yaml
    from rclpy.qos import ReliabilityPolicy
    path = tmp_path / 'qos.yaml'
    path.write_text(yaml.safe_dump({'imu_dcm_fusion': {'ros__parameters': {
        'source': 'topic',
        'qos_overrides': {'/imu/data_raw': {'subscription': {'reliability': 'reliable',
                                                             'depth': 5}},
                          '/imu/mag': {'subscription': {'depth': 7}}}}}}))
    node = make_node('--params-file', str(path))
    assert seen(node, '/imu/data_raw', 'subscriptions').reliability \
        == ReliabilityPolicy.RELIABLE
    assert own(node.subscriptions, '/imu/data_raw').depth == 5
    mag = own(node.subscriptions, '/imu/mag')
    assert (mag.depth, mag.reliability) == (7, ReliabilityPolicy.BEST_EFFORT)


def test_the_joint_node_takes_them(make_node):
    from imu_dcm_fusion.ros.joint_node import JointAnglesNode
    node = make_node('-p', 'qos_overrides./joint_states.publisher.depth:=3',
                     '-p', 'qos_overrides./proximal/imu/data.subscription.depth:=4',
                     node_class=JointAnglesNode)
    assert own(node.publishers, '/joint_states').depth == 3
    assert own(node.publishers, '/joint/orientation').depth == 10
    assert own(node.subscriptions, '/proximal/imu/data').depth == 4


@pytest.mark.parametrize('name', [
    'qos_overrides./imu/dta.publisher.depth',          # a typo in the topic
    'qos_overrides./imu/data.subscription.depth',      # the node only publishes it
    'qos_overrides./body/imu/data.publisher.depth',    # not published without body_frame_id
    'qos_overrides./imu/data.publisher.lifespan',      # not a policy the node takes
])
def test_an_override_no_endpoint_takes_is_refused(make_node, name):
    from imu_dcm_fusion.ros.sources import EXIT_BAD_PARAMETERS, StartupError
    with pytest.raises(StartupError, match=name.replace('.', r'\.')) as error:
        make_node('-p', f'{name}:=5')
    assert error.value.exit_code == EXIT_BAD_PARAMETERS
    assert '-p' in str(error.value)


@pytest.mark.parametrize('value, words', [
    ('reliability:=bogus', 'bogus'),
    ('depth:=abc', "expecting type 'INTEGER'"),
    ('depth:=-3', 'imu/data'),
])
def test_a_bad_override_value_is_refused(make_node, value, words):
    from imu_dcm_fusion.ros.sources import EXIT_BAD_PARAMETERS, StartupError
    with pytest.raises(StartupError, match='bad qos_overrides for imu/data') as error:
        make_node('-p', f'qos_overrides./imu/data.publisher.{value}')
    assert error.value.exit_code == EXIT_BAD_PARAMETERS
    assert words in str(error.value)


def test_one_from_a_section_for_all_nodes_is_warned_of(make_node, tmp_path):
    import yaml
    path = tmp_path / 'all.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
        'qos_overrides': {'/other/topic': {'publisher': {'depth': 5}}}}}}))
    node = make_node('--params-file', str(path))
    values = {kv.key: kv.value for kv in node.diagnostic_status().values}
    assert values['ignored parameters'] == 'qos_overrides./other/topic.publisher.depth'
    assert not node.has_parameter('qos_overrides./other/topic.publisher.depth')
