"""Definitions of ``wcnav.metrics.localization`` that evo's comparison (tests/test_angle_metrics.py,
tests/test_metrics.py) does not reach, each from the function's own documentation; each names the
mutant of the audit (docs/testing.md, round 12) it kills, seen failing with that mutant put in by hand."""
import numpy as np

from wcnav.metrics import localization


def test_the_path_length_to_each_pose_has_one_entry_per_pose_none_for_no_poses():
    """``path_distances``: the path length from the first pose to each pose — so as many entries as
    poses: none for an empty track, 0 for a single pose, the running sum of the steps' lengths.
    Mutant killed: the empty track's ``np.zeros(0)`` -> ``np.zeros(1)`` (a distance for a pose that
    does not exist; metrics() never asks, it returns {} for an empty track first)."""
    assert localization.path_distances(np.zeros((0, 3))).shape == (0,)
    assert localization.path_distances([]).shape == (0,)
    assert localization.path_distances([[1.0, 2.0, 0.3]]).tolist() == [0.0]
    track = [[0.0, 0.0, 0.0], [3.0, 4.0, 1.0], [3.0, 4.0, 2.0], [3.0, 5.0, 0.0]]
    assert localization.path_distances(track).tolist() == [0.0, 5.0, 5.0, 6.0]


def _se2(x, y, th):
    c, s = np.cos(th), np.sin(th)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def test_origin_alignment_moves_the_whole_pose_heading_included_by_one_rigid_motion():
    """``align_origin``: the estimate moved by the rigid motion that takes its first pose onto the
    reference's first pose — each aligned pose is T @ P_i with T = Q_0 @ P_0^-1 (3x3 homogeneous
    matrices, the oracle), so the first aligned pose is the reference's and every heading turns by
    the same angle. Mutants killed: the heading ``p[:, 2] + dth`` -> ``p[:, 1] + dth`` and
    -> ``p[:, 2] ** dth`` (metrics() uses only the aligned positions, so no evo comparison saw them)."""
    est = np.array([[1.0, 2.0, 0.4], [1.5, 2.2, 0.9], [2.5, 1.0, -2.0], [0.3, -1.0, 3.0]])
    ref = np.array([[-3.0, 0.5, -1.1], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    got = localization.align_origin(est, ref)
    t = _se2(*ref[0]) @ np.linalg.inv(_se2(*est[0]))
    for g, p in zip(got, est):
        m = t @ _se2(*p)
        assert np.allclose(g[:2], m[:2, 2])
        assert np.allclose([np.cos(g[2]), np.sin(g[2])], [m[0, 0], m[1, 0]])
    assert np.allclose(got[0], ref[0])
