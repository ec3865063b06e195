"""What the audit mutates, which fast tests judge each module, and which operators it applies."""
from __future__ import annotations

import re

# key -> the files it mutates, the pytest selection that judges it (never tests/test_golden.py), the
# Numba modules (file stems) whose cached kernels inline or call its kernels, and a per-mutant timeout (s).
MODULES: dict[str, dict] = {
    "geometry": dict(paths=["wcnav/geometry/kernels.py", "wcnav/geometry/map.py", "wcnav/geometry/cone.py"],
                     tests=["tests/test_geometry_definitions.py", "tests/test_geometry.py", "tests/test_cone.py",
                            "tests/test_kernels.py", "tests/test_expected_echoes.py", "tests/test_agent_kernels.py",
                            "tests/test_kinematic.py", "tests/test_generators.py", "tests/test_oracles.py",
                            "tests/test_sonar_model.py"],
                     numba=["kernels", "map", "cone", "kinematic", "physics", "navigation"], timeout=600),
    "sensors": dict(paths=["wcnav/world/sensors.py"],
                    tests=["tests/test_sonar_zones.py", "tests/test_sonar_model.py", "tests/test_oracles.py",
                           "tests/test_geometry.py", "tests/test_kinematic.py"],
                    numba=["kinematic", "physics"], timeout=600),
    "kinematics": dict(paths=["wcnav/agent/kinematics.py"],
                       tests=["tests/test_kinematics.py", "tests/test_particle_filter.py", "tests/test_odometry.py",
                              "-k", "not physics"],
                       numba=["kinematics", "odometry", "particle_filter"], timeout=600),
    "odometry": dict(paths=["wcnav/agent/odometry.py"],
                     tests=["tests/test_odometry.py", "tests/test_particle_filter.py", "tests/test_oracles.py",
                            "-k", "not physics"],
                     numba=["odometry", "particle_filter"], timeout=600),
    "particle_filter": dict(paths=["wcnav/agent/particle_filter.py"],
                            tests=["tests/test_particle_filter.py", "tests/test_oracles.py", "tests/test_pf_fused.py"],
                            numba=["particle_filter"], timeout=600),
    "dvz": dict(paths=["wcnav/agent/dvz.py"], tests=["tests/test_dvz.py", "tests/test_navigation.py"],
                numba=["dvz"], timeout=600),
    "fuzzy": dict(paths=["wcnav/agent/fuzzy.py"], tests=["tests/test_fuzzy.py", "tests/test_oracles.py"],
                  numba=[], timeout=600),
    "navigator": dict(paths=["wcnav/agent/navigator.py", "wcnav/agent/localizers/particle.py"],
                      tests=["tests/test_navigator_definitions.py", "tests/test_navigation.py", "tests/test_oracles.py",
                             "tests/test_agents.py"],
                      numba=[], timeout=900),
    "kalman": dict(paths=["wcnav/agent/localizers/kalman.py", "wcnav/agent/range_model.py",
                         "wcnav/agent/localizers/dead_reckoning.py"],
                   tests=["tests/test_kalman_wrap.py", "tests/test_kalman.py", "tests/test_oracles.py"], numba=[],
                   timeout=600),
    "agent_api": dict(paths=["wcnav/agent/protocol.py", "wcnav/agent/registry.py", "wcnav/agent/stacks.py"],
                      tests=["tests/test_agent_api_definitions.py", "tests/test_agents.py"], numba=[], timeout=900),
    # issue 29's modules: each judged by its own tests (the fastest, most specific first: pytest -x stops at the
    # first failure) and the oracle tests
    "safety": dict(paths=["wcnav/agent/safety.py"],
                   tests=["tests/test_safety_definitions.py", "tests/test_safety.py", "tests/test_oracles.py"],
                   numba=["safety"], timeout=600),
    "route": dict(paths=["wcnav/agent/route.py"],
                  tests=["tests/test_kernels.py", "tests/test_route_oracle.py", "tests/test_oracles.py"],
                  numba=["route"], timeout=240),
    "ending": dict(paths=["wcnav/world/ending.py"],
                   tests=["tests/test_ending_table.py", "tests/test_episode.py", "tests/test_oracles.py"],
                   numba=[], timeout=300),
    "localization": dict(paths=["wcnav/metrics/localization.py"],
                         tests=["tests/test_localization_definitions.py", "tests/test_angle_metrics.py",
                                "tests/test_metrics.py", "tests/test_oracles.py"],
                         numba=[], timeout=600),
    "arbiter": dict(paths=["wcnav/agent/arbiter.py"],
                    tests=["tests/test_arbiter_definitions.py", "tests/test_turns.py", "tests/test_oracles.py"],
                    numba=[], timeout=600),
    "arrival": dict(paths=["wcnav/agent/arrival.py"],
                    tests=["tests/test_arrival_definitions.py", "tests/test_turns.py", "tests/test_oracles.py"],
                    numba=[], timeout=600),
    "kinematic_world": dict(paths=["wcnav/world/kinematic.py"],
                            tests=["tests/test_kinematic.py", "tests/test_ending_table.py", "tests/test_people.py",
                                   "tests/test_sonar_model.py", "tests/test_oracles.py"],
                            numba=["kinematic"], timeout=600),
    "truth": dict(paths=["wcnav/world/truth.py"],
                  tests=["tests/test_truth.py", "tests/test_ending_table.py", "tests/test_results_io.py",
                         "tests/test_kinematic.py",
                         "tests/test_logs.py", "-k", "not ctrl_c and not killed and not physics"], numba=[],
                  timeout=900),
    "rollout": dict(paths=["wcnav/execution/rollout.py"],
                    tests=["tests/test_ending_table.py", "tests/test_episode.py", "tests/test_oracles.py"],
                    numba=[], timeout=600),
    "metrics": dict(paths=["wcnav/metrics/run.py"],
                    tests=["tests/test_oracles.py", "tests/test_metrics.py", "tests/test_particle_filter.py"],
                    numba=[], timeout=600),
    "replay": dict(paths=["wcnav/execution/replay.py"],
                   tests=["tests/test_replay_definitions.py", "tests/test_oracles.py", "tests/test_logs.py", "-k",
                          "replay"], numba=[], timeout=600),
    "odometry_check": dict(paths=["wcnav/calibration/odometry/analysis.py", "wcnav/calibration/odometry/config.py",
                                  "wcnav/calibration/odometry/experiments.py", "wcnav/calibration/umbmark.py",
                                  "wcnav/calibration/error_model.py"],
                           tests=["tests/test_error_model_definitions.py", "tests/test_odometry.py"], numba=[],
                           timeout=900),
}

