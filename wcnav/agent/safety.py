"""Collision monitor: an addition to the paper (docs/paper-notes.md), after Nav2's collision
monitor (its "approach" model: keep the predicted time to collision above a bound).

The paper's navigator perceives obstacles only through four front sonar cones, so the swept
corners of its footprint (0.75 m ahead of the axle, outside the ±67.5° cones) and gaps narrower
than the chair are invisible to it. Each control step the monitor predicts the footprint swept by
the command (u, r) — held for ``horizon`` seconds along its exact arc — against what the chair
knows:

- the known map, placed with the current estimate, the footprint inflated by the estimate's
  uncertainty (``sigma_inflation`` × (position std + heading std × corner radius), at most
  ``max_inflation``: a filter's spread in open space can be tens of centimetres while its error
  is a few — the cap is how far the map is distrusted at most);
- the remembered echoes (each sonar reading at its cone's axis, kept in the odometry frame for
  ``memory_time``), for what the map does not hold;
- with ``tracks.enabled``, the moving tracks of the unexplained echoes (wcnav.agent.tracks), each
  a disc of ``tracks.radius`` swept along its estimated velocity (p + v τ at each sample τ): a
  person walking at the chair is met where it will be, not where it was seen.

A sample of the sweep is a hit when its distance to an obstacle falls below ``margin`` (and, if
the chair is already that close, when it gets closer still: moving away is always allowed; with
``wall_band`` > 0, an option, a map sample inside the margin also has to come ``wall_band`` closer
than where the chair entered the margin: a hysteresis against the estimate's jitter). When
the (inflated) footprint already overlaps the known map at the estimate — the estimate is wrong by
at least that much, and the clearance would be 0 along every sweep — the largest footprint clear
there (the nominal, then shrunk by ``SHRINK``) measures "closer" instead (issue 31). With
t_c the first hit, the command is scaled by t_c / ``time_before_collision`` (capped at 1); below
``min_scale`` the chair stops and tries a turn on the spot whose own sweep is free over
``turn_angle`` (a pivot swings the front corners), preferring the direction the navigator wanted;
if neither is free it backs up slowly (``reverse_speed``) when its sweep over ``reverse_distance``
behind is free — the way it came, checked against the map and the remembered echoes — until a
turn is free, and otherwise stays stopped. An escape, once begun, goes on (in its direction) until the navigator's
command passes untouched, so that a navigator whose wish flips from side to side as the chair
turns cannot make it dither. With ``reverse_limit`` > 0 (an option, off: it drove dead reckoning
into walls, docs/paper-notes.md) a backing up ends only in a turn: it goes on while the navigator's
forward command would pass, for at most ``reverse_limit`` (m of odometry since it began), until a
turn on the spot is free, and that turn is made in full (``turn_angle``, while the rest of its
sweep stays free) — else a navigator who drives in again as soon as the chair has backed a few
centimetres makes it go forward and back until the time limit (clutter-unknown 3012, 3054). A gap
narrower than the footprint plus the margin is therefore never entered. With ``free_time`` (an
option) a turn on the spot or a backing up, and with ``arc_radius`` (an option) a forward arc tighter
than that radius, is also a hit where its footprint comes into ground the sonar has not looked at
(wcnav.agent.free_space). With ``pinch`` (an option, off), while the navigator says the chair is on its way
to the final goal (``pinch_active``), a sample is also a hit where a side of the footprint — its left or right edge,
which no cone covers — comes nearer the known map than ``pinch``, nearer than at the start, from a start clearance of
at least ``pinch_floor``: a person walking along the wall beside the chair, unseen, is otherwise pressed between the
side and the wall (people-physics hallway-people social s1, docs/people.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np

from wcnav import geometry
from wcnav.agent import echoes, free_space, tracks
from wcnav.agent.protocol import LocalizerTelemetry
from wcnav.geometry.kernels import sweep_first_hit

# m by which the footprint is shrunk, in turn, when it overlaps the known map at the estimate
# (CollisionMonitor.map_clearances); the last keeps the chair's 0.66 m width at 0.26 m
SHRINK = (0.02, 0.05, 0.1, 0.2)
_SHRINK = np.array(SHRINK)

# what the monitor did to a command (Decision.action; the navigator's "safety: ..." events)
SafetyAction = Literal["pass", "slow", "stop", "turn left", "turn right", "reverse"]


@dataclass(frozen=True)
class Decision:
    """The monitor's output for one command: the command to apply and what it did."""
    u: float
    r: float
    scale: float                 # applied / requested (1: untouched; 0: stopped)
    time_to_collision: float     # s along the requested command's sweep (inf: free)
    action: SafetyAction


