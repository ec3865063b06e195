"""Imported by the suite's forkserver before it forks a process per run: the world, the agent,
dm_control and MuJoCo are imported and every serial compiled kernel loaded, by two short
episodes (a few control steps in each engine), and the kinematic one writes its files (the
plotting stack and its fonts loaded once, not once a run), so that runs start warm. (Nothing
here starts the ray caster's thread pool: runs must not fork from a process that has one.)

Then the runs the suite named in :data:`executors.WARM_RUNS` (:func:`executors.family_warm_runs`:
a room of each scenario family and engine it runs often), 10 s of each, and the navigator's
blocked test: a family's route, collision monitor and echoes on all four sensors use kernels and
signatures paper-fig3 does not (the culled echo kernel and the beam likelihood first a few
seconds in, the blocked test only when it avoids; the first two for both layouts of a cast's
array), which each of its runs loaded from the numba cache itself otherwise
(docs/history/performance-rounds.md, rounds 7 and 8). A suite without them pays nothing."""
import json
import os
import tempfile

import numpy as np
from numba.core import types

from wcnav import config, geometry
from wcnav.agent import dvz, particle_filter
from wcnav.execution import executors, runner
from wcnav.geometry import kernels

FAMILY_WARM_S = 10.0        # s simulated of each family run
# kernels given a cast's (particles, sensors) array: a column slice of its buffer (layout 'A') when
# some sensors have no reading, the whole buffer ('C') when all have: which one a run meets first
# depends on its room (the argument's position)
_CAST_ARRAY_ARGUMENT = ((kernels.cone_echo_bounded_cs, 16), particle_filter.CAST_ARGUMENT)


def _both_layouts(dispatcher, k: int) -> None:
    """Load ``dispatcher`` also for the other layout of argument ``k`` of each signature it has."""
    for sig in list(dispatcher.signatures):
        a = sig[k]
        if isinstance(a, types.Array) and a.layout in "AC":
            dispatcher.compile((*sig[:k], a.copy(layout="C" if a.layout == "A" else "A"), *sig[k + 1:]))

with tempfile.TemporaryDirectory(prefix="wcnav-warm-") as _tmp:
    for _engine in ("kinematic", "physics"):
        runner.run_episode("paper-fig3", engine=_engine, log=False, plot=_engine == "kinematic",
                           out=_tmp if _engine == "kinematic" else None, overrides={"time_limit": 0.3})
_family = json.loads(os.environ.get(executors.WARM_RUNS, "[]"))
for _scenario, _engine, _seed, _overrides in _family:
    try:                    # a warm-up that fails warms less; the server must start (its runs judge)
        runner.run_episode(_scenario, seed=_seed, engine=_engine, log=False, plot=False,
                           overrides={**_overrides, "time_limit": FAMILY_WARM_S})
    except Exception:  # noqa: BLE001 - the runs themselves say what is wrong
        pass
if _family:
    for _dispatcher, _k in _CAST_ARRAY_ARGUMENT:
        _both_layouts(_dispatcher, _k)
    _sonar = geometry.Sonar.from_config(config.load_scenario("paper-fig3").sensors)
    dvz.blocked(np.full(_sonar.n, _sonar.max_range), _sonar.ray_x, _sonar.ray_y, np.cos(_sonar.ray_angle),
                np.sin(_sonar.ray_angle), _sonar.group, _sonar.n, 0.5, 0.5, 0.3, _sonar.max_range)
