"""The ground truth type (wcnav.world.truth) against its docstrings (issue 29's mutation audit)."""
import dataclasses
import math

import pytest

from wcnav.world.truth import GroundTruth


def test_a_truth_known_only_as_a_pose_is_at_rest_without_contact_and_the_rest_unknown():
    """``at_pose``: the pose and time given, at rest (v = omega = 0), no contact and no collision,
    no slip, no termination, clearances and wheel angles NaN. Mutants caught: v 0.0 -> +-1.0,
    collisions 0 -> -1."""
    g = GroundTruth.at_pose(1.0, -2.0, 3.0, time=4.5)
    assert (g.x, g.y, g.theta, g.time) == (1.0, -2.0, 3.0, 4.5)
    assert g.v == 0.0 and g.omega == 0.0 and g.in_contact is False and g.collisions == 0
    assert g.max_wheel_slip == 0.0 and g.termination is None and g.collisions_people == 0
    assert math.isnan(g.clearance) and math.isnan(g.min_clearance) and all(map(math.isnan, g.wheel_angles))
    assert math.isnan(GroundTruth.at_pose(0.0, 0.0, 0.0).time)


def test_a_logged_truth_without_the_later_fields_reads_as_none_of_them_happened():
    """A ``/world/ground_truth`` message with the required fields only (a log written before roll,
    loads and people existed) reads back with roll = pitch = 0, no divergence, no loads, no
    people and no collision with a person; and every truth reads back as itself. Mutant caught:
    the default ``collisions_people`` 0 -> -1."""
    g = GroundTruth.at_pose(1.0, 2.0, 0.5, time=1.0)
    required = {k: v for k, v in g.as_dict().items() if k in GroundTruth.json_schema()["required"]}
    old = GroundTruth.from_message(required)
    assert old.roll == 0.0 and old.pitch == 0.0 and old.divergence is None
    assert old.caster_load is None and old.anti_tip_load is None and old.side_load is None
    assert old.collisions_people == 0 and old.people == ()
    full = dataclasses.replace(g, collisions_people=2, people=((1.0, 2.0, 0.1, 0.0),), roll=0.1)
    assert GroundTruth.from_message(full.as_dict()) == full


def test_a_truth_cannot_be_changed_once_made():
    """The world hands the same truth to the evaluator, the log and the episode's end; an agent or
    a metric that wrote into it would change what the others read: it is frozen (and hashable).
    Mutant caught: ``@dataclass(frozen=True)`` -> ``frozen=False``."""
    g = GroundTruth.at_pose(0.0, 0.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.x = 1.0                           # type: ignore[misc]
    assert {g: 1}[g] == 1
