"""The tracks of unexplained echoes (wcnav.agent.tracks) and the collision monitor's sweep of the
moving ones (wcnav.agent.safety), from their definitions: the Kalman update by hand, the time to
collision of a moving disc against shapely and a closed form, and a person walking into a
standing chair."""
from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

import wcnav
from wcnav import config, geometry
from wcnav.agent import tracks
from wcnav.agent.safety import CollisionMonitor
from wcnav.config import Safety
from wcnav.config.agent import Tracks

FOOTPRINT = (-0.30, 0.75, -0.33, 0.33)          # the nominal chair's (config.Chair)
DT = 0.1


def chair_frame(points_odom, pose):
    """Odometry-frame points (N, 2) in the chair frame at ``pose`` (the echoes a sensor gives)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = np.asarray(points_odom, float) - pose[:2]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def test_first_update_is_the_hand_computed_kalman_gain():
    """Two echoes of one track, the second dt later: the velocity is K_v (z1 - z0) with, by hand,
    P_xx = σ² + dt² σ_v² + q dt³/3, P_xv = dt σ_v² + q dt²/2, K_v = P_xv / (P_xx + σ²) (axes
    independent). Caught: F without its dt (the velocity not carried into the position), Q's
    off-diagonal terms left out."""
    cfg = Tracks(enabled=True)
    tr = tracks.Tracker(cfg)
    pose = np.array([0.0, 0.0, 0.0])
    z0, z1 = np.array([[2.0, 1.0]]), np.array([[1.9, 1.05]])
    tr.observe(z0, pose, 0.0)
    tr.observe(z1, pose, DT)
    sig, sv, q = cfg.sigma, cfg.speed_std, cfg.accel
    pxx = sig ** 2 + DT ** 2 * sv ** 2 + q * DT ** 3 / 3
    pxv = DT * sv ** 2 + q * DT ** 2 / 2
    kx, kv = pxx / (pxx + sig ** 2), pxv / (pxx + sig ** 2)
    assert len(tr.s) == 1
    np.testing.assert_allclose(tr.s[0, :2], z0[0] + kx * (z1[0] - z0[0]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.s[0, 2:], kv * (z1[0] - z0[0]), rtol=0, atol=1e-12)
    pvv = sv ** 2 + q * DT
    np.testing.assert_allclose(tr.P[0, 2, 2], pvv - pxv ** 2 / (pxx + sig ** 2), rtol=1e-12)


def test_velocity_of_a_scripted_walk_seen_from_a_moving_turning_chair():
    """A point walking at (-1.2, 0.5) m/s, seen in the chair frame of a chair driving an arc
    (0.4 m/s, 0.3 rad/s): after 3 s the track's velocity is the walk's in the odometry frame (a
    constant-velocity filter has no lag on a ramp), and in the chair frame it is that velocity
    rotated by the chair's heading. A post seen from the same chair comes out at rest and is not
    moving. Caught: the echoes kept in the chair frame (the post then moves at the chair's
    velocity), the chair-frame velocity not rotated."""
    cfg = Tracks(enabled=True)
    walker, post = tracks.Tracker(cfg), tracks.Tracker(cfg)
    v = np.array([-1.2, 0.5])
    p0 = np.array([5.0, 0.0])
    pose = np.array([0.0, 0.0, 0.0])
    for k in range(31):
        t = k * DT
        if k:
            pose = pose + [0.4 * DT * math.cos(pose[2]), 0.4 * DT * math.sin(pose[2]), 0.3 * DT]
        walker.observe(chair_frame([p0 + v * t], pose), pose, t)
        post.observe(chair_frame([[3.0, 2.0]], pose), pose, t)
    assert len(walker.s) == 1 and len(post.s) == 1
    np.testing.assert_allclose(walker.s[0, 2:], v, atol=0.02)
    assert walker.moving().all()
    assert np.hypot(*post.s[0, 2:]) < 0.02 and not post.moving().any()
    p, w = walker.chair_frame(pose)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    np.testing.assert_allclose(w[0], [c * v[0] + s * v[1], -s * v[0] + c * v[1]], atol=0.02)
    np.testing.assert_allclose(p[0], chair_frame([p0 + v * 3.0], pose)[0], atol=0.02)


def test_gate_and_forgetting():
    """An echo beyond the gate starts its own track; a track without an echo for more than
    ``lost`` s is dropped and a track not seen this step is not moving (the monitor does not
    predict a person on from where it was last seen). Caught: the gate's comparison reversed,
    moving() without the "seen this step" condition."""
    cfg = Tracks(enabled=True, lost=0.25)
    tr = tracks.Tracker(cfg)
    pose = np.zeros(3)
    for k in range(6):
        tr.observe([[2.0 - 0.1 * k, 0.0]], pose, k * DT)
    assert len(tr.s) == 1 and tr.moving().all()
    tr.observe([[0.0, 3.0]], pose, 0.6)                  # far beyond the gate: a new track
    assert len(tr.s) == 2 and not tr.moving().any()
    tr.observe(np.zeros((0, 2)), pose, 0.9)              # the first track unseen since 0.5 s
    assert len(tr.s) == 0


def shapely_first_hit(u, r, horizon, p, v, radius, margin, eps, n=4000):
    """The first time (fine samples) the footprint on the arc of (u, r) comes within ``margin`` of
    the disc at p + v t, closer than at the start by ``eps``: shapely's distances."""
    x0, x1, y0, y1 = FOOTPRINT
    corners = np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    d0 = None
    for t in np.linspace(0.0, horizon, n + 1):
        th = r * t
        if abs(r) < 1e-9:
            x, y = u * t, 0.0
        else:
            x, y = u / r * math.sin(th), u / r * (1 - math.cos(th))
        c, s = math.cos(th), math.sin(th)
        poly = Polygon([(x + c * a - s * b, y + s * a + c * b) for a, b in corners])
        d = poly.distance(Point(p + v * t)) - radius
        if d0 is None:
            d0 = d
            continue
        if d < margin and d < d0 - eps:
            return 0.0 if d0 < margin else t
    return math.inf


