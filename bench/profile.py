"""``python -m bench --profile``: where one control step's time goes, part by part, and a run's setup.

Timers (``time.perf_counter``) are wrapped around the functions that make up each part, for the
duration of one run, and removed after it; each part's figure is its *own* time — the time of a
wrapped call minus that of the wrapped calls inside it — so the parts add up to the step. A
wrapper costs about half a microsecond a call; the unprofiled wall time of the same run is
printed beside the profiled one (``step_ms_unprofiled``) so that the cost is visible.

Parts of the agent (the paper's navigator): ``cast`` (the filter's predicted ranges), ``motion``
(eq. 17), ``likelihood`` (eqs. 18-21), ``resampling`` (eqs. 22-23), ``estimate`` (the filter's
estimate, covariance and telemetry), ``perception`` (the range filter, echo points, DVZ memory),
``dvz`` (sectors, eqs. 9-14, the blocked test), ``monitor`` (the collision monitor and its
inputs), ``controller`` (odometry, the fuzzy controller, the command), ``agent other`` (the
rest of the navigator's step). Of the world: ``mujoco`` (the physics steps; with the compiled
substep loop, also the per-physics-step truth kernel inside it), ``sonar`` (the
sonar model: cone views, firings, readings), ``truth`` (the bookkeeping of ground truth after
every physics step and every control step), ``world other`` (dm_control's and dm_env's step).
Of the rollout: ``log`` (the MCAP observer in this process), ``trace`` (the trace kept for the
metrics), ``rollout other`` (the loop itself). Setup (before the first step): ``scenario``
(parsing, the family generator), ``world build`` (MJCF, MuJoCo compile, maps), ``route``,
``rule base``, ``agent other``, ``first reset``.
"""
from __future__ import annotations

import functools
import importlib
import importlib.util
import sys
import time
from collections import defaultdict
from pathlib import Path


class Profiler:
    """Own-time accumulators around wrapped callables (module docstring), by phase: ``setup``
    until the navigator's first step, ``step`` until the rollout returns, ``finish`` after."""

    def __init__(self):
        self.phase = "setup"
        self.own: dict[tuple[str, str], float] = defaultdict(float)
        self.calls: dict[tuple[str, str], int] = defaultdict(int)
        self._stack: list[list] = []
        self._undo: list[tuple] = []

    def timed(self, fn, part: str, within: tuple[str, ...] | None = None):
        """``fn`` with a timer that counts its own time as ``part`` (with ``within``: only when
        called from one of those parts; otherwise it counts for its caller)."""
        stack, own, calls, prof = self._stack, self.own, self.calls, self

        @functools.wraps(fn)
        def timed(*a, **k):
            if within is not None and not (stack and stack[-1][0] in within):
                return fn(*a, **k)
            frame = [part, 0.0]
            stack.append(frame)
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                el = time.perf_counter() - t0
                stack.pop()
                own[prof.phase, part] += el - frame[1]
                calls[prof.phase, part] += 1
                if stack:
                    stack[-1][1] += el

        timed.__wrapped_by_profiler__ = True      # type: ignore[attr-defined]
        return timed

    def wrap(self, owner: type, attr: str, part: str, within: tuple[str, ...] | None = None) -> None:
        """Time the method ``owner.attr`` as ``part``."""
        raw = owner.__dict__[attr]
        kind = type(raw) if isinstance(raw, (staticmethod, classmethod)) else None
        t = self.timed(raw.__func__ if kind else raw, part, within)
        setattr(owner, attr, kind(t) if kind else t)
        self._undo.append((owner, attr, raw))

    def wrap_function(self, fn, part: str, within: tuple[str, ...] | None = None) -> None:
        """Time the module-level function ``fn`` as ``part``, under every name a wcnav module
        holds it by (``from x import fn`` copies the reference)."""
        t = self.timed(fn, part, within)
        for name, mod in list(sys.modules.items()):
            if not (name == "wcnav" or name.startswith("wcnav.")) or mod is None:
                continue
            for attr, val in list(vars(mod).items()):
                if val is fn:
                    setattr(mod, attr, t)
                    self._undo.append((mod, attr, fn))

    def restore(self) -> None:
        for owner, attr, raw in reversed(self._undo):
            setattr(owner, attr, raw)
        self._undo.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.restore()


def _import(*names):
    """The first of the modules ``names`` that imports (files move between releases)."""
    import wcnav
    home = Path(wcnav.__file__).parent
    for n in names:
        spec = importlib.util.find_spec(n.rsplit(".", 1)[0])      # the package must be this tree's
        if spec is None or not spec.submodule_search_locations:
            continue
        if any(Path(p).is_relative_to(home) for p in spec.submodule_search_locations):
            try:
                return importlib.import_module(n)
            except ImportError:
                continue
    raise ImportError(names[0])


