"""A sonar array's geometry: each sensor a planar cone whose nearest echo is the reading (the exact
cone, or the nearest of a few rays), and the parts of every cone at one pose from which a sonar
model builds its reading. The agent's measurement model (paper eq. 18, y_m^j(x^i)) and both
worlds' sensors read the same cones, so this geometry sits below the world and the agent."""
from __future__ import annotations

import copy
import math

import numpy as np

from wcnav.geometry.kernels import (
    CULL_MIN_POSES,
    EDGE_COLS,
    EDGE_T,
    PARALLEL_MIN_POSES,
    beam_bounds,
    cone,
    cone_culled,
    cone_culled_cs,
    cone_echo,
    cone_echo_bounded_cs,
    cone_echo_culled,
    cone_echo_culled_cs,
    cone_echo_parallel,
    cone_parallel,
    cone_view,
    origin_groups,
    reduce_min,
)
from wcnav.geometry.map import Map

# A cloud's cast (from kernels.CULL_MIN_POSES poses) reads each sensor's shapes culled to those the
# cloud can read (False: every shape, kernels.cone / cone_echo, their reference; the same readings).
CULLED = True
# A cloud's echo cast with its cosines at hand through kernels.cone_echo_bounded_cs (issue 27, round
# 11); False: kernels.cone_echo_culled_cs, its reference. The same readings, bit for bit.
BOUNDED = True


class ConeView:
    """The parts of every sensor's exact cone at one pose, from which a sonar model builds its
    reading (``wcnav.world.sensors``). Shapes are the map's rectangles, then its circles.

    near (S, K)      distance to shape k's nearest point when that point lies in the sector (and
                     within the maximum range), else inf; 0 when the sensor is inside the shape
    near_off (S, K)  signed off-axis angle of that point, rad (NaN when not in the sector)
    near_pt (S, K, 2) that nearest point, world frame (whether in the sector or not)
    edge (S, 2, EDGE_COLS) per edge ray (+alpha, -alpha): first-hit distance (inf: none), shape,
                     incidence (rad, between the ray and the hit surface's normal), hit point,
                     length of the specularly reflected second leg to the next shape (inf: none)
    origin (S, 2), axis (S,)  each sensor's position and axis angle, world frame
    """
    __slots__ = ("near", "near_off", "near_pt", "edge", "origin", "axis")

    def __init__(self, near, near_off, near_pt, edge, origin, axis):
        self.near, self.near_off, self.near_pt, self.edge = near, near_off, near_pt, edge
        self.origin, self.axis = origin, axis

    def ideal(self, max_range: float) -> np.ndarray:
        """The exact cone reading of every sensor (the nearest of all parts), capped."""
        r = np.minimum(self.near.min(axis=1, initial=np.inf), self.edge[:, :, EDGE_T].min(axis=1))
        return np.minimum(r, max_range)


