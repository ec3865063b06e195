"""The Kalman-filter localizers: range Jacobians, filterpy's defects worked around, circular
heading, gating, lost reporting, dead reckoning against the odometry's own covariance, and the
particle filter's weighted covariance."""
import math

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter

from wcnav import geometry
from wcnav.agent.kinematics import step, wrap
from wcnav.agent.localizers.dead_reckoning import DeadReckoning
from wcnav.agent.localizers.kalman import EKFLocalizer, KalmanParams, UKFLocalizer, residual_x, state_mean
from wcnav.agent.odometry import Odometry, noise_model, propagate_covariance
from wcnav.agent.particle_filter import ParticleFilter
from wcnav.agent.range_model import RangeModel
from wcnav.config import load_scenario, scenario_from_dict

SHAPES = {
    "wall": {"kind": "wall", "start": [2.0, -3.0], "end": [2.5, 3.0], "thickness": 0.15},
    "box": {"kind": "box", "center": [2.2, 0.3], "size": [0.8, 1.4], "yaw": 0.6},
    "cylinder": {"kind": "cylinder", "center": [2.0, -0.2], "radius": 0.5},
}


def scene(obstacles, rays_per_cone=7, **over):
    sc = scenario_from_dict({"name": "t", "target": {"x": 9.0, "y": 0.0}, "obstacles": obstacles,
                             "sensors": {"rays_per_cone": rays_per_cone}})
    sc = load_scenario(sc, over or None)
    sonar = geometry.Sonar.from_config(sc.sensors)
    return sc, sonar, geometry.Map.from_obstacles(sc.obstacles, known_only=True)


@pytest.mark.parametrize("rays", [1, 7])
@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_range_jacobian_is_the_central_difference_of_the_ray_caster(shape, rays):
    _, sonar, world = scene([SHAPES[shape]], rays_per_cone=rays)
    model = RangeModel(sonar, world)
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(400):
        pose = np.array([rng.uniform(-1.5, 0.8), rng.uniform(-1.5, 1.5), rng.uniform(-1.2, 1.2)])
        h, H = model.jacobian(pose)
        C, C2 = model.central(pose, step=(1e-6,) * 3), model.central(pose, step=(1e-5,) * 3)
        for j in np.flatnonzero((h > 0) & (h < sonar.max_range)):
            if not np.allclose(C[j], C2[j], rtol=1e-4, atol=1e-5):
                continue                  # the winning ray changes within the step: not differentiable
            np.testing.assert_allclose(H[j], C[j], rtol=1e-4, atol=1e-5)
            assert np.any(H[j] != 0.0)
            checked += 1
    assert checked > 150


def test_central_jacobian_option_and_no_echo_rows():
    _, sonar, world = scene([SHAPES["wall"]])
    pose = np.array([0.0, 0.0, math.pi])      # facing away: no echo
    for method in ("analytic", "central"):
        h, H = RangeModel(sonar, world, method).jacobian(pose)
        assert np.all(h == sonar.max_range) and np.all(H == 0.0)
    pose = np.array([0.3, 0.1, 0.1])
    np.testing.assert_allclose(RangeModel(sonar, world, "central").jacobian(pose)[1],
                               RangeModel(sonar, world).jacobian(pose)[1], rtol=1e-4, atol=1e-5)


def make(kind, obstacles=(SHAPES["wall"],), pose0=(0.0, 0.0, 0.0), over=None, **params):
    sc, sonar, world = scene(list(obstacles), **(over or {}))
    cls = {"ekf": EKFLocalizer, "ukf": UKFLocalizer}[kind]
    return cls(sc.agent.localization, KalmanParams(**params), np.array(pose0, float), sc.chair.track,
               sonar, world), sonar, world


