"""The suite's warm server (wcnav.execution.warm) and the family runs a suite has it warm
(executors.family_warm_runs): a run forked from it starts with every compiled kernel it calls
already loaded."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from wcnav import config
from wcnav.execution import executors, plan


def kernels_a_room_loads(scenario: str, engine: str, seed: int) -> tuple[list, str | None]:
    """(Called in a run's process.) The compiled kernels a 15 s room loads or compiles itself (a
    call that finds no loaded overload reaches ``Dispatcher._compile_for_args``, whatever the
    cache's state), and :data:`executors.WARM_RUNS` as that process sees it."""
    from numba.core import dispatcher

    from wcnav.execution import runner
    seen = []
    orig = dispatcher.Dispatcher._compile_for_args

    def spy(self, *a, **k):
        seen.append(self.py_func.__qualname__)
        return orig(self, *a, **k)
    dispatcher.Dispatcher._compile_for_args = spy
    runner.run_episode(scenario, seed=seed, engine=engine, log=False, plot=False, overrides={"time_limit": 15.0})
    return sorted(set(seen)), os.getenv(executors.WARM_RUNS)


PROBE = textwrap.dedent("""
    import json, os, sys
    sys.path.insert(0, {tests!r})
    from wcnav import config
    from wcnav.execution import executors, plan
    import test_warm
    suite, path = config.load_suite("clutter-physics")
    runs = executors.family_warm_runs(plan.expand(suite, path))
    pool = executors.Processes(1, warm_runs=runs)
    print(json.dumps([runs, pool.submit(test_warm.kernels_a_room_loads, "clutter", "physics", 101).result(),
                      os.getenv(executors.WARM_RUNS)]))
    pool.shutdown()
""")


def test_a_family_run_forked_from_the_warm_server_loads_no_kernel():
    """A clutter-physics run forked from the warm server of its suite (clutter in physics, warmed
    by a room of its own) calls no compiled kernel that is not loaded yet: each such call costs
    each run ~0.003-0.013 s of CPU (numba's cache read; 7 of them a room: the route's three, the
    culled echo kernel, the beam update, the odometry-to-world points, the blocked test). Seen
    failing with the family room removed from warm.py (the room loaded the route's three and the
    odometry-to-world points), with ``_both_layouts`` skipped (the culled echo kernel and the beam
    update, for the cast's contiguous array), and with ``Processes`` not starting its server inside
    ``_warm_runs`` (the variable never reached it)."""
    out = subprocess.run([sys.executable, "-c", PROBE.format(tests=str(Path(__file__).parent))],
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    runs, (loaded, seen_env), parent_env = json.loads(out.stdout.strip().splitlines()[-1])
    assert runs == [["clutter", "physics", 100, {}]]
    assert seen_env is not None and json.loads(seen_env) == runs, "the warm server was not told the suite's runs"
    assert parent_env is None, "the suite's own environment keeps the warm server's variable"
    assert loaded == [], f"a run forked from the warm server loaded kernels itself: {loaded}"


def _specs(toml: str, tmp_path: Path) -> list:
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent(toml))
    suite, path = config.load_suite(str(f))
    return plan.expand(suite, path)


def test_the_warm_server_runs_a_room_of_each_family_and_engine_a_suite_runs_often(tmp_path):
    """A family (a [generator] scenario) and engine run WARM_MIN_RUNS times or more gets its first
    room warmed, once, with its overrides, when its agent is shipped; fixed scenarios, rarer
    families and others' agents none (their runs would not pay the server's extra second back; an
    agent's own code is not run in the server). Seen failing with the generator check removed
    (paper-fig5 warmed), the count ignored (the 9-run family warmed) and the agent's source
    ignored (agent_fixtures:blind warmed)."""
    many = list(range(100, 100 + executors.WARM_MIN_RUNS))
    specs = _specs(f"""
        name = "mixed"
        scenarios = ["clutter", "paper-fig5"]
        engine = ["physics", "kinematic"]
        seeds = {many}
        [matrix]
        "sensors.max_range" = [3.0]
    """, tmp_path)
    assert executors.family_warm_runs(specs) == [["clutter", "physics", 100, {"sensors.max_range": 3.0}],
                                                 ["clutter", "kinematic", 100, {"sensors.max_range": 3.0}]]
    assert executors.family_warm_runs(_specs(f"""
        name = "few"
        scenarios = ["clutter"]
        engine = "physics"
        seeds = {many[:-1]}
    """, tmp_path)) == []
    assert executors.family_warm_runs(_specs(f"""
        name = "yours"
        scenarios = ["clutter"]
        engine = "kinematic"
        seeds = {many}
        [matrix]
        "agent.kind" = ["agent_fixtures:blind", "paper"]
    """, tmp_path)) == [["clutter", "kinematic", 100, {"agent.kind": "paper"}]]
    paper, path = config.load_suite("paper")
    assert executors.family_warm_runs(plan.expand(paper, path)) == []
