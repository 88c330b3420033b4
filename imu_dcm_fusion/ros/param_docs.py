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

"""Each parameter's text where users read it, written from its spec.

The specs (:mod:`imu_dcm_fusion.ros.node_params`, the fields of
:class:`~imu_dcm_fusion.core.filter_settings.FilterSettings` and
:class:`~imu_dcm_fusion.device.mpu6050_settings.Mpu6050Settings`, the
calibration's ``sensor_model.PARAMETERS``) are the one source: the comment
above each key of ``config/imu_dcm_fusion.yaml`` and the README's parameter
table are made from them, and ``test/test_node.py`` fails when either
drifts.  ``python3 -m imu_dcm_fusion.ros.param_docs README.md
config/imu_dcm_fusion.yaml`` writes both again after a spec changed.
"""

import re
import sys
import textwrap

from imu_dcm_fusion.ros.node_support import parameter_type, TYPE_NAMES

README_BEGIN = '<!-- parameter table: from the specs, python3 -m imu_dcm_fusion.ros.param_docs -->'
README_END = '<!-- end of the parameter table -->'
# The filter's settings share one README row; their texts are in the config file.
FILTER_ROW = ('the filter\'s settings: `kp`, `ki`, `calibration_time`, `estimator`, '
              '`dcm_path` and the rest of `FilterSettings` | | as in '
              '[docs/filter.md](docs/filter.md#beyond-the-paper-the-defaults) | yes | '
              'described in `config/imu_dcm_fusion.yaml`; a bad value is refused with its '
              'reason |')
TYPE_WORDS = dict(zip(TYPE_NAMES, ('bool', 'int', 'double', 'string', 'double[]')))
_KEY = re.compile(r'^(\s*)([A-Za-z_][\w]*):(.*)$')


def _number(value):
    return repr(value) if isinstance(value, int) else f'{value:g}'


def text(spec):
    """Return the parameter's text: its description, range and whether it is live.

    Parameters
    ----------
    spec : imu_dcm_fusion.ros.node_support.ParamSpec

    Returns
    -------
    str

    """
    words = [spec.descriptor().description]
    if spec.value_range is not None:
        words.append(f'Range {_number(spec.value_range[0])} to {_number(spec.value_range[1])}.')
    words.append('Read-only.' if spec.read_only else 'Live.')
    return ' '.join(words)


def _normal(words):
    return ' '.join(words.split())


def _config_keys(lines):
    """Yield ``(line index, dotted name, comment lines above)`` of each parameter in the file."""
    stack = []  # (indent, name) of the mappings the line is in
    for k, line in enumerate(lines):
        match = _KEY.match(line)
        if match is None or line.lstrip().startswith('#'):
            continue
        indent, name, value = len(match.group(1)), match.group(2), match.group(3).strip()
        while stack and stack[-1][0] >= indent:
            stack.pop()
        if not value:
            stack.append((indent, name))
            continue
        first = k
        while first > 0 and lines[first - 1].lstrip().startswith('#'):
            first -= 1
        dotted = '.'.join(n for _, n in stack if n not in ('/**', 'ros__parameters'))
        yield k, (dotted + '.' if dotted else '') + name, first


def config_drift(config_text, specs):
    """Return one message per parameter whose comment in the config file is not its text.

    Parameters
    ----------
    config_text : str
        ``config/imu_dcm_fusion.yaml``.
    specs : iterable of ParamSpec

    Returns
    -------
    list of str

    """
    lines = config_text.splitlines()
    specs = {spec.name: spec for spec in specs}
    messages, seen = [], set()
    for k, name, first in _config_keys(lines):
        seen.add(name)
        if name not in specs:
            messages.append(f'{name}: in the config file, not a parameter of the node')
            continue
        found = _normal(' '.join(line.strip().lstrip('#') for line in lines[first:k]))
        if found != _normal(text(specs[name])):
            messages.append(f'{name}: the comment above it says\n  {found!r}\nthe spec says\n'
                            f'  {_normal(text(specs[name]))!r}')
    messages += [f'{name}: missing from the config file' for name in specs if name not in seen]
    return messages


