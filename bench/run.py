"""``python -m bench [--quick]``: performance figures of wcnav as JSON (issue: Performance).

pf_update_ms            one measurement update (exact cones, likelihood, normalization) of 1000
                        particles, default sonar, the paper-fig5 map; pf_update_rays_ms the same
                        with the 7-ray cones (sensors.cone = "rays"), against the same rays cast
                        with mujoco.mj_multiRay (one call per particle and sensor: the sensors
                        have different origins) on the same map compiled in MuJoCo;
                        pf_update_echo_ms the same update expecting the ultrasonic sonar's echoes
                        (the physics default), pf_update_echo_unculled_ms through every shape
physics_overhead        closed-loop paper-fig5 physics run (1000 particles) over a bare mj_step
                        loop for the same model and number of physics steps; with and without logs
                        (after one whole untimed run, the two alternated twice, the least of each)
kinematic_rtf           simulated seconds per wall second, kinematic world, full agent
suite_speedup_2_jobs    an 8-run suite, --jobs 1 over --jobs 2; against two_process_speedup_limit,
                        the speedup of the same kind of runs in two independent processes at once
                        (the four timings taken in turn, two or three rounds, the least of each)
safety_step_ms          the paper agent's control step (ms, mean over a kinematic paper-fig5 run), with
                        the collision monitor on; against the same run with it off (safety_overhead_ms:
                        the difference) and one monitor check alone (safety_check_ms)
terrain_step_us         one physics step of the world (env.step / physics steps; wheel commands held)
                        driving over each terrain class (docs/scenarios.md "Terrain"): a 1:12 ramp,
                        a 2 % cross-slope (height field), 13 mm bevelled thresholds, carpet; each
                        against the flat floor measured in the same run (terrain_step_ratio)
people_step_ms          one world step (a control period, the chair creeping ahead, its sonar read) of
                        hallway-people with 0, 2, 4 and 8 scripted or social people, per engine;
                        people_cost_ratio the same over 0 people (a scenario without people runs
                        the code path of before people existed: one ``is None`` test a step;
                        people_none_path_ENGINE checks it: no crowd, and in physics the compiled
                        substep loop, which a world with people leaves for the Python one); the
                        cases measured in turn, block by block over the same simulated time; medians
                        over the blocks (the ratio: of each block's ratio)
agent_process_overhead_ms  the cost per control step of the agent in its own process ([agent]
                        process = "own": observation, action and telemetry over a socket) over the
                        same agent in-process, on the same 150 observations of a kinematic paper-fig5
                        run, for the paper agent (1000 particles in its telemetry) and the odometry
                        agent; agent_process_ratio own / in per step; agent_process_start_s the
                        child's start (imports and factory, once per run);
                        boundary_check_us the boundary's checks of one step's action and telemetry
peak_rss_mb             of one physics run with logging, in a fresh process (its VmHWM: the peak
                        resident memory of that process alone)
mcap_mb_per_sim_minute  size of that run's log per simulated minute
physics_overhead_monitor
                        a clutter room (seed 0: the family's defaults, collision monitor and route
                        on, ultrasonic sonar) in physics with logs, over a bare mj_step loop for
                        the same model and number of physics steps; _no_log without logs (timed
                        as physics_overhead)
world_step_over_mujoco  the physics world's control step alone (env.step of a clutter room, seed 0,
                        ultrasonic sonar, wheel commands scripted: no agent) over 50 bare mj_step of
                        the same model driven the same way from the same start; each the least
                        over many short blocks of 25 control steps taken in turn (robust
                        on a loaded machine); world_step_ms, world_bare_ms. Where the tree has the
                        compiled substep loop (wcnav.world.physics.COMPILED_SUBSTEPS), also
                        world_step_python_ms: the same blocks with the Python loops of before
                        (the same arithmetic), and world_compiled_over_python
setup_s                 a kinematic clutter room's wall time before its first control step
                        (scenario, family generator, world, agent, route, resets), median over
                        seeds 1-5 in a warm process (seed 0 first, untimed); setup_physics_s:
                        the same in the physics world (each seed a new room: MJCF, compile)
dask_vs_local           a 16-run kinematic suite (paper-fig4, seeds 0-15) with --jobs 2 over the
                        same suite on a 2-worker Dask LocalCluster (>= 1: Dask is as fast; the
                        cluster's start included; the two in turn, the least of each)
clutter_physics_100_wall_s
                        ``wcnav suite clutter-physics --no-log --jobs 2`` (100 physics rooms);
                        only with --long
odometry_default_wall_s ``wcnav odometry`` with its default config; only with --long

``--profile`` prints instead the per-part time of one control step and of a run's setup
(:mod:`bench.profile`); ``--compare OLD.json`` adds each figure's ratio to an earlier output
(``--against NEW.json``: compare two outputs without measuring).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np


def _run_suite():
    """``run_suite`` wherever this tree keeps it (modules move between releases)."""
    from bench.profile import _import
    return _import("wcnav.execution.suite", "wcnav.evaluation.suite").run_suite


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def log_pair(sc, seed: int, out: Path) -> tuple[dict, dict]:
    """The wall time of one physics run of ``sc`` with the log and without, after the same warm-up:
    a whole run with the log first (untimed), so that neither timed run pays a compiled kernel
    loaded (or, with a cold numba cache, compiled) on first use, nor the log's imports; then the
    two alternated, log / no log / no log / log, the least of each. (The 0.5 s warm-up of before
    reached only some kernels' signatures: in a clutter room the echo kernel and the likelihood
    on all four sensors at once are first used later, so the first timed run, the log's, paid it: loaded from
    the numba cache, or compiled with a cold one.) Returns ({True: wall, False: wall}, the log
    run's result)."""
    import wcnav

    wcnav.run(sc, seed=seed, engine="physics", out=out / "warm", log=True, plot=False)
    walls = {True: float("inf"), False: float("inf")}
    result: dict = {}
    for k, log in enumerate((True, False, False, True)):
        t0 = time.perf_counter()
        r = wcnav.run(sc, seed=seed, engine="physics", out=out / f"run{k}", log=log, plot=False)
        walls[log] = min(walls[log], time.perf_counter() - t0)
        result = r if log else result
    return walls, result


def bench_pf(repeat: int) -> dict:
    import mujoco

    import wcnav
    from wcnav import geometry
    from wcnav.agent.particle_filter import ParticleFilter
    from wcnav.config import load_scenario

    sc = load_scenario("paper-fig5", {"agent.localization.resample_threshold": 1e-9})
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles, known_only=True)
    pose = np.array([2.2, 2.6, 0.785])                       # in the hallway: every sensor echoes
    pf = ParticleFilter(sc.agent.localization, pose, sc.chair.track, sonar, world, np.random.default_rng(0))
    ranges = sonar.read(world, pose)[0]
    pf.update(ranges)                                        # compile
    n = 50
    t_pf = best_of(lambda: [pf.update(ranges) for _ in range(n)], repeat) / n
    sonar = geometry.Sonar(sc.sensors.layout, sc.sensors.max_range, sc.sensors.cone_half_angle,
                           sc.sensors.rays_per_cone, "rays")
    pf = ParticleFilter(sc.agent.localization, pose, sc.chair.track, sonar, world, np.random.default_rng(0))
    pf.update(ranges)                                        # compile
    t_pf_rays = best_of(lambda: [pf.update(ranges) for _ in range(n)], repeat) / n
    echo = _pf_echo(sc, pose, world, n, repeat)

    env = wcnav.load(sc, engine="physics", seed=0)
    env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr
    parts = pf.particles.copy()
    k = len(sonar.ray_x) // sonar.n
    geomgroup = np.array([1, 0, 0, 0, 0, 0], np.uint8)       # obstacles only (arena group 0)
    geomid = np.zeros(k, np.int32)
    dist = np.zeros(k)

    def mujoco_rays():
        out = np.empty((len(parts), sonar.n))
        for i, (x, y, th) in enumerate(parts):
            c, s = np.cos(th), np.sin(th)
            for j in range(sonar.n):
                sl = slice(j * k, (j + 1) * k)
                ox = x + c * sonar.ray_x[sl][0] - s * sonar.ray_y[sl][0]
                oy = y + s * sonar.ray_x[sl][0] + c * sonar.ray_y[sl][0]
                a = th + sonar.ray_angle[sl]
                vec = np.column_stack([np.cos(a), np.sin(a), np.zeros(k)]).ravel()
                mujoco.mj_multiRay(m, d, np.array([ox, oy, sc.sensors.height]), vec, geomgroup, 1, -1,
                                   geomid, dist, None, k, sonar.max_range)
                hit = dist[dist >= 0]
                out[i, j] = min(hit.min(), sonar.max_range) if hit.size else sonar.max_range
        return out

    t_mj = best_of(mujoco_rays, max(1, repeat // 2))
    ours = sonar.read(world, parts)
    # rays that start inside an obstacle read 0 here and the far wall in MuJoCo: compare the rest
    c, s_ = np.cos(parts[:, 2:3]), np.sin(parts[:, 2:3])
    ox = parts[:, :1] + c * sonar.x - s_ * sonar.y
    oy = parts[:, 1:2] + s_ * sonar.x + c * sonar.y
    outside = world.points_distance(np.column_stack([ox.ravel(), oy.ravel()])).reshape(ox.shape) > 0
    agree = float(np.max(np.abs(mujoco_rays() - ours)[outside]))
    return {"pf_update_ms": t_pf * 1e3, "pf_update_rays_ms": t_pf_rays * 1e3, "mujoco_multiray_ms": t_mj * 1e3,
            "pf_vs_mujoco_rays": t_mj / t_pf_rays, "pf_vs_mujoco_max_range_diff_m": agree,
            "rays_per_update": int(len(parts) * len(sonar.ray_x)), **echo}


def _pf_echo(sc, pose, world, n: int, repeat: int) -> dict:
    """pf_update_echo_ms: the update of bench_pf with the ultrasonic sonar's expected echoes
    (``agent.localization.expected = "sensor"``, the physics world's default), and
    pf_update_echo_unculled_ms, the same updates through the loop over every shape (its reference,
    wcnav.geometry.cone.CULLED = False), measured in turn."""
    from wcnav import AgentSpec, config, geometry
    from wcnav.agent.localizers.particle import expected_sonar
    from wcnav.agent.particle_filter import ParticleFilter

    sonar = expected_sonar(AgentSpec.from_scenario(config.load_scenario(sc, {"sensors.model": "ultrasonic"})))
    pf = ParticleFilter(sc.agent.localization, pose, sc.chair.track, sonar, world, np.random.default_rng(0))
    ranges = sonar.read(world, pose)[0]
    cone = geometry.cone
    best = {True: float("inf"), False: float("inf")}
    try:
        for flag in best:                                    # compile
            cone.CULLED = flag
            pf.update(ranges)
        for _ in range(3 * repeat):                         # in turn, block by block: a loaded machine
            for flag in best:
                cone.CULLED = flag
                best[flag] = min(best[flag], best_of(lambda: [pf.update(ranges) for _ in range(n)], 1) / n)
    finally:
        cone.CULLED = True
    return {"pf_update_echo_ms": best[True] * 1e3, "pf_update_echo_unculled_ms": best[False] * 1e3}


def bench_physics(tmp: Path) -> dict:
    import mujoco

    import wcnav
    from wcnav.config import load_scenario

    sc = load_scenario("paper-fig5")
    walls, r = log_pair(sc, 0, tmp / "phys")
    wall_log, wall_nolog = walls[True], walls[False]
    n_steps = int(round(r["metrics"]["sim_time_s"] / sc.physics.timestep))

    env = wcnav.load(sc, engine="physics", seed=0)
    env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr
    d.ctrl[:] = [3.0, 3.2]

    def bare():
        for _ in range(n_steps):
            mujoco.mj_step(m, d)

    wall_bare = best_of(bare, 1)
    return {"physics_overhead": wall_log / wall_bare, "physics_overhead_no_log": wall_nolog / wall_bare,
            "physics_run_wall_s": wall_log, "physics_run_no_log_wall_s": wall_nolog,
            "bare_mj_step_wall_s": wall_bare, "physics_steps": n_steps,
            "physics_rtf": r["metrics"]["sim_time_s"] / wall_nolog}


def bench_terrain(repeat: int) -> dict:
    import wcnav
    from wcnav.config import load_scenario
    open_floor = {"obstacles": [], "waypoints": [], "target.x": 100.0, "target.y": 100.0, "time_limit": 600.0,
                  "episode.settle_time": 600.0, "start.x": 0.0, "start.y": 0.0, "start.theta": 0.0,
                  "physics.disturbances.area": [-5.0, 20.0, -8.0, 8.0]}
    cases = {
        "flat": [],
        "ramp": [{"kind": "ramp", "start": [0.8, 0.0], "length": 2.4, "rise": 0.2, "width": 2.0, "landing": 1.0}],
        "cross_slope": [{"kind": "cross_slope", "center": [3.5, 0.0], "length": 9.0, "width": 4.0, "grade": 0.02}],
        "threshold": [{"kind": "threshold", "center": [1.0 + 0.8 * i, 0.0], "height": 0.013, "bevel": 0.026,
                       "width": 1.2} for i in range(7)],
        "carpet": [{"kind": "surface", "center": [3.5, 0.0], "size": [9.0, 4.0], "surface": "high_pile"}],
    }
    steps = 120                          # control steps: 12 s at 3 rad/s, about 6 m over the terrain
    drives = {}
    for name, regions in cases.items():
        sc = load_scenario("hallway", {**open_floor, "floor.regions": regions})
        env = wcnav.load(sc, engine="physics", seed=0)
        n_sub = int(round(sc.agent.control_period / sc.physics.timestep))

        def drive(env=env):
            env.reset()
            for _ in range(steps):
                env.step([3.0, 3.0])
        drive()                          # compiled kernels, caches
        drives[name] = drive
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(repeat):              # interleaved: a change of the machine's load hits every case
        for name, drive in drives.items():
            best[name] = min(best[name], best_of(drive, 1))
    out = {k: v / (steps * n_sub) * 1e6 for k, v in best.items()}
    return {"terrain_step_us": out, "terrain_step_ratio": {k: v / out["flat"] for k, v in out.items()}}


def bench_kinematic(repeat: int) -> dict:
    import wcnav
    from wcnav.config import load_scenario
    sc = load_scenario("paper-fig5")
    wcnav.run(sc, seed=0, engine="kinematic", log=False, plot=False)      # compile
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = wcnav.run(sc, seed=0, engine="kinematic", log=False, plot=False)
        w = time.perf_counter() - t0
        best = w if best is None else min(best, w)
    return {"kinematic_rtf": r["metrics"]["sim_time_s"] / best, "kinematic_run_wall_s": best,
            "kinematic_sim_s": r["metrics"]["sim_time_s"]}


def bench_safety(repeat: int) -> dict:
    import wcnav
    from wcnav.config import load_scenario

    def agent_ms(enabled: bool) -> tuple[float, object]:
        sc = load_scenario("paper-fig5", {"agent.safety.enabled": enabled})
        best, agent = float("inf"), None
        for _ in range(repeat):
            env, agent = wcnav.load(sc, engine="kinematic", seed=0), wcnav.make_agent(sc, seed=0)
            ts, spent, n = env.reset(), 0.0, 0
            while True:
                t0 = time.perf_counter()
                action = agent(ts)
                spent += time.perf_counter() - t0
                n += 1
                if ts.last() or agent.done:
                    break
                ts = env.step(action)
            best = min(best, 1e3 * spent / n)
        return best, agent

    off, _ = agent_ms(False)
    on, agent = agent_ms(True)
    mon, est = agent.monitor, agent.estimate
    n = 200
    t_check = best_of(lambda: [mon.check(0.5, 0.2, est, est, 0.02, 0.02) for _ in range(n)], repeat) / n
    return {"safety_step_ms": on, "agent_step_ms_without_safety": off, "safety_overhead_ms": on - off,
            "safety_check_ms": 1e3 * t_check}


CREEP = np.array([0.5, 0.5])    # rad/s on both wheels: the chair creeps ahead at 8.5 cm/s (its readings change)


def bench_people(repeat: int) -> dict:
    import wcnav
    from wcnav.config import load_scenario

    def world(engine: str, n: int, behaviour: str):
        sc = load_scenario("hallway-people", {"generator.people": n, "generator.behaviour": behaviour,
                                              "time_limit": 1000.0, "episode.end_on_collision": False}, seed=0)
        env = wcnav.load(sc, engine=engine, seed=0)
        env.reset()
        for _ in range(5):                          # warm: compiled kernels
            env.step(CREEP)
        return env

    def without_people_path(env, engine: str) -> bool:
        """The world of a scenario without people takes the path of before people existed: no crowd,
        and in physics the compiled substep loop (the Python loop is what people need)."""
        from wcnav.world import physics
        if engine == "kinematic":
            return env.crowd is None
        return env.task.crowd is None and (env.physics.run_substeps is not None) == physics.COMPILED_SUBSTEPS

    out: dict = {}
    cases = [(0, "scripted")] + [(n, b) for b in ("scripted", "social") for n in (2, 4, 8)]
    for engine in ("kinematic", "physics"):
        envs = {case: world(engine, *case) for case in cases}
        out[f"people_none_path_{engine}"] = without_people_path(envs[(0, "scripted")], engine)
        steps = 20 if engine == "kinematic" else 5
        times: dict = {case: [] for case in cases}
        for _ in range(5 * repeat):                 # interleaved: each round every case over the same sim time
            for case, env in envs.items():
                times[case].append(best_of(lambda env=env, k=steps: [env.step(CREEP) for _ in range(k)], 1))
        base = np.array(times[(0, "scripted")])
        out[f"people_step_ms_{engine}_0"] = 1e3 * float(np.median(base)) / steps
        for n, behaviour in cases[1:]:
            t = np.array(times[(n, behaviour)])
            out[f"people_step_ms_{engine}_{behaviour}_{n}"] = 1e3 * float(np.median(t)) / steps
            out[f"people_cost_ratio_{engine}_{behaviour}_{n}"] = float(np.median(t / base))
    return out


def bench_agent_process(repeat: int) -> dict:
    import wcnav
    from wcnav.agent.fault import check_action, check_telemetry
    from wcnav.config import load_scenario
    from wcnav.execution import isolation
    out = {}
    for kind in ("paper", "odometry"):
        sc = load_scenario("paper-fig5", {"agent.kind": kind})
        spec = wcnav.AgentSpec.from_scenario(sc)
        env, agent = wcnav.load(sc, engine="kinematic", seed=0), wcnav.make_agent(sc, seed=0)
        agent.reset()
        steps = [env.reset()]                         # 150 observations of a closed-loop run
        while len(steps) < 150 and not steps[-1].last():
            steps.append(env.step(agent(steps[-1])))
        t0 = time.perf_counter()
        proxy = isolation.make_agent(spec, 0, "own")
        start = time.perf_counter() - t0

        def through(a, both, steps=steps):
            def go():
                a.reset()
                for k, ts in enumerate(steps):
                    if both:
                        a.act_and_report(ts, k)
                    else:
                        a(ts)
                        a.telemetry()
            return go
        try:
            t_in = best_of(through(agent, False), repeat) / len(steps)
            t_own = best_of(through(proxy, True), repeat) / len(steps)
        finally:
            proxy.close()
        suffix = "" if kind == "paper" else f"_{kind}"
        out[f"agent_process_overhead_ms{suffix}"] = 1e3 * (t_own - t_in)
        out[f"agent_step_ms_in_process{suffix}"] = 1e3 * t_in
        out[f"agent_process_ratio{suffix}"] = t_own / t_in
        out[f"agent_process_start_s{suffix}"] = start
    agent = wcnav.make_agent("paper-fig5")
    ts = wcnav.load("paper-fig5", engine="kinematic").reset()
    agent.reset()
    action = agent(ts)
    tel = agent.telemetry()
    first = tel.given()
    n = 2000
    t = best_of(lambda: [(check_action(action, 6.0, 1), check_telemetry(tel, 1, first)) for _ in range(n)], repeat)
    out["boundary_check_us"] = 1e6 * t / n
    return out


def bench_suite(tmp: Path, rounds: int) -> dict:
    run_suite = _run_suite()
    suite = tmp / "eight.toml"
    suite.write_text(textwrap.dedent("""
        name = "eight"
        scenarios = ["paper-fig4"]
        seeds = [0, 1, 2, 3, 4, 5, 6, 7]
        engine = "kinematic"
    """))
    warm = tmp / "warm.toml"          # the worker pool's first start (imports, compiled kernels) is not timed
    warm.write_text('name = "warm"\nscenarios = ["paper-fig4"]\nseeds = [0, 1]\nengine = "kinematic"\n')
    run_suite(warm, tmp / "suite-warm", jobs=2, log=False)
    # the machine's own limit: the same runs in two independent processes at once, against one alone
    # (two busy cores share caches, memory and clocks)
    code = ("import time, wcnav; wcnav.run('paper-fig4', engine='kinematic', log=False, plot=False); "
            "t = time.perf_counter(); [wcnav.run('paper-fig4', seed=s, engine='kinematic', log=False, plot=False) "
            "for s in range(4)]; print(time.perf_counter() - t)")

    def processes(n):
        ps = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True) for _ in range(n)]
        return max(float(p.communicate()[0]) for p in ps)

    def suite_jobs(jobs):
        t0 = time.perf_counter()
        run_suite(suite, tmp / f"suite-j{jobs}", jobs=jobs, log=False, overwrite=True)
        return time.perf_counter() - t0

    # each of the four timings the least of `rounds`, taken in turn (a change of load hits all four):
    # a single 8-run suite is a few seconds, and one pass varied 0.6-1.1 in its ratio on a quiet machine
    best = {"j1": float("inf"), "j2": float("inf"), "p1": float("inf"), "p2": float("inf")}
    for _ in range(rounds):
        for key, fn in (("j1", lambda: suite_jobs(1)), ("j2", lambda: suite_jobs(2)),
                        ("p1", lambda: processes(1)), ("p2", lambda: processes(2))):
            best[key] = min(best[key], fn())
    limit = 2 * best["p1"] / best["p2"]
    speedup = best["j1"] / best["j2"]
    return {"suite_speedup_2_jobs": speedup, "two_process_speedup_limit": limit,
            "suite_speedup_vs_limit": speedup / limit,
            "suite_jobs1_wall_s": best["j1"], "suite_jobs2_wall_s": best["j2"]}


