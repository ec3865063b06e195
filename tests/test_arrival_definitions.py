"""The arrival check (wcnav.agent.arrival) against its docstrings' definitions, worked by hand
(issue 29's mutation audit): the landmark heading is the candidate nearest the estimate's heading,
among ``candidates`` evenly spaced turns, at which some sonar reads the known map nearer than
max_range - margin; while arrival is withheld the chair turns at ``turn_rate`` towards it the short
way round (the sign of the wrapped error), holds still within 0.1 rad of it, and is lost (still,
said once) ``lost_time`` after the first withholding."""
import math

import numpy as np
import pytest

from wcnav import config, geometry
from wcnav.agent.arrival import ArrivalCheck, MapAgreement, landmark_heading


@pytest.fixture(scope="module")
def sonar_map():
    sc = config.load_scenario("hallway")
    return geometry.Sonar.from_config(sc.sensors), geometry.Map.from_obstacles(sc.obstacles), sc


def nearest_seen_turn(sonar, known, x, y, th, candidates=36, margin=0.5):
    """|turn| of the nearest candidate heading th + 2 pi k / n at which some sensor, read alone at
    that one pose, is nearer than max_range - margin; None if none is."""
    best = None
    for k in range(candidates):
        turn = 2.0 * math.pi * k / candidates
        dist = min(turn, 2.0 * math.pi - turn)
        reading = sonar.read(known, np.array([[x, y, th + turn]]))[0]
        if (reading < sonar.max_range - margin).any() and (best is None or dist < best):
            best = dist
    return best


def test_the_landmark_heading_is_the_nearest_evenly_spaced_heading_that_sees_the_map(sonar_map):
    """On 40 seeded poses of the clutter map (some 2-3.5 m from everything): the heading found is the
    estimate's turned by a multiple of 10 degrees, some sensor there reads nearer than
    max_range - margin, and no candidate with a smaller turn does (None exactly when none sees
    anything). Mutants caught: the spacing 2 pi / n as 3 pi / n or 2 pi - n, the wrap's
    ``turns - 2.0 * math.pi`` as ``2.0 - math.pi``, the range max_range - margin as max_range * margin,
    the default margin 0.5 -> 1.5."""
    sonar, known, sc = sonar_map
    rng = np.random.default_rng(29)
    found = none = 0
    for _ in range(40):
        x, y, th = rng.uniform(-5.0, 14.0), rng.uniform(-6.0, 12.0), rng.uniform(-math.pi, math.pi)
        want = nearest_seen_turn(sonar, known, x, y, th)
        h = landmark_heading(sonar, known, (x, y, th))
        if want is None:
            assert h is None
            none += 1
            continue
        turn = math.remainder(h - th, 2.0 * math.pi)
        steps = turn / (2.0 * math.pi / 36)
        assert abs(steps - round(steps)) < 1e-9
        assert (sonar.read(known, np.array([[x, y, h]]))[0] < sonar.max_range - 0.5).any()
        assert abs(abs(turn) - want) < 1e-9
        found += 1
    assert found >= 10 and none >= 1


def test_the_withheld_chair_turns_the_short_way_to_the_landmark_and_holds_within_a_tenth_of_a_radian(sonar_map):
    """The yaw rate is copysign(turn_rate, remainder(heading - theta, 2 pi)), 0 when |error| < 0.1
    rad: error +-0.5 rad, the same across +-pi (theta shifted by 2 pi), 0.05 and exactly 0.1 rad.
    Mutants caught: ``heading - theta`` -> ``heading + theta``, ``abs(err) < 0.1`` -> ``<=``."""
    sonar, known, _ = sonar_map
    c = ArrivalCheck(tolerance=0.3, lost_time=5.0, turn_rate=0.25)
    pose = np.array([2.0, 0.0, 3.0])
    c.withhold(1.0, 0.5, sonar, known, pose)
    h = c.heading
    assert h is not None and h == landmark_heading(sonar, known, pose)
    for theta, rate in ((h - 0.5, 0.25), (h + 0.5, -0.25), (h - 0.5 + 2 * math.pi, 0.25),
                        (h + 0.5 - 2 * math.pi, -0.25), (h + 0.05, 0.0), (h - 0.05, 0.0)):
        assert c.withhold(2.0, 0.5, sonar, known, np.array([2.0, 0.0, theta]))[0] == rate
    c.heading = 0.1                                               # an error of exactly 0.1 rad: turning
    assert c.withhold(2.0, 0.5, sonar, known, np.array([2.0, 0.0, 0.0]))[0] == 0.25
    c.heading = 0.0999
    assert c.withhold(2.0, 0.5, sonar, known, np.array([2.0, 0.0, 0.0]))[0] == 0.0


