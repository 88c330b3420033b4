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

"""The compiled filter step, built in a niced child process and loaded on a thread."""

import os
import subprocess
import sys
import threading
import time

from imu_dcm_fusion.core import fusion


# Longest wait for the process compiling the filter step (a cold cache on a slow board), s.
COMPILE_TIMEOUT_S = 600.0


class StepCompiler:
    """Get the compiled filter step (:func:`~imu_dcm_fusion.core.fusion.compiled_step`) aside.

    numba's compiler holds the GIL for up to a few hundred ms at a time,
    which would starve the node's own thread (an MPU-6500's FIFO overflows
    in 0.18 s at 200 Hz).  So a child process, niced, compiles the step into
    numba's on-disk cache, and this thread then only loads it from there
    (about 0.3 s, with pauses of the node's thread under 30 ms measured).

    Attributes
    ----------
    done : threading.Event
        Set once ``step`` (None without numba) or ``error`` is known.
    seconds : float
        How long it took.

    """

    def __init__(self):
        self.step = self.error = None
        self.seconds = 0.0
        self.done = threading.Event()
        threading.Thread(target=self._compile, name='compile filter step', daemon=True).start()

    def _compile(self):
        start_s = time.monotonic()
        try:
            # The child imports this very package: the path this process has.
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
            child = subprocess.run(
                [sys.executable, '-c', 'import os; os.nice(10); '
                 'from imu_dcm_fusion.core import fusion; fusion.compiled_step()'],
                env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE, text=True, timeout=COMPILE_TIMEOUT_S)
            if child.returncode != 0:
                lines = child.stderr.strip().splitlines()
                self.error = (f'the compiling process exited with code {child.returncode}'
                              + (f': {lines[-1]}' if lines else ''))
            else:
                self.step = fusion.compiled_step()
        except Exception as error:  # numba and llvmlite fail in many ways; Python stays
            self.error = error
        self.seconds = time.monotonic() - start_s
        self.done.set()
