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

"""The kernel's flat layout: parameter slots a permutation, state and readout slots disjoint."""

import re
from pathlib import Path

import pytest

from imu_dcm_fusion.core import filter_settings, kernel

SOURCE = Path(kernel.__file__).read_text(encoding='utf-8')


def declared(prefix):
    """Return ``{name: (start, width)}`` of the ``P_``, ``S_`` or ``R_`` constants.

    The width of a slot is read from its comment (``# 41..65 ...``), one
    when the comment names no range.
    """
    slots = {}
    for line in SOURCE.splitlines():
        match = re.match(rf'^({prefix}\w+(?:, {prefix}\w+)*) = ([\d, ]+?)\s*(#.*)?$', line)
        if not match or match.group(1).startswith(f'{prefix[0]}N_'):
            continue
        names = match.group(1).split(', ')
        values = [int(v) for v in match.group(2).split(',')]
        span = re.match(r'#\s*(\d+)\.\.(\d+)', match.group(3) or '')
        for name, value in zip(names, values):
            width = int(span.group(2)) - int(span.group(1)) + 1 if span else 1
            if span:
                assert int(span.group(1)) == value, f'{name}: comment says {span.group(0)}'
            slots[name] = (value, width)
    return slots


def test_parameter_indices_are_a_permutation_of_the_vector():
    slots = declared('P_')
    assert sorted(start for start, _ in slots.values()) == list(range(kernel.N_PARAMS))
    assert all(width == 1 for _, width in slots.values())
    for name, (start, _) in slots.items():
        assert getattr(kernel, name) == start


def test_every_parameter_slot_is_set_from_the_settings():
    """Each slot changes with its own setting: none is left at the vector's zero."""
    base = filter_settings.FilterSettings().to_params()
    assert len(base) == kernel.N_PARAMS
    touched = set()
    for field in filter_settings.FilterSettings.fields():
        value = getattr(filter_settings.FilterSettings(), field.name)
        if isinstance(value, bool):
            other = not value
        elif 'range' in field.metadata:
            low, high, _ = field.metadata['range']
            other = min(high, value * 0.5 + 0.5 * high) if value != high else 0.5 * (low + high)
        else:
            other = next(member for member in type(value) if member != value)
        changed = filter_settings.FilterSettings(**{field.name: other}).to_params()
        touched |= {i for i, (a, b) in enumerate(zip(base, changed)) if a != b}
    assert touched == set(range(kernel.N_PARAMS))


def test_each_setting_names_its_own_slot():
    """The vector is built from the fields' slots: one field per slot, every slot a field's."""
    slots = [field.metadata['slot'] for field in filter_settings.FilterSettings.fields()]
    assert sorted(slots) == list(range(kernel.N_PARAMS))


@pytest.mark.parametrize('prefix, size', [('S_', kernel.N_STATE), ('R_', kernel.N_READOUT)])
def test_slices_do_not_overlap_and_fill_the_vector(prefix, size):
    cells = []
    for start, width in declared(prefix).values():
        cells.extend(range(start, start + width))
    assert sorted(cells) == list(range(size)), sorted(set(
        c for c in cells if cells.count(c) > 1))


def test_the_initial_state_fills_the_state_vector():
    assert len(kernel.initial_state()) == kernel.N_STATE
