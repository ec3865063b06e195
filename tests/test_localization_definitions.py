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