def test_filterpy_scalar_r_spreads_over_the_whole_innovation_covariance():
    """filterpy 2.0.0: a scalar R is eye(dim_z) * R with the constructor's dim_z; for a longer z
    the UKF silently broadcasts R into every entry of S, the EKF fails in its Joseph update.
    The localizers pass R as a matrix of the measurement's size."""
    points = MerweScaledSigmaPoints(3, alpha=1.0, beta=2.0, kappa=0.0)
    ukf = UnscentedKalmanFilter(3, 1, 1.0, hx=lambda x: x[:2], fx=lambda x, dt: x, points=points)
    ukf.x, ukf.P = np.zeros(3), np.eye(3) * 0.01
    ukf.predict()
    ukf.update(np.array([0.1, 0.2]), R=0.04)
    assert ukf.S[0, 1] == pytest.approx(0.04)                # the defect: R off the diagonal
    kf = ExtendedKalmanFilter(dim_x=3, dim_z=1)
    kf.x, kf.P = np.zeros(3), np.eye(3) * 0.01
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    with pytest.raises(ValueError):
        kf.update(np.array([0.1, 0.2]), lambda x: H, lambda x: H @ x, R=0.04)
    ekf, sonar, world = make("ekf")
    pose = np.zeros(3)
    z = sonar.read(world, pose)[0] + 0.01
    ekf.update(z)
    assert ekf.used >= 2
    _, Hm = RangeModel(sonar, world).jacobian(pose, z < sonar.max_range)
    P0 = np.diag(np.square(ekf.cfg.init_std))
    np.testing.assert_allclose(ekf.kf.S, Hm @ P0 @ Hm.T + np.eye(ekf.used) * ekf.sigma ** 2, rtol=1e-12)


def test_filterpy_ukf_update_before_predict_uses_zero_sigma_points():
    """filterpy 2.0.0: UKF.update uses the sigma points of the last predict (zeros before the
    first one). The localizer recomputes them from (x, P): its first update (the start, no
    motion yet) agrees with the EKF's on a nearly linear measurement."""
    points = MerweScaledSigmaPoints(3, alpha=0.5, beta=2.0, kappa=0.0)
    ukf = UnscentedKalmanFilter(3, 1, 1.0, hx=lambda x: x[:1], fx=lambda x, dt: x, points=points)
    ukf.x, ukf.P = np.array([1.0, 0.0, 0.0]), np.eye(3) * 0.01
    ukf.update(np.array([1.5]))
    np.testing.assert_array_equal(ukf.x, [1.0, 0.0, 0.0])    # all sigma points at 0: gain 0, no update
    small = {"agent.localization.init_std": [0.01, 0.01, 0.002]}
    u, sonar, world = make("ukf", over=small)
    e, _, _ = make("ekf", over=small)
    z = sonar.read(world, np.zeros(3))[0] + 0.02
    assert u.update(z) and e.update(z)
    assert np.linalg.norm(e.estimate()) > 5e-5                  # it moved
    np.testing.assert_allclose(u.estimate(), e.estimate(), rtol=0.02, atol=1e-5)
    np.testing.assert_allclose(u.covariance(), e.covariance(), rtol=0.02, atol=1e-8)


def test_ekf_predicts_the_mean_by_eq_3_not_linearly():
    ekf, _, _ = make("ekf", pose0=(1.0, 2.0, 0.5))
    track = ekf.prediction.track
    ekf.predict(0.30, 0.20)
    want = step(np.array([1.0, 2.0, 0.5]), 0.30, 0.20, track)
    want[2] = wrap(want[2])
    np.testing.assert_array_equal(ekf.estimate(), want)


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_heading_across_pi_stays_circular(kind):
    """Crossing +-pi: the estimate and its covariance are those of the same motion away from it."""
    kf, _, _ = make(kind, pose0=(0.0, 0.0, math.pi - 0.02))
    ref, _, _ = make(kind, pose0=(0.0, 0.0, 0.5))
    for _ in range(10):
        kf.predict(-0.01, 0.01)            # turning left through pi
        ref.predict(-0.01, 0.01)
    assert kf.estimate()[2] < 0 and abs(wrap(kf.estimate()[2] - (math.pi - 0.02) - (ref.estimate()[2] - 0.5))) < 1e-9
    np.testing.assert_allclose(kf.covariance()[2, 2], ref.covariance()[2, 2], rtol=1e-6)
    assert kf.covariance()[2, 2] < 0.01