def write_config(config_text, specs, width=99):
    """Return the config file with the comment above each parameter made from its spec."""
    lines = config_text.splitlines()
    specs = {spec.name: spec for spec in specs}
    out, start = [], 0
    for k, name, first in _config_keys(lines):
        out += lines[start:first]
        if name in specs:
            indent = _KEY.match(lines[k]).group(1)
            out += textwrap.wrap(text(specs[name]), width, initial_indent=indent + '# ',
                                 subsequent_indent=indent + '# ', break_on_hyphens=False)
        else:
            out += lines[first:k]
        start = k
    return '\n'.join(out + lines[start:]) + '\n'


def _default(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f'`{value}`' if value else '`""`'
    if isinstance(value, float) and value != 0.0 and abs(value) < 1e-3:
        return f'{value:.4g}'
    return repr(value)


def readme_table(specs, filter_names):
    """Return the README's parameter table: one row per parameter, the filter's in one row.

    Parameters
    ----------
    specs : iterable of ParamSpec
    filter_names : collection of str
        The filter's settings, summed up in the last row.

    Returns
    -------
    str

    """
    rows = ['| name | type | default | live | meaning |', '|---|---|---|---|---|']
    for spec in specs:
        if spec.name in filter_names:
            continue
        meaning = spec.descriptor().description.replace('|', '\\|')
        rows.append(f'| `{spec.name}` | {TYPE_WORDS[parameter_type(spec.default)]} | '
                    f'{_default(spec.default)} | {"no" if spec.read_only else "yes"} | '
                    f'{meaning} |')
    rows.append(f'| {FILTER_ROW}')
    return '\n'.join(rows)


def readme_drift(readme_text, specs, filter_names):
    """Return a message if the README's table is not the one the specs make, else ``''``."""
    if README_BEGIN not in readme_text or README_END not in readme_text:
        return f'README: no {README_BEGIN!r} ... {README_END!r}'
    found = readme_text.split(README_BEGIN, 1)[1].split(README_END, 1)[0].strip()
    expected = readme_table(specs, filter_names)
    drifted = [row for row in expected.splitlines() if row not in found.splitlines()]
    stale = [row for row in found.splitlines() if row not in expected.splitlines()]
    if not drifted and not stale:
        return ''
    return ('README parameter table: rows the specs make that it lacks:\n  '
            + '\n  '.join(drifted) + '\nrows no spec makes:\n  ' + '\n  '.join(stale))


def write_readme(readme_text, specs, filter_names):
    """Return the README with the parameter table made from the specs."""
    head, rest = readme_text.split(README_BEGIN, 1)
    tail = rest.split(README_END, 1)[1]
    return (f'{head}{README_BEGIN}\n{readme_table(specs, filter_names)}\n{README_END}{tail}')


def node_specs():
    """Return every spec of the node and the names of the filter's settings."""
    from imu_dcm_fusion.core import filter_settings
    from imu_dcm_fusion.ros.node import ImuDcmFusionNode
    return (ImuDcmFusionNode.parameter_specs(),
            {field.name for field in filter_settings.FilterSettings.fields()})


def main(argv=None):
    """Write the README table and the config comments again from the specs."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print('usage: python3 -m imu_dcm_fusion.ros.param_docs README.md CONFIG.yaml',
              file=sys.stderr)
        return 2
    specs, filter_names = node_specs()
    readme, config = argv
    with open(readme, encoding='utf-8') as f:
        readme_text = f.read()
    with open(config, encoding='utf-8') as f:
        config_text = f.read()
    with open(readme, 'w', encoding='utf-8') as f:
        f.write(write_readme(readme_text, specs, filter_names))
    with open(config, 'w', encoding='utf-8') as f:
        f.write(write_config(config_text, specs))
    return 0


if __name__ == '__main__':
    sys.exit(main())