def _wrap_all(p: Profiler) -> None:
    from wcnav import config, geometry
    from wcnav.agent import dvz, echoes, fuzzy, navigator, odometry, particle_filter, perception, safety
    from wcnav.world import kinematic, physics, sensors
    rollout = _import("wcnav.execution.rollout", "wcnav.evaluation.rollout")
    families = _import("wcnav.config.families", "wcnav.world.generators")

    nav, pf = navigator.Navigator, particle_filter.ParticleFilter
    # setup
    p.wrap_function(config.load_scenario, "scenario")
    p.wrap_function(families.generate, "scenario")
    p.wrap(physics.Physics, "from_scenario", "world build")
    p.wrap(kinematic.KinematicWorld, "__init__", "world build")
    p.wrap(physics.Navigate, "__init__", "world build")
    p.wrap(nav, "__init__", "agent other")
    p.wrap(nav, "_route", "route")
    p.wrap(fuzzy.RuleBase, "load", "rule base")
    p.wrap(nav, "reset", "reset")
    p.wrap(physics.Navigate, "initialize_episode", "reset")
    p.wrap(kinematic.KinematicWorld, "reset", "reset")
    # the agent's step
    p.wrap(nav, "__call__", "agent other")
    p.wrap(nav, "telemetry", "estimate")
    p.wrap(geometry.Sonar, "read", "cast", within=("likelihood",))
    p.wrap(pf, "update", "likelihood")
    p.wrap(pf, "predict", "motion")
    p.wrap_function(particle_filter.residual_resample, "resampling")
    p.wrap(pf, "estimate", "estimate")
    p.wrap(pf, "covariance", "estimate")
    p.wrap(perception.RangePerception, "__call__", "perception")
    p.wrap(nav, "_obstacle_points", "perception")
    p.wrap_function(dvz.polar_bins, "dvz")
    p.wrap_function(dvz.deformation, "dvz")
    if hasattr(dvz, "bins_and_deformation"):              # both in one call (round 6)
        p.wrap_function(dvz.bins_and_deformation, "dvz")
    if hasattr(dvz, "perceive_zone"):                     # the median, the memory and the DVZ in one call (round 10)
        p.wrap_function(dvz.perceive_zone, "dvz")
    p.wrap(nav, "_avoid", "dvz")
    p.wrap(nav, "_blocked", "dvz")
    p.wrap(nav, "_unexplained_echoes", "monitor")
    p.wrap(nav, "_monitored", "monitor")
    p.wrap(safety.CollisionMonitor, "remember", "monitor")
    if hasattr(echoes, "remember_arcs"):                  # the monitor's memory in one pass (round 6)
        p.wrap_function(echoes.remember_arcs, "monitor")
    p.wrap(safety.CollisionMonitor, "check", "monitor")
    p.wrap(odometry.Odometry, "observe", "controller")
    p.wrap(fuzzy.FuzzyController, "__call__", "controller")
    p.wrap(nav, "_command", "controller")
    # the world's step
    p.wrap(physics.Physics, "step", "mujoco")
    p.wrap(physics.Navigate, "_after_substep", "truth")
    if "_after_truth" in physics.Navigate.__dict__:        # the compiled substep loop's Python part
        p.wrap(physics.Navigate, "_after_truth", "truth")
    p.wrap(physics.Navigate, "after_step", "truth")
    p.wrap(physics.Navigate, "ground_truth", "truth")
    p.wrap(physics.Navigate, "before_step", "world other")
    p.wrap(physics.Physics, "cone_view", "sonar")
    p.wrap(physics.Physics, "sonar_ranges", "sonar")
    p.wrap(sensors.UltrasonicSonar, "fire", "sonar")
    p.wrap(sensors.UltrasonicSonar, "observe", "sonar")
    p.wrap(physics.Navigate, "get_observation", "world other")
    p.wrap(physics.Environment, "step", "world other")
    p.wrap(kinematic.KinematicWorld, "step", "world other")
    p.wrap_function(kinematic._integrate, "truth")
    p.wrap(kinematic.KinematicWorld, "_fire", "sonar")
    p.wrap(kinematic.KinematicWorld, "_observe", "sonar")
    p.wrap(kinematic.KinematicWorld, "ground_truth", "truth")
    # the rollout
    p.wrap(rollout.TraceObserver, "step", "trace")
    from wcnav.logs.writer import LogObserver
    p.wrap(LogObserver, "step", "log")
    p.wrap(LogObserver, "start", "log")

    def phase(name):
        def enter(fn):
            @functools.wraps(fn)
            def f(*a, **k):
                p.phase = name
                return fn(*a, **k)
            return f
        return enter

    # the phases: the first step of the navigator starts "step", the rollout's return "finish"
    orig_call = nav.__dict__["__call__"]

    @functools.wraps(orig_call)
    def call(self, ts):
        if p.phase == "setup":
            p.phase = "step"
            p.marks["step"] = time.perf_counter()
        return orig_call(self, ts)

    nav.__call__ = call
    p._undo.append((nav, "__call__", orig_call))
    orig_rollout = rollout.rollout

    @functools.wraps(orig_rollout)
    def roll(*a, **k):
        try:
            return orig_rollout(*a, **k)
        finally:
            p.phase = "finish"
            p.marks["finish"] = time.perf_counter()

    for name, mod in list(sys.modules.items()):
        if name.startswith("wcnav") and mod is not None and getattr(mod, "rollout", None) is orig_rollout:
            mod.rollout = roll
            p._undo.append((mod, "rollout", orig_rollout))


