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

"""The wings of the package and the rules between them (docs/architecture.md).

Every import in every module, including those inside functions, is read
from the source and checked against :data:`ALLOWED`; a second check
imports every module outside ``ros`` in a fresh interpreter in which
rclpy and the message packages cannot be imported at all.
"""

import ast
from pathlib import Path
import subprocess
import sys

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'imu_dcm_fusion'
WINGS = ('core', 'device', 'calibration', 'offline', 'ros')
WING_PACKAGES = tuple(f'imu_dcm_fusion.{wing}' for wing in WINGS)
# Which wings each wing may import from; the package's top (cli, __main__) may import any.
ALLOWED = {
    'core': set(),
    'device': {'core'},
    'calibration': {'core'},
    'offline': {'core', 'device', 'calibration'},
    'ros': {'core', 'device', 'calibration', 'offline'},
}
# ROS client library and generated message packages: only ros may import them.
ROS_PACKAGES = ('rclpy', 'rosidl_runtime_py', 'rcl_interfaces', 'builtin_interfaces',
                'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs', 'std_msgs', 'std_srvs')


def wing_of(module):
    """Return the wing of a dotted ``imu_dcm_fusion`` module name, or None for the top."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 and parts[1] in WINGS else None


def modules():
    """Yield ``(dotted name, path)`` of every module of the package."""
    for path in sorted(PACKAGE.rglob('*.py')):
        parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        yield '.'.join(parts), path


def imports_of(path):
    """Yield ``(line, imported module)`` for every import statement in a file."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # `from imu_dcm_fusion.ros import node` imports the module imu_dcm_fusion.ros.node
            if node.module == 'imu_dcm_fusion' or node.module in WING_PACKAGES:
                for alias in node.names:
                    yield node.lineno, f'{node.module}.{alias.name}'
            else:
                yield node.lineno, node.module


def forbidden_imports(module, path):
    """Return the imports of one module that break the rules, as messages."""
    wing = wing_of(module)
    problems = []
    for line, imported in imports_of(path):
        where = f'{path.name}:{line}'
        top = imported.split('.')[0]
        if top in ROS_PACKAGES and wing != 'ros' and wing is not None:
            problems.append(f'{where}: {module} ({wing}) imports {imported}: only ros may')
        if top == 'imu_dcm_fusion' and wing is not None:
            target = wing_of(imported)
            if target is None and imported != 'imu_dcm_fusion':
                problems.append(f'{where}: {module} ({wing}) imports {imported}, '
                                'a module of the top, not of a wing')
            elif target is not None and target != wing and target not in ALLOWED[wing]:
                may = (f'may import only {", ".join(sorted(ALLOWED[wing]))}' if ALLOWED[wing]
                       else 'imports no other wing')
                problems.append(f'{where}: {module} ({wing}) imports {imported} ({target}); '
                                f'{wing} {may}')
    return problems


def test_every_module_lives_in_a_wing_or_is_the_command_line_front():
    top = sorted(name for name, _ in modules() if wing_of(name) is None)
    assert top == ['imu_dcm_fusion', 'imu_dcm_fusion.__main__', 'imu_dcm_fusion.cli']
    for wing in WINGS:
        init = PACKAGE / wing / '__init__.py'
        docstring = ast.get_docstring(ast.parse(init.read_text()))
        assert docstring, f'{init} says nothing of what the wing is for'


@pytest.mark.parametrize('module, path', list(modules()), ids=[name for name, _ in modules()])
def test_imports_follow_the_rules_between_wings(module, path):
    problems = forbidden_imports(module, path)
    assert not problems, problems[0]


def test_the_rule_check_names_a_forbidden_import(tmp_path):
    """The check itself: a core module importing the node and rclpy is named, line and all."""
    sneaky = tmp_path / 'sneaky.py'
    sneaky.write_text('import math\n\n\ndef f():\n    from imu_dcm_fusion.ros import node\n'
                      '    import rclpy.node\n    return node, rclpy, math\n')
    problems = forbidden_imports('imu_dcm_fusion.core.sneaky', sneaky)
    assert len(problems) == 2
    assert problems[0].startswith(
        'sneaky.py:5: imu_dcm_fusion.core.sneaky (core) imports imu_dcm_fusion.ros.node (ros)')
    assert 'imports rclpy.node: only ros may' in problems[1]
    assert not forbidden_imports('imu_dcm_fusion.ros.sneaky', sneaky)


BLOCK_ROS = f'''
import importlib, sys
class NoRos:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {ROS_PACKAGES!r}:
            raise ImportError(name + ' is made unimportable by this test')
sys.meta_path.insert(0, NoRos())
for name in sys.argv[1:]:
    importlib.import_module(name)
    print('imported', name)
'''


def test_every_module_outside_ros_imports_without_rclpy():
    names = [name for name, _ in modules()
             if wing_of(name) != 'ros' and not name.endswith('__main__')]
    done = subprocess.run([sys.executable, '-c', BLOCK_ROS, *names], capture_output=True,
                          text=True, cwd=PACKAGE.parent, timeout=600)
    assert done.returncode == 0, done.stderr.strip().splitlines()[-1]
    assert done.stdout.count('imported') == len(names)


def test_no_module_imports_numba_until_a_compiled_path_is_asked_for():
    """Importing numba costs a node a second of its start and memory, also for the Python step."""
    names = [name for name, _ in modules() if not name.endswith('__main__')]
    code = ('import importlib, sys\n'
            'for name in sys.argv[1:]:\n'
            '    importlib.import_module(name)\n'
            'print(sorted(m for m in sys.modules if m.split(".")[0] == "numba"))\n')
    done = subprocess.run([sys.executable, '-c', code, *names], capture_output=True, text=True,
                          cwd=PACKAGE.parent, timeout=600)
    assert done.returncode == 0, done.stderr.strip().splitlines()[-1]
    assert done.stdout.strip() == '[]'
