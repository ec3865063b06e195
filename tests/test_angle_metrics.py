"""Every angle metric across +-pi against evo (issue 29): tracks whose true and estimated headings
hover about +-pi, stored wrapped into [-pi, pi) (so they jump by 2 pi between neighbouring
poses), and the same tracks unwrapped and shifted by 2 pi k per pose, give evo's numbers: APE
rotation per pose and its RMSE, RPE rotation over 1 m, the rotational drift over 1 m and 5 m (all
pairs), the origin-aligned translation (evo's align_origin), and the total turn of the true
motion (the angle of consecutive rotations, from scipy).
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from wcnav.metrics import localization, navigation

evo = pytest.importorskip("evo")
from evo.core import metrics as evo_metrics  # noqa: E402
from evo.core.trajectory import PosePath3D  # noqa: E402
from evo.core.units import Unit  # noqa: E402

PR = evo_metrics.PoseRelation


def evo_path(p):
    q = np.column_stack([np.cos(p[:, 2] / 2), np.zeros(len(p)), np.zeros(len(p)), np.sin(p[:, 2] / 2)])
    return PosePath3D(np.column_stack([p[:, :2], np.zeros(len(p))]), q)


def wrapped(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def tracks(seed, n=300):
    """(ref, est): a path whose heading wanders about pi, crossing the cut again and again; the
    estimate a noisy copy with a slowly growing heading error of either sign."""
    rng = np.random.default_rng(seed)
    th = math.pi + 0.4 * np.sin(np.arange(n) / 9.0) + np.cumsum(rng.normal(0, 0.03, n))
    v = rng.uniform(0.0, 0.12, n)
    ref = np.column_stack([np.cumsum(v * np.cos(th)), np.cumsum(v * np.sin(th)), th])
    est = ref + np.column_stack([rng.normal(0, 0.03, (n, 2)), np.cumsum(rng.normal(0, 0.01, n))])
    return ref, est


def forms(p, rng):
    """The same poses with headings wrapped, raw, and each shifted by its own 2 pi k."""
    out = []
    for f in (wrapped, lambda a: a, lambda a: a + 2 * math.pi * rng.integers(-3, 4, len(a))):
        q = p.copy()
        q[:, 2] = f(p[:, 2])
        out.append(q)
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_trajectory_angle_metric_agrees_with_evo_across_pi(seed):
    """Bugs caught (each put into wcnav/metrics/localization.py once): the heading difference not
    wrapped in APE, or in RPE; wrap() giving [0, 2 pi) instead of [-pi, pi); align_origin's
    rotation with the wrong sign (the origin-aligned translation)."""
    ref0, est0 = tracks(seed)
    rng = np.random.default_rng(100 + seed)
    assert np.any(np.abs(np.diff(wrapped(ref0[:, 2]))) > math.pi)          # it does cross the cut
    ape = evo_metrics.APE(PR.rotation_angle_deg)
    ape.process_data((evo_path(ref0), evo_path(est0)))
    want = {"ape_rot": ape.error}
    for d, key in ((1.0, "rpe_1"), (1.0, "drift_1"), (5.0, "drift_5")):
        m = evo_metrics.RPE(PR.rotation_angle_deg, d, Unit.meters, 0.1, key.startswith("drift"),
                            pairs_from_reference=True)
        m.process_data((evo_path(ref0), evo_path(est0)))
        want[key] = m.error
    aligned = evo_path(est0)
    aligned.align_origin(evo_path(ref0))
    want["origin_trans"] = np.linalg.norm(aligned.positions_xyz[:, :2] - ref0[:, :2], axis=1)
    for ref, est in zip(forms(ref0, rng), forms(est0, rng)):
        np.testing.assert_allclose(localization.ape_rotation_deg(est, ref), want["ape_rot"], atol=1e-9)
        pairs = localization.pairs_by_distance(ref, 1.0)
        np.testing.assert_allclose(localization.rpe(est, ref, pairs)[1], want["rpe_1"], atol=1e-9)
        m = localization.metrics("est", est, ref, origin=True)
        assert m["est_ape_rot_rmse_deg"] == pytest.approx(math.sqrt(np.mean(want["ape_rot"] ** 2)), abs=1e-9)
        assert m["est_rpe_rot_1m_rmse_deg"] == pytest.approx(math.sqrt(np.mean(want["rpe_1"] ** 2)), abs=1e-9)
        assert m["est_rot_drift_deg_per_m_1m"] == pytest.approx(np.mean(want["drift_1"]) / 1.0, abs=1e-9)
        assert m["est_rot_drift_deg_per_m_5m"] == pytest.approx(np.mean(want["drift_5"]) / 5.0, abs=1e-9)
        assert m["est_ape_trans_rmse_origin_m"] == pytest.approx(math.sqrt(np.mean(want["origin_trans"] ** 2)),
                                                                 abs=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_total_turn_across_pi_is_the_sum_of_the_rotations_between_steps(seed):
    """The oracle: scipy's angle of R_k^-1 R_k+1 for each pair of consecutive true headings.
    Bug caught: the heading change not wrapped (every crossing of the cut adds 360 deg)."""
    ref, _ = tracks(seed)
    rots = Rotation.from_euler("z", ref[:, 2:3])
    want = np.degrees(np.sum((rots[:-1].inv() * rots[1:]).magnitude()))
    rng = np.random.default_rng(seed)
    for r in forms(ref, rng):
        t = np.arange(len(r)) * 0.1
        got = navigation.comfort(t, np.full(len(r), 0.3), np.zeros(len(r)), r[:, 2], 0.05)["total_turn_deg"]
        assert got == pytest.approx(want, rel=1e-9)


def test_the_metrics_are_the_names_listed_and_the_origin_one_only_when_asked():
    """``metrics`` gives exactly the names ``names`` lists (the NEEDS table of wcnav.metrics.run is
    built from them), with the origin-aligned APE only for ``origin=True``, and that one is evo's
    align_origin APE. Mutant caught: ``metrics``' default ``origin=False`` -> ``True`` (the only
    caller passes it, so only a call with the default sees it)."""
    ref, est = tracks(3)
    assert list(localization.metrics("est", est, ref)) == localization.names("est")
    got = localization.metrics("odom", est, ref, origin=True)
    assert list(got) == localization.names("odom", origin=True)
    ape = evo_metrics.APE(PR.translation_part)
    ape.process_data((evo_path(ref), evo_path(localization.align_origin(est, ref))))
    assert got["odom_ape_trans_rmse_origin_m"] == pytest.approx(ape.get_statistic(evo_metrics.StatisticsType.rmse),
                                                                rel=1e-9)
