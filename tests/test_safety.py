"""The collision monitor (wcnav.agent.safety) against shapely: the footprint's true sweep decides
whether a command was right to pass, slow, turn or stop."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from wcnav import geometry
from wcnav.agent.safety import CollisionMonitor
from wcnav.config import Box, Cylinder, Safety

FOOTPRINT = (-0.30, 0.75, -0.33, 0.33)          # the nominal chair's (config.Chair)
WIDTH = FOOTPRINT[3] - FOOTPRINT[2]


def footprint_at(pose) -> Polygon:
    x0, x1, y0, y1 = FOOTPRINT
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return Polygon([(pose[0] + c * px - s * py, pose[1] + s * px + c * py)
                    for px, py in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))])


def shapes(obstacles):
    out = []
    for o in obstacles:
        if o.kind == "cylinder":
            out.append(Point(o.center).buffer(o.radius, quad_segs=128))
        else:
            out.append(shapely.box(o.center[0] - o.size[0] / 2, o.center[1] - o.size[1] / 2,
                                   o.center[0] + o.size[0] / 2, o.center[1] + o.size[1] / 2))
    return shapely.union_all(out)


def monitor(obstacles, **cfg):
    return CollisionMonitor(FOOTPRINT, geometry.Map.from_obstacles(obstacles), Safety(**cfg))


def unicycle(pose, u, r, seconds, n=200):
    """The test's own kinematics: the unicycle integrated in n small steps (midpoint heading)."""
    x, y, th = (float(v) for v in pose)
    out = []
    h = seconds / n
    for _ in range(n):
        mid = th + 0.5 * r * h
        x, y, th = x + u * h * math.cos(mid), y + u * h * math.sin(mid), th + r * h
        out.append((x, y, th))
    return np.array(out)


def drive(mon, u, r, seconds, dt=0.05, pose=(0.0, 0.0, 0.0)):
    """Hold the command through the monitor."""
    pose = np.array(pose, float)
    poses = [pose.copy()]
    for _ in range(int(round(seconds / dt))):
        d = mon.check(u, r, pose, pose)
        pose = unicycle(pose, d.u, d.r, dt, n=5)[-1]
        poses.append(pose.copy())
    return np.array(poses)


def gap(width, x=2.0):
    """Two boxes ahead of the chair leaving a gap of ``width`` centred on its path."""
    return [Box(center=[x, width / 2 + 1.0], size=[0.4, 2.0]), Box(center=[x, -width / 2 - 1.0], size=[0.4, 2.0])]


def test_a_gap_5_cm_narrower_than_the_chair_is_not_entered():
    """Driving straight at it (the monitor may stop and turn away, never squeeze in)."""
    w = WIDTH - 0.05
    obs = gap(w)
    poses = drive(monitor(obs), 0.5, 0.0, 10.0)
    world = shapes(obs)
    assert min(footprint_at(p).distance(world) for p in poses) > 0.0          # no contact
    assert max(p[0] for p in poses) < 1.8 - 0.3                               # the body never in the gap
    assert max(p[0] for p in poses) + FOOTPRINT[1] > 1.8 - 0.3                 # ... but came near it


def test_a_gap_20_cm_wider_than_the_chair_is_passed():
    obs = gap(WIDTH + 0.20)
    poses = drive(monitor(obs), 0.5, 0.0, 10.0)
    world = shapes(obs)
    assert min(footprint_at(p).distance(world) for p in poses) > 0.0
    assert poses[-1][0] + FOOTPRINT[0] > 2.0 + 0.2                             # the rear is through


