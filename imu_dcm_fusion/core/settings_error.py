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

"""The error of a setting or option given a value outside what it may be."""


class SettingsError(ValueError):
    """A setting, parameter or command option whose value is refused; the message says why.

    Raised where settings are validated (at construction of the settings
    dataclasses, when a parameter file or a command option is read), so
    that a caller can tell bad input, reported to the user, from a defect,
    which keeps its traceback.  A ``ValueError``: code that catches those
    keeps working.
    """
