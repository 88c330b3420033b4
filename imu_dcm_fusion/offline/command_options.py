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

"""What the offline commands share: filter, input and parameter-file options, progress, output.

The filter options are made from the fields of
:class:`~imu_dcm_fusion.core.filter_settings.FilterSettings` (help from each
field's ``description`` metadata), so a new field is a new option of every
command that runs the filter.  ``--json`` prints a command's result as one
JSON document on stdout instead of the text; :class:`Progress` draws a bar
on stderr, never with ``--json``.
"""

import argparse
import dataclasses
import enum
import json
import sys

from imu_dcm_fusion.core import filter_settings, input_checks, sensor_model
from imu_dcm_fusion.core.settings_error import SettingsError
from imu_dcm_fusion.offline import bag, params_file


def add_filter_options(parser, skip=(), extra_estimators=()):
    """Add ``--paper`` and one option per ``FilterSettings`` field.

    An option given on the command line overrides that field of the base
    settings: ``FilterSettings()``, or ``FilterSettings.paper()`` with
    ``--paper``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    skip : sequence of str
        Fields the command sets itself.
    extra_estimators : sequence of str
        More choices for ``--estimator`` (``'all'`` for commands that
        compare the four).

    """
    defaults = filter_settings.FilterSettings()
    group = parser.add_argument_group('filter settings')
    group.add_argument('--paper', action='store_true',
                       help="start from the paper's plain PI filter (Kp 0.1, Ki 0, raw "
                            'accelerometer, no rest detection) instead of the defaults')
    for field in dataclasses.fields(defaults):
        if field.name in skip:
            continue
        default = getattr(defaults, field.name)
        option = '--' + field.name.replace('_', '-')
        # argparse expands % in help texts.
        text = field.metadata.get('description', field.name).replace('%', '%%')
        # Absent unless given, so that the option overrides whichever base is chosen.
        common = {'default': argparse.SUPPRESS, 'dest': field.name}
        if isinstance(default, enum.Enum):
            choices = [member.value for member in type(default)]
            if field.name == 'estimator':
                choices += list(extra_estimators)
            group.add_argument(option, choices=choices, help=f'{text} (default {default.value})',
                               **common)
        elif isinstance(default, bool):
            group.add_argument(option, action=argparse.BooleanOptionalAction,
                               help=f'{text} (default {default})', **common)
        else:
            group.add_argument(option, type=type(default), help=f'{text} (default {default:g})',
                               **common)


def settings_from_args(args, estimator=None):
    """Build validated ``FilterSettings`` from parsed options.

    The base settings (see :func:`add_filter_options`) with the options
    given; ``estimator`` overrides ``--estimator``.
    """
    changes = {field.name: getattr(args, field.name)
               for field in dataclasses.fields(filter_settings.FilterSettings)
               if hasattr(args, field.name)}
    if estimator is not None:
        changes['estimator'] = estimator
    base = filter_settings.FilterSettings.paper() if getattr(args, 'paper', False) else \
        filter_settings.FilterSettings()
    file_settings, _ = params_from_file(args)
    return base.replace(**{**file_settings, **changes})


def add_params_file_option(parser):
    """Add ``--params-file``: a ROS 2 parameter file with a calibration and filter settings."""
    parser.add_argument('--params-file', metavar='FILE',
                        help='ROS 2 parameter file (from calibrate or tune): its calibration.* '
                             'parameters calibrate the samples, its filter settings replace '
                             'the defaults (options given here still win)')