def test_state_mean_and_residual_are_circular():
    sig = np.array([[0.0, 0.0, math.pi - 0.1], [0.0, 0.0, -math.pi + 0.1], [1.0, 2.0, math.pi]])
    m = state_mean(sig, np.array([0.25, 0.25, 0.5]))
    assert abs(wrap(m[2] - math.pi)) < 1e-12 and m[0] == 0.5 and m[1] == 1.0
    assert residual_x(np.array([0, 0, -math.pi + 0.1]), np.array([0, 0, math.pi - 0.1]))[2] == pytest.approx(0.2)


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_an_echo_of_an_unknown_obstacle_is_gated(kind):
    kf, sonar, world = make(kind)
    z = sonar.read(world, np.zeros(3))[0]
    before = kf.estimate()
    bad = z.copy()
    bad[np.argmin(z)] = 0.4                # a person in front, not in the map
    kf.update(bad)
    assert kf.gated == 1 and kf.used == int(np.sum(z < sonar.max_range)) - 1
    assert np.linalg.norm(kf.estimate()[:2] - before[:2]) < 0.02
    open_, _, _ = make(kind, gate_probability=1.0)          # no gate: the same reading pulls the estimate
    open_.update(bad)
    assert open_.gated == 0 and np.linalg.norm(open_.estimate()[:2] - before[:2]) > 0.05


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_filter_reports_itself_lost_and_recovered(kind):
    """Lost: over the last lost_window steps with echoes, more than lost_fraction of them gated."""
    kf, sonar, world = make(kind, lost_window=3)
    z = sonar.read(world, np.zeros(3))[0]
    wrong = np.where(z < sonar.max_range, 0.4, sonar.max_range)
    events = []
    for k in range(4):
        kf.update(wrong)
        events += kf.events
        assert kf.lost == (k >= 2) and kf.scalars()["echoes_gated"] == np.sum(z < sonar.max_range)
    kf.update(z)                           # window: wrong, wrong, right -> 2/3 gated
    assert kf.lost
    kf.update(z)                           # wrong, right, right -> 1/3
    events += kf.events
    assert events == ["localization lost", "localization recovered"] and kf.scalars()["lost"] == 0.0
    assert not kf.update(np.full(sonar.n, sonar.max_range)) and not kf.lost   # no echo: the window waits


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_filter_pulls_a_wrong_estimate_back_to_the_wall(kind):
    """Started 0.25 m too close to a wall it faces, the filter moves back out along its normal."""
    truth = np.array([0.0, 0.0, 0.0])
    kf, sonar, world = make(kind, pose0=(0.25, 0.0, 0.0))
    rng = np.random.default_rng(0)
    for _ in range(30):
        kf.predict(0.0, 0.0)
        kf.update(sonar.read(world, truth)[0] + rng.normal(0, 0.02, sonar.n))
    n = np.array([math.cos(math.atan2(6.0, 0.5) - math.pi / 2), math.sin(math.atan2(6.0, 0.5) - math.pi / 2)])
    assert abs((kf.estimate()[:2] - truth[:2]) @ n) < 0.03


