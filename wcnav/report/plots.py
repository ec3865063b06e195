"""Figures: the trajectory like the paper's Figure 5 (truth, odometry red, filter green)."""
from __future__ import annotations

import numpy as np

from wcnav import geometry
from wcnav.metrics import people as people_metrics


def _pyplot():
    """pyplot on the Agg backend, imported at first use: a run that does not plot does without
    matplotlib (25 MB of its memory, docs/performance.md)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def tight_layout(fig) -> None:
    """``fig.tight_layout()``'s subplot parameters, leaving no layout engine on ``fig``: after
    ``Figure.tight_layout`` a placeholder engine stays, and each ``savefig`` then lays the figure out
    by one more draw, without rendering, before the one it renders (its text, ticks and the best
    place of its legend again). The saved pixels are the same (``tests/test_plots.py``)."""
    from matplotlib.layout_engine import TightLayoutEngine
    TightLayoutEngine().execute(fig)


def draw_map(ax, scenario):
    from matplotlib.patches import Circle, Polygon
    for ob in scenario.obstacles:
        style = dict(facecolor="0.55" if ob.known else "none", edgecolor="0.25",
                     hatch=None if ob.known else "///", lw=0.8)
        if ob.kind == "cylinder":
            ax.add_patch(Circle(ob.center, ob.radius, **style))
        else:
            m = geometry.Map.from_obstacles([ob])
            ax.add_patch(Polygon(m.rect_polygons[0], closed=True, **style))
    for p in scenario.floor.patches:
        ax.add_patch(Polygon(geometry.rect_vertices(p.center[0], p.center[1], p.size[0] / 2, p.size[1] / 2, 0.0),
                             closed=True, facecolor="tab:cyan", alpha=0.15, edgecolor="none"))


def draw_zone(ax, pose, zone, **kw):
    """The agent's zone polygon (chair frame; the paper's: the deformed DVZ, eq. 9) at ``pose``."""
    w = geometry.transform(zone, pose)
    ax.plot(w[:, 0], w[:, 1], **kw)


def draw_people(ax, a, scenario, fp) -> None:
    """The people's paths (thin), where they ended (hollow), and everyone at the chair's closest
    approach to a person (filled, with the chair's footprint then)."""
    from matplotlib.patches import Circle, Polygon
    people = np.asarray(a.get("people", ()), float)
    if people.ndim != 3 or not len(people):
        return
    radius = np.array([p.radius for p in scenario.people])
    d = people_metrics.distances(a["truth"], people, radius, scenario.chair.footprint).min(axis=1)
    k = int(np.argmin(d))
    for j, cfg in enumerate(scenario.people):
        col = "tab:pink" if cfg.behaviour == "scripted" else "tab:purple"
        ax.plot(people[:, j, 0], people[:, j, 1], "-", color=col, lw=0.8, alpha=0.7,
                label=f"people ({cfg.behaviour})" if j == next(i for i, c in enumerate(scenario.people)
                                                         if c.behaviour == cfg.behaviour) else None)
        ax.add_patch(Circle((float(people[-1, j, 0]), float(people[-1, j, 1])), cfg.radius, fill=False,
                            edgecolor=col, lw=0.8))
        ax.add_patch(Circle((float(people[k, j, 0]), float(people[k, j, 1])), cfg.radius, color=col, alpha=0.45))
    ax.add_patch(Polygon(geometry.transform(fp, a["truth"][k]), closed=True, fill=True, color="0.5", alpha=0.35,
                         label=f"closest approach ({d[k]:.2f} m, t = {a['t'][k]:.1f} s)"))


def trajectory(trace, scenario, path, title: str = "", extra=None):
    from matplotlib.patches import Circle, Polygon
    plt = _pyplot()
    a = trace.arrays()
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_map(ax, scenario)
    for _, pose, zone in trace.zones[:: max(1, len(trace.zones) // 6)]:
        draw_zone(ax, pose, zone, color="tab:orange", lw=0.8, alpha=0.8)
    truth, odom, est = a["truth"], a["odom"], a["estimate"]
    ax.plot(truth[:, 0], truth[:, 1], "k-", lw=1.6, label="ground truth")
    if not np.isnan(odom).all():
        ax.plot(odom[:, 0], odom[:, 1], "r-", lw=1.2, label="odometry")
    if not np.isnan(est).all():
        ax.plot(est[:, 0], est[:, 1], "g-", lw=1.2, label="estimate")
    for name, tr, style in (extra or []):
        ax.plot(tr[:, 0], tr[:, 1], style, lw=1.0, label=name)
    fp = geometry.footprint_polygon(scenario.chair.footprint)
    ax.add_patch(Polygon(geometry.transform(fp, truth[-1]), closed=True, fill=False, edgecolor="k", lw=0.8))
    draw_people(ax, a, scenario, fp)
    s = scenario.start
    ax.plot(s.x, s.y, "bs", ms=7, label="start")
    ax.add_patch(Circle((scenario.target.x, scenario.target.y), scenario.target.tolerance,
                        color="tab:blue", alpha=0.25))
    ax.plot(scenario.target.x, scenario.target.y, "b*", ms=12, label="target")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    if (x1 - x0) > 2.5 * (y1 - y0):              # a long corridor: a wide figure, the legend below
        fig.set_size_inches(10, max(3.5, 10 * (y1 - y0) / (x1 - x0) + 2.2))
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.32), ncol=4, fontsize=8)
    else:
        ax.legend(loc="best", fontsize=8)
    tight_layout(fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)
