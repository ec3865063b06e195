"""``wcnav info | plot | replay | render LOG.mcap`` (DESIGN section 5).

Each takes the parsed ``args`` (``.log``, ``.out``, for replay ``.set``) and returns the exit
status. A file that is missing or not MCAP raises :class:`wcnav.config.ConfigError`
("<file>: <problem>"), which the CLI prints as one line and exits 2. A truncated log (a killed
run) is not an error: what was flushed is read and the command says how much.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from wcnav import logs as L
from wcnav.logs import reader

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


def _kb(n: int) -> str:
    return f"{n / 1e6:.2f} MB" if n >= 1e6 else f"{n / 1e3:.1f} kB"


def _recovered(log: reader.RunLog) -> str:
    if log.complete:
        return "complete"
    t = log.end_ns
    upto = f" up to t = {t / 1e9:.3f} s" if t is not None else ""
    return (f"INCOMPLETE — recovered {log.message_count} messages in {log.chunks} chunks{upto} "
            f"({log.good_bytes} of {log.size} bytes); {log.problem}")


# --------------------------------------------------------------------------- info
def info(args) -> int:
    log = reader.read(args.log)
    print(f"{log.path}: {_kb(log.size)}, {_recovered(log)}")
    run = log.metadata.get("run")
    if run:
        print(f"run: {run.get('scenario')} · {run.get('engine')} · seed {run.get('seed')} · "
              f"config {run.get('config_sha256', '')[:12]} · started {run.get('start_time')}")
    else:
        print("run: (no 'run' metadata: not a wcnav run log)")
    t0, t1 = log.start_ns, log.end_ns
    if t0 is not None:
        dur = (t1 - t0) / 1e9
        steps = log.topics.get(L.OBSERVATION)
        print(f"duration: {dur:.3f} s of simulated time ({t0 / 1e9:.3f} .. {t1 / 1e9:.3f} s)"
              + (f", {steps.count} control steps" if steps else ""))
    else:
        print("duration: no messages")
    print(f"topics: {len(log.topics)}, messages: {log.message_count}")
    w = max([len(t) for t in log.topics] + [5])
    for name in sorted(log.topics):
        ti = log.topics[name]
        if ti.count > 1 and ti.last_ns > ti.first_ns:
            rate = f"{(ti.count - 1) / ((ti.last_ns - ti.first_ns) / 1e9):8.2f} Hz"
        else:
            rate = "    once" if ti.count == 1 else "       -"
        extra = f"  [{ti.metadata['subsample']}]" if "subsample" in ti.metadata else ""
        print(f"  {name:{w}s}  {ti.schema:26s} {ti.count:7d} msgs {rate}{extra}")
    if log.metadata:
        print("metadata:")
        for name, kv in log.metadata.items():
            print(f"  {name}:")
            for k, v in kv.items():
                print(f"    {k} = {v}")
    print("attachments:" if log.attachments else "attachments: none")
    for name, a in log.attachments.items():
        print(f"  {name:20s} {a.media_type:26s} {_kb(len(a.data))}")
    return EXIT_OK


# --------------------------------------------------------------------------- plot
def _mode_spans(ax, t, modes):
    colors = {"avoid": "tab:orange", "stopped": "0.6"}
    start = 0
    for i in range(1, len(modes) + 1):
        if i == len(modes) or modes[i] != modes[start]:
            c = colors.get(modes[start])
            if c is not None:
                t_end = t[i] if i < len(t) else t[-1]
                ax.axvspan(t[start], t_end, color=c, alpha=0.15, lw=0)
            start = i


def plot(args) -> int:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from wcnav.evaluation import plots
    log = reader.read(args.log, topics=[L.AGENT_STATE, L.GROUND_TRUTH, L.OBSERVATION])
    run = log.run
    sc = log.scenario()
    tr = log.trace()
    if not tr.t:
        from wcnav.config import ConfigError
        raise ConfigError(f"{log.path}: no control steps recovered: nothing to plot")
    out = Path(args.out) if args.out else log.path.parent
    out.mkdir(parents=True, exist_ok=True)
    title = f"{sc.name} · {run.get('engine')} · seed {run.get('seed')}" + ("" if log.complete else " · INCOMPLETE LOG")
    plots.trajectory(tr, sc, out / "trajectory.png", title=title)
    a = tr.arrays()
    t = a["t"]

    fig, ax = plt.subplots(figsize=(9, 4.5))
    e_od = np.hypot(*(a["odom"][:, :2] - a["truth"][:, :2]).T)
    e_pf = np.hypot(*(a["estimate"][:, :2] - a["truth"][:, :2]).T)
    _mode_spans(ax, t, list(a["mode"]))
    ax.plot(t, e_od, "r-", lw=1.2, label=f"odometry (RMSE {math.sqrt(np.mean(e_od ** 2)):.3f} m)")
    ax.plot(t, e_pf, "g-", lw=1.2, label=f"particle filter (RMSE {math.sqrt(np.mean(e_pf ** 2)):.3f} m)")
    handles, _ = ax.get_legend_handles_labels()
    handles += [Patch(color="tab:orange", alpha=0.3, label="avoidance mode"),
                Patch(color="0.6", alpha=0.3, label="stopped")]
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title(title + " · position error against ground truth", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=110)
    plt.close(fig)

    names = [s.name for s in sc.sensors.layout]
    rng = np.asarray([r for r in a["ranges"]], float)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    _mode_spans(ax, t, list(a["mode"]))
    for j, n in enumerate(names[: rng.shape[1] if rng.ndim == 2 else 0]):
        ax.plot(t, rng[:, j], lw=1.0, label=n)
    ax.axhline(sc.sensors.max_range, color="k", ls="--", lw=0.8, label="max range (no echo)")
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("range (m)")
    ax.set_title(title + " · ultrasonic ranges", fontsize=10)
    ax.set_ylim(0.0, sc.sensors.max_range * 1.2)
    ax.legend(fontsize=8, ncol=min(6, len(names) + 1), loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "ranges.png", dpi=110)
    plt.close(fig)
    if not log.complete:
        print(f"note: {log.path}: {_recovered(log)}", file=sys.stderr)
    print(f"wrote {out}/trajectory.png, {out}/errors.png, {out}/ranges.png")
    return EXIT_OK


# --------------------------------------------------------------------------- replay
def replay(args) -> int:
    from wcnav import config
    from wcnav.logs import replay as rpl
    overrides = config.parse_set_args(getattr(args, "set", None) or [])
    rp = rpl.run(args.log, overrides)
    meta = rp.log.run
    what = f"{rp.scenario.name} ({meta.get('engine')}, seed {rp.seed})"
    from wcnav import environment
    logged_env = environment.from_json(meta.get("environment"))
    other = environment.differences(logged_env) if logged_env else []
    if other:
        rp.notes.append(f"the log comes from another environment ({', '.join(other)} differ): "
                        f"expect {environment.expected_agreement()}")
    elif logged_env is None:
        rp.notes.append("the log does not record its environment (an older wcnav): expecting bit for bit")
    for n in rp.notes:
        print(f"note: {n}")
    if not rp.steps:
        print(f"{rp.log.path}: no control steps to replay")
        return EXIT_FAIL
    if not overrides:
        if rp.identical:
            print(f"replayed {rp.steps} steps of {what}: estimates and commands identical to the log")
            return EXIT_OK
        if other:
            ok, how = environment.within_bounds(rp.logged_estimate, rp.estimate, rp.logged_mode, rp.mode,
                                                len(rp.log.series(L.AGENT_STATE)))
            print(f"replay of {what} {'agrees with' if ok else 'DIFFERS from'} the log within the "
                  f"cross-machine bounds: {how}")
            return EXIT_OK if ok else EXIT_FAIL
        m = rp.mismatch
        print(f"replay of {what} DIFFERS from the log at step {m['step']} (t = {m['t']:.3f} s):")
        for k in ("action", "estimate", "mode"):
            if k in m:
                print(f"  {k}: logged {m[k][0]}, replayed {m[k][1]}")
        return EXIT_FAIL
    out = Path(args.out) if getattr(args, "out", None) else rp.log.path.parent / "whatif"
    res = rpl.what_if(rp, out)
    lg, rp_m = res["metrics"]["logged"], res["metrics"]["replayed"]
    ov = ", ".join(f"{k}={v}" for k, v in overrides.items())
    print(f"what-if replay of {what}, {rp.steps} steps, with {ov} (open loop: logged observations)")
    print(f"  {'':18s} {'logged':>10s} {'replayed':>10s}")
    for k in ("pf_rmse_m", "pf_final_error_m", "odom_rmse_m", "odom_final_error_m"):
        print(f"  {k:18s} {lg[k]:10.4f} {rp_m[k]:10.4f}")
    cm = rp.command_mismatch
    print("  commands: identical to the log" if cm is None else
          f"  commands: first differ at t = {cm['t']:.3f} s (the world would have reacted from there on)")
    print(f"  wrote {out}/result.json, {out}/whatif.png")
    return EXIT_OK


# --------------------------------------------------------------------------- render
def _load_model(log: reader.RunLog):
    """The compiled model: the MJB attachment when this MuJoCo wrote it, else the MJCF."""
    import tempfile
    from importlib import metadata

    import mujoco
    mjb = log.attachments.get(L.MJB_ATTACHMENT)
    if mjb is not None and log.run.get("mujoco_version") == metadata.version("mujoco"):
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "model.mjb"
            p.write_bytes(bytes(mjb.data))
            return mujoco.MjModel.from_binary_path(str(p))
    xml = log.text_attachment(L.MJCF_ATTACHMENT)
    if xml is None:
        from wcnav.config import ConfigError
        raise ConfigError(f"{log.path}: no compiled model attached ({L.MJCF_ATTACHMENT}): cannot render")
    return mujoco.MjModel.from_xml_string(xml)


# decor drawn into the scene over the model (not part of it): the target and the DVZ zone
_ZONE_RGBA = np.array([0.95, 0.32, 0.0, 1.0], np.float32)      # undeformed ellipse
_DEFORMED_RGBA = np.array([0.9, 0.1, 0.1, 1.0], np.float32)    # deformed boundary d = min(rho, d_h)
_TARGET_RGBA = np.array([0.1, 0.85, 0.2, 0.75], np.float32)
_ELLIPSE_PHI = np.linspace(0.0, 2.0 * math.pi, 49)[:-1]
_ZONE_Z, _DEFORMED_Z = 0.03, 0.045                              # just above the floor (and patches)
_ZONE_WIDTH, _DEFORMED_WIDTH = 3.0, 4.0                         # line widths (pixels)
_TOP_HEIGHT = 8.0                                               # top camera above the chair (m)


class _Decor:
    """Extra ``MjvGeom`` s appended to a rendered scene after ``update_scene``.

    ``pose_zone`` computes, once per frame, the world-frame segments of the undeformed DVZ
    ellipse (centre ``-a_x`` ahead of the chair along its heading, semi-axes ``c_x``, ``c_y``)
    and of the deformed boundary (``/dvz/zone``, chair frame); ``add`` appends them and the
    target marker (a disc of the target tolerance, a pole and a ball) to a scene, once per view.
    Segments are ``mjGEOM_LINE`` (width in pixels): a tessellated capsule costs ~0.4 ms a frame
    each with software GL, a line next to nothing."""

    def __init__(self, target=None):
        import mujoco
        self._mj = mujoco
        self._eye = np.eye(3).ravel()
        self._static = []                          # (type, MJCF-style size, pos, rgba)
        if target is not None:
            x, y, tol = float(target.x), float(target.y), float(target.tolerance)
            self._static = [
                (mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([tol, 0.006, 0.0]), np.array([x, y, 0.012]), _TARGET_RGBA),
                (mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([0.025, 0.6, 0.0]), np.array([x, y, 0.6]), _TARGET_RGBA),
                (mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.09, 0.0, 0.0]), np.array([x, y, 1.25]), _TARGET_RGBA),
            ]
        self._a = np.zeros((0, 3))                 # segment starts, ends (world); (width px, colour)
        self._b = np.zeros((0, 3))
        self._style = []

    @staticmethod
    def _world(pts: np.ndarray, x: float, y: float, yaw: float, z: float) -> np.ndarray:
        c, s = math.cos(yaw), math.sin(yaw)
        w = np.empty((len(pts), 3))
        w[:, 0] = x + c * pts[:, 0] - s * pts[:, 1]
        w[:, 1] = y + s * pts[:, 0] + c * pts[:, 1]
        w[:, 2] = z
        return w

    def pose_zone(self, pose, zone=None, deformed=None) -> None:
        """The chair's true ``pose`` (x, y, yaw); ``zone`` [c_x, c_y, a_x] or None; ``deformed``
        an (n, 2) chair-frame polyline or None."""
        x, y, yaw = pose
        starts, ends, style = [], [], []
        if zone is not None:
            cx, cy, ax = (float(v) for v in zone)
            ell = np.column_stack([-ax + cx * np.cos(_ELLIPSE_PHI), cy * np.sin(_ELLIPSE_PHI)])
            w = self._world(ell, x, y, yaw, _ZONE_Z)
            starts.append(w)
            ends.append(np.roll(w, -1, axis=0))                     # a closed loop
            style += [(_ZONE_WIDTH, _ZONE_RGBA)] * len(w)
        if deformed is not None and len(deformed) > 1:
            w = self._world(np.asarray(deformed, float), x, y, yaw, _DEFORMED_Z)
            starts.append(w[:-1])
            ends.append(w[1:])                                       # an open strip
            style += [(_DEFORMED_WIDTH, _DEFORMED_RGBA)] * (len(w) - 1)
        self._a = np.ascontiguousarray(np.vstack(starts)) if starts else np.zeros((0, 3))
        self._b = np.ascontiguousarray(np.vstack(ends)) if ends else np.zeros((0, 3))
        self._style = style

    def add(self, scene) -> None:
        mj = self._mj
        geoms, n, cap = scene.geoms, scene.ngeom, scene.maxgeom
        for typ, size, pos, rgba in self._static:
            if n >= cap:
                break
            mj.mjv_initGeom(geoms[n], typ, size, pos, self._eye, rgba)
            n += 1
        line, zero3 = mj.mjtGeom.mjGEOM_LINE, np.zeros(3)
        for a, b, (width, rgba) in zip(self._a, self._b, self._style):
            if n >= cap:
                break
            g = geoms[n]
            mj.mjv_initGeom(g, line, zero3, zero3, self._eye, rgba)
            mj.mjv_connector(g, line, width, a, b)
            g.specular, g.emission = 0.0, 0.3                        # flat colour, readable in shade
            n += 1
        scene.ngeom = n


def _deformed_points(msg):
    """The deformed boundary (chair frame) of one /dvz/zone SceneUpdate, or None."""
    for ent in getattr(msg, "entities", ()):
        for line in ent.lines:
            if line.type == 0 and len(line.points) > 1:             # LINE_STRIP (the ellipse is a LOOP)
                return np.array([(p.x, p.y) for p in line.points], float)
    return None


def render(args, width: int = 640, height: int = 480) -> int:
    """Re-pose the logged MuJoCo model from /physics/state and render it offscreen to MP4.

    Each frame is two views side by side, ``width`` x ``height`` each: left a follow camera
    behind the chair, right a top-down camera tracking it from ``_TOP_HEIGHT`` m (world x to
    the right, y up). Both show the target (a green disc of the target tolerance, with a pole)
    and the DVZ: the undeformed ellipse of /agent/state's ``zone`` (orange) and the deformed
    boundary of /dvz/zone (red), at floor height."""
    import os

    from wcnav.config import ConfigError
    os.environ.setdefault("MUJOCO_GL", "egl")           # headless; must precede importing mujoco
    log = reader.read(args.log, topics=[L.PHYSICS_STATE, L.AGENT_STATE, L.ZONE])
    run = log.run
    states = log.series(L.PHYSICS_STATE)
    if run.get("engine") != "physics" or not states:
        raise ConfigError(f"{log.path}: not a physics log (engine {run.get('engine')}, no {L.PHYSICS_STATE}): "
                          "nothing to render")
    out = Path(args.out)
    import mujoco
    model = _load_model(log)
    data = mujoco.MjData(model)
    width = min(width, model.vis.global_.offwidth) // 2 * 2
    height = min(height, model.vis.global_.offheight) // 2 * 2
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    base = int(model.jnt_bodyid[free[0]]) if free else 0
    cam, top = mujoco.MjvCamera(), mujoco.MjvCamera()
    if free:                               # follow the chair, in both views
        for c in (cam, top):
            c.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            c.trackbodyid = base
        top.distance = _TOP_HEIGHT
    else:                                  # no chair to track: the top view over the whole model
        mujoco.mjv_defaultFreeCamera(model, cam)
        mujoco.mjv_defaultFreeCamera(model, top)
        top.distance = 1.5 * model.stat.extent
    top.elevation, top.azimuth = -90.0, 90.0
    cam.distance, cam.elevation, cam.azimuth = 5.0, -35.0, -135.0
    if free:                               # look along the chair's initial heading, from behind
        w_, x_, y_, z_ = states[0][1]["qpos"][model.jnt_qposadr[free[0]] + 3:][:4]
        cam.azimuth = math.degrees(math.atan2(2 * (w_ * z_ + x_ * y_), 1 - 2 * (y_ * y_ + z_ * z_)))
    try:
        target = log.scenario().target
    except ConfigError:
        target = None
    decor = _Decor(target)
    zones = {t: st.get("zone") for t, st in log.series(L.AGENT_STATE)}
    deformed = dict(log.series(L.ZONE))
    fps = max(1, round(1.0 / float(run.get("control_period", 0.1))))
    try:
        import imageio_ffmpeg
    except ImportError:
        imageio_ffmpeg = None
    renderer = mujoco.Renderer(model, height, width)
    shadow, reflection = mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION
    frame = np.empty((height, 2 * width, 3), np.uint8)
    view = np.empty((height, width, 3), np.uint8)
    frames_dir = out.with_name(out.stem + "_frames")
    writer = None
    n = 0
    try:
        if imageio_ffmpeg is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            writer = imageio_ffmpeg.write_frames(str(out), (2 * width, height), fps=fps, codec="libx264",
                                                 pix_fmt_out="yuv420p", quality=7, macro_block_size=2)
            writer.send(None)
        else:
            frames_dir.mkdir(parents=True, exist_ok=True)
        for t_ns, st in states:
            data.qpos[:] = st["qpos"]
            data.qvel[:] = st["qvel"]
            data.time = st["time"]
            mujoco.mj_forward(model, data)
            R = data.xmat[base]
            decor.pose_zone((data.xpos[base][0], data.xpos[base][1], math.atan2(R[3], R[0])),
                            zones.get(t_ns), _deformed_points(deformed.get(t_ns)))
            for k, c in enumerate((cam, top)):
                renderer.update_scene(data, c)
                decor.add(renderer.scene)
                # shadows cost ~5x with software GL and add little seen from straight above
                renderer.scene.flags[shadow] = renderer.scene.flags[reflection] = (k == 0)
                if k == 1:                 # headlight and sun both straight down: no glare
                    for li in range(renderer.scene.nlight):
                        light = renderer.scene.lights[li]
                        light.specular = 0.0
                        if light.headlight:
                            light.diffuse = 0.4 * light.diffuse
                renderer.render(out=view)
                frame[:, k * width:(k + 1) * width] = view
            if writer is not None:
                writer.send(frame)
            else:
                import matplotlib.pyplot as plt
                plt.imsave(frames_dir / f"{n:05d}.png", frame)
            n += 1
    finally:
        if writer is not None:
            writer.close()
        renderer.close()
    note = "" if log.complete else f" (from an incomplete log: {log.problem})"
    if writer is None:
        raise ConfigError(f"{out}: no MP4 encoder available (pip install imageio-ffmpeg); "
                          f"wrote {n} frames as PNG to {frames_dir}{note}")
    print(f"wrote {out}: {n} frames at {fps} fps, {2 * width}x{height} (follow | top view){note}")
    return EXIT_OK
