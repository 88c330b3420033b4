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

"""Which plain functions numba may compile into a jitted caller, told to numba only when asked.

The kernel's functions are plain Python for the plain step and compiled
into the batch loop and the compiled step.  Registering them with numba
(``register_jitable``) at import would import numba, a second of start-up
and its memory, in every process that imports the filter, also where the
Python step is all that runs (``compiled_step: false``) or where numba is
not installed.  So :func:`jitable` only marks a function, and
:func:`register_with_numba` registers every marked one just before the
first compilation.
"""

import threading

_MARKED = []
# A thread compiling must not start before another has registered them all.
_LOCK = threading.Lock()


def jitable(function):
    """Mark ``function`` for :func:`register_with_numba`; return it unchanged."""
    _MARKED.append(function)
    return function


def register_with_numba():
    """Register every marked function with numba (importing it); once each.

    Raises
    ------
    ImportError
        If numba is not installed.

    """
    from numba.extending import register_jitable
    with _LOCK:
        while _MARKED:
            register_jitable(_MARKED.pop())
