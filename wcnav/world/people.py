"""Pedestrians: people who walk a route, seen by the sonar, absent from the agent's map (docs/people.md).

Each person (``[[people]]``, :class:`wcnav.config.Person`) is a disc walking the polyline from
its start through its route; ``repeat`` closes it into a cycle (``loop``: back to the start;
``back-and-forth``: the route walked back) or stops at the last waypoint (``once``).

- ``scripted``: at its preferred speed v0 along the polyline, exactly (the position is a
  function of time: both worlds agree to the bit); it ignores the chair — the hard case.
- ``social``: the social force model of Helbing & Molnar, "Social force model for pedestrian
  dynamics", Phys. Rev. E 51, 4282 (1995), integrated every :data:`STEP` s (semi-implicit Euler):

  dv_a/dt = (v0_a e_a - v_a) / tau                                        (eq. 2, the goal)
          + sum_b w(e_a, -f_ab) f_ab,  f_ab = -grad_{r_ab} V0 exp(-b / sigma)   (eqs. 3-4, people)
          + sum_B f_aB,                f_aB = -grad_{r_aB} U0 exp(-|r_aB| / R)  (eq. 5, borders)

  with 2b = sqrt((|r_ab| + |r_ab - v_b dt_b|)^2 - (v_b dt_b)^2) (the ellipse of b's next step,
  v_b b's velocity), r_aB from the nearest point of border B (every obstacle, and the chair's
  footprint: the chair is a moving border) to a, w = 1 for forces from within the field of view
  2 phi and c outside (eq. 6), and |v_a| capped at 1.3 v0_a (eq. 11). The paper's parameters:
  tau = 0.5 s, V0 = 2.1 m^2/s^2, sigma = 0.3 m, dt_b = 2 s, U0 = 10 m^2/s^2, R = 0.2 m,
  2 phi = 200 deg, c = 0.5; preferred speeds N(1.34, 0.26^2) m/s. A waypoint counts as reached
  within :data:`WAYPOINT_RADIUS`.

  Two changes for people who are discs, not points (H&M's pedestrians are points: with their
  sigma, two of them pass 0.3-0.45 m apart centre to centre, and 0.25 m discs would overlap):
  the distance between two people is between the discs' edges — r_ab is replaced by
  r'_ab = r_ab - (r_a + r_b) r_ab/|r_ab| (eq. 4 at r'_ab), the gap at least :data:`MIN_GAP` —
  as in the body-size model of Helbing, Farkas & Vicsek (Nature 407, 487, 2000); and the
  fluctuation term of eq. (1), which H&M leave unquantified, is a seeded Gaussian acceleration
  of :data:`FLUCTUATION` m/s^2 per axis, drawn every step, that breaks exact symmetry (two people
  meeting exactly head on would otherwise stop face to face for ever).

  With ``detour`` set (off by default: measured, docs/people.md), the chair not being on a
  person's route, H&M's desired direction (the shortest way to the
  next waypoint, their Sec. II) is taken round it (:func:`detour`): when the straight line to the
  waypoint crosses the chair's footprint grown by the person's radius and R, e_a points at the
  tangent corner of that grown rectangle (the shortest path round a convex obstacle runs through
  its tangent corners; within :data:`WAYPOINT_RADIUS` of it, at the next corner or the waypoint),
  on the shorter side whose corner leaves the disc clear of the map and is reached from the
  chair's own corner without crossing an obstacle; with neither side clear, the waypoint as
  before (they wait). Without it a
  person whose waypoint lies behind a chair standing at a wall could stand before it for good, in
  the equilibrium of the goal's force and the chair's corner (issue 31, twelfth round;
  docs/people.md).

  The borders' force (eq. 5) is H&M's as published, from the person's centre: U0 and R are theirs
  for point pedestrians, and taken from the disc's edge they held every person 0.25 m further
  off every border than H&M's — in a 2 m corridor no social person could pass a chair standing
  against its right wall (issue 31, fifth round; tests/test_people.py). Contact is the discs'.

A person without a ``speed`` draws one from the paper's distribution (clipped to 0.5-2.0 m/s)
from a stream of the run's seed of its own, so the world's other random draws do not change.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from wcnav import geometry
from wcnav.config.people import polyline
from wcnav.geometry.kernels import segment_distance

TAU = 0.5                   # s, relaxation time (H&M 1995)
V0_PEOPLE = 2.1             # m^2/s^2, V0_ab
SIGMA = 0.3                 # m
U0_BORDER = 10.0            # m^2/s^2, U0_aB
R_BORDER = 0.2              # m
STEP_TIME = 2.0             # s, the Delta t of b's step in the ellipse
PHI = math.radians(100.0)   # half the field of view (2 phi = 200 deg)
C_OUTSIDE = 0.5             # weight of forces from behind
MAX_SPEED = 1.3             # v_max = this x v0
SPEED_MEAN, SPEED_STD, SPEED_RANGE = 1.34, 0.26, (0.5, 2.0)
STEP = 0.01                 # s, the crowd's step in both worlds
MIN_GAP = 1e-3              # m, the smallest gap between discs the forces see (overlap: this)
FLUCTUATION = 0.05          # m/s^2, std of the fluctuation term per axis
WAYPOINT_RADIUS = 0.3       # m, a social person's waypoint is reached within this
_KEY = 0x9E0B1E             # the speeds' random stream
NO_RECTS = np.zeros((0, 4, 2))   # no rectangles: clearance against the people's discs alone


def waiting_clearance(crowd, footprint, pose, wait_near: float) -> float:
    """The footprint's true clearance at ``pose`` to the nearest person, for the ending's
    ``[episode] wait_near`` (inf: no people, or ``wait_near`` = 0 and the people are not asked)."""
    if crowd is None or not wait_near:
        return math.inf
    return float(geometry.clearance_at(footprint, pose[0], pose[1], pose[2], NO_RECTS, crowd.discs()))


def nearest_on_rects(p: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Nearest points (P, N, 2) of oriented rectangles (map rows: cx, cy, hx, hy, cos, sin, ...)
    to points (P, 2); a point inside a rectangle is its own nearest point."""
    dx = p[:, None, 0] - rects[None, :, 0]
    dy = p[:, None, 1] - rects[None, :, 1]
    c, s = rects[None, :, 4], rects[None, :, 5]
    lx = np.clip(c * dx + s * dy, -rects[None, :, 2], rects[None, :, 2])
    ly = np.clip(-s * dx + c * dy, -rects[None, :, 3], rects[None, :, 3])
    return np.stack([rects[None, :, 0] + c * lx - s * ly, rects[None, :, 1] + s * lx + c * ly], axis=-1)