def test_a_pivot_between_two_close_obstacles_is_refused():
    """Cylinders beside the front corners' swing and a wall ahead: no turn on the spot is free
    (shapely finds the rotated footprint within the margin of a cylinder, both ways), so the
    monitor stops; without the cylinders it turns."""
    side = [Cylinder(center=[0.35, 0.62], radius=0.12), Cylinder(center=[0.35, -0.62], radius=0.12)]
    wall = [Box(center=[1.0, 0.0], size=[0.2, 3.0])]          # 15 cm ahead: a pivot's corners pass
    cfg = Safety()
    for sign in (1.0, -1.0):                        # the oracle: each pivot really meets a cylinder
        angles = np.linspace(0.0, sign * cfg.turn_angle, 200)
        assert min(footprint_at((0, 0, a)).distance(shapes(side)) for a in angles) < cfg.margin
    assert footprint_at((0, 0, 0)).distance(shapes(side + wall)) > cfg.margin
    d = monitor(side + wall).check(2.0, 0.0, np.zeros(3), np.zeros(3))
    assert d.action == "reverse" and d.u < 0.0 and d.r == 0.0     # no turn is free: back up
    behind = [Box(center=[-0.5, 0.0], size=[0.2, 3.0])]           # 10 cm behind: no way out
    mon = monitor(side + wall + behind)
    d = mon.check(2.0, 0.0, np.zeros(3), np.zeros(3))
    assert d.action == "stop" and (d.u, d.r) == (0.0, 0.0)
    poses = drive(mon, 0.0, 0.4, 10.0)                       # the pivot asked for: never into them
    assert min(footprint_at(p).distance(shapes(side)) for p in poses) > 0.0
    assert mon.check(0.0, 0.4, poses[-1], poses[-1]).action == "stop"
    d = monitor(wall).check(2.0, 0.0, np.zeros(3), np.zeros(3), prefer_turn=-1.0)
    assert d.action == "turn right" and d.u == 0.0 and d.r < 0.0
    d = monitor(wall + side[1:]).check(2.0, 0.0, np.zeros(3), np.zeros(3), prefer_turn=-1.0)
    assert d.action == "turn left" and d.r > 0.0           # the wanted side is closed: the other


def test_remembered_echoes_stop_the_chair_like_the_map():
    """An obstacle the map does not hold, known only by echoes, stops the chair as well."""
    mon = monitor([])
    pts = np.column_stack([np.full(20, 1.5), np.linspace(-0.5, 0.5, 20)])
    mon.remember(pts, np.zeros(3), 0.0)
    poses = drive(mon, 0.5, 0.0, 6.0)
    echoes = shapely.MultiPoint(pts)
    assert min(footprint_at(p).distance(echoes) for p in poses) > 0.5 * mon.cfg.margin
    mon.remember(np.zeros((0, 2)), np.zeros(3), mon.cfg.memory_time + 1.0)    # forgotten
    assert len(mon.memory) == 0


def test_moving_away_from_a_close_obstacle_is_allowed():
    """Closer than the margin already, a sweep that does not get closer passes: straight along a
    wall 3 cm to the left. Turning right swings the rear-left corner into it: refused."""
    mon = monitor([Box(center=[0.0, 0.36 + 0.1], size=[3.0, 0.2])])
    assert mon.check(0.3, 0.0, np.zeros(3), np.zeros(3)).action == "pass"
    assert mon.check(0.3, -0.3, np.zeros(3), np.zeros(3)).action != "pass"


@pytest.mark.parametrize("u", [-0.1, -0.03, 0.05])
def test_a_slow_command_closing_in_within_the_margin_stops(u):
    """Within the margin of a wall already (shapely: 1.5 cm, margin 2 cm, the door's), a slow
    command that closes in has time to collision 0, and is stopped or turned, never slowed: the
    sweep's first sample is a sixth of a second away at 0.1 m/s, so a time taken from the samples
    alone kept the scale t / time_before_collision above min_scale and the chair backed at a third
    of its speed into the box behind it (clutter-unknown seed 3295, in a door's realignment).
    Held through the monitor, the footprint never touches the wall. Caught: the first hit's sample
    time returned whether or not the obstacle was within the margin at the start."""
    gap = 0.015
    if u < 0:                                              # the wall behind the chair's rear
        wall = [Box(center=[FOOTPRINT[0] - gap - 0.1, 0.0], size=[0.2, 3.0])]
    else:                                                  # ... or ahead of its front
        wall = [Box(center=[FOOTPRINT[1] + gap + 0.1, 0.0], size=[0.2, 3.0])]
    assert footprint_at((0, 0, 0)).distance(shapes(wall)) == pytest.approx(gap)
    mon = monitor(wall, margin=0.02)
    assert mon.time_to_collision(u, 0.0, mon.cfg.horizon, np.zeros(3), np.zeros(3)) == 0.0
    assert mon.check(u, 0.0, np.zeros(3), np.zeros(3)).action not in ("pass", "slow")
    poses = drive(monitor(wall, margin=0.02), u, 0.0, 5.0)
    assert min(footprint_at(p).distance(shapes(wall)) for p in poses) > 0.0
    # the same wall known only by echoes (the remembered points' part of the sweep)
    mem = monitor([], margin=0.02)
    x = FOOTPRINT[0] - gap if u < 0 else FOOTPRINT[1] + gap
    mem.remember(np.column_stack([np.full(41, x), np.linspace(-1.0, 1.0, 41)]), np.zeros(3), 0.0)
    assert mem.time_to_collision(u, 0.0, mem.cfg.horizon, np.zeros(3), np.zeros(3)) == 0.0