def arc(u: float, r: float, tau: np.ndarray) -> np.ndarray:
    """Relative poses (K, 3) after holding (u, r) for times ``tau``: the exact circular arc
    (the limit of eq. 3 as T -> 0), a straight line when r = 0."""
    tau = np.asarray(tau, float)
    th = r * tau
    if abs(r) < 1e-9:
        return np.column_stack([u * tau, np.zeros_like(tau), th])
    rad = u / r
    return np.column_stack([rad * np.sin(th), rad * (1.0 - np.cos(th)), th])


def compose(pose: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """World poses (K, 3) of relative poses ``rel`` taken from ``pose``."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return np.column_stack([x + c * rel[:, 0] - s * rel[:, 1], y + s * rel[:, 0] + c * rel[:, 1], th + rel[:, 2]])


# The largest eigenvalue of a 2x2 covariance in closed form (issue 27, round 7; False: LAPACK's
# eigvalsh, which it matches to rounding: tests/test_pf_fused.py).
CLOSED_FORM = True


def largest_eigenvalue(cov: np.ndarray) -> float:
    """The largest eigenvalue of the symmetric 2x2 ``cov``: (a + c) / 2 + hypot((a - c) / 2, b)."""
    if not CLOSED_FORM:
        return float(np.linalg.eigvalsh(cov)[-1])
    a, b, c = float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])
    return 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)


def uncertainty(localizer_telemetry: LocalizerTelemetry) -> tuple[float, float]:
    """Position std (m: the major semi-axis of the xy covariance) and heading std (rad) of an
    estimate, from a localizer's ``estimate_cov``, else from its weighted particles (heading:
    circular, sqrt(-2 ln R) with R the length of the weighted mean unit vector); (0, 0) if it
    gives neither."""
    cov = localizer_telemetry.estimate_cov
    if cov is not None:
        cov = np.asarray(cov, float)
        return (math.sqrt(max(largest_eigenvalue(cov[:2, :2]), 0.0)),
                math.sqrt(max(float(cov[2, 2]), 0.0)))
    p, w = localizer_telemetry.particles, localizer_telemetry.weights
    if p is None or w is None:
        return 0.0, 0.0
    d = p[:, :2] - w @ p[:, :2]
    cov = (w[:, None] * d).T @ d
    R = min(1.0, math.hypot(float(w @ np.cos(p[:, 2])), float(w @ np.sin(p[:, 2]))))
    return (math.sqrt(max(largest_eigenvalue(cov), 0.0)),
            math.sqrt(-2.0 * math.log(max(R, 1e-300))))


def rect_distance(points: np.ndarray, rect) -> np.ndarray:
    """Distance of points (..., 2) to the axis-aligned rectangle (x0, x1, y0, y1); 0 inside."""
    x0, x1, y0, y1 = rect
    ex = np.maximum(np.maximum(x0 - points[..., 0], points[..., 0] - x1), 0.0)
    ey = np.maximum(np.maximum(y0 - points[..., 1], points[..., 1] - y1), 0.0)
    return np.hypot(ex, ey)


@numba.njit(cache=True)
def _memory_hits(p, rel, c, s, rect, margin, epsilon, hit, inside):
    """The remembered points' part of :meth:`CollisionMonitor.time_to_collision`, compiled: sample k
    of the sweep (relative pose ``rel[k]``, ``c``/``s`` its heading's cosine and sine) is a hit when
    some point ``p[q]`` (current chair frame) is within ``margin`` of the footprint ``rect`` and
    closer than at the start by more than ``epsilon`` (:func:`rect_distance`'s arithmetic);
    ``inside[k]``: one of those points was within the margin already at the start."""
    x0, x1, y0, y1 = rect
    n = p.shape[0]
    d0 = np.empty(n)
    for k in range(rel.shape[0]):
        for q in range(n):
            qx, qy = p[q, 0] - rel[k, 0], p[q, 1] - rel[k, 1]
            lx, ly = c[k] * qx + s[k] * qy, -s[k] * qx + c[k] * qy
            ex = max(max(x0 - lx, lx - x1), 0.0)
            ey = max(max(y0 - ly, ly - y1), 0.0)
            d = math.hypot(ex, ey)
            if k == 0:
                d0[q] = d
            if d < margin and d < d0[q] - epsilon:
                hit[k] = True
                if d0[q] < margin:
                    inside[k] = True


# the compiled sweep (geometry.kernels.sweep_first_hit); False: the numpy sweep, kept as its reference (tests/test_agent_kernels.py)
COMPILED_SWEEP = True


_NO_POINTS = np.zeros((0, 2))


class CollisionMonitor:
    """Scale down or stop commands whose predicted sweep meets an obstacle (module docstring)."""

    def __init__(self, footprint, known_map: geometry.Map, cfg):
        self.cfg = cfg
        self.rect = tuple(float(v) for v in footprint)
        self.map = known_map
        x0, x1, y0, y1 = self.rect
        self.corner_radius = max(math.hypot(x, y) for x in (x0, x1) for y in (y0, y1))
        self.tracker = tracks.Tracker(cfg.tracks) if cfg.tracks.enabled else None
        self.free: free_space.FreeSpace | None = None   # free_time, arc_radius: where the sonar has looked (wcnav.agent.free_space)
        # pinch: the footprint's left and right edges as polygons 1 mm thick inwards (chair frame; CCW)
        self._sides = (np.array([[x0, y1 - 1e-3], [x1, y1 - 1e-3], [x1, y1], [x0, y1]]),
                       np.array([[x0, y0], [x1, y0], [x1, y0 + 1e-3], [x0, y0 + 1e-3]]))
        self.pinch_active = False               # pinch: set by the navigator on the way to the final goal
        self.reset()

    def reset(self) -> None:
        self.memory = np.zeros((0, 3))          # x, y in the odometry frame, time
        self.escape: float | str = 0.0          # the escape under way: +-1 (a turn), "reverse", 0 (none)
        self.reverse_from: tuple[float, float] | None = None   # odometry position where the backing up began
        self.pivot_from: float | None = None    # odometry heading where the turn that ends a backing up began
        self.wall_entry: float | None = None    # wall_band: the map clearance when the chair came within the margin
        self.floor = math.inf                   # wall_band: a map sample is a hit only below this (this check's)
        if self.tracker is not None:
            self.tracker.reset()
        if self.cfg.free_time > 0.0 or self.cfg.arc_radius > 0.0:
            self.free = free_space.FreeSpace(self.rect, self.cfg.free_time or math.inf)
        self.movers = (_NO_POINTS, _NO_POINTS)  # the moving tracks' positions, velocities (chair frame)

    def track(self, points: np.ndarray, odom_pose, t: float) -> None:
        """Feed this step's unexplained echoes (chair frame at ``odom_pose``) to the tracker; its
        moving tracks are swept moving until the next step's (``tracks.enabled``; else nothing)."""
        if self.tracker is not None:
            self.tracker.observe(points, odom_pose, t)
            self.movers = self.tracker.chair_frame(odom_pose)

    def _moving_first_hit(self, u: float, r: float, horizon: float, n: int) -> float:
        """The moving tracks' part of :meth:`time_to_collision`: the first sample of the sweep at
        which a track's disc (at p + v τ) is within the margin of the footprint and closer than at
        the start; 0 when it was within the margin at the start, inf when none. The samples are
        ``resolution`` apart for the fastest of the footprint (``n`` of them) and the tracks."""
        cfg = self.cfg
        p, v = self.movers
        fastest = float(np.hypot(v[:, 0], v[:, 1]).max())
        n = int(min(cfg.max_samples, max(n, math.ceil(fastest * horizon / cfg.resolution))))
        tau = np.linspace(0.0, horizon, n + 1)
        d = rect_distance(tracks.relative_positions(arc(u, r, tau), tau, p, v), self.rect) - cfg.tracks.radius
        hit = (d < cfg.margin) & (d < d[0] - cfg.epsilon)
        rows = np.flatnonzero(hit.any(axis=1))
        if not len(rows):
            return math.inf
        k = rows[0]
        return 0.0 if (hit[k] & (d[0] < cfg.margin)).any() else float(tau[k])

    def remember(self, points: np.ndarray, odom_pose, t: float, cell: float = 0.0):
        """Add echo points given in the chair frame at ``odom_pose``; forget old and far ones; with
        ``cell`` > 0 keep one point (the newest) per cell of that size."""
        x, y, th = odom_pose
        c, s = math.cos(th), math.sin(th)
        pts = np.asarray(points, float).reshape(-1, 2)
        new = np.column_stack([x + c * pts[:, 0] - s * pts[:, 1], y + s * pts[:, 0] + c * pts[:, 1],
                               np.full(len(pts), float(t))])
        mem = np.concatenate([self.memory, new])
        if cell > 0.0 and len(new):
            mem = echoes.newest_per_cell(mem, cell)                     # the newest of each cell
        keep = ((t - mem[:, 2] <= self.cfg.memory_time)
                & (np.hypot(mem[:, 0] - x, mem[:, 1] - y) <= self.cfg.memory_radius))
        self.memory = mem[keep][-self.cfg.memory_points:]

    def _chair_points(self, odom_pose) -> np.ndarray:
        """The remembered echoes in the current chair frame (N, 2)."""
        if echoes.FUSED:                           # compiled, the same arithmetic
            return echoes.to_chair(self.memory, odom_pose)
        x, y, th = odom_pose
        c, s = math.cos(th), math.sin(th)
        dx, dy = self.memory[:, 0] - x, self.memory[:, 1] - y
        return np.column_stack([c * dx + s * dy, -s * dx + c * dy])

    def time_to_collision(self, u: float, r: float, horizon: float, estimate, odom_pose,
                          inflation: float = 0.0) -> float:
        """First time (s) along the sweep of (u, r) held for ``horizon`` at which the footprint comes
        within the margin of an obstacle (known map placed with ``estimate``, footprint inflated by
        ``inflation``; remembered echoes); 0 when an obstacle so hit was within the margin already
        at the start (too close, and closing in: a slow command's first sample can be a tenth of a
        second away, and its scale t / ``time_before_collision`` would never reach ``min_scale``);
        ``inf`` when the whole sweep is free."""
        cfg = self.cfg
        reach = abs(u) + abs(r) * self.corner_radius            # fastest footprint point, m/s
        n = int(min(cfg.max_samples, max(2, math.ceil(reach * horizon / cfg.resolution))))
        if self.free is not None and cfg.free_time > 0.0 and u < free_space.PIVOT_SPEED and (u != 0.0 or r != 0.0):
            return min(self._unseen_first_hit(u, r, horizon, n, odom_pose),
                       self._first_hit(u, r, horizon, n, estimate, odom_pose, inflation))
        if self.free is not None and 0.0 < u < abs(r) * cfg.arc_radius:       # a tight forward arc
            return min(self._unseen_first_hit(u, r, horizon, n, odom_pose, strip=True),
                       self._first_hit(u, r, horizon, n, estimate, odom_pose, inflation))
        return self._first_hit(u, r, horizon, n, estimate, odom_pose, inflation)

    def _first_hit(self, u: float, r: float, horizon: float, n: int, estimate, odom_pose,
                   inflation: float) -> float:
        """:meth:`time_to_collision` against what was seen: the map, the echoes, the moving tracks."""
        if self.pinch_active and self.cfg.pinch > 0.0 and (len(self.map.rects) or len(self.map.circles)):
            return min(self._pinch_first_hit(u, r, horizon, n, estimate),
                       self._first_hit_seen(u, r, horizon, n, estimate, odom_pose, inflation))
        return self._first_hit_seen(u, r, horizon, n, estimate, odom_pose, inflation)

    def _first_hit_seen(self, u: float, r: float, horizon: float, n: int, estimate, odom_pose,
                        inflation: float) -> float:
        """:meth:`_first_hit` without ``pinch``."""
        if len(self.movers[0]):
            return min(self._static_first_hit(u, r, horizon, n, estimate, odom_pose, inflation),
                       self._moving_first_hit(u, r, horizon, n))
        return self._static_first_hit(u, r, horizon, n, estimate, odom_pose, inflation)

    def _pinch_first_hit(self, u: float, r: float, horizon: float, n: int, estimate) -> float:
        """``pinch``: the first sample at which a side of the footprint (placed with ``estimate``) is nearer the
        known map than ``pinch`` and nearer than at the start by more than ``epsilon``, its start clearance at
        least ``pinch_floor``; inf when none (module docstring)."""
        cfg = self.cfg
        tau = np.linspace(0.0, horizon, n + 1)
        poses = compose(np.asarray(estimate, float), arc(u, r, tau))
        first = math.inf
        for i, side in enumerate(self._sides):
            d = self._lateral_gaps(i, poses) if cfg.pinch_lateral else self.map.clearances(side, poses)
            if d[0] < cfg.pinch_floor:
                continue
            hit = np.flatnonzero((d < cfg.pinch) & (d < d[0] - cfg.epsilon))
            if len(hit):
                first = min(first, float(tau[hit[0]]))
        return first

    def _lateral_gaps(self, side: int, poses: np.ndarray) -> np.ndarray:
        """``pinch_lateral``: at each pose, the widest of 6 strips beside the side (0: left, 1: right), its
        length and ``pinch_floor`` to ``pinch`` wide, clear of the known map (0 when even the narrowest is not)."""
        cfg = self.cfg
        x0, x1, y0, y1 = self.rect
        gap = np.zeros(len(poses))
        for w in np.linspace(cfg.pinch_floor, cfg.pinch, 6):
            y_in, y_out = (y1, y1 + w) if side == 0 else (y0 - w, y0)
            strip = np.array([[x0, y_in], [x1, y_in], [x1, y_out], [x0, y_out]])
            gap = np.where(self.map.clearances(strip, poses) > 0.0, w, gap)
        return gap

    def _unseen_first_hit(self, u: float, r: float, horizon: float, n: int, odom_pose, strip: bool = False) -> float:
        """``free_time``: the first sample of a turn on the spot or a backing up at which the footprint's
        outline comes where the sonar has not looked (wcnav.agent.free_space); inf when it has looked everywhere.
        ``strip`` (``arc_radius``, a tight forward arc): only the outline outside the strip ahead of the footprint."""
        assert self.free is not None
        tau = np.linspace(0.0, horizon, n + 1)
        k = self.free.first_unseen(odom_pose, arc(u, r, tau), strip)
        return math.inf if k < 0 else float(tau[k])

    def _static_first_hit(self, u: float, r: float, horizon: float, n: int, estimate, odom_pose,
                          inflation: float) -> float:
        """:meth:`time_to_collision` against the known map and the remembered echoes, in ``n`` samples."""
        cfg = self.cfg
        if COMPILED_SWEEP:
            est = np.asarray(estimate, float)
            pts = self._chair_points(odom_pose) if len(self.memory) else _NO_POINTS
            return float(sweep_first_hit(float(u), float(r), float(horizon), n, float(est[0]), float(est[1]),
                                         float(est[2]), self.rect, float(inflation), _SHRINK,
                                          bool(len(self.map.rects) or len(self.map.circles)), self.map.rects,
                                          self.map.rect_polygons, self.map.circles, pts, float(cfg.margin),
                                          float(cfg.epsilon), float(self.floor), cfg.wall_band > 0.0))
        tau = np.linspace(0.0, horizon, n + 1)
        rel = arc(u, r, tau)
        hit = np.zeros(len(tau), bool)
        inside = np.zeros(len(tau), bool)         # a hit on an obstacle within the margin at the start

        if len(self.map.rects) or len(self.map.circles):
            poses = compose(np.asarray(estimate, float), rel)
            d, poly = self.map_clearances(poses, inflation, with_polygon=True)
            below = np.minimum(d[0] - cfg.epsilon, self.floor)
            map_hit = (d < cfg.margin) & (d < below)
            hit |= map_hit
            inside |= map_hit & (d[0] < cfg.margin)
            first = np.flatnonzero(map_hit)
            if cfg.wall_band > 0.0 and len(first) and inside[first[0]]:      # kernels._hit_from_inside
                k = first[0]
                shapes = ([geometry.Map(self.map.rects[j:j + 1], self.map.circles[:0]) for j in range(len(self.map.rects))]
                          + [geometry.Map(self.map.rects[:0], self.map.circles[j:j + 1])
                             for j in range(len(self.map.circles))])
                inside[k] = any(dk < below and d0 < cfg.margin
                                for d0, dk in (one.clearances(poly, poses[[0, k]]) for one in shapes))

        if len(self.memory):
            p = self._chair_points(odom_pose)                     # (N, 2), current chair frame
            _memory_hits(p, rel, np.cos(rel[:, 2]), np.sin(rel[:, 2]), self.rect, cfg.margin, cfg.epsilon, hit,
                         inside)

        first = np.flatnonzero(hit)
        if not len(first):
            return math.inf
        return 0.0 if inside[first[0]] else float(tau[first[0]])

    def map_clearances(self, poses: np.ndarray, inflation: float, with_polygon: bool = False):
        """Clearances (K,) to the known map along a sweep's ``poses`` of the footprint grown by
        ``inflation`` — or, when that footprint already overlaps the map at the first pose (the
        estimate or its inflation puts the chair in a wall: the clearance is 0 along the whole sweep,
        no sample could come "closer still" and every command would pass), of the largest of the
        nominal footprint and the nominal shrunk by ``SHRINK`` that is clear there. Its clearance
        falls as the real footprint goes deeper, so the hit rule keeps its sense: moving away is
        allowed, moving in is not. ``with_polygon``: (clearances, the chair-frame polygon chosen)."""
        x0, x1, y0, y1 = self.rect
        d = np.zeros(len(poses))
        for grow in (inflation, *(g for g in (0.0, *(-s for s in SHRINK)) if g < inflation)):
            poly = geometry.footprint_polygon((x0 - grow, x1 + grow, y0 - grow, y1 + grow))
            d = self.map.clearances(poly, poses)
            if d[0] > 0.0:
                break
        return (d, poly) if with_polygon else d

    def inflation(self, position_std: float, heading_std: float) -> float:
        """Footprint inflation against the known map for an estimate this uncertain (m)."""
        return min(self.cfg.max_inflation,
                   self.cfg.sigma_inflation * (position_std + heading_std * self.corner_radius))

    def pivot_free(self, side: float, estimate, odom_pose, position_std: float = 0.0,
                   heading_std: float = 0.0) -> bool:
        """Is a turn on the spot towards ``side`` (+1 left) free over ``turn_angle``?"""
        cfg = self.cfg
        return self.time_to_collision(0.0, math.copysign(cfg.turn_rate, side), cfg.turn_angle / cfg.turn_rate,
                                      estimate, odom_pose, self.inflation(position_std, heading_std)) == math.inf

    def check(self, u: float, r: float, estimate, odom_pose, position_std: float = 0.0,
              heading_std: float = 0.0, prefer_turn: float = 0.0, hold_side: bool = False) -> Decision:
        """The command to apply instead of (u, r) (module docstring). ``prefer_turn``: the sign of
        the turn the navigator wants if the chair has to turn on the spot; ``hold_side``: that side
        is held (wcnav.agent.arbiter) — the escape tries it, then backing up, and the other side
        only when neither is free."""
        cfg = self.cfg
        if u == 0.0 and r == 0.0:
            return Decision(0.0, 0.0, 1.0, math.inf, "pass")
        infl = self.inflation(position_std, heading_std)
        if cfg.wall_band > 0.0:
            self._band(estimate, infl)
        t_c = self.time_to_collision(u, r, cfg.horizon, estimate, odom_pose, infl)
        turn_time = cfg.turn_angle / cfg.turn_rate
        if self.pivot_from is not None:
            if self._pivot_goes_on(odom_pose, estimate, infl):
                rr = float(self.escape) * cfg.turn_rate
                return Decision(0.0, rr, 0.0, t_c, "turn left" if rr > 0 else "turn right")
            self.pivot_from = None                # turned in full: a turn escape that way, as any other
        scale = min(1.0, t_c / cfg.time_before_collision)
        after_reverse = False                     # the command passes, but the chair has just backed up
        if scale >= 1.0:
            if not (self.escape == "reverse" and u > 0.0 and self._backed(odom_pose) < cfg.reverse_limit):
                self.escape = 0.0
                return Decision(u, r, 1.0, t_c, "pass")
            after_reverse = True
        if scale >= cfg.min_scale and not self.escape:
            return Decision(u * scale, r * scale, scale, t_c, "slow")
        if hold_side:
            side = math.copysign(1.0, prefer_turn)
            order: tuple = (side, "reverse", -side)
        else:
            side = (self.escape if self.escape in (-1.0, 1.0) else
                    math.copysign(1.0, prefer_turn if prefer_turn != 0.0 else (r if r != 0.0 else 1.0)))
            order = (side, -side, "reverse")
        for sign in order:
            if sign == "reverse":
                if cfg.reverse_speed > 0.0 and not (after_reverse and self._backed(odom_pose) >= cfg.reverse_limit):
                    back_time = cfg.reverse_distance / cfg.reverse_speed
                    if self.time_to_collision(-cfg.reverse_speed, 0.0, back_time, estimate, odom_pose,
                                              infl) == math.inf:
                        if self.escape != "reverse":
                            self.reverse_from = (float(odom_pose[0]), float(odom_pose[1]))
                        self.escape = "reverse"
                        return Decision(-cfg.reverse_speed, 0.0, 0.0, t_c, "reverse")
                continue
            rr = sign * cfg.turn_rate
            if (u, r) == (0.0, rr) and t_c < turn_time:
                continue                                  # the requested pivot itself is refused
            if self.time_to_collision(0.0, rr, turn_time, estimate, odom_pose, infl) == math.inf:
                if self.escape == "reverse" and cfg.reverse_limit > 0.0:
                    self.pivot_from = float(odom_pose[2])  # the turn that ends a backing up is made in full
                self.escape = sign
                return Decision(0.0, rr, 0.0, t_c, "turn left" if sign > 0 else "turn right")
        self.escape = 0.0
        if after_reverse:                                 # backed up as far as it may, and no turn is free
            return Decision(u, r, 1.0, t_c, "pass")
        return Decision(0.0, 0.0, 0.0, t_c, "stop")

    def _band(self, estimate, inflation: float) -> None:
        """``wall_band``, a hysteresis on the clearance to the known map: the clearance at the estimate
        when the chair came within the margin is kept until it is out of the margin again, and while it
        is kept a map sample is a hit only below it less ``wall_band`` (besides the rule's "closer
        still by ``epsilon``"). Driving along a wall inside the margin, the "closer still" of each
        step's sweep flips with the estimate's jitter (heading std ~0.02 rad: ~1 cm over a second's
        sweep); within the band it is no hit, and the chair comes at most ``wall_band`` nearer the
        wall than where it entered the margin before the rule holds again."""
        cfg = self.cfg
        if not (len(self.map.rects) or len(self.map.circles)):
            return
        d0 = float(self.map_clearances(np.asarray(estimate, float)[None, :], inflation)[0])
        if d0 >= cfg.margin:
            self.wall_entry = None
        elif self.wall_entry is None:
            self.wall_entry = d0
        self.floor = math.inf if self.wall_entry is None else self.wall_entry - cfg.wall_band

    def _backed(self, odom_pose) -> float:
        """m the chair has moved (odometry) since the backing-up escape under way began."""
        if self.reverse_from is None:
            return 0.0
        return math.hypot(float(odom_pose[0]) - self.reverse_from[0], float(odom_pose[1]) - self.reverse_from[1])

    def _pivot_goes_on(self, odom_pose, estimate, inflation: float) -> bool:
        """Does the turn that ends a backing-up escape go on: turned less than ``turn_angle`` (odometry
        heading) since it began, and its sweep over the rest of that angle still free?"""
        cfg = self.cfg
        rest = cfg.turn_angle - abs(math.remainder(float(odom_pose[2]) - float(self.pivot_from or 0.0), 2.0 * math.pi))
        return (rest > 0.0
                and self.time_to_collision(0.0, float(self.escape) * cfg.turn_rate, rest / cfg.turn_rate,
                                           estimate, odom_pose, inflation) == math.inf)
