"""The range measurement model of the Kalman filters: h(x) and its Jacobian H = dh/dx.

h(x) is what the particle filter compares the echoes with (paper eq. 18, y_m^j(x)): the sonar
reading cast in the known map from pose x = (x, y, theta) by the same ray caster
(:meth:`wcnav.geometry.Sonar.read`). A reading is the nearest echo of its cone's rays, so h_j is
the range t of the winning ray, whose origin o and direction d move with the pose:

    o = p + R(theta) o_chair,   d = (cos(theta + a), sin(theta + a)),   hit point q = o + t d.

If the ray ends on a surface with normal n at q (a rectangle's face — walls and boxes — or a
circle's radius — cylinders), differentiating n . (q - q_0) = 0 gives one formula for every shape:

    dt/dx = -n_x / (n . d),   dt/dy = -n_y / (n . d),   dt/dtheta = -((q - p) x n) / (n . d)

(``x`` the planar cross product). A ray that reads the maximum range (no echo) or starts inside
an obstacle (0) has H = 0. ``jacobian = "central"`` gives central differences of h instead.
"""
from __future__ import annotations

import numpy as np

CENTRAL_STEP = (1e-6, 1e-6, 1e-6)     # m, m, rad


class RangeModel:
    """h(x) and H(x) of a sonar array in a known map."""

    def __init__(self, sonar, known_map, jacobian: str = "analytic"):
        if jacobian not in ("analytic", "central"):
            raise ValueError(f"jacobian: expected 'analytic' or 'central' (got {jacobian!r})")
        self.sonar = sonar
        self.map = known_map
        self.method = jacobian
        self._rays = np.empty((1, len(sonar.ray_x)))

    @property
    def max_range(self) -> float:
        return self.sonar.max_range

    def expected(self, poses, sensors=None) -> np.ndarray:
        """h for each pose (P, 3) -> (P, S_used): the noise-free readings of ``sensors`` (a mask)."""
        return self.sonar.read(self.map, np.asarray(poses, float).reshape(-1, 3), sensors=sensors)

    def jacobian(self, pose, sensors=None) -> tuple[np.ndarray, np.ndarray]:
        """(h, H) at one pose: h (k,) and H (k, 3) for the k sensors of the mask ``sensors``."""
        pose = np.asarray(pose, float)
        if self.method == "central":
            return self.expected(pose, sensors)[0], self.central(pose, sensors)
        rays = self._rays
        h = self.sonar.read(self.map, pose, rays_out=rays, sensors=sensors)[0]
        ray_x, ray_y, ray_angle, group = self._rays_of(sensors)
        r = rays[0, :len(ray_x)]
        H = np.zeros((len(h), 3))
        x, y, th = pose
        c, s = np.cos(th), np.sin(th)
        for j in range(len(h)):
            t = h[j]
            if not 0.0 < t < self.max_range:
                continue
            k = np.flatnonzero(group == j)
            k = k[np.argmin(r[k])]                 # the winning ray (the caster's min)
            ox = x + c * ray_x[k] - s * ray_y[k]
            oy = y + s * ray_x[k] + c * ray_y[k]
            dx, dy = np.cos(th + ray_angle[k]), np.sin(th + ray_angle[k])
            qx, qy = ox + t * dx, oy + t * dy
            nx, ny = self.normal(qx, qy)
            nd = nx * dx + ny * dy
            if abs(nd) < 1e-12:                      # grazing: range not differentiable
                continue
            H[j] = (-nx / nd, -ny / nd, -((qx - x) * ny - (qy - y) * nx) / nd)
        return h, H

    def central(self, pose, sensors=None, step=CENTRAL_STEP) -> np.ndarray:
        """Central differences of h, (k, 3): six poses cast in one call."""
        pose = np.asarray(pose, float)
        e = np.diag(np.asarray(step, float))
        hp = self.expected(np.concatenate([pose + e, pose - e]), sensors)
        return ((hp[:3] - hp[3:]) / (2.0 * np.asarray(step)[:, None])).T

    def normal(self, qx: float, qy: float) -> tuple[float, float]:
        """Unit normal of the known map's surface through the point (qx, qy): the shape with the
        smallest |signed distance| there; a rectangle's face is the one the point is nearest."""
        best, n = np.inf, (0.0, 0.0)
        for cx, cy, hx, hy, rc, rs in self.map.rects[:, :6]:
            lx = rc * (qx - cx) + rs * (qy - cy)
            ly = -rs * (qx - cx) + rc * (qy - cy)
            ex, ey = abs(lx) - hx, abs(ly) - hy
            sdf = np.hypot(max(ex, 0.0), max(ey, 0.0)) + min(max(ex, ey), 0.0)
            if abs(sdf) < best:
                best = abs(sdf)
                if ex > ey:
                    n = (rc * np.sign(lx), rs * np.sign(lx))          # local (+-1, 0)
                else:
                    n = (-rs * np.sign(ly), rc * np.sign(ly))         # local (0, +-1)
        for cx, cy, rad in self.map.circles:
            dist = np.hypot(qx - cx, qy - cy)
            if abs(dist - rad) < best and dist > 0.0:
                best = abs(dist - rad)
                n = ((qx - cx) / dist, (qy - cy) / dist)
        return n

    def _rays_of(self, sensors):
        s = self.sonar
        if sensors is None or np.all(sensors):
            return s.ray_x, s.ray_y, s.ray_angle, s.group
        keep = np.asarray(sensors, bool)[s.group]
        ids = np.flatnonzero(sensors)
        return s.ray_x[keep], s.ray_y[keep], s.ray_angle[keep], np.searchsorted(ids, s.group[keep])
