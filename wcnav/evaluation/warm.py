"""Imported by the suite's forkserver before it forks workers: the world, the agent, dm_control
and MuJoCo are imported and every serial compiled kernel loaded, by two short episodes (a few
control steps in each engine), so that workers start warm. (Nothing here starts the ray
caster's thread pool: workers must not fork from a process that has one.)"""
from wcnav.evaluation import runner

for _engine in ("kinematic", "physics"):
    runner.run_episode("paper-fig3", engine=_engine, log=False, plot=False, overrides={"time_limit": 0.3})
