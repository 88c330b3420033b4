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

"""What is installed declares what it needs: package.xml against the imports, the launch file.

No ROS needed: the sources are read as text (``ast``).
"""

import ast
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
INSTALLED = sorted((REPO_ROOT / 'imu_dcm_fusion').glob('*.py')) + sorted(
    (REPO_ROOT / 'launch').glob('*.py'))
# Python modules whose rosdep key is not the module's name.
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'smbus2': 'python3-smbus2', 'yaml': 'python3-yaml'}
# Imported inside the function that needs them (offline tools); pinned in requirements-tools.txt.
OPTIONAL = {'rosbags', 'matplotlib', 'numba'}


def imports(path, top_level_only):
    """Return the top-level package names ``path`` imports (module level, or anywhere)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    names = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - {'imu_dcm_fusion'}


def exec_depends():
    root = ElementTree.parse(REPO_ROOT / 'package.xml').getroot()
    return {e.text for e in root if e.tag in ('exec_depend', 'depend')}


def test_every_import_of_the_installed_code_is_a_run_dependency():
    needed = set().union(*(imports(path, top_level_only=False) for path in INSTALLED))
    declared = exec_depends()
    missing = sorted(ROSDEP_KEYS.get(name, name) for name in needed - OPTIONAL
                     if ROSDEP_KEYS.get(name, name) not in declared)
    assert not missing, f'imported but not in package.xml: {missing}'
    for name in ('launch', 'launch_ros', 'ament_index_python'):
        assert name in declared
    optional = (REPO_ROOT / 'requirements-tools.txt').read_text()
    for name in needed & OPTIONAL:
        assert f'{name}==' in optional, name
        assert not any(name in imports(path, top_level_only=True) for path in INSTALLED), (
            f'{name} is optional: import it where it is used')


def test_the_launch_file_takes_namespace_and_name():
    tree = ast.parse((REPO_ROOT / 'launch' / 'imu_dcm_fusion.launch.py').read_text())
    declared = {node.args[0].value for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, 'id', None) == 'DeclareLaunchArgument'}
    assert {'source', 'namespace', 'name'} <= declared
    node_calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
                  and getattr(node.func, 'id', None) == 'Node']
    assert len(node_calls) == 1
    keywords = {k.arg: k.value for k in node_calls[0].keywords}
    for keyword, argument in (('name', 'name'), ('namespace', 'namespace')):
        value = keywords[keyword]
        assert isinstance(value, ast.Call) and value.func.id == 'LaunchConfiguration'
        assert value.args[0].value == argument
