"""Figures. Every function takes results already computed and draws them; none computes
anything of its own beyond projections for display. Headless (``Agg``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from planner.executor.engine import RunResult, Status  # noqa: E402

__all__ = ["plot_run", "draw_run", "draw_formation", "draw_trajectories", "save"]

_STATUS_COLOURS = {
    Status.ASSEMBLING: "tab:orange",
    Status.QUEUED: "tab:orange",
    Status.ASSIGNED: "goldenrod",
    Status.HOVERING: "tab:green",
    Status.HOLDING: "tab:red",
}


def save(fig, path) -> Path:
    """Save ``fig`` to ``path`` (parents created) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def draw_trajectories(ax, result: RunResult, trial: int = 0) -> None:
    """3D paths of one trial (needs ``record=True``), the threat track and ``T1``."""
    sc = result.scenario
    tr = result.trajectory
    if tr is None:
        raise ValueError("result has no trajectory: run the executor with record=True")
    for i in range(result.n):
        ax.plot(*tr[:, trial, i].T, lw=0.7, color="tab:blue", alpha=0.6)
    end = tr[-1, trial]
    colours = [_STATUS_COLOURS[Status(s)] for s in result.status[trial]]
    ax.scatter(*end.T, c=colours, s=10, depthshade=False)
    ax.scatter(*tr[0, trial].T, c="grey", s=5, alpha=0.5)
    t1 = sc.t1
    threat_end = sc.threat_position(sc.t_arrive)
    track = np.stack([t1 - 0.15 * (t1 - np.asarray(sc.p_start)) , threat_end])
    ax.plot(*track.T, "r--", lw=1, label="threat track")
    ax.scatter(*t1, marker="*", c="red", s=60, label="T1")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=7)


def draw_formation(ax, plane_points: np.ndarray, radius: float, *, deployed=None,
                   title: str | None = None, cells=None, b_down: bool = True) -> None:
    """Formation on the plane: coverage disks (green deployed, orange not), ``T1`` at the
    origin, optional Voronoi ``cells`` (shapely polygons). ``b_down``: ``u_y`` points down
    (as in the paper's geometry), so the b axis is flipped to show up as up."""
    pts = np.asarray(plane_points)
    deployed = np.ones(len(pts), bool) if deployed is None else np.asarray(deployed)
    if cells is not None:
        for cell in cells:
            if not cell.is_empty:
                geoms = getattr(cell, "geoms", [cell])
                for g in geoms:
                    ax.plot(*np.asarray(g.exterior.coords).T, color="grey", lw=0.6)
    for p, d in zip(pts, deployed):
        ax.add_patch(Circle(p, radius, fc=("tab:green" if d else "tab:orange"), alpha=0.3,
                            ec="k", lw=0.5))
    if len(pts):
        ax.scatter(*pts.T, s=6, c="k")
    ax.scatter([0], [0], marker="*", c="red", s=60, zorder=5)
    ax.set_aspect("equal")
    lim = max(radius * 3, float(np.abs(pts).max()) + 1.5 * radius) if len(pts) else radius * 3
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("a [m] (u_x)")
    if b_down:
        ax.invert_yaxis()
        ax.set_ylabel("b [m] (u_y, points down)")
    else:
        ax.set_ylabel("b [m] (u_y)")
    if title:
        ax.set_title(title, fontsize=9)


def draw_run(ax3, ax2, result: RunResult, *, trial: int = 0, name: str = "") -> None:
    """One trial: 3D trajectories on ``ax3``, final formation with coverage disks on ``ax2``."""
    sc = result.scenario
    draw_trajectories(ax3, result, trial)
    ax3.set_title(f"{name} N={result.n}: trajectories (trial {trial})", fontsize=9)
    pos = result.final_pos[trial]
    on_plane = np.abs(sc.plane_offset(pos)) < sc.plane_tolerance
    dep = on_plane & (result.status[trial] == Status.HOVERING)
    shown = on_plane | (result.status[trial] != Status.ASSEMBLING)
    draw_formation(ax2, sc.to_plane(pos)[shown], sc.safety_radius, deployed=dep[shown],
                   b_down=bool(sc.u_y[2] < 0),
                   title=f"{name}: final formation, {int(dep.sum())}/{result.n} deployed "
                         f"(green)")


