"""DVZ: d_h against an independent ray-ellipse solve, the Jacobians against finite differences,
and V_I = I^2/2 along a closed-loop avoidance run."""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import wcnav
from wcnav.agent import dvz
from wcnav.config import DVZ

P = DVZ()


def ray_ellipse_bisect(beta, z):
    """Where the ray at bearing beta leaves the ellipse centred -a_x ahead (bisection, no eq. 7)."""
    xc = -z.ax

    def inside(t):
        return ((t * math.cos(beta) - xc) / z.cx) ** 2 + ((t * math.sin(beta)) / z.cy) ** 2 - 1.0

    lo, hi = 0.0, 10.0 * z.cx
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if inside(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("u", [0.0, 0.3, 0.8])
def test_d_h_is_the_ray_ellipse_intersection(u):
    z = dvz.Zone.for_speed(u, P)
    for beta in np.linspace(-math.pi / 2, math.pi / 2, 37):
        assert dvz.d_h(beta, z) == pytest.approx(ray_ellipse_bisect(beta, z), abs=1e-9)
    # the reach the design states: 5/3 c_x ahead, 5/9 c_x to the side
    assert dvz.d_h(0.0, z) == pytest.approx(5 / 3 * z.cx)
    assert dvz.d_h(math.pi / 2, z) == pytest.approx(math.sqrt(5) / 3 * z.cx * math.sqrt(1 - 4 / 9))


def scan():
    rng = np.random.default_rng(1)
    beta = np.linspace(-1.4, 1.4, 9)
    rho = np.where(rng.random(9) < 0.7, rng.uniform(0.6, 1.4, 9), np.inf)
    return rho, beta


def intrusion(rho, beta, u):
    return dvz.deformation(rho, beta, u, P).I


@pytest.mark.parametrize("u", [0.2, 0.5, 0.9])
def test_jacobians_equal_central_finite_differences(u):
    rho, beta = scan()
    df = dvz.deformation(rho, beta, u, P)
    assert df.I > 0
    h = 1e-6
    J_u = (intrusion(rho, beta, u + h) - intrusion(rho, beta, u - h)) / (2 * h)
    # turning the chair by +dtheta turns a fixed scan by -dtheta in the chair frame
    J_th = (intrusion(rho, beta - h, u) - intrusion(rho, beta + h, u)) / (2 * h)
    # moving forward by ds shortens each range along its bearing by ds cos(beta) (eq. 12's model)
    F = (intrusion(rho - h * np.cos(beta), beta, u) - intrusion(rho + h * np.cos(beta), beta, u)) / (2 * h)
    assert df.J_u == pytest.approx(J_u, rel=1e-5)
    assert df.J_theta == pytest.approx(J_th, rel=1e-5)
    assert df.F == pytest.approx(F, rel=1e-5)


def test_partials_of_d_h_equal_finite_differences():
    z = dvz.Zone.for_speed(0.4, P)
    h = 1e-6
    for beta in np.linspace(-1.5, 1.5, 13):
        _, dcx, dbeta = dvz.d_h_partials(beta, z, P.cy_ratio, P.ax_ratio)
        zp = dvz.Zone(cx=z.cx + h, cy=P.cy_ratio * (z.cx + h), ax=P.ax_ratio * (z.cx + h))
        zm = dvz.Zone(cx=z.cx - h, cy=P.cy_ratio * (z.cx - h), ax=P.ax_ratio * (z.cx - h))
        assert dcx == pytest.approx((dvz.d_h(beta, zp) - dvz.d_h(beta, zm)) / (2 * h), rel=1e-6)
        assert dbeta == pytest.approx((dvz.d_h(beta + h, z) - dvz.d_h(beta - h, z)) / (2 * h), rel=1e-5, abs=1e-9)


def test_control_law_makes_V_dot_negative_and_handles_u_zero():
    rho, beta = scan()
    for u in (0.0, 1e-9, 0.4):
        df = dvz.deformation(rho, beta, u, P)
        u_dot, r = dvz.control_law(df, u, P)
        assert math.isfinite(u_dot) and math.isfinite(r)
        v_dot = df.I * (df.J_u * u_dot + df.J_theta * r + df.F * u)          # eq. (13)
        assert v_dot == pytest.approx(-df.I ** 2 * (P.k_u * df.J_u ** 2 + P.k_r * df.J_theta ** 2), abs=1e-9)
        assert v_dot <= 1e-12
    empty = dvz.deformation(np.full(5, np.inf), np.linspace(-1, 1, 5), 0.5, P)
    assert empty.I == 0.0 and dvz.control_law(empty, 0.5, P) == (0.0, 0.0)


def test_V_I_does_not_increase_in_closed_loop_avoidance():
    """Pure DVZ (no go-to-goal pull, no creep) in front of a wall: once the chair is in avoidance,
    V_I = I^2/2 decays: it never rises by more than 1 % of its peak from one step to the next (new
    echoes entering the cones as the chair turns make small jumps that the continuous law cannot see),
    and it ends well below its peak. A sign error in J_theta or F turns the chair into the obstacle
    and fails both."""
    over = {"agent.dvz.goal_fade": 1e-9, "agent.dvz.creep_speed": 0.0, "agent.dvz.memory_time": 0.0,
            "agent.control_period": 0.02, "sensors.range_noise_std": 0.0, "time_limit": 8.0,
            "agent.dvz.leave": 0.0, "agent.dvz.stop_clearance": 0.0}
    env = wcnav.load("paper-fig3", engine="kinematic", seed=0, overrides=over)
    agent = wcnav.make_agent("paper-fig3", seed=0, overrides=over)
    ts = env.reset()
    V = []
    while not ts.last():
        action = agent(ts)
        if agent.mode == "avoid":
            V.append(agent.intrusion ** 2 / 2)
        ts = env.step(action)
    assert len(V) > 50
    assert max(np.diff(V)) <= 1e-2 * max(V)
    assert V[-1] < 0.5 * max(V)


@settings(deadline=None, max_examples=200)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), max_size=40), st.integers(1, 36))
def test_polar_bins_hold_the_nearest_point_of_each_front_sector(points, n_bins):
    """Brute force by sector edges: each sector's reading is its nearest point, empty ones read
    inf at the sector's centre bearing, and points behind the chair are ignored.

    numpy's ``arctan2`` here and the kernel's libm ``atan2`` may differ in the last bit (AVX-512
    kernels, FMA variants), so the property is stated to 1e-12: points within 1e-9 rad of a
    sector edge are excluded, and among points whose distances tie within 1e-12 the reading may
    be any (which of exact equals wins: the next test)."""
    px = np.array([p[0] for p in points], float)
    py = np.array([p[1] for p in points], float)
    rho, beta = dvz.polar_bins(px, py, n_bins)
    edges = np.linspace(-math.pi / 2, math.pi / 2, n_bins + 1)
    bearing, dist = np.arctan2(py, px), np.hypot(px, py)
    assume(np.all(np.abs(bearing[:, None] - edges[None, :]) > 1e-9))    # no point on a sector edge
    for k in range(n_bins):
        inside = (bearing >= edges[k]) & (bearing < edges[k + 1])
        if inside.any():
            nearest = dist[inside].min()
            assert rho[k] == pytest.approx(nearest, rel=1e-12, abs=1e-300)
            ties = inside & (dist <= nearest * (1 + 1e-12))
            assert np.abs(bearing[ties] - beta[k]).min() <= 1e-12
        else:
            assert rho[k] == math.inf and beta[k] == pytest.approx(0.5 * (edges[k] + edges[k + 1]))


def test_of_points_at_exactly_the_same_distance_the_first_one_holds_the_sector():
    """(3, 4), (4, 3) and (5, 0) are all 5 m away (exactly, in binary): the first given wins."""
    for order in ([(3.0, 4.0), (4.0, 3.0), (5.0, 0.0)], [(4.0, 3.0), (5.0, 0.0), (3.0, 4.0)]):
        px, py = np.array(order).T
        rho, beta = dvz.polar_bins(px, py, 1)
        assert rho[0] == 5.0
        assert beta[0] == pytest.approx(math.atan2(order[0][1], order[0][0]), abs=1e-12)