AGENT = ("cast", "motion", "likelihood", "resampling", "estimate", "perception", "dvz", "monitor",
         "controller", "agent other")
WORLD = ("mujoco", "sonar", "truth", "world other")
ROLLOUT = ("log", "trace", "rollout other")
SETUP = ("scenario", "world build", "route", "rule base", "agent other", "reset", "setup other")


def profile_run(scenario: str, engine: str, seed: int = 0, log: bool = False, out=None,
                overrides: dict | None = None) -> dict:
    """One run of ``wcnav.run`` with the timers on (after an unprofiled one, after a short warm-up
    run): ms per control step by part, s of setup by part."""
    import wcnav

    def go(o=None):
        return wcnav.run(scenario, seed=seed, engine=engine, log=log and out is not None, plot=False,
                         out=None if out is None else f"{out}/{scenario}-{engine}-{seed}", overrides=o)

    go({**(overrides or {}), "time_limit": 0.3})                 # compiled kernels, imports: not timed
    t0 = time.perf_counter()
    r = go(overrides)
    wall = time.perf_counter() - t0
    p = Profiler()
    p.marks = {}
    try:
        _wrap_all(p)
        t0 = time.perf_counter()
        r = go(overrides)
        t_end = time.perf_counter()
    finally:
        p.restore()
    steps = max(1, p.calls.get(("step", "agent other"), 0))          # the navigator's steps
    setup_s = p.marks["step"] - t0
    loop_s = p.marks["finish"] - p.marks["step"]
    step = {k: 1e3 * p.own.get(("step", k), 0.0) / steps for k in AGENT + WORLD + ROLLOUT}
    step["rollout other"] = max(0.0, 1e3 * loop_s / steps - sum(step.values()))
    setup = {k: p.own.get(("setup", k), 0.0) for k in SETUP}
    setup["setup other"] = max(0.0, setup_s - sum(setup.values()))
    return {"scenario": scenario, "engine": engine, "seed": seed, "log": log, "steps": steps,
            "sim_s": r["metrics"]["sim_time_s"], "wall_s": wall, "wall_s_profiled": t_end - t0,
            "step_ms_unprofiled": 1e3 * wall / steps,
            "step_ms": {"agent": sum(step[k] for k in AGENT), "world": sum(step[k] for k in WORLD),
                        "rollout": sum(step[k] for k in ROLLOUT), **step},
            "setup_s": {"total": setup_s, **setup},
            "finish_s": t_end - p.marks["finish"]}


RUNS = (("paper-fig5", "kinematic", False), ("clutter", "kinematic", False),
        ("paper-fig5", "physics", True), ("clutter", "physics", False))


def profile(runs=RUNS, out=None) -> dict:
    """:func:`profile_run` of each (scenario, engine, log) of ``runs``: the paper's fig. 5 (the
    paper's agent, no monitor) and a clutter room (monitor and route on, the family's default),
    in both worlds with their default sonar."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:                  # a run with a log needs a folder
        return {f"{sc}/{engine}" + ("+log" if log else ""): profile_run(sc, engine, seed=0, log=log, out=out or tmp)
                for sc, engine, log in runs}


def table(prof: dict) -> str:
    """The profile as a text table: ms per control step by part, s of setup by part."""
    cols = list(prof)
    w = max(14, *(len(c) for c in cols))
    lines = ["ms per control step".ljust(16) + "".join(c.rjust(w + 2) for c in cols)]

    def row(label, get):
        lines.append(label.ljust(16) + "".join(get(prof[c]).rjust(w + 2) for c in cols))

    for group, parts in (("agent", AGENT), ("world", WORLD), ("rollout", ROLLOUT)):
        row(group.upper(), lambda r, g=group: f"{r['step_ms'][g]:.3f}")
        for k in parts:
            row("  " + k, lambda r, k=k: f"{r['step_ms'][k]:.3f}")
    row("step, profiled", lambda r: f"{sum(r['step_ms'][g] for g in ('agent', 'world', 'rollout')):.3f}")
    row("step, unprofiled", lambda r: f"{r['step_ms_unprofiled']:.3f}")
    lines.append("")
    lines.append("s of setup".ljust(16) + "".join(c.rjust(w + 2) for c in cols))
    for k in ("total",) + SETUP:
        row("  " + k if k != "total" else "SETUP", lambda r, k=k: f"{r['setup_s'][k]:.4f}")
    row("finish", lambda r: f"{r['finish_s']:.4f}")
    row("steps", lambda r: f"{r['steps']}")
    row("sim s / wall s", lambda r: f"{r['sim_s'] / r['wall_s']:.1f}")
    return "\n".join(lines)