def bench_memory(tmp: Path) -> dict:
    # VmHWM is the child's own peak; getrusage's ru_maxrss is not: Linux carries the peak of the
    # memory the child was forked with (this bench's process, hundreds of MB after the earlier
    # sections) across exec into the child's figure
    code = (f"import json, resource, wcnav; r = wcnav.run('paper-fig5', engine='physics', out={str(tmp / 'rss')!r}, "
            "plot=False); "
            "hwm = [int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM:')]; "
            "print(json.dumps([r['metrics']['sim_time_s'], "
            "hwm[0] if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss]))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    sim, rss_kb = json.loads(res.stdout.strip().splitlines()[-1])
    size = (tmp / "rss" / "run.mcap").stat().st_size / 1e6
    return {"peak_rss_mb": rss_kb / 1024, "mcap_mb": size, "mcap_mb_per_sim_minute": size / (sim / 60.0)}


def bench_world(repeat: int) -> dict:
    import mujoco

    import wcnav
    from wcnav.config import load_scenario
    from wcnav.world import physics

    sc = load_scenario("clutter", seed=0)
    flags = [True, False] if hasattr(physics, "COMPILED_SUBSTEPS") else [None]
    old = {k: getattr(physics, k) for k in ("COMPILED_SUBSTEPS", "COMPILED_CONE") if hasattr(physics, k)}

    def use(flag):
        if flag is not None:
            physics.COMPILED_SUBSTEPS = physics.COMPILED_CONE = flag and physics.mjc.AVAILABLE

    envs = {}
    for flag in flags:
        use(flag)
        envs[flag] = wcnav.load(sc, engine="physics", seed=0)
    best = {flag: float("inf") for flag in flags}
    steps = 25
    try:
        for k in range(10 * repeat):
            for flag in (flags if k % 2 else flags[::-1]):
                use(flag)
                env = envs[flag]
                env.reset()
                t0 = time.perf_counter()
                for i in range(steps):
                    env.step((2.0, 2.2) if i % 10 < 7 else (1.0, -1.0))
                best[flag] = min(best[flag], (time.perf_counter() - t0) / steps)
    finally:
        for k, v in old.items():
            setattr(physics, k, v)
    env = envs[flags[0]]
    m, d = env.physics.model.ptr, env.physics.data.ptr
    n_sub = int(round(sc.agent.control_period / sc.physics.timestep))
    bare = float("inf")
    for _ in range(10 * repeat):         # the same drive from the same start, MuJoCo alone
        env.reset()
        t0 = time.perf_counter()
        for i in range(steps):
            d.ctrl[:] = (2.0, 2.2) if i % 10 < 7 else (1.0, -1.0)
            for _ in range(n_sub):
                mujoco.mj_step(m, d)
        bare = min(bare, (time.perf_counter() - t0) / steps)
    out = {"world_step_over_mujoco": best[flags[0]] / bare, "world_step_ms": 1e3 * best[flags[0]],
           "world_bare_ms": 1e3 * bare}
    if len(flags) == 2:
        out["world_step_python_ms"] = 1e3 * best[False]
        out["world_compiled_over_python"] = best[True] / best[False]
    return out


def bench_physics_monitor(tmp: Path) -> dict:
    import mujoco

    import wcnav
    from wcnav.config import load_scenario

    sc = load_scenario("clutter", seed=0)
    walls, r = log_pair(sc, 0, tmp / "mon")
    n_steps = int(round(r["metrics"]["sim_time_s"] / sc.physics.timestep))
    env = wcnav.load(sc, engine="physics", seed=0)
    env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr
    d.ctrl[:] = [3.0, 3.2]

    def bare():
        for _ in range(n_steps):
            mujoco.mj_step(m, d)

    wall_bare = best_of(bare, 1)
    return {"physics_overhead_monitor": walls[True] / wall_bare,
            "physics_overhead_monitor_no_log": walls[False] / wall_bare,
            "physics_monitor_run_wall_s": walls[True], "physics_monitor_run_no_log_wall_s": walls[False],
            "physics_monitor_bare_mj_step_wall_s": wall_bare, "physics_monitor_steps": n_steps,
            "physics_monitor_rtf": r["metrics"]["sim_time_s"] / walls[False]}


def bench_setup() -> dict:
    import wcnav
    from wcnav.agent import navigator

    first: list[float] = []
    orig = navigator.Navigator.__call__

    def call(self, ts):
        if not first:
            first.append(time.perf_counter())
        return orig(self, ts)

    navigator.Navigator.__call__ = call
    out = {}
    try:
        for engine, key in (("kinematic", "setup_s"), ("physics", "setup_physics_s")):
            times = []
            for seed in range(6):
                first.clear()
                t0 = time.perf_counter()
                wcnav.run("clutter", seed=seed, engine=engine, log=False, plot=False, overrides={"time_limit": 0.2})
                if seed:                                             # seed 0 warms the process
                    times.append(first[0] - t0)
            out |= {key: float(np.median(times)), f"{key}_max": max(times)}
    finally:
        navigator.Navigator.__call__ = orig
    return out


def bench_dask(tmp: Path, rounds: int) -> dict:
    run_suite = _run_suite()
    suite = tmp / "sixteen.toml"
    suite.write_text('name = "sixteen"\nscenarios = ["paper-fig4"]\nseeds = [' +
                     ", ".join(str(s) for s in range(16)) + ']\nengine = "kinematic"\n')
    warm = tmp / "warm16.toml"
    warm.write_text('name = "warm"\nscenarios = ["paper-fig4"]\nseeds = [0, 1]\nengine = "kinematic"\n')
    run_suite(warm, tmp / "d-warm-local", jobs=2, log=False)

    def timed(backend):                                          # the cluster's start is part of the run
        t0 = time.perf_counter()
        run_suite(suite, tmp / f"d-{backend}", jobs=2, backend=backend, log=False, overwrite=True)
        return time.perf_counter() - t0

    local = dask = float("inf")
    for _ in range(rounds):                                      # in turn, the least of each
        local = min(local, timed("local"))
        dask = min(dask, timed("dask"))
    return {"dask_vs_local": local / dask, "dask_16_wall_s": dask, "local_16_jobs2_wall_s": local}


def bench_long(tmp: Path) -> dict:
    env = {**os.environ}
    wcnav_cli = [sys.executable, "-c", "import sys; from wcnav.cli import main; sys.exit(main())"]
    t0 = time.perf_counter()
    subprocess.run([*wcnav_cli, "suite", "clutter-physics", "--no-log", "--jobs", "2",
                    "--out", str(tmp / "clutter-physics")], check=False, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    clutter = time.perf_counter() - t0
    t0 = time.perf_counter()
    subprocess.run([*wcnav_cli, "odometry", "--out", str(tmp / "odometry")], check=False,
                   env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    odometry = time.perf_counter() - t0
    return {"clutter_physics_100_wall_s": clutter, "odometry_default_wall_s": odometry}


def flatten(d: dict, prefix: str = "") -> dict:
    """The numeric leaves of a (nested) bench output, keyed by their dotted path."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[key] = float(v)
    return out


def compare(new: dict, old: dict) -> dict:
    """Each figure present in both outputs: new, old and new / old."""
    a, b = flatten(new), flatten(old)
    return {k: {"new": a[k], "old": b[k], "ratio": (a[k] / b[k]) if b[k] else None}
            for k in a if k in b and not k.startswith("machine.")}


def compare_table(cmp: dict) -> str:
    w = max([8] + [len(k) for k in cmp])
    lines = [f"{'figure'.ljust(w)}  {'old':>12}  {'new':>12}  {'new/old':>8}"]
    for k, v in cmp.items():
        r = "—" if v["ratio"] is None else f"{v['ratio']:.3f}"
        lines.append(f"{k.ljust(w)}  {v['old']:12.4g}  {v['new']:12.4g}  {r:>8}")
    return "\n".join(lines)


def read_output(p: argparse.ArgumentParser, path: str) -> dict:
    """An earlier ``python -m bench`` output, or the parser's one-line error (exit 2) naming the file."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        p.error(f"{path}: not a bench output ({e})")
    if not isinstance(data, dict):
        p.error(f"{path}: not a bench output (a JSON {type(data).__name__}, not an object)")
    return data


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m bench")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--only", nargs="*", default=None,
                   help="pf physics world kinematic safety agent suite memory monitor setup dask long terrain people")
    p.add_argument("--long", action="store_true",
                   help="also the long figures: clutter_physics_100_wall_s, odometry_default_wall_s (~10 min)")
    p.add_argument("--profile", action="store_true", help="the per-part profile of a control step and a run's setup")
    p.add_argument("--compare", metavar="OLD.json", default=None, help="each figure's ratio to an earlier output")
    p.add_argument("--against", metavar="NEW.json", default=None,
                   help="with --compare: compare this output instead of measuring")
    args = p.parse_args(argv)
    rep = 3 if args.quick else 7
    if args.against and not args.compare:
        p.error("--against needs --compare")
    # read the earlier outputs before measuring: a bad file is one line now, not a lost run later
    old = read_output(p, args.compare) if args.compare else None
    if args.against:
        new = read_output(p, args.against)
    elif args.profile:
        from bench import profile
        prof = profile.profile()
        print(profile.table(prof), file=sys.stderr)
        new = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]}, "profile": prof}
    else:
        new = measure(args.only, args.long, rep)
    if old is not None:
        cmp = compare(new, old)
        print(compare_table(cmp), file=sys.stderr)
        new = {**new, "compare": {"against": args.compare, "figures": cmp}}
    print(json.dumps(new, indent=2))


