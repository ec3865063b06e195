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
        # the analytic Jacobian is that of the winning ray: the model reads the cone with rays
        self.sonar = sonar.with_cone("rays") if getattr(sonar, "cone", "rays") != "rays" else sonar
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
        h, q, d, _ = self.hits(pose[None], sensors)
        h, q, d = h[0], q[0], d[0]
        n, _ = self.surfaces(q)
        nd = np.einsum("ij,ij->i", n, d)
        ok = (h > 0.0) & (h < self.max_range) & (np.abs(nd) > 1e-12)   # grazing: not differentiable
        nd = np.where(ok, nd, 1.0)
        v = q - pose[:2]
        H = -np.column_stack([n[:, 0], n[:, 1], v[:, 0] * n[:, 1] - v[:, 1] * n[:, 0]]) / nd[:, None]
        H[~ok] = 0.0
        return h, H

    def central(self, pose, sensors=None, step=CENTRAL_STEP) -> np.ndarray:
        """Central differences of h, (k, 3): six poses cast in one call."""
        pose = np.asarray(pose, float)
        e = np.diag(np.asarray(step, float))
        hp = self.expected(np.concatenate([pose + e, pose - e]), sensors)
        return ((hp[:3] - hp[3:]) / (2.0 * np.asarray(step)[:, None])).T

    def hits(self, poses, sensors=None):
        """The winning ray of each sensor at each pose (P, 3): its reading h (P, k), hit point
        q (P, k, 2), direction d (P, k, 2), and whether it is an echo (0 < h < max range)."""
        poses = np.asarray(poses, float).reshape(-1, 3)
        ray_x, ray_y, ray_angle, group = self._rays_of(sensors)
        if self._rays.shape[0] < len(poses):
            self._rays = np.empty((len(poses), len(self.sonar.ray_x)))
        rays = self._rays[:len(poses)]
        h = self.sonar.read(self.map, poses, rays_out=rays, sensors=sensors)
        r = rays[:, :len(ray_x)]
        k = h.shape[1]
        masked = np.where(group[None, :] == np.arange(k)[:, None, None], r[None], np.inf)   # (k, P, R)
        win = np.argmin(masked, axis=2).T                                                    # (P, k)
        th = poses[:, 2:3] + ray_angle[win]
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        ox = poses[:, 0:1] + c * ray_x[win] - s * ray_y[win]
        oy = poses[:, 1:2] + s * ray_x[win] + c * ray_y[win]
        d = np.stack([np.cos(th), np.sin(th)], axis=-1)
        q = np.stack([ox, oy], axis=-1) + h[..., None] * d
        return h, q, d, (h > 0.0) & (h < self.max_range)

    def surfaces(self, q) -> tuple[np.ndarray, np.ndarray]:
        """For points q (..., 2) on the known map's surfaces: the unit normal (..., 2) and an id
        (...,) of the surface each lies on — the shape with the smallest |signed distance| there,
        and for a rectangle the face (id 4 k + face) nearest to the point; a circle k is id
        4 n_rects + k."""
        q = np.asarray(q, float)
        pts = q.reshape(-1, 2)
        best = np.full(len(pts), np.inf)
        n = np.zeros((len(pts), 2))
        ids = np.full(len(pts), -1, dtype=np.int64)
        for i, (cx, cy, hx, hy, rc, rs) in enumerate(self.map.rects[:, :6]):
            lx = rc * (pts[:, 0] - cx) + rs * (pts[:, 1] - cy)
            ly = -rs * (pts[:, 0] - cx) + rc * (pts[:, 1] - cy)
            ex, ey = np.abs(lx) - hx, np.abs(ly) - hy
            sdf = np.abs(np.hypot(np.maximum(ex, 0.0), np.maximum(ey, 0.0)) + np.minimum(np.maximum(ex, ey), 0.0))
            xface = ex > ey
            sx, sy = np.sign(lx), np.sign(ly)
            nx = np.where(xface, rc * sx, -rs * sy)       # local (+-1, 0) or (0, +-1) in the world
            ny = np.where(xface, rs * sx, rc * sy)
            face = np.where(xface, np.where(sx > 0, 0, 1), np.where(sy > 0, 2, 3))
            better = sdf < best
            best = np.where(better, sdf, best)
            n[better] = np.column_stack([nx, ny])[better]
            ids[better] = 4 * i + face[better]
        base = 4 * len(self.map.rects)
        for i, (cx, cy, rad) in enumerate(self.map.circles):
            dist = np.hypot(pts[:, 0] - cx, pts[:, 1] - cy)
            better = (np.abs(dist - rad) < best) & (dist > 0.0)
            best = np.where(better, np.abs(dist - rad), best)
            safe = np.where(dist > 0.0, dist, 1.0)
            n[better] = np.column_stack([(pts[:, 0] - cx) / safe, (pts[:, 1] - cy) / safe])[better]
            ids[better] = base + i
        return n.reshape(q.shape), ids.reshape(q.shape[:-1])

    def _rays_of(self, sensors):
        s = self.sonar
        if sensors is None or np.all(sensors):
            return s.ray_x, s.ray_y, s.ray_angle, s.group
        keep = np.asarray(sensors, bool)[s.group]
        ids = np.flatnonzero(sensors)
        return s.ray_x[keep], s.ray_y[keep], s.ray_angle[keep], np.searchsorted(ids, s.group[keep])
