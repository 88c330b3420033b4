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

"""Shared fixtures: where the real recordings are, and whether they must be there."""

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent


def data_dir():
    """Return the shared data folder: $IMU_DCM_FUSION_DATA or ../shared/data."""
    return Path(os.environ.get('IMU_DCM_FUSION_DATA', REPO_ROOT.parent / 'shared' / 'data'))


def require_data(relative):
    """Return a path under the data folder, or skip (fail under CI) when it is missing.

    A fresh clone has no ``../shared/data``; CI sets
    ``IMU_DCM_FUSION_REQUIRE_DATA=1`` so that missing data is an error
    there rather than a silent skip.
    """
    path = data_dir() / relative
    if not path.exists():
        message = f'real recordings not found at {path} (set IMU_DCM_FUSION_DATA)'
        if os.environ.get('IMU_DCM_FUSION_REQUIRE_DATA') == '1':
            pytest.fail(message + '; IMU_DCM_FUSION_REQUIRE_DATA=1 makes this an error')
        pytest.skip(message)
    return path


@pytest.fixture(scope='session')
def broad_files():
    """Return the BROAD trial CSVs, sorted by name."""
    files = sorted(require_data('broad').glob('*.csv.gz'))
    if not files:
        pytest.fail(f'no *.csv.gz in {data_dir() / "broad"}')
    return files


@pytest.fixture(scope='session')
def broad_recordings(broad_files):
    """Return the BROAD trials, read once per test session."""
    from imu_dcm_fusion.offline import recording_csv
    return [recording_csv.read_csv(path) for path in broad_files]


# -- fixtures of the tests that run the installed node (test_node*.py) -------------


@pytest.fixture(scope='session')
def install(tmp_path_factory):
    """Return the install prefix of the package, built once per session with colcon."""
    import node_harness
    return node_harness.shared_install(tmp_path_factory)


@pytest.fixture(scope='session')
def domain_id():
    """Return this test run's own ROS_DOMAIN_ID, so parallel runs never cross-talk."""
    import node_harness
    return node_harness.session_domain_id()


@pytest.fixture
def start_node(install, domain_id, tmp_path):
    """Start the installed node with the package's parameter file, extra files and overrides.

    The processes are stopped by their PID when the test ends.
    """
    import node_harness
    started = []

    def start(*overrides, params_files=()):
        command = [str(node_harness.executable(install)), '--ros-args', '--params-file',
                   str(node_harness.share_dir(install) / 'config/imu_dcm_fusion.yaml')]
        for path in params_files:
            command += ['--params-file', str(path)]
        for override in overrides:
            command += ['-p', override]
        process = node_harness.NodeProcess(
            command, node_harness.node_environment(install, domain_id, tmp_path / 'ros_home'),
            tmp_path / f'node{len(started)}.log')
        started.append(process)
        return process

    yield start
    for process in started:
        process.stop()


@pytest.fixture
def peer(domain_id):
    """Return a node in this process that feeds and watches the node under test."""
    import node_harness
    p = node_harness.Peer(domain_id)
    yield p
    p.close()