def test_lost_exactly_lost_time_after_the_first_withholding_still_and_said_once(sonar_map):
    """``t - since >= lost_time``: still turning just before, lost (0 rad/s, one event) at exactly
    lost_time and after; certain means std <= tolerance (equal included); clear() starts the clock
    again. Mutants caught: ``>=`` -> ``>``, the clock from t = 0, the event repeated, ``<=`` -> ``<``."""
    sonar, known, _ = sonar_map
    c = ArrivalCheck(tolerance=0.3, lost_time=4.0)
    pose = np.array([2.0, 0.0, 3.0])
    _, ev = c.withhold(10.0, 0.5, sonar, known, pose)
    assert len(ev) == 1 and ev[0].startswith("arrival withheld") and not c.lost
    h = c.heading
    turning = np.array([2.0, 0.0, h - 1.0])
    rate, ev = c.withhold(13.75, 0.5, sonar, known, turning)
    assert rate == c.turn_rate and ev == [] and not c.lost
    rate, ev = c.withhold(14.0, 0.5, sonar, known, turning)
    assert rate == 0.0 and c.lost and len(ev) == 1 and ev[0].startswith("lost")
    rate, ev = c.withhold(15.0, 0.5, sonar, known, turning)
    assert rate == 0.0 and ev == []
    c.clear()
    c.lost = False
    _, ev = c.withhold(20.0, 0.5, sonar, known, turning)
    assert c.since == 20.0 and len(ev) == 1 and ev[0].startswith("arrival withheld")
    _, ev = c.withhold(23.9, 0.5, sonar, known, turning)
    assert not c.lost and ev == []
    assert c.certain(0.3) and c.certain(0.0) and not c.certain(0.3000001)


def test_an_echo_exactly_at_max_range_minus_margin_is_not_a_landmark():
    """"Nearer than max_range - margin" is strict: one sensor on the chair's axis 0.5 m ahead of
    it, one box whose face is 4.0 m ahead of the axle (exact in binary): its echo at exactly
    3.5 m = 4 - 0.5 is no landmark at any candidate heading, 1 cm nearer it is one, straight
    ahead. Mutant caught: ``ranges < max_range - margin`` -> ``<=``."""
    found = {}
    for face in (4.0, 3.99):
        sc = config.load_scenario("paper-fig3", {
            "sensors.layout": [{"name": "f", "x": 0.5, "y": 0.0, "bearing": 0.0}], "sensors.cone_half_angle": 0.2,
            "obstacles": [{"kind": "box", "center": [face + 0.25, 0.0], "size": [0.5, 0.5], "yaw": 0.0}]})
        sonar, known = geometry.Sonar.from_config(sc.sensors), geometry.Map.from_obstacles(sc.obstacles)
        assert sonar.read(known, np.zeros((1, 3)))[0, 0] == face - 0.5
        found[face] = landmark_heading(sonar, known, (0.0, 0.0, 0.0))
    assert found[4.0] is None and found[3.99] == 0.0