@settings(max_examples=40, deadline=None)
@given(u=st.floats(-0.8, 0.8), r=st.floats(-1.2, 1.2), cx=st.floats(-2.0, 2.5), cy=st.floats(-2.0, 2.0),
       rad=st.floats(0.1, 0.5))
def test_time_to_collision_against_shapely(u, r, cx, cy, rad):
    """The first time the footprint comes within the margin of a cylinder along the exact arc, against
    shapely on a fine time grid: equal to within one sample's travel."""
    ob = [Cylinder(center=[cx, cy], radius=rad)]
    world = shapes(ob)
    if footprint_at((0, 0, 0)).distance(world) < 0.1:
        return
    mon = monitor(ob)
    t_c = mon.time_to_collision(u, r, 2.0, np.zeros(3), np.zeros(3))
    tau = np.linspace(0.0, 2.0, 2001)
    path = np.vstack([np.zeros((1, 3)), unicycle((0, 0, 0), u, r, 2.0, n=2000)])
    d = np.array([footprint_at(p).distance(world) for p in path])
    hits = np.flatnonzero(d < mon.cfg.margin)
    want = tau[hits[0]] if len(hits) else math.inf
    reach = abs(u) + abs(r) * mon.corner_radius
    slack = mon.cfg.resolution / max(reach, 1e-9) + 2.0 / 2000 + 0.01
    if math.isinf(want):
        # shapely's polygonal circle is inside the true one: allow a hit right at the margin
        assert math.isinf(t_c) or d.min() < mon.cfg.margin + 0.005
    else:
        assert t_c == pytest.approx(want, abs=slack)


# ------------------------------------------------------------------ the route on the known map

def test_a_route_goes_around_what_blocks_the_straight_line_and_keeps_its_clearance():
    from shapely.geometry import LineString

    from wcnav.agent.route import plan
    from wcnav.config import Wall
    wall = [Wall(start=[0.0, -3.0], end=[0.0, 2.0], thickness=0.2)]
    known = geometry.Map.from_obstacles(wall)
    route = plan(known, (-2.0, 0.0), (2.0, 0.0), clearance=0.45, comfort=1.0)
    assert route[-1] == (2.0, 0.0) and len(route) >= 2
    line = LineString([(-2.0, 0.0)] + route)
    body = LineString([(0.0, -3.0), (0.0, 2.0)]).buffer(0.1, cap_style="flat")
    assert line.distance(body) > 0.45 - 0.05                  # the clearance, to half a cell
    assert max(y for _, y in route) > 2.0                      # around the open end
    straight = 2 * math.hypot(2.0, 2.0 + 0.1 + 1.0)            # a string around the end at the comfort distance
    assert line.length < 1.1 * straight
    assert plan(geometry.Map.from_obstacles([]), (-2.0, 0.0), (2.0, 0.0), 0.45) == [(2.0, 0.0)]
    closed = [Wall(start=[0.0, -9.0], end=[0.0, 9.0], thickness=0.2)]
    assert plan(geometry.Map.from_obstacles(closed), (-2.0, 0.0), (2.0, 0.0), 0.45, border=0.3) is None


@pytest.mark.parametrize("overlap, inflation", [(0.03, 0.0), (-0.004, 0.05)])
def test_an_estimate_in_the_wall_does_not_let_every_command_pass(overlap, inflation):
    """Issue 31 (hallway-people seed 4, the monitor on): the estimate's heading was pulled 10° by a
    person's echoes and put the footprint 3 cm into the corridor's wall (or only its inflation: the
    estimate 4 mm clear, the footprint grown by 5 cm). The clearance was then 0 along every sweep,
    no sample came "closer still", and the monitor passed the drive into the wall. The largest
    footprint clear at the estimate decides instead: driving on into the wall is refused, driving
    back out of it or along it passes. shapely confirms the overlap. Catches the single
    (inflated) footprint of before: the drive passes."""
    wall = [Box(center=[0.0, 0.33 - overlap + 0.1], size=[6.0, 0.2])]      # its face at y = 0.33 - overlap
    mon = monitor(wall)
    grown = footprint_at(np.zeros(3)).buffer(inflation, join_style="mitre") if inflation else footprint_at(np.zeros(3))
    assert grown.intersects(shapes(wall))
    into = mon.time_to_collision(0.3, 0.5, 1.0, np.zeros(3), np.zeros(3), inflation)
    assert into < 1.0                                                  # a left arc swings the front in
    assert mon.map_clearances(np.zeros((1, 3)), inflation)[0] > 0.0      # a smaller footprint is clear
    assert mon.time_to_collision(-0.1, 0.0, 1.0, np.array([0.0, 0.0, 0.1]), np.zeros(3), inflation) == math.inf
    assert mon.time_to_collision(0.3, 0.0, 1.0, np.zeros(3), np.zeros(3), inflation) == math.inf


