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

"""The kernel's entry points compiled by numba, each compiled once per process.

:func:`compiled` compiles one of :mod:`imu_dcm_fusion.core.kernel`'s entry
points (or loads it from numba's on-disk cache) on inputs of the types
:mod:`imu_dcm_fusion.core.fusion` passes it, so that its first real call
runs at once.

numba compiles every jitted function of the kernel on its own and lets
LLVM inline a call only below a cost of 275 (its ``-O3`` rule): the step's
larger parts (the step itself, the rest detector, the integration, the
offset's updates) stay calls, around each of which the state array is
stored and loaded again.  With every call inlined the batch runs some
1.2x faster (docs/benchmarks.md), with the same results and about the
same compile time.  numba has no setting for this; its pass-manager
builder takes the threshold from
``numba.core.llvm_bindings._inlining_threshold``, which is replaced while
the kernel compiles and restored after.  A numba without that function
compiles as it would anyway.
"""

import contextlib

import numpy as np

from imu_dcm_fusion.core import jitable, kernel
from imu_dcm_fusion.core.filter_settings import FilterSettings

# Far above the cost of the whole step: LLVM inlines every call.
_INLINE_EVERYTHING = 100_000

_COMPILED = {}


def compiled(name):
    """Return the kernel's function ``name`` compiled by numba, or None without numba.

    Parameters
    ----------
    name : str
        ``'update_read'``, ``'update_mag_read'``, ``'run'`` or ``'run_mag'``.

    """
    if name not in _COMPILED:
        try:
            import numba
            jitable.register_with_numba()
        except ImportError:
            _COMPILED[name] = None
        else:
            # error_model='numpy' drops the zero-division checks: the kernel
            # never divides by zero, which the settings property tests check
            # (the Python path would raise), so results stay bit-identical.
            function = numba.njit(cache=True, error_model='numpy')(getattr(kernel, name))
            with _inlining_every_call():
                function(*_first_call_arguments(name))
            _COMPILED[name] = function
    return _COMPILED[name]


def batch_outputs(n):
    """Return empty output arrays for ``n`` samples of :func:`kernel.run` or ``run_mag``.

    In the order and of the types the loops write (and are compiled for):
    orientation (n, 4), outcome code int64 (n,), gyro offset and its
    standard deviation (n, 3), rest flag bool (n,).
    """
    return (np.empty((n, 4)), np.empty(n, dtype=np.int64), np.empty((n, 3)), np.empty((n, 3)),
            np.empty(n, dtype=np.bool_))


def _first_call_arguments(name):
    """Return arguments of the types the filter passes ``name``: a still sensor, one sample."""
    state = np.array(kernel.initial_state())
    params = np.array(FilterSettings().to_params())
    gyro, accel, field = (0.0, 0.0, 0.0), (0.0, 0.0, 9.8), (0.0, 2e-5, -4e-5)
    dt_s = 0.01
    if name in ('update_read', 'update_mag_read'):
        sample = (*gyro, *accel, *field) if name == 'update_mag_read' else (*gyro, *accel)
        return (state, params, *sample, dt_s, np.zeros(kernel.N_READOUT))
    arrays = [np.array([gyro]), np.array([accel])]
    if name == 'run_mag':
        arrays.append(np.array([field]))
    return (state, params, *arrays, np.array([dt_s]), *batch_outputs(1))


@contextlib.contextmanager
def _inlining_every_call():
    """Let LLVM inline every call in what numba compiles meanwhile (see the module's doc)."""
    try:
        from numba.core import llvm_bindings
        numba_rule = llvm_bindings._inlining_threshold
    except (ImportError, AttributeError):
        yield
        return
    llvm_bindings._inlining_threshold = lambda optlevel, sizelevel=0: _INLINE_EVERYTHING
    try:
        yield
    finally:
        llvm_bindings._inlining_threshold = numba_rule
