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

"""Online relative heading of two 6-axis filters from the hinge constraint."""

import math

import numpy as np

from imu_dcm_fusion.core import metrics


class RelativeHeading:
    """Kalman filter of the turn ``delta`` between two filters' worlds and its drift rate.

    Each 6-axis filter's heading drifts on its own; the hinge axis seen by
    both sensors is one line, so ``R_p j1 = Rz(delta) R_d j2`` measures
    ``delta`` by the angle between the horizontal parts of the two world
    axes (Laidig et al. 2017 fit the same constraint over windows).  The
    state is ``(delta, d delta/dt)``: the drift of a 6-axis heading is
    nearly a constant rate (its residual vertical gyro offset), so the rate
    carries the estimate through stretches where the axis is near vertical.

    Parameters
    ----------
    measurement_sigma_rad : float
        Error of one correlation time's worth of measurements for a
        horizontal axis (tilt errors, axis errors, a joint that is not an
        ideal hinge).
    correlation_s : float
        How long measurement errors stay alike; a sample's variance is
        scaled by ``correlation_s / dt`` so that the information per second
        does not depend on the sample rate.
    rate_walk_rad_s2 : float
        Random walk of the drift rate, rad/s/sqrt(s).
    angle_walk_rad : float
        Random walk of ``delta`` itself, rad/sqrt(s).
    min_horizontal : float
        Below this horizontal length of either world axis (sine of its
        elevation's complement) a sample is not a measurement.
    initial_rate_sigma_rad_s : float
        Uncertainty of the drift rate at the start.

    """

    def __init__(self, measurement_sigma_rad, correlation_s, rate_walk_rad_s2, angle_walk_rad,
                 min_horizontal, initial_rate_sigma_rad_s):
        self._sigma = measurement_sigma_rad
        self._correlation = correlation_s
        self._rate_walk = rate_walk_rad_s2
        self._angle_walk = angle_walk_rad
        self._min_horizontal = min_horizontal
        self._rate_sigma0 = initial_rate_sigma_rad_s
        self.reset()

    def reset(self):
        """Forget the heading."""
        self.x = np.zeros(2)
        self.p = np.zeros((2, 2))
        self.known = False
        self.held = True
        self._t = None

    def start(self, t_s, heading_rad, sigma_rad):
        """Start from a heading found elsewhere (a window fit), drift rate unknown."""
        self.x = np.array([heading_rad, 0.0])
        self.p = np.diag([sigma_rad ** 2, self._rate_sigma0 ** 2])
        self.known = True
        self._t = t_s

    @property
    def heading_rad(self):
        """Return the current ``delta`` (0 while unknown)."""
        return float(metrics.wrap_angle_rad(self.x[0]))

    @property
    def time_s(self):
        """Return the time of the last update (None before the first)."""
        return self._t

    @property
    def sigma_rad(self):
        """Return the standard deviation of ``delta`` (that of a uniform angle while unknown)."""
        return math.sqrt(self.p[0, 0]) if self.known else math.pi / math.sqrt(3.0)

    def _predict(self, t_s):
        """Advance the state to ``t_s``; return the time step."""
        dt = 0.0 if self._t is None else max(t_s - self._t, 0.0)
        self._t = t_s
        if dt == 0.0 or not self.known:
            return dt
        # Constant-rate model: x <- F x, P <- F P F^T + Q (plain floats: one call per sample).
        (p00, p01), (_, p11) = self.p
        walk = self._rate_walk ** 2
        p00 += dt * (2.0 * p01 + dt * p11) + self._angle_walk ** 2 * dt + walk * dt ** 3 / 3.0
        p01 += dt * p11 + walk * dt ** 2 / 2.0
        p11 += walk * dt
        self.p = np.array([[p00, p01], [p01, p11]])
        self.x = np.array([self.x[0] + dt * self.x[1], self.x[1]])
        return dt

    def update(self, t_s, world_axis_prox, world_axis_dist):
        """Advance to ``t_s`` and use one pair of world axes.

        Parameters
        ----------
        t_s : float
        world_axis_prox, world_axis_dist : sequence of 3 float
            ``R_p j1`` and ``R_d j2`` (the distal one before the turn).

        """
        dt = self._predict(t_s)
        ax, ay = float(world_axis_prox[0]), float(world_axis_prox[1])
        bx, by = float(world_axis_dist[0]), float(world_axis_dist[1])
        h_a, h_b = math.hypot(ax, ay), math.hypot(bx, by)
        self.held = min(h_a, h_b) < self._min_horizontal
        if self.held:
            return
        measured = math.atan2(bx * ay - by * ax, bx * ax + by * ay)
        # An axis tilt error e moves the horizontal direction by about e / h.
        variance = (self._sigma ** 2 * 0.5 * (1.0 / h_a ** 2 + 1.0 / h_b ** 2)
                    * self._correlation / max(dt, 1e-3))
        if not self.known:
            self.start(t_s, measured, math.sqrt(variance))
            return
        x0, x1 = self.x
        innovation = (measured - x0 + math.pi) % (2.0 * math.pi) - math.pi
        (p00, p01), (_, p11) = self.p
        s = p00 + variance
        k0, k1 = p00 / s, p01 / s
        self.x = np.array([(x0 + k0 * innovation + math.pi) % (2.0 * math.pi) - math.pi,
                           x1 + k1 * innovation])
        self.p = np.array([[p00 - k0 * p00, p01 - k0 * p01], [p01 - k0 * p01, p11 - k1 * p01]])