def one_sensor_box(face):
    """One sensor on the chair's axis 0.5 m ahead of it, one box whose face is ``face`` m ahead of
    the axle: at pose (x, 0, 0) the exact cone reads face - 0.5 - x (the geometry, by hand)."""
    sc = config.load_scenario("paper-fig3", {
        "sensors.layout": [{"name": "f", "x": 0.5, "y": 0.0, "bearing": 0.0}], "sensors.cone_half_angle": 0.2,
        "obstacles": [{"kind": "box", "center": [face + 0.25, 0.0], "size": [0.5, 0.5], "yaw": 0.0}]})
    return geometry.Sonar.from_config(sc.sensors), geometry.Map.from_obstacles(sc.obstacles)


def test_the_map_agreement_is_the_share_of_the_windows_echoes_within_tolerance_at_their_estimates():
    """Box face 3 m ahead: the map expects 2.5 m at (0, 0, 0) and 2.1 m at (0.4, 0, 0). Six
    echoes of 2.5 m at the right estimate agree, four at the estimate 0.4 m off do not (0.4 > 0.3
    m), a person's echo at 1.5 m (1 m short) does not, one of 2.2 m at the estimate 0.4 m off
    does (0.1 m); a max-range reading and a sensor that did not fire are not counted: 7 of 12.
    The window keeps the last ``window`` steps; fewer echoes than ``fewest``: not judged (1).
    Bugs caught (planted): only the echoes that read farther than expected counted as
    disagreeing (the person's short echo agrees: 8 of 12), the estimate of the last step used for
    the whole window (every echo compared at (0.4, 0, 0))."""
    sonar, known = one_sensor_box(3.0)
    a = MapAgreement(sonar, known, window=20, tolerance=0.3, fewest=8)
    right, off = np.array([0.0, 0.0, 0.0]), np.array([0.4, 0.0, 0.0])
    for _ in range(6):
        a.add([2.5], [True], right)
    for _ in range(4):
        a.add([2.5], [True], off)
    a.add([1.5], [True], right)
    a.add([2.2], [True], off)
    a.add([sonar.max_range], [True], right)
    a.add([1.0], [False], off)
    assert a.share() == (7 / 12, 12)
    b = MapAgreement(sonar, known, window=3, tolerance=0.3, fewest=2)
    for pose in (off, off, right, right, right):
        b.add([2.5], [True], pose)
    assert b.share() == (1.0, 3)
    c = MapAgreement(sonar, known, window=20, tolerance=0.3, fewest=8)
    for _ in range(7):
        c.add([1.0], [True], right)
    assert c.share() == (1.0, 7)


def test_the_short_way_round_wraps_errors_beyond_pi(sonar_map):
    """The error is wrapped by 2 pi: a landmark 4 rad to the left of the estimate's heading is
    2 pi - 4 = 2.28 rad to its right (turn right), 4 rad to the right is 2.28 rad left; 2.5 rad
    needs no wrap. Mutant caught (whole-module audit, round 6): the wrap's ``2.0 * math.pi`` ->
    ``2.0 ** math.pi`` (8.82: errors up to 4.41 rad went the long way)."""
    sonar, known, _ = sonar_map
    c = ArrivalCheck(tolerance=0.3, lost_time=5.0, turn_rate=0.25)
    pose = np.array([2.0, 0.0, 3.0])
    c.withhold(1.0, 0.5, sonar, known, pose)
    h = c.heading
    assert h is not None
    for off, rate in ((4.0, -0.25), (-4.0, 0.25), (2.5, 0.25), (-2.5, -0.25)):
        assert c.withhold(2.0, 0.5, sonar, known, np.array([2.0, 0.0, h - off]))[0] == rate