def _pocket(limit: float = 0.6, seconds: float = 30.0, corridor: bool = False):
    """The navigator holds (0.3, 0) into the pocket of test_a_pivot_between_two_close_obstacles_is_refused
    (or, ``corridor``, between walls 4 cm beside the chair, where no pivot is ever free): the monitor's
    commands and the poses, for ``reverse_limit`` = ``limit`` (0.6 m, the option's measured value; the
    default is 0, the rule before round 6)."""
    wall_y = 0.33 + 0.04 + 0.1                    # the chair's half width, 4 cm, the wall's half thickness
    side = ([Box(center=[0.0, wall_y], size=[6.0, 0.2]), Box(center=[0.0, -wall_y], size=[6.0, 0.2])]
            if corridor else [Cylinder(center=[0.35, 0.62], radius=0.12), Cylinder(center=[0.35, -0.62], radius=0.12)])
    obs = side + [Box(center=[1.0, 0.0], size=[0.2, 3.0])]
    mon = monitor(obs, reverse_limit=limit)
    pose, dt = np.zeros(3), 0.05
    poses, cmds = [pose.copy()], []
    for _ in range(int(round(seconds / dt))):
        d = mon.check(0.3, 0.0, pose, pose)
        cmds.append((d.u, d.r, d.action))
        pose = unicycle(pose, d.u, d.r, dt, n=5)[-1]
        poses.append(pose.copy())
    return np.array(poses), cmds, shapes(obs), mon.cfg


def _reversals(cmds) -> int:
    """How often the commanded speed changes sign (forward <-> backing up), stops skipped."""
    signs = [math.copysign(1.0, u) for u, _, _ in cmds if abs(u) > 1e-9]
    return sum(a != b for a, b in zip(signs, signs[1:]))


def test_a_backing_up_escape_ends_in_a_full_turn_not_in_the_forward_command():
    """The navigator drives into a pocket no pivot fits: the monitor backs up, and goes on backing up
    (the forward command would pass) until a turn is free, then turns ``turn_angle`` in full
    (issue 30: the chair does not undo what it chose while the reason persists). Planted bug, the
    escape ending as soon as the forward command passes (as before round 6, ``reverse_limit`` 0):
    the chair went forward and back to the end, 20+ reversals in 30 s (clutter-unknown 3012, 3054)."""
    poses, cmds, world, cfg = _pocket()
    assert min(footprint_at(p).distance(world) for p in poses) > 0.0           # shapely: no contact
    assert _reversals(cmds) <= 2                                              # back once, then on
    turned = np.flatnonzero([a.startswith("turn") for _, _, a in cmds])
    assert len(turned) and abs(poses[turned[-1] + 1][2] - poses[turned[0]][2]) >= cfg.turn_angle - 1e-9
    assert all(a == "reverse" for _, _, a in cmds[turned[0] - 5:turned[0]])  # backed up straight into the turn
    old_poses, old_cmds, _, _ = _pocket(limit=0.0)                            # the default: the option off
    assert _reversals(old_cmds) > 10 and max(abs(p[2]) for p in old_poses) < 1e-9


def test_a_backing_up_escape_that_finds_no_turn_goes_back_at_most_reverse_limit():
    """Between walls 4 cm beside the chair no pivot is free: each backing up goes at most
    ``reverse_limit`` (m, odometry) from where it began before the navigator's command is passed
    again (planted bug, no limit: the chair backed the whole 3 m corridor at once)."""
    poses, cmds, world, cfg = _pocket(corridor=True)
    assert min(footprint_at(p).distance(world) for p in poses) > 0.0
    assert not any(c[2].startswith("turn") for c in cmds)
    backed, i = [], 0
    for action, run in itertools.groupby(cmds, key=lambda c: c[2]):
        n = len(list(run))
        if action == "reverse":
            backed.append(poses[i][0] - poses[i + n][0])
        i += n
    step = cfg.reverse_speed * 0.05
    assert len(backed) >= 2 and all(cfg.reverse_limit - step <= b <= cfg.reverse_limit + step for b in backed)
