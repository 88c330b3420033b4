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

"""A gyro offset kept from one run to the next in a small JSON file.

The file holds the **raw** offset (what the gyro reads at rest, before the
sensor model), so that it stays right when the calibration file changes:
:func:`filter_offset` turns it into the offset the filter subtracts after
the sensor model.  :func:`save` replaces the file atomically (a crash
mid-write leaves the old one); :func:`load` names why a file is refused
(corrupt, another node's, implausible) instead of raising.
:class:`OffsetKeeper` is the node's use of them: what it loads at start,
when it saves, and what ``/diagnostics`` says of the offset.
"""

import dataclasses
import json
import math
import os
import tempfile
import time

import numpy as np

from imu_dcm_fusion.core.fusion import Calibration

FORMAT = 'imu_dcm_fusion gyro offset 1'
# Beyond this no MPU-6050 offset lies (datasheet: +-20 deg/s at 25 C).
MAX_OFFSET_RAD_S = math.radians(60.0)
DEFAULT_PATH = '$ROS_HOME/{node}_gyro_offset.json'
"""Default ``state_file``: ``$ROS_HOME`` is ``~/.ros`` unless set, ``{node}`` the node's name."""


@dataclasses.dataclass(frozen=True)
class StoredOffset:
    """A gyro offset and where it came from.

    Attributes
    ----------
    node : str
        Fully qualified name of the node that learnt it.
    offset_rad_s : tuple of float
        Raw gyro offset per axis, before the sensor model, rad/s.
    uncertainty_rad_s : float
        Its standard deviation when learnt.
    origin : str
        How it was learnt ('start calibration', 'rest').
    learnt_unix_s : float
        When, seconds since the epoch.
    temperature_c : float or None
        Die temperature then, where known.

    """

    node: str
    offset_rad_s: tuple
    uncertainty_rad_s: float
    origin: str
    learnt_unix_s: float
    temperature_c: float = None

    def uncertainty_after(self, now_unix_s, random_walk_rad_s, cap_rad_s):
        """Return the uncertainty grown by the offset's random walk since it was learnt."""
        age_s = max(0.0, now_unix_s - self.learnt_unix_s)
        return min(cap_rad_s, math.sqrt(self.uncertainty_rad_s ** 2
                                        + random_walk_rad_s ** 2 * age_s))


def resolve_path(value, node_name, environ=None):
    """Expand ``$ROS_HOME``, ``{node}`` and ``~`` in a ``state_file`` value; '' stays ''."""
    if not value:
        return ''
    environ = os.environ if environ is None else environ
    ros_home = environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')
    name = node_name.strip('/').replace('/', '_') or 'node'
    return os.path.expanduser(value.replace('$ROS_HOME', ros_home).replace('{node}', name))


def raw_offset(filter_offset_rad_s, model, temperature_c=None):
    """Return the raw gyro offset: the sensor model's plus the filter's, scaled back."""
    return tuple((model.gyro_offset(temperature_c)
                  + np.asarray(filter_offset_rad_s, dtype=float) * model.gyro_scale).tolist())


def filter_offset(stored, model, temperature_c=None):
    """Return the offset the filter subtracts after ``model`` for a stored raw offset."""
    return tuple(((np.asarray(stored.offset_rad_s) - model.gyro_offset(temperature_c))
                  / model.gyro_scale).tolist())


def save(path, stored):
    """Write ``stored`` to ``path`` atomically, making its folder if needed.

    Raises
    ------
    OSError
        If the folder or file cannot be written.

    """
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    payload = {'format': FORMAT, **dataclasses.asdict(stored)}
    payload['offset_rad_s'] = list(stored.offset_rad_s)
    handle, partial = tempfile.mkstemp(prefix='.' + os.path.basename(path), dir=folder)
    try:
        with os.fdopen(handle, 'w', encoding='utf-8') as stream:
            json.dump(payload, stream, indent=2)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(partial, path)
    except BaseException:
        os.unlink(partial)
        raise


def _finite(value):
    return not isinstance(value, bool) and isinstance(value, (int, float)) \
        and math.isfinite(value)


def load(path, node_name):
    """Read a stored offset.

    Parameters
    ----------
    path : str
    node_name : str
        Fully qualified name of the node asking: another node's file is
        refused.

    Returns
    -------
    stored : StoredOffset or None
    problem : str or None
        Why the file was refused; None when it was used or is absent (a
        first start).

    """
    try:
        with open(path, encoding='utf-8') as stream:
            payload = json.load(stream)
    except FileNotFoundError:
        return None, None
    except (OSError, UnicodeDecodeError, ValueError) as error:
        return None, f'unreadable ({error})'
    if not isinstance(payload, dict) or payload.get('format') != FORMAT:
        return None, f'not a gyro offset file of this node (format {FORMAT!r} expected)'
    if payload.get('node') != node_name:
        return None, f'learnt by node {payload.get("node")!r}, not {node_name!r}'
    offset = payload.get('offset_rad_s')
    if not isinstance(offset, list) or len(offset) != 3 or not all(map(_finite, offset)) \
            or max(abs(v) for v in offset) > MAX_OFFSET_RAD_S:
        return None, f'implausible offset_rad_s {offset!r}'
    uncertainty = payload.get('uncertainty_rad_s')
    learnt = payload.get('learnt_unix_s')
    temperature = payload.get('temperature_c')
    if not _finite(uncertainty) or uncertainty <= 0 or not _finite(learnt) \
            or not (temperature is None or _finite(temperature)):
        return None, 'malformed uncertainty_rad_s, learnt_unix_s or temperature_c'
    return StoredOffset(node=node_name, offset_rad_s=tuple(float(v) for v in offset),
                        uncertainty_rad_s=float(uncertainty),
                        origin=str(payload.get('origin', '')), learnt_unix_s=float(learnt),
                        temperature_c=None if temperature is None else float(temperature)), None