class Sonar:
    """An array of ultrasonic sensors, each a planar cone whose nearest echo is the reading:
    the exact cone (``cone = "exact"``, module docstring) or the nearest of ``rays_per_cone`` rays
    spread over it (``cone = "rays"``). The rays (``ray_x``, ``ray_y``, ``ray_angle``, ``group``)
    are kept in both cases: they sample each cone's arc for the navigator."""

    def __init__(self, layout, max_range: float, cone_half_angle: float, rays_per_cone: int,
                 cone: str = "exact"):
        self.names = [s.name for s in layout]
        self.max_range = float(max_range)
        self.half_angle = float(cone_half_angle)
        self.cone = cone
        self.x = np.array([s.x for s in layout], float)
        self.y = np.array([s.y for s in layout], float)
        self.bearing = np.array([s.bearing for s in layout], float)
        k = int(rays_per_cone)
        offsets = np.linspace(-cone_half_angle, cone_half_angle, k) if k > 1 else np.zeros(1)
        self.ray_angle = (self.bearing[:, None] + offsets[None, :]).ravel()
        self.ray_x = np.repeat(self.x, k)
        self.ray_y = np.repeat(self.y, k)
        self.group = np.repeat(np.arange(len(layout)), k).astype(np.int64)
        self.first = origin_groups(self.ray_x, self.ray_y)
        self.n = len(layout)
        self._subsets: dict = {}
        self.echo: tuple[np.ndarray, float, float] | None = None
        self.beam_bounds = np.empty((2, 0))      # kernels.beam_bounds of the echoes' beam pattern

    @classmethod
    def from_config(cls, sensors) -> Sonar:
        return cls(sensors.layout, sensors.max_range, sensors.cone_half_angle, sensors.rays_per_cone,
                   getattr(sensors, "cone", "exact"))

    def with_cone(self, cone: str) -> Sonar:
        """The same sensors read with another cone (``"exact"`` or ``"rays"``)."""
        other = copy.copy(self)
        other.cone = cone
        other._subsets = {}
        return other

    def with_echoes(self, critical, edge_range: float, blind: float) -> Sonar:
        """The same sensors read as an ultrasonic sensor echoes (docs/sensors.md, rules 1-3,
        without noise; :func:`wcnav.geometry.kernels.cone_echo`): ``critical`` the critical
        angle (rad) of each shape of the map it will read, in the map's order (its rectangles,
        then its circles), ``edge_range`` the beam pattern's range fraction at the cone's edge,
        ``blind`` the blind zone (m). An exact cone only."""
        other = self.with_cone("exact")
        other.echo = (np.ascontiguousarray(critical, dtype=float), float(edge_range), float(blind))
        other.beam_bounds = beam_bounds(self.max_range, float(edge_range), self.half_angle)
        return other

    def read(self, world: Map, poses: np.ndarray, rays_out: np.ndarray | None = None,
             out: np.ndarray | None = None, sensors: np.ndarray | None = None,
             trig: np.ndarray | None = None) -> np.ndarray:
        """Noise-free readings (P, S) of every sensor at every pose; with a boolean ``sensors``
        mask, (P, S_used) of those sensors only. ``trig`` (2, P): the cosines and sines of the
        poses' headings, if at hand (a culled cast then reads them instead of computing them)."""
        poses = np.asarray(poses, float).reshape(-1, 3)
        if self.cone == "exact":
            if sensors is None:
                n, (sx, sy, bearing) = self.n, (self.x, self.y, self.bearing)
            else:
                use = np.asarray(sensors, bool)
                n, (sx, sy, bearing) = int(use.sum()), (self.x[use], self.y[use], self.bearing[use])
            p = poses.shape[0]
            out = np.empty((p, n)) if out is None else out[:, :n]
            culled = PARALLEL_MIN_POSES > p >= CULL_MIN_POSES and CULLED
            px, py, pth = (np.ascontiguousarray(poses[:, k]) for k in range(3))
            if self.echo is not None:
                crit, edge_range, blind = self.echo
                if culled and trig is not None and BOUNDED:
                    cone_echo_bounded_cs(px, py, pth, trig[0], trig[1], sx, sy, bearing, self.half_angle, world.rects,
                                         world.circles, crit, self.max_range, edge_range, blind, self.beam_bounds, out)
                    return out
                if culled and trig is not None:
                    cone_echo_culled_cs(px, py, pth, trig[0], trig[1], sx, sy, bearing, self.half_angle, world.rects,
                                        world.circles, crit, self.max_range, edge_range, blind, out)
                    return out
                echo = (cone_echo_parallel if p >= PARALLEL_MIN_POSES else cone_echo_culled if culled else cone_echo)
                echo(px, py, pth, sx, sy, bearing, self.half_angle, world.rects, world.circles, crit, self.max_range,
                     edge_range, blind, out)
                return out
            if culled and trig is not None:
                cone_culled_cs(px, py, trig[0], trig[1], sx, sy, bearing, self.half_angle, world.rects, world.circles,
                               self.max_range, out)
                return out
            kernel = cone_parallel if p >= PARALLEL_MIN_POSES else cone_culled if culled else cone
            kernel(px, py, pth, sx, sy, bearing, self.half_angle, world.rects, world.circles, self.max_range, out)
            return out
        ray_x, ray_y, ray_angle, group, first, n = self._subset(sensors)
        if rays_out is not None:
            rays_out = rays_out[:, :len(ray_x)]
        rays = world.cast(poses, ray_x, ray_y, ray_angle, self.max_range, rays_out, first)
        out = np.empty((poses.shape[0], n)) if out is None else out[:, :n]
        reduce_min(rays, group, n, out)
        return out

    def view(self, world: Map, pose) -> ConeView:
        """The parts of every sensor's exact cone at ``pose`` (:class:`ConeView`)."""
        k = world.rects.shape[0] + world.circles.shape[0]
        near, off = np.empty((self.n, k)), np.empty((self.n, k))
        pt, edge = np.empty((self.n, k, 2)), np.empty((self.n, 2, EDGE_COLS))
        x, y, th = (float(v) for v in pose)
        cone_view(x, y, th, self.x, self.y, self.bearing, self.half_angle, world.rects, world.circles,
                   self.max_range, near, off, pt, edge)
        c, s = math.cos(th), math.sin(th)
        origin = np.column_stack([x + c * self.x - s * self.y, y + s * self.x + c * self.y])
        return ConeView(near, off, pt, edge, origin, th + self.bearing)

    def _subset(self, sensors):
        if sensors is None or np.all(sensors):
            return self.ray_x, self.ray_y, self.ray_angle, self.group, self.first, self.n
        key = tuple(bool(b) for b in sensors)
        cached = self._subsets.get(key)
        if cached is None:
            keep = np.asarray(sensors, bool)[self.group]
            ids = np.flatnonzero(sensors)
            group = np.searchsorted(ids, self.group[keep]).astype(np.int64)
            rx, ry = self.ray_x[keep].copy(), self.ray_y[keep].copy()
            cached = (rx, ry, self.ray_angle[keep].copy(), group, origin_groups(rx, ry), len(ids))
            self._subsets[key] = cached
        return cached
