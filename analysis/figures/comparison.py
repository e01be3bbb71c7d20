"""Figures of :mod:`analysis.compare`; each takes the DataFrames the comparison returns."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis.figures.runs import draw_formation, save  # noqa: E402
from planner.model.geometry import HEX_DENSITY  # noqa: E402

__all__ = ["plot_coverage", "plot_capture", "plot_makespan", "plot_gallery"]

_METHOD_STYLE = {"grid": ("tab:purple", "s"), "hex": ("tab:blue", "o"),
                 "compact": ("tab:green", "^"), "capture": ("tab:orange", "D")}


def _plan_style(plan: str):
    """Colour, marker and line style of an execution plan (``online hybrid`` dotted)."""
    c, mk = _METHOD_STYLE.get(plan.removeprefix("planned "), ("tab:red", "x"))
    return c, mk, ("-" if plan.startswith("planned") else ":")


def _dodge(execution_df) -> dict:
    """A small x offset per plan so that plans with equal values stay visible side by side
    (the points are at whole N; the offset is at most 1.5 % of the N range)."""
    plans = sorted(execution_df["plan"].unique())
    ns = execution_df["n"]
    step = 0.015 * max(float(ns.max() - ns.min()), 1.0)
    mid = (len(plans) - 1) / 2
    return {plan: (k - mid) * step / max(mid, 1.0) for k, plan in enumerate(plans)}


def _legend_below(fig, axes, ncol: int = 4) -> None:
    """One legend for the whole figure, below the panels (it never covers data)."""
    seen = {}
    for ax in np.atleast_1d(axes):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=ncol, fontsize=8,
               frameon=False)


def plot_coverage(layouts_df, execution_df, path, *, t_arrive: float | None = None):
    """What separates the plans as N grows: (a) time to the full barrier, (b) coverage at the
    threat's arrival, (c) capture probability of the layouts at their ``sigma``.

    Every layout reaches the same 90.69 % of the Voronoi reference once deployed (disjoint
    disks of radius ``R_s``), so that number is drawn once, as the ceiling of panel (b).

    Parameters
    ----------
    layouts_df : :func:`analysis.compare.layout_table` (``capture_prob``, ``capture_bound``)
    execution_df : :func:`analysis.compare.execution_table` (``time_to_full_barrier_s``,
        ``full_barrier_trials``, ``trials``, ``coverage_at_arrival_pct``)
    t_arrive : float, optional — the threat's arrival [s], drawn on panel (a)
    """
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 4.4))
    dx = _dodge(execution_df)
    for plan, g in execution_df.groupby("plan"):
        col, mk, ls = _plan_style(plan)
        g = g.sort_values("n")
        x = g["n"] + dx[plan]
        full = g["full_barrier_trials"] == g["trials"]
        a.plot(x, g["time_to_full_barrier_s"], marker=mk, color=col, ls=ls, label=plan)
        part = g["time_to_full_barrier_s"].notna() & ~full
        if part.any():  # mean over the trials that completed only: mark it
            a.scatter(x[part], g["time_to_full_barrier_s"][part], s=90, facecolors="none",
                      edgecolors=col, lw=1.2)
        b.plot(x, g["coverage_at_arrival_pct"], marker=mk, color=col, ls=ls, label=plan)
    if t_arrive is not None:
        a.axhline(t_arrive, color="k", ls="--", lw=1, label="threat arrives")
    a.set_title("(a) time to full barrier (ringed: not every trial)", fontsize=9)
    a.set_ylabel("time [s] (mean over trials)")
    b.axhline(100 * HEX_DENSITY, color="k", ls="--", lw=1,
              label=f"ceiling of disjoint disks ({100 * HEX_DENSITY:.2f} %)")
    b.set_title("(b) coverage at the threat's arrival", fontsize=9)
    b.set_ylabel("coverage [% of Voronoi reference]")
    b.set_ylim(0, 100)
    lay = layouts_df.dropna(subset=["capture_prob"])
    for m, g in lay.groupby("method"):
        col, mk = _METHOD_STYLE.get(m, ("grey", "."))
        g = g.sort_values("n")
        c.plot(g["n"], g["capture_prob"], marker=mk, color=col, ls="-", label=f"planned {m}")
    if len(lay):
        g = lay.drop_duplicates("n").sort_values("n")
        c.plot(g["n"], g["capture_bound"], "k-.", lw=1, label="capture bound")
        sigma = float(lay["sigma_m"].iloc[0])
        c.set_title(f"(c) capture probability of the layout, $\\sigma$ = {sigma:g} m",
                    fontsize=9)
    c.set_ylabel("P(crossing point covered)")
    c.set_ylim(0, 1.02)
    for ax in (a, b, c):
        ax.set_xlabel("N (UAVs)")
        ax.grid(alpha=0.3)
        _integer_ticks(ax, execution_df["n"])
    _legend_below(fig, (a, b, c), ncol=5)
    fig.subplots_adjust(bottom=0.25, wspace=0.28)
    return save(fig, path)


def _integer_ticks(ax, ns) -> None:
    """Ticks at the swarm sizes that ran (at most ten of them), never fractional N."""
    ns = sorted({int(v) for v in ns})
    if len(ns) > 10:
        ns = ns[:: -(-len(ns) // 10)]
    ax.set_xticks(ns)


def plot_capture(capture_df, path):
    """Capture probability vs sigma per N: hex, compact, capture layouts and the bound."""
    sizes = sorted(capture_df["n"].unique())
    fig, axes = plt.subplots(1, len(sizes), figsize=(4.2 * len(sizes), 4), squeeze=False,
                             sharey=True)
    for ax, n in zip(axes[0], sizes):
        g = capture_df[capture_df["n"] == n].sort_values("sigma_m")
        ax.plot(g["sigma_m"], g["capture_bound"], "k--",
                label=r"bound $1 - \exp(-N R_s^2 / 2\sigma^2)$")
        for m in ("hex", "compact", "capture"):
            c, mk = _METHOD_STYLE[m]
            ax.plot(g["sigma_m"], g[f"{m}_capture"], marker=mk, color=c, label=m)
        ax.set_title(f"N = {n}", fontsize=9)
        ax.set_xlabel(r"$\sigma$ [m] (spread of the threat's crossing point)")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("P(threat crossing point covered)")
    _legend_below(fig, axes[0], ncol=4)
    fig.subplots_adjust(bottom=0.26)
    return save(fig, path)


def plot_makespan(execution_df, path):
    """Last-hover time against the rest-to-rest makespan lower bound, per N and plan.

    (a) absolute times: one bound line per layout (they nearly coincide: every layout's slots
    are about as far from the start box); (b) the ratio achieved / bound of the planned
    flights, drawn as the plan's line in (a) (one legend entry per plan). The online hybrid
    has no bound of its own; its points are labelled with the number of UAVs that deployed,
    because its last hover is earlier only where fewer deployed.
    """
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.4))
    dashes = {"hex": (0, (5, 2)), "compact": (0, (1, 1.5)), "capture": (0, (3, 1, 1, 1))}
    dx = _dodge(execution_df)
    for plan, g in execution_df.groupby("plan"):
        col, mk, ls = _plan_style(plan)
        g = g.sort_values("n")
        x = g["n"] + dx[plan]
        # one legend entry per plan: its last hover in (a) and, drawn alike, its ratio in
        # (b) (unlabelled there, so the plan is not listed twice)
        a.plot(x, g["last_hover_s"], marker=mk, color=col, ls=ls, label=plan)
        m = plan.removeprefix("planned ")
        if plan.startswith("planned"):
            a.plot(x, g["makespan_bound_s"], color=col, ls=dashes.get(m, "--"), lw=1.3,
                   label=f"{plan}: lower bound")
            b.plot(x, g["time_over_bound"], marker=mk, color=col, ls=ls)
        else:
            for n, t, d in zip(g["n"], g["last_hover_s"], g["deployed"]):
                if np.isfinite(t):
                    a.annotate(f"{d:.1f}/{int(n)}", (n, t), textcoords="offset points",
                               xytext=(0, 6), ha="center", fontsize=6.5, color=col)
    a.margins(y=0.12)  # room for the labels above the top points
    a.set_title("(a) last hover; online hybrid labelled with UAVs deployed / N", fontsize=9)
    a.set_ylabel("time [s] (mean over trials)")
    b.axhline(1.0, color="k", lw=1, ls="--", label="= bound")
    b.set_title("(b) planned flight: last hover / lower bound", fontsize=9)
    b.set_ylabel("ratio")
    for ax in (a, b):
        ax.set_xlabel("N (UAVs)")
        ax.grid(alpha=0.3)
        _integer_ticks(ax, execution_df["n"])
    _legend_below(fig, (a, b), ncol=4)
    fig.subplots_adjust(bottom=0.27, wspace=0.25)
    return save(fig, path)


def plot_gallery(scenario, layouts: dict, sizes, path, *, max_sizes: int = 4):
    """Layouts with their Voronoi cells (clipped to the hull buffered by ``R_s``) for a few N."""
    from analysis.voronoi import bounded_cells, hull_region

    pick = list(sizes)
    if len(pick) > max_sizes:
        idx = np.linspace(0, len(pick) - 1, max_sizes).round().astype(int)
        pick = [pick[i] for i in idx]
    methods = ["grid", "hex", "compact", "capture"]
    fig, axes = plt.subplots(len(pick), len(methods), figsize=(3.4 * len(methods),
                                                              3.4 * len(pick)), squeeze=False)
    r = scenario.safety_radius
    drawn = [layouts[(n, m)].slots_plane for n in pick for m in methods if (n, m) in layouts]
    lim = max([float(np.abs(p).max()) + 1.5 * r for p in drawn if len(p)] + [3 * r])
    b_down = bool(scenario.u_y[2] < 0)
    for row, n in zip(axes, pick):
        for ax, m in zip(row, methods):
            lay = layouts.get((n, m))
            if lay is None:
                ax.text(0.5, 0.5, f"{m}: grid cannot hold N={n}", ha="center", fontsize=8,
                        transform=ax.transAxes)
                ax.set_axis_off()
                continue
            cells = bounded_cells(lay.slots_plane, hull_region(lay.slots_plane, r))
            draw_formation(ax, lay.slots_plane, r, cells=cells, title=f"{m}, N={n}",
                           b_down=b_down)
            ax.set_xlim(-lim, lim)  # the same scale in every panel
            ax.set_ylim(*((lim, -lim) if b_down else (-lim, lim)))
    fig.suptitle("Layouts with their Voronoi cells, all panels at one scale", fontsize=11)
    fig.subplots_adjust(hspace=0.35, wspace=0.35, top=0.95)
    return save(fig, path)
