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

"""The recording CSV file format: read and write :class:`~imu_dcm_fusion.core.recording.Recording`.

A recording CSV has one header line and comma-separated columns:

=============== ====== ==========================================================
column          unit   meaning
=============== ====== ==========================================================
time            s      sample time, strictly increasing
gx, gy, gz      rad/s  gyroscope, sensor frame, bias not removed
ax, ay, az      m/s^2  specific force, sensor frame (+9.81 on z lying flat)
qw, qx, qy, qz  1      optional truth, sensor->ENU, Hamilton; empty = unknown
moving          0/1    optional: 1 where the sample is scored (in motion)
temperature_c   deg C  optional: die temperature of the IMU at the sample
mx, my, mz      T      optional: magnetic field, sensor frame; empty = no new sample
=============== ====== ==========================================================

Columns may come in any order; unknown columns are ignored.  A name ending
in ``.gz`` is read and written gzip-compressed.  This is the format of the
BROAD trials in ``shared/data/broad``.
"""


import csv
import gzip
import io
import math
from pathlib import Path

import numpy as np

from imu_dcm_fusion.core.recording import Recording

REQUIRED_COLUMNS = ('time', 'gx', 'gy', 'gz', 'ax', 'ay', 'az')
TRUTH_COLUMNS = ('qw', 'qx', 'qy', 'qz')
MOVING_COLUMN = 'moving'
TEMPERATURE_COLUMN = 'temperature_c'
MAG_COLUMNS = ('mx', 'my', 'mz')


class RecordingError(ValueError):
    """A recording file that cannot be read; the message names file and line."""


def _open_text(path, mode):
    path = Path(path)
    if path.name.endswith('.gz'):
        return io.TextIOWrapper(gzip.open(path, mode + 'b'), encoding='utf-8', newline='')
    return open(path, mode, encoding='utf-8', newline='')


def _parse_float(text, path, line, column):
    try:
        value = float(text)
    except ValueError:
        raise RecordingError(f'{path}:{line}: column {column!r}: not a number: {text!r}') from None
    if not math.isfinite(value):
        raise RecordingError(f'{path}:{line}: column {column!r}: not finite: {text!r}')
    return value


def read_csv(path):
    """Read a recording CSV (plain or ``.gz``).

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        If the file cannot be opened or decompressed, a required column is
        missing, a row is short or holds a non-number, or time does not
        increase; the message names the file and the line.

    """
    path = Path(path)
    try:
        with _open_text(path, 'r') as stream:
            return _read_rows(csv.reader(stream), path)
    except (OSError, EOFError, UnicodeDecodeError, csv.Error) as error:
        raise RecordingError(f'{path}: cannot read: {error}') from None


def _read_rows(reader, path):
    header = next(reader, None)
    if header is None:
        raise RecordingError(f'{path}:1: empty file, expected a header line')
    header = [name.strip() for name in header]
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise RecordingError(f'{path}:1: missing column(s) {", ".join(missing)}')
    index = {name: header.index(name) for name in header}
    has_truth = all(name in index for name in TRUTH_COLUMNS)
    has_moving = MOVING_COLUMN in index
    has_temperature = TEMPERATURE_COLUMN in index
    has_mag = all(name in index for name in MAG_COLUMNS)
    required = [index[name] for name in REQUIRED_COLUMNS]
    truth = [index[name] for name in TRUTH_COLUMNS] if has_truth else []
    mag = [index[name] for name in MAG_COLUMNS] if has_mag else []
    width = max(index.values()) + 1

    values, truth_rows, moving, temperature, mag_rows = [], [], [], [], []
    for line, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) < width:
            raise RecordingError(f'{path}:{line}: expected {width} fields, got {len(row)}')
        values.append([_parse_float(row[i], path, line, header[i]) for i in required])
        if has_truth:
            truth_rows.append(_optional_row(row, truth, header, path, line))
        if has_mag:
            mag_rows.append(_optional_row(row, mag, header, path, line))
        if has_moving:
            moving.append(_parse_float(row[index[MOVING_COLUMN]], path, line, MOVING_COLUMN) != 0)
        if has_temperature:
            temperature.append(_parse_float(row[index[TEMPERATURE_COLUMN]], path, line,
                                            TEMPERATURE_COLUMN))

    if not values:
        raise RecordingError(f'{path}:2: no samples after the header')
    data = np.array(values)
    time_s = data[:, 0]
    bad = np.flatnonzero(np.diff(time_s) <= 0.0)
    if len(bad):
        raise RecordingError(f'{path}:{bad[0] + 3}: time does not increase '
                             f'({time_s[bad[0]]!r} then {time_s[bad[0] + 1]!r})')
    return Recording(
        time_s=time_s,
        gyro_rad_s=data[:, 1:4],
        accel_m_s2=data[:, 4:7],
        truth_wxyz=np.array(truth_rows) if has_truth else None,
        moving=np.array(moving, dtype=bool) if has_moving else None,
        name=str(path),
        temperature_c=np.array(temperature) if has_temperature else None,
        mag_t=np.array(mag_rows) if has_mag else None,
    )


def _optional_row(row, columns, header, path, line):
    """Return the numbers in ``columns`` of a row, or NaNs where all of them are empty."""
    cells = [row[i].strip() for i in columns]
    if not any(cells):
        return [math.nan] * len(columns)
    return [_parse_float(c, path, line, header[i]) for c, i in zip(cells, columns)]


def write_csv(recording, path):
    """Write a recording in the CSV format this module reads.

    Parameters
    ----------
    recording : Recording
    path : str or pathlib.Path
        A name ending in ``.gz`` is gzip-compressed.

    """
    header = list(REQUIRED_COLUMNS)
    columns = [recording.time_s[:, None], recording.gyro_rad_s, recording.accel_m_s2]
    if recording.truth_wxyz is not None:
        header += TRUTH_COLUMNS
        columns.append(recording.truth_wxyz)
    if recording.moving is not None:
        header.append(MOVING_COLUMN)
        columns.append(recording.moving[:, None].astype(float))
    if recording.temperature_c is not None:
        header.append(TEMPERATURE_COLUMN)
        columns.append(recording.temperature_c[:, None])
    if recording.mag_t is not None:
        header += MAG_COLUMNS
        columns.append(recording.mag_t)
    table = np.hstack(columns)
    with _open_text(path, 'w') as stream:
        writer = csv.writer(stream, lineterminator='\n')
        writer.writerow(header)
        for row in table:
            writer.writerow(['' if math.isnan(v) else repr(float(v)) for v in row])
