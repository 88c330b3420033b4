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

"""Helpers of the node that need no executor: parameter specs, the stamp gate, counters.

Kept apart from :mod:`imu_dcm_fusion.node` so that the node is a thin
adapter and these rules can be read (and tested) on their own.  Only the
parameter descriptors touch ROS message types.
"""

import collections
import dataclasses
import enum
import inspect
import math
import re

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType

# The variance of a heading uniform on [-pi, pi): what a 6-axis filter
# honestly knows about yaw in ENU (REP 145 wants a value, not -1, since
# orientation is provided).
UNKNOWN_YAW_VARIANCE_RAD2 = math.pi ** 2 / 3.0


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, default, descriptor fields.

    Attributes
    ----------
    name : str
    default : bool, int, float or str
    description : str
    read_only : bool
        True where a change needs a restart (the source, the device).
    value_range : tuple or None
        Inclusive ``(low, high)`` for numbers.
    choices : tuple of str
        Allowed values of a string parameter, listed in the description.

    """

    name: str
    default: object
    description: str
    read_only: bool = False
    value_range: tuple = None
    choices: tuple = ()

    def descriptor(self):
        """Return the ``rcl_interfaces/ParameterDescriptor`` of this parameter."""
        description = self.description
        if self.choices:
            description += ' One of: ' + ', '.join(repr(c) for c in self.choices) + '.'
        d = ParameterDescriptor(name=self.name, type=parameter_type(self.default),
                                description=description, read_only=self.read_only)
        if self.value_range is not None:
            low, high = self.value_range
            if isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
            else:
                d.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                             to_value=float(high))]
        return d


def parameter_type(value):
    """Return the ``ParameterType`` constant of a Python default value."""
    if isinstance(value, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(value, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(value, float):
        return ParameterType.PARAMETER_DOUBLE
    if isinstance(value, str):
        return ParameterType.PARAMETER_STRING
    raise TypeError(f'no ROS parameter type for {value!r}')


def attribute_docs(cls):
    """Map each name in a NumPy-style ``Attributes`` section to its text.

    Parameters
    ----------
    cls : type
        A class whose docstring has an ``Attributes`` section.

    Returns
    -------
    dict of str to str
        One line of prose per attribute (the indented lines joined).

    """
    lines = (inspect.getdoc(cls) or '').splitlines()
    docs, name, inside = {}, None, False
    for line in lines:
        if line.strip() == 'Attributes':
            inside = True
            continue
        if not inside or re.fullmatch(r'-+', line.strip()):
            continue
        if line and not line.startswith(' '):
            match = re.match(r'(\w+) :', line)
            if match is None:
                break
            name = match.group(1)
            docs[name] = ''
        elif name is not None and line.strip():
            docs[name] = (docs[name] + ' ' + line.strip()).strip()
    return docs


def dataclass_specs(cls, prefix='', read_only=False):
    """Build one :class:`ParamSpec` per field of a settings dataclass.

    New fields become parameters without touching the node: the type comes
    from the default, the choices of an enum field from the enum, the
    description and range from the field's metadata (``description``,
    ``range`` as ``(low, high, low_inclusive)``) or else the description
    from the class docstring's ``Attributes`` section.

    Parameters
    ----------
    cls : type
        A dataclass whose fields all have defaults.
    prefix : str
        Prepended to every name (``'mpu6050.'`` groups the device settings).
    read_only : bool

    Returns
    -------
    list of ParamSpec

    """
    docs = attribute_docs(cls)
    specs = []
    for field in dataclasses.fields(cls):
        default = field.default
        choices = ()
        if isinstance(default, enum.Enum):
            choices = tuple(member.value for member in type(default))
            default = default.value
        description = field.metadata.get('description') or docs.get(
            field.name, field.name.replace('_', ' '))
        value_range = field.metadata.get('range')
        specs.append(ParamSpec(prefix + field.name, default,
                               description[:1].upper() + description[1:].rstrip('.') + '.',
                               read_only=read_only,
                               value_range=value_range[:2] if value_range else None,
                               choices=choices))
    return specs


def settings_from_values(cls, values, prefix=''):
    """Construct a settings dataclass from ``{name: value}`` parameter values.

    Raises
    ------
    ValueError
        From the dataclass' validation, naming the field.

    """
    names = [f.name for f in dataclasses.fields(cls)]
    return cls(**{n: values[prefix + n] for n in names if prefix + n in values})


class Verdict(enum.Enum):
    """What the stamp gate says about a sample's time."""

    FIRST = 'first sample'
    OK = 'ok'
    DUPLICATE = 'duplicate stamp'
    OUT_OF_ORDER = 'stamp out of order'
    GAP = 'gap in stamps'
    JUMP_BACK = 'time jumped back'


class StampGate:
    """Turn sample stamps into integration steps, refusing the ones that lie.

    The filter integrates the gyro over ``dt``; a wrong ``dt`` rotates the
    estimate by a wrong angle, so only a plausible step passes:

    * ``0 < dt <= max_gap_s``: OK, integrate over ``dt``;
    * ``dt == 0``: a duplicate, skipped;
    * ``-jump_back_s <= dt < 0``: out of order, skipped (the later stamp
      stays the reference);
    * ``dt < -jump_back_s``: time restarted (a bag loop, a sensor reboot):
      the caller resets the filter and this sample starts afresh;
    * ``dt > max_gap_s``: samples were lost; the sample is not integrated
      but becomes the new reference, so integration resumes with it.

    Parameters
    ----------
    max_gap_s : float
    jump_back_s : float

    """

    def __init__(self, max_gap_s, jump_back_s):
        self.max_gap_s = max_gap_s
        self.jump_back_s = jump_back_s
        self.reset()

    def reset(self):
        """Forget the reference stamp; the next sample is a first one."""
        self._last_s = None

    def check(self, t_s):
        """Classify a stamp and move the reference where the rules above say.

        Parameters
        ----------
        t_s : float
            Sample time, s.

        Returns
        -------
        tuple of (Verdict, float)
            The verdict and the step to integrate (0 unless OK).

        """
        last = self._last_s
        if last is None:
            self._last_s = t_s
            return Verdict.FIRST, 0.0
        dt = t_s - last
        if 0.0 < dt <= self.max_gap_s:
            self._last_s = t_s
            return Verdict.OK, dt
        if dt == 0.0:
            return Verdict.DUPLICATE, 0.0
        if dt > 0.0:
            self._last_s = t_s
            return Verdict.GAP, 0.0
        if dt >= -self.jump_back_s:
            return Verdict.OUT_OF_ORDER, 0.0
        self._last_s = t_s
        return Verdict.JUMP_BACK, 0.0


class RateMeter:
    """Count events and report their rate over the time since the last report."""

    def __init__(self):
        self.total = 0
        self._count_at_report = 0

    def rate_hz(self, elapsed_s):
        """Return the events per second since the previous call."""
        count = self.total - self._count_at_report
        self._count_at_report = self.total
        return count / elapsed_s if elapsed_s > 0.0 else 0.0


class RejectionCounter(collections.Counter):
    """Rejected inputs by reason, with the count at the previous report."""

    def __init__(self):
        super().__init__()
        self._reported = collections.Counter()

    def new_since_report(self):
        """Return ``{reason: count}`` of the rejections since the previous call."""
        fresh = {reason: n - self._reported[reason] for reason, n in self.items()
                 if n > self._reported[reason]}
        self._reported = collections.Counter(self)
        return fresh
