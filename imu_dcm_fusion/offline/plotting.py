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

"""Euler angles over time for several estimators, like the paper's Figs. 2 and 4.

matplotlib is imported inside :func:`plot_euler` and drives a bare
``Figure`` with the Agg canvas, so no display, no pyplot state and no
global backend switch are involved.
"""

import numpy as np

from imu_dcm_fusion.core import quaternion
from imu_dcm_fusion.offline.report import AXES

# Noisy estimators first, so that the quiet ones are drawn on top of them.
STYLES = {
    'accel': {'color': '#ff7f0e', 'label': 'accel only', 'alpha': 0.6},
    'full': {'color': '#2ca02c', 'label': 'gyro & accel (full)', 'alpha': 0.8},
    'gyro': {'color': '#1f77b4', 'label': 'gyro only'},
    'pi': {'color': '#d62728', 'label': 'gyro & accel & PI'},
}
TRUTH_STYLE = {'color': 'black', 'linestyle': '--', 'label': 'ground truth'}


def _break_wraps_deg(angle_deg):
    """Insert NaN where an angle wraps by more than 180 deg, so no vertical line is drawn."""
    angle = np.array(angle_deg, dtype=float)
    jumps = np.abs(np.diff(angle)) > 180.0
    angle[1:][jumps] = np.nan
    return angle


def plot_euler(rec, estimates, out, title=None, dpi=100):
    """Plot roll, pitch and yaw over time and save the figure.

    Parameters
    ----------
    rec : Recording
        Its truth, when present, is drawn too.
    estimates : dict
        Estimator name -> (N, 4) orientations; names of ``STYLES`` get their
        colours and legend labels, others matplotlib's defaults.
    out : str or pathlib.Path
        Image file; the format follows its suffix (``.png``, ``.svg``, ...).
    title : str, optional
        Defaults to the recording's name.
    dpi : int

    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    time_s = np.asarray(rec.time_s) - rec.time_s[0]
    figure = Figure(figsize=(11.0, 8.0), layout='constrained')
    FigureCanvasAgg(figure)
    axes = figure.subplots(3, 1, sharex=True)
    series = sorted(estimates.items(), key=lambda item: list(STYLES).index(item[0])
                    if item[0] in STYLES else len(STYLES))
    if rec.truth_wxyz is not None:
        series.append(('truth', rec.truth_wxyz))
    for name, q in series:
        style = TRUTH_STYLE if name == 'truth' else STYLES.get(name, {'label': name})
        euler_deg = np.degrees(quaternion.to_euler(q))
        for i, axis in enumerate(axes):
            axis.plot(time_s, _break_wraps_deg(euler_deg[:, i]), linewidth=0.8, **style)
    for axis, name in zip(axes, AXES):
        axis.set_ylabel(f'{name}, deg')
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel('time, s')
    # Outside the axes: inside it would hide the data of some trial or other.
    figure.legend(*axes[0].get_legend_handles_labels(), loc='outside lower center',
                  fontsize='small', ncols=len(series))
    figure.suptitle(title if title is not None else rec.name)
    figure.savefig(out, dpi=dpi)