def plot_run(result: RunResult, path, *, trial: int = 0, title: str = "") -> Path:
    """3D trajectories of one trial plus its final formation with coverage disks."""
    fig = plt.figure(figsize=(12, 5))
    fig.subplots_adjust(wspace=0.35)
    draw_run(fig.add_subplot(1, 2, 1, projection="3d"), fig.add_subplot(1, 2, 2), result,
             trial=trial, name=title)
    return save(fig, path)


# ----------------------------------------------------------------- Table 1 figures (paper §3.2)
__all__ += ["ALGORITHM_COLOURS", "plot_figure10", "plot_figure9"]

#: One colour per algorithm key, shared by every figure of the Table 1 report.
ALGORITHM_COLOURS = {
    "pure-apf": "tab:blue",
    "pure-pso": "tab:orange",
    "ipso": "tab:green",
    "hybrid": "tab:red",
    "hybrid-unfiltered": "tab:pink",
    "planned-compact": "tab:purple",
    "planned-hex": "tab:brown",
}


def plot_figure10(ours, paper, path, *, labels=None) -> Path:
    """The paper's Figure 10: four panels against swarm size ``N``.

    Parameters
    ----------
    ours : pandas.DataFrame — per-cell means with columns ``algorithm``, ``n``,
        ``defense_area_m2``, ``time_s`` (ours: wall time per trial [s]), ``violations``,
        ``collisions``
    paper : pandas.DataFrame — :func:`analysis.paper.table1` (``area_m2``, ``time_s``,
        ``violations``, ``collisions``); drawn dashed in the algorithm's colour
    path : output PNG
    labels : dict, optional — algorithm key -> display name
    """
    labels = labels or {}
    panels = [
        ("defense_area_m2", "area_m2", "(a) defense area [m²]", lambda v: v, False),
        ("time_s", "time_s", "(b) computation time per trial [s] (log)", lambda v: v, True),
        ("violations", "violations", "(c) log10(violations + 1)",
         lambda v: np.log10(np.asarray(v, float) + 1.0), False),
        ("collisions", "collisions", "(d) collisions", lambda v: v, False),
    ]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    for ax, (col, pcol, title, f, logy) in zip(axes.ravel(), panels):
        for alg in dict.fromkeys(ours["algorithm"]):
            colour = ALGORITHM_COLOURS.get(alg, "k")
            mine = ours[ours["algorithm"] == alg].sort_values("n")
            ax.plot(mine["n"], f(mine[col]), "-o", color=colour, ms=4,
                    label=f"{labels.get(alg, alg)} (ours)")
            theirs = paper[paper["algorithm"] == alg].sort_values("n")
            if len(theirs):
                ax.plot(theirs["n"], f(theirs[pcol]), "--s", color=colour, ms=3, alpha=0.8,
                        label=f"{labels.get(alg, alg)} (paper)")
        if logy:
            ax.set_yscale("log")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("N (UAVs)")
        ax.grid(alpha=0.3)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("Figure 10 reproduction: ours solid, paper (Table 1) dashed", fontsize=11)
    fig.subplots_adjust(bottom=0.17, hspace=0.35, wspace=0.25)
    return save(fig, path)


def plot_figure9(results, path, *, labels=None, trial: int = 0) -> Path:
    """The paper's Figure 9: per algorithm, the 3D trajectories of one recorded trial and its
    final formation on the intercept plane with coverage disks (green: deployed).

    Parameters
    ----------
    results : dict — algorithm key -> :class:`~planner.executor.RunResult` with a trajectory
    path : output PNG
    labels : dict, optional — algorithm key -> display name
    trial : int — trial of each result to draw
    """
    labels = labels or {}
    items = list(results.items())
    pairs_per_row = 2
    rows = max(1, -(-len(items) // pairs_per_row))
    fig = plt.figure(figsize=(20, 5.2 * rows))
    for i, (alg, result) in enumerate(items):
        ax3 = fig.add_subplot(rows, 2 * pairs_per_row, 2 * i + 1, projection="3d")
        ax2 = fig.add_subplot(rows, 2 * pairs_per_row, 2 * i + 2)
        draw_run(ax3, ax2, result, trial=trial, name=labels.get(alg, alg))
    fig.suptitle("Figure 9 reproduction: trajectories and final formations at t_arrive",
                 fontsize=11)
    fig.subplots_adjust(wspace=0.3, hspace=0.3)
    return save(fig, path)