# At most one state-file write per this many seconds while at rest.
SAVE_PERIOD_S = 10.0


class OffsetKeeper:
    """Keep the filter's gyro offset in a state file: loaded at start, saved when refined.

    The offset is saved at the end of the start window, every
    :data:`SAVE_PERIOD_S` at rest, when a rest ends and at :meth:`save`
    (exit); an offset loaded and not refined since is not written back.

    Parameters
    ----------
    path : str
        The resolved ``state_file`` (see :func:`resolve_path`); '' keeps
        nothing on disk but still tracks the origin for the report.
    node_name : str
        Fully qualified name of the node.
    dcm_filter : imu_dcm_fusion.core.fusion.DcmFilter
    model : imu_dcm_fusion.core.sensor_model.SensorModel
        The sensor model before the filter (the file holds the raw offset).
    log : object
        With ``info(str)`` and ``warn(str)``.
    warn : callable
        ``warn(key, message)``, throttled (a write that keeps failing).

    """

    def __init__(self, path, node_name, dcm_filter, model, log, warn):
        self.path = path
        self._node_name = node_name
        self._filter = dcm_filter
        self._model = model
        self._log, self._warn = log, warn
        self.origin, self.learnt_unix_s = 'none', None
        self._saved_s = -math.inf
        self._was_at_rest, self._was_calibrating = False, True
        self._status = dcm_filter.status
        self._temperature_c = None

    def load(self):
        """Seed the filter with the stored offset, if the file holds a usable one."""
        if not self.path:
            return
        stored, problem = load(self.path, self._node_name)
        if problem:
            self._log.warn(f'state file {self.path} ignored: {problem}')
            return
        if stored is None:
            return
        settings = self._filter.settings
        now_s = time.time()
        # The model's temperature term at the temperature it was learnt at:
        # what is left is the filter's share, whatever the die does now.
        self._filter.set_gyro_offset(
            filter_offset(stored, self._model, stored.temperature_c),
            stored.uncertainty_after(now_s, settings.offset_random_walk_rad_s,
                                     settings.offset_sigma_max_rad_s))
        self.origin = f'state file ({stored.origin})'
        self.learnt_unix_s = stored.learnt_unix_s
        self._log.info(f'gyro offset from {self.path}, learnt '
                       f'{now_s - stored.learnt_unix_s:.0f} s ago ({stored.origin})')

    def track(self, status, temperature_c=None):
        """Follow where the filter's offset comes from after a step; save what a rest refined."""
        self._status = status
        self._temperature_c = temperature_c
        if not (status.at_rest or status.calibrating or self._was_at_rest
                or self._was_calibrating):
            return
        if self._was_calibrating and not status.calibrating:
            if status.calibration is Calibration.DONE:
                self.origin, self.learnt_unix_s = 'start calibration', time.time()
                self.save()
            elif not any(status.gyro_offset_rad_s):
                # A window aborted after a reset: the filter is back at zero, not at
                # what was learnt before, and zero is nothing to store.
                self.origin, self.learnt_unix_s = 'none', None
        elif status.at_rest:
            self.origin, self.learnt_unix_s = 'rest', time.time()
            if time.monotonic() - self._saved_s >= SAVE_PERIOD_S:
                self.save()
        elif self._was_at_rest:
            self.save()  # the rest is over: its offset is the newest
        self._was_at_rest, self._was_calibrating = status.at_rest, status.calibrating

    def save(self):
        """Write the offset learnt by this run, if any (the exit's last write)."""
        if not self.path or self.learnt_unix_s is None or self.origin.startswith('state file'):
            return  # nothing learnt by this run, or nothing new
        settings = self._filter.settings
        # The offset is a mean over the window (Eq. 10): noise density / sqrt(2 T).
        window_s = (settings.calibration_time if self.origin == 'start calibration'
                    else settings.rest_min_time_s)
        uncertainty = settings.gyro_noise_density_rad_s / math.sqrt(2.0 * max(window_s, 0.1))
        temperature_c = self._temperature_c
        stored = StoredOffset(
            node=self._node_name,
            offset_rad_s=raw_offset(self._status.gyro_offset_rad_s, self._model, temperature_c),
            uncertainty_rad_s=uncertainty, origin=self.origin,
            learnt_unix_s=self.learnt_unix_s,
            temperature_c=None if temperature_c is None else float(temperature_c))
        self._saved_s = time.monotonic()
        try:
            save(self.path, stored)
        except OSError as error:
            self._warn('state file', f'cannot write the state file {self.path}: {error}')

    def report(self):
        """Return the ``/diagnostics`` entries: the offset's origin and age, the file."""
        return {
            'gyro offset origin': self.origin,
            'gyro offset age (s)': ('n/a' if self.learnt_unix_s is None
                                    else f'{time.time() - self.learnt_unix_s:.0f}'),
            'state file': self.path or 'off',
        }
