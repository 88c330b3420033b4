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
# Longest wait in :meth:`StepCompiler.cancel` for the loading thread to leave numba, s.
CANCEL_WAIT_S = 2.0

# What the child runs to fill numba's cache.
COMPILE_STATEMENT = 'from imu_dcm_fusion.core import fusion; fusion.compiled_step()'
# The child is niced and gone when its parent is (a node killed with SIGKILL
# cannot stop it); it polls, as no portable call asks for the parent's death.
# The parent's PID is given, not read: the parent may be gone before the child runs.
_CHILD_PROLOGUE = """
import os, threading, time
def watch():
    while os.getppid() == {parent_pid}:
        time.sleep(1.0)
    os._exit(1)
threading.Thread(target=watch, daemon=True).start()
os.nice(10)
"""


class StepCompiler:
    """Get the compiled filter step (:func:`~imu_dcm_fusion.core.fusion.compiled_step`) aside.

    numba's compiler holds the GIL for up to a few hundred ms at a time,
    which would starve the node's own thread (an MPU-6500's FIFO overflows
    in 0.18 s at 200 Hz).  So a child process, niced, compiles the step into
    numba's on-disk cache, and this thread then only loads it from there
    (about 0.3 s, with pauses of the node's thread under 30 ms measured).
    A node that stops calls :meth:`cancel`: the child is ended; a thread
    still inside numba then (loading, or compiling where the cache could not
    be used) cannot be stopped, and :attr:`busy` says so: the process must
    not finalise the interpreter under it (LLVM torn down under a running
    thread can abort), :func:`~imu_dcm_fusion.ros.node.run` ends it at once.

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
        self._lock = threading.Lock()
        self._cancelled = False
        self._child = None
        self._thread = threading.Thread(target=self._compile, name='compile filter step',
                                        daemon=True)
        self._thread.start()

    @property
    def busy(self):
        """Whether the thread is still at work (after :meth:`cancel`: inside numba)."""
        return self._thread.is_alive()

    def cancel(self):
        """End the compiling child and wait (at most CANCEL_WAIT_S) for the thread to stop."""
        with self._lock:
            self._cancelled = True
            if self._child is not None and self._child.poll() is None:
                self._child.kill()
        self._thread.join(CANCEL_WAIT_S)

    def _compile(self):
        start_s = time.monotonic()
        try:
            with self._lock:
                if self._cancelled:
                    return
                # The child imports this very package: the path this process has.
                env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
                script = _CHILD_PROLOGUE.format(parent_pid=os.getpid()) + COMPILE_STATEMENT
                self._child = subprocess.Popen(
                    [sys.executable, '-c', script], env=env, stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            try:
                _, stderr = self._child.communicate(timeout=COMPILE_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self._child.kill()
                self._child.communicate()
                self.error = f'no compiled step after {COMPILE_TIMEOUT_S:.0f} s'
                return
            with self._lock:
                if self._cancelled:
                    return
                if self._child.returncode != 0:
                    lines = stderr.strip().splitlines()
                    self.error = (f'the compiling process exited with code '
                                  f'{self._child.returncode}'
                                  + (f': {lines[-1]}' if lines else ''))
                    return
            self.step = fusion.compiled_step()
        except Exception as error:  # numba and llvmlite fail in many ways; Python stays
            self.error = error
        finally:
            self.seconds = time.monotonic() - start_s
            self.done.set()