def monitor_with(p, v, **safety):
    mon = CollisionMonitor(FOOTPRINT, geometry.Map.from_obstacles([]),
                           Safety(tracks=Tracks(enabled=True), **safety))
    mon.movers = (np.array([p], float), np.array([v], float))
    return mon


def test_time_to_collision_of_a_disc_walking_head_on_is_the_closed_form():
    """Chair straight ahead at u, a disc of radius ρ on its axis at x = D walking at it at w: the
    gap D - x1 - ρ - (u + w) t reaches the margin at t* = (D - x1 - ρ - m) / (u + w); the sampled
    time is the first sample at or after t*. Caught: the disc swept standing (v ignored), its
    velocity's sign flipped."""
    for u, w, D in ((0.5, 1.3, 2.5), (0.2, 0.8, 1.5), (0.0001, 1.5, 2.2)):
        mon = monitor_with((D, 0.0), (-w, 0.0))
        t = mon.time_to_collision(u, 0.0, 1.0, np.zeros(3), np.zeros(3))
        t_star = (D - FOOTPRINT[1] - mon.cfg.tracks.radius - mon.cfg.margin) / (u + w)
        step = mon.cfg.resolution / max(u, w)
        assert t_star - 1e-9 <= t <= t_star + step + 1e-9, (u, w, D, t, t_star)