def params_from_file(args):
    """Return ``({setting: value}, SensorModel)`` from ``--params-file``, read once.

    Every ``ros__parameters`` section of the file counts, in file order (a
    later one wins).  Names that are neither a filter setting nor a
    calibration parameter get a warning on stderr.

    Raises
    ------
    SettingsError
        If the file is not a parameter file or a value is malformed.

    """
    path = getattr(args, 'params_file', None)
    if path is None:
        return {}, sensor_model.IDENTITY
    cached = getattr(args, '_params_from_file', None)
    if cached is not None:
        return cached
    import yaml

    try:
        with open(path, encoding='utf-8') as stream:
            tree = yaml.safe_load(stream)
    except yaml.YAMLError as error:
        raise SettingsError(f'{path}: not YAML: {error}') from None
    values = {}
    for _, section in params_file.node_sections(tree):
        values.update(section)
    if not values:
        raise SettingsError(f'{path}: no "ros__parameters" section (a ROS 2 parameter file '
                            'starts "/**:" then "  ros__parameters:")')
    setting_names = {field.name for field in filter_settings.FilterSettings.fields()}
    settings = {name: value for name, value in values.items() if name in setting_names}
    for name in values:
        if name not in setting_names and name not in sensor_model.PARAMETERS:
            print(f'warning: {path}: unknown parameter {name!r} ignored', file=sys.stderr)
    try:
        model = sensor_model.from_params(values)
        filter_settings.FilterSettings().replace(**settings)
    except SettingsError as error:
        raise SettingsError(f'{path}: {error}') from None
    setattr(args, '_params_from_file', (settings, model))
    return settings, model


def add_input_options(parser):
    """Add ``--topic``, the Imu topic read from bags."""
    parser.add_argument('--topic', default=bag.DEFAULT_TOPIC,
                        help='sensor_msgs/Imu topic in bag inputs (default %(default)s)')


def read_inputs(args, paths, calibrated=True):
    """Read recordings (CSV or bag, by path) with the command's ``--topic``.

    A recording whose samples look like other units than SI (an
    accelerometer in g, a gyro in deg/s) gets a warning on stderr; it is
    used as it is.  With ``--params-file`` and ``calibrated`` the samples
    are calibrated by its sensor model.
    """
    # calibrate reads its --mag-topic from bags too (the raw field, by default).
    mag_topic = getattr(args, 'mag_topic', bag.MAG_TOPIC)
    recordings = [bag.read_recording(path, args.topic, mag_topic=mag_topic) for path in paths]
    for path, rec in zip(paths, recordings):
        for doubt in input_checks.recording_unit_doubts(rec):
            print(f'warning: {path}: {doubt}', file=sys.stderr)
    _, model = params_from_file(args)
    if model.is_identity or not calibrated:
        return recordings
    return [sensor_model.apply(rec, model) for rec in recordings]


class Progress:
    """A one-line progress bar on stderr, drawn only when stderr is a terminal.

    Parameters
    ----------
    label : str
    total : int
        Expected count; the bar stops short of 100 % until :meth:`close`
        when the count passes it.
    enabled : bool
        False (``--json``) keeps it silent even on a terminal.

    """

    WIDTH = 30

    def __init__(self, label, total, enabled=True):
        self.label = label
        self.total = max(1, total)
        self.enabled = enabled and sys.stderr.isatty()
        self._shown = -1

    def __call__(self, done):
        """Redraw for ``done`` items if the bar moved."""
        fraction = min(done / self.total, 0.99)
        filled = int(fraction * self.WIDTH)
        if not self.enabled or filled == self._shown:
            return
        self._shown = filled
        bar = '#' * filled + '.' * (self.WIDTH - filled)
        sys.stderr.write(f'\r{self.label} [{bar}] {fraction:4.0%}')
        sys.stderr.flush()

    def close(self):
        """Finish the line."""
        if self.enabled and self._shown >= 0:
            sys.stderr.write(f'\r{self.label} [{"#" * self.WIDTH}] 100%\n')
            sys.stderr.flush()


def add_json_option(parser):
    """Add ``--json``, the same for every command."""
    parser.add_argument('--json', action='store_true',
                        help='print the result as one JSON document on stdout instead of text')


def finish(args, payload, text):
    """Print the command's result: ``payload`` as JSON with ``--json``, else ``text``; return 0."""
    if args.json:
        json.dump(payload, sys.stdout, indent=2, allow_nan=True)
        sys.stdout.write('\n')
    else:
        print(text)
    return 0
