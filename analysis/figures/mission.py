"""The figure of a ground mission over time (docs/model.md §12): every UAV's altitude with
the phases shaded, and the least pair distance in continuous time against ``d_safe``, from a
flown :class:`planner.mission.result.MissionResult`. Headless (``Agg``)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis.figures.runs import save  # noqa: E402

__all__ = ["plot_mission_phases"]

#: Shade of each phase
PHASE_COLOURS = {"takeoff": "tab:orange", "transit": "tab:blue", "hold": "tab:green",
                 "return": "tab:purple", "landing": "tab:brown"}


def _shade(ax, result) -> None:
    for p in result.phases:
        if p.end_s > p.start_s:
            ax.axvspan(p.start_s, p.end_s, color=PHASE_COLOURS.get(p.name, "grey"),
                       alpha=0.12, lw=0)


def plot_mission_phases(result, path, *, title: str = ""):
    """Two panels over mission time: (a) altitude of every UAV, the phases shaded and named,
    the threat's arrival and the barrier's completion marked; (b) the least pair distance
    during each step (:meth:`MissionResult.separation_per_step`) against ``d_safe``."""
    sc = result.mission.scenario
    t = result.t
    fig, (alt, sep) = plt.subplots(2, 1, figsize=(11, 6.4), sharex=True,
                                   layout="constrained")
    alt.plot(t, result.trajectory[..., 2], color="0.35", lw=0.5, alpha=0.5)
    _shade(alt, result)
    top = float(result.trajectory[..., 2].max())
    for p in result.phases:
        if p.end_s > p.start_s:
            alt.text(0.5 * (p.start_s + p.end_s), 1.02 * top, p.name, ha="center",
                     va="bottom", fontsize=8)
    for ax in (alt, sep):
        ax.axvline(result.t_arrive_s, color="tab:red", ls="--", lw=1)
        if np.isfinite(result.barrier_s):
            ax.axvline(result.barrier_s, color="tab:green", ls=":", lw=1.2)
    alt.set_ylim(0, 1.12 * top)
    alt.set_ylabel("altitude z [m]")
    gap = result.separation_per_step()
    sep.plot(0.5 * (t[1:] + t[:-1]), np.where(np.isfinite(gap), gap, np.nan),
             color="tab:blue", lw=1, label="least pair distance (continuous time)")
    sep.axhline(sc.safe_distance, color="tab:red", lw=1, label="d_safe")
    if sc.effective_margin > 0:  # the certified distance with a tracking margin E
        sep.axhline(sc.separation, color="tab:orange", lw=1, ls="-.",
                    label=f"d_safe + 2E (E = {sc.effective_margin:g} m)")
    sep.plot([], [], color="tab:red", ls="--", lw=1, label="threat arrives")
    sep.plot([], [], color="tab:green", ls=":", lw=1.2, label="barrier complete")
    _shade(sep, result)
    sep.set_ylim(0, None)
    sep.set_ylabel("separation [m]")
    sep.set_xlabel("mission time t [s]")
    sep.legend(loc="lower center", ncol=4, fontsize=8)
    m = result.mission
    fig.suptitle(title or f"Ground mission: {m.n} UAVs from {m.launch}, "
                 f"{m.scenario.profile.name}", fontsize=11)
    return save(fig, path)
