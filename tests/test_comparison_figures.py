"""The figures of ``python -m analysis.compare`` list each plan once in their legend."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd
import pytest

from analysis.figures import comparison

PLANS = ("online hybrid", "planned capture", "planned compact", "planned hex")


def _execution_df() -> pd.DataFrame:
    rows = []
    for n in (5, 10, 15):
        for k, plan in enumerate(PLANS):
            planned = plan.startswith("planned")
            rows.append({"n": n, "plan": plan, "trials": 2, "deployed": n - (not planned),
                         "last_hover_s": 20.0 + k + n / 10,
                         "makespan_bound_s": 17.5 + n / 10 if planned else float("nan"),
                         "time_over_bound": 1.13 if planned else float("nan"),
                         "time_to_full_barrier_s": 21.0 + k, "full_barrier_trials": 2,
                         "coverage_at_arrival_pct": 90.0 - k})
    return pd.DataFrame(rows)


def _labels(fig):
    """Labels of every axes (what ``_legend_below`` merges) and of the figure's legend."""
    per_axes = [lab for ax in fig.axes for lab in ax.get_legend_handles_labels()[1]]
    (legend,) = fig.legends
    return per_axes, [t.get_text() for t in legend.get_texts()]


def test_makespan_legend_lists_each_plan_once():
    fig = comparison.plot_makespan(_execution_df(), None)
    try:
        per_axes, shown = _labels(fig)
        assert len(per_axes) == len(set(per_axes)), per_axes
        assert len(shown) == len(set(shown)), shown
        for plan in PLANS:  # one entry per plan, plus one bound line per planned layout
            assert shown.count(plan) == 1, shown
            assert not any(lab.startswith(plan) and lab != plan
                           and not lab.endswith(": lower bound") for lab in shown), shown
        assert sum(lab.endswith(": lower bound") for lab in shown) == 3
    finally:
        plt.close(fig)


@pytest.mark.parametrize("draw", ["coverage", "capture"])
def test_other_comparison_legends_have_no_duplicates(draw):
    if draw == "coverage":
        lay = pd.DataFrame([{"n": n, "method": m, "capture_prob": 0.5, "capture_bound": 0.9,
                             "sigma_m": 5.0} for n in (5, 10, 15)
                            for m in ("hex", "compact", "capture")])
        fig = comparison.plot_coverage(lay, _execution_df(), None, t_arrive=30.0)
    else:
        cap = pd.DataFrame([{"n": n, "sigma_m": s, "capture_bound": 0.9, "hex_capture": 0.5,
                             "compact_capture": 0.6, "capture_capture": 0.7}
                            for n in (5, 10) for s in (1.0, 5.0)])
        fig = comparison.plot_capture(cap, None)
    try:
        _, shown = _labels(fig)
        assert shown and len(shown) == len(set(shown)), shown
    finally:
        plt.close(fig)