def increments(n=200, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([0.05 + rng.normal(0, 0.01, n), 0.05 + 0.3 * np.sin(np.arange(n) / 20) * 0.03])


@pytest.mark.parametrize("model", ["wheel", "thrun"])
def test_dead_reckoning_is_the_odometry_and_its_first_order_covariance(model):
    sc = load_scenario("paper-fig4", {"agent.localization.motion_model.kind": model,
                                      "agent.localization.init_std": [0.0, 0.0, 0.0]})
    loc = sc.agent.localization
    pose0 = np.array([sc.start.x, sc.start.y, sc.start.theta])
    dr = DeadReckoning(loc, pose0, sc.chair.track)
    odo = Odometry(pose0, sc.chair.wheel_radius, sc.chair.track, 2048)
    inc = increments()
    for dl, drr in inc:
        dr.predict(dl, drr)
        odo.update(dl, drr)
    np.testing.assert_array_equal(dr.estimate(), odo.pose)
    want = propagate_covariance(noise_model(loc), inc, pose0, sc.chair.track)
    np.testing.assert_allclose(dr.covariance(), want, rtol=1e-10, atol=1e-15)
    assert not dr.update(np.zeros(4))


def test_ekf_prediction_alone_is_dead_reckoning():
    """Without echoes the EKF is dead reckoning, mean and covariance."""
    kf, _, _ = make("ekf", pose0=(0.0, 0.0, 0.3))
    sc, _, _ = scene([SHAPES["wall"]])
    dr = DeadReckoning(sc.agent.localization, np.array([0.0, 0.0, 0.3]), sc.chair.track)
    for dl, drr in increments(100):
        kf.predict(dl, drr)
        dr.predict(dl, drr)
    np.testing.assert_allclose(kf.estimate(), dr.estimate(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(kf.covariance(), dr.covariance(), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("model", ["wheel", "thrun"])
def test_ukf_prediction_matches_the_particles_motion_model(model):
    """The UKF's predicted mean and covariance against 20 000 particles moved by the particle
    filter's own noise model (eq. 17) over the same increments: the sigma points capture the
    mean's shrinking with heading spread that the EKF's linearization misses."""
    sc, _, _ = scene([SHAPES["wall"]], **{"agent.localization.motion_model.kind": model})
    kf, _, _ = make("ukf", pose0=(0.0, 0.0, 0.3))
    kf.prediction.model = noise_model(sc.agent.localization)
    ekf, _, _ = make("ekf", pose0=(0.0, 0.0, 0.3))
    ekf.prediction.model = kf.prediction.model
    rng = np.random.default_rng(0)
    x0 = np.array([0.0, 0.0, 0.3])
    p = x0 + rng.standard_normal((20000, 3)) * np.asarray(sc.agent.localization.init_std)
    for dl, drr in increments(100):
        kf.predict(dl, drr)
        ekf.predict(dl, drr)
        p = kf.prediction.model.move(p, dl, drr, kf.prediction.track, rng)
    mc_mean = np.array([p[:, 0].mean(), p[:, 1].mean()])
    mc_cov = np.cov(p[:, :2].T)
    se = np.sqrt(np.diag(mc_cov) / len(p))
    assert np.all(np.abs(kf.estimate()[:2] - mc_mean) < 4 * se + 2e-3)
    assert np.linalg.norm(kf.estimate()[:2] - mc_mean) < np.linalg.norm(ekf.estimate()[:2] - mc_mean)
    np.testing.assert_allclose(kf.covariance()[:2, :2], mc_cov, rtol=0.1, atol=2e-4)


def test_particle_covariance_is_the_weighted_covariance_circular_in_theta():
    sc = load_scenario("paper-fig4", {"agent.localization.init_std": [0.3, 0.2, 0.1]})
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles, known_only=True)
    for theta in (0.0, math.pi):           # a cloud straddling +-pi has the same spread
        pose0 = np.array([sc.start.x, sc.start.y, theta])
        pf = ParticleFilter(sc.agent.localization, pose0, sc.chair.track, sonar, world, np.random.default_rng(3))
        pf.log_w = np.log(np.random.default_rng(4).uniform(0.1, 1.0, pf.n))
        p = pf.particles.copy()
        p[:, 2] = wrap(p[:, 2] - theta)    # unwrapped around 0
        want = np.cov(p.T, aweights=pf.weights, bias=True)
        np.testing.assert_allclose(pf.covariance(), want, rtol=1e-6, atol=1e-12)


def test_each_face_of_each_rectangle_is_its_own_surface():
    """RangeModel.surfaces: a point on a rectangle's face gets the id 4 k + face (face 0 the local
    +x side, 1 -x, 2 +y, 3 -y) and that face's outward normal, a circle k the id 4 n_rects + k — by
    hand for two rotated rectangles and a circle: nine distinct surfaces. Mutant caught: the +x
    face's id 0 -> -1 (rectangle 1's +x face then shares rectangle 0's -y id 3, and rectangle 0's
    is "no surface")."""
    from wcnav.agent.range_model import RangeModel
    rects = [{"kind": "box", "center": [2.0, 0.0], "size": [0.4, 0.6], "yaw": 0.3},
             {"kind": "box", "center": [-2.0, 1.0], "size": [1.0, 0.2], "yaw": -1.1}]
    _, sonar, world = scene(rects + [{"kind": "cylinder", "center": [0.0, 3.0], "radius": 0.25}])
    model = RangeModel(sonar, world)
    pts, want_ids, want_n = [], [], []
    for k, r in enumerate(rects):
        c, s = math.cos(r["yaw"]), math.sin(r["yaw"])
        hx, hy = r["size"][0] / 2, r["size"][1] / 2
        for face, (lx, ly, nx, ny) in enumerate([(hx, 0.3 * hy, 1, 0), (-hx, -0.2 * hy, -1, 0),
                                                  (0.1 * hx, hy, 0, 1), (-0.4 * hx, -hy, 0, -1)]):
            pts.append((r["center"][0] + c * lx - s * ly, r["center"][1] + s * lx + c * ly))
            want_ids.append(4 * k + face)
            want_n.append((c * nx - s * ny, s * nx + c * ny))
    pts.append((0.0, 3.25))
    want_ids.append(8)
    want_n.append((0.0, 1.0))
    n, ids = model.surfaces(np.array(pts))
    assert ids.tolist() == want_ids and len(set(want_ids)) == 9
    np.testing.assert_allclose(n, want_n, atol=1e-12)


def test_the_documented_parameters_are_the_defaults():
    """docs/estimators.md's table of ``[agent.params]`` gives each key's default: KalmanParams'
    defaults are those. Mutant caught: ``lost_window`` 20 -> 19 (every other default too)."""
    import re
    from pathlib import Path

    from wcnav.agent.localizers.kalman import KalmanParams
    text = (Path(__file__).parent.parent / "docs" / "estimators.md").read_text()
    text = text[text.index("Parameters go in `[agent.params]`"):]
    text = text[:text.index("\n\n", text.index("| key |"))]
    rows = re.findall(r"^\| ((?:`\w+`(?:, )?)+) \| ([^|]+) \|", text, re.M)
    documented = {}
    for keys, values in rows:
        for key, value in zip(re.findall(r"`(\w+)`", keys), values.split(","), strict=True):
            documented[key] = value.strip().strip("`\"")
    defaults = KalmanParams()
    assert set(documented) == set(KalmanParams.model_fields)
    for key, value in documented.items():
        got = getattr(defaults, key)
        assert (got == value) if isinstance(got, str) else got == float(value), key


def test_an_update_with_echoes_the_model_cannot_predict_is_silent():
    """Echoes at sensors whose cone the known map does not reach are not modelled (gated out,
    docs/estimators.md): the update then divides nothing by zero — no numpy warning, which a run
    would print at every step. Mutant caught: the guard's ``np.where(modelled, S, 1.0)`` ->
    ``0.0`` (``y**2 / 0``)."""
    import warnings

    for kind in ("ekf", "ukf"):
        pose = (0.0, 0.0, 1.4)                 # some cones towards the wall, some not
        loc, sonar, world = make(kind, pose0=pose)
        z = np.full(sonar.n, 1.0)              # an echo everywhere, also where the known map is out of reach
        assert (sonar.read(world, np.array(pose))[0] >= sonar.max_range).any()
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            loc.update(z)
        assert loc.echoes == sonar.n and loc.gated >= 1
