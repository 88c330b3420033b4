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

"""ROS 2 parameter files without ROS: the node sections and their parameters by dotted name.

The node reads the files it is started with (to say where a value came
from) and the offline tools read the file of ``--params-file``; both see a
file as rcl does, ``node_key: {ros__parameters: {nested maps}}``.
"""


def node_sections(tree):
    """Yield ``(node_key, {dotted name: value})`` for each section with ``ros__parameters``.

    Parameters
    ----------
    tree : object
        A parameter file as ``yaml.safe_load`` returns it; anything that is
        not a map of node sections yields nothing.

    """
    for key, node in tree.items() if isinstance(tree, dict) else ():
        ros = node.get('ros__parameters') if isinstance(node, dict) else None
        if isinstance(ros, dict):
            yield str(key), dict(_flatten(ros))


def _flatten(tree, prefix=''):
    for key, value in tree.items():
        if isinstance(value, dict):
            yield from _flatten(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}', value