@pytest.mark.parametrize("seed", range(40))
def test_time_to_collision_of_a_moving_disc_against_shapely(seed):
    """Random arcs and discs crossing near the chair: the monitor's first hit is shapely's within
    one of its samples (0 and inf agree exactly). Caught: the disc's velocity taken in the wrong
    frame (not rotated with the footprint's heading), the radius not subtracted."""
    rng = np.random.default_rng(seed)
    u, r = rng.uniform(0.0, 0.8), rng.uniform(-0.6, 0.6)
    p = rng.uniform([-1.0, -2.5], [3.0, 2.5])
    ang = math.atan2(-p[1], -p[0]) + rng.uniform(-0.8, 0.8)     # roughly at the chair
    v = rng.uniform(0.3, 2.0) * np.array([math.cos(ang), math.sin(ang)])
    mon = monitor_with(p, v)
    cfg = mon.cfg
    got = mon.time_to_collision(u, r, cfg.horizon, np.zeros(3), np.zeros(3))
    want = shapely_first_hit(u, r, cfg.horizon, p, v, cfg.tracks.radius, cfg.margin, cfg.epsilon)
    reach = abs(u) + abs(r) * max(math.hypot(a, b) for a in FOOTPRINT[:2] for b in FOOTPRINT[2:])
    step = cfg.horizon / max(2, math.ceil(max(reach, float(np.hypot(*v))) * cfg.horizon / cfg.resolution))
    if math.isinf(want) or want == 0.0:
        assert got == want or (math.isfinite(got) and want - got <= step), (got, want)
    else:
        assert want - 1e-3 <= got <= want + step + 1e-3, (got, want)


def test_person_walking_into_a_standing_chair_is_stopped_for():
    """A chair standing still that is asked to creep ahead (0.3 m/s), a person coming from 60° to
    its left at 1.5 m/s at its front corner: its echoes, fed for 0.5 s, make the monitor stop the
    chair (no turn and no backing up is free of the person), where the echoes taken as standing
    points let the command pass. Caught: the movers left out of time_to_collision, the track's
    velocity not rotated into the chair frame (here the chair faces 90° in the odometry frame)."""
    pose = np.array([1.0, -2.0, math.pi / 2])
    corner = np.array([0.75, 0.33])                        # front left, chair frame
    heading = math.radians(60.0)
    start = corner + 1.0 * np.array([math.cos(heading), math.sin(heading)])
    v_chair = -1.5 * np.array([math.cos(heading), math.sin(heading)])
    c, s = math.cos(pose[2]), math.sin(pose[2])
    R = np.array([[c, -s], [s, c]])                         # chair -> odometry
    on = CollisionMonitor(FOOTPRINT, geometry.Map.from_obstacles([]), Safety(tracks=Tracks(enabled=True)))
    off = CollisionMonitor(FOOTPRINT, geometry.Map.from_obstacles([]), Safety())
    for k in range(6):
        echo = start + v_chair * k * DT
        on.track(echo[None, :], pose, k * DT)
        for mon in (on, off):
            mon.remember(echo[None, :], pose, k * DT)
    assert np.allclose(on.movers[1][0], v_chair, atol=0.05)
    assert np.allclose(on.tracker.s[0, 2:], R @ v_chair, atol=0.05)
    assert off.check(0.3, 0.0, pose, pose).action == "pass"
    d = on.check(0.3, 0.0, pose, pose)
    assert d.action == "stop" and d.u == 0.0 and d.r == 0.0


def test_without_tracks_nothing_moves():
    """``tracks.enabled = false`` (the default): no tracker, no movers; the sweep is the memory's."""
    mon = CollisionMonitor(FOOTPRINT, geometry.Map.from_obstacles([]), Safety())
    assert mon.tracker is None
    mon.track(np.array([[1.0, 0.0]]), np.zeros(3), 0.0)
    assert len(mon.movers[0]) == 0


def test_the_tracks_reach_the_closed_loop():
    """In a whole run (the navigator's compiled memory pass included) a person walking at the
    chair is tracked, and the chair stops for it sooner than without the tracks: shorter path.
    Caught at integration: the compiled memory pass (``echoes.remember_arcs``) returned before the
    tracks were fed, so a run with the tracks on was the run with them off, bit for bit."""
    def path(on):
        sc = config.scenario_from_dict({
            "name": "into", "target": {"x": 6.0, "y": 0.0}, "start": {"x": 0.5}, "time_limit": 15.0,
            "agent": {"safety": {"tracks": {"enabled": on}}},
            "people": [{"start": [5.0, 0.4], "route": [[-2.0, 0.4]], "speed": 1.0}]})
        return wcnav.run(sc, seed=0, engine="kinematic", log=False, plot=False)["metrics"]["path_length_m"]
    assert path(True) < path(False) - 0.02
