"""The figure of the sensitivity study: every index with its 95 % interval."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from analysis.sensitivity.params import LAWS, OUTPUTS

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["plot_indices"]


def plot_indices(indices: "pd.DataFrame", path=None, *, title: str | None = None):
    """Bar chart of the indices with their 95 % intervals: one panel per output (rows) and
    law (columns); S1 and ST (Morris: mu_star) side by side per parameter; ``title`` above
    them (it may hold several lines). Saved to ``path`` if given; returns the matplotlib
    figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sobol_ = (indices["index"] == "ST").any()
    shown = ("S1", "ST") if sobol_ else ("mu_star",)
    colours = {"S1": "tab:blue", "ST": "tab:orange", "mu_star": "tab:green"}
    params = list(dict.fromkeys(indices["parameter"]))
    fig, axes = plt.subplots(len(OUTPUTS), len(LAWS), figsize=(5.2 * len(LAWS),
                                                                 2.5 * len(OUTPUTS)),
                             sharex=True, squeeze=False)
    x = np.arange(len(params))
    width = 0.8 / len(shown)
    for r, out in enumerate(OUTPUTS):
        for c, law in enumerate(LAWS):
            ax = axes[r, c]
            sub = indices[(indices["law"] == law) & (indices["output"] == out)]
            if sub["value"].isna().all():
                ax.text(0.5, 0.5, "no indices: constant over the base samples", ha="center",
                        va="center", transform=ax.transAxes, color="0.4")
            for k, idx in enumerate(shown):
                s = sub[sub["index"] == idx].set_index("parameter").reindex(params)
                ax.bar(x + (k - (len(shown) - 1) / 2) * width, s["value"], width,
                       yerr=s["conf"], capsize=2, color=colours[idx], label=idx,
                       error_kw={"elinewidth": 0.8})
            ax.axhline(0, color="0.5", lw=0.6)
            ax.set_title(f"{law}: {out}", fontsize=9)
            if c == 0:
                ax.set_ylabel("Sobol index" if sobol_ else "mu*")
            ax.grid(axis="y", alpha=0.3)
    for ax in axes[-1]:
        ax.set_xticks(x, params, rotation=45, ha="right", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", ncol=len(shown), fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10, x=0.02, ha="left")
    lines = title.count("\n") + 1 if title else 1
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.03 * lines))
    if path is not None:
        from planner.io import atomic_write

        atomic_write(path, lambda p: fig.savefig(p, dpi=120), suffix=Path(path).suffix)
    return fig
