"""Properties of the figures a reader inspects."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from analysis.figures import comparison, runs


@pytest.mark.parametrize("seed", range(20))
def test_track_in_box_matches_sampling(seed):
    rng = np.random.default_rng(seed)
    p0, p1 = rng.uniform(-50, 50, 3), rng.uniform(-50, 50, 3)
    lo = rng.uniform(-30, 0, 3)
    hi = lo + rng.uniform(5, 40, 3)
    s = np.linspace(-3, 4, 70001)
    pts = p0 + s[:, None] * (p1 - p0)
    inside = np.all((pts >= lo) & (pts <= hi), axis=1)
    seg = runs._track_in_box(p0, p1, lo, hi)
    if not inside.any():
        assert seg is None or seg[1] - seg[0] < 2e-4
        return
    assert seg is not None
    step = s[1] - s[0]
    assert seg[0] == pytest.approx(s[inside].min(), abs=2 * step)
    assert seg[1] == pytest.approx(s[inside].max(), abs=2 * step)


def test_formation_legend_names_both_disk_colours(tmp_path):
    fig, ax = plt.subplots()
    runs.draw_formation(ax, np.array([[0.0, 0.0], [3.0, 0.0]]), 1.0,
                        deployed=np.array([True, False]), legend=True)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close(fig)
    assert "deployed" in labels and "not deployed" in labels


def _execution_frame():
    rows = []
    for n in (5, 10, 20):
        for plan, t in (("online hybrid", 30.0), ("planned hex", 20.0),
                        ("planned compact", 20.0)):
            rows.append({"n": n, "plan": plan, "trials": 3, "full_barrier_trials": 3,
                         "time_to_full_barrier_s": t, "coverage_at_arrival_pct": 90.0,
                         "last_hover_s": t, "makespan_bound_s": 17.0,
                         "time_over_bound": t / 17.0, "deployed": n})
    return pd.DataFrame(rows)


def test_equal_plans_stay_visible_side_by_side():
    """Two plans with equal values are drawn at distinct x (not one hidden under the other),
    each within 1.5 % of the N range of its true N."""
    dx = comparison._dodge(_execution_frame())
    assert len(set(dx.values())) == 3
    assert max(abs(v) for v in dx.values()) <= 0.015 * 15 + 1e-12


def test_makespan_figure_keeps_data_clear_of_the_legend(tmp_path):
    path = comparison.plot_makespan(_execution_frame(), tmp_path / "m.png")
    assert path.stat().st_size > 0
    fig = plt.gcf()
    for ax in fig.axes:  # the legend is the figure's, below the panels
        assert ax.get_legend() is None
        assert [int(t) for t in ax.get_xticks()] == [5, 10, 20]


def test_gallery_panels_share_one_scale(tmp_path):
    from planner.layouts.lattice import hex_layout
    from planner.model.scenario import Scenario

    sc = Scenario()
    layouts = {(n, "hex"): hex_layout(sc, n) for n in (5, 20)}
    captured = {}
    real_save = comparison.save

    def keep(fig, path):
        captured["limits"] = {(tuple(ax.get_xlim()), tuple(sorted(ax.get_ylim())))
                              for ax in fig.axes if ax.axison}
        return real_save(fig, path)

    comparison.save = keep
    try:
        comparison.plot_gallery(sc, layouts, [5, 20], tmp_path / "g.png")
    finally:
        comparison.save = real_save
    assert len(captured["limits"]) == 1


def test_figure10_has_integer_ticks_and_axis_labels(tmp_path):
    ours = pd.DataFrame([{"algorithm": a, "n": n, "defense_area_m2": 10.0 * n,
                          "time_s": 0.01 * n, "violations": 1.0, "collisions": 0.0}
                         for a in ("hybrid", "planned-hex", "planned-compact")
                         for n in (5, 10, 15)])
    paper = pd.DataFrame(columns=["algorithm", "n", "area_m2", "time_s", "violations",
                                  "collisions"])
    captured = {}
    real_save = runs.save

    def keep(fig, path):
        captured["axes"] = [(list(ax.get_xticks()), ax.get_ylabel()) for ax in fig.axes]
        captured["x"] = [sorted({round(float(x), 6) for line in ax.get_lines()
                                 for x in line.get_xdata()}) for ax in fig.axes]
        return real_save(fig, path)

    runs.save = keep
    try:
        runs.plot_figure10(ours, paper, tmp_path / "f.png")
    finally:
        runs.save = real_save
    for ticks, ylabel in captured["axes"]:
        assert ticks == [5, 10, 15]
        assert ylabel
    # planned compact and hex have equal areas here: drawn at distinct x near each N
    xs = captured["x"][0]
    assert len(xs) == 9 and all(min(abs(x - n) for n in (5, 10, 15)) < 0.5 for x in xs)
