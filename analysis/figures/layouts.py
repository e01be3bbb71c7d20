"""Figure of barrier layouts side by side (``python -m planner.solve --plot``)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis.figures.runs import draw_formation, save  # noqa: E402
from planner.model.geometry import enclosing_radius  # noqa: E402
from planner.layouts.base import altitude_halfplane  # noqa: E402

__all__ = ["plot_layouts"]


#: The threat crossing the plane at T1, into the page (mathtext circled times, as in the legend)
_THREAT_MARKER = r"$\otimes$"


def _layout_legend(fig) -> None:
    """One legend below the panels, with the markers exactly as drawn."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig.legend(handles=[Patch(fc="tab:green", alpha=0.3, ec="k", lw=0.5, label="slot disk"),
                       Line2D([], [], ls="", marker=_THREAT_MARKER, color="red", ms=9,
                              label="threat at T1 (track into the page)"),
                       Line2D([], [], ls="--", color="k", lw=1, label="min altitude")],
               loc="lower center", ncol=3, fontsize=8, frameon=False)


def plot_layouts(scenario, layouts: dict, path, *, cells: dict | None = None):
    """One panel per layout: disks, ``T1`` (the threat crosses the plane there, along the
    normal, i.e. into the page: ⊗), the minimum-altitude floor line, and optional Voronoi
    ``cells`` per method."""
    k = max(1, len(layouts))
    fig, axes = plt.subplots(1, k, figsize=(4.2 * k, 4.4), squeeze=False)
    g, h = altitude_halfplane(scenario)
    lim = max([np.abs(L.slots_plane).max() + 2 * scenario.safety_radius
               for L in layouts.values()] + [6.0])
    for ax, (name, L) in zip(axes[0], layouts.items()):
        draw_formation(ax, L.slots_plane, scenario.safety_radius,
                       cells=(cells or {}).get(name), b_down=bool(scenario.u_y[2] < 0),
                       t1_marker=_THREAT_MARKER,
                       title=f"{name}: n={L.n}, "
                             f"R_encl={enclosing_radius(L.slots_plane, scenario.safety_radius):.2f} m")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(*((lim, -lim) if scenario.u_y[2] < 0 else (-lim, lim)))
        # floor line g . s = h, drawn across the panel
        a = np.linspace(-lim, lim, 2)
        if abs(g[1]) > 1e-9:
            ax.plot(a, (h - g[0] * a) / g[1], "k--", lw=1)
    _layout_legend(fig)
    fig.suptitle("Barrier layouts on the intercept plane (plane coordinates about T1)")
    fig.subplots_adjust(bottom=0.2)
    return save(fig, path)
