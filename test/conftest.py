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
    from imu_dcm_fusion import recording
    return [recording.read_csv(path) for path in broad_files]
