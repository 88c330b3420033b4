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

"""The compiling child: ended by cancel(), gone with its parent, its failure reported."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import uuid

import pytest

from imu_dcm_fusion.ros import step_compiler
import node_harness as harness

pytestmark = pytest.mark.skipif(not Path('/proc/self/cmdline').exists(),
                                reason='finds processes through /proc')


def processes_with(marker):
    """Return the PIDs whose command line holds ``marker``."""
    pids = []
    for entry in Path('/proc').iterdir():
        try:
            if entry.name.isdigit() and marker in (entry / 'cmdline').read_bytes():
                pids.append(int(entry.name))
        except OSError:  # gone meanwhile
            pass
    return pids


def sleeping_statement(marker):
    """Return a child statement that "compiles" for ten minutes, found by ``marker``."""
    return f'import time; time.sleep(600)  # {marker}'


def test_cancel_ends_the_compiling_child_and_the_thread(monkeypatch):
    marker = uuid.uuid4().hex
    monkeypatch.setattr(step_compiler, 'COMPILE_STATEMENT', sleeping_statement(marker))
    compiler = step_compiler.StepCompiler()
    harness.wait_for(lambda: processes_with(marker.encode()), 60.0, 'the compiling child')
    compiler.cancel()
    # cancel() waits 2 s at most; a starved thread may take longer to see its child gone.
    assert compiler.done.wait(60.0) and compiler.step is None
    harness.wait_for(lambda: not processes_with(marker.encode()), 60.0, 'the child to end')


def test_the_compiling_child_ends_when_its_parent_is_killed():
    marker = uuid.uuid4().hex
    parent = subprocess.Popen(
        [sys.executable, '-c',
         'import time\n'
         'from imu_dcm_fusion.ros import step_compiler\n'
         f'step_compiler.COMPILE_STATEMENT = {sleeping_statement(marker)!r}\n'
         'step_compiler.StepCompiler()\n'
         'time.sleep(600)\n'],
        env=dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p)))
    try:
        harness.wait_for(lambda: len(processes_with(marker.encode())) == 2, 60.0,
                         'the parent and its compiling child')
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=60.0)
        harness.wait_for(lambda: not processes_with(marker.encode()), 60.0,
                         'the orphaned child to end')
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def test_a_failing_child_is_an_error_and_no_step(monkeypatch):
    monkeypatch.setattr(step_compiler, 'COMPILE_STATEMENT', 'raise SystemExit("no LLVM here")')
    compiler = step_compiler.StepCompiler()
    assert compiler.done.wait(60.0)
    assert compiler.step is None
    assert compiler.error == 'the compiling process exited with code 1: no LLVM here'