TARGETS = {"pf_vs_mujoco_rays": (">=", 20), "physics_overhead": ("<=", 1.5), "physics_overhead_monitor": ("<=", 1.7),
           "kinematic_rtf": (">=", 300), "setup_s": ("<=", 0.05), "clutter_physics_100_wall_s": ("<=", 60),
           "odometry_default_wall_s": ("<=", 180), "dask_vs_local": (">=", 0.9),
           "suite_speedup_vs_limit": (">=", 0.95), "peak_rss_mb": ("<=", 400), "mcap_mb_per_sim_minute": ("<=", 10)}


def measure(only, long: bool, rep: int) -> dict:
    parts = only or ["pf", "kinematic", "safety", "agent", "setup", "physics", "world", "monitor", "terrain", "people",
                     "suite", "dask", "memory"]
    if long and "long" not in parts:
        parts = [*parts, "long"]
    out: dict = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]}}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        for name in parts:
            fn = {"pf": lambda: bench_pf(rep), "physics": lambda: bench_physics(tmp),
                  "kinematic": lambda: bench_kinematic(max(2, rep // 2)),
                  "suite": lambda: bench_suite(tmp, max(2, rep // 2)),
                  "safety": lambda: bench_safety(max(2, rep // 2)),
                  "memory": lambda: bench_memory(tmp), "monitor": lambda: bench_physics_monitor(tmp),
                  "setup": bench_setup, "world": lambda: bench_world(max(2, rep // 2)),
                  "dask": lambda: bench_dask(tmp, max(2, rep // 2)), "long": lambda: bench_long(tmp),
                  "terrain": lambda: bench_terrain(max(2, rep // 2)),
                  "agent": lambda: bench_agent_process(max(2, rep // 2)),
                  "people": lambda: bench_people(max(2, rep // 2))}[name]
            out.update(fn())
    out["targets_met"] = {k: (out[k] >= v if op == ">=" else out[k] <= v) for k, (op, v) in TARGETS.items() if k in out}
    return out


if __name__ == "__main__":
    main()