def test_the_withholding_event_says_why(sonar_map):
    """Withheld for the spread: the event gives the std against the tolerance; for another reason
    (the map agreement's), that reason, and the lost event the same. Mutant caught (round 6):
    ``reason or f"position std ..."`` -> ``reason and ...`` ("None" for the spread, the spread for
    a reason)."""
    sonar, known, _ = sonar_map
    pose = np.array([2.0, 0.0, 3.0])
    c = ArrivalCheck(tolerance=0.3, lost_time=1.0)
    _, ev = c.withhold(0.0, 0.5, sonar, known, pose)
    assert ev[0].startswith("arrival withheld: position std 0.50 m > tolerance 0.30 m")
    d = ArrivalCheck(tolerance=0.3, lost_time=1.0)
    _, ev = d.withhold(0.0, 0.1, sonar, known, pose, reason="the map explains 20 % of the echoes")
    assert ev[0].startswith("arrival withheld: the map explains 20 % of the echoes")
    _, ev = d.withhold(1.0, 0.1, sonar, known, pose, reason="the map explains 20 % of the echoes")
    assert ev == ["lost: the map explains 20 % of the echoes after 1 s; arrival not declared"]


def test_the_map_agreement_judges_from_exactly_fewest_echoes_and_a_window_of_one_step():
    """``fewest`` echoes are judged (only fewer are not: "below fewest"), and a window of one step
    (or less: at least one is kept) holds the last step only. Mutants caught (round 6): ``n <
    self.fewest`` -> ``<=`` and the window's floor ``max(int(window), 1)`` -> ``2``."""
    sonar, known = one_sensor_box(3.0)                        # the map expects 2.5 m at (0, 0, 0)
    right = np.array([0.0, 0.0, 0.0])
    a = MapAgreement(sonar, known, window=20, tolerance=0.3, fewest=8)
    for _ in range(8):
        a.add([1.0], [True], right)
    assert a.share() == (0.0, 8)
    for window in (1, 0):
        b = MapAgreement(sonar, known, window=window, tolerance=0.3, fewest=1)
        b.add([2.5], [True], right)
        b.add([1.0], [True], right)
        assert b.share() == (0.0, 1)


def test_with_no_landmark_in_range_the_chair_holds_still_and_says_so(sonar_map):
    """A box 30 m away, beyond every sensor's range at every candidate heading: no landmark, the
    withheld chair holds still (0 rad/s) and the event says "no landmark in sonar range"; beside
    the hallway's walls it says "turning to a landmark". Mutants caught (round 6): the no-landmark
    ``return 0.0`` -> ``1.0``, the event's ``self.heading is not None`` -> ``is None``."""
    sonar, known = one_sensor_box(30.0)
    pose = np.array([0.0, 0.0, 0.0])
    assert landmark_heading(sonar, known, pose) is None
    c = ArrivalCheck(tolerance=0.3, lost_time=5.0)
    rate, ev = c.withhold(0.0, 0.5, sonar, known, pose)
    assert rate == 0.0 and len(ev) == 1 and ev[0].endswith(", no landmark in sonar range")
    assert c.withhold(1.0, 0.5, sonar, known, pose) == (0.0, [])
    hall_sonar, hall_map, _ = sonar_map
    _, ev = ArrivalCheck(tolerance=0.3, lost_time=5.0).withhold(0.0, 0.5, hall_sonar, hall_map,
                                                                np.array([2.0, 0.0, 3.0]))
    assert len(ev) == 1 and ev[0].endswith(", turning to a landmark")


def test_an_echo_exactly_the_tolerance_from_the_expected_range_agrees():
    """"Within agreement_tolerance" is inclusive: the map expects exactly 2.5 m; echoes of 2.25 and
    2.75 m (0.25 m off, all exact in binary) agree at a tolerance of 0.25 m, 2.2 m does not.
    Mutant caught (round 6): ``<= self.tolerance`` -> ``<``."""
    sonar, known = one_sensor_box(3.0)
    right = np.array([0.0, 0.0, 0.0])
    assert sonar.read(known, right[None, :])[0, 0] == 2.5
    a = MapAgreement(sonar, known, window=20, tolerance=0.25, fewest=1)
    for z in (2.25, 2.75, 2.2):
        a.add([z], [True], right)
    assert a.share() == (2 / 3, 3)