def nearest_on_circles(p: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Nearest points (P, K, 2) of circles (cx, cy, r) to points (P, 2)."""
    d = p[:, None, :] - circles[None, :, :2]
    n = np.hypot(d[..., 0], d[..., 1])
    scale = np.minimum(circles[None, :, 2] / np.where(n > 0.0, n, 1.0), 1.0)
    return circles[None, :, :2] + d * scale[..., None]


def gap(r: np.ndarray, size) -> np.ndarray:
    """Vectors r (..., 2) shortened by ``size`` (...) along themselves, to at least MIN_GAP long:
    from a point to a disc's edge (module docstring). A zero vector stays zero."""
    n = np.hypot(r[..., 0], r[..., 1])
    g = np.maximum(n - size, MIN_GAP)
    return r * np.where(n > 0.0, g / np.where(n > 0.0, n, 1.0), 0.0)[..., None]


def border_force(r_aB: np.ndarray) -> np.ndarray:
    """f_aB = -grad U0 exp(-|r|/R) = (U0 / R) exp(-|r|/R) r/|r| for vectors r_aB (..., 2); 0 at |r| = 0."""
    d = np.hypot(r_aB[..., 0], r_aB[..., 1])
    mag = np.where(d > 0.0, U0_BORDER / R_BORDER * np.exp(-d / R_BORDER) / np.where(d > 0.0, d, 1.0), 0.0)
    return r_aB * mag[..., None]


def semi_minor(r_ab: np.ndarray, y_b: np.ndarray) -> np.ndarray:
    """b of eq. (4): 2b = sqrt((|r| + |r - y|)^2 - |y|^2), y = v_b dt_b."""
    n1 = np.hypot(r_ab[..., 0], r_ab[..., 1])
    n2 = np.hypot(r_ab[..., 0] - y_b[..., 0], r_ab[..., 1] - y_b[..., 1])
    ny = np.hypot(y_b[..., 0], y_b[..., 1])
    return 0.5 * np.sqrt(np.maximum((n1 + n2) ** 2 - ny ** 2, 0.0))


def people_force(r_ab: np.ndarray, y_b: np.ndarray) -> np.ndarray:
    """f_ab = -grad_r V0 exp(-b(r)/sigma) (eqs. 3-4), analytically:
    (V0/sigma) exp(-b/sigma) (|r| + |r-y|) / (4b) (r/|r| + (r-y)/|r-y|)."""
    n1 = np.hypot(r_ab[..., 0], r_ab[..., 1])
    d2 = r_ab - y_b
    n2 = np.hypot(d2[..., 0], d2[..., 1])
    b = semi_minor(r_ab, y_b)
    ok = (n1 > 0.0) & (n2 > 0.0) & (b > 0.0)
    n1s, n2s, bs = (np.where(ok, v, 1.0) for v in (n1, n2, b))
    mag = np.where(ok, V0_PEOPLE / SIGMA * np.exp(-bs / SIGMA) * (n1 + n2) / (4.0 * bs), 0.0)
    return mag[..., None] * (r_ab / n1s[..., None] + d2 / n2s[..., None])


def crosses(a: np.ndarray, b: np.ndarray, hx: float, hy: float) -> bool:
    """Does the segment a -> b (2,) meet the rectangle |x| <= hx, |y| <= hy (Liang-Barsky)?"""
    t0, t1 = 0.0, 1.0
    for k, h in ((0, hx), (1, hy)):
        u = b[k] - a[k]
        if u == 0.0:
            if abs(a[k]) > h:
                return False
            continue
        lo, hi = sorted(((-h - a[k]) / u, (h - a[k]) / u))
        t0, t1 = max(t0, lo), min(t1, hi)
        if t0 > t1:
            return False
    return True


def detour(p: np.ndarray, g: np.ndarray, radius: float, chair: np.ndarray, world: geometry.Map):
    """The point (2,) a person at p walking to g aims at to go round the chair (map row
    ``chair``), or None: the tangent corner of the footprint grown by radius + R, on
    the shorter of the two sides whose corner leaves the disc clear of ``world`` and is reached from
    the footprint's own corner without crossing an obstacle (module docstring)."""
    c, s, q = chair[4], chair[5], radius + R_BORDER
    hx, hy = chair[2] + q, chair[3] + q

    def local(v):
        return np.array([c * (v[0] - chair[0]) + s * (v[1] - chair[1]), -s * (v[0] - chair[0]) + c * (v[1] - chair[1])])
    a, b = local(p), local(g)
    if (abs(a[0]) <= hx and abs(a[1]) <= hy) or not crosses(a, b, hx, hy):
        return None
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    u, d = b - a, corners - a
    angle = np.arctan2(u[0] * d[:, 1] - u[1] * d[:, 0], d @ u)
    best, out = math.inf, None
    for k, turn in ((int(np.argmax(angle)), -1), (int(np.argmin(angle)), 1)):
        x, y = corners[k]
        w = np.array([chair[0] + c * x - s * y, chair[1] + s * x + c * y])
        near = np.concatenate([nearest_on_rects(w[None], world.rects)[0],
                               nearest_on_circles(w[None], world.circles)[0]])
        own = np.array([chair[0] + c * np.sign(x) * chair[2] - s * np.sign(y) * chair[3],
                        chair[1] + s * np.sign(x) * chair[2] + c * np.sign(y) * chair[3]])
        crossed = segment_distance(own[0], own[1], w[0], w[1], world.rect_polygons, world.circles) <= 0.0
        if (len(near) and np.hypot(*(near - w).T).min() < radius) or crossed:
            continue
        length = math.hypot(*d[k]) + math.hypot(*(b - corners[k]))
        if length < best:
            best, aim = length, corners[k]
            if math.hypot(*d[k]) < WAYPOINT_RADIUS:        # reached: on to the next corner, or g
                nxt, v = corners[(k + turn) % 4], b - corners[k]
                side = v[0] * (nxt[1] - corners[k][1]) - v[1] * (nxt[0] - corners[k][0])
                aim = nxt if side * -turn > 0.0 else b
            out = np.array([chair[0] + c * aim[0] - s * aim[1], chair[1] + s * aim[0] + c * aim[1]])
    return out


def view_weight(e: np.ndarray, f: np.ndarray) -> np.ndarray:
    """w(e, f) of eq. (6): 1 if e . f >= |f| cos phi (the source of the force -f... is in view), else c.
    Called with f = -f_ab: the direction from a towards b."""
    dot = e[..., 0] * f[..., 0] + e[..., 1] * f[..., 1]
    return np.where(dot >= np.hypot(f[..., 0], f[..., 1]) * math.cos(PHI), 1.0, C_OUTSIDE)


def preferred_speeds(people, seed: int) -> np.ndarray:
    """Each person's v0: its ``speed``, else a draw of N(1.34, 0.26^2) clipped (module docstring)."""
    draws = np.random.default_rng([int(seed), _KEY]).standard_normal(len(people))
    return np.array([p.speed if p.speed is not None else
                     float(np.clip(SPEED_MEAN + SPEED_STD * z, *SPEED_RANGE)) for p, z in zip(people, draws)])


class Crowd:
    """The people of one run: positions and velocities (n, 2), advanced in :data:`STEP` s steps."""

    def __init__(self, people, static_map: geometry.Map, footprint, seed: int = 0):
        self.people = list(people)
        self.n = len(self.people)
        self.map = static_map
        x0, x1, y0, y1 = (float(v) for v in footprint)
        self._chair_rect = ((x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2)
        self.radius = np.array([p.radius for p in self.people], float)
        self.v0 = preferred_speeds(self.people, seed)
        self.seed = int(seed)
        self.social = np.array([p.behaviour == "social" for p in self.people])
        self.detours = np.array([bool(p.detour) for p in self.people])
        self.delay = np.array([p.delay for p in self.people], float)
        self.paths = [polyline(p) for p in self.people]
        self._cum = [np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))]) for pts, _ in self.paths]
        # the polylines flattened for the kernels: points, cumulative lengths, each person's offset
        self._pts = np.concatenate([pts for pts, _ in self.paths]).reshape(-1, 2)
        self._cum_flat = np.concatenate(self._cum)
        self._off = np.concatenate([[0], np.cumsum([len(pts) for pts, _ in self.paths])]).astype(np.int64)
        self._cycle = np.array([cycle for _, cycle in self.paths], bool)
        self._any_scripted, self._any_social = bool((~self.social).any()), bool(self.social.any())
        self.reset()

    def reset(self) -> None:
        self.steps = 0
        self.pos = np.array([p.start for p in self.people], float).reshape(-1, 2)
        self.vel = np.zeros((self.n, 2))
        self.goal = np.ones(self.n, np.int64)          # index into each polyline of the point walked to
        self.walked = np.zeros(self.n)                 # m, path length so far
        self._rng = np.random.default_rng([self.seed, _KEY, 1])   # the fluctuation term
    @property
    def time(self) -> float:
        return self.steps * STEP

    def discs(self) -> np.ndarray:
        """(n, 3): x, y, radius of every person now."""
        return np.column_stack([self.pos, self.radius])

    def state(self) -> tuple[tuple[float, float, float, float], ...]:
        """(x, y, vx, vy) of every person (the ground truth's ``people``)."""
        return tuple((float(p[0]), float(p[1]), float(v[0]), float(v[1])) for p, v in zip(self.pos, self.vel))

    def advance_to(self, t: float, chair_pose=None) -> bool:
        """Step until the crowd's time reaches ``t`` (s); ``chair_pose`` (x, y, theta) or None (no
        chair). True if it moved."""
        target = int(math.floor(t / STEP + 1e-9))
        moved = target > self.steps
        while self.steps < target:
            self.step(chair_pose)
        return moved

    # -- one step
    def step(self, chair_pose=None) -> None:
        t = (self.steps + 1) * STEP
        old = self.pos.copy()
        if self._any_scripted:
            _scripted(self.pos, self.vel, self.v0, self.delay, t, self._pts, self._off, self._cum_flat,
                      self._cycle, self.social)
        if self._any_social:
            self._social_step(chair_pose, t)
        self.walked += np.hypot(*(self.pos - old).T)
        self.steps += 1

    def scripted_at(self, i: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity of person i at time t along the polyline at v0 (module docstring;
        the readable definition of the compiled ``_scripted``)."""
        pts, cycle = self.paths[i]
        cum = self._cum[i]
        total = cum[-1]
        s = self.v0[i] * max(0.0, t - self.delay[i])
        if total <= 0.0:
            return pts[0].copy(), np.zeros(2)
        if cycle:
            s = math.fmod(s, total)
        elif s >= total:
            return pts[-1].copy(), np.zeros(2)
        k = int(min(np.searchsorted(cum, s, side="right") - 1, len(pts) - 2))
        seg = pts[k + 1] - pts[k]
        length = cum[k + 1] - cum[k]
        u = seg / length if length > 0.0 else np.zeros(2)
        moving = t > self.delay[i]
        return pts[k] + u * (s - cum[k]), (u * self.v0[i] if moving else np.zeros(2))

    def forces(self, chair_pose=None, t: float | None = None) -> np.ndarray:
        """The social force on every person now (n, 2), m/s^2 (module docstring; scripted rows too;
        advances each person's waypoint when reached), by the compiled kernel."""
        t = self.time if t is None else t
        out = np.empty((self.n, 2))
        _forces(self.pos, self.vel, self.radius, self.v0, self.detours, self.delay, float(t), self._pts, self._off,
                self._cycle, self.goal, self.map.rects, self.map.rect_polygons, self.map.circles,
                self._chair_row(chair_pose), chair_pose is not None, out)
        return out

    def reference_forces(self, chair_pose=None, t: float | None = None) -> np.ndarray:
        """:meth:`forces` written with the numpy functions of this module: the readable definition,
        and the kernel's oracle in the tests."""
        t = self.time if t is None else t
        p, v = self.pos, self.vel
        e = np.zeros((self.n, 2))
        desired = np.zeros(self.n)
        chair = None if chair_pose is None else self._chair_row(chair_pose)    # the detour's (map row)
        for i in range(self.n):
            pts, cycle = self.paths[i]
            g = pts[self.goal[i]]
            d = g - p[i]
            dist = math.hypot(d[0], d[1])
            while dist < WAYPOINT_RADIUS and (cycle or self.goal[i] < len(pts) - 1):
                self.goal[i] = self.goal[i] + 1
                if self.goal[i] >= len(pts):
                    self.goal[i] = 1
                g = pts[self.goal[i]]
                d = g - p[i]
                dist = math.hypot(d[0], d[1])
            if dist >= WAYPOINT_RADIUS and t >= self.delay[i]:
                e[i] = d / dist
                desired[i] = self.v0[i]
                aim = None if chair is None or not self.detours[i] else detour(p[i], g, self.radius[i], chair,
                                                                               self.map)
                if aim is not None:
                    e[i] = (aim - p[i]) / math.hypot(*(aim - p[i]))
        f = (desired[:, None] * e - v) / TAU                                   # eq. 2
        if self.n > 1:
            r_ab = gap(p[:, None, :] - p[None, :, :], self.radius[:, None] + self.radius[None, :])   # (a, b, 2)
            f_ab = people_force(r_ab, v[None, :, :] * STEP_TIME)
            f_ab[np.arange(self.n), np.arange(self.n)] = 0.0
            w = view_weight(e[:, None, :], -f_ab)
            f += (w[..., None] * f_ab).sum(axis=1)
        if len(self.map.rects):                                              # eq. 5, from the centre
            f += border_force(p[:, None, :] - nearest_on_rects(p, self.map.rects)).sum(axis=1)
        if len(self.map.circles):
            f += border_force(p[:, None, :] - nearest_on_circles(p, self.map.circles)).sum(axis=1)
        if chair_pose is not None:
            f += border_force(p - self.chair_nearest(chair_pose))
        return f

    def _chair_row(self, chair_pose) -> np.ndarray:
        """The chair's footprint at ``chair_pose`` as a map rectangle row (zeros without a chair)."""
        if chair_pose is None:
            return np.zeros(7)
        x, y, th = (float(c) for c in chair_pose)
        cx, cy, hx, hy = self._chair_rect
        c, s = math.cos(th), math.sin(th)
        return np.array([x + c * cx - s * cy, y + s * cx + c * cy, hx, hy, c, s, th])

    def chair_nearest(self, chair_pose) -> np.ndarray:
        """Nearest point (n, 2) of the chair's footprint at ``chair_pose`` to every person."""
        return nearest_on_rects(self.pos, self._chair_row(chair_pose)[None, :])[:, 0, :]

    def _social_step(self, chair_pose, t: float) -> None:
        f = self.forces(chair_pose, t)
        _move_social(self.pos, self.vel, f, self._rng.standard_normal((self.n, 2)), self.v0, self.social)


# --------------------------------------------------------------------------- compiled kernels

@numba.njit(cache=True)
def _scripted(pos, vel, v0, delay, t, pts, off, cum, cycle, social):
    """:meth:`Crowd.scripted_at` for every scripted person, in place."""
    for i in range(pos.shape[0]):
        if social[i]:
            continue
        a, b = off[i], off[i + 1]
        total = cum[b - 1]
        s = v0[i] * max(0.0, t - delay[i])
        vel[i, 0] = vel[i, 1] = 0.0
        if total <= 0.0:
            pos[i, 0], pos[i, 1] = pts[a, 0], pts[a, 1]
            continue
        if cycle[i]:
            s = np.fmod(s, total)
        elif s >= total:
            pos[i, 0], pos[i, 1] = pts[b - 1, 0], pts[b - 1, 1]
            continue
        k = a
        while k < b - 2 and cum[k + 1] <= s:
            k += 1
        length = cum[k + 1] - cum[k]
        ux = (pts[k + 1, 0] - pts[k, 0]) / length if length > 0.0 else 0.0
        uy = (pts[k + 1, 1] - pts[k, 1]) / length if length > 0.0 else 0.0
        pos[i, 0], pos[i, 1] = pts[k, 0] + ux * (s - cum[k]), pts[k, 1] + uy * (s - cum[k])
        if t > delay[i]:
            vel[i, 0], vel[i, 1] = ux * v0[i], uy * v0[i]


@numba.njit(cache=True)
def _move_social(pos, vel, f, noise, v0, social):
    """Semi-implicit Euler of the social people: v += STEP (f + FLUCTUATION noise), |v| capped at
    MAX_SPEED v0, x += STEP v."""
    for i in range(pos.shape[0]):
        if not social[i]:
            continue
        vx = vel[i, 0] + STEP * (f[i, 0] + FLUCTUATION * noise[i, 0])
        vy = vel[i, 1] + STEP * (f[i, 1] + FLUCTUATION * noise[i, 1])
        speed = math.hypot(vx, vy)
        k = min(1.0, MAX_SPEED * v0[i] / (speed if speed > 0.0 else 1.0))
        vx, vy = vx * k, vy * k
        vel[i, 0], vel[i, 1] = vx, vy
        pos[i, 0], pos[i, 1] = pos[i, 0] + STEP * vx, pos[i, 1] + STEP * vy


@numba.njit(cache=True, inline="always")
def _border(px, py, qx, qy, f):
    """f += f_aB of eq. 5 from the border point q to the person's centre p."""
    dx, dy = px - qx, py - qy
    n = math.sqrt(dx * dx + dy * dy)
    if n <= 0.0:
        return
    mag = U0_BORDER / R_BORDER * math.exp(-n / R_BORDER)
    f[0] += mag * dx / n
    f[1] += mag * dy / n


@numba.njit(cache=True, inline="always")
def _rect_border(px, py, row, f):
    dx, dy = px - row[0], py - row[1]
    c, s = row[4], row[5]
    lx = min(max(c * dx + s * dy, -row[2]), row[2])
    ly = min(max(-s * dx + c * dy, -row[3]), row[3])
    _border(px, py, row[0] + c * lx - s * ly, row[1] + s * lx + c * ly, f)


@numba.njit(cache=True, inline="always")
def _crosses(ax, ay, bx, by, hx, hy):
    """:func:`crosses`, compiled."""
    t0, t1 = 0.0, 1.0
    for k in range(2):
        a0, u, h = (ax, bx - ax, hx) if k == 0 else (ay, by - ay, hy)
        if u == 0.0:
            if abs(a0) > h:
                return False
            continue
        lo, hi = (-h - a0) / u, (h - a0) / u
        if lo > hi:
            lo, hi = hi, lo
        t0, t1 = max(t0, lo), min(t1, hi)
        if t0 > t1:
            return False
    return True


@numba.njit(cache=True)
def _detour(p, goal, rad, chair, rects, rect_polys, circles, e):
    """:func:`detour`, compiled: e (2,) set to the unit vector from p to its aim, if any."""
    c, s, q = chair[4], chair[5], rad + R_BORDER
    hx, hy = chair[2] + q, chair[3] + q
    ax, ay = c * (p[0] - chair[0]) + s * (p[1] - chair[1]), -s * (p[0] - chair[0]) + c * (p[1] - chair[1])
    bx, by = c * (goal[0] - chair[0]) + s * (goal[1] - chair[1]), -s * (goal[0] - chair[0]) + c * (goal[1] - chair[1])
    if (abs(ax) <= hx and abs(ay) <= hy) or not _crosses(ax, ay, bx, by, hx, hy):
        return
    ux, uy = bx - ax, by - ay
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    kmax, kmin, amax, amin = 0, 0, -math.inf, math.inf
    best, wx, wy = math.inf, 0.0, 0.0
    for k in range(4):
        dx, dy = corners[k, 0] - ax, corners[k, 1] - ay
        ang = math.atan2(ux * dy - uy * dx, dx * ux + dy * uy)
        if ang > amax:
            kmax, amax = k, ang
        if ang < amin:
            kmin, amin = k, ang
    for side in range(2):
        k, turn = (kmax, -1) if side == 0 else (kmin, 1)
        px = chair[0] + c * corners[k, 0] - s * corners[k, 1]
        py = chair[1] + s * corners[k, 0] + c * corners[k, 1]
        clear = math.inf
        for r in range(rects.shape[0]):
            row = rects[r]
            dx, dy = px - row[0], py - row[1]
            lx = min(max(row[4] * dx + row[5] * dy, -row[2]), row[2])
            ly = min(max(-row[5] * dx + row[4] * dy, -row[3]), row[3])
            qx, qy = row[0] + row[4] * lx - row[5] * ly, row[1] + row[5] * lx + row[4] * ly
            clear = min(clear, math.hypot(px - qx, py - qy))
        for r in range(circles.shape[0]):
            dx, dy = px - circles[r, 0], py - circles[r, 1]
            nc = math.hypot(dx, dy)
            clear = min(clear, max(nc - circles[r, 2], 0.0))
        sx, sy = math.copysign(chair[2], corners[k, 0]), math.copysign(chair[3], corners[k, 1])
        if clear < rad or segment_distance(chair[0] + c * sx - s * sy, chair[1] + s * sx + c * sy, px, py,
                                            rect_polys, circles) <= 0.0:
            continue
        near = math.hypot(corners[k, 0] - ax, corners[k, 1] - ay)
        length = near + math.hypot(bx - corners[k, 0], by - corners[k, 1])
        if length < best:
            best, lx, ly = length, corners[k, 0], corners[k, 1]
            if near < WAYPOINT_RADIUS:
                nx, ny = corners[(k + turn) % 4, 0], corners[(k + turn) % 4, 1]
                cross = (bx - corners[k, 0]) * (ny - corners[k, 1]) - (by - corners[k, 1]) * (nx - corners[k, 0])
                lx, ly = (nx, ny) if cross * -turn > 0.0 else (bx, by)
            wx, wy = chair[0] + c * lx - s * ly, chair[1] + s * lx + c * ly
    if best < math.inf:
        n = math.hypot(wx - p[0], wy - p[1])
        e[0], e[1] = (wx - p[0]) / n, (wy - p[1]) / n


@numba.njit(cache=True)
def _forces(pos, vel, radius, v0, detours, delay, t, pts, off, cycle, goal, rects, rect_polys, circles, chair,
            has_chair, out):
    """:meth:`Crowd.reference_forces`, compiled (the same terms in the same order per pair)."""
    n = pos.shape[0]
    e = np.zeros((n, 2))
    desired = np.zeros(n)
    cos_phi = math.cos(PHI)
    for i in range(n):
        a, b = off[i], off[i + 1]
        m = b - a
        g = goal[i]
        dx, dy = pts[a + g, 0] - pos[i, 0], pts[a + g, 1] - pos[i, 1]
        dist = math.sqrt(dx * dx + dy * dy)
        guard = 0
        while dist < WAYPOINT_RADIUS and (cycle[i] or g < m - 1) and guard <= m:
            g += 1
            if g >= m:
                g = 1
            dx, dy = pts[a + g, 0] - pos[i, 0], pts[a + g, 1] - pos[i, 1]
            dist = math.sqrt(dx * dx + dy * dy)
            guard += 1
        goal[i] = g
        if dist >= WAYPOINT_RADIUS and t >= delay[i]:
            e[i, 0], e[i, 1] = dx / dist, dy / dist
            desired[i] = v0[i]
            if has_chair and detours[i]:
                _detour(pos[i], pts[a + g], radius[i], chair, rects, rect_polys, circles, e[i])
    f = np.zeros(2)
    for i in range(n):
        f[0] = (desired[i] * e[i, 0] - vel[i, 0]) / TAU
        f[1] = (desired[i] * e[i, 1] - vel[i, 1]) / TAU
        for j in range(n):
            if j == i:
                continue
            rx, ry = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]
            nr = math.sqrt(rx * rx + ry * ry)
            if nr > 0.0:
                k = max(nr - radius[i] - radius[j], MIN_GAP) / nr
                rx, ry = rx * k, ry * k
            else:
                rx, ry = 0.0, 0.0
            yx, yy = vel[j, 0] * STEP_TIME, vel[j, 1] * STEP_TIME
            n1 = math.sqrt(rx * rx + ry * ry)
            d2x, d2y = rx - yx, ry - yy
            n2 = math.sqrt(d2x * d2x + d2y * d2y)
            bb = 0.5 * math.sqrt(max((n1 + n2) ** 2 - (yx * yx + yy * yy), 0.0))
            if n1 <= 0.0 or n2 <= 0.0 or bb <= 0.0:
                continue
            mag = V0_PEOPLE / SIGMA * math.exp(-bb / SIGMA) * (n1 + n2) / (4.0 * bb)
            fx, fy = mag * (rx / n1 + d2x / n2), mag * (ry / n1 + d2y / n2)
            w = 1.0 if -(e[i, 0] * fx + e[i, 1] * fy) >= math.sqrt(fx * fx + fy * fy) * cos_phi else C_OUTSIDE
            f[0] += w * fx
            f[1] += w * fy
        for q in range(rects.shape[0]):
            _rect_border(pos[i, 0], pos[i, 1], rects[q], f)
        for q in range(circles.shape[0]):
            cx, cy = pos[i, 0] - circles[q, 0], pos[i, 1] - circles[q, 1]
            nc = math.sqrt(cx * cx + cy * cy)
            scale = min(circles[q, 2] / nc, 1.0) if nc > 0.0 else 1.0
            _border(pos[i, 0], pos[i, 1], circles[q, 0] + cx * scale, circles[q, 1] + cy * scale, f)
        if has_chair:
            _rect_border(pos[i, 0], pos[i, 1], chair, f)
        out[i, 0], out[i, 1] = f[0], f[1]


def alone(people, obstacles, footprint, seed: int, times) -> np.ndarray:
    """The people's positions (N, P, 2) at ``times`` (s, increasing) in the same scenario and seed
    without the chair (the counterfactual of the social people's extra path, docs/metrics.md)."""
    crowd = Crowd(people, geometry.Map.from_obstacles(obstacles), footprint, seed)
    out = np.empty((len(times), len(people), 2))
    for k, t in enumerate(times):
        crowd.advance_to(float(t), None)
        out[k] = crowd.pos
    return out


def with_discs(world: geometry.Map, discs: np.ndarray) -> geometry.Map:
    """``world`` with circles (x, y, r) appended after its own (its rectangles' corners reused)."""
    out = geometry.Map(world.rects, np.concatenate([world.circles, np.asarray(discs, float).reshape(-1, 3)]))
    object.__setattr__(out, "_polys", world.rect_polygons)
    return out