_ARITH = "Add|Sub|Mul|Div|Pow"
_ORDER = "Eq|NotEq|Lt|LtE|Gt|GtE"
_AUDITED = re.compile(
    rf"core/(ReplaceBinaryOperator_({_ARITH})_({_ARITH})"
    rf"|ReplaceComparisonOperator_({_ORDER})_({_ORDER})|ReplaceComparisonOperator_(Is_IsNot|IsNot_Is|In_NotIn|NotIn_In)"
    r"|ReplaceUnaryOperator_(USub|UAdd|Not)_(USub|UAdd|Not|Delete)"
    r"|AddNot|ReplaceAndWithOr|ReplaceOrWithAnd|ReplaceTrueWithFalse|ReplaceFalseWithTrue"
    r"|ReplaceBreakWithContinue|ReplaceContinueWithBreak|ZeroIterationForLoop|NumberReplacer|ExceptionReplacer)$")


def audited(operator: str) -> bool:
    """Plausible slips only: arithmetic among + - * / **, ordering comparisons, signs, negations, boolean
    operators and constants, loop control, numbers, exception types. Not audited: bitwise and shift
    operators, // and % as targets (on floats they mostly crash at once), decorator removal (an
    ``@njit`` removed is the same computation) and Cosmic Ray's variable inserter/replacer."""
    return _AUDITED.match(operator) is not None
