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

"""Style checks of the ament_python template: flake8 and pep257 over the package."""

import pytest
from ament_flake8.main import main_with_errors
from ament_pep257.main import main

from conftest import REPO_ROOT

PACKAGE_PATHS = [str(REPO_ROOT / name) for name in ('imu_dcm_fusion', 'launch', 'setup.py')
                 if (REPO_ROOT / name).exists()]
TEST_PATHS = [str(REPO_ROOT / name) for name in ('test', 'benchmarks')]
# The package's docstrings are NumPy style (summary on the first line);
# tests and benchmark scripts need no docstring on every function.
NUMPY_CONVENTION = ['--convention', 'numpy']
TEST_IGNORES = ['--add-ignore', 'D100', 'D101', 'D102', 'D103', 'D104', 'D105', 'D106']


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(
        argv=['--config', str(REPO_ROOT / '.flake8')] + PACKAGE_PATHS + TEST_PATHS)
    assert rc == 0, 'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257_package():
    assert main(argv=NUMPY_CONVENTION + PACKAGE_PATHS) == 0, 'Found code style errors / warnings'


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257_tests():
    assert main(argv=TEST_PATHS + NUMPY_CONVENTION + TEST_IGNORES) == 0, \
        'Found code style errors / warnings'
