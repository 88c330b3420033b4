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

"""The node's reading of ``--params-file`` and ``-p`` against rcl's own, for every form.

rcl is the oracle: a plain rclpy node is created with the command line and
the overrides rcl hands it are compared with what
:mod:`imu_dcm_fusion.ros.node_support` says reaches that node.
"""

import itertools

import pytest

from imu_dcm_fusion.ros import node_support as support

rclpy = pytest.importorskip('rclpy')

# Section keys as users write them, each holding a parameter named after it.
KEYS = ('/**', '/*', '**', '*', 'imu_dcm_fusion', '/imu_dcm_fusion', 'front_imu',
        '/robot/front_imu', '/robot/*', '/**/front_imu', '/*/front_imu', '/robot/**',
        '/**/robot/**', '/other', 'robot/front_imu')
# rcl takes a plain node name before the parameter's (no namespace, no wildcard).
CLI = ('-p', 'cli_plain:=1', '-p', 'front_imu:cli_named:=1', '--param', 'imu:cli_imu:=1',
       '-p', 'other:cli_other:=1', '-p', 'front_imu:cli.dotted:=1')
NODES = (('imu_dcm_fusion', ''), ('front_imu', '/robot'), ('front_imu', ''),
         ('imu', '/a/b'))


def param_name(key):
    return 'p_' + ''.join(c if c.isalnum() else '_' for c in key) + f'_{KEYS.index(key)}'


@pytest.fixture(scope='module')
def params_file(tmp_path_factory):
    import yaml
    path = tmp_path_factory.mktemp('params') / 'sections.yaml'
    path.write_text(yaml.safe_dump({key: {'ros__parameters': {param_name(key): 1}}
                                    for key in KEYS}))
    return path


def rcl_overrides(argv, name, namespace):
    context = rclpy.Context()
    rclpy.init(context=context, args=argv, domain_id=0)
    try:
        node = rclpy.create_node(name, namespace=namespace, context=context,
                                 start_parameter_services=False, enable_rosout=False,
                                 automatically_declare_parameters_from_overrides=True)
        try:
            return support.overridden_names(node)
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.parametrize('name, namespace', NODES)
def test_sections_and_p_reach_the_nodes_rcl_says(params_file, name, namespace):
    argv = ['node', '--ros-args', '--params-file', str(params_file), *CLI]
    fqn = (namespace.rstrip('/') + '/' + name) if namespace else '/' + name
    ours = {param_name(key) for key in KEYS if support.node_key_matches(key, fqn)}
    ours |= {n for key, n, _ in support.ros_args(argv)[1]
             if key is None or support.node_key_matches(key, fqn)}
    assert ours == rcl_overrides(argv, name, namespace), fqn


def test_origins_and_shared_sections(tmp_path):
    import yaml
    first, second = tmp_path / 'first.yaml', tmp_path / 'second.yaml'
    first.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'kp': 1.0, 'shared': 1}},
                                     '/other': {'ros__parameters': {'ki': 1.0}}}))
    second.write_text(yaml.safe_dump({'front_imu': {'ros__parameters': {'kp': 2.0}},
                                      '/robot/front_imu': {'ros__parameters': {'typo': 1}}}))
    argv = ['node', '--ros-args', '--params-file', str(first), '--', '--ros-args',
            '--params-file', str(second), '-p', 'other:ki:=3.0', '-p', 'front_imu:kd:=1.0']
    assert support.parameter_origin('kp', argv, '/front_imu') == f'--params-file {second}'
    assert support.parameter_origin('kp', argv, '/robot/front_imu') == f'--params-file {first}'
    assert support.parameter_origin('ki', argv, '/front_imu') == ''  # for another node
    assert support.parameter_origin('kd', argv, '/front_imu') == '-p front_imu:kd:=1.0'
    assert support.set_only_for_all_nodes('shared', argv, '/front_imu')
    assert not support.set_only_for_all_nodes('typo', argv, '/robot/front_imu')
    assert not support.set_only_for_all_nodes('kd', argv, '/front_imu')
    assert not support.set_only_for_all_nodes('absent', argv, '/front_imu')


def test_every_documented_wildcard_form():
    cases = {('/**', '/a'): True, ('/**', '/a/b/c'): True, ('/*', '/a'): True,
             ('/*', '/a/b'): False, ('/**/c', '/c'): True, ('/**/c', '/a/b/c'): True,
             ('/a/*/c', '/a/b/c'): True, ('/a/*/c', '/a/c'): False, ('c', '/c'): True,
             ('c', '/a/c'): False, ('/a/b*', '/a/bc'): False, ('/a/**', '/a'): True}
    for (key, fqn), expected in cases.items():
        assert support.node_key_matches(key, fqn) is expected, (key, fqn)
    for key, fqn in itertools.product(('/**', '/*', 'x'), ('/x', '/y/x')):
        support.node_key_matches(key, fqn)  # every combination answers, none raises
